"""The trainer against real sim bridges: the Gymnasium environment, smoke runs of every
algorithm, checkpoints and resume after a kill, bridge faults, bad configs, evaluation."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from conftest import connect
from hddpg.sim_link import SimLink
from trainer.runtime.checkpoint import read_episodes
from waiting import wait_until


def _hddpg(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hddpg", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_gymnasium_env_passes_check_env(bridge):
    from gymnasium.utils.env_checker import check_env

    from trainer.runtime.env import MazeNavEnv

    s = connect(bridge.endpoint)
    link = SimLink(s, "sim")
    try:
        env = MazeNavEnv(link, scenario=1, max_steps=50)
        check_env(env, skip_render_check=True)
        obs, info = env.reset(seed=3)
        assert obs.shape == (16,) and info["episode"]["goal"] == [-2.5, 2.5]
        obs2, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert isinstance(reward, float) and not truncated
        assert env.frame.prev_action == pytest.approx(tuple(info["action"]))
    finally:
        link.close()
        s.close()


def test_flat_reward_is_the_progress_score(bridge):
    from trainer.runtime.env import MazeNavEnv

    s = connect(bridge.endpoint)
    link = SimLink(s, "sim")
    try:
        env = MazeNavEnv(link, scenario=1)
        env.reset()
        # facing +x, S1 lies at (-2.5, 2.5): driving forward moves away from it
        _, reward, *_ = env.step([0.2, 0.0])
        assert reward == -8
        env.reset(options={"start": [0.5, 0.5, 2.5]})  # facing up-left, toward S1
        _, reward, *_ = env.step([0.2, 0.0])
        _, reward, *_ = env.step([0.2, 0.0])
        assert 0 < reward <= 20 * 0.04 + 1e-6
    finally:
        link.close()
        s.close()


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["hddpg", "ddpg", "d4pg", "td3"])
def test_each_algorithm_trains_a_few_episodes_against_a_real_bridge(tmp_path: Path, algo):
    out = tmp_path / algo
    r = _hddpg("train", "--algo", algo, "--scenario", "1", "--episodes", "4", "--max-steps", "120",
               "--set", "learn.batch_size=32", "--out", str(out), "--quiet", "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.splitlines()[-1])
    assert summary["trials"][0]["episodes"] == 4 and summary["trials"][0]["updates"] > 0
    episodes = read_episodes(out / "trial_0" / "episodes.jsonl")
    assert [e["episode"] for e in episodes] == [1, 2, 3, 4]
    fields = {"episode", "steps", "return", "score", "success", "collision", "timeout", "train_sr",
              "wall_time", "path_length"}
    assert fields <= set(episodes[0])
    assert any(k.startswith("sigma") for k in episodes[0])
    assert (out / "trial_0" / "checkpoint.pt").is_file() and (out / "config.yaml").is_file()


@pytest.mark.slow
def test_a_killed_run_resumes_from_its_last_checkpoint(tmp_path: Path):
    out = tmp_path / "run"
    args = [sys.executable, "-m", "hddpg", "train", "--algo", "hddpg", "--episodes", "12",
            "--max-steps", "60", "--set", "run.checkpoint_every=3", "--set", "learn.batch_size=32",
            "--out", str(out), "--quiet"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    log = out / "trial_0" / "episodes.jsonl"
    wait_until(lambda: log.exists() and len(read_episodes(log)) >= 7, "7 episodes logged", timeout=240)
    os.killpg(proc.pid, signal.SIGKILL)  # the trainer and its bridge, mid-episode
    proc.wait()
    from trainer.runtime.checkpoint import load_checkpoint
    saved = load_checkpoint(out / "trial_0" / "checkpoint.pt")["progress"]["episodes"]
    # How far past episode 7 the kill lands depends on the machine's load; whatever it is, the
    # checkpoint is the last multiple of 3 written (an episode is logged, then checkpointed).
    logged = len(read_episodes(log))
    assert saved % 3 == 0 and 6 <= saved and logged - 3 <= saved <= logged < 12, (saved, logged)
    r = _hddpg("train", "--resume", str(out), "--quiet", "--json")
    assert r.returncode == 0, r.stderr
    episodes = read_episodes(log)
    assert [e["episode"] for e in episodes] == list(range(1, 13))
    assert json.loads(r.stdout.splitlines()[-1])["trials"][0]["episodes"] == 12


def test_a_wall_time_budget_ends_the_trial_with_its_checkpoint_and_summary(tmp_path: Path):
    out = tmp_path / "run"
    r = _hddpg("train", "--episodes", "1000", "--max-steps", "60", "--set", "run.wall_budget_min=0.002",
               "--out", str(out), "--quiet", "--json")
    assert r.returncode == 0, r.stderr
    assert "wall-time budget of 0.002 min spent" in r.stderr
    trial = json.loads(r.stdout.splitlines()[-1])["trials"][0]
    assert trial["episodes"] < 1000  # 60 000 steps cannot fit in 0.12 s
    assert (out / "trial_0" / "checkpoint.pt").is_file() and (out / "trial_0" / "summary.json").is_file()


def test_bad_config_fails_at_start_naming_key_value_and_allowed(tmp_path: Path):
    r = _hddpg("train", "--set", "learn.gamma=1.5", "--out", str(tmp_path / "x"), timeout=60)
    assert r.returncode == 2
    assert "config key 'learn.gamma': 1.5 is not allowed: must be <= 1.0" in r.stderr
    r = _hddpg("train", "--set", "run.algo=sac", "--out", str(tmp_path / "y"), timeout=60)
    assert "must be one of 'hddpg', 'ddpg', 'd4pg'" in r.stderr


def test_an_existing_run_is_never_overwritten(tmp_path: Path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text("run: {algo: hddpg}\n")
    r = _hddpg("train", "--episodes", "1", "--out", str(run), timeout=60)
    assert r.returncode == 2 and f"--resume {run}" in r.stderr
    r = _hddpg("train", "--resume", str(run), "--episodes", "5", timeout=60)
    assert r.returncode == 2 and "--episodes cannot change it" in r.stderr
    assert (run / "config.yaml").read_text() == "run: {algo: hddpg}\n"


def test_bridge_fault_is_reported_and_the_embedded_bridge_restarted(tmp_path: Path):
    from trainer.runtime.bridges import Bridges
    from trainer.config import TrainConfig

    cfg = TrainConfig()
    cfg.bridge.step_timeout = 1.0
    cfg.bridge.fault_timeout = 30.0
    bridges = Bridges(cfg, n_envs=1, connect=[], listen=[], log_dir=tmp_path)
    try:
        (link,) = bridges.open()
        link.reset({})
        link.step(0.1, 0.0)
        bridges.proc.kill()
        from hddpg.sim_link import LinkTimeout
        with pytest.raises(LinkTimeout, match="no scan within 1.0 s"):
            link.step(0.1, 0.0)
        bridges.recover("test")
        assert bridges.restarts == 1
        msg = link.reset({})
        assert msg.odom.x == pytest.approx(0.5)
        assert link.step(0.2, 0.0).odom.x > 0.5
    finally:
        bridges.close()


def test_connecting_to_no_bridge_fails_clearly(tmp_path: Path):
    from hddpg.zenoh_link import free_port
    r = _hddpg("train", "--connect", f"tcp/127.0.0.1:{free_port()}", "--set", "bridge.fault_timeout=2",
               "--episodes", "1", "--out", str(tmp_path / "z"), "--quiet", timeout=60)
    assert r.returncode == 2
    assert "no sim bridge answers for sim within 2 s" in r.stderr


@pytest.mark.slow
def test_evaluate_reports_the_metrics(tmp_path: Path):
    out = tmp_path / "run"
    r = _hddpg("train", "--algo", "hddpg", "--episodes", "2", "--max-steps", "40", "--set",
               "learn.batch_size=32", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    log = tmp_path / "episodes.jsonl"
    evaluate = ("evaluate", "--checkpoint", str(out / "trial_0" / "checkpoint.pt"), "--episodes", "3",
                "--seed", "5", "--episodes-out", str(log), "--json")
    r = _hddpg(*evaluate)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["episodes"] == 3 and 0.0 <= result["eval_sr"] <= 1.0
    for key in ("as", "mean_episode_length", "collisions", "timeouts"):
        assert key in result
    assert result["collisions"] + result["timeouts"] + round(result["eval_sr"] * 3) == 3
    assert "3/3" in r.stderr  # the progress bar went to stderr, the JSON alone to stdout
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    assert [line["seed"] for line in lines] == [5, 6, 7]
    assert sum(line["event"] == "goal" for line in lines) == round(result["eval_sr"] * 3)
    assert abs(sum(line["spl"] for line in lines) / 3 - result["spl"]) < 1e-3
    again = _hddpg(*evaluate)
    assert again.returncode != 0 and "already exists; pass --force" in again.stderr


def test_plot_writes_curves(tmp_path: Path):
    trial = tmp_path / "run" / "trial_0"
    trial.mkdir(parents=True)
    (tmp_path / "run" / "config.yaml").write_text(yaml.safe_dump({"run": {"algo": "hddpg", "scenario": 1}}))
    lines = [json.dumps({"episode": k + 1, "score": float(k), "success": k % 2 == 0}) for k in range(30)]
    (trial / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    r = _hddpg("plot", str(tmp_path / "run"), "--out", str(tmp_path / "c.png"), "--json", timeout=60)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}").exists() and "Z" not in Path(f"/proc/{pid}/stat").read_text().split()[2]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_stopped_trainer_leaves_no_bridge_behind(tmp_path: Path, sig):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "hddpg", "train", "--episodes", "50", "--max-steps", "30",
                             "--out", str(out), "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    log = out / "trial_0" / "episodes.jsonl"
    wait_until(lambda: log.exists() and read_episodes(log), "a first episode logged", timeout=120)
    bridges = _children(proc.pid)
    assert bridges, "the trainer started no bridge"
    proc.send_signal(sig)
    proc.wait(30)
    wait_until(lambda: not any(_alive(b) for b in bridges), f"the trainer's bridges {bridges} to end", timeout=10)


@pytest.mark.slow
def test_bench_paper_writes_the_tables_and_curves_and_keeps_finished_trials(tmp_path: Path):
    def paper(trials: int, *extra: str) -> list[str]:
        return [sys.executable, "-m", "hddpg", "bench", "paper", "--scenarios", "1", "--algos", "ddpg", "hddpg",
                "--trials", str(trials), "--episodes", "2", "--set", "run.max_steps=20", "--eval-episodes", "2",
                "--out", str(tmp_path / "runs"), "--results", str(tmp_path / "docs" / "results.md"), "--json",
                *extra]

    cmd = paper(1)
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr[-2000:]
    page = (tmp_path / "docs" / "results.md").read_text()
    assert "## Scenario 1" in page and "| DDPG | SR |" in page and "| HDDPG | eval_sr |" in page
    assert "89.9%" in page  # the paper's own HDDPG SR beside ours
    assert (tmp_path / "docs" / "curves_s1.png").stat().st_size > 10_000
    trials = json.loads(first.stdout)["trials"]
    assert [(t["algo"], t["episodes"]) for t in trials] == [("ddpg", 2), ("hddpg", 2)]
    done = tmp_path / "runs" / "s1" / "hddpg" / "trial_0" / "result.json"
    stamp = done.stat().st_mtime_ns
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and json.loads(again.stdout)["trials"] == trials
    assert done.stat().st_mtime_ns == stamp  # finished trials are kept, not run again
    report = subprocess.run(paper(2, "--report-only"), capture_output=True, text=True, timeout=120)
    assert report.returncode == 0, report.stderr[-2000:]
    assert json.loads(report.stdout)["missing"] == ["s1 ddpg trial 2", "s1 hddpg trial 2"]
    assert not (tmp_path / "runs" / "s1" / "ddpg" / "trial_1").exists()  # nothing was trained
    assert "Not run yet: s1 ddpg trial 2, s1 hddpg trial 2." in (tmp_path / "docs" / "results.md").read_text()
    started = tmp_path / "runs" / "s1" / "ddpg" / "trial_1"  # a trial stopped before its end: a log, no summary
    started.mkdir()
    shutil.copy(tmp_path / "runs" / "s1" / "ddpg" / "trial_0" / "episodes.jsonl", started / "episodes.jsonl")
    report = subprocess.run(paper(2, "--report-only"), capture_output=True, text=True, timeout=120)
    assert report.returncode == 0, report.stderr[-2000:]
    assert json.loads(report.stdout)["in_progress"] == {"s1 ddpg trial 2": 2}
    page = (tmp_path / "docs" / "results.md").read_text()
    assert "Not run yet: s1 hddpg trial 2." in page and "s1 ddpg trial 2 (2 episodes logged)" in page
    assert not (started / "summary.json").exists()  # nothing was trained


def test_bench_paper_trains_trial_k_as_trial_k_with_seed_k(tmp_path: Path):
    cmd = [sys.executable, "-m", "hddpg", "bench", "paper", "--scenarios", "1", "--algos", "ddpg", "--trials", "2",
           "--episodes", "1", "--set", "run.max_steps=10", "--eval-episodes", "1", "--out", str(tmp_path / "runs"),
           "--results", str(tmp_path / "results.md"), "--quiet", "--json"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    for k in (0, 1):
        summary = json.loads((tmp_path / "runs" / "s1" / "ddpg" / f"trial_{k}" / "summary.json").read_text())
        assert (summary["trial"], summary["seed"]) == (k, k)


def test_bench_paper_keeps_compact_results_that_a_new_machine_reports_from(tmp_path: Path):
    """--keep DIR: the finished trials' compact results, committed, are enough for another clone
    to build the page (and to skip those trials) without the run folders."""
    def paper(out: Path, *extra: str) -> list[str]:
        return [sys.executable, "-m", "hddpg", "bench", "paper", "--scenarios", "1", "--algos", "ddpg",
                "--trials", "1", "--episodes", "2", "--eval-episodes", "2", "--set", "run.max_steps=15",
                "--set", "learn.batch_size=16", "--out", str(out), "--keep", str(tmp_path / "kept"),
                "--results", str(tmp_path / "docs" / "results.md"), "--quiet", "--json", *extra]

    first = subprocess.run(paper(tmp_path / "runs"), capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr[-2000:]
    kept = tmp_path / "kept" / "s1" / "ddpg"
    assert {p.name for p in (kept / "trial_0").iterdir()} >= {"result.json", "summary.json", "episodes.jsonl"}
    assert (kept / "config.yaml").is_file() and not list(kept.rglob("*.pt"))
    (tmp_path / "docs" / "results.md").unlink()
    elsewhere = subprocess.run(paper(tmp_path / "other_machine", "--report-only"), capture_output=True, text=True,
                               timeout=120)
    assert elsewhere.returncode == 0, elsewhere.stderr[-2000:]
    assert json.loads(elsewhere.stdout)["trials"] == json.loads(first.stdout)["trials"]
    assert "| DDPG | SR |" in (tmp_path / "docs" / "results.md").read_text()
    assert (tmp_path / "docs" / "curves_s1.png").stat().st_size > 10_000
    assert not (tmp_path / "other_machine").exists()  # nothing was trained there


def test_a_run_may_start_from_another_runs_networks(tmp_path):
    """run.init_from: the networks (and their targets) of a checkpoint, with fresh buffers and
    counters; another algorithm's checkpoint, or other network shapes, are refused by name."""
    import torch

    from hddpg.config import load, to_dict
    from trainer.algos.agent import make_agent
    from trainer.runtime.checkpoint import CheckpointError, save_atomic
    from trainer.training.warm_start import warm_start
    from trainer.config import TrainConfig, config_file
    from trainer.training.runner import Progress

    ws = [-4.7, 4.7, -4.7, 4.7]

    def saved(algo: str, overrides: list[str], path):
        cfg = load(TrainConfig, [config_file(algo, 1)], overrides)
        agent = make_agent(cfg, 1, 0, ws)
        with torch.no_grad():
            for module in agent.policies().values():
                for p in module.parameters():
                    p.add_(1.0)
        save_atomic({"agent": agent.state_dict(), "progress": Progress().__dict__, "config": to_dict(cfg),
                     "workspace": ws, "goal": [-2.5, 2.5], "maze": "paper"}, path)
        return agent

    source = saved("hddpg", [], tmp_path / "hddpg.pt")
    fresh = make_agent(load(TrainConfig, [config_file("hddpg", 3)], []), 1, 7, ws)
    warm_start(fresh, tmp_path / "hddpg.pt")
    for name in ("low", "high"):
        for mine, theirs in zip(getattr(fresh, name).state_dict()["actor"].values(),
                                getattr(source, name).state_dict()["actor"].values()):
            assert torch.equal(mine, theirs)
    assert len(fresh.low_buffer) == 0 and fresh.updates == 0
    saved("ddpg", [], tmp_path / "ddpg.pt")
    with pytest.raises(CheckpointError, match="a ddpg checkpoint cannot start a hddpg run"):
        warm_start(fresh, tmp_path / "ddpg.pt")
    featured = make_agent(load(TrainConfig, [config_file("hddpg", 3)], ["hierarchy.position_features=4"]), 1, 0, ws)
    with pytest.raises(CheckpointError, match="do not fit this run's config"):
        warm_start(featured, tmp_path / "hddpg.pt")
    warm_start(featured, tmp_path / "hddpg.pt", "low")  # run.init_levels: low takes the low level alone
    for mine, theirs in zip(featured.low.state_dict()["actor"].values(), source.low.state_dict()["actor"].values()):
        assert torch.equal(mine, theirs)
    assert featured.high.actor.features.out_dim != source.high.actor.features.out_dim
    flat = make_agent(load(TrainConfig, [config_file("ddpg", 1)], []), 1, 0, ws)
    with pytest.raises(CheckpointError, match="a ddpg run has none"):
        warm_start(flat, tmp_path / "ddpg.pt", "low")


def test_the_progress_bar_names_what_a_trial_trains_for():
    from hddpg.config import load
    from trainer.config import TrainConfig
    from trainer.training.runner import task_name

    assert task_name(load(TrainConfig, overrides=["run.scenario=2"])) == "s2"
    assert task_name(load(TrainConfig, overrides=["anywhere.enabled=true"])) == "pairs"
    assert task_name(load(TrainConfig, overrides=["run.worlds=[maze, rooms]"])) == "worlds"
