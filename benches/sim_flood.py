"""The sim bridge under a ``cmd_vel`` flood (issue 36, item 5): ``hddpg sim`` in lockstep, in a
process of its own, fed over loopback as fast as Zenoh takes the messages.

- ``sim_flood_query_ms``: how long ``sim/stats`` and ``sim/reset`` queries take while a flood of
  ``commands`` arrives (median and slowest), and what became of the commands (stepped,
  superseded);
- ``sim_flood_rss_mb``: the bridge's resident memory before and after a flood of
  ``memory_commands``.

The bridge comes from :mod:`sim_bridge.process` (no mujoco in this process), so the policy
server's safety bench can gather these figures too (:mod:`benches.safety`).
"""

from __future__ import annotations

import statistics
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from hddpg import keys
from hddpg.messages import encode_twist
from hddpg.polling import wait_for
from hddpg.sim_link import SimLink
from hddpg.zenoh_link import make_config, open_session
from sim_bridge.process import BridgeProcess

NAMESPACE = "flood"


def publish_flood(session: zenoh.Session, namespace: str, n: int) -> float:
    """Publish ``n`` identical ``cmd_vel`` commands as fast as Zenoh takes them (blocking, so each
    reaches the bridge); the seconds it took."""
    pub = session.declare_publisher(keys.join(namespace, "cmd_vel"), congestion_control=zenoh.CongestionControl.BLOCK)
    try:
        wait_for(lambda: pub.matching_status.matching, "the bridge's cmd_vel subscriber")
        payload = encode_twist(0.05, 0.0)
        start = time.perf_counter()
        for _ in range(n):
            pub.put(payload)
        return time.perf_counter() - start
    finally:
        pub.undeclare()


def rss_mb(pid: int) -> float:
    """Resident memory of process ``pid`` in MB (``VmRSS`` of ``/proc/<pid>/status``)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"/proc/{pid}/status: no VmRSS line")


def all_handled(link: SimLink, before: dict[str, Any], n: int) -> dict[str, Any]:
    """The bridge's stats once it has received the ``n`` commands sent since ``before``."""
    return wait_for(lambda: (st := link.query(keys.SIM_STATS))["commands"] - before["commands"] >= n and st,
                 f"the bridge to receive the {n} commands", timeout=120.0, poll=0.01)


def queries_under_flood(bridge: BridgeProcess, n: int) -> dict[str, Any]:
    """Stats and reset queries, one after another, from a client of its own for as long as ``n``
    commands from another client flood the bridge."""
    session, rogue = (open_session(make_config(connect=[bridge.endpoint])) for _ in range(2))
    link = SimLink(session, bridge.namespace)
    try:
        link.reset({})
        before = link.query(keys.SIM_STATS)
        times: dict[str, list[float]] = {"stats": [], "reset": []}
        flood: dict[str, float] = {}
        thread = threading.Thread(target=lambda: flood.update(s=publish_flood(rogue, bridge.namespace, n)))
        thread.start()
        while thread.is_alive():
            for name in times:
                start = time.perf_counter()
                link.query(keys.SIM_STATS if name == "stats" else keys.SIM_RESET, None if name == "stats" else {})
                times[name].append(time.perf_counter() - start)
        thread.join()
        after = all_handled(link, before, n)
    finally:
        link.close()
        session.close()
        rogue.close()
    everything = times["stats"] + times["reset"]
    return {"sim_flood_commands": n, "sim_flood_publish_s": round(flood["s"], 3),
            "sim_flood_steps": after["steps"] - before["steps"],
            "sim_flood_superseded": after["superseded"] - before["superseded"],
            "sim_flood_queries": len(everything),
            "sim_flood_query_ms": {"median": round(1e3 * statistics.median(everything), 2),
                                   "max": round(1e3 * max(everything), 2),
                                   "reset_max": round(1e3 * max(times["reset"]), 2)}}


def memory_after_flood(bridge: BridgeProcess, n: int) -> dict[str, Any]:
    """The bridge's resident memory before and after ``n`` commands."""
    session = open_session(make_config(connect=[bridge.endpoint]))
    link = SimLink(session, bridge.namespace)
    try:
        link.reset({})
        before = link.query(keys.SIM_STATS)
        rss_before = rss_mb(bridge.proc.pid)
        seconds = publish_flood(session, bridge.namespace, n)
        all_handled(link, before, n)
        rss_after = rss_mb(bridge.proc.pid)
    finally:
        link.close()
        session.close()
    return {"sim_memory_flood_commands": n, "sim_memory_flood_publish_s": round(seconds, 2),
            "sim_flood_rss_mb": {"before": round(rss_before, 1), "after": round(rss_after, 1),
                                 "growth": round(rss_after - rss_before, 1)}}


def measure(commands: int = 100_000, memory_commands: int = 1_000_000) -> dict[str, Any]:
    """Both figures, each on a bridge of its own."""
    with BridgeProcess(namespace=NAMESPACE) as bridge:
        result = queries_under_flood(bridge, commands)
    with BridgeProcess(namespace=NAMESPACE) as bridge:
        result |= memory_after_flood(bridge, memory_commands)
    return result
