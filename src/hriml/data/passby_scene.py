"""The pass-by's corridor and its trajectories on a time grid (seed 003 §III; used by ``hriml-train task=qtc_hmm``
and ``hriml-replay scenario=passby_online``).

- :func:`corridor_clutter`: fixed leg-like clutter along the corridor walls (the laser's false positives).
- :func:`time_grid`, :func:`resample`, :func:`robot_pose_on`: a pass-by of
  :func:`hriml.data.pedestrians.make_passby` sampled on a common grid (the QTC rate), for both agents and
  for the robot's pose.
"""

from __future__ import annotations

import numpy as np

__all__ = ["corridor_clutter", "time_grid", "resample", "robot_pose_on"]


def corridor_clutter(seed: int, length: float = 14.0, half_width: float = 1.5, n: int = 6) -> np.ndarray:
    """Fixed leg-like clutter along the corridor walls (door frames, bins, chair legs): ``(n, 2)`` world."""
    rng = np.random.default_rng([seed, 7])
    x = rng.uniform(-length / 2, length / 2, n)
    y = np.where(rng.random(n) < 0.5, -1.0, 1.0) * half_width
    return np.column_stack([x, y])


def time_grid(t: np.ndarray, rate_hz: float) -> np.ndarray:
    """Times from ``t[0]`` every ``1 / rate_hz`` s, up to ``t[-1]``."""
    return t[0] + np.arange(int(np.floor((t[-1] - t[0]) * rate_hz)) + 1) / rate_hz


def resample(t: np.ndarray, xy: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``xy`` ``(T, 2)`` at times ``t`` onto ``grid`` (inside ``t``'s range)."""
    return np.column_stack([np.interp(grid, t, xy[:, 0]), np.interp(grid, t, xy[:, 1])])


def robot_pose_on(pb, grid: np.ndarray) -> np.ndarray:
    """The robot's (x, y, yaw) at ``grid`` times (its yaw is constant in a pass-by: driving straight)."""
    xy = resample(pb.t, pb.robot_pose[:, :2], grid)
    return np.column_stack([xy, np.interp(grid, pb.t, np.unwrap(pb.robot_pose[:, 2]))])
