"""The sim bridges a run collects from: its own ``hddpg sim`` child process (the embedded
default: a peer link on loopback, no router), bridges already running (``--connect``), or
bridges discovered by their liveliness tokens (``--discover``, any number of processes and
machines joined through Zenoh).

When a fixed bridge stops answering, :meth:`Bridges.recover` restarts the embedded child (or
waits for running bridges to come back) within ``bridge.fault_timeout`` seconds. A discovered
bridge that stops answering or loses its token is dropped from its slot; one that appears
takes a free slot (:meth:`Bridges.sync`).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

from hddpg import keys
from hddpg.errors import HddpgError
from hddpg.sim_link import LinkError, SimLink
from hddpg.zenoh_link import make_config, open_session
from sim_bridge.process import BridgeProcess, BridgeStartError
from trainer.config import TrainConfig
from trainer.runtime.discovery import BridgeDirectory

log = logging.getLogger("trainer")


class BridgeLost(HddpgError):
    """A bridge did not come back within the fault timeout."""


class Bridges:
    """Open links to ``n_envs`` lockstep environments."""

    def __init__(self, cfg: TrainConfig, *, n_envs: int, connect: list[str], listen: list[str],
                 log_dir: Path | None = None, sim_args: tuple[str, ...] = ()) -> None:
        """``sim_args`` are extra flags of the embedded ``hddpg sim`` (its --config and --set)."""
        self.cfg = cfg
        self.n_envs = n_envs
        self.connect = list(connect)
        self.listen = list(listen)
        self.embedded = cfg.bridge.embedded and not connect
        self.log_dir = log_dir
        self.sim_args = sim_args
        self.proc: BridgeProcess | None = None
        self.session: Any = None
        self.links: list[SimLink] = []
        self.maze: dict[str, Any] = {}
        self.restarts = 0
        self.discover = cfg.bridge.discover
        self.directory: Any = None
        self.slots: list[SimLink | None] = []
        self.dropped = 0

    def _start_child(self, port: int | None = None) -> None:
        bc = self.cfg.bridge
        self.proc = BridgeProcess(namespace=bc.namespace, envs=self.n_envs, maze=bc.maze, world=bc.world or None,
                                  scenario=self.cfg.run.scenario, port=port, extra_args=self.sim_args,
                                  log_path=self.log_dir / "bridge.log" if self.log_dir else None)
        self.proc.start()

    def open(self) -> list[SimLink | None]:
        """Start the embedded bridge if needed, connect, and fetch the maze; the links per slot
        (``None`` for a slot no discovered bridge fills yet)."""
        if self.discover:
            return self._open_discovered()
        endpoints = self.connect
        if self.embedded:
            self._start_child()
            assert self.proc is not None
            endpoints = [self.proc.endpoint]
        self.session = open_session(make_config(connect=endpoints, listen=self.listen))
        namespaces = keys.env_namespaces(self.cfg.bridge.namespace, self.n_envs)
        self.links = [SimLink(self.session, ns, timeout=self.cfg.bridge.step_timeout) for ns in namespaces]
        self.slots = list(self.links)
        self.maze = self._wait_answering(self.cfg.bridge.fault_timeout or 30.0)
        return self.slots

    def _open_discovered(self) -> list[SimLink | None]:
        self.session = open_session(make_config(connect=self.connect, listen=self.listen))
        self.directory = BridgeDirectory(self.session, self.cfg.bridge.namespace)
        self.slots = [None] * self.n_envs
        deadline = time.monotonic() + (self.cfg.bridge.fault_timeout or 30.0)
        while not any(self.slots):
            self.sync()
            if any(self.slots):
                break
            if time.monotonic() > deadline:
                raise BridgeLost(f"no sim bridge announced itself on {self.directory.pattern} within "
                                 f"{self.cfg.bridge.fault_timeout:.0f} s; start some with 'hddpg sim "
                                 f"--namespace {self.cfg.bridge.namespace or 'sim'}/NAME'")
            time.sleep(0.2)
        first = next(link for link in self.slots if link is not None)
        self.maze = first.query(keys.SIM_MAZE)
        return self.slots

    def sync(self) -> tuple[list[int], list[int]]:
        """Discovery mode: fill free slots with bridges that appeared, empty the slots of those
        that vanished. Returns (filled slots, emptied slots)."""
        if not self.discover:
            return [], []
        _, went = self.directory.changes()  # what came is in ``alive`` now
        emptied = [i for i, link in enumerate(self.slots) if link is not None and link.namespace in went]
        for i in emptied:
            self.drop(i, "its liveliness token vanished")
        filled = []
        taken = {link.namespace for link in self.live_links}
        for ns in sorted(self.directory.alive - taken):
            free = [i for i, link in enumerate(self.slots) if link is None]
            if not free:
                break
            self.slots[free[0]] = SimLink(self.session, ns, timeout=self.cfg.bridge.step_timeout)
            filled.append(free[0])
            log.info("bridge %s joined (slot %d)", ns, free[0])
        return filled, emptied

    def drop(self, slot: int, reason: str) -> None:
        """Discovery mode: stop using the bridge of a slot (it may come back and refill one)."""
        link = self.slots[slot]
        if link is None:
            return
        log.warning("bridge %s dropped (slot %d): %s", link.namespace, slot, reason)
        link.close()
        self.slots[slot] = None
        self.dropped += 1
        if self.directory is not None:
            self.directory.alive.discard(link.namespace)

    def _wait_answering(self, timeout: float) -> dict[str, Any]:
        deadline = time.monotonic() + timeout
        while True:
            try:
                maze = self.links[0].query(keys.SIM_MAZE)
                for link in self.links[1:]:
                    link.query(keys.SIM_STATS)
                return maze
            except LinkError as err:
                if time.monotonic() > deadline:
                    names = ", ".join(link.namespace for link in self.links)
                    raise BridgeLost(f"no sim bridge answers for {names} within {timeout:.0f} s "
                                     f"({err}); start one with 'hddpg sim --envs {self.n_envs}' "
                                     "or drop --connect to use the embedded one") from None
                time.sleep(0.5)

    def recover(self, reason: str) -> None:
        """Bring the bridges back after a fault (restart the embedded child, or wait)."""
        timeout = self.cfg.bridge.fault_timeout
        log.warning("sim bridge fault: %s; %s (up to %.0f s)", reason,
                    "restarting the embedded bridge" if self.embedded else "waiting for it to come back",
                    timeout)
        if self.embedded and self.proc is not None:
            port = self.proc.port
            self.proc.kill()
            deadline = time.monotonic() + max(timeout, 1.0)
            while True:
                try:
                    self._start_child(port)
                    break
                except BridgeStartError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(1.0)
            self.restarts += 1
        self._wait_answering(timeout)
        for link in self.links:
            link.drain()
        log.warning("sim bridge back; in-flight episodes are dropped and restarted")

    @property
    def live_links(self) -> list[SimLink]:
        """The links in use: every fixed one, or those of the slots discovered bridges fill."""
        return [link for link in self.slots if link is not None]

    def stats(self) -> dict[str, float]:
        """Simulation and publication seconds the bridges report, summed over environments."""
        total = {"sim_seconds": 0.0, "publish_seconds": 0.0}
        for link in self.live_links:
            try:
                s = link.query(keys.SIM_STATS)
            except LinkError:
                continue
            for k in total:
                total[k] += float(s.get(k, 0.0))
        return {k: round(v, 3) for k, v in total.items()}

    def close(self) -> None:
        """Close links, the session and the embedded child."""
        for link in self.live_links:
            link.close()
        if self.directory is not None:
            self.directory.close()
        if self.session is not None:
            self.session.close()
        if self.proc is not None:
            self.proc.stop()
