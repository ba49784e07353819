"""``gymnasium.make`` of the registered ids: each starts its own bridge, passes check_env, and
its bridge child exits on close."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import trainer.runtime.gym_envs  # noqa: F401  (registers the ids)


def test_the_flat_env_runs_scenario_2_and_its_bridge_exits_on_close():
    env = gym.make("hddpg/MazeNav-v0", scenario=2, max_steps=30)
    bridge = env.unwrapped._bridge
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, info = env.reset(seed=1)
        assert obs.shape == (16,) and info["episode"]["goal"] == [-2.5, 4.5]
        _, reward, terminated, truncated, _ = env.step(np.array([0.2, 0.0], np.float32))
        assert isinstance(reward, float) and not (terminated or truncated)
    finally:
        env.close()
    assert bridge.proc.returncode == 0 and not bridge.alive


def test_the_hierarchical_env_takes_a_subgoal_and_a_velocity():
    env = gym.make("trainer.runtime.gym_envs:hddpg/MazeNavHierarchical-v0", scenario=2, max_steps=30)
    bridge = env.unwrapped._bridge
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, _ = env.reset(seed=2)
        assert obs["high"].tolist() == pytest.approx([0.5, 0.5, -2.5, 4.5], abs=0.11)
        far = {"subgoal": np.array([4.0, 4.0], np.float32), "velocity": np.array([0.2, 0.0], np.float32)}
        obs, _, _, _, info = env.step(far)
        x, y = obs["high"][:2]
        sg = info["subgoal"]
        assert np.hypot(sg[0] - 0.5, sg[1] - 0.5) == pytest.approx(1.0, abs=0.15)  # clipped to 1 m
        assert obs["low"][-3] == pytest.approx(np.hypot(sg[0] - x, sg[1] - y), abs=1e-4)  # distance to it
        assert isinstance(info["low_reward"], float) and info["subgoal_reached"] is False
    finally:
        env.close()
    assert not bridge.alive


def test_the_training_guides_gymnasium_snippet_runs_as_written():
    import re
    import subprocess
    import sys

    from conftest import REPO

    guide = (REPO / "docs" / "training.md").read_text()
    (snippet,) = [b for b in re.findall(r"```python\n(.*?)```", guide, re.S) if "gym.make" in b]
    r = subprocess.run([sys.executable, "-c", snippet], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert r.returncode == 0, r.stderr
