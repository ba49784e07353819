"""``hddpg bench sim``: its figures, and the CPU accounting behind ``zenoh_cpu_ratio``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from benches.sim import _busiest_thread, _thread_cpu

needs_proc = pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads /proc/<pid>/task")


@needs_proc
def test_the_busiest_thread_is_the_one_that_worked():
    before = _thread_cpu(os.getpid())
    start = time.thread_time()
    while time.thread_time() - start < 0.2:
        pass
    assert _busiest_thread(before, _thread_cpu(os.getpid())) >= 0.1


@needs_proc
def test_bench_sim_reports_rates_and_cpu_per_step():
    out = subprocess.run([sys.executable, "-m", "hddpg", "bench", "sim", "--steps", "1000", "--rounds", "1",
                          "--envs", "2", "--json"], capture_output=True, text=True, timeout=300, check=True)
    figures = json.loads(out.stdout.strip().splitlines()[-1])
    assert figures["env_steps_per_s_zenoh"] > 0 and figures["envs_over_zenoh"] == 2
    assert figures["inproc_cpu_us_per_step"] > 0 and figures["bridge_loop_cpu_us_per_step"] > 0
    assert figures["zenoh_cpu_ratio"] == pytest.approx(
        figures["inproc_cpu_us_per_step"] / figures["bridge_loop_cpu_us_per_step"], rel=0.05)
