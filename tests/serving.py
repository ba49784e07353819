"""``hddpg serve`` in a child process for tests, with a peer session that talks to it.

The server's console (stderr) is read on a thread of its own, so that a chatty server never
blocks on a full pipe, and tests can wait for a line.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any, Callable

import zenoh

from hddpg.zenoh_link import free_port, loopback, make_config, open_session
from waiting import wait_until

BUNDLE = Path(__file__).resolve().parent.parent / "models" / "hddpg_s1"


class Server:
    """A policy server listening on a port of its own (or connected to ``connect_to``)."""

    def __init__(self, *args: str, namespace: str = "", connect_to: str | None = None,
                 bundle: Path = BUNDLE) -> None:
        self.namespace = namespace
        where = ["--connect", connect_to] if connect_to else ["--listen", loopback(free_port())]
        self.endpoint = where[1]
        self.connected_elsewhere = connect_to is not None
        self.proc = subprocess.Popen([sys.executable, "-m", "hddpg", "serve", "--bundle", str(bundle),
                                      *where, "--namespace", namespace, "--json", *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.console: list[str] = []
        threading.Thread(target=self._read_console, daemon=True).start()
        line = self.proc.stdout.readline()
        assert line and json.loads(line)["event"] == "ready", "".join(self.console)
        self.session = open_session(make_config(connect=[where[1]]))
        self.latest: dict[str, Any] = {}
        self._subs = [self.session.declare_subscriber(self.key("policy/status"), self._on_status)]
        alive = self.key("policy/alive")
        wait_until(lambda: any(r.ok for r in self.session.liveliness().get(alive, timeout=1)),
                   "the server's liveliness token")

    def _read_console(self) -> None:
        for line in self.proc.stderr:
            self.console.append(line)

    def _on_status(self, sample: zenoh.Sample) -> None:
        self.latest = json.loads(sample.payload.to_bytes())

    def key(self, topic: str) -> str:
        """``topic`` under the server's namespace."""
        return f"{self.namespace}/{topic}" if self.namespace else topic

    def publisher(self, topic: str) -> zenoh.Publisher:
        """A publisher whose samples all reach the server (blocking, not dropping, when congested)."""
        pub = self.session.declare_publisher(self.key(topic), congestion_control=zenoh.CongestionControl.BLOCK)
        wait_until(lambda: pub.matching_status.matching, f"the server's subscriber on {topic}")
        return pub

    def collect(self, topic: str) -> list[bytes]:
        """Every payload published on ``topic`` from now on (a list that grows)."""
        got: list[bytes] = []
        self._subs.append(self.session.declare_subscriber(self.key(topic), lambda s: got.append(s.payload.to_bytes())))
        return got

    def wait_status(self, check: Callable[[dict[str, Any]], bool], what: str) -> dict[str, Any]:
        """The first status that passes ``check``."""
        return wait_until(lambda: self.latest if self.latest and check(self.latest) else None, what)

    def wait_console(self, text: str) -> str:
        """The first console line containing ``text``."""
        return wait_until(lambda: next((ln for ln in self.console if text in ln), None),
                          f"'{text}' on the server's console")

    def stop(self) -> tuple[int, str]:
        """SIGTERM the server; its exit code and stdout (the final status line with --json)."""
        self.proc.send_signal(signal.SIGTERM)
        out, _ = self.proc.communicate(timeout=30)
        if not self.connected_elsewhere:  # the link closes after the last bytes the server sent
            wait_until(lambda: not list(self.session.info.peers_zid()), "the server's link to close")
        for sub in self._subs:
            sub.undeclare()
        self.session.close()
        return self.proc.returncode, out


def trained_as(tmp_path: Path, section: str, **values: Any) -> Path:
    """A sealed copy of the S1 bundle, as if trained with these options of one config ``section``."""
    import shutil

    import yaml

    from policy_server.bundle import MANIFEST, seal

    copy = tmp_path / "bundle"
    shutil.copytree(BUNDLE, copy)
    manifest = yaml.safe_load((copy / MANIFEST).read_text())
    manifest["training"]["config"].setdefault(section, {}).update(values)
    (copy / MANIFEST).write_text(yaml.safe_dump(manifest, sort_keys=False))
    seal(copy, force=True)
    return copy
