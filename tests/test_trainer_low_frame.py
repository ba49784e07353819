"""The trainer feeds its low level the inputs the server builds (hddpg/low_frame.py): on a map far
from its origin, the same state and subgoal for the same pose, subgoal and goal; hindsight and
the off-policy correction give the low actor its goal in the frame the transition was stored in."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from hddpg.low_frame import LowFrame
from hddpg.messages import Odom
from hddpg.observation import Beams, ObservationSpec
from hddpg.task import TaskSpec
from policy_server.bundle import Bundle
from policy_server.config import ServeConfig
from policy_server.local_controller import LocalController
from trainer.config import HierarchyConfig
from trainer.hierarchy.correction import segment_log_likelihood
from trainer.hierarchy.hindsight import relabel
from trainer.learning.buffers import LOW_FIELDS, ReplayBuffer, Segment, low_spec
from trainer.runtime.env import Frame

BUNDLE = Path(__file__).resolve().parents[1] / "models" / "hddpg_maze"

DRIVE = [  # (x, y, yaw), subgoal, goal: a subgoal held for two steps, then the next, on the Nav2 depot's scale
    ((25.0, 4.0, 0.1), (25.8, 4.0), (28.0, 4.0)),
    ((25.1, 4.0, 0.1), (25.8, 4.0), (28.0, 4.0)),
    ((25.7, 4.1, 0.0), (26.5, 4.6), (28.0, 4.0)),
    ((26.4, 4.5, 0.3), (27.1, 4.3), (3.0, 14.0)),  # a new goal beyond the span: brought within it
]


class RecordingBundle:
    """The real bundle, remembering what its low level was given."""

    def __init__(self, bundle: Bundle) -> None:
        self.bundle, self.obs_spec, self.inputs = bundle, bundle.obs_spec, []

    def low(self, state: np.ndarray, goal: np.ndarray) -> np.ndarray:
        self.inputs.append((state.copy(), goal.copy()))
        return self.bundle.low(state, goal)


def beams() -> Beams:
    angles = np.linspace(-math.pi / 2, math.pi / 2, 10)
    return Beams(np.minimum(3.5, 0.6 / np.maximum(np.abs(np.sin(angles)), 1e-3)), 0, 0)


def test_the_trainers_low_input_far_from_the_origin_is_the_servers():
    served = RecordingBundle(Bundle.load(BUNDLE))
    local = LocalController(served, LowFrame(ServeConfig().low_frame_span))  # type: ignore[arg-type]
    trained = LowFrame(HierarchyConfig().low_frame_span)
    prev = (0.0, 0.0)
    for (x, y, yaw), subgoal, goal in DRIVE:
        odom = Odom(0, x, y, yaw, 0.0, 0.0)
        v, w = local.command(beams(), odom, subgoal, goal)
        frame = Frame(beams=beams(), odom=odom, prev_action=prev, goal=goal, spec=served.obs_spec)
        obs, target = frame.low_input(subgoal, trained)
        state, target_served = served.inputs[-1]
        np.testing.assert_array_equal(obs, state[0])
        np.testing.assert_array_equal(np.array([target], np.float32), target_served)
        local.sent(v, w)
        prev = (v, w)
    assert trained.shifted == local.frame.shifted == 3


def far_buffer(offset: tuple[float, float]) -> ReplayBuffer:
    """Three low transitions of one episode driving +x from (25, 4), stored in a frame at ``offset``."""
    spec = ObservationSpec()
    buffer = ReplayBuffer(8, low_spec(spec.low_dim))
    for i in range(3):
        x = 25.0 + 0.1 * i
        buffer.add(obs=np.zeros(spec.low_dim, np.float32), goal=(0.8, 0.0), action=(0.1, 0.0), reward=0.0,
                   next_obs=np.zeros(spec.low_dim, np.float32), done=0.0, pose=(x, 4.0, 0.0),
                   next_pose=(x + 0.1, 4.0, 0.0), offset=offset, collided=0.0, terminal=0.0,
                   next=i + 1 if i < 2 else -1, remaining=2 - i)
    return buffer


def test_hindsight_gives_the_reached_position_in_the_transitions_frame():
    buffer, positions = far_buffer((25.0, 4.0)), np.array([0])
    batch = relabel(buffer, positions, buffer.tensors(positions, LOW_FIELDS), np.random.default_rng(0),
                    ratio=1.0, horizon=3, task=TaskSpec(), spec=ObservationSpec())
    reached = batch["goal"][0].numpy()
    assert reached[1] == 0.0 and 0.05 < reached[0] < 0.35  # a position 0.1-0.3 m ahead, not 25 m away


def test_the_correction_scores_candidates_in_the_segments_frame():
    """A candidate subgoal scored for a segment stored in a frame on the robot is scored as the
    same candidate shifted into that frame."""
    spec, seen = ObservationSpec(), []

    def actor(obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        seen.append(goal.clone())
        return torch.zeros(goal.shape[0], 2)

    segment = Segment(obs=torch.zeros(1, 2, spec.low_dim), pose=torch.tensor([[[25.0, 4.0, 0.0], [25.1, 4.0, 0.0]]]),
                      action=torch.zeros(1, 2, 2), mask=torch.ones(1, 2), offset=torch.tensor([[25.0, 4.0]]))
    candidates = torch.tensor([[[25.8, 4.0], [25.5, 4.5]]])
    segment_log_likelihood(actor, segment, candidates, torch.ones(2), spec)  # type: ignore[arg-type]
    goals = seen[0].reshape(2, 2, 2)[:, 0]
    torch.testing.assert_close(goals, torch.tensor([[0.8, 0.0], [0.5, 0.5]]))
