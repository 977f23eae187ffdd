"""Capsule geometry for human-robot separation: the closest points of two segments and the UR5's link capsules.

A capsule is a segment ``[a, b]`` with a radius ``r`` (the points within ``r`` of the segment). The separation of
two capsules is the distance between their axis segments minus both radii; ``<= 0`` is contact (a negative value
is the penetration depth). The human body's capsules come from :func:`hriml.sensing.depth.body_capsules`.

:func:`segment_distance` is the closest-point computation of two segments of Ericson, *Real-Time Collision
Detection* (2005) §5.1.9, vectorised over any leading shape. Hand-written: NumPy and SciPy have no
segment-segment distance (scipy.spatial's distances are between points), and the formula is twenty lines.

:func:`ur5_link_capsules` covers the arm by nine capsules along its physical links, from the DH frames of
:func:`hriml.robot.ur5.fk_all`: the DH chain puts the upper arm and forearm on the plane of the joint axes, but
the real arm is offset along the joint-2 axis (shoulder offset 0.13585 m, elbow offset -0.1197 m, wrist 1 at d4 =
0.10915 m; the UR5's published link offsets), so the capsules follow those offsets. Radii (m, rough outer radii of
the UR5's housings and tubes, this package's choice): base 0.075, shoulder 0.065, upper arm 0.06, elbow 0.055,
forearm 0.045, wrists 0.045, and a tool of ``tool_length`` along the flange's z with radius 0.04: by default 0 (a
sphere at the flange), since the multi-human tasks' tool point is the flange (the seed names no gripper); give a
gripper's length to cover one. Frame: ``robot_base``.
"""

from __future__ import annotations

import numpy as np

from hriml.robot.ur5 import fk_all

__all__ = ["LINK_NAMES", "LINK_RADII", "SHOULDER_OFFSET", "ELBOW_OFFSET", "segment_distance", "capsule_distance",
           "ur5_link_capsules"]

#: the capsules of :func:`ur5_link_capsules`, in order
LINK_NAMES = ("base", "shoulder", "upper_arm", "elbow", "forearm", "wrist1", "wrist2", "wrist3", "tool")
#: their radii (m)
LINK_RADII = np.array([0.075, 0.065, 0.06, 0.055, 0.045, 0.045, 0.045, 0.045, 0.04])
LINK_RADII.setflags(write=False)
#: the upper arm's offset from the DH plane along the joint-2 axis (m)
SHOULDER_OFFSET = 0.13585
#: the forearm's offset from the upper arm along the joint-2 axis (m)
ELBOW_OFFSET = -0.1197
_EPS = 1e-12


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", u, v)


def segment_distance(p1, q1, p2, q2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance between segments ``[p1, q1]`` and ``[p2, q2]`` (arrays ``(..., 3)``, broadcast together) and the
    parameters ``s, t`` in [0, 1] of the closest points ``p1 + s (q1 - p1)`` and ``p2 + t (q2 - p2)``.

    Ericson (2005) §5.1.9: the unconstrained closest points of the two lines, ``s`` clamped to [0, 1], ``t`` from
    ``s`` and clamped, then ``s`` recomputed from the clamped ``t``. A degenerate segment (a point) and parallel
    segments (any closest pair; ``s = 0`` is taken) are handled. NaN coordinates give NaN.
    """
    p1, q1, p2, q2 = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (p1, q1, p2, q2)))
    if p1.shape[-1:] != (3,):
        raise ValueError(f"segment_distance: expected end points (..., 3) in metres, got shape {p1.shape}")
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = _dot(d1, d1), _dot(d2, d2), _dot(d2, r)
    c, b = _dot(d1, r), _dot(d1, d2)
    point1, point2 = a <= _EPS, e <= _EPS
    safe_a, safe_e = np.where(point1, 1.0, a), np.where(point2, 1.0, e)
    denom = a * e - b * b
    general = denom > _EPS * np.maximum(a * e, _EPS)  # not parallel
    s = np.where(general, np.clip((b * f - c * e) / np.where(general, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / safe_e
    s = np.where(t < 0.0, np.clip(-c / safe_a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / safe_a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    # a point against a segment (or a point): the projection on the other one
    s = np.where(point1, 0.0, np.where(point2, np.clip(-c / safe_a, 0.0, 1.0), s))
    t = np.where(point2, 0.0, np.where(point1, np.clip(f / safe_e, 0.0, 1.0), t))
    gap = (p1 + s[..., None] * d1) - (p2 + t[..., None] * d2)
    return np.sqrt(_dot(gap, gap)), s, t


def capsule_distance(a1, b1, r1, a2, b2, r2) -> np.ndarray:
    """Separation of capsules ``([a1, b1], r1)`` and ``([a2, b2], r2)``: axis distance minus both radii (m);
    ``<= 0`` is contact."""
    d, _, _ = segment_distance(a1, b1, a2, b2)
    return d - np.asarray(r1, dtype=np.float64) - np.asarray(r2, dtype=np.float64)


def ur5_link_capsules(q, tool_length: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The UR5's capsules at joint angles ``q`` (6,): ``a (9, 3)``, ``b (9, 3)`` (``robot_base``, m) and the
    radii ``(9,)`` (:data:`LINK_NAMES`, :data:`LINK_RADII`; module docstring)."""
    F = fk_all(q)
    o = F[:, :3, 3]  # DH origins o_0 .. o_6
    z1, z6 = F[1, :3, 2], F[6, :3, 2]  # the joint-2 (= 3, 4) axis; the flange's z
    sh, el = SHOULDER_OFFSET * z1, (SHOULDER_OFFSET + ELBOW_OFFSET) * z1
    # wrist 1 ends at o_4 = o_3 + d4 z_1; wrists 2, 3 run o_4 -> o_5 -> o_6 (along z_4, z_5 by d5, d6)
    a = np.stack([o[0], o[1], o[1] + sh, o[2] + sh, o[2] + el, o[3] + el, o[4], o[5], o[6]])
    b = np.stack([o[1], o[1] + sh, o[2] + sh, o[2] + el, o[3] + el, o[4], o[5], o[6], o[6] + tool_length * z6])
    return a, b, LINK_RADII.copy()
