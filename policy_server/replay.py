"""Replay a recording onto Zenoh on bridge-layout keys, with its timing or as fast as possible."""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import zenoh

from hddpg import keys
from hddpg.errors import ConfigError
from hddpg.messages import TYPESTORE
from policy_server.recording import JSON, Recording

log = logging.getLogger("replay")


def parse_remaps(specs: list[str]) -> dict[str, str]:
    """``FROM:=TO`` arguments as a topic map."""
    out = {}
    for spec in specs:
        src, sep, dst = spec.partition(":=")
        if not sep or not src or not dst:
            raise ConfigError(f"--remap {spec}: expected FROM:=TO, e.g. /sim/scan:=/scan")
        out["/" + src.strip("/")] = "/" + dst.strip("/")
    return out


def key_of(topic: str, namespace: str) -> str:
    """The bridge-layout key of a topic: no leading slash, under the namespace if any."""
    return keys.join(namespace, topic.lstrip("/"))


def replay(session: zenoh.Session, recording: Recording, *, namespace: str = "", rate: float | None = 1.0,
           remaps: dict[str, str] | None = None, loop: bool = False,
           stop: threading.Event | None = None) -> dict[str, Any]:
    """Publish every message of known type; ``rate=None`` is as fast as possible. The result lists
    the damaged chunks left out (``damaged_chunks``, ``lost_messages``)."""
    remaps = remaps or {}
    stop = stop or threading.Event()
    known = {t for t, (typ, _) in recording.topics.items() if typ == JSON or typ in TYPESTORE.types}
    for topic in sorted(set(recording.topics) - known):
        log.warning("%s: unknown type %s, skipped", topic, recording.topics[topic][0])
    publishers: dict[str, zenoh.Publisher] = {}
    sent: dict[str, int] = {}
    started = time.perf_counter()
    passes = 0
    while not stop.is_set():
        passes += 1
        first_log = None
        t0 = time.perf_counter()
        for msg in recording.messages():
            if stop.is_set():
                break
            if msg.topic not in known:
                continue
            if rate is not None:
                first_log = msg.log_time if first_log is None else first_log
                due = t0 + (msg.log_time - first_log) * 1e-9 / rate
                delay = due - time.perf_counter()
                if delay > 0:
                    stop.wait(delay)
            topic = remaps.get(msg.topic, msg.topic)
            pub = publishers.get(topic)
            if pub is None:
                pub = publishers[topic] = session.declare_publisher(
                    key_of(topic, namespace), congestion_control=zenoh.CongestionControl.BLOCK)
            pub.put(msg.data)
            sent[topic] = sent.get(topic, 0) + 1
        if not loop:
            break
    elapsed = time.perf_counter() - started
    for pub in publishers.values():
        pub.undeclare()
    total = sum(sent.values())
    return {"input": str(recording.path), "messages": total, "topics": sent, "passes": passes,
            "skipped_topics": sorted(set(recording.topics) - known), "seconds": round(elapsed, 3),
            "messages_per_s": round(total / elapsed, 1) if elapsed > 0 else None, **recording.damage_report()}
