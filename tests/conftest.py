"""Shared fixtures: real sim bridges in child processes, real Zenoh sessions on loopback.

Every bridge listens on a port of its own and every session has multicast scouting off.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Iterator

import pytest
import zenoh

sys.path.insert(0, str(Path(__file__).parent))

from hddpg.zenoh_link import make_config, open_session  # noqa: E402
from sim_bridge.process import BridgeProcess  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
# The real TurtleBot3 recordings ship in the project (their licence and origin are in
# tests/data/real_tb3/PROVENANCE.md); a non-empty HDDPG_REAL_TB3 points at another copy.
SHIPPED_BAGS = REPO / "tests" / "data" / "real_tb3"
REAL_BAGS = Path(os.environ.get("HDDPG_REAL_TB3") or SHIPPED_BAGS)
REAL_BAG_DIRS = sorted(REAL_BAGS.glob("sesasr_*"))


@pytest.fixture(scope="module")
def bridge() -> Iterator[BridgeProcess]:
    """One lockstep bridge (namespace ``sim``, scenario 1) for a test module."""
    with BridgeProcess() as proc:
        yield proc


@pytest.fixture()
def session(bridge: BridgeProcess) -> Iterator[zenoh.Session]:
    """A peer session connected to the module's bridge; closed explicitly."""
    s = open_session(make_config(connect=[bridge.endpoint]))
    yield s
    s.close()


def connect(endpoint: str) -> zenoh.Session:
    """A peer session connected to ``endpoint`` (caller closes it)."""
    return open_session(make_config(connect=[endpoint]))
