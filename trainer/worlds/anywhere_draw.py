"""The draw of starts and goals ``run.anywhere`` asks for: a cell maze's cells
(:class:`trainer.worlds.episode_draw.MazeDraw`), a world's free space in metres
(:class:`trainer.worlds.world_draw.WorldDraw`), or a schedule of generated worlds
(:class:`trainer.worlds.world_schedule.WorldsDraw`)."""

from __future__ import annotations

from hddpg.errors import ConfigError
from trainer.config import TrainConfig
from trainer.worlds.episode_draw import MazeDraw
from trainer.worlds.world_draw import WorldDraw
from trainer.worlds.world_schedule import WorldsDraw, training_draw
from trainer.worlds.world_source import training_world


def anywhere_draw(cfg: TrainConfig) -> MazeDraw | WorldDraw | WorldsDraw | None:
    """The draw ``run.anywhere`` asks for (None when off), over the training's world: a cell maze's
    cells as every maze-wide run drew them, unless ``run.anywhere_max_distance`` is set; any other
    world's free space (:class:`trainer.worlds.world_draw.WorldDraw`), bounded in metres; with ``run.worlds``
    the schedule of generated worlds (:class:`trainer.worlds.world_schedule.WorldsDraw`)."""
    if not cfg.run.anywhere:
        return None
    if cfg.run.worlds:
        return training_draw(cfg)

    run, world = cfg.run, training_world(cfg)
    target = None
    if run.anywhere_to_target:
        target = tuple(run.goal) if run.goal else world.scenario_goal(run.scenario)
    if world.maze is not None and not run.anywhere_max_distance:
        return MazeDraw(world.maze, max_cells=run.anywhere_max_cells, steps_per_move=run.anywhere_steps_per_move,
                        max_steps=run.max_steps, target=target, frontier=run.anywhere_frontier,
                        named=run.anywhere_targets)
    cells = [k for k in ("anywhere_max_cells", "anywhere_steps_per_move") if getattr(run, k)]
    if cells:
        raise ConfigError(f"run.{cells[0]} counts cell moves of a maze; world '{world.name}' is drawn in metres: "
                          "set run.anywhere_max_distance and run.anywhere_steps_per_metre instead")
    return WorldDraw(world, max_distance=run.anywhere_max_distance, step=run.anywhere_grow_distance,
                     steps_per_metre=run.anywhere_steps_per_metre, max_steps=run.max_steps, target=target,
                     frontier=run.anywhere_frontier, named=run.anywhere_targets)
