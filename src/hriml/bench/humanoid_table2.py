"""Seed 001's Table 2 from simulated landmark sources: standard error per angle, robot vs Kinect / MediaPipe.

``hriml-bench humanoid [--out experiments/humanoid]`` writes ``table2.csv`` and
``table2.md``.

The seed films a person with a webcam (MediaPipe Pose) and a Kinect v2, computes the five angles (LSE, RSE,
LEW, REW, head) from each source's landmarks, drives its humanoid from the landmarks through the two-link
IK and a Python -> Arduino serial link, and reports, per angle, the standard error between the robot's
angles and each source's (Table 2). Neither the data nor the robot are available, so every part is
simulated here:

1. **Motion** (ground truth): ``hriml.data.synthetic.generate_sequence``: ``--subjects`` workers, one
   ``--duration`` s session each of the 13 bench tasks in shuffled order, resampled from 120 to 30 FPS (a
   webcam's rate). INHARD17 joints, metres, world frame (z up).
2. **Landmark sets.** The INHARD17 joints are placed into a MEDIAPIPE33 and a KINECT25 set by joint
   correspondence; the joints INHARD lacks are built rigidly from them: face (nose, eyes, ears, mouth) on a
   head frame (up = neck -> head, forward = the torso's forward), hands (index, pinky, thumb; Kinect's hand,
   hand tip, thumb) along the forearm, feet (heel, toe) from the ankle along the body's forward. Kinect's
   ``spine_shoulder`` is the shoulders' midpoint. These noise-free sets give each source's *true* angles
   (the sources define neck and head differently: MediaPipe's neck is the shoulders' midpoint, its head the
   ears' midpoint).
3. **Noise models**, in the frame of one static camera 2.5 m in front of the worker's initial heading, 1.2
   m high, looking at the worker (x right, y down, z = depth along the optical axis). Noise is AR(1) in
   time per landmark and axis, ``n_t = rho n_(t-1) + sqrt(1 - rho^2) sigma e_t``, so that it has the
   temporal correlation of a tracker's smoothed output. Values are modelling assumptions of the order
   reported for these systems, not measurements:

   - **MediaPipe** (monocular RGB; depth is inferred by the network, the image-plane position is what it
     sees): image-plane sigma 1.2 cm, depth sigma 5 cm, rho 0.8; x1.5 on wrists and hands, x1.2 on
     elbows (fast, small, often blurred).
   - **Kinect v2** (time-of-flight depth, per-pixel body-part forest): image-plane sigma 0.8 cm, depth sigma
     1.5 cm, rho 0.5; plus a **joint-specific bias** constant per subject, in the body frame: shoulders 3 cm
     up and 2 cm inward (Kinect's shoulder joints sit above and inside the glenohumeral centres), wrists
     2 cm along the forearm toward the hand, head 2 cm up, plus N(0, 1 cm) per joint and axis for every
     arm joint (shoulder, elbow, wrist, hand; head and neck get none sideways, by the body's symmetry);
     plus **misclassification bursts** (the seed's "multiple misclassifications"): per
     arm, Poisson-distributed at 0.25 per second, 0.1-0.5 s long, during which the wrist and hand joints
     jump by one random N(0, 10 cm) 3D offset and the elbow by half of it.
4. **Robot** (the seed's pipeline, §2.2-2.3, driven by the MediaPipe source as in its webcam set-up):
   ``hriml.robot.humanoid.ik_joint_angles`` maps each MediaPipe wrist (frontal plane, scaled from the
   human arm to the robot's) through ``ik_2link`` with the robot's links (``ROBOT_LINKS``: 0.14 and
   0.11 m, an assumed prototype with human arm proportions), keeping the elbow branch on the measured
   elbow's side; the head servo gets MediaPipe's head angle. The commands go through ``ServoLink`` over
   ``loop://`` at 30 Hz (limit 60 Hz), which clamps them to the servo limits (``SERVO_LIMITS``: hobby
   servos, 180 degrees at the shoulders, 270 at the elbows) and quantises them to 0.01 deg; the **robot
   angles are the commands read back** from the link. A frame
   whose IK has no solution (the noisy wrist beyond the robot's reach) or NaN landmarks holds the last
   command of that servo.
5. **Plane.** ``--plane image`` (default): every series' angles are taken in the camera's image plane
   (``joint_angles(..., normal=optical axis)``), as the seed computes them from the x/y coordinates of a
   camera the person faces; ``--plane body``: in each source's own estimate of the body's frontal plane,
   which the sources' depth noise tilts.
6. **Statistic.** The seed does not define its "standard error". Per angle and pair of series, this takes
   the per-frame difference ``d = wrap(a - b)`` (to (-180, 180] deg) over the frames where both exist and
   reports its standard deviation (the standard error of one series as a measurement of the other), in
   Table 2's layout; the CSV adds the bias (mean of ``d``), the RMSE and the standard error of the mean
   (SD / sqrt(n), n = frames) for readers who take the term in that sense.

Hand-written: a simulation of the seed's set-up; nothing to reuse.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from hriml.data.sequence import resample
from hriml.data.synthetic import Subject, generate_sequence, make_subjects
from hriml.files import atomic_write_text
from hriml.robot.humanoid import ANGLES, frontal_coordinates, ik_joint_angles, joint_angles
from hriml.robot.servo_link import ServoLink
from hriml.skeleton import INHARD17, KINECT25, MEDIAPIPE33

__all__ = ["SERVO_LIMITS", "ROBOT_LINKS", "SEED_TABLE2", "to_mediapipe", "to_kinect", "mediapipe_noise",
           "kinect_noise", "robot_angles", "simulate", "table2", "main"]

#: servo limits (deg): 180-degree hobby servos at the shoulders (0 = arm out horizontally, -90 = hanging
#: down, +45 = raised), 270-degree ones at the elbows (0 = straight, either way to 135), 90 degrees of neck
#: tilt
SERVO_LIMITS: dict[str, tuple[float, float]] = {
    "LSE": (-135.0, 45.0), "RSE": (-135.0, 45.0), "LEW": (-135.0, 135.0), "REW": (-135.0, 135.0),
    "head": (-45.0, 45.0),
}  # fmt: skip
#: the robot arm's link lengths (m): upper arm, forearm (a human's 0.186 : 0.146 of stature, Winter 2009)
ROBOT_LINKS = (0.14, 0.11)
#: the seed's Table 2: angle -> (robot vs Kinect, robot vs MediaPipe)
SEED_TABLE2 = {
    "LSE": (9.05954253, 9.005756), "RSE": (4.08329804, 4.083841), "LEW": (8.36706216, 8.384548),
    "REW": (3.72791752, 3.417926), "head": (0.7861822, 0.43512),
}  # fmt: skip
FPS = 30.0
#: a segment within this many degrees of the angle plane counts as "in the plane"
IN_PLANE_DEG = 30.0

# ------------------------------------------------------------------------------- landmark placement


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _body_frame(J: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame (forward, left, up) unit vectors of the trunk, (T, 3) each."""
    up = _unit(0.5 * (J["l_shoulder"] + J["r_shoulder"]) - J["pelvis"])
    lat = J["l_shoulder"] - J["r_shoulder"]
    left = _unit(lat - np.sum(lat * up, -1, keepdims=True) * up)
    return np.cross(left, up), left, up


def _inhard(poses: np.ndarray) -> dict[str, np.ndarray]:
    p = np.asarray(poses, dtype=np.float64)
    return {j: p[:, i] for i, j in enumerate(INHARD17.joints)}


def _head_points(J: dict, fwd: np.ndarray, scale: float) -> dict[str, np.ndarray]:
    """Face landmarks on a head frame: up = neck -> head, forward = the torso's forward made orthogonal."""
    up = _unit(J["head"] - J["neck"])
    f = _unit(fwd - np.sum(fwd * up, -1, keepdims=True) * up)
    left = np.cross(up, f)
    H = J["head"]

    def at(fw, lf, u):  # head-frame offsets in metres for a 1.75 m person
        return H + scale * (fw * f + lf * left + u * up)

    pts = {"nose": at(0.10, 0.0, -0.01)}
    for side, s in (("left", 1.0), ("right", -1.0)):
        pts[f"{side}_eye_inner"] = at(0.085, s * 0.017, 0.03)
        pts[f"{side}_eye"] = at(0.08, s * 0.032, 0.03)
        pts[f"{side}_eye_outer"] = at(0.07, s * 0.047, 0.03)
        pts[f"{side}_ear"] = at(0.0, s * 0.075, 0.0)
        pts[f"mouth_{side}"] = at(0.085, s * 0.025, -0.045)
    return pts


def _hand_points(elbow: np.ndarray, wrist: np.ndarray, up: np.ndarray, outward: np.ndarray, scale: float):
    """(direction along the forearm, a palm-side vector) and a point builder for hand landmarks."""
    d = _unit(wrist - elbow)
    side = outward - np.sum(outward * d, -1, keepdims=True) * d
    side = _unit(np.where(np.linalg.norm(side, axis=-1, keepdims=True) > 1e-6, side, up))

    def at(along, across):
        return wrist + scale * (along * d + across * side)

    return at


def to_mediapipe(poses: np.ndarray, stature: float = 1.75) -> np.ndarray:
    """Noise-free MEDIAPIPE33 landmarks ``(T, 33, 3)`` for INHARD17 poses ``(T, 17, 3)`` (same frame)."""
    J = _inhard(poses)
    fwd, left, up = _body_frame(J)
    k = stature / 1.75
    pts = _head_points(J, fwd, k)
    for side, s, o in (("left", "l", left), ("right", "r", -left)):
        for j in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle"):
            pts[f"{side}_{j}"] = J[f"{s}_{j}"]
        hand = _hand_points(J[f"{s}_elbow"], J[f"{s}_wrist"], up, o, k)
        pts[f"{side}_index"] = hand(0.09, -0.01)
        pts[f"{side}_pinky"] = hand(0.08, 0.03)
        pts[f"{side}_thumb"] = hand(0.05, -0.035)
        pts[f"{side}_heel"] = J[f"{s}_ankle"] - k * (0.05 * fwd + 0.04 * up)
        pts[f"{side}_foot_index"] = J[f"{s}_ankle"] + k * (0.15 * fwd - 0.06 * up)
    return np.stack([pts[j] for j in MEDIAPIPE33.joints], axis=1).astype(np.float32)


def to_kinect(poses: np.ndarray, stature: float = 1.75) -> np.ndarray:
    """Noise-free KINECT25 joints ``(T, 25, 3)`` for INHARD17 poses ``(T, 17, 3)`` (same frame)."""
    J = _inhard(poses)
    fwd, left, up = _body_frame(J)
    k = stature / 1.75
    pts = {"spine_base": J["pelvis"], "spine_mid": J["spine"], "neck": J["neck"], "head": J["head"],
           "spine_shoulder": 0.5 * (J["l_shoulder"] + J["r_shoulder"])}
    for side, s, o in (("left", "l", left), ("right", "r", -left)):
        for j in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle"):
            pts[f"{j}_{side}"] = J[f"{s}_{j}"]
        hand = _hand_points(J[f"{s}_elbow"], J[f"{s}_wrist"], up, o, k)
        pts[f"hand_{side}"] = hand(0.07, 0.0)
        pts[f"hand_tip_{side}"] = hand(0.15, 0.0)
        pts[f"thumb_{side}"] = hand(0.06, -0.035)
        pts[f"foot_{side}"] = J[f"{s}_ankle"] + k * (0.12 * fwd - 0.05 * up)
    return np.stack([pts[j] for j in KINECT25.joints], axis=1).astype(np.float32)


# ------------------------------------------------------------------------------------- noise models


def camera_axes(yaw: float, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation ``R`` (rows = camera x right, y down, z optical axis, in world coordinates) and position of
    a camera 2.5 m in front of a worker facing ``yaw`` at ``origin``, 1.2 m high, looking back at them."""
    f = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    z, y = -f, -up
    R = np.stack([np.cross(y, z), y, z])
    return R, np.asarray(origin, dtype=np.float64) + 2.5 * f + np.array([0.0, 0.0, 1.2])


def _ar1(rng: np.random.Generator, shape: tuple[int, ...], rho: float) -> np.ndarray:
    """Unit-variance AR(1) noise along axis 0."""
    e = rng.standard_normal(shape)
    out = np.empty(shape)
    out[0] = e[0]
    a = np.sqrt(1.0 - rho * rho)
    for t in range(1, shape[0]):
        out[t] = rho * out[t - 1] + a * e[t]
    return out


def _camera_noise(rng, T: int, sigma_xy: float, sigma_z: float, rho: float, gain: np.ndarray, R: np.ndarray):
    """World-frame noise (T, J, 3) whose camera-frame components have the given sigmas, per-joint gains."""
    n = _ar1(rng, (T, len(gain), 3), rho) * np.array([sigma_xy, sigma_xy, sigma_z]) * gain[None, :, None]
    return n @ R  # camera -> world: rows of R are the camera axes


def mediapipe_noise(landmarks: np.ndarray, rng: np.random.Generator, R: np.ndarray) -> np.ndarray:
    """MEDIAPIPE33 landmarks with the MediaPipe noise model of the module docstring."""
    gain = np.ones(MEDIAPIPE33.n_joints)
    for side in ("left", "right"):
        gain[MEDIAPIPE33.index(f"{side}_elbow")] = 1.2
        for j in ("wrist", "index", "pinky", "thumb"):
            gain[MEDIAPIPE33.index(f"{side}_{j}")] = 1.5
    T = landmarks.shape[0]
    return (landmarks + _camera_noise(rng, T, 0.012, 0.05, 0.8, gain, R)).astype(np.float32)


def kinect_noise(joints: np.ndarray, rng: np.random.Generator, R: np.ndarray, fps: float = FPS) -> np.ndarray:
    """KINECT25 joints with the Kinect noise model of the module docstring (bias, jitter, bursts)."""
    p = np.asarray(joints, dtype=np.float64).copy()
    T = p.shape[0]
    ix = KINECT25.index
    J = {"pelvis": p[:, ix("spine_base")], "l_shoulder": p[:, ix("shoulder_left")],
         "r_shoulder": p[:, ix("shoulder_right")]}
    fwd, left, up = _body_frame(J)
    # joint-specific bias, constant per subject, in the body frame (fwd, left, up)
    for side, s in (("left", 1.0), ("right", -1.0)):
        inward = -s * left
        p[:, ix(f"shoulder_{side}")] += 0.03 * up + 0.02 * inward
        d = _unit(p[:, ix(f"wrist_{side}")] - p[:, ix(f"elbow_{side}")])
        p[:, ix(f"wrist_{side}")] += 0.02 * d
    p[:, ix("head")] += 0.02 * up
    for j in (f"{a}_{s}" for a in ("shoulder", "elbow", "wrist", "hand") for s in ("left", "right")):
        b = rng.normal(0.0, 0.01, 3)
        p[:, ix(j)] += b[0] * fwd + b[1] * left + b[2] * up
    # misclassification bursts per arm
    for side in ("left", "right"):
        n_bursts = rng.poisson(0.25 * T / fps)
        for _ in range(n_bursts):
            a = int(rng.integers(0, T))
            b = min(T, a + round(rng.uniform(0.1, 0.5) * fps))
            off = rng.normal(0.0, 0.10, 3)
            for j in ("wrist", "hand", "hand_tip", "thumb"):
                p[a:b, ix(f"{j}_{side}")] += off
            p[a:b, ix(f"elbow_{side}")] += 0.5 * off
    p += _camera_noise(rng, T, 0.008, 0.015, 0.5, np.ones(KINECT25.n_joints), R)
    return p.astype(np.float32)


# ------------------------------------------------------------------------------------------- robot


def robot_angles(mediapipe: np.ndarray, normal=None, port_url: str = "loop://") -> tuple[dict[str, np.ndarray], dict]:
    """The robot's angles for MEDIAPIPE33 landmarks ``(T, 33, 3)`` at 30 FPS: IK commands sent through a
    :class:`ServoLink` (clamped to ``SERVO_LIMITS``) and read back from its loop-back. Returns the angles
    (deg, ``(T,)`` per name) and the link's counts (sent, dropped, clamped per servo, IK holds).
    ``normal``: the angle plane (``None`` = the body's frontal plane), see ``joint_angles``."""
    cmd = ik_joint_angles(mediapipe, "MEDIAPIPE33", *ROBOT_LINKS, normal=normal)
    T = mediapipe.shape[0]
    clock = [0.0]
    out = {k: np.full(T, np.nan) for k in ANGLES}
    held = dict.fromkeys(ANGLES, 0)
    last: dict[str, float] = {}
    with ServoLink(port_url, 115200, SERVO_LIMITS, max_rate_hz=60.0, clock=lambda: clock[0]) as link:
        for t in range(T):
            clock[0] = t / FPS
            frame = {}
            for k in ANGLES:
                v = cmd[k][t]
                if np.isfinite(v):
                    frame[k] = float(v)
                elif k in last:
                    frame[k], held[k] = last[k], held[k] + 1
            if not frame:
                continue
            res = link.send(frame)
            if not res.sent:
                raise RuntimeError(f"robot_angles: frame {t} was dropped: {res.reason}")
            ack = link.read_ack()
            if not ack.matches_sent:
                raise RuntimeError(f"robot_angles: frame {t} came back altered: {ack}")
            last.update(frame)
            for k, v in ack.angles.items():
                out[k][t] = v
        stats = {**link.stats, "clamped": dict(link.clamp_counts), "ik_held": held}
    return out, stats


# ---------------------------------------------------------------------------------------- the table


def simulate(n_subjects: int = 8, duration_s: float = 60.0, seed: int = 0, plane: str = "image"
             ) -> tuple[dict[str, dict], dict]:
    """Angle series ``series[source][angle]`` (deg, all subjects concatenated) for the sources
    ``robot``, ``kinect``, ``mediapipe``, ``truth_kinect``, ``truth_mediapipe`` (noise-free placements)
    and ``truth_inhard`` (the INHARD17 joints themselves), and the robot link's counts. ``series["in_plane"]``
    holds per angle a boolean mask (as floats) of the frames whose true arm lies near the plane (both
    segments within ``IN_PLANE_DEG`` of it; all frames for ``head``).

    ``plane``: ``"image"`` = angles in the camera's image plane (``normal`` = its optical axis), as the
    seed computes them from a camera the person faces; ``"body"`` = the body's own frontal plane."""
    if plane not in ("image", "body"):
        raise ValueError(f"simulate: plane must be 'image' or 'body', got {plane!r}")
    subjects: list[Subject] = make_subjects(n_subjects, seed)
    names = ("robot", "kinect", "mediapipe", "truth_kinect", "truth_mediapipe", "truth_inhard", "in_plane")
    parts: dict[str, list[dict]] = {n: [] for n in names}
    stats_all = {"frames": 0, "sent": 0, "dropped": 0, "clamped": dict.fromkeys(ANGLES, 0),
                 "ik_held": dict.fromkeys(ANGLES, 0)}
    for i, sub in enumerate(subjects):
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0x001, i]))
        seq = resample(generate_sequence(sub, rng, speed="medium", duration_s=duration_s), FPS)
        R, _ = camera_axes(seq.meta["world_yaw"], seq.meta["world_origin"])
        mp_true = to_mediapipe(seq.poses, sub.stature)
        kn_true = to_kinect(seq.poses, sub.stature)
        mp = mediapipe_noise(mp_true, rng, R)
        kn = kinect_noise(kn_true, rng, R)
        nrm = R[2] if plane == "image" else None
        robot, st = robot_angles(mp, nrm)
        parts["robot"].append(robot)
        parts["kinect"].append(joint_angles(kn, "KINECT25", normal=nrm))
        parts["mediapipe"].append(joint_angles(mp, "MEDIAPIPE33", normal=nrm))
        parts["truth_kinect"].append(joint_angles(kn_true, "KINECT25", normal=nrm))
        parts["truth_mediapipe"].append(joint_angles(mp_true, "MEDIAPIPE33", normal=nrm))
        parts["truth_inhard"].append(joint_angles(seq.poses, "INHARD17", normal=nrm))
        parts["in_plane"].append(_in_plane(mp_true, nrm))
        stats_all["frames"] += len(seq)
        stats_all["sent"] += st["sent"]
        stats_all["dropped"] += st["dropped"]
        for k in ANGLES:
            stats_all["clamped"][k] += st["clamped"].get(k, 0)
            stats_all["ik_held"][k] += st["ik_held"][k]
    series = {n: {k: np.concatenate([p[k] for p in parts[n]]) for k in ANGLES} for n in names}
    return series, stats_all


def _in_plane(mediapipe: np.ndarray, normal) -> dict[str, np.ndarray]:
    """Per angle, 1.0 where both arm segments of that side are within ``IN_PLANE_DEG`` of the plane."""
    fc = frontal_coordinates(mediapipe, "MEDIAPIPE33", normal=normal)
    p = np.asarray(mediapipe, dtype=np.float64)
    ix = MEDIAPIPE33.index
    cos = np.cos(np.radians(IN_PLANE_DEG))
    out = {"head": np.ones(len(p))}
    for s, side, name in (("l", "L", "left"), ("r", "R", "right")):
        sh, el, wr = (p[:, ix(f"{name}_{j}")] for j in ("shoulder", "elbow", "wrist"))
        up_ok = np.linalg.norm(fc.elbow[s], axis=1) >= cos * np.linalg.norm(el - sh, axis=1)
        fo_ok = np.linalg.norm(fc.wrist[s] - fc.elbow[s], axis=1) >= cos * np.linalg.norm(wr - el, axis=1)
        out[f"{side}SE"] = out[f"{side}EW"] = (up_ok & fo_ok).astype(np.float64)
    return out


#: the comparisons reported: (label, series a, series b)
COMPARISONS = (
    ("robot vs Kinect", "robot", "kinect"),
    ("robot vs MediaPipe", "robot", "mediapipe"),
    ("Kinect vs truth", "kinect", "truth_kinect"),
    ("MediaPipe vs truth", "mediapipe", "truth_mediapipe"),
    ("robot vs truth", "robot", "truth_mediapipe"),
    ("Kinect truth vs INHARD17", "truth_kinect", "truth_inhard"),
    ("MediaPipe truth vs INHARD17", "truth_mediapipe", "truth_inhard"),
)
_MAIN = 5  # the first five comparisons go to the markdown tables; all of them to the CSV


def _wrapdiff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a - b + 180.0) % 360.0 - 180.0


def _stats(d: np.ndarray) -> dict:
    d = d[np.isfinite(d)]
    sd = float(np.std(d, ddof=1)) if d.size > 1 else float("nan")
    return {"n": int(d.size), "sd_deg": sd, "sem_deg": sd / np.sqrt(d.size) if d.size else float("nan"),
            "bias_deg": float(d.mean()) if d.size else float("nan"),
            "rmse_deg": float(np.sqrt(np.mean(d * d))) if d.size else float("nan")}


def table2(series: dict[str, dict]) -> pd.DataFrame:
    """Long table: one row per (frames, angle, comparison) with n, sd, sem, bias, rmse (deg); ``frames`` is
    ``all`` or ``in_plane`` (the true arm within ``IN_PLANE_DEG`` of the plane)."""
    rows = []
    for frames in ("all", "in_plane"):
        for k in ANGLES:
            keep = np.ones(len(series["robot"][k]), bool) if frames == "all" else series["in_plane"][k] > 0
            for label, a, b in COMPARISONS:
                d = _wrapdiff(series[a][k], series[b][k])[keep]
                rows.append({"frames": frames, "angle": k, "comparison": label, **_stats(d)})
    return pd.DataFrame(rows)


def _markdown(df: pd.DataFrame, stats: dict, args: argparse.Namespace) -> str:
    sd = df[df.frames == "all"].pivot(index="angle", columns="comparison", values="sd_deg").loc[list(ANGLES)]
    sdp = df[df.frames == "in_plane"].pivot(index="angle", columns="comparison", values="sd_deg").loc[list(ANGLES)]
    n_in = df[(df.frames == "in_plane") & (df.comparison == "robot vs truth")].set_index("angle")["n"]
    n_all = df[(df.frames == "all") & (df.comparison == "robot vs truth")].set_index("angle")["n"]
    label = {k: f"{k} angles" for k in ANGLES}
    main = pd.DataFrame({
        "Joint angle landmarks": [label[k] for k in ANGLES],
        "SE robot vs Kinect (sim)": sd["robot vs Kinect"].to_numpy(),
        "SE robot vs MediaPipe (sim)": sd["robot vs MediaPipe"].to_numpy(),
        "seed: robot vs Kinect": [SEED_TABLE2[k][0] for k in ANGLES],
        "seed: robot vs MediaPipe": [SEED_TABLE2[k][1] for k in ANGLES],
    })
    extra = pd.DataFrame({"Joint angle landmarks": [label[k] for k in ANGLES],
                          **{c: sd[c].to_numpy() for c in ("Kinect vs truth", "MediaPipe vs truth", "robot vs truth")}})
    inplane = pd.DataFrame({"Joint angle landmarks": [label[k] for k in ANGLES],
                            "share of frames": [n_in[k] / max(n_all[k], 1) for k in ANGLES],
                            **{c: sdp[c].to_numpy() for c, _, _ in COMPARISONS[:_MAIN]}})
    frames = stats["frames"]
    clamp = ", ".join(f"{k} {100 * stats['clamped'][k] / frames:.1f} %" for k in ANGLES)
    held = ", ".join(f"{k} {100 * stats['ik_held'][k] / frames:.2f} %" for k in ANGLES)
    cmd = (f"hriml-bench humanoid --out {args.out} --subjects {args.subjects} "
           f"--duration {args.duration:g} --seed {args.seed} --plane {args.plane}")
    return "\n".join([
        "# Seed 001, Table 2 (simulated): standard error between robot, Kinect and MediaPipe joint angles",
        "",
        f"Regenerate: `{cmd}`. Models and definitions: `README.md` and `src/hriml/bench/humanoid_table2.py`.",
        "",
        (f"{args.subjects} synthetic subjects x {args.duration:g} s at 30 FPS = {frames} frames; angles in the "
         f"{'camera image plane' if args.plane == 'image' else 'body frontal plane'}. Degrees; "
         "\"SE\" = standard deviation of the per-frame angle difference (wrapped to +-180 deg). The robot is "
         "driven from the MediaPipe source through the two-link IK and the servo link."),
        "",
        main.to_markdown(index=False, floatfmt=".3f"),
        "",
        "## Each series against the ground truth (same statistic)",
        "",
        ("Truth = the source's own landmark set without noise (its own neck / head definitions); the robot is "
         "compared with the MediaPipe truth."),
        "",
        extra.to_markdown(index=False, floatfmt=".3f"),
        "",
        f"## Frames whose true arm lies within {IN_PLANE_DEG:g} deg of the plane (same statistic)",
        "",
        ("Both arm segments of that side within that angle of the plane, judged on the noise-free MediaPipe "
         "set: the postures closest to what a planar two-link arm can copy. Head: all frames."),
        "",
        inplane.to_markdown(index=False, floatfmt=".3f"),
        "",
        "## Robot link",
        "",
        (f"Frames sent {stats['sent']}, dropped by the rate limit {stats['dropped']}. Commands clamped to the "
         f"servo limits (share of frames): {clamp}. Commands held because the IK had no solution or a "
         f"landmark was missing: {held}."),
        "",
        "All statistics (n, SD, SEM, bias, RMSE) per angle and comparison: `table2.csv`.",
        "",
    ])


def main(argv: Sequence[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="hriml-bench humanoid", description=__doc__.split("\n")[0])
    p.add_argument("--out", default="experiments/humanoid", help="folder for table2.csv and table2.md")
    p.add_argument("--subjects", type=int, default=8)
    p.add_argument("--duration", type=float, default=60.0, help="seconds of motion per subject")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--plane", choices=("image", "body"), default="image",
                   help="angle plane: the camera's image plane (seed's set-up) or the body's frontal plane")
    args = p.parse_args(argv)
    if args.subjects < 1 or not args.duration > 0:
        p.error("--subjects must be >= 1 and --duration > 0")
    t0 = time.perf_counter()
    series, stats = simulate(args.subjects, args.duration, args.seed, args.plane)
    df = table2(series)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "table2.csv", df.to_csv(index=False, float_format="%.6g"))
    atomic_write_text(out / "table2.md", _markdown(df, stats, args))
    print(_markdown(df, stats, args))
    print(f"wrote {out / 'table2.csv'} and {out / 'table2.md'} in {time.perf_counter() - t0:.1f} s")

