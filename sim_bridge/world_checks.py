"""What any world needs, checked: room for the robot at the start and at every target, each target
reachable from the start by a path wide enough for the robot, and the narrow passages on the way.

``hddpg sim --check`` prints these for every world; the paper maze's own constraints (SPEC
section 2, :mod:`sim_bridge.maze_checks`) are added for the maze named ``paper``.
"""

from __future__ import annotations

from hddpg.world import World
from sim_bridge.free_space import FreeSpace, Passage
from sim_bridge.maze_checks import Check


def world_checks(world: World, space: FreeSpace | None = None) -> tuple[list[Check], list[Passage]]:
    """The checks of ``world`` and its narrow passages (:class:`sim_bridge.free_space.FreeSpace`)."""
    space = space or FreeSpace(world)
    need = space.radius + space.margin
    checks = []
    points = ([("start", world.start[:2])] if world.start is not None else []) + list(world.targets.items())
    for name, point in points:
        clear = space.clearance_at(point)
        checks.append(Check(f"{name} in free space with the robot's clearance", clear >= need,
                            f"({point[0]:.3f}, {point[1]:.3f}): {clear:.3f} m from the nearest wall, "
                            f"needs {need:.3f} m (robot radius {space.radius:.3f} + margin {space.margin:.3f})"))
    if world.start is None:
        checks.append(Check("a start pose", False, "the world has none (give --start X,Y,YAW)"))
    elif not world.targets:
        checks.append(Check("targets reachable from the start", True,
                            "no targets (goals come on goal_pose or are drawn by each reset)"))
    else:
        cut = [t for t, p in world.targets.items() if not space.reachable(world.start[:2], p)]
        checks.append(Check("targets reachable from the start", not cut,
                            f"a path {2 * space.radius:.3f} m wide reaches "
                            + (", ".join(world.targets) if not cut else
                               f"{', '.join(t for t in world.targets if t not in cut) or 'none'}; "
                               f"not {', '.join(cut)}")))
    passages = space.narrow_passages()
    listed = ", ".join(f"({p.x:.2f}, {p.y:.2f}) {p.width:.2f} m" for p in passages[:8])
    more = f" and {len(passages) - 8} more" if len(passages) > 8 else ""
    checks.append(Check("narrow passages (free width below footprint + margin)", True,
                        f"{len(passages)}: {listed}{more}" if passages else
                        f"none narrower than {2 * need:.3f} m"))
    return checks, passages
