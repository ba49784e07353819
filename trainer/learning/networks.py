"""Actor and critic networks of the paper (as in the authors' code), Xavier-initialised.

- :class:`Actor`: (state, goal) -> 250 -> 250 -> (v, w) with heads ``sigmoid * v_max`` and
  ``tanh * w_max``. The low level and the flat baselines use it (goal = subgoal, or final goal).
- :class:`Critic`: separate 125-unit branches for state, goal and action, concatenated (375),
  then 375 -> 1. :class:`TwinCritic`: two of them side by side (TD3's twin).
- :class:`HighActor`: (x, y, goal x, goal y) -> 250 -> 250 -> a subgoal offset within the
  subgoal radius of the robot, returned as an absolute position clamped to the workspace.
- :class:`HighCritic`: (high state, subgoal) -> 250 -> 250 -> 1.
- :class:`PositionFeatures`: optionally, the high networks see their coordinates through sines
  and cosines (``hierarchy.position_features``).
- :class:`MapFeatures`: under ``hierarchy.map_view``, the high networks see the map around the
  robot (:mod:`hddpg.map_view`) through a small CNN instead, and no absolute coordinate.
- :class:`FlatMapFeatures`: under ``obs.map_view``, a flat actor and critic see their state beside
  the same map-aware state through the same CNN, and no absolute coordinate either.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable

import torch
from torch import nn

from hddpg.map_view import CHANNELS, MapViewSpec, SCALAR_COLUMNS
from hddpg.observation import HIGH_GOAL, HIGH_POSITION

if TYPE_CHECKING:
    from trainer.config import TaskConfig

HIDDEN = 250
BRANCH = 125


def xavier_init(module: nn.Module) -> None:
    """Xavier-uniform weights and small constant biases (0.01) on every linear layer."""
    for layer in module.modules():
        if isinstance(layer, nn.Linear):
            nn.init.xavier_uniform_(layer.weight)
            nn.init.constant_(layer.bias, 0.01)


def mlp(n_in: int, n_out: int, hidden: int = HIDDEN, depth: int = 2) -> nn.Sequential:
    """``depth`` hidden ReLU layers (the paper's two)."""
    layers: list[nn.Module] = []
    for a, b in zip([n_in] + [hidden] * (depth - 1), [hidden] * depth):
        layers += [nn.Linear(a, b), nn.ReLU()]
    layers.append(nn.Linear(hidden, n_out))
    return nn.Sequential(*layers)


class PositionFeatures(nn.Module):
    """Coordinates (x, y, x, y, ...) in metres -> each one scaled to [-1, 1] over the workspace,
    followed by ``sin(pi k u)`` and ``cos(pi k u)`` for ``k = 1 .. frequencies`` (Fourier features,
    Tancik et al. 2020: periods from the workspace's span down to span / frequencies).

    The high critic's value over the maze changes sharply across a wall (two points 1 m apart
    may be 13 cells apart by the maze), which a ReLU network on the raw coordinates smooths over.
    ``frequencies=0`` is the identity, the paper's raw input.
    """

    def __init__(self, n_coords: int, workspace: list[float], frequencies: int = 0) -> None:
        super().__init__()
        self.frequencies = int(frequencies)
        x_min, x_max, y_min, y_max = workspace
        centre = torch.tensor([(x_min + x_max) / 2, (y_min + y_max) / 2], dtype=torch.float32)
        half = torch.tensor([(x_max - x_min) / 2, (y_max - y_min) / 2], dtype=torch.float32)
        repeat = (n_coords + 1) // 2
        self.register_buffer("centre", centre.repeat(repeat)[:n_coords], persistent=False)
        self.register_buffer("half_span", half.repeat(repeat)[:n_coords], persistent=False)
        self.register_buffer("k", torch.arange(1, self.frequencies + 1, dtype=torch.float32) * math.pi,
                             persistent=False)
        self.out_dim = n_coords * (1 + 2 * self.frequencies) if self.frequencies else n_coords

    def forward(self, coords: torch.Tensor) -> torch.Tensor:
        if not self.frequencies:
            return coords
        u = (coords - self.centre) / self.half_span
        angles = (u[..., :, None] * self.k).flatten(-2)
        return torch.cat([u, torch.sin(angles), torch.cos(angles)], dim=-1)


class MapFeatures(nn.Module):
    """A map-aware high state (:mod:`hddpg.map_view`) -> its crop through a small CNN (3 x 3
    convolutions, the later ones of stride 2), beside its scalars; with ``subgoal``, the input ends
    with a subgoal (x, y), read as its offset from the robot over ``radius``. The absolute columns
    (robot, goal) are never read."""

    def __init__(self, spec: MapViewSpec, *, radius: float = 1.0, subgoal: bool = False,
                 channels: tuple[int, ...] = (8, 16, 16)) -> None:
        super().__init__()
        self.size, self.start, self.radius, self.subgoal = spec.size, spec.crop_start, float(radius), subgoal
        layers: list[nn.Module] = []
        c_in, side = len(CHANNELS), spec.size
        for i, c in enumerate(channels):
            layers += [nn.Conv2d(c_in, c, 3, stride=1 if i == 0 else 2, padding=1), nn.ReLU()]
            c_in, side = c, side if i == 0 else (side - 1) // 2 + 1
        self.conv = nn.Sequential(*layers, nn.Flatten())
        self.out_dim = c_in * side * side + len(SCALAR_COLUMNS) + (2 if subgoal else 0)

    def of_state(self, x: torch.Tensor) -> torch.Tensor:
        """The features of (B, D) high states: the crop's, then the scalars."""
        n = len(CHANNELS) * self.size ** 2
        crop = x[..., self.start:self.start + n].reshape(-1, len(CHANNELS), self.size, self.size)
        return torch.cat([self.conv(crop), x[..., HIGH_GOAL.stop:self.start]], dim=-1)

    def offset(self, state: torch.Tensor, subgoal: torch.Tensor) -> torch.Tensor:
        """A subgoal's offset from the robot of ``state``, over the radius."""
        return (subgoal - state[..., HIGH_POSITION]) / self.radius

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.subgoal:
            return self.of_state(x)
        state = x[..., :-2]
        return torch.cat([self.of_state(state), self.offset(state, x[..., -2:])], dim=-1)


class FlatMapFeatures(nn.Module):
    """A flat state that carries a map-aware state behind it (``obs.map_view``: the low-level
    state toward the final goal, ``low_dim`` columns, then :mod:`hddpg.map_view`'s) -> the low-level
    state without its absolute goal columns, beside the map state's :class:`MapFeatures`. The goal
    input is not read: the map state's goal offset and geodesic say where the goal is."""

    def __init__(self, low_dim: int, goal_columns: slice, spec: MapViewSpec) -> None:
        super().__init__()
        self.low_dim = low_dim
        keep = [i for i in range(low_dim) if not goal_columns.start <= i < goal_columns.stop]
        self.register_buffer("keep", torch.tensor(keep, dtype=torch.long), persistent=False)
        self.map = MapFeatures(spec)
        self.out_dim = len(keep) + self.map.out_dim

    def forward(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        low = state[..., :self.low_dim].index_select(-1, self.keep)
        return torch.cat([low, self.map.of_state(state[..., self.low_dim:])], dim=-1)


class Actor(nn.Module):
    """Low-level (or flat) actor: velocity command from state and goal (or from ``features`` of
    them, e.g. :class:`FlatMapFeatures`)."""

    def __init__(self, state_dim: int, goal_dim: int, v_max: float, w_max: float,
                 features: nn.Module | None = None) -> None:
        super().__init__()
        self.features = features
        self.net = mlp(state_dim + goal_dim if features is None else features.out_dim, 2)
        self.register_buffer("scale", torch.tensor([v_max, w_max], dtype=torch.float32))
        xavier_init(self)

    def forward(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.act_and_preactivation(state, goal)[0]

    def act_and_preactivation(self, state: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The action and the heads' inputs (what ``learn.preact_penalty`` keeps small)."""
        x = torch.cat([state, goal], dim=-1) if self.features is None else self.features(state, goal)
        u = self.net(x)
        return torch.stack([torch.sigmoid(u[..., 0]), torch.tanh(u[..., 1])], dim=-1) * self.scale, u


class Critic(nn.Module):
    """Q(state, goal, action) with a branch per input; with ``features`` (of state and goal, e.g.
    :class:`FlatMapFeatures`), one branch for them and one for the action."""

    def __init__(self, state_dim: int, goal_dim: int, action_dim: int = 2,
                 features: nn.Module | None = None) -> None:
        super().__init__()
        self.features = features
        self.state = nn.Linear(state_dim if features is None else features.out_dim, BRANCH)
        self.goal = nn.Linear(goal_dim, BRANCH) if features is None else None
        self.action = nn.Linear(action_dim, BRANCH)
        width = (3 if features is None else 2) * BRANCH
        self.head = nn.Sequential(nn.ReLU(), nn.Linear(width, width), nn.ReLU(), nn.Linear(width, 1))
        xavier_init(self)

    def forward(self, state: torch.Tensor, goal: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        if self.features is None:
            h = torch.cat([self.state(state), self.goal(goal), self.action(action)], dim=-1)
        else:
            h = torch.cat([self.state(self.features(state, goal)), self.action(action)], dim=-1)
        return self.head(h).squeeze(-1)


class TwinCritic(nn.Module):
    """Two independent critics of the same inputs; their values side by side, shape (B, 2)."""

    def __init__(self, state_dim: int, goal_dim: int, action_dim: int = 2,
                 features: Callable[[], nn.Module] | None = None) -> None:
        super().__init__()
        self.q1 = Critic(state_dim, goal_dim, action_dim, None if features is None else features())
        self.q2 = Critic(state_dim, goal_dim, action_dim, None if features is None else features())

    def forward(self, state: torch.Tensor, goal: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return torch.stack([self.q1(state, goal, action), self.q2(state, goal, action)], dim=-1)


class HighActor(nn.Module):
    """High-level actor: an absolute subgoal within ``radius`` of the robot, inside the workspace.

    ``offset = radius * t / max(1, |t|)`` with ``t = tanh(net(state))``: the square of tanh
    squeezed onto the disc, so the actor's output is exactly the subgoal the robot is given.
    With ``min_distance > 0`` the disc becomes the ring ``min_distance <= |offset| <= radius``
    (the offset's length is mapped linearly onto the ring), so no subgoal is proposed that is
    reached where the robot already stands.
    """

    def __init__(self, state_dim: int, radius: float, workspace: list[float],
                 min_distance: float = 0.0, goal_frame: bool = False,
                 position_features: int = 0, hidden: int = HIDDEN, depth: int = 2,
                 features: nn.Module | None = None) -> None:
        super().__init__()
        self.features = features or PositionFeatures(state_dim, workspace, position_features)
        self.net = mlp(self.features.out_dim, 2, hidden, depth)
        self.radius = float(radius)
        self.min_distance = float(min_distance)
        self.goal_frame = goal_frame
        x_min, x_max, y_min, y_max = workspace
        self.register_buffer("low", torch.tensor([x_min, y_min], dtype=torch.float32))
        self.register_buffer("high", torch.tensor([x_max, y_max], dtype=torch.float32))
        xavier_init(self)
        if goal_frame:  # start from "toward the goal": the polar outputs begin near zero
            with torch.no_grad():
                self.net[-1].weight.mul_(0.01)
                self.net[-1].bias.zero_()

    def offset(self, state: torch.Tensor, u: torch.Tensor | None = None) -> torch.Tensor:
        """The subgoal relative to the robot, in metres (before the workspace clamp).

        In the goal frame (``goal_frame=True``) the outputs are polar: a direction relative to
        the bearing of the final goal, ``pi * tanh(u0)``, and a length
        ``min_distance + (radius - min_distance) * sigmoid(u1)``; an untrained actor then
        proposes subgoals toward the goal.
        """
        u = self.net(self.features(state)) if u is None else u
        if self.goal_frame:
            toward = state[..., HIGH_GOAL] - state[..., HIGH_POSITION]
            bearing = torch.atan2(toward[..., 1], toward[..., 0])
            angle = bearing + math.pi * torch.tanh(u[..., 0])
            length = self.min_distance + (self.radius - self.min_distance) * torch.sigmoid(u[..., 1])
            return torch.stack([length * torch.cos(angle), length * torch.sin(angle)], dim=-1)
        t = torch.tanh(u)
        norm = torch.linalg.vector_norm(t, dim=-1, keepdim=True)
        offset = self.radius * t / torch.clamp(norm, min=1.0)
        if self.min_distance <= 0.0:
            return offset
        length = torch.clamp(norm, max=1.0)
        ring = self.min_distance + (self.radius - self.min_distance) * length
        return t / torch.clamp(norm, min=1e-6) * ring

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.act_and_preactivation(state)[0]

    def act_and_preactivation(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The subgoal and the tanh's input."""
        u = self.net(self.features(state))
        return torch.clamp(state[..., HIGH_POSITION] + self.offset(state, u), self.low, self.high), u


class HighCritic(nn.Module):
    """Q_h(high state, subgoal); ``position_features`` as :class:`HighActor`'s."""

    def __init__(self, state_dim: int, goal_dim: int = 2, workspace: list[float] | None = None,
                 position_features: int = 0, hidden: int = HIDDEN, depth: int = 2,
                 features: nn.Module | None = None) -> None:
        super().__init__()
        if position_features and workspace is None:
            raise ValueError("HighCritic: position_features scale the coordinates to the workspace; give it")
        self.features = features or PositionFeatures(state_dim + goal_dim, workspace or [-1.0, 1.0, -1.0, 1.0],
                                                     position_features)
        self.net = mlp(self.features.out_dim, 1, hidden, depth=depth)
        xavier_init(self)

    def forward(self, state: torch.Tensor, subgoal: torch.Tensor) -> torch.Tensor:
        return self.net(self.features(torch.cat([state, subgoal], dim=-1))).squeeze(-1)

    def values(self, state: torch.Tensor, candidates: torch.Tensor) -> torch.Tensor:
        """Q of each of (B, n, 2) candidate subgoals for its (B, D) state: (B, n). Map features are
        computed once per state, not once per candidate."""
        b, n = candidates.shape[:2]
        if not isinstance(self.features, MapFeatures):
            return self(state.repeat_interleave(n, 0), candidates.reshape(-1, 2)).reshape(b, n)
        f = self.features.of_state(state)
        rel = self.features.offset(state[:, None], candidates)
        return self.net(torch.cat([f[:, None].expand(b, n, -1), rel], dim=-1)).squeeze(-1)


def low_actor(obs_dim: int, task: "TaskConfig") -> Actor:
    """The low-level (or flat) actor of the paper within the task's action limits."""
    return Actor(obs_dim, 2, task.v_max, task.w_max)


def low_networks(obs_dim: int, task: "TaskConfig", *, twin: bool = False, device: torch.device | None = None,
                 features: Callable[[], nn.Module] | None = None) -> tuple[Actor, Critic | TwinCritic]:
    """The low-level (or flat) actor and critic of the paper (``twin``: a twin critic), on ``device``;
    ``features`` makes each network's own input features (``obs.map_view``'s :class:`FlatMapFeatures`)."""
    actor = Actor(obs_dim, 2, task.v_max, task.w_max, None if features is None else features())
    critic = (TwinCritic(obs_dim, 2, 2, features) if twin
              else Critic(obs_dim, 2, 2, None if features is None else features()))
    return actor.to(device), critic.to(device)
