"""Scan-to-map localisation: the odometry's drift corrected against the map of the walls.

Wheel odometry drifts (slip, scale error, a heading walk), and the drift is what makes a robot
stop where its odometry says it arrived while in truth it is still outside the goal's radius
(docs/robustness.md). The localiser keeps a correction ``map <- odom``, a planar rigid
transform that is the identity at the start (the odometry's origin is the map's, as the sim's
``map`` -> ``odom`` is) and, on every scan, refines it: the scan's endpoints, placed at the
corrected pose, are pulled onto the map's walls by a few Gauss-Newton steps on a distance field
of the walls' surface (a likelihood-field matcher). A weak prior keeps what the scan cannot see
(the position along a featureless corridor) where the odometry puts it. A match is taken only
when most endpoints lie on walls and the pose it finds is near the odometry's; otherwise the
correction stays as it was, and the rejection is counted.
"""

from __future__ import annotations

import math

import numpy as np

from hddpg.messages import Odom, Scan
from hddpg.task import wrap_angle
from policy_server.config import LocalizeConfig
from policy_server.map_digest import MapDigest


class MapLocalizer:
    """The correction ``map <- odom`` of one odometry stream against one digested map."""

    def __init__(self, digest: MapDigest, options: LocalizeConfig | None = None, *, lidar_x: float = -0.064,
                 start: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.options = options or LocalizeConfig()
        self.lidar_x = lidar_x
        self.resolution = digest.resolution
        self.origin = digest.origin
        self.frame_id = digest.frame_id
        self.far = digest.far
        self._layers = digest.layers  # the capped field and its gradient, sampled together in one lookup
        self.start = np.array(start, dtype=np.float64)
        self.correction = self.start.copy()  # (tx, ty, t_yaw): map pose = correction (+) odometry pose
        self.matches = 0
        self.rejected = 0
        self.last_rms: float | None = None

    def reset(self, start: tuple[float, float, float] | None = None) -> None:
        """A new odometry origin (a reset or a restart) or a pose given on initialpose: the
        correction starts again from ``start`` (else from where it started)."""
        if start is not None:
            self.start = np.array(start, dtype=np.float64)
        self.correction[:] = self.start

    def corrected(self, odom: Odom) -> Odom:
        """``odom`` with its pose in the map frame."""
        x, y, yaw = compose(self.correction, (odom.x, odom.y, odom.yaw))
        return Odom(odom.stamp_ns, x, y, yaw, odom.v, odom.w)

    def update(self, odom: Odom, scan: Scan) -> Odom:
        """Match ``scan`` (taken at ``odom``) against the map, update the correction when the match
        is good, and return the corrected pose."""
        prior = np.array(compose(self.correction, (odom.x, odom.y, odom.yaw)))
        points = self._scan_points(scan)
        if points is None:
            self.rejected += 1
            return self.corrected(odom)
        pose, inliers, rms = self._refine(prior, points)
        o = self.options
        moved = math.hypot(*(pose[:2] - prior[:2]))
        if inliers < o.min_inliers or rms > o.max_rms or moved > o.max_step:
            self.rejected += 1
            return self.corrected(odom)
        self.matches += 1
        self.last_rms = rms
        target = pose_difference(pose, (odom.x, odom.y, odom.yaw))
        delta = target - self.correction
        delta[2] = wrap_angle(delta[2])
        self.correction += o.gain * delta
        return self.corrected(odom)

    def status(self) -> dict[str, object]:
        """What the server reports on its status key."""
        tx, ty, tyaw = (round(float(v), 4) for v in self.correction)
        return {"correction": [tx, ty, tyaw], "matches": self.matches, "rejected": self.rejected,
                "last_rms": None if self.last_rms is None else round(self.last_rms, 4)}

    # ------------------------------------------------------------------ matching
    def _scan_points(self, scan: Scan) -> np.ndarray | None:
        """The valid beams' endpoints in base_footprint, (n, 2); None when too few are valid."""
        points = beam_endpoints(scan, self.lidar_x)[:: max(self.options.stride, 1)]
        return None if len(points) < 10 else points

    def _refine(self, prior: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, float, float]:
        """Gauss-Newton on the endpoints' distances from the walls; the pose, the inlier share and
        the inliers' RMS distance."""
        o = self.options
        weight = np.full(3, 1.0 / o.prior_sigma ** 2) * 1e-4  # prior information relative to a 1 cm residual
        pose = prior.copy()
        inl = np.zeros(len(points), dtype=bool)
        d = np.zeros(len(points))
        for _ in range(o.iterations):
            c, s = math.cos(pose[2]), math.sin(pose[2])
            bx, by = points[:, 0], points[:, 1]
            px, py = pose[0] + c * bx - s * by, pose[1] + s * bx + c * by
            d, gx, gy = self._sample(px, py)
            inl = np.abs(d) < o.inlier_distance
            if inl.sum() < 3:
                return pose, 0.0, math.inf
            jac = np.column_stack([gx, gy, gx * (-s * bx - c * by) + gy * (c * bx - s * by)])[inl]
            h = jac.T @ jac + np.diag(weight)
            g = jac.T @ d[inl] + weight * (pose - prior)
            step = np.linalg.solve(h, -g)
            pose += step
            if abs(step[0]) + abs(step[1]) < 1e-4 and abs(step[2]) < 1e-4:
                break
        share = float(inl.mean())
        rms = float(np.sqrt(np.mean(d[inl] ** 2))) if inl.any() else math.inf
        return pose, share, rms

    def _sample(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bilinear distance and gradient at world points (far, 0, 0 outside the map)."""
        u = (x - self.origin[0]) / self.resolution - 0.5
        v = (y - self.origin[1]) / self.resolution - 0.5
        rows, cols = self._layers.shape[:2]
        inside = (u >= 0) & (v >= 0) & (u < cols - 1) & (v < rows - 1)
        i = np.clip(np.floor(v).astype(int), 0, rows - 2)
        j = np.clip(np.floor(u).astype(int), 0, cols - 2)
        fu, fv = np.clip(u - j, 0, 1)[:, None], np.clip(v - i, 0, 1)[:, None]
        a = self._layers
        top = a[i, j] * (1 - fu) + a[i, j + 1] * fu
        bottom = a[i + 1, j] * (1 - fu) + a[i + 1, j + 1] * fu
        d, gx, gy = np.where(inside[:, None], top * (1 - fv) + bottom * fv, (self.far, 0.0, 0.0)).T
        return d, gx, gy


def beam_endpoints(scan: Scan, lidar_x: float) -> np.ndarray:
    """The endpoints (n, 2) in base_footprint of the scan's valid beams (finite, beyond range_min,
    short of range_max), the lidar ``lidar_x`` ahead of base_footprint."""
    r = np.asarray(scan.ranges, dtype=np.float64)
    angles = scan.angle_min + scan.angle_increment * np.arange(r.size)
    valid = np.isfinite(r) & (r > max(scan.range_min, 0.0)) & (r < scan.range_max)
    r, a = r[valid], angles[valid]
    return np.column_stack([lidar_x + r * np.cos(a), r * np.sin(a)])


def compose(t: np.ndarray | tuple[float, float, float], p: tuple[float, float, float]) -> tuple[float, float, float]:
    """The pose ``t (+) p``: ``p`` expressed in the frame that ``t`` maps it into."""
    c, s = math.cos(t[2]), math.sin(t[2])
    return t[0] + c * p[0] - s * p[1], t[1] + s * p[0] + c * p[1], wrap_angle(t[2] + p[2])


def pose_difference(target: np.ndarray, p: tuple[float, float, float]) -> np.ndarray:
    """The transform ``t`` with ``t (+) p = target``."""
    yaw = wrap_angle(float(target[2]) - p[2])
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([target[0] - (c * p[0] - s * p[1]), target[1] - (s * p[0] + c * p[1]), yaw])
