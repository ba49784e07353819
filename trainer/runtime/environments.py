"""The environments of a run: one :class:`trainer.runtime.env.MazeNavEnv` per bridge link, with the
run's scenario (or goal), episode limits, domain randomisation and start/goal draw; training,
evaluation, periodic evaluation and tours build theirs here."""

from __future__ import annotations

from typing import Any

from trainer.config import TrainConfig
from trainer.runtime.env import MazeNavEnv
from trainer.runtime.randomization import from_config as realism_draw
from trainer.worlds.anywhere_draw import anywhere_draw
from trainer.worlds.episode_draw import MazeDraw
from trainer.worlds.world_draw import WorldDraw


def make_env(cfg: TrainConfig, link: Any, *, jitter: tuple[float, float], max_steps: int | None,
             draw: MazeDraw | WorldDraw | None = None) -> MazeNavEnv:
    """The flat-task environment of a link, with the run's scenario (or goal) and limits;
    ``max_steps`` None leaves the episode length to the scenario; ``draw`` a start and goal
    draw shared with other environments (default: the config's own, ``anywhere:``)."""
    goal = {"goal": list(cfg.run.goal)} if cfg.run.goal else None
    return MazeNavEnv(link, scenario=cfg.run.scenario, max_steps=max_steps, spec=cfg.obs.spec(),
                      task=cfg.task_spec(), start_jitter_xy=jitter[0], start_jitter_yaw=jitter[1], options=goal,
                      realism=realism_draw(cfg.realism), anywhere=draw or anywhere_draw(cfg),
                      guard=cfg.task.guard())


def make_envs(cfg: TrainConfig, links: list, *, jitter: tuple[float, float],
              max_steps: int | None, draw: MazeDraw | WorldDraw | None = None) -> list[MazeNavEnv | None]:
    """Environments over the links (``None`` stays ``None``: an empty discovery slot)."""
    return [None if link is None else make_env(cfg, link, jitter=jitter, max_steps=max_steps, draw=draw)
            for link in links]
