"""INHARD-like synthetic motion: the embedded default data set of every hriml job.

The pose-prediction seed (§III) trains on INHARD: 17 body joints of 16 subjects captured at 120 FPS while
they perform 13 industrial tasks beside a robot arm; the model sees it resampled to 15 FPS. INHARD cannot be
downloaded here, so this module generates motion with the same shape: 16 subjects, 13 tasks, 120 FPS,
``INHARD17`` layout, metres, ``world`` frame with z up.

Hand-written, because no library generates this: motion-synthesis libraries either replay captured data
(which we do not have) or need a trained generative model. The generator is a small procedural model of a
worker at a bench, built from standard pieces of the motor-control literature:

- **Anthropometry.** Segment lengths are fractions of stature after Drillis & Contini (1966, "Body segment
  parameters", NYU tech. rep. 1166-03) as tabulated by Winter (2009, *Biomechanics and Motor Control of
  Human Movement*, 4th ed., Fig. 4.1): ankle height 0.039 H, shank 0.246 H, thigh 0.245 H, upper arm
  0.186 H, forearm 0.146 H, shoulder width 0.259 H, shoulder height 0.818 H, chin 0.870 H. The trunk split
  (lumbar / thoracic / cervical / head) and the hip-joint offsets are approximations chosen to land the
  shoulders at 0.818 H and the head centre near 0.93 H. Each subject scales each segment by a small
  personal factor (sd 3 %).
- **Point-to-point reaching** follows the minimum-jerk profile of Flash & Hogan (1985, J. Neurosci. 5(7)):
  ``x(s) = x0 + (x1 - x0)(10 s^3 - 15 s^4 + 6 s^5)``, whose peak speed is ``1.875 |x1 - x0| / T``; a
  movement's duration ``T`` is set from a peak wrist speed drawn per speed class (``slow`` 0.3-0.6,
  ``medium`` 0.6-1.2, ``fast`` 1.2-2.0 m/s, times the subject's speed factor).
- **Task scripts** (13, see ``TASKS``) chain wrist targets, holds and periodic sub-motions (screwing = small
  wrist circles, wiping = strokes, inspecting = head/torso turns while both hands turn an object). The
  non-dominant hand assists (holds the part, braces on the bench, joins bimanual lifts) or hangs at rest.
- **Coupling.** The trunk leans and twists just enough to bring the targets within 90 % of arm reach
  (solved per movement), the shoulders protract on long reaches, and the head looks at the active hand's
  target (or the robot) with a short lead, as gaze does in reaching.
- **Rigid bones by construction.** Poses come from forward kinematics: trunk joints from rotations of
  fixed-length segments, arms and legs from an analytic two-link IK (shoulder-elbow-wrist with an elbow
  swivel angle; hip-knee-ankle with the knee forward). Physiological noise is smooth (sums of sinusoids
  below 2 Hz) and enters through the angles and the IK targets only, so every bone keeps its length to
  float32 precision.
- **Scene.** Per sequence the worker stands at a random world position and heading (yaw about z), in front
  of a bench of random height with the robot's hand-over zone across it; the pelvis sways and the worker
  sometimes steps (min-jerk foot transfers with a lift), feet otherwise planted at ankle height.

A generated *sequence* is one work session: a subject performs a chain of task instances back to back for
``duration_s`` seconds (an instance lasts 4-10 s at medium/fast speed, up to ~15 s when slow; an instance
shorter than 4 s is padded with a hold). ``MotionSequence.task`` is the task name when one task is
repeated, else ``"session"``; ``meta["task_per_frame"]`` holds per-frame indices into ``TASKS`` and
``meta["task_segments"]`` the instances (start/end frame, whether complete). ``generate_dataset`` walks
each subject through shuffled rounds of all tasks so every subject does every task; sequence ``j`` of
subject ``i`` draws from ``SeedSequence([seed, i, j])``, so a data set is a pure function of its seed.

Regenerate the statistics next to the data with ``hriml-bench synthetic-stats --out data/synthetic``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from hriml.data.sequence import MotionSequence
from hriml.files import atomic_write_text
from hriml.skeleton import INHARD17

__all__ = [
    "TASKS",
    "SPEEDS",
    "PEAK_WRIST_SPEED",
    "ANTHROPOMETRIC_RATIOS",
    "Subject",
    "make_subjects",
    "minimum_jerk",
    "generate_sequence",
    "generate_dataset",
    "split_by_subject",
    "wrist_speeds",
    "dataset_statistics",
    "write_statistics",
]

TASKS: tuple[str, ...] = (
    "reach",
    "pick",
    "place",
    "screw",
    "hold",
    "handover_to_robot",
    "handover_from_robot",
    "inspect",
    "wipe",
    "push",
    "pull",
    "reach_overhead",
    "idle",
)
SPEEDS: tuple[str, ...] = ("slow", "medium", "fast")

#: range of the drawn peak wrist speed of one point-to-point movement (m/s), before the subject's factor
PEAK_WRIST_SPEED: dict[str, tuple[float, float]] = {"slow": (0.3, 0.6), "medium": (0.6, 1.2), "fast": (1.2, 2.0)}
_HOLD_FACTOR = {"slow": 1.1, "medium": 1.0, "fast": 0.75}  # scales holds and waits
_CYCLE_FACTOR = {"slow": 0.7, "medium": 1.0, "fast": 1.35}  # scales the frequency of periodic sub-motions

#: segment length / stature (Drillis & Contini 1966; Winter 2009 Fig. 4.1; trunk split approximated)
ANTHROPOMETRIC_RATIOS: dict[str, float] = {
    "ankle_height": 0.039,  # floor to ankle joint (Winter)
    "shank": 0.246,  # knee 0.285 H - ankle 0.039 H (Winter)
    "thigh": 0.245,  # hip 0.530 H - knee 0.285 H (Winter)
    "hip_half_width": 0.052,  # pelvis centre to hip joint centre, lateral (approx.)
    "hip_drop": 0.020,  # pelvis root above the hip joint centres (approx.)
    "lumbar": 0.080,  # pelvis -> spine
    "thoracic": 0.120,  # spine -> chest
    "cervical": 0.110,  # chest -> neck (C7 at ~0.86 H, below the chin at 0.870 H)
    "head": 0.070,  # neck -> head centre (~0.93 H)
    "shoulder_half_width": 0.1295,  # half of the 0.259 H shoulder width (Winter)
    "shoulder_rise": 0.068,  # chest joint to shoulder height 0.818 H (Winter)
    "upper_arm": 0.186,  # shoulder -> elbow (Winter)
    "forearm": 0.146,  # elbow -> wrist (Winter)
}

_LEG_EXTENSION = 0.996  # nominal hip-ankle distance / leg length when standing (knees ~10 deg soft)
_MAX_ELBOW_FLEXION = np.radians(145.0)
_REACH_LIMIT = 0.90  # the trunk leans until targets are within this fraction of arm reach


def minimum_jerk(s: np.ndarray | float, derivative: int = 0) -> np.ndarray:
    """Flash & Hogan (1985) minimum-jerk profile on normalised time ``s`` in [0, 1] (clipped).

    ``derivative`` 0: ``10 s^3 - 15 s^4 + 6 s^5`` (0 -> 1); 1: its d/ds; 2: its d^2/ds^2. Velocity and
    acceleration vanish at both ends; the peak velocity is 1.875 at ``s = 0.5``.
    """
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    if derivative == 0:
        return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
    if derivative == 1:
        return 30.0 * s**2 * (1.0 - s) ** 2
    if derivative == 2:
        return 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
    raise ValueError(f"minimum_jerk: derivative must be 0, 1 or 2, got {derivative!r}")


# ----------------------------------------------------------------------------------------------- subjects


@dataclass(frozen=True)
class Subject:
    """One synthetic worker. Lengths in metres; ``handedness`` is ``"right"`` or ``"left"``."""

    id: str
    stature: float
    ankle_height: float
    shank: float
    thigh: float
    hip_half_width: float
    hip_drop: float
    lumbar: float
    thoracic: float
    cervical: float
    head: float
    shoulder_half_width: float
    shoulder_rise: float
    upper_arm: float
    forearm: float
    handedness: str
    speed_factor: float

    @property
    def arm_length(self) -> float:
        return self.upper_arm + self.forearm

    @property
    def leg_length(self) -> float:
        return self.thigh + self.shank

    def bone_lengths(self) -> dict[str, float]:
        """The length every ``INHARD17`` bone has in this subject's poses, keyed ``"parent-child"``."""
        shoulder = float(np.hypot(self.shoulder_half_width, self.shoulder_rise))
        hip = float(np.hypot(self.hip_half_width, self.hip_drop))
        by_child = {
            "spine": self.lumbar, "chest": self.thoracic, "neck": self.cervical, "head": self.head,
            "r_shoulder": shoulder, "l_shoulder": shoulder, "r_elbow": self.upper_arm, "l_elbow": self.upper_arm,
            "r_wrist": self.forearm, "l_wrist": self.forearm, "r_hip": hip, "l_hip": hip,
            "r_knee": self.thigh, "l_knee": self.thigh, "r_ankle": self.shank, "l_ankle": self.shank,
        }  # fmt: skip
        return {_bone_name(c, p): by_child[INHARD17.joints[c]] for c, p in INHARD17.bones}


def _bone_name(child: int, parent: int) -> str:
    return f"{INHARD17.joints[parent]}-{INHARD17.joints[child]}"


def make_subjects(n: int = 16, seed: int = 0) -> list[Subject]:
    """``n`` subjects ``S01..``; subject ``i`` depends only on ``(seed, i)``, not on ``n``.

    Stature: a 50/50 mix of N(1.63, 0.065) and N(1.76, 0.065) m, redrawn until inside [1.55, 1.95]; each
    segment = ratio x stature x (1 + N(0, 0.03)) clipped to +-6 %; left-handed with probability 0.12, and
    at least one of S01-S08 is (the one with the lowest draw), so every default data set has both hands;
    speed factor log-normal (sd 0.1) clipped to [0.8, 1.25].
    """
    if n < 1:
        raise ValueError(f"make_subjects: n must be >= 1, got {n}")
    rngs = [np.random.default_rng(np.random.SeedSequence([seed, 0x5B, i])) for i in range(max(n, 8))]
    hand_u = np.array([r.random() for r in rngs])
    lefty = hand_u < 0.12
    if not lefty[:8].any():
        lefty[int(np.argmin(hand_u[:8]))] = True
    subjects = []
    for i in range(n):
        rng = rngs[i]
        mean = 1.63 if rng.random() < 0.5 else 1.76
        stature = rng.normal(mean, 0.065)
        while not 1.55 <= stature <= 1.95:
            stature = rng.normal(mean, 0.065)
        stature = float(stature)
        personal = np.clip(1.0 + rng.normal(0.0, 0.03, len(ANTHROPOMETRIC_RATIOS)), 0.94, 1.06)
        lengths = {k: float(r * stature * f) for (k, r), f in zip(ANTHROPOMETRIC_RATIOS.items(), personal)}
        speed_factor = float(np.clip(rng.lognormal(0.0, 0.1), 0.8, 1.25))
        subjects.append(
            Subject(id=f"S{i + 1:02d}", stature=stature, handedness="left" if lefty[i] else "right",
                    speed_factor=speed_factor, **lengths)  # fmt: skip
        )
    return subjects


# ------------------------------------------------------------------------------------------ rotations


def _rz(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(np.shape(a) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def _ry(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(np.shape(a) + (3, 3))
    R[..., 0, 0], R[..., 0, 2], R[..., 1, 1], R[..., 2, 0], R[..., 2, 2] = c, s, 1.0, -s, c
    return R


def _rx(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(np.shape(a) + (3, 3))
    R[..., 0, 0], R[..., 1, 1], R[..., 1, 2], R[..., 2, 1], R[..., 2, 2] = 1.0, c, -s, s, c
    return R


def _apply(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R @ v`` for stacks of matrices ``(N, 3, 3)`` and vectors ``(3,)`` or ``(N, 3)``."""
    v = np.asarray(v)
    return R @ v if v.ndim == 1 else (R @ v[..., None])[..., 0]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


# ------------------------------------------------------------------------------------------ kinematics

# Local ("base") frame of a sequence: x forward toward the bench and robot, y left, z up, origin on the floor
# between the feet of the initial stance. The world pose is one yaw + translation of it.


def _trunk(sub: Subject, stance: np.ndarray, torso: np.ndarray, pelvis: np.ndarray) -> dict[str, np.ndarray]:
    """Trunk FK. ``stance`` (N, 3) = x, y, yaw; ``torso`` (N, 3) = lean (forward +), lateral bend (left +),
    twist (left +) in rad; ``pelvis`` (N, 3) root position. Lean/bend/twist are spread over the pelvis,
    lumbar, thoracic and cervical levels (fractions below), each bone a rotation of a fixed length."""
    lean, lat, tw = torso[:, 0], torso[:, 1], torso[:, 2]
    R_pel = _rz(stance[:, 2] + 0.3 * tw)
    R1 = R_pel @ _rz(0.25 * tw) @ _ry(0.55 * lean) @ _rx(-0.5 * lat)  # hip flexion + lumbar
    R2 = R1 @ _rz(0.30 * tw) @ _ry(0.30 * lean) @ _rx(-0.5 * lat)  # thoracic
    R3 = R2 @ _rz(0.15 * tw) @ _ry(0.15 * lean)  # cervical
    up = np.array([0.0, 0.0, 1.0])
    spine = pelvis + sub.lumbar * _apply(R1, up)
    chest = spine + sub.thoracic * _apply(R2, up)
    neck = chest + sub.cervical * _apply(R3, up)
    return {"R_pel": R_pel, "R_chest": R2, "pelvis": pelvis, "spine": spine, "chest": chest, "neck": neck}


def _hip_shift(sub: Subject, stance: np.ndarray, lean: np.ndarray) -> np.ndarray:
    """Horizontal pelvis offset (N, 2): the hips move back as the trunk leans forward (balance)."""
    back = -0.04 * sub.stature * np.sin(np.clip(lean, 0.0, None))
    return np.stack([back * np.cos(stance[:, 2]), back * np.sin(stance[:, 2])], axis=-1)


def _shoulder(sub: Subject, trunk: dict, side: float, protraction: np.ndarray | float = 0.0) -> np.ndarray:
    """Shoulder joint: the chest->shoulder bone rotated forward about the chest's vertical by ``protraction``."""
    p = np.broadcast_to(np.asarray(protraction, dtype=np.float64), trunk["chest"].shape[:1])
    w = sub.shoulder_half_width
    off = np.stack([w * np.sin(p), side * w * np.cos(p), np.full_like(p, sub.shoulder_rise)], axis=-1)
    return trunk["chest"] + _apply(trunk["R_chest"], off)


def _wrist_reach(sub: Subject, trunk: dict, side: float, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shoulder (protracted up to 0.35 rad on long reaches) and the wrist position the arm can reach
    toward target ``W``: on the shoulder->target ray, clamped to the arm's length and 145 deg elbow flexion."""
    S0 = _shoulder(sub, trunk, side)
    ratio = np.linalg.norm(W - S0, axis=-1) / sub.arm_length
    S = _shoulder(sub, trunk, side, 0.35 * minimum_jerk((ratio - 0.7) / 0.3))
    v = W - S
    d = np.linalg.norm(v, axis=-1, keepdims=True)
    l1, l2 = sub.upper_arm, sub.forearm
    d_min = np.sqrt(l1**2 + l2**2 - 2.0 * l1 * l2 * np.cos(np.pi - _MAX_ELBOW_FLEXION))
    return S, S + v / np.maximum(d, 1e-9) * np.clip(d, d_min, (l1 + l2) * (1.0 - 1e-4))


def _ik2(root: np.ndarray, target: np.ndarray, l1: float, l2: float, hint: np.ndarray, max_flexion: float = 2.6):
    """Analytic two-link IK: middle joint and end joint at exactly ``l1``/``l2`` from their parents.

    The end joint lies on the root->target ray, at the target if it is within reach and the middle joint's
    flexion stays below ``max_flexion`` rad (clamped otherwise); the middle joint bends toward ``hint``
    (orthogonalised against the ray)."""
    v = target - root
    d = np.linalg.norm(v, axis=-1)
    u = v / np.maximum(d, 1e-9)[:, None]
    d_min = np.sqrt(l1**2 + l2**2 - 2.0 * l1 * l2 * np.cos(np.pi - max_flexion))
    dc = np.clip(d, d_min, (l1 + l2) * (1.0 - 1e-4))
    n = _unit(hint - np.sum(hint * u, axis=-1, keepdims=True) * u)
    cos_a = (l1**2 + dc**2 - l2**2) / (2.0 * l1 * dc)
    sin_a = np.sqrt(np.clip(1.0 - cos_a**2, 0.0, 1.0))
    mid = root + l1 * (cos_a[:, None] * u + sin_a[:, None] * n)
    end = root + dc[:, None] * u
    return mid, end


def _pelvis_height(sub: Subject, pxy: np.ndarray, R_pel: np.ndarray, feet_xy: dict) -> tuple[np.ndarray, dict]:
    """Pelvis height (N,) over planted feet ``feet_xy[h]`` ((N, 2) or (2,), h in "rl") for a pelvis at ``pxy``
    (N, 2) turned by ``R_pel`` (N, 3, 3), and the hip offsets from the pelvis (h -> (N, 3)).

    Each leg allows the height at which its hip is ``_LEG_EXTENSION`` of the leg length from its ankle (at
    least 0.8 of it: knees bend no further); the pelvis takes a smooth minimum of the two (a soft-min with a
    1 cm temperature), so weight shifts stay differentiable."""
    L = sub.leg_length
    zreq, hips_off = [], {}
    for h in "rl":
        hips_off[h] = _apply(R_pel, np.array([0.0, _SIDE[h] * sub.hip_half_width, -sub.hip_drop]))
        horiz = np.linalg.norm(pxy + hips_off[h][:, :2] - feet_xy[h], axis=-1)
        zreq.append(np.sqrt(np.maximum((_LEG_EXTENSION * L) ** 2 - horiz**2, (0.8 * L) ** 2)))
    tau = 0.01
    zmin = np.minimum(zreq[0], zreq[1])
    zsoft = zmin - tau * np.log(np.exp(-(zreq[0] - zmin) / tau) + np.exp(-(zreq[1] - zmin) / tau))
    return sub.ankle_height + sub.hip_drop + zsoft, hips_off


def _upright(sub: Subject, n: int = 1) -> dict[str, np.ndarray]:
    """Trunk of the neutral stance at the base origin (used for rest targets and reach checks)."""
    z = np.zeros((n, 3))
    pel = np.zeros((n, 3))
    pel[:, 2] = sub.ankle_height + _LEG_EXTENSION * sub.leg_length + sub.hip_drop
    return _trunk(sub, z, z, pel)


def _smooth_noise(rng: np.random.Generator, t: np.ndarray, dim: int, std: float, fmax: float) -> np.ndarray:
    """Smooth zero-mean noise (T, dim): a sum of 4 random-phase sinusoids below ``fmax`` Hz, sd ``std``."""
    k = 4
    f = rng.uniform(0.05, fmax, (dim, k))
    ph = rng.uniform(0.0, 2 * np.pi, (dim, k))
    arg = (2 * np.pi * f).astype(np.float32) * t.astype(np.float32)[:, None, None] + ph.astype(np.float32)
    return (std * np.sqrt(2.0 / k)) * np.sin(arg).sum(-1, dtype=np.float64)


# ------------------------------------------------------------------------------------------- timeline


class _Track:
    """Keyframed channel, min-jerk between consecutive keyframes (equal keyframes = hold)."""

    def __init__(self, v0):
        self.t = [0.0]
        self.v = [np.atleast_1d(np.asarray(v0, dtype=np.float64))]

    @property
    def last(self) -> np.ndarray:
        return self.v[-1]

    @property
    def end(self) -> float:
        return self.t[-1]

    def move(self, value, start: float, dur: float) -> float:
        start = max(start, self.t[-1])
        if start > self.t[-1] + 1e-9:
            self.t.append(start)
            self.v.append(self.v[-1])
        self.t.append(start + max(dur, 1e-3))
        self.v.append(np.atleast_1d(np.asarray(value, dtype=np.float64)))
        return self.t[-1]

    def retarget(self, value, start: float, dur: float) -> float:
        """Like ``move``, but a move that began at ``start`` or later is redirected to ``value`` instead of
        queued after (two moves issued together give one trunk motion, not two)."""
        if len(self.t) >= 2 and self.t[-2] >= start - 1e-9 and not np.array_equal(self.v[-2], self.v[-1]):
            self.t[-1] = max(self.t[-1], self.t[-2] + dur)
            self.v[-1] = np.atleast_1d(np.asarray(value, dtype=np.float64))
            return self.t[-1]
        return self.move(value, start, dur)

    def copy(self) -> _Track:
        c = _Track(self.v[0])
        c.t, c.v = list(self.t), list(self.v)
        return c

    def eval(self, times: np.ndarray) -> np.ndarray:
        ts, vs = np.asarray(self.t), np.stack(self.v)
        if len(ts) == 1:
            return np.repeat(vs, len(times), axis=0)
        k = np.clip(np.searchsorted(ts, times, side="right") - 1, 0, len(ts) - 2)
        s = (times - ts[k]) / np.maximum(ts[k + 1] - ts[k], 1e-9)
        return vs[k] + (vs[k + 1] - vs[k]) * minimum_jerk(s)[:, None]


_SIDE = {"r": -1.0, "l": 1.0}  # lateral sign of each side in the base frame (y is left)


class _Session:
    """Builds one work session: keyframed tracks + periodic overlays, then renders poses."""

    def __init__(self, sub: Subject, rng: np.random.Generator, speed: str):
        self.sub, self.rng, self.speed = sub, rng, speed
        self.dom = "r" if sub.handedness == "right" else "l"
        self.nd = "l" if self.dom == "r" else "r"
        self.sd = _SIDE[self.dom]  # lateral sign of the dominant side
        self.hold_f, self.cyc_f = _HOLD_FACTOR[speed], _CYCLE_FACTOR[speed]
        u = rng.uniform
        # scene (base frame)
        self.bench_x = u(0.17, 0.27)  # bench edge, forward of the stance centre
        self.bench_z = u(0.85, 0.98)
        self.robot = np.array([self.bench_x + u(0.30, 0.42), u(-0.15, 0.15), self.bench_z + u(0.20, 0.38)])
        self.stance_hw = u(0.10, 0.15)
        self.stagger = u(-0.05, 0.05)
        self.lean_base = u(0.06, 0.16)  # habitual forward lean over the bench
        up = _upright(sub)
        self.pelvis_z0 = float(up["pelvis"][0, 2])
        self.S_rest = {h: _shoulder(sub, up, _SIDE[h])[0] for h in "rl"}
        self.shoulder_z = self.S_rest["r"][2]
        self.rest_off = {  # hanging wrist relative to its shoulder
            h: np.array([u(0.03, 0.08), _SIDE[h] * u(0.03, 0.06), -0.95 * sub.arm_length]) for h in "rl"
        }
        self.t = 0.0
        self.task_t0, self.budget = 0.0, 8.0
        self.tr: dict[str, _Track] = {}
        for h in "rl":
            self.tr[h + "w"] = _Track(self.S_rest[h] + self.rest_off[h])
            self.tr[h + "a"] = _Track(1.0)  # 1: wrist hangs from the shoulder (rest), 0: target in base frame
            self.tr[h + "sw"] = _Track(0.1)  # elbow swivel (rad, + outward)
            self.tr[h + "foot"] = _Track(self._foot_xy(h, np.zeros(3)))
            self.tr[h + "lift"] = _Track(0.0)
        self.tr["torso"] = _Track(np.zeros(3))
        self.tr["gaze"] = _Track([self.bench_x + 0.2, 0.0, self.bench_z])
        self.tr["stance"] = _Track(np.zeros(3))
        self.overlays: list[tuple[str, float, float, Callable[[np.ndarray], np.ndarray]]] = []

    # ---- scene helpers
    def _foot_xy(self, h: str, stance: np.ndarray) -> np.ndarray:
        c, s = np.cos(stance[2]), np.sin(stance[2])
        fx, fy = self.stagger * _SIDE[h], _SIDE[h] * self.stance_hw
        return stance[:2] + np.array([c * fx - s * fy, s * fx + c * fy])

    def bench(self, dx=(0.08, 0.3), y=(-0.3, 0.3), dz=(0.04, 0.09)) -> np.ndarray:
        u = self.rng.uniform
        return np.array([self.bench_x + u(*dx), u(*y), self.bench_z + u(*dz)])

    def part_bin(self) -> np.ndarray:
        return self.bench(dx=(0.12, 0.3), y=tuple(sorted((self.sd * 0.18, self.sd * 0.42))))

    def work_point(self) -> np.ndarray:
        return self.bench(dx=(0.08, 0.2), y=(-0.08, 0.08), dz=(0.06, 0.1))

    def carry(self) -> np.ndarray:
        u = self.rng.uniform
        return np.array([self.bench_x + u(0.02, 0.12), self.sd * u(0.02, 0.12), self.bench_z + u(0.15, 0.28)])

    def ready(self, h: str) -> np.ndarray:
        return np.array([self.bench_x + 0.06, _SIDE[h] * 0.16, self.bench_z + 0.12])

    def brace(self, h: str) -> np.ndarray:
        """Hand braced on the bench on its own side."""
        return self.bench(dx=(0.03, 0.1), y=tuple(sorted((_SIDE[h] * 0.2, _SIDE[h] * 0.32))), dz=(0.03, 0.05))

    def rest(self, h: str) -> np.ndarray:
        return self.S_rest[h] + self.rest_off[h]

    def up(self, p, dz: float) -> np.ndarray:
        return np.asarray(p) + np.array([0.0, 0.0, dz])

    # ---- timing
    def peak_speed(self, scale: float = 1.0) -> float:
        lo, hi = PEAK_WRIST_SPEED[self.speed]
        return self.rng.uniform(lo, hi) * self.sub.speed_factor * scale

    def start_task(self, budget: float) -> None:
        self.task_t0, self.budget = self.t, budget

    def left(self) -> float:
        """Seconds left of the current task instance's budget."""
        return self.task_t0 + self.budget - self.t

    def again(self, reps: int, max_reps: int, need: float) -> bool:
        """Whether to do another repetition: always the first, later ones if ``need`` s (scaled) are left."""
        return reps < max_reps and (reps == 0 or self.left() > need * self.hold_f)

    def periodic_duration(self, lo: float, hi: float, reserve: float) -> float:
        """Duration of a periodic sub-motion: drawn in [lo, hi] (scaled), cut to the budget minus ``reserve``."""
        return max(1.2, min(self.rng.uniform(lo, hi) * self.hold_f, self.left() - reserve * self.hold_f))

    def wait(self, lo: float, hi: float | None = None) -> None:
        d = lo if hi is None else self.rng.uniform(lo, hi)
        self.t += d * self.hold_f

    # ---- posture
    def _targets(self, **new: tuple[np.ndarray, float]) -> dict[str, tuple[np.ndarray, float]]:
        """Current (target, attach) per hand, with the hands in ``new`` replaced."""
        cur = {h: (self.tr[h + "w"].last, self.tr[h + "a"].last[0]) for h in "rl"}
        cur.update(new)
        return cur

    def _trunk_at(self, torso: np.ndarray) -> dict[str, np.ndarray]:
        """Trunk at postures ``torso`` (N, 3) over the current stance, nominal pelvis height (for planning)."""
        torso = np.atleast_2d(np.asarray(torso, dtype=np.float64))
        st = np.tile(self.tr["stance"].last, (len(torso), 1))
        pel = np.stack([st[:, 0], st[:, 1], np.full(len(torso), self.pelvis_z0)], axis=-1)
        pel[:, :2] += _hip_shift(self.sub, st, torso[:, 0])
        return _trunk(self.sub, st, torso, pel)

    def _rest_delta(self, torso: np.ndarray) -> dict[str, np.ndarray]:
        """How far each shoulder is from its rest place at trunk postures ``torso`` (N, 3): moves a hanging hand."""
        trunk = self._trunk_at(torso)
        return {h: _shoulder(self.sub, trunk, _SIDE[h]) - self.S_rest[h] for h in "rl"}

    def _torso_duration(self, post: np.ndarray, dur: float) -> float:
        """The trunk moves no faster than ~0.7/1.1/1.6 rad/s on average (slow/medium/fast) and ends with the hand."""
        omega = {"slow": 0.7, "medium": 1.1, "fast": 1.6}[self.speed] * self.sub.speed_factor
        change = float(np.max(np.abs(post - self.tr["torso"].last)))
        return max(1.05 * dur, 0.25 + change / omega)

    def _torso_after(self, post: np.ndarray, start: float, dur_t: float) -> _Track:
        tr = self.tr["torso"].copy()
        tr.retarget(post, start, dur_t)
        return tr

    def _plan(self, moves: dict[str, tuple[np.ndarray, float]], post: np.ndarray, v: float,
              start: float) -> tuple[float, float]:  # fmt: skip
        """Hand and trunk durations so that the moving wrists' peak speed is about ``v``.

        Between fixed targets the wrist follows the min-jerk path (peak ``1.875 D / T``). A hand leaving or
        reaching rest also rides on its moving shoulder, and a target beyond reach is clamped to it; so the
        actual wrist path is simulated (with the trunk's keyframes) and the duration scaled to the drawn peak.
        """
        t_min = 0.3 / self.sub.speed_factor
        old = {h: (self.tr[h + "w"].last, self.tr[h + "a"].last[0]) for h in moves}
        torso0 = self.tr["torso"].eval(np.array([start]))
        d_old, d_new = self._rest_delta(torso0), self._rest_delta(post)
        dist = max(
            np.linalg.norm(p + a * d_new[h][0] - old[h][0] - old[h][1] * d_old[h][0]) for h, (p, a) in moves.items()
        )
        dur = max(t_min, 1.875 * dist / v)
        if all(a == 0.0 and old[h][1] == 0.0 for h, (p, a) in moves.items()):
            # both ends reachable: the wrist follows the straight min-jerk path, no simulation needed
            trunk = self._trunk_at(np.stack([torso0[0], post]))
            ok = all(
                np.all(np.linalg.norm(np.stack([old[h][0], p]) - _shoulder(self.sub, trunk, _SIDE[h]), axis=-1)
                       < 0.97 * self.sub.arm_length)
                for h, (p, a) in moves.items()
            )  # fmt: skip
            if ok:
                return dur, self._torso_duration(post, dur)
        for _ in range(3):
            dur_t = self._torso_duration(post, dur)
            tr = self._torso_after(post, start, dur_t)
            tau = np.linspace(0.0, max(dur, tr.end - start), 40)
            m = minimum_jerk(tau / dur)[:, None]
            trunk = self._trunk_at(tr.eval(start + tau))
            peak = 0.0
            for h, (p, a) in moves.items():
                (p0, a0) = old[h]
                S0 = _shoulder(self.sub, trunk, _SIDE[h])
                W = p0 + (p - p0) * m + (a0 + (a - a0) * m) * (S0 - self.S_rest[h])
                _, W = _wrist_reach(self.sub, trunk, _SIDE[h], W)
                peak = max(peak, float(np.max(np.linalg.norm(np.diff(W, axis=0), axis=-1)) / (tau[1] - tau[0])))
            if peak <= 1e-6 or abs(peak / v - 1.0) < 0.05:
                break
            dur = max(t_min, dur * peak / v)
        return dur, self._torso_duration(post, dur)

    def _posture(self, hands: dict[str, tuple[np.ndarray, float]]) -> np.ndarray:
        """Trunk (lean, bend, twist) that brings the non-rest targets of ``hands`` within reach."""
        targets = [(h, p) for h, (p, a) in hands.items() if a < 0.5]
        if not targets:
            return np.zeros(3)
        st = self.tr["stance"].last
        az = []
        for h, p in targets:
            S = self.S_rest[h] + np.array([st[0], st[1], 0.0])
            az.append(np.arctan2(p[1] - S[1], p[0] - S[0]) - st[2])
        tw = float(np.clip(0.45 * np.mean(az), -0.5, 0.5))
        zs = [p[2] for _, p in targets]
        if min(zs) < self.shoulder_z - 0.25:
            base = self.lean_base
        elif max(zs) > self.shoulder_z + 0.1:
            base = -0.08
        else:
            base = 0.0
        grid = np.linspace(-0.15, 1.0, 24)
        n = len(grid)
        stance = np.tile(st, (n, 1))
        torso = np.stack([grid, np.zeros(n), np.full(n, tw)], axis=-1)
        pel = np.tile(np.array([st[0], st[1], self.pelvis_z0]), (n, 1))
        pel[:, :2] += _hip_shift(self.sub, stance, grid)
        trunk = _trunk(self.sub, stance, torso, pel)
        ok = np.ones(n, dtype=bool)
        for h, p in targets:
            S = _shoulder(self.sub, trunk, _SIDE[h])
            ok &= np.linalg.norm(p - S, axis=-1) <= _REACH_LIMIT * self.sub.arm_length
        lean = grid[np.argmax(ok)] if ok.any() else grid[-1]
        return np.array([max(lean, base), 0.0, tw])

    # ---- primitives
    def move(self, h: str, p, a: float = 0.0, scale: float = 1.0, swivel: float | None = None,
             start: float | None = None, dur: float | None = None, advance: bool = True,
             gaze: bool = True, torso: bool = True, _torso_dur: float | None = None) -> float:  # fmt: skip
        """Min-jerk move of hand ``h``'s wrist target to ``p`` (base frame); ``a=1`` = hang at rest."""
        start = self.t if start is None else start
        p = np.asarray(p, dtype=np.float64)
        post = self._posture(self._targets(**{h: (p, a)})) if torso else self.tr["torso"].last
        if dur is None:
            dur, _torso_dur = self._plan({h: (p, a)}, post, self.peak_speed(scale), start)
        self.tr[h + "w"].move(p, start, dur)
        self.tr[h + "a"].move(a, start, dur)
        if swivel is None:
            swivel = 0.1 if a > 0.5 else (0.55 if p[2] > self.shoulder_z else 0.25)
        self.tr[h + "sw"].move(swivel + self.rng.normal(0.0, 0.05), start, dur)
        if torso:
            self.tr["torso"] = self._torso_after(post, start, _torso_dur or self._torso_duration(post, dur))
        if gaze and a < 0.5:
            self.look(p, start=start - 0.1)
        end = start + dur
        if advance:
            self.t = max(self.t, end)
        return end

    def both(self, pr, pl, a: float = 0.0, scale: float = 1.0, swivel: float | None = None, gaze_at=None) -> float:
        """Bimanual move: both wrists start together and arrive together."""
        pr, pl = np.asarray(pr, dtype=np.float64), np.asarray(pl, dtype=np.float64)
        post = self._posture(self._targets(r=(pr, a), l=(pl, a)))
        dur, dur_t = self._plan({"r": (pr, a), "l": (pl, a)}, post, self.peak_speed(scale), self.t)
        self.move("r", pr, a=a, swivel=swivel, dur=dur, advance=False, gaze=False, torso=False)
        end = self.move("l", pl, a=a, swivel=swivel, dur=dur, advance=False, gaze=False, _torso_dur=dur_t)
        if a < 0.5:
            self.look((pr + pl) / 2 if gaze_at is None else gaze_at, start=self.t - 0.1)
        self.t = end
        return end

    def look(self, p, start: float | None = None, dur: float = 0.35) -> None:
        self.tr["gaze"].move(p, self.t if start is None else start, dur * (self.hold_f**0.5))

    def torso_to(self, lean: float, lat: float, tw: float, dur: float, start: float | None = None) -> None:
        self.tr["torso"].move([lean, lat, tw], self.t if start is None else start, dur)

    def overlay(self, track: str, t0: float, dur: float, fn: Callable[[np.ndarray], np.ndarray]) -> None:
        self.overlays.append((track, t0, t0 + dur, fn))

    def step(self) -> None:
        """Step to a new stance (up to ~15 cm, ~12 deg): one foot, then the other; pelvis follows."""
        u = self.rng.uniform
        st = self.tr["stance"].last
        new = np.array([np.clip(st[0] + u(-0.08, 0.08), -0.1, 0.1), np.clip(st[1] + u(-0.15, 0.15), -0.2, 0.2),
                        np.clip(st[2] + u(-0.2, 0.2), -0.25, 0.25)])  # fmt: skip
        first = "l" if new[1] > st[1] else "r"
        second = "r" if first == "l" else "l"
        t_step = u(0.45, 0.65) * self.hold_f**0.5
        t0 = max(self.t, max(self.tr[k].end for k in ("stance", "rfoot", "lfoot")))
        self.tr["stance"].move(new, t0, 2 * t_step + 0.1)
        for i, f in enumerate((first, second)):
            ts = t0 + i * (t_step + 0.1)
            lift = u(0.03, 0.07)
            self.tr[f + "foot"].move(self._foot_xy(f, new), ts, t_step)
            self.tr[f + "lift"].move(lift, ts, t_step / 2)
            self.tr[f + "lift"].move(0.0, ts + t_step / 2, t_step / 2)
        self.t = t0 + 2 * t_step + 0.1

    def rest_both(self) -> None:
        self.both(self.rest("r"), self.rest("l"), a=1.0)

    def to_rest(self, h: str, **kw) -> float:
        return self.move(h, self.rest(h), a=1.0, **kw)

    # ---- rendering
    def render(self, n: int, fps: float) -> np.ndarray:
        """Poses (n, 17, 3) in the base frame, float64."""
        sub, rng = self.sub, self.rng
        t = np.arange(n) / fps
        ch = {k: tr.eval(t) for k, tr in self.tr.items()}
        for name, t0, t1, fn in self.overlays:
            i0, i1 = int(np.ceil(t0 * fps)), min(n, int(np.floor(t1 * fps)) + 1)
            if i1 <= i0:
                continue
            tau = t[i0:i1] - t0
            ramp = min(0.3, (t1 - t0) / 2)
            env = minimum_jerk(tau / ramp) * minimum_jerk((t1 - t0 - tau) / ramp)
            ch[name][i0:i1] += env[:, None] * fn(tau)
        # physiological noise: on angles and on IK targets only (bones stay rigid)
        torso = ch["torso"] + _smooth_noise(rng, t, 3, 0.015, 1.0)
        stance = ch["stance"]
        sway = _smooth_noise(rng, t, 2, 0.012, 0.3)  # weight shift of the pelvis over planted feet
        # pelvis height from the legs: planted feet, legs at most _LEG_EXTENSION extended (smooth min)
        R_pel = _rz(stance[:, 2] + 0.3 * torso[:, 2])
        pxy = stance[:, :2] + sway + _hip_shift(sub, stance, torso[:, 0])
        z_pel, hips_off = _pelvis_height(sub, pxy, R_pel, {h: ch[h + "foot"] for h in "rl"})
        pelvis = np.concatenate([pxy, z_pel[:, None]], axis=-1)
        trunk = _trunk(sub, stance, torso, pelvis)
        J = {k: trunk[k] for k in ("pelvis", "spine", "chest", "neck")}
        # legs: hip-knee-ankle IK, knee toward the pelvis' forward axis
        fwd = R_pel[:, :, 0]
        for h in "rl":
            hip = pelvis + hips_off[h]
            ankle_t = np.concatenate([ch[h + "foot"], sub.ankle_height + ch[h + "lift"]], axis=-1)
            J[h + "_hip"] = hip
            J[h + "_knee"], J[h + "_ankle"] = _ik2(hip, ankle_t, sub.thigh, sub.shank, fwd)
        # arms: shoulder protraction on long reaches, then shoulder-elbow-wrist IK with the swivel angle
        chest_yaw = stance[:, 2] + torso[:, 2]
        back = np.stack([-np.cos(chest_yaw), -np.sin(chest_yaw), np.zeros(n)], axis=-1)
        ref = np.array([0.0, 0.0, -1.0]) + 0.4 * back
        for h in "rl":
            side = _SIDE[h]
            S0 = _shoulder(sub, trunk, side)  # unprotracted: a hanging hand follows it
            a = ch[h + "a"]
            W = ch[h + "w"] + a * (S0 - self.S_rest[h]) + _smooth_noise(rng, t, 3, 0.004, 1.5)
            S, W = _wrist_reach(sub, trunk, side, W)
            u_ = _unit(W - S)
            n0 = _unit(ref - np.sum(ref * u_, axis=-1, keepdims=True) * u_)
            phi = ch[h + "sw"][:, 0] + _smooth_noise(rng, t, 1, 0.05, 1.0)[:, 0]
            hint = np.cos(phi)[:, None] * n0 + side * np.sin(phi)[:, None] * np.cross(u_, n0)
            J[h + "_shoulder"] = S
            J[h + "_elbow"], J[h + "_wrist"] = _ik2(S, W, sub.upper_arm, sub.forearm, hint, _MAX_ELBOW_FLEXION)
        # head: looks at the gaze point; yaw from the pelvis (stable), tilt from the elevation seen at the neck
        G = ch["gaze"] + _smooth_noise(rng, t, 3, 0.02, 0.8)
        v = G - J["neck"]
        yaw_abs = np.arctan2(G[:, 1] - pelvis[:, 1], G[:, 0] - pelvis[:, 0])
        rel = np.clip((yaw_abs - chest_yaw + np.pi) % (2 * np.pi) - np.pi, -1.2, 1.2)
        yaw_h = chest_yaw + rel
        elev_down = np.arctan2(-v[:, 2], np.maximum(np.hypot(v[:, 0], v[:, 1]), 0.1))
        tilt = np.clip(0.15 + 0.75 * elev_down, -0.35, 0.9)
        head_dir = np.stack([np.sin(tilt) * np.cos(yaw_h), np.sin(tilt) * np.sin(yaw_h), np.cos(tilt)], axis=-1)
        J["head"] = J["neck"] + sub.head * head_dir
        return np.stack([J[j] for j in INHARD17.joints], axis=1)


# ---------------------------------------------------------------------------------------- task scripts
# Each script appends one task instance to the session, starting from wherever the last one ended.


def _task_reach(S: _Session) -> None:
    d, nd = S.dom, S.nd
    if S.rng.random() < 0.5:
        S.move(nd, S.brace(nd), advance=False, gaze=False)
    reps = 0
    while S.again(reps, 3, 3.0):
        reps += 1
        p = S.bench(dx=(0.22, 0.42), y=tuple(sorted((S.sd * -0.1, S.sd * 0.35))))
        S.move(d, p)
        S.wait(0.4, 1.2)
        S.move(d, S.ready(d))
        S.wait(0.2, 0.6)
    S.to_rest(d, advance=False)
    S.to_rest(nd)


def _grasp_from(S: _Session, h: str, p: np.ndarray) -> None:
    S.move(h, S.up(p, S.rng.uniform(0.06, 0.1)))
    S.move(h, p, scale=0.6)
    S.wait(0.3, 0.7)
    S.move(h, S.up(p, S.rng.uniform(0.08, 0.14)), scale=0.7)


def _release_at(S: _Session, h: str, p: np.ndarray) -> None:
    S.move(h, S.up(p, S.rng.uniform(0.06, 0.1)))
    S.move(h, p, scale=0.5)
    S.wait(0.25, 0.6)
    S.move(h, S.up(p, S.rng.uniform(0.06, 0.12)), scale=0.7)


def _task_pick(S: _Session) -> None:
    """Take a part from the bin and bring it to the front; it stays in hand (a ``place`` may follow)."""
    d, nd = S.dom, S.nd
    reps = 0
    while S.again(reps, 2, 7.0):
        if reps:  # put the previous part down first
            _release_at(S, d, S.bench(dx=(0.05, 0.2), y=(-0.15, 0.15)))
        reps += 1
        _grasp_from(S, d, S.part_bin())
        c = S.carry()
        S.move(d, c)
        if S.rng.random() < 0.5 and S.left() > 3.0 * S.hold_f:  # the other hand joins to look at the part
            S.move(nd, c + np.array([0.0, -S.sd * 0.07, 0.0]))
            S.wait(0.8, 2.0)
            S.to_rest(nd)
        else:
            S.wait(0.6, 1.6)


def _task_place(S: _Session) -> None:
    """Put the part in hand (or one taken from the bench) at a place on the bench, then adjust it."""
    d = S.dom
    if S.tr[d + "a"].last[0] > 0.5:  # nothing in hand: take a part from the bench first
        _grasp_from(S, d, S.bench(dx=(0.05, 0.2), y=(-0.15, 0.15)))
        S.move(d, S.carry())
        S.wait(0.3, 0.8)
    dest = S.bench(dx=(0.15, 0.38), y=tuple(sorted((-S.sd * 0.25, S.sd * 0.3))))
    _release_at(S, d, dest)
    reps = 0
    while S.again(reps, 2, 3.0) and S.left() > 2.5 * S.hold_f:  # adjust the part
        reps += 1
        S.move(d, dest + S.rng.normal(0, 0.03, 3) * np.array([1, 1, 0]), scale=0.4)
        S.wait(0.3, 0.6)
        S.move(d, S.up(dest, 0.08), scale=0.6)
    S.to_rest(d)
    S.wait(0.3, 1.0)


def _task_screw(S: _Session) -> None:
    d, nd, rng = S.dom, S.nd, S.rng
    reps = 0
    while S.again(reps, 2, 5.0):
        reps += 1
        P = S.work_point()
        S.move(nd, P + np.array([0.02, -S.sd * 0.09, -0.02]), swivel=0.3)
        S.move(d, S.up(P, 0.05), swivel=0.5)
        dur = S.periodic_duration(2.0, 4.5, 2.0)
        r, f = rng.uniform(0.015, 0.03), rng.uniform(1.5, 2.4) * S.cyc_f

        def circle(tau, r=r, f=f):
            w = 2 * np.pi * f * tau
            return np.stack([r * (np.cos(w) - 1.0), S.sd * r * np.sin(w), np.zeros_like(tau)], axis=-1)

        S.overlay(d + "w", S.t, dur, circle)
        S.move(d, S.up(P, 0.03), dur=dur, gaze=False, torso=False)  # the screw goes in
        S.move(d, S.ready(d))
    S.both(S.rest("r"), S.rest("l"), a=1.0)
    S.wait(0.3, 0.8)


def _task_hold(S: _Session) -> None:
    rng = S.rng
    P = S.work_point()
    w = rng.uniform(0.1, 0.15)
    S.both(P + [0, -w, 0], P + [0, w, 0])
    S.wait(0.3, 0.6)
    lift = np.array([S.bench_x + rng.uniform(0.04, 0.12), 0.0, S.bench_z + rng.uniform(0.2, 0.32)])
    S.both(lift + [0, -w, 0], lift + [0, w, 0], scale=0.6)
    S.look(S.robot)  # the robot works on the held part
    dur = S.periodic_duration(2.0, 5.0, 2.0)
    S.look(S.robot + rng.normal(0, 0.05, 3), start=S.t + dur / 2)
    S.wait(dur)
    S.both(P + [0, -w, 0], P + [0, w, 0], scale=0.6)
    S.wait(0.2, 0.4)
    S.rest_both()


def _task_handover_to_robot(S: _Session) -> None:
    d, rng = S.dom, S.rng
    _grasp_from(S, d, S.part_bin())
    S.look(S.robot)
    R = S.robot + rng.normal(0, 0.03, 3)
    S.move(d, R, swivel=0.3)
    S.wait(0.5, 1.5)  # the robot closes its gripper
    S.move(d, R + np.array([0.0, 0.0, 0.02]), scale=0.2, gaze=False)
    S.wait(0.2, 0.4)
    S.move(d, S.ready(d))
    S.look(S.robot + np.array([0.1, 0.0, 0.1]))
    S.wait(0.4, 1.0)
    S.to_rest(d)


def _task_handover_from_robot(S: _Session) -> None:
    d, nd, rng = S.dom, S.nd, S.rng
    S.look(S.robot + np.array([0.15, 0.0, 0.15]))
    S.wait(0.4, 1.2)  # the robot arrives
    S.look(S.robot)
    R = S.robot + rng.normal(0, 0.03, 3)
    S.move(d, R, swivel=0.3)
    S.move(d, R + rng.normal(0, 0.02, 3), scale=0.2, gaze=False)  # track the gripper's last motion
    S.wait(0.3, 0.8)
    c = S.carry()
    S.move(d, c, scale=0.8)
    if rng.random() < 0.4:
        S.move(nd, c + np.array([0.0, -S.sd * 0.07, 0.0]))
        S.wait(0.5, 1.2)
        S.to_rest(nd, advance=False)
    if S.left() > 2.5 * S.hold_f:  # else it stays in hand for the next task
        _release_at(S, d, S.bench(dx=(0.08, 0.3), y=tuple(sorted((-S.sd * 0.1, S.sd * 0.3)))))
        S.to_rest(d)


def _task_inspect(S: _Session) -> None:
    rng = S.rng
    if rng.random() < 0.5:
        _grasp_from(S, S.dom, S.bench(dx=(0.1, 0.25), y=(-0.15, 0.15)))
    obj = np.array([S.bench_x + rng.uniform(0.0, 0.1), rng.uniform(-0.05, 0.05), S.shoulder_z - rng.uniform(0.2, 0.35)])
    w = rng.uniform(0.05, 0.08)
    S.both(obj + [0, -w, 0], obj + [0, w, 0], scale=0.7)
    reps = 0
    while S.again(reps, 4, 3.0):
        reps += 1
        # turn the object: hands move in opposition; head and torso turn to view it from another side
        dz = rng.uniform(0.02, 0.05) * rng.choice([-1, 1])
        shift = rng.normal(0, 0.04, 3)
        S.both(obj + shift + [0, -w, dz], obj + shift + [0, w, -dz], scale=0.5, gaze_at=obj + shift)
        side = rng.choice([-1, 1])
        tw = side * rng.uniform(0.1, 0.3)
        S.torso_to(rng.uniform(0.0, 0.12), side * rng.uniform(0.0, 0.08), tw, rng.uniform(0.5, 0.9))
        S.look(obj + shift + [0, side * rng.uniform(0.1, 0.25), rng.uniform(-0.05, 0.1)], dur=0.5)
        S.wait(0.6, 1.5)
    S.torso_to(0.0, 0.0, 0.0, 0.6)
    if rng.random() < 0.5:
        S.look(S.robot)
        S.wait(0.3, 0.8)
    S.rest_both()


def _task_wipe(S: _Session) -> None:
    d, nd, rng = S.dom, S.nd, S.rng
    S.move(nd, S.brace(nd), advance=False, gaze=False)
    C = S.bench(dx=(0.12, 0.3), y=tuple(sorted((0.0, S.sd * 0.15))), dz=(0.04, 0.06))
    S.move(d, C, swivel=0.45)
    dur = S.periodic_duration(3.0, 6.0, 1.5)
    amp, f = rng.uniform(0.07, 0.16), rng.uniform(0.8, 1.3) * S.cyc_f
    ang = rng.uniform(-0.5, 0.5) + (np.pi / 2 if rng.random() < 0.7 else 0.0)  # mostly lateral strokes
    e = np.array([np.cos(ang), np.sin(ang), 0.0])

    def strokes(tau, amp=amp, f=f, e=e):
        return amp * np.sin(2 * np.pi * f * tau)[:, None] * e

    S.overlay(d + "w", S.t, dur, strokes)
    drift = np.array([-e[1], e[0], 0.0]) * rng.uniform(-0.15, 0.15)
    S.move(d, C + drift, dur=dur, gaze=False)  # cover the surface
    S.move(d, S.ready(d))
    S.to_rest(nd, advance=False)
    S.to_rest(d)


def _task_push(S: _Session) -> None:
    rng = S.rng
    P = S.bench(dx=(0.05, 0.12), y=(-0.04, 0.04), dz=(0.08, 0.15))
    w = rng.uniform(0.12, 0.18)
    S.both(P + [0, -w, 0], P + [0, w, 0])
    S.wait(0.2, 0.5)
    Q = P + np.array([rng.uniform(0.18, 0.3), rng.normal(0, 0.03), 0.0])
    S.both(Q + [0, -w, 0], Q + [0, w, 0], scale=0.5)
    S.wait(0.3, 0.8)
    S.both(S.ready("r"), S.ready("l"))
    S.wait(0.2, 0.5)
    S.rest_both()


def _task_pull(S: _Session) -> None:
    rng = S.rng
    P = S.bench(dx=(0.3, 0.42), y=(-0.04, 0.04), dz=(0.06, 0.12))
    w = rng.uniform(0.12, 0.18)
    S.both(P + [0, -w, 0], P + [0, w, 0])
    S.wait(0.3, 0.6)
    Q = P - np.array([rng.uniform(0.2, 0.3), rng.normal(0, 0.03), 0.0])
    S.both(Q + [0, -w, 0], Q + [0, w, 0], scale=0.5)
    S.wait(0.3, 0.8)
    S.rest_both()


def _task_reach_overhead(S: _Session) -> None:
    d, rng = S.dom, S.rng
    shelf = np.array([rng.uniform(0.15, 0.3), S.sd * rng.uniform(0.05, 0.28), S.shoulder_z + rng.uniform(0.2, 0.33)])
    if rng.random() < 0.3:  # a heavy box: both hands
        S.both(shelf + [0, -0.12 + S.sd * 0.0, 0], shelf + [0, 0.12, 0], swivel=0.5)
        S.wait(0.5, 1.2)
        c = S.carry()
        S.both(c + [0, -0.12, 0], c + [0, 0.12, 0], scale=0.6)
        S.wait(0.3, 0.8)
        S.rest_both()
        return
    S.move(d, shelf, swivel=0.55)
    S.wait(0.4, 1.2)
    S.move(d, shelf + np.array([-0.06, 0.0, -0.03]), scale=0.5)
    if S.left() > 4.0 * S.hold_f:  # look at what came down before putting it on the bench
        S.move(d, S.carry())
        S.wait(0.4, 1.0)
    _release_at(S, d, S.bench(dx=(0.08, 0.25), y=(-0.15, 0.15)))
    S.to_rest(d)


def _task_idle(S: _Session) -> None:
    rng = S.rng
    if S.tr["ra"].last[0] < 0.5 or S.tr["la"].last[0] < 0.5:
        S.rest_both()
    if rng.random() < 0.4:
        S.move(S.nd, S.brace(S.nd), gaze=False)  # lean a hand on the bench
    reps = 0
    while S.again(reps, 4, 2.0):
        reps += 1
        p = rng.choice(3)
        if p == 0:
            g = S.robot + rng.normal(0, 0.1, 3)
        elif p == 1:
            g = S.bench()
        else:
            g = np.array([rng.uniform(0.5, 1.5), rng.uniform(-1.2, 1.2), rng.uniform(0.8, 1.7)])
        S.look(g, dur=0.5)
        S.wait(0.8, 2.0)
    if rng.random() < 0.5:
        S.step()
    S.rest_both()


_TASK_SCRIPTS: dict[str, Callable[[_Session], None]] = {
    "reach": _task_reach,
    "pick": _task_pick,
    "place": _task_place,
    "screw": _task_screw,
    "hold": _task_hold,
    "handover_to_robot": _task_handover_to_robot,
    "handover_from_robot": _task_handover_from_robot,
    "inspect": _task_inspect,
    "wipe": _task_wipe,
    "push": _task_push,
    "pull": _task_pull,
    "reach_overhead": _task_reach_overhead,
    "idle": _task_idle,
}
assert tuple(_TASK_SCRIPTS) == TASKS

_MIN_TASK_S = 4.0  # a task instance shorter than this is padded with a hold


# ----------------------------------------------------------------------------------------- public API


def _check_speed(speed: str) -> None:
    if speed not in SPEEDS:
        raise ValueError(f"unknown speed {speed!r}; expected one of {SPEEDS}")


def _check_tasks(tasks: Sequence[str]) -> list[str]:
    tasks = list(tasks)
    if not tasks:
        raise ValueError("tasks: expected at least one task name")
    bad = [t for t in tasks if t not in TASKS]
    if bad:
        raise ValueError(f"unknown task(s) {bad}; expected names from {TASKS}")
    return tasks


def _random_chain(rng: np.random.Generator, pool: Sequence[str], n: int) -> list[str]:
    """Shuffled rounds of ``pool`` (every task once per round), no task twice in a row."""
    out: list[str] = []
    while len(out) < n:
        perm = [pool[i] for i in rng.permutation(len(pool))]
        if out and len(perm) > 1 and perm[0] == out[-1]:
            perm[0], perm[-1] = perm[-1], perm[0]
        out.extend(perm)
    return out[:n]


def generate_sequence(
    subject: Subject,
    rng: np.random.Generator,
    speed: str = "medium",
    tasks: Sequence[str] | None = None,
    duration_s: float = 40.0,
    fps: float = 120.0,
) -> MotionSequence:
    """One work session of ``subject``: task instances back to back for ``duration_s`` seconds.

    ``tasks``: performed in the given order, cycled until the session is full (one name = that task
    repeated); ``None`` = shuffled rounds of all ``TASKS``. Poses are ``INHARD17``, float32, metres, world
    frame (z up), the worker placed at a random position (+-2 m) and heading. The last instance is
    usually cut by the session's end (``meta["task_segments"][-1]["complete"]`` is False).
    """
    _check_speed(speed)
    if not (duration_s > 0 and fps > 0):
        raise ValueError(f"generate_sequence: duration_s and fps must be positive, got {duration_s}, {fps}")
    n = max(2, int(round(duration_s * fps)))
    T_end = (n - 1) / fps
    S = _Session(subject, rng, speed)
    if tasks is None:
        chain = _random_chain(rng, TASKS, int(duration_s / _MIN_TASK_S) + 2)
    else:
        chain = _check_tasks(tasks)
    starts: list[float] = []
    names: list[str] = []
    k = 0
    while S.t <= T_end:
        name = chain[k % len(chain)]
        t0 = S.t
        S.start_task(rng.uniform(5.0, 9.0))
        if k > 0 and rng.random() < 0.2 and name != "idle":
            S.step()
        _TASK_SCRIPTS[name](S)
        S.t = max(S.t, t0 + _MIN_TASK_S, *(tr.end for tr in S.tr.values()))
        starts.append(t0)
        names.append(name)
        k += 1
    local = S.render(n, fps)
    # world placement: random yaw about z and floor position
    yaw = rng.uniform(-np.pi, np.pi)
    origin = np.array([rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0), 0.0])
    R = _rz(np.array(yaw))
    poses = (local @ R.T + origin).astype(np.float32)

    frame_starts = [int(np.ceil(s * fps - 1e-9)) for s in starts] + [None]
    segments = []
    task_idx = np.empty(n, dtype=np.int16)
    for i, name in enumerate(names):
        a = frame_starts[i]
        b = frame_starts[i + 1]
        complete = b is not None and b <= n
        b = n if b is None else min(b, n)
        if a >= n:
            continue
        task_idx[a:b] = TASKS.index(name)
        segments.append({"task": name, "start": a, "end": b, "complete": bool(complete)})
    distinct = {s["task"] for s in segments}
    meta = {
        "task_per_frame": task_idx,
        "task_segments": segments,
        "tasks": TASKS,
        "handedness": subject.handedness,
        "stature": subject.stature,
        "world_origin": origin,
        "world_yaw": float(yaw),
        "bench_height": float(S.bench_z),
        "robot_handover_world": (R @ S.robot + origin),
        "frame": "world",
    }
    task = segments[0]["task"] if len(distinct) == 1 else "session"
    return MotionSequence(
        poses, fps=fps, layout="INHARD17", subject=subject.id, task=task, speed=speed, source="synthetic", meta=meta
    )


def generate_dataset(
    n_subjects: int = 16,
    sequences_per_subject: int = 6,
    duration_s: float = 40.0,
    fps: float = 120.0,
    speeds: Sequence[str] = SPEEDS,
    tasks: Sequence[str] = TASKS,
    seed: int = 0,
) -> list[MotionSequence]:
    """The default synthetic data set: ``n_subjects`` x ``sequences_per_subject`` sessions.

    Speeds cycle over the subject's sequences (balanced); each subject works through shuffled rounds of
    ``tasks`` carried across its sequences, so every subject performs every task. Sequence ``j`` of subject
    ``i`` draws from ``SeedSequence([seed, i, j])``: the same seed gives identical arrays.
    """
    speeds = list(speeds)
    for s in speeds:
        _check_speed(s)
    pool = _check_tasks(tasks)
    subjects = make_subjects(n_subjects, seed)
    out = []
    for i, sub in enumerate(subjects):
        queue_rng = np.random.default_rng(np.random.SeedSequence([seed, i, 10_000]))
        queue = _random_chain(queue_rng, pool, sequences_per_subject * (int(duration_s / _MIN_TASK_S) + 2))
        pos = 0
        for j in range(sequences_per_subject):
            rng = np.random.default_rng(np.random.SeedSequence([seed, i, j]))
            chain = queue[pos : pos + int(duration_s / _MIN_TASK_S) + 2] if len(pool) > 1 else pool
            seq = generate_sequence(sub, rng, speeds[j % len(speeds)], chain, duration_s, fps)
            seq.meta["seed"] = (seed, i, j)
            pos += len(seq.meta["task_segments"]) - (0 if seq.meta["task_segments"][-1]["complete"] else 1)
            out.append(seq)
    return out


def split_by_subject(
    seqs: Sequence[MotionSequence],
    val_subjects: Sequence[str] = ("S13", "S14"),
    test_subjects: Sequence[str] = ("S15", "S16"),
) -> dict[str, list[MotionSequence]]:
    """``{"train", "val", "test"}`` lists; a subject's sequences all land in one split."""
    val, test = set(val_subjects), set(test_subjects)
    if val & test:
        raise ValueError(f"split_by_subject: subjects {sorted(val & test)} are in both val and test")
    out: dict[str, list[MotionSequence]] = {"train": [], "val": [], "test": []}
    for s in seqs:
        out["val" if s.subject in val else "test" if s.subject in test else "train"].append(s)
    return out


def wrist_speeds(seq: MotionSequence) -> np.ndarray:
    """Wrist speeds (m/s) by finite differences, shape (T-1, 2) for (right, left)."""
    idx = [INHARD17.index("r_wrist"), INHARD17.index("l_wrist")]
    p = seq.to_layout("INHARD17").poses[:, idx].astype(np.float64)
    return np.linalg.norm(np.diff(p, axis=0), axis=-1) * seq.fps


def dataset_statistics(seqs: Sequence[MotionSequence]) -> dict[str, pd.DataFrame]:
    """Tables a user checks next to the data.

    - ``segment_lengths``: one row per (subject, bone): mean and std over all its frames (m).
    - ``wrist_speed``: both wrists' speed percentiles p50/p90/p99/max (m/s) per speed class.
    - ``task_durations``: complete task instances: count, mean/min/max duration (s) per task.
    - ``subjects``: stature, handedness, speed factor (from meta), sequences and frames per subject.
    """
    bone_names = [_bone_name(c, p) for c, p in INHARD17.bones]
    by_subject: dict[str, list[np.ndarray]] = {}
    speeds: dict[str, list[np.ndarray]] = {}
    durations: dict[str, list[float]] = {t: [] for t in TASKS}
    subj_rows: dict[str, dict] = {}
    for s in seqs:
        by_subject.setdefault(s.subject, []).append(INHARD17.bone_lengths(s.poses).astype(np.float64))
        speeds.setdefault(s.speed, []).append(wrist_speeds(s).ravel())
        for seg in s.meta.get("task_segments", []):
            if seg["complete"]:
                durations[seg["task"]].append((seg["end"] - seg["start"]) / s.fps)
        row = subj_rows.setdefault(
            s.subject, {"subject": s.subject, "stature_m": s.meta.get("stature", np.nan),
                        "handedness": s.meta.get("handedness", ""), "sequences": 0, "frames": 0},
        )  # fmt: skip
        row["sequences"] += 1
        row["frames"] += len(s)
    seg_rows = []
    for subj in sorted(by_subject):
        L = np.concatenate(by_subject[subj], axis=0)
        for b, name in enumerate(bone_names):
            seg_rows.append({"subject": subj, "bone": name, "mean_m": L[:, b].mean(), "std_m": L[:, b].std()})
    sp_rows = []
    for sp in [x for x in SPEEDS if x in speeds] + sorted(set(speeds) - set(SPEEDS)):
        v = np.concatenate(speeds[sp])
        sp_rows.append({"speed": sp, "p50": np.percentile(v, 50), "p90": np.percentile(v, 90),
                        "p99": np.percentile(v, 99), "max": v.max(), "n_samples": v.size})  # fmt: skip
    du_rows = []
    for t in TASKS:
        d = np.asarray(durations[t])
        du_rows.append({"task": t, "count": d.size, "mean_s": d.mean() if d.size else np.nan,
                        "min_s": d.min() if d.size else np.nan, "max_s": d.max() if d.size else np.nan})  # fmt: skip
    return {
        "segment_lengths": pd.DataFrame(seg_rows),
        "wrist_speed": pd.DataFrame(sp_rows).set_index("speed"),
        "task_durations": pd.DataFrame(du_rows).set_index("task"),
        "subjects": pd.DataFrame(list(subj_rows.values())).sort_values("subject").set_index("subject"),
    }


def _markdown(df: pd.DataFrame, floatfmt: str) -> str:
    """``df.to_markdown`` with integer columns kept as integers (tabulate would print them as floats)."""
    ints = [c for c in df.columns if pd.api.types.is_integer_dtype(df[c])]
    return df.astype({c: object for c in ints}).to_markdown(floatfmt=floatfmt)


def write_statistics(path_dir, seed: int = 0) -> None:
    """Generate the default data set with ``seed`` and write its statistics to ``path_dir``:
    ``segment_lengths.csv``, ``wrist_speed.csv``, ``task_durations.csv``, ``subjects.csv`` and ``stats.md``."""
    out = Path(path_dir)
    out.mkdir(parents=True, exist_ok=True)
    seqs = generate_dataset(seed=seed)
    subjects = {s.id: s for s in make_subjects(16, seed)}
    stats = dataset_statistics(seqs)
    subj = stats["subjects"]
    subj.insert(2, "speed_factor", [subjects[i].speed_factor for i in subj.index])
    for name, df in stats.items():
        atomic_write_text(out / f"{name}.csv", df.to_csv(index=name != "segment_lengths", float_format="%.6g"))
    seg = stats["segment_lengths"]
    wide = seg.pivot(index="subject", columns="bone", values="mean_m")[[_bone_name(c, p) for c, p in INHARD17.bones]]
    short = {
        "pelvis-spine": "lumbar", "spine-chest": "thoracic", "chest-neck": "cervical", "neck-head": "head",
        "chest-r_shoulder": "r_shoulder", "r_shoulder-r_elbow": "r_upper_arm", "r_elbow-r_wrist": "r_forearm",
        "chest-l_shoulder": "l_shoulder", "l_shoulder-l_elbow": "l_upper_arm", "l_elbow-l_wrist": "l_forearm",
        "pelvis-r_hip": "r_hip", "r_hip-r_knee": "r_thigh", "r_knee-r_ankle": "r_shank",
        "pelvis-l_hip": "l_hip", "l_hip-l_knee": "l_thigh", "l_knee-l_ankle": "l_shank",
    }  # fmt: skip
    wide = (wide * 100).rename(columns=short)
    keep = ["lumbar", "thoracic", "cervical", "head", "r_shoulder", "r_upper_arm", "r_forearm"]
    wide = wide[keep + ["r_hip", "r_thigh", "r_shank"]]
    wide.insert(0, "stature", subj["stature_m"] * 100)
    wide["max std (nm)"] = (seg.groupby("subject")["std_m"].max() * 1e9).round().astype(int)
    n_frames = sum(len(s) for s in seqs)
    cmd = f"hriml-bench synthetic-stats --out {path_dir} --seed {seed}"
    md = [
        "# Synthetic INHARD-like data set: statistics",
        "",
        f"Regenerate: `{cmd}`",
        "",
        f"Default data set `generate_dataset(seed={seed})`: {len(subjects)} subjects x 6 sessions of 40 s at "
        f"120 FPS = {len(seqs)} sequences, {n_frames} frames ({n_frames / 120 / 60:.1f} min), layout INHARD17, "
        "metres, world frame (z up). Generator: `src/hriml/data/synthetic.py`.",
        "",
        "## Subjects",
        "",
        _markdown(subj, ".3f"),
        "",
        "## Segment lengths (cm, mean over all frames; left side equals right)",
        "",
        "`max std` is the largest standard deviation of any bone's length over the subject's frames: bones are "
        "rigid to float32 precision.",
        "",
        _markdown(wide, ".1f"),
        "",
        "## Wrist speed (m/s, both wrists, finite differences at 120 FPS)",
        "",
        _markdown(stats["wrist_speed"], ".3f"),
        "",
        "## Task durations (s, complete instances)",
        "",
        _markdown(stats["task_durations"], ".2f"),
        "",
    ]
    atomic_write_text(out / "stats.md", "\n".join(md))

