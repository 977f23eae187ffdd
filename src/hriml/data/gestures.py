"""Gestures imposed on a synthetic pose: the T-pose operators show to register (seed 002 §3.4).

Hand-written: a few lines of geometry on the ``INHARD17`` skeleton of :mod:`hriml.data.synthetic`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["t_pose"]

_ARMS = ((5, 6, 7, -1.0), (8, 9, 10, 1.0))  # INHARD17 (shoulder, elbow, wrist, side: right -, left +)


def t_pose(pose: np.ndarray, subject) -> np.ndarray:
    """``pose (17, 3)`` (``INHARD17``, z up) with both arms straight out sideways at shoulder height (§3.4's
    registration gesture): each elbow and wrist along the horizontal shoulder-to-shoulder line."""
    out = np.array(pose, dtype=np.float64, copy=True)
    lat = out[8] - out[5]
    lat[2] = 0.0
    lat /= max(float(np.linalg.norm(lat)), 1e-9)  # towards the left shoulder
    for s, e, w, side in _ARMS:
        out[e] = out[s] + side * subject.upper_arm * lat
        out[w] = out[s] + side * subject.arm_length * lat
    return out
