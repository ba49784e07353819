"""The policy server's line of sight on a grid (:class:`policy_server.subgoal_sight.GridSight`),
with its many ways tested at once: training tests a ring of points for every imagined and
snapped subgoal, which one way at a time costs ten times the rest of an imagined transition.
The same sampled points and the same rule as :meth:`GridSight.blocked`, so the server's sight is
still the trained one (``tests/test_world_training.py`` checks they agree point for point)."""

from __future__ import annotations

import numpy as np

from policy_server.subgoal_sight import GridSight


class BatchedGridSight(GridSight):
    """:class:`GridSight` whose :meth:`blocked_many` samples all the ways in one array."""

    def blocked_many(self, a: tuple[float, float], points: np.ndarray) -> np.ndarray:
        ends = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if not len(ends):
            return np.zeros(0, dtype=bool)
        start = np.asarray(a, dtype=np.float64)
        lengths = np.hypot(ends[:, 0] - start[0], ends[:, 1] - start[1])
        counts = np.maximum(2, np.ceil(lengths / (self.resolution / 2)).astype(np.int64) + 1)
        k = np.arange(int(counts.max()))[None, :]
        t = np.minimum(k, counts[:, None] - 1) / (counts[:, None] - 1)          # the last point repeats
        way = start + t[..., None] * (ends - start)[:, None, :]
        d = self._distance(way.reshape(-1, 2)).reshape(t.shape)
        allowed = min(self.clearance, float(self._distance(start[None])[0]))
        bad = (d <= 0.0) | (d < allowed - 1e-9)
        return bad.any(axis=1) | (d[:, -1] < self.clearance)
