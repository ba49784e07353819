"""MJCF of a world's scene: the floor, the walls as boxes, and the Waffle included from
``assets/turtlebot3_waffle.xml``. ``hddpg sim --export-mjcf DIR`` writes both files so a person
can open the scene in MuJoCo's viewer (``python -m mujoco.viewer --mjcf DIR/scene.xml``)."""

from __future__ import annotations

from pathlib import Path

import mujoco

from hddpg.world import World
from sim_bridge.config import SimConfig
from sim_bridge.maze import Maze
from sim_bridge.walls import WallBoxes, slots_xml

ROBOT_FILE = "turtlebot3_waffle.xml"
ROBOT_XML = (Path(__file__).parent / "assets" / ROBOT_FILE).read_text()


def maze_walls_xml(maze: Maze, config: SimConfig) -> str:
    """One box per straight wall run of ``maze``, ``walls.thickness`` thick."""
    t, hgt = config.walls.thickness, config.walls.height
    walls = []
    for k, (x0, y0, x1, y1) in enumerate(maze.wall_segments()):
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        sx = abs(x1 - x0) / 2 + t / 2
        sy = abs(y1 - y0) / 2 + t / 2
        walls.append(f'    <geom name="wall_{k}" class="wall" pos="{cx:.4f} {cy:.4f} {hgt / 2:.4f}" '
                     f'size="{sx:.4f} {sy:.4f} {hgt / 2:.4f}"/>')
    return "\n".join(walls)


def scene_xml(world: World, config: SimConfig, *, slots: int = 0) -> str:
    """The scene MJCF of ``world`` (it includes the robot file by name): a maze's wall runs, or a
    grid world's merged boxes (:mod:`sim_bridge.walls`), or that many parked wall ``slots`` the
    physics moves to the walls near the robot."""
    if world.maze is not None:
        walls = maze_walls_xml(world.maze, config)
    elif slots:
        walls = slots_xml(slots, world.origin[2])
    else:
        walls = WallBoxes(world).geoms_xml(config.walls.height)
    x_min, x_max, y_min, y_max = world.bounds
    half = max(x_max - x_min, y_max - y_min) / 2 + 1
    cx, cy = (x_min + x_max) / 2, (y_min + y_max) / 2
    targets = "\n".join(
        f'    <site name="target_{name}" pos="{x:.4f} {y:.4f} 0.01" size="0.1 0.005" type="cylinder" '
        f'rgba="0.9 0.2 0.2 0.6"/>' for name, (x, y) in world.targets.items())
    floor = "" if world.maze is not None or (cx, cy) == (0.0, 0.0) else f' pos="{cx:.4f} {cy:.4f} 0"'
    return f"""<mujoco model="maze_{world.name}">
  <include file="{ROBOT_FILE}"/>
  <option timestep="{config.physics.timestep}" integrator="implicitfast"/>
  <visual><global offwidth="1280" offheight="960"/></visual>
  <default>
    <default class="wall">
      <geom type="box" group="0" contype="2" conaffinity="0" rgba="0.75 0.72 0.65 1"/>
    </default>
  </default>
  <worldbody>
    <light pos="{cx:.4f} {cy:.4f} 8" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane"{floor} size="{half:.2f} {half:.2f} 0.05" group="2" contype="1" conaffinity="0"
          rgba="0.35 0.4 0.45 1"/>
{walls}
{targets}
  </worldbody>
</mujoco>
"""


LAGGED_SERVOS = ("forward", "yaw_rate")
"""The base servos that get a first-order filter when the command response lags."""


def build_model(world: World, config: SimConfig, *, lagged: bool = False, slots: int = 0) -> mujoco.MjModel:
    """Compile the scene of ``world`` with the Waffle; ``lagged`` puts MuJoCo's exact first-order
    filter (time constant ``actuator_dynprm[i, 0]``, 0 = none) before the forward and yaw-rate
    servos, stepped before the force so that a time constant of 0 is the unfiltered servo.
    A grid world's physics holds ``slots`` wall slots (:class:`sim_bridge.walls.WallWindow` moves
    them), so its midphase, which would keep the slots' compiled places, is off."""
    assets = {ROBOT_FILE: ROBOT_XML.encode()}
    xml = scene_xml(world, config, slots=slots)
    if not lagged:
        model = mujoco.MjModel.from_xml_string(xml, assets)
    else:
        spec = mujoco.MjSpec.from_string(xml, include=assets)
        for name in LAGGED_SERVOS:
            servo = spec.actuator(name)
            servo.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
            servo.dynprm[0] = 0.0
            servo.actearly = 1
        model = spec.compile()
    if slots:
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_MIDPHASE
    return model


def export_mjcf(world: World, config: SimConfig, directory: str | Path) -> Path:
    """Write ``scene.xml`` and the robot file into ``directory``; return the scene's path."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    (out / ROBOT_FILE).write_text(ROBOT_XML)
    scene = out / "scene.xml"
    scene.write_text(scene_xml(world, config))
    return scene
