"""What the potential field (Eqs. 11-12) is given as obstacles when perception misses joints, drops people or stops.

:class:`ObstacleMemory` sits between the perception frames and the target generator:

- **Missing joints** (NaN in a frame, the pose CNN's "not found") keep the person's last finite position of that
  joint for up to ``hold_s`` seconds after it was last seen.
- **A dropped person** (an id of an earlier frame absent from this one) keeps all its joints the same way: a
  person who vanishes for a moment is still an obstacle where it was last seen. Only after ``hold_s`` without a
  sighting is a joint forgotten (the person may have left).
- **Stale perception**: :meth:`ObstacleMemory.stale` is True when the newest frame was captured more than
  ``max_age_s`` seconds ago (or none has arrived); the robot must then stop (:class:`hriml.sim.multihuman`
  brakes at full deceleration), since it no longer knows where anybody is.

Without the memory a NaN joint or a dropped person simply disappears from Eq. 12's sum, and the attraction pulls
the tool straight through where the person still is. The seed says nothing of missing detections; holding the
last sighting is this package's choice (hand-written bookkeeping: a dictionary of arrays per person id).
"""

from __future__ import annotations

import math

import numpy as np

from hriml.checks import finite_number

__all__ = ["ObstacleMemory"]


class ObstacleMemory:
    """Perceived people ``(P, J, 3)`` with ids in, held obstacles out (module docstring).

    ``update(stamp, joints, ids)``: a frame captured at ``stamp`` (s); ``joints`` ``(P, J, 3)`` (NaN = missing,
    +-inf is an error), ``ids`` ``(P,)`` the people's track ids (``None``: the row index). ``obstacles(t)``: the
    held people ``(P', J, 3)``, each joint its newest finite sighting not older than ``hold_s`` (else NaN); people
    with no joint left are dropped. ``stale(t)``: the newest frame is older than ``max_age_s``.
    """

    def __init__(self, hold_s: float = 1.0, max_age_s: float = 0.3):
        self.hold_s = finite_number("ObstacleMemory: hold_s", hold_s, 0.0)
        self.max_age_s = finite_number("ObstacleMemory: max_age_s", max_age_s, 0.0, strict=True)
        self.reset()

    def reset(self) -> None:
        self._pos: dict[int, np.ndarray] = {}  # id -> (J, 3) last finite position per joint
        self._seen: dict[int, np.ndarray] = {}  # id -> (J,) time of that sighting (-inf: never)
        self._n_joints: int | None = None
        self.last_stamp = -math.inf

    def update(self, stamp: float, joints, ids=None) -> None:
        stamp = finite_number("ObstacleMemory.update: stamp", stamp)
        J = np.asarray(joints, dtype=np.float64)
        if J.ndim != 3 or J.shape[-1] != 3:
            raise ValueError(f"ObstacleMemory.update: joints expected (P, J, 3) in metres, got shape {J.shape}")
        if np.isinf(J).any():
            raise ValueError("ObstacleMemory.update: joints must be finite or NaN (missing); found an infinite one")
        ids = np.arange(len(J)) if ids is None else np.asarray(ids).reshape(-1)
        if len(ids) != len(J) or len(set(ids.tolist())) != len(ids):
            raise ValueError(f"ObstacleMemory.update: ids expected {len(J)} distinct track ids, got {ids.tolist()}")
        if self._n_joints not in (None, J.shape[1]):
            self.reset()  # another joint layout: nothing held carries over
        self._n_joints = J.shape[1]
        for k, pid in enumerate(ids.tolist()):
            pos = self._pos.setdefault(pid, np.full((J.shape[1], 3), np.nan))
            seen = self._seen.setdefault(pid, np.full(J.shape[1], -math.inf))
            ok = np.isfinite(J[k]).all(axis=1)
            pos[ok], seen[ok] = J[k][ok], stamp
        self.last_stamp = max(self.last_stamp, stamp)

    def obstacles(self, t: float) -> np.ndarray:
        """The held people at time ``t`` ``(P', J, 3)`` (``(0, J or 0, 3)`` when nobody is held)."""
        out = []
        for pid in list(self._pos):
            fresh = (t - self._seen[pid]) <= self.hold_s
            if not fresh.any():
                del self._pos[pid], self._seen[pid]  # forgotten: not seen for hold_s
                continue
            out.append(np.where(fresh[:, None], self._pos[pid], np.nan))
        return np.stack(out) if out else np.zeros((0, self._n_joints or 0, 3))

    def age(self, t: float) -> float:
        """Seconds since the newest frame's capture (inf before the first)."""
        return float(t - self.last_stamp)

    def stale(self, t: float) -> bool:
        return self.age(t) > self.max_age_s

    def __repr__(self) -> str:
        return f"ObstacleMemory(hold_s={self.hold_s:g}, max_age_s={self.max_age_s:g}, people={len(self._pos)})"
