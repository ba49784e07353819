"""The draw of starts and goals ``anywhere.enabled`` asks for: a cell maze's cells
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
    """The draw ``anywhere.enabled`` asks for (None when off), over the training's world: a cell maze's
    cells as every maze-wide run drew them, unless ``anywhere.max_distance`` is set; any other
    world's free space (:class:`trainer.worlds.world_draw.WorldDraw`), bounded in metres; with ``run.worlds``
    the schedule of generated worlds (:class:`trainer.worlds.world_schedule.WorldsDraw`)."""
    if not cfg.anywhere.enabled:
        return None
    if cfg.run.worlds:
        return training_draw(cfg)

    run, aw, world = cfg.run, cfg.anywhere, training_world(cfg)
    target = None
    if aw.to_target:
        target = tuple(run.goal) if run.goal else world.scenario_goal(run.scenario)
    if world.maze is not None and not aw.max_distance:
        return MazeDraw(world.maze, max_cells=aw.max_cells, steps_per_move=aw.steps_per_move,
                        max_steps=run.max_steps, target=target, named=aw.targets)
    cells = [k for k in ("max_cells", "steps_per_move") if getattr(aw, k)]
    if cells:
        raise ConfigError(f"anywhere.{cells[0]} counts cell moves of a maze; world '{world.name}' is drawn in metres: "
                          "set anywhere.max_distance and anywhere.steps_per_metre instead")
    return WorldDraw(world, max_distance=aw.max_distance, step=aw.grow_distance,
                     steps_per_metre=aw.steps_per_metre, max_steps=run.max_steps, target=target,
                     named=aw.targets)
