"""Synthetic action data for the seed's (002, §3.4) action recognizer: T-Pose, Sit, Stand, Operate.

The seed builds its action data set from the outputs of its 2D pose branch on its own recordings (§5.2,
Fig. 8), which are not available. This module generates the same kind of sample: one person's 15
``PANOPTIC15`` joints as 2D pixel locations in a 455 x 256 image (the seed's network input size), labelled
with one of ``ACTIONS``.

Poses (3D, ``world`` frame, metres, z up) are built from the kinematic pieces of ``hriml.data.synthetic``
(the same subjects, rigid bones, trunk FK and two-link IK), then converted INHARD17 -> PANOPTIC15 (the
Panoptic ``nose`` is the head centre, see ``skeleton.JOINT_ALIASES``):

- **T-Pose**: upright, both arms horizontal sideways (elevation sd 3.4 deg, forward/back sd 4.6 deg), elbows
  straight (wrist at the arm's full reach), small trunk and head jitter, standing legs.
- **Sit**: hip joints at chair height: thighs within +-7 deg of horizontal, shanks within -14..+20 deg of
  vertical (knees ~70-110 deg), feet on the floor, legs from the two-link IK (knee up/forward); trunk lean
  -9..+17 deg; hands on the lap (on the thighs, 60 %) or on a table in front at about elbow height (40 %).
  The pelvis ends up ~0.24 x stature (0.37-0.47 m) lower than standing.
- **Stand**: upright with pelvis sway (sd 2 cm), feet planted apart, trunk and head jitter, arms hanging
  (elbows slightly bent, hands slightly forward/outward).
- **Operate**: frames of ``generate_sequence`` (bench work at 10 FPS) restricted to ``OPERATE_TASKS``
  (the working tasks; not ``idle`` nor ``reach_overhead``), keeping only frames in which at least one wrist
  is more than 0.2 m from where it would hang (a hand at work, not at rest).

Every sample gets a random world heading (uniform) and floor position (+-3 m), and its own camera: an ideal
pinhole (``intrinsics_for`` : ``hfov_deg`` = 80 across the image width, square pixels, principal point at the
centre) at a horizontal distance 2-5 m from the pelvis, at a uniform azimuth, at height 1-2 m, looking at
the body's vertical middle (+-10 cm jitter). The 3D joints are projected with ``Intrinsics.project`` after
``RigidTransform.look_at``; pixel noise (sd ``pixel_noise``, default 1 px) imitates a 2D detector.
A joint outside the image, or dropped at random (``joint_dropout``, default 3 %, never the neck or the
pelvis), is NaN with confidence 0; a sample whose neck or pelvis falls outside the image gets a new camera.

Input normalisation (``normalise_2d``, used identically by training and ``ActionClassifier.predict``):
pixels minus the neck's pixel, divided by the 2D torso length ``|neck - pelvis|`` in pixels. This removes
the image position and the camera distance while keeping the body's proportions (a seated person's legs are
short relative to the torso in the image, a T-pose's wrists far from the neck). Missing joints stay NaN; a
sample lacking the neck or the pelvis (or with a torso under 1 px) cannot be normalised: all NaN.

Hand-written: no library generates labelled 2D poses of these four actions.
"""

from __future__ import annotations

import numpy as np

from hriml.data.action_features import ACTIONS, check_pixels, normalise_2d
from hriml.data.synthetic import (
    Subject,
    _apply,
    _ik2,
    _pelvis_height,
    _rz,
    _shoulder,
    _trunk,
    _unit,
    _wrist_reach,
    generate_sequence,
    make_subjects,
)
from hriml.sensing.pinhole import Intrinsics
from hriml.skeleton import INHARD17, PANOPTIC15, convert_layout

__all__ = [
    "ACTIONS",
    "OPERATE_TASKS",
    "intrinsics_for",
    "action_poses",
    "make_action_dataset",
    "normalise_2d",
    "check_pixels",
]

OPERATE_TASKS: tuple[str, ...] = (
    "reach", "pick", "place", "screw", "hold", "handover_to_robot", "handover_from_robot",
    "inspect", "wipe", "push", "pull",
)  # fmt: skip

_NECK = PANOPTIC15.index("neck")
_PELVIS = PANOPTIC15.index("pelvis")
_SIDE = {"r": -1.0, "l": 1.0}


def intrinsics_for(image_size=(455, 256), hfov_deg: float = 80.0) -> Intrinsics:
    """The data set's pinhole: ``image_size = (width, height)``, ``hfov_deg`` across the width, square pixels."""
    w, h = (int(v) for v in image_size)
    return Intrinsics.from_fov(w, h, hfov_deg)


# -------------------------------------------------------------------------------------- 3D poses


def _standing_lower(sub: Subject, rng, n: int, torso: np.ndarray, sway_sd: float):
    """Pelvis, trunk and legs of a standing person at the base origin facing +x (base frame)."""
    feet = {}
    for h in "rl":
        lat = _SIDE[h] * sub.hip_half_width * rng.uniform(0.9, 2.2, n)
        feet[h] = np.stack([rng.normal(0.0, 0.05, n), lat], axis=-1)
    R_pel = _rz(0.3 * torso[:, 2])
    pxy = rng.normal(0.0, sway_sd, (n, 2))
    z, hips_off = _pelvis_height(sub, pxy, R_pel, feet)
    pelvis = np.concatenate([pxy, z[:, None]], axis=-1)
    trunk = _trunk(sub, np.zeros((n, 3)), torso, pelvis)
    J = {k: trunk[k] for k in ("pelvis", "spine", "chest", "neck")}
    fwd = R_pel[:, :, 0]
    for h in "rl":
        hip = pelvis + hips_off[h]
        ankle_t = np.concatenate([feet[h], np.full((n, 1), sub.ankle_height)], axis=-1)
        J[h + "_hip"] = hip
        J[h + "_knee"], J[h + "_ankle"] = _ik2(hip, ankle_t, sub.thigh, sub.shank, fwd)
    return J, trunk


def _arm(sub: Subject, J: dict, trunk: dict, h: str, W: np.ndarray, hint: np.ndarray, reach: bool = True):
    side = _SIDE[h]
    if reach:
        S, W = _wrist_reach(sub, trunk, side, W)
    else:
        S = _shoulder(sub, trunk, side)
    J[h + "_shoulder"] = S
    J[h + "_elbow"], J[h + "_wrist"] = _ik2(S, W, sub.upper_arm, sub.forearm, hint, np.radians(145.0))


def _head(sub: Subject, rng, J: dict, trunk: dict, n: int, tilt_range=(0.05, 0.35), yaw_sd=0.3):
    chest_x = trunk["R_chest"][:, :, 0]
    yaw = np.arctan2(chest_x[:, 1], chest_x[:, 0]) + rng.normal(0.0, yaw_sd, n)
    tilt = rng.uniform(*tilt_range, n)
    d = np.stack([np.sin(tilt) * np.cos(yaw), np.sin(tilt) * np.sin(yaw), np.cos(tilt)], axis=-1)
    J["head"] = J["neck"] + sub.head * d


def _tpose(sub: Subject, rng, n: int) -> np.ndarray:
    torso = rng.normal(0.0, 0.03, (n, 3))
    J, trunk = _standing_lower(sub, rng, n, torso, 0.015)
    for h in "rl":
        side = _SIDE[h]
        e = rng.normal(0.0, 0.06, n)  # elevation
        f = rng.normal(0.0, 0.08, n)  # forward (+) / back
        d_loc = np.stack([np.sin(f) * np.cos(e), side * np.cos(f) * np.cos(e), np.sin(e)], axis=-1)
        S = _shoulder(sub, trunk, side)
        W = S + sub.arm_length * _apply(trunk["R_chest"], d_loc)  # full reach: ik2 clamps -> straight elbow
        _arm(sub, J, trunk, h, W, np.array([0.0, 0.0, -1.0]) + 0.3 * trunk["R_chest"][:, :, 0], reach=False)
    _head(sub, rng, J, trunk, n, (0.0, 0.25), 0.2)
    return np.stack([J[j] for j in INHARD17.joints], axis=1)


def _stand(sub: Subject, rng, n: int) -> np.ndarray:
    torso = np.stack([rng.normal(0.02, 0.04, n), rng.normal(0.0, 0.03, n), rng.normal(0.0, 0.1, n)], -1)
    J, trunk = _standing_lower(sub, rng, n, torso, 0.02)
    Rc = trunk["R_chest"]
    for h in "rl":
        side = _SIDE[h]
        S = _shoulder(sub, trunk, side)
        d_loc = _unit(np.stack([rng.normal(0.06, 0.06, n), side * rng.uniform(0.02, 0.15, n), -np.ones(n)], -1))
        W = S + sub.arm_length * rng.uniform(0.93, 0.99, n)[:, None] * _apply(Rc, d_loc)
        hint = _apply(Rc, np.array([-1.0, 0.0, 0.0])) + side * 0.3 * Rc[:, :, 1]
        _arm(sub, J, trunk, h, W, hint, reach=False)
    _head(sub, rng, J, trunk, n)
    return np.stack([J[j] for j in INHARD17.joints], axis=1)


def _sit(sub: Subject, rng, n: int) -> np.ndarray:
    a_t = rng.uniform(-0.12, 0.12, n)  # thigh pitch (knee above the hip: +)
    beta = rng.uniform(-0.25, 0.35, n)  # shank from vertical (ankle in front of the knee: +)
    hip_z = sub.ankle_height - sub.thigh * np.sin(a_t) + sub.shank * np.cos(beta)
    torso = np.stack([rng.uniform(-0.15, 0.3, n), rng.normal(0.0, 0.04, n), rng.normal(0.0, 0.1, n)], -1)
    R_pel = _rz(0.3 * torso[:, 2])
    pelvis = np.concatenate([rng.normal(0.0, 0.02, (n, 2)), (hip_z + sub.hip_drop)[:, None]], axis=-1)
    trunk = _trunk(sub, np.zeros((n, 3)), torso, pelvis)
    J = {k: trunk[k] for k in ("pelvis", "spine", "chest", "neck")}
    fwd, left = R_pel[:, :, 0], R_pel[:, :, 1]
    up = np.array([0.0, 0.0, 1.0])
    for h in "rl":
        side = _SIDE[h]
        hip = pelvis + _apply(R_pel, np.array([0.0, side * sub.hip_half_width, -sub.hip_drop]))
        spread = side * sub.hip_half_width * rng.uniform(0.0, 0.8, n)
        a, b = a_t + rng.normal(0.0, 0.03, n), beta + rng.normal(0.0, 0.05, n)
        knee_t = hip + sub.thigh * (np.cos(a)[:, None] * fwd + np.sin(a)[:, None] * up) + spread[:, None] * left
        ankle_t = knee_t + sub.shank * (np.sin(b)[:, None] * fwd - np.cos(b)[:, None] * up)
        J[h + "_hip"] = hip
        J[h + "_knee"], J[h + "_ankle"] = _ik2(hip, ankle_t, sub.thigh, sub.shank, fwd + up)
    table = rng.random(n) < 0.4
    for h in "rl":
        side = _SIDE[h]
        knee = J[h + "_knee"]
        lap = J[h + "_hip"] + rng.uniform(0.5, 0.9, n)[:, None] * (knee - J[h + "_hip"]) + 0.08 * up
        lap = lap - side * rng.uniform(0.0, 0.06, n)[:, None] * left
        tab = pelvis + rng.uniform(0.3, 0.55, n)[:, None] * fwd + side * rng.uniform(0.08, 0.3, n)[:, None] * left
        tab[:, 2] = hip_z + rng.uniform(0.2, 0.35, n)
        W = np.where(table[:, None], tab, lap)
        hint = np.array([0.0, 0.0, -1.0]) - 0.4 * fwd + side * 0.3 * left
        _arm(sub, J, trunk, h, W, hint)
    _head(sub, rng, J, trunk, n, (0.1, 0.6), 0.3)
    return np.stack([J[j] for j in INHARD17.joints], axis=1)


def _operate(sub: Subject, rng, n: int) -> np.ndarray:
    got, total = [], 0
    shoulders = [INHARD17.index(j) for j in ("r_shoulder", "l_shoulder")]
    wrists = [INHARD17.index(j) for j in ("r_wrist", "l_wrist")]
    for _ in range(50):
        tasks = list(rng.permutation(OPERATE_TASKS))
        speed = ("slow", "medium", "fast")[rng.integers(3)]
        seq = generate_sequence(sub, rng, speed=speed, tasks=tasks, duration_s=max(30.0, 0.25 * n), fps=10.0)
        P = seq.poses.astype(np.float64)
        hang = P[:, shoulders] - np.array([0.0, 0.0, 0.9 * sub.arm_length])
        work = (np.linalg.norm(P[:, wrists] - hang, axis=-1) > 0.2).any(axis=-1)
        got.append(P[work])
        total += int(work.sum())
        if total >= n:
            break
    P = np.concatenate(got)
    return P[rng.choice(len(P), n, replace=len(P) < n)]


_BUILDERS = {"T-Pose": _tpose, "Sit": _sit, "Stand": _stand}


def action_poses(sub: Subject, action: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` poses ``(n, 15, 3)`` (PANOPTIC15, world frame, metres, z up) of ``sub`` doing ``action``."""
    if action not in ACTIONS:
        raise ValueError(f"action_poses: action must be one of {ACTIONS}, got {action!r}")
    if action == "Operate":
        P = _operate(sub, rng, n)  # already placed in the world by generate_sequence
    else:
        P = _BUILDERS[action](sub, rng, n)
        yaw = rng.uniform(-np.pi, np.pi, n)
        origin = np.concatenate([rng.uniform(-3.0, 3.0, (n, 2)), np.zeros((n, 1))], axis=-1)
        P = np.einsum("nij,nkj->nki", _rz(yaw), P) + origin[:, None]
    return convert_layout(P, INHARD17, PANOPTIC15).astype(np.float64)


# -------------------------------------------------------------------------------------- cameras


def _look_at_batch(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World-from-camera rotations ``(N, 3, 3)`` as ``RigidTransform.look_at`` builds them (up = +z)."""
    z = _unit(target - eye)
    x = _unit(np.cross(z, np.array([0.0, 0.0, 1.0])))
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def _project(P: np.ndarray, eye: np.ndarray, target: np.ndarray, K: Intrinsics) -> np.ndarray:
    R = _look_at_batch(eye, target)  # camera -> world
    cam = np.einsum("nji,nkj->nki", R, P - eye[:, None])  # R^T (p - eye)
    uv, _ = K.project(cam)
    return uv


def make_action_dataset(
    n_per_class: int,
    seed: int = 0,
    image_size=(455, 256),
    n_subjects: int = 16,
    hfov_deg: float = 80.0,
    pixel_noise: float = 1.0,
    joint_dropout: float = 0.03,
):
    """The synthetic action data set: ``(X (M, 15, 2) float32 pixels, y (M,) int64, meta)``.

    ``M = 4 n_per_class``, balanced over ``ACTIONS`` (``y`` indexes it) and spread evenly over ``n_subjects``
    subjects of ``make_subjects(n_subjects, seed)``. Subject ``i``'s samples of class ``c`` depend only on
    ``(seed, i, c)`` and the counts. NaN = joint missing (outside the image or dropped). ``meta``:
    ``subject`` (M,) int subject index, ``subject_ids``, ``poses_world`` (M, 15, 3), ``eye`` and ``target``
    (M, 3) of each sample's camera (world; ``RigidTransform.look_at(eye, target)`` is its camera-to-world),
    ``intrinsics``, ``confidence`` (M, 15), ``actions``, ``layout``, ``frame``.
    """
    if int(n_per_class) < 1:
        raise ValueError(f"make_action_dataset: n_per_class must be >= 1, got {n_per_class}")
    if not 0.0 <= joint_dropout < 1.0:
        raise ValueError(f"make_action_dataset: joint_dropout must be in [0, 1), got {joint_dropout}")
    n_per_class = int(n_per_class)
    K = intrinsics_for(image_size, hfov_deg)
    subjects = make_subjects(n_subjects, seed)
    counts = np.full(n_subjects, n_per_class // n_subjects)
    counts[: n_per_class % n_subjects] += 1
    Ps, ys, ss = [], [], []
    for c, action in enumerate(ACTIONS):
        for i, sub in enumerate(subjects):
            if counts[i] == 0:
                continue
            rng = np.random.default_rng(np.random.SeedSequence([seed, 0xAC7, i, c]))
            Ps.append(action_poses(sub, action, int(counts[i]), rng))
            ys.append(np.full(counts[i], c, dtype=np.int64))
            ss.append(np.full(counts[i], i, dtype=np.int64))
    P, y, subj = np.concatenate(Ps), np.concatenate(ys), np.concatenate(ss)
    M = len(y)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xCA3]))
    eye, target = np.zeros((M, 3)), np.zeros((M, 3))
    uv = np.full((M, PANOPTIC15.n_joints, 2), np.nan)
    todo = np.arange(M)
    for _ in range(20):
        m = len(todo)
        pel = P[todo, _PELVIS]
        az, d = rng.uniform(-np.pi, np.pi, m), rng.uniform(2.0, 5.0, m)
        e = np.stack([pel[:, 0] + d * np.cos(az), pel[:, 1] + d * np.sin(az), rng.uniform(1.0, 2.0, m)], -1)
        zc = 0.5 * (P[todo, :, 2].max(axis=1) + P[todo, :, 2].min(axis=1))
        t = np.stack([pel[:, 0], pel[:, 1], zc], -1) + rng.normal(0.0, 0.1, (m, 3))
        q = _project(P[todo], e, t, K)
        q = q + rng.normal(0.0, pixel_noise, q.shape) if pixel_noise > 0 else q
        q[~K.in_image(q)] = np.nan
        eye[todo], target[todo], uv[todo] = e, t, q
        bad = ~np.isfinite(q[:, [_NECK, _PELVIS]]).all(axis=(1, 2))
        todo = todo[bad]
        if len(todo) == 0:
            break
    if len(todo):
        raise RuntimeError(f"make_action_dataset: {len(todo)} samples found no camera that sees neck and pelvis")
    if joint_dropout > 0:
        drop = rng.random((M, PANOPTIC15.n_joints)) < joint_dropout
        drop[:, [_NECK, _PELVIS]] = False
        uv[drop] = np.nan
    X = uv.astype(np.float32)
    conf = np.isfinite(X).all(axis=-1).astype(np.float32)
    meta = {
        "subject": subj,
        "subject_ids": [s.id for s in subjects],
        "poses_world": P.astype(np.float32),
        "eye": eye,
        "target": target,
        "intrinsics": K,
        "confidence": conf,
        "actions": ACTIONS,
        "layout": PANOPTIC15.name,
        "frame": "world",
        "image_size": (K.width, K.height),
    }
    return X, y, meta
