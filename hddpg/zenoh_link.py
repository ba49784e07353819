"""The Zenoh flags every command shares, and the one function that turns them into a session.

Defaults: a peer on loopback with multicast scouting off. A command that serves (``hddpg sim``)
listens on ``tcp/127.0.0.1:7447``; a command that consumes connects there. Passing ``--listen``
or ``--connect`` replaces the default. A ``--zenoh-config`` file's ``mode`` and ``listen``
endpoints are kept unless the flags say otherwise. A private command (``hddpg serve``) listens on
nothing unless ``--listen`` or its config file asks (a zenoh peer would otherwise listen on
``tcp/[::]:0``, every interface).
"""

from __future__ import annotations

import argparse
import json
import logging
import socket
from pathlib import Path
from typing import Any, Callable

import zenoh

from hddpg.errors import ConfigError

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"

log = logging.getLogger(__name__)


def add_zenoh_arguments(parser: argparse.ArgumentParser, *, default_namespace: str = "", without_flags: str = "",
                        serves: bool = False, private: bool = False) -> None:
    """Add ``--connect``, ``--listen``, ``--namespace``, ``--zenoh-mode``, ``--zenoh-config`` and
    ``--multicast`` to ``parser``. ``without_flags`` says what the command does with neither
    ``--connect`` nor ``--listen`` (default: what ``serves`` picks); ``serves`` picks the default:
    listen (True) or connect;
    ``private`` makes the session listen on nothing unless asked."""
    group = parser.add_argument_group("zenoh")
    without = without_flags or f"{'listens on' if serves else 'connects to'} {DEFAULT_ENDPOINT}"
    group.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                       help="endpoint to connect to, e.g. tcp/192.168.1.20:7447 (repeatable)")
    group.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                       help=f"endpoint to listen on (repeatable); with neither flag it {without}")
    group.add_argument("--namespace", default=default_namespace, metavar="NS",
                       help=f"key namespace (default: {default_namespace or 'none'})")
    group.add_argument("--zenoh-mode", choices=("peer", "client", "router"),
                       help="zenoh session mode (default: the config file's, else peer)")
    group.add_argument("--zenoh-config", metavar="FILE",
                       help="a zenoh JSON5 config file; the flags above are applied on top")
    group.add_argument("--multicast", action="store_true",
                       help="enable multicast scouting (off by default)")
    parser.set_defaults(_zenoh_serves=serves, _zenoh_private=private)


def _check_endpoint(endpoint: str) -> str:
    proto, sep, address = endpoint.partition("/")
    if not sep or proto not in ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream") or not address:
        raise ConfigError(f"zenoh endpoint '{endpoint}': expected PROTO/ADDRESS, e.g. tcp/127.0.0.1:7447")
    return endpoint


def make_config(*, mode: str | None = None, connect: list[str] | tuple[str, ...] = (),
                listen: list[str] | tuple[str, ...] = (), multicast: bool = False,
                config_file: str | None = None, private: bool = False) -> zenoh.Config:
    """A zenoh.Config from explicit settings: ``mode`` (else the file's, else peer) and the
    endpoints replace the file's; ``private`` with no ``listen`` and no listen endpoints in the
    file listens on nothing."""
    conf = _read_config_file(config_file) if config_file else zenoh.Config()
    if mode is not None or not config_file:
        conf.insert_json5("mode", json.dumps(mode or "peer"))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(multicast))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps([_check_endpoint(e) for e in connect]))
    if listen or (private and not _listens_by_file(conf)):
        conf.insert_json5("listen/endpoints", json.dumps([_check_endpoint(e) for e in listen]))
    return conf


def _read_config_file(path: str) -> zenoh.Config:
    if not Path(path).is_file():
        raise ConfigError(f"zenoh config '{path}': no such file")
    try:
        return zenoh.Config.from_file(path)
    except zenoh.ZError as err:
        raise ConfigError(f"zenoh config '{path}': not a valid zenoh JSON5 config ({err})") from err


def _listens_by_file(conf: zenoh.Config) -> bool:
    """Whether ``conf`` names listen endpoints of its own (not zenoh's per-mode defaults)."""
    return conf.get_json("listen/endpoints") != zenoh.Config().get_json("listen/endpoints")


def config_from_args(args: argparse.Namespace) -> zenoh.Config:
    """The zenoh.Config the common flags describe, with the loopback default filled in."""
    connect, listen = list(args.connect), list(args.listen)
    if not connect and not listen and not args.zenoh_config:
        (listen if getattr(args, "_zenoh_serves", False) else connect).append(DEFAULT_ENDPOINT)
    return make_config(mode=args.zenoh_mode, connect=connect, listen=listen, multicast=args.multicast,
                       config_file=args.zenoh_config, private=getattr(args, "_zenoh_private", False))


def open_session(conf: zenoh.Config) -> zenoh.Session:
    """Open a session, turning zenoh's error (e.g. a port in use) into a clear ConfigError."""
    try:
        return zenoh.open(conf)
    except zenoh.ZError as err:
        raise ConfigError(f"cannot open zenoh session: {err}") from err


def direct(callback: Callable[[Any], None]) -> zenoh.handlers.Callback:
    """A subscriber callback run on Zenoh's own receiving thread instead of a Python thread of
    its own: one thread hand-off less per sample, and samples that came over one link reach such
    callbacks in their order, whichever subscriptions they match. Only for callbacks that just
    enqueue (they must never block nor call Zenoh)."""
    return zenoh.handlers.Callback(callback, indirect=False)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now (for tests and embedded bridges)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def loopback(port: int) -> str:
    """The loopback TCP endpoint of ``port``."""
    return f"tcp/127.0.0.1:{port}"


def declare_latched_publisher(session: zenoh.Session, key: str) -> Any:
    """A publisher whose last sample a late subscriber with history receives, as a transient-local
    ROS 2 topic through ``zenoh-bridge-ros2dds`` (an advanced publisher with a one-sample cache).
    Samples are sequenced by number (miss detection), so the session needs no timestamping."""
    import zenoh.ext as ext

    return ext.declare_advanced_publisher(session, key, cache=ext.CacheConfig(max_samples=1),
                                          sample_miss_detection=ext.MissDetectionConfig(), publisher_detection=True)


def declare_latched_subscriber(session: zenoh.Session, key: str, callback: Callable[[Any], None]) -> Any:
    """A subscriber that also receives the last sample of latched keys published before it came
    (advanced publishers with a cache: ``tf_static``, ``map``, the goal and subgoal), the way a
    transient-local ROS 2 subscription does; on other keys it is an ordinary subscriber."""
    import zenoh.ext as ext

    return ext.declare_advanced_subscriber(
        session, key, callback, history=ext.HistoryConfig(detect_late_publishers=True, max_samples=1))
