"""The network side of a deployment, tried as shipped: the robot's router with the shipped
mutual-TLS and access-control config (deploy/templates/zenoh-router-acl.json5) on loopback,
the policy server's shipped client config (zenoh-client-tls.json5), and what listens where.

Certificates are made here with ``cryptography``: one CA; the robot; "policy-computer" (the
server), "operator" and "visitor" (valid certificate, no role: the rogue client).
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
import os
import queue
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
import pytest
import zenoh
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from conftest import REPO
from hddpg.errors import ConfigError
from hddpg.messages import decode_velocity, encode_odom, encode_scan, encode_twist
from hddpg.zenoh_link import free_port, make_config, open_session

TEMPLATES = REPO / "deploy" / "templates"
BUNDLE = REPO / "models" / "hddpg_s1"
CLIENTS = ("policy-computer", "operator", "visitor")


# ---------------------------------------------------------------- certificates and configs
def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _write_key(key: ec.EllipticCurvePrivateKey, path: Path) -> None:
    path.write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                       serialization.NoEncryption()))


def _issue(cn: str, ca_key: ec.EllipticCurvePrivateKey, ca_name: x509.Name, folder: Path,
           *, server: bool) -> None:
    key = ec.generate_private_key(ec.SECP256R1())
    now = dt.datetime.now(dt.timezone.utc)
    usage = x509.oid.ExtendedKeyUsageOID.SERVER_AUTH if server else x509.oid.ExtendedKeyUsageOID.CLIENT_AUTH
    builder = (x509.CertificateBuilder().subject_name(_name(cn)).issuer_name(ca_name).public_key(key.public_key())
               .serial_number(x509.random_serial_number()).not_valid_before(now - dt.timedelta(minutes=5))
               .not_valid_after(now + dt.timedelta(days=1))
               .add_extension(x509.ExtendedKeyUsage([usage]), critical=False))
    if server:
        builder = builder.add_extension(x509.SubjectAlternativeName(
            [x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]), critical=False)
    cert = builder.sign(ca_key, hashes.SHA256())
    (folder / f"{cn}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    _write_key(key, folder / f"{cn}-key.pem")


def make_certificates(folder: Path) -> Path:
    """A CA, the robot's server certificate and one client certificate per name in CLIENTS."""
    folder.mkdir(parents=True)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name, now = _name("hddpg test CA"), dt.datetime.now(dt.timezone.utc)
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
          .serial_number(x509.random_serial_number()).not_valid_before(now - dt.timedelta(minutes=5))
          .not_valid_after(now + dt.timedelta(days=1))
          .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
          .sign(ca_key, hashes.SHA256()))
    (folder / "ca.pem").write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    _issue("robot", ca_key, ca_name, folder, server=True)
    for cn in CLIENTS:
        _issue(cn, ca_key, ca_name, folder, server=False)
    return folder


def render(template: str, out: Path, port: int, **subs: str) -> Path:
    """A shipped template with its @PLACEHOLDERS@ replaced as install.sh (or the robot's
    operator) would, and the port 7447 replaced by the test's own."""
    text = (TEMPLATES / template).read_text().replace(":7447", f":{port}")
    for key, value in subs.items():
        text = text.replace(f"@{key}@", value)
    assert "@" not in text.split("//")[0] and not any(f"@{k}@" in text for k in ("ROBOT", "PREFIX", "CERTS"))
    out.write_text(text)
    return out


def client_config(tmp: Path, certs: Path, port: int, cn: str) -> Path:
    """zenoh-client-tls.json5 as install.sh --tls writes it, holding the certificate of ``cn``."""
    prefix = tmp / cn
    (prefix / "certs").mkdir(parents=True)
    for name, src in (("ca.pem", "ca.pem"), ("policy-computer.pem", f"{cn}.pem"),
                      ("policy-computer-key.pem", f"{cn}-key.pem")):
        (prefix / "certs" / name).write_bytes((certs / src).read_bytes())
    return render("zenoh-client-tls.json5", prefix / "zenoh-client.json5", port, ROBOT="localhost",
                  PREFIX=str(prefix))


class Network:
    """The robot's router with the shipped config on a port of its own, and its clients."""

    def __init__(self, tmp: Path, *, acl: bool = True):
        self.tmp, self.certs, self.port = tmp, make_certificates(tmp / "robot-certs"), free_port()
        conf = render("zenoh-router-acl.json5", tmp / "router.json5", self.port, CERTS=str(self.certs))
        if not acl:
            conf.write_text(conf.read_text().replace("enabled: true", "enabled: false", 1))
        self.router = open_session(make_config(config_file=str(conf)))
        self.sessions: list[zenoh.Session] = []

    def client_config(self, cn: str) -> Path:
        return client_config(self.tmp, self.certs, self.port, cn)

    def client(self, cn: str) -> zenoh.Session:
        s = open_session(make_config(config_file=str(self.client_config(cn))))
        self.sessions.append(s)
        return s

    def close(self) -> None:
        for s in self.sessions:
            s.close()
        self.router.close()


@pytest.fixture()
def network(tmp_path: Path) -> Iterator[Network]:
    net = Network(tmp_path)
    yield net
    net.close()


def collect(session: zenoh.Session, key: str) -> "queue.SimpleQueue[bytes]":
    q: queue.SimpleQueue[bytes] = queue.SimpleQueue()
    session.declare_subscriber(key, lambda s: q.put(s.payload.to_bytes()))
    return q


def until(what: str, check: Callable[[], bool], timeout: float = 15.0, every: Callable[[], None] = lambda: None
          ) -> None:
    deadline = time.monotonic() + timeout
    while not check():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        every()
        time.sleep(0.02)


def drain(q: "queue.SimpleQueue[bytes]") -> list[bytes]:
    out = []
    while not q.empty():
        out.append(q.get())
    return out


# ---------------------------------------------------------------- ACL and TLS, as shipped
def _rogue_reaches_the_robot(net: Network) -> dict[str, bool]:
    """The issue's attack through ``net``: once the policy computer and the operator work, a
    rogue client drives, clears the e-stop and forges a scan. What reached whom."""
    router = net.router
    at_robot = {k: collect(router, k) for k in ("cmd_vel", "policy/estop", "scan")}
    policy, operator, rogue = net.client("policy-computer"), net.client("operator"), net.client("visitor")
    scans, estops = collect(policy, "scan"), collect(policy, "policy/estop")
    scan_pub = router.declare_publisher("scan")
    until("scans at the policy computer", lambda: not scans.empty(), every=lambda: scan_pub.put(b"scan"))
    policy_cmd = policy.declare_publisher("cmd_vel")
    until("the policy computer's cmd_vel at the robot", lambda: not at_robot["cmd_vel"].empty(),
          every=lambda: policy_cmd.put(encode_twist(0.1, 0.0)))
    op_estop = operator.declare_publisher("policy/estop")
    until("the operator's e-stop at the policy computer", lambda: not estops.empty(),
          every=lambda: op_estop.put(b"true"))
    for q in (*at_robot.values(), estops):
        drain(q)

    rogue_cmd, rogue_estop = rogue.declare_publisher("cmd_vel"), rogue.declare_publisher("policy/estop")
    for _ in range(50):
        rogue_cmd.put(encode_twist(5.0, 0.0))
        rogue_estop.put(b"false")
        rogue.put("scan", b"forged")
    commands: list[bytes] = []
    marker = encode_twist(0.0, 0.25)  # sent after the rogue's: its arrival closes the window
    until("a later command of the policy computer", lambda: marker in drain_into(commands, at_robot["cmd_vel"]),
          every=lambda: policy_cmd.put(marker))
    until("a later e-stop of the operator", lambda: b"true" in drain_into(commands, estops),
          every=lambda: op_estop.put(b"true"))
    return {"cmd_vel": any(decode_velocity(c).v > 1.0 for c in commands if c not in (b"true", b"false")),
            "estop_at_policy": b"false" in commands, "estop_at_robot": b"false" in drain(at_robot["policy/estop"]),
            "forged_scan": b"forged" in drain(at_robot["scan"])}


def test_the_shipped_acl_serves_the_policy_computer_and_blocks_a_rogue_client(network: Network):
    assert _rogue_reaches_the_robot(network) == {"cmd_vel": False, "estop_at_policy": False,
                                                 "estop_at_robot": False, "forged_scan": False}


def test_without_the_acl_the_same_rogue_gets_through(tmp_path: Path):
    """The failing input of issue 9, item 5: it is the ACL that stops the rogue, not the test."""
    net = Network(tmp_path, acl=False)
    try:
        assert _rogue_reaches_the_robot(net) == {"cmd_vel": True, "estop_at_policy": True,
                                                 "estop_at_robot": True, "forged_scan": True}
    finally:
        net.close()


def test_the_policy_computer_may_not_write_sensors(network: Network):
    at_robot = collect(network.router, "scan")
    policy = network.client("policy-computer")
    cmds = collect(network.router, "cmd_vel")
    policy_cmd = policy.declare_publisher("cmd_vel")
    policy.put("scan", b"forged")
    until("a later command of the policy computer", lambda: not cmds.empty(),
          every=lambda: (policy.put("scan", b"forged"), policy_cmd.put(encode_twist(0.1, 0.0))))
    assert drain(at_robot) == []


def test_without_a_certificate_of_the_robot_ca_no_link_opens(network: Network):
    conf = network.client_config("visitor")
    text = conf.read_text()
    no_cert = conf.with_name("no-cert.json5")
    no_cert.write_text(text.replace("enable_mtls: true", "enable_mtls: false")
                       .replace("connect_certificate", "// ").replace("connect_private_key", "// "))
    plain = conf.with_name("plain.json5")
    plain.write_text(text.replace("tls/localhost", "tcp/localhost"))
    for bad in (no_cert, plain):
        c = make_config(config_file=str(bad))
        c.insert_json5("connect/timeout_ms", "2000")
        with pytest.raises(ConfigError, match="cannot open zenoh session"):
            open_session(c).close()


def drain_into(sink: list[bytes], q: "queue.SimpleQueue[bytes]") -> list[bytes]:
    sink.extend(drain(q))
    return sink


# ---------------------------------------------------------------- the policy server's own links
def listening_ports(pid: int) -> set[int]:
    """The TCP ports process ``pid`` listens on (from /proc: its sockets in state LISTEN)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:
                ports.add(int(fields[1].rsplit(":", 1)[1], 16))
    return ports


def test_a_private_session_listens_on_nothing_unless_asked(tmp_path: Path):
    before = listening_ports(os.getpid())
    peer = open_session(make_config())  # zenoh's default for a peer: tcp/[::]:0
    try:
        assert listening_ports(os.getpid()) - before, "expected zenoh's default peer to listen"
    finally:
        peer.close()
    private = open_session(make_config(private=True))
    try:
        assert listening_ports(os.getpid()) - before == set()
    finally:
        private.close()
    port = free_port()
    asked = open_session(make_config(private=True, listen=[f"tcp/127.0.0.1:{port}"]))
    try:
        assert port in listening_ports(os.getpid())
    finally:
        asked.close()


def test_a_config_files_mode_is_honoured_and_the_flag_wins_only_when_given(tmp_path: Path):
    from hddpg.zenoh_link import add_zenoh_arguments, config_from_args
    import argparse

    conf = tmp_path / "client.json5"
    conf.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:7447"] } }')
    parser = argparse.ArgumentParser()
    add_zenoh_arguments(parser, private=True)
    mode = lambda *argv: json.loads(config_from_args(parser.parse_args(list(argv))).get_json("mode"))  # noqa: E731
    assert mode("--zenoh-config", str(conf)) == "client"
    assert mode("--zenoh-config", str(conf), "--zenoh-mode", "peer") == "peer"
    assert mode() == "peer"


def test_the_policy_server_drives_through_the_acl_router_and_listens_on_nothing(network: Network):
    """``hddpg serve`` with the shipped TLS client config: scans and odometry from the robot's
    router reach it, its commands reach the robot, and it opens no listening socket."""
    cmds = collect(network.router, "cmd_vel")
    proc = subprocess.Popen([sys.executable, "-m", "hddpg", "serve", "--bundle", str(BUNDLE), "--goal=-2.5,2.5",
                             "--zenoh-config", str(network.client_config("policy-computer")), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert json.loads(proc.stdout.readline())["event"] == "ready", proc.stderr.read()
        beams = np.full(360, 2.0, np.float32)

        def publish() -> None:
            now = time.time_ns()
            network.router.put("odom", encode_odom(now, 0.0, 0.0, 0.0, 0.0, 0.0))
            network.router.put("scan", encode_scan(now, beams, angle_min=0.0, angle_increment=np.pi / 180,
                                                   range_min=0.12, range_max=3.5, scan_time=0.2))

        until("a driving command from the server at the robot",
              lambda: any(decode_velocity(c).v > 0 for c in drain(cmds)), timeout=30, every=publish)
        assert listening_ports(proc.pid) == set()
    finally:
        proc.terminate()
        proc.communicate(timeout=15)
