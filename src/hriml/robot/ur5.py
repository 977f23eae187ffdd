"""UR5 kinematics: the DH table, forward kinematics (Eq. 2 / Eq. 16), the closed-form inverse kinematics with
all 8 branches, and the geometric Jacobian.

Frames: ``robot_base`` is DH frame 0 (the UR base frame: z up along joint 1, origin on the mounting flange);
``tool`` is DH frame 6 (the tool flange: z out of the flange). ``fk(q)`` is ``T_tool^robot_base``: it maps
homogeneous points in ``tool`` to ``robot_base``. Angles are radians, lengths metres, arrays float64.

Hand-written, on purpose: the closed-form inverse kinematics of this arm (three parallel middle axes, the
spherical-like wrist offset by d4, d5, d6) is about 80 lines of trigonometry, and no light, well-kept Python
library offers the analytic UR IK with all 8 branches (ikpy and roboticstoolbox iterate numerically and return
one solution; ur_kinematics / ur_ikfast are C++ packages of ROS). The derivation follows the usual one
(Hawkins, "Analytic inverse kinematics for the Universal Robots UR-5/UR-10 arms", 2013), written with the
joint-1 axis direction so that q5 comes from ``atan2`` (well conditioned at q5 ~ 0) rather than ``acos``.

Branches: q1 has 2 ("shoulder left/right"), q5 has 2 ("wrist up/down") for each q1, q3 has 2 ("elbow up/down")
for each (q1, q5): up to 8. Every candidate is checked by ``fk`` and kept only when it reproduces the pose to
``tol`` (1e-9 by default), so a returned solution is never a silently wrong command.

Singular cases:

- wrist (sin q5 ~ 0, axes 4 and 6 aligned): only q4 + q6 is determined; q6 is set to ``q_ref[5]`` (or 0
  without ``q_ref``) and q4 takes the rest, so the reference's wrist-3 angle is kept;
- shoulder (the wrist centre at distance d4 from the joint-1 axis): the two q1 branches coincide; closer
  than d4 the pose is unreachable;
- elbow (the arm fully stretched or folded): the two q3 branches coincide; beyond, the pose is unreachable.
Coinciding branches (every joint within 1e-7 rad) are returned once: at an exactly stretched elbow the two
q3 branches differ by ~1e-8 rad of rounding, and both reproduce the pose.
"""

from __future__ import annotations

import math

import numpy as np

from hriml.sensing.frames import RigidTransform

__all__ = [
    "DH_COLUMNS",
    "JOINT_LIMITS",
    "JOINT_NAMES",
    "MAX_REACH",
    "R_DOWN",
    "SHOULDER",
    "UR5_DH",
    "UnreachableError",
    "check_q",
    "fk",
    "fk_all",
    "fk_transform",
    "ik",
    "ik_branch",
    "ik_nearest",
    "ik_position",
    "jacobian",
    "manipulability",
]

#: column order of :data:`UR5_DH`
DH_COLUMNS: tuple[str, ...] = ("d", "a", "alpha")

#: The official UR5 (CB3) standard-DH table, one row per joint: (d [m], a [m], alpha [rad]); theta = q_i.
#: Link transform A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i) (Eq. 2).
UR5_DH = np.array(
    [
        [0.089159, 0.0, math.pi / 2],
        [0.0, -0.425, 0.0],
        [0.0, -0.39225, 0.0],
        [0.10915, 0.0, math.pi / 2],
        [0.09465, 0.0, -math.pi / 2],
        [0.0823, 0.0, 0.0],
    ]
)
UR5_DH.setflags(write=False)

D1, D4, D5, D6 = 0.089159, 0.10915, 0.09465, 0.0823
A2, A3 = -0.425, -0.39225
# cos/sin of alpha, exact (cos(pi/2) in floating point is 6e-17, not 0)
_CA = np.array([0.0, 1.0, 1.0, 0.0, 0.0, 1.0])
_SA = np.array([1.0, 0.0, 0.0, 1.0, -1.0, 0.0])
_D = UR5_DH[:, 0].copy()
_A = UR5_DH[:, 1].copy()

JOINT_NAMES: tuple[str, ...] = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")

#: Joint limits (6, 2) [rad]: every UR5 joint turns +-360 deg (UR5 user manual, "working range +-360 deg for all
#: joints"). The software can narrow them; these are the mechanical ones.
JOINT_LIMITS = np.array([[-2 * math.pi, 2 * math.pi]] * 6)
JOINT_LIMITS.setflags(write=False)

#: R, the theoretical workspace radius [m]: the UR5 datasheet's reach of 850 mm. UR's working-area drawings put
#: this sphere about the base joint; here its centre is the shoulder :data:`SHOULDER`, where joints 1 and 2 meet.
MAX_REACH = 0.85

#: The shoulder (joint-1 and joint-2 axes' intersection) in ``robot_base`` [m]: the centre of the reach sphere.
SHOULDER = np.array([0.0, 0.0, D1])
SHOULDER.setflags(write=False)

#: Tool pointing down: tool z along -z of ``robot_base``, tool x along +x (a half turn about x).
R_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
R_DOWN.setflags(write=False)

_LIMIT_TOL = 1e-9  # q exactly at +-2 pi is within the limits, up to rounding
_ROT_TOL = 1e-6  # a pose's rotation must be this close to orthonormal (then it is projected onto SO(3))
_WRIST_EPS = 1e-10  # |sin q5| below this: wrist singular, q6 free (pose error of a free q6 <= 2 pi * 1e-10)
_DUP_TOL = 1e-7  # branches closer than this (rad, wrapped, every joint) are one solution


class UnreachableError(ValueError):
    """No joint configuration of the UR5 reaches the pose (raised by :func:`ik_nearest`, :func:`ik_position`)."""


# ---------------------------------------------------------------------------------------------------- checks
def check_q(q, what: str = "q", limits: bool = True) -> np.ndarray:
    """``q`` as a float64 array ``(6,)`` or ``(N, 6)`` of joint angles [rad], else one ValueError naming it.

    Checks the shape, that every angle is finite, and (``limits=True``) that it lies within
    :data:`JOINT_LIMITS` (+-2 pi).
    """
    try:
        a = np.asarray(q, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what}: expected a numeric array (6,) or (N, 6) of UR5 joint angles in rad ({e})") from None
    if a.ndim not in (1, 2) or a.shape[-1] != 6:
        raise ValueError(f"{what}: expected shape (6,) or (N, 6) of UR5 joint angles in rad, got {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        j = idx[-1]
        raise ValueError(f"{what}: joint {j} ({JOINT_NAMES[j]}) at index {idx} is not finite ({a[idx]})")
    if limits:
        lo, hi = JOINT_LIMITS[:, 0] - _LIMIT_TOL, JOINT_LIMITS[:, 1] + _LIMIT_TOL
        out = (a < lo) | (a > hi)
        if out.any():
            idx = tuple(int(i) for i in np.argwhere(out)[0])
            j = idx[-1]
            raise ValueError(
                f"{what}: joint {j} ({JOINT_NAMES[j]}) at index {idx} = {a[idx]:.6g} rad is beyond the UR5 limits "
                f"[{JOINT_LIMITS[j, 0]:.6g}, {JOINT_LIMITS[j, 1]:.6g}] (+-2 pi)"
            )
    return a


def _check_pose(T, what: str = "T") -> np.ndarray:
    """A 4x4 pose ``tool -> robot_base`` (array or RigidTransform) as float64, its rotation projected onto SO(3)."""
    if isinstance(T, RigidTransform):
        if T.dst != "robot_base" or T.src != "tool":
            raise ValueError(f"{what}: expected a transform tool -> robot_base, got {T.src} -> {T.dst}")
        return T.matrix
    try:
        M = np.array(T, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what}: expected a 4x4 homogeneous pose tool -> robot_base ({e})") from None
    if M.shape != (4, 4):
        raise ValueError(f"{what}: expected a 4x4 homogeneous pose tool -> robot_base, got shape {M.shape}")
    if not np.isfinite(M).all():
        raise ValueError(f"{what}: the pose has non-finite entries: {M.tolist()}")
    if np.abs(M[3] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-9:
        raise ValueError(f"{what}: the last row of a homogeneous pose must be [0, 0, 0, 1], got {M[3].tolist()}")
    R = M[:3, :3]
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > _ROT_TOL or np.linalg.det(R) < 0:
        raise ValueError(
            f"{what}: the upper-left 3x3 must be a rotation (orthonormal, det +1); |R^T R - I| max = {err:.3g}, "
            f"det = {np.linalg.det(R):.6g}"
        )
    if err > 1e-12:
        U, _, Vt = np.linalg.svd(R)  # the nearest rotation: the pose the solutions reproduce to tol
        M[:3, :3] = U @ Vt
    return M


# ---------------------------------------------------------------------------------------------------- FK
def _links(q: np.ndarray) -> np.ndarray:
    """The six DH link transforms A_i(q_i) = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i), shape (..., 6, 4, 4)."""
    c, s = np.cos(q), np.sin(q)
    A = np.zeros(q.shape + (4, 4))
    A[..., 0, 0], A[..., 0, 1], A[..., 0, 2], A[..., 0, 3] = c, -s * _CA, s * _SA, _A * c
    A[..., 1, 0], A[..., 1, 1], A[..., 1, 2], A[..., 1, 3] = s, c * _CA, -c * _SA, _A * s
    A[..., 2, 1], A[..., 2, 2], A[..., 2, 3] = _SA, _CA, _D
    A[..., 3, 3] = 1.0
    return A


def fk(q) -> np.ndarray:
    """Base -> tool pose ``T_tool^robot_base`` (Eq. 2, j = 6): ``(4, 4)`` for q ``(6,)``, ``(N, 4, 4)`` for ``(N, 6)``.

    Any finite angles are accepted (the limits are checked by :func:`check_q` and by commands, not here).
    """
    q = check_q(q, limits=False)
    A = _links(q)
    T = A[..., 0, :, :]
    for i in range(1, 6):
        T = T @ A[..., i, :, :]
    return T


def fk_all(q) -> np.ndarray:
    """The 7 frames ``T_{r_j}^{robot_base}``, j = 0..6 (Eq. 2): ``(7, 4, 4)`` or ``(N, 7, 4, 4)``; frame 0 is I."""
    q = check_q(q, limits=False)
    A = _links(q)
    out = np.empty(q.shape[:-1] + (7, 4, 4))
    out[..., 0, :, :] = np.eye(4)
    for i in range(6):
        out[..., i + 1, :, :] = out[..., i, :, :] @ A[..., i, :, :]
    return out


def fk_transform(q) -> RigidTransform:
    """:func:`fk` of one configuration as a :class:`RigidTransform` ``tool -> robot_base``."""
    q = check_q(q, limits=False)
    if q.ndim != 1:
        raise ValueError(f"q: expected one configuration (6,), got {q.shape}")
    T = fk(q)
    return RigidTransform(T[:3, :3], T[:3, 3], "tool", "robot_base")


# ---------------------------------------------------------------------------------------------------- IK
def _rigid_inv(T: np.ndarray) -> np.ndarray:
    R = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros(T.shape)
    out[..., :3, :3] = R
    out[..., :3, 3] = -(R @ T[..., :3, 3:4])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def _ik_candidates(T: np.ndarray, q6_free: float) -> tuple[np.ndarray, str]:
    """Up to 8 candidate solutions (K, 6) of the closed form, unverified; with the reason when there are none."""
    R, p = T[:3, :3], T[:3, 3]
    p5 = p - D6 * R[:, 2]  # origin of frame 5 (the wrist point): the tool flange moved back along z6
    r = math.hypot(p5[0], p5[1])
    # q1: joint 1's rotation puts the wrist point at distance d4 from the plane of the arm,
    # (p5 - o1) . z1 = d4 with z1 = (sin q1, -cos q1, 0)  ->  r sin(q1 - psi) = d4
    if r < D4 * (1 - 1e-12):
        return np.empty((0, 6)), (
            f"the wrist point (flange - d6 z_tool) is {r:.4f} m from the joint-1 axis, closer than the shoulder "
            f"offset d4 = {D4} m"
        )
    psi = math.atan2(p5[1], p5[0])
    b = math.asin(min(1.0, D4 / r))
    q1 = np.array([psi + b, psi + math.pi - b])
    s1, c1 = np.sin(q1), np.cos(q1)
    # z1 in the tool frame is (c6 s5, -s6 s5, c5): q5 and q6 from z1's components along the tool axes
    u = R[0, 0] * s1 - R[1, 0] * c1  # z1 . x_tool = c6 s5
    v = R[0, 1] * s1 - R[1, 1] * c1  # z1 . y_tool = -s6 s5
    c5 = R[0, 2] * s1 - R[1, 2] * c1  # z1 . z_tool = c5
    s5abs = np.hypot(u, v)
    q1 = np.repeat(q1, 2)  # (q1, q5 sign): (a,+), (a,-), (b,+), (b,-)
    sign = np.tile([1.0, -1.0], 2)
    u, v, c5, s5abs = (np.repeat(x, 2) for x in (u, v, c5, s5abs))
    q5 = np.arctan2(sign * s5abs, c5)
    singular = s5abs < _WRIST_EPS
    q6 = np.where(singular, q6_free, np.arctan2(-v * sign, u * sign))
    # the planar 3R chain of joints 2-4: M = A2 A3 Rz(q4) = A1^-1 T A6^-1 A5^-1 (Tz(d4) Rx(pi/2))^-1
    z = np.zeros(4)
    L = _links(np.stack([q1, z, z, z, q5, q6], axis=1))
    A4c = _links(np.zeros(6))[3]  # Tz(d4) Rx(pi/2)
    M = _rigid_inv(L[:, 0]) @ T @ _rigid_inv(L[:, 5]) @ _rigid_inv(L[:, 4]) @ _rigid_inv(A4c)
    px, py = M[:, 0, 3], M[:, 1, 3]
    phi = np.arctan2(M[:, 1, 0], M[:, 0, 0])  # q2 + q3 + q4
    c3 = (px**2 + py**2 - A2**2 - A3**2) / (2 * A2 * A3)
    ok = np.abs(c3) <= 1 + 1e-9  # beyond: this branch cannot close the elbow; fk verification settles the rest
    if not ok.any():
        L = np.hypot(px, py)
        return np.empty((0, 6)), (
            f"the shoulder-to-wrist distance in the arm plane ({', '.join(f'{x:.4f}' for x in L)} m over the "
            f"branches) is outside the elbow's range [{abs(abs(A2) - abs(A3)):.5f}, {abs(A2) + abs(A3):.5f}] m"
        )
    c3 = np.clip(c3, -1.0, 1.0)
    s3 = np.sqrt(1.0 - c3**2)
    out = []
    for e in (1.0, -1.0):  # elbow branches
        q3 = np.arctan2(e * s3, c3)
        q2 = np.arctan2(py, px) - np.arctan2(A3 * e * s3, A2 + A3 * c3)
        q4 = phi - q2 - q3
        out.append(np.stack([q1, q2, q3, q4, q5, q6], axis=1))
    Q = np.stack(out, axis=1).reshape(8, 6)  # order: q1 branch, q5 branch, q3 branch
    return Q[np.repeat(ok, 2)], ""


def _pose_error(Q: np.ndarray, T: np.ndarray) -> np.ndarray:
    """max |fk(q) - T| over the 3x4 upper block, per row of Q."""
    return np.abs(fk(Q)[:, :3, :] - T[:3, :]).reshape(len(Q), -1).max(axis=1)


def _near(Q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Each angle moved by a multiple of 2 pi to the equivalent nearest ``q_ref``, within the joint limits."""
    Qn = q_ref + _wrap(Q - q_ref)
    Qn = np.where(Qn > JOINT_LIMITS[:, 1], Qn - 2 * math.pi, Qn)
    return np.where(Qn < JOINT_LIMITS[:, 0], Qn + 2 * math.pi, Qn)


def _solve(T, q_ref, tol: float) -> tuple[np.ndarray, str, np.ndarray]:
    T = _check_pose(T)
    if q_ref is not None:
        q_ref = check_q(q_ref, "q_ref")
        if q_ref.ndim != 1:
            raise ValueError(f"q_ref: expected one configuration (6,), got {q_ref.shape}")
    Q, reason = _ik_candidates(T, 0.0 if q_ref is None else float(q_ref[5]))
    if len(Q):
        Q = _wrap(Q)
        err = _pose_error(Q, T)
        if not (err <= tol).any():
            reason = f"no branch reproduces the pose within {tol:g} (best error {err.min():.3g})"
        Q = Q[err <= tol]
        close = (np.abs(_wrap(Q[:, None] - Q[None])).max(axis=-1) <= _DUP_TOL).tolist()
        keep: list[int] = []  # coinciding branches (at singular poses) once
        for i in range(len(Q)):
            if not any(close[i][k] for k in keep):
                keep.append(i)
        Q = Q[keep]
        if q_ref is not None and len(Q):
            Q = _near(Q, q_ref)
            Q = Q[np.argsort(np.linalg.norm(Q - q_ref, axis=1), kind="stable")]
    return Q, reason, T


def ik(T, q_ref=None, tol: float = 1e-9) -> np.ndarray:
    """All joint solutions ``(K, 6)``, K <= 8, of the pose ``T`` (``tool -> robot_base``, 4x4 or RigidTransform).

    Each row satisfies ``max |fk(q) - T| <= tol`` (translation in m, rotation entries). Without ``q_ref`` the
    angles are wrapped to [-pi, pi) and rows come in branch order (q1, q5, q3 branch); with ``q_ref`` (6,) each
    angle is the 2 pi-equivalent nearest ``q_ref`` within the +-2 pi limits and rows are sorted by the Euclidean
    joint distance to ``q_ref``, nearest first. At the wrist singularity q6 = ``q_ref[5]`` (0 without it).
    An unreachable pose gives an empty ``(0, 6)`` array.
    """
    tol = _tol(tol)
    return _solve(T, q_ref, tol)[0]


def ik_branch(q) -> tuple[int, int, int]:
    """The IK branch of the configuration ``q`` (6,): ``(shoulder, wrist, elbow)`` as signs +1 / -1, in the terms of
    the closed form (:func:`ik`): shoulder +1 for q1 = psi + asin(d4 / r), -1 for psi + pi - asin(d4 / r) (psi, r:
    the wrist point's azimuth and distance from the joint-1 axis), i.e. the sign of cos(q1 - psi); wrist the sign of
    sin q5; elbow the sign of sin q3. 0 exactly at a singular configuration, where two branches meet. The 8
    solutions of a regular pose have the 8 different branches; a continuous motion changes a branch only through
    a singularity."""
    q = check_q(q, "q", limits=False)
    if q.ndim != 1:
        raise ValueError(f"ik_branch: expected one configuration (6,), got {q.shape}")
    T = fk(q)
    p5 = T[:3, 3] - D6 * T[:3, 2]  # the wrist point (origin of frame 5)
    psi = math.atan2(p5[1], p5[0])
    return (int(np.sign(math.cos(q[0] - psi))), int(np.sign(math.sin(q[4]))), int(np.sign(math.sin(q[2]))))


def ik_nearest(T, q_ref, tol: float = 1e-9) -> np.ndarray:
    """The solution ``(6,)`` of ``T`` nearest ``q_ref``; :class:`UnreachableError` naming the pose when none."""
    tol = _tol(tol)
    Q, reason, M = _solve(T, q_ref, tol)
    if len(Q) == 0:
        raise UnreachableError(_describe(M) + ": " + reason)
    return Q[0]


def ik_position(p, q_ref, orientation=None, tol: float = 1e-9) -> np.ndarray:
    """The solution ``(6,)`` nearest ``q_ref`` that puts the tool flange at ``p`` (3,) in ``robot_base``.

    ``orientation`` is the tool's rotation (3, 3) in ``robot_base``; ``None`` is :data:`R_DOWN` (tool z pointing
    down). :class:`UnreachableError` names the position when no solution exists.
    """
    p = np.asarray(p, dtype=np.float64)
    if p.shape != (3,) or not np.isfinite(p).all():
        raise ValueError(f"p: expected a finite tool position (3,) in robot_base [m], got {p.tolist()}")
    R = R_DOWN if orientation is None else np.asarray(orientation, dtype=np.float64)
    if R.shape != (3, 3):
        raise ValueError(f"orientation: expected a rotation matrix (3, 3) in robot_base, got shape {R.shape}")
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return ik_nearest(T, q_ref, tol)


def _tol(tol) -> float:
    t = float(tol) if np.isscalar(tol) else float("nan")
    if not (math.isfinite(t) and t > 0):
        raise ValueError(f"tol: expected a finite number > 0, got {tol!r}")
    return t


def _describe(T: np.ndarray) -> str:
    return (
        f"pose not reachable by the UR5: tool at {np.round(T[:3, 3], 5).tolist()} m in robot_base "
        f"(tool z {np.round(T[:3, 2], 4).tolist()})"
    )


# ---------------------------------------------------------------------------------------------------- Jacobian
def jacobian(q) -> np.ndarray:
    """Geometric Jacobian ``(6, 6)`` or ``(N, 6, 6)``: rows (v_x, v_y, v_z, w_x, w_y, w_z) of the tool flange in
    ``robot_base``; column i = [z_{i-1} x (p_tool - o_{i-1}); z_{i-1}]."""
    F = fk_all(q)
    z = F[..., :6, :3, 2]
    o = F[..., :6, :3, 3]
    pe = F[..., 6:7, :3, 3]
    J = np.concatenate([np.cross(z, pe - o), z], axis=-1)  # (..., 6 joints, 6)
    return np.swapaxes(J, -1, -2)


def manipulability(q) -> np.ndarray | float:
    """Yoshikawa's manipulability sqrt(det(J J^T)) = |det J|: 0 at a singular configuration."""
    d = np.abs(np.linalg.det(jacobian(q)))
    return float(d) if np.ndim(d) == 0 else d
