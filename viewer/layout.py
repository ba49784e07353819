"""The Foxglove layout of a viewed namespace (``hddpg view --layout FILE``; the one for the default
sim is ``docs/foxglove_layout.json``): a 3D panel looking down on the maze (frame ``map``) with
the robot's frames, the lidar, the goal and the subgoals; speed and yaw rate plotted; the server's status and the sim's
events as raw messages. Built with the foxglove-sdk's own layout types."""

from __future__ import annotations

import json
from pathlib import Path

import foxglove.layouts as fl

from hddpg import keys
from hddpg.overwrite import atomic_output, refuse_existing
from policy_server.recording import topic_of

SCAN_COLOUR = "#ff7f0e"


def layout(namespace: str) -> str:
    """The layout JSON whose topics are those of ``namespace``."""
    def topic(name: str) -> str:
        return topic_of(keys.join(namespace, name))

    three_d = fl.ThreeDeePanel(title="maze", config=fl.ThreeDeeConfig(
        follow_tf="map", follow_mode="follow-none",
        camera_state=fl.ThreeDeeCameraState(distance=13.0, perspective=False, phi=0.0, theta_offset=90.0,
                                            target=(0.0, 0.0, 0.0)),
        topics={
            topic("map"): fl.BaseRendererRosOccupancyGridTopicSettings(visible=True, color_mode="map", alpha=0.9),
            topic("scan"): fl.BaseRendererLaserScanTopicSettings(visible=True, point_size=4, color_mode="flat",
                                                                 flat_color=SCAN_COLOUR),
            topic(keys.POLICY_MARKERS): fl.BaseRendererRosMarkerTopicSettings(visible=True),
            topic(keys.SIM_GOAL): fl.BaseRendererPoseTopicSettings(visible=True, type="arrow"),
            topic("odom"): fl.BaseRendererPoseTopicSettings(visible=True, type="arrow", color="#1f77b4"),
        },
        layers={"grid": fl.BaseRendererGridLayerSettings(layer_id="foxglove.Grid", visible=True, frame_id="map",
                                                         size=10, divisions=10)}))
    plot = fl.PlotPanel(title="speed and yaw rate", config=fl.PlotConfig(paths=[
        fl.PlotSeries(value=f"{topic('odom')}.twist.twist.linear.x", label="v (m/s)", enabled=True),
        fl.PlotSeries(value=f"{topic('odom')}.twist.twist.angular.z", label="w (rad/s)", enabled=True),
    ]))
    status = fl.RawMessagesPanel(title="policy status", config=fl.RawMessagesConfig(
        topic_path=topic("policy/status")))
    events = fl.RawMessagesPanel(title="sim events", config=fl.RawMessagesConfig(topic_path=topic(keys.SIM_EVENTS)))
    side = fl.SplitContainer(direction="column", items=[fl.SplitItem(content=plot), fl.SplitItem(content=status),
                                                        fl.SplitItem(content=events)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=three_d), fl.SplitItem(proportion=1, content=side)])).to_json()


def write_layout(path: Path, namespace: str, *, force: bool) -> Path:
    """Write the layout of ``namespace`` to ``path``; an existing file only with ``force``."""
    refuse_existing(path, force, "layout")
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(json.loads(layout(namespace)), indent=2) + "\n")
    return path
