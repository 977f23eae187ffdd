"""Simulated people detectors of seed 003 §II-A: the laser leg detector and the RGB-D upper-body detector.

Each detector runs at its own rate with its own noise, field of view, range, occlusion and false positives,
and publishes what the ROS detectors publish to the tracker (``geometry_msgs/PoseArray``, §II-E): time-stamped
2D positions in the ``world`` frame. Inputs are ground truth over time: people positions ``(P, T, 2)``
(world), their postures (``hriml.data.pedestrians`` codes) and presence, the robot pose ``(T, 3)``
(x, y, yaw; the detectors ride on it) and fixed leg-like clutter.

Per capture (both detectors):

1. capture times: ``1 / rate_hz`` apart with a uniform jitter of ``rate_jitter`` of the period; a capture is
   dropped with ``p_drop``;
2. ground truth and robot pose interpolated linearly at the capture time (posture and presence from the
   previous ground-truth frame);
3. candidates: people present within the sensor's range and horizontal field of view (sensor frame = robot
   base frame rotated by ``yaw``; the sensors look along the robot's heading);
4. occlusion: a person is missed when the ray from the sensor to their centre passes within
   ``occlusion_radius_m`` of a nearer person (2D ray/circle test);
5. a visible person is detected with ``p_detect`` (``p_detect_sitting`` when seated), with isotropic
   Gaussian noise of ``noise_m`` per axis;
6. false positives: each fixed clutter spot in view fires with ``p_clutter`` (flicker), plus
   Poisson(``fp_rate``) random ones uniform over the sensor's view area; they carry the same noise;
7. the message's positions are shuffled (detectors publish no identities).

The robot pose is taken as exact (perfect localisation: an assumption; the seed's tracker works in a fixed
world frame, §II-B). Detection latency is not modelled (timestamps are capture times, as ROS headers are).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Detections",
    "DetectorSpec",
    "LegDetector",
    "UpperBodyDetector",
    "default_detectors",
    "detect",
    "detect_scene",
    "merge_streams",
    "occluded",
]

SITTING = 2  # hriml.data.pedestrians.SITTING (sensing does not import data: one-way imports)


@dataclass(frozen=True, eq=False)
class Detections:
    """One detector message: capture time ``t`` (s), ``detector`` name, ``positions`` ``(N, 2)`` world frame.

    ``source``: ``(N,)`` ground-truth person index of each detection, -1 for a false positive (for analysis
    only: a real detector does not know it). Unpacks as the message triple ``t, detector, positions``.
    """

    t: float
    detector: str
    positions: np.ndarray
    source: np.ndarray

    def __iter__(self) -> Iterator:
        return iter((self.t, self.detector, self.positions))


@dataclass(frozen=True)
class DetectorSpec:
    """The parameters of one simulated detector (see the module docstring for how each is used)."""

    name: str
    rate_hz: float
    rate_jitter: float
    p_drop: float
    fov_deg: float
    min_range_m: float
    max_range_m: float
    noise_m: float
    p_detect: float
    p_detect_sitting: float
    occlusion_radius_m: float
    p_clutter: float
    fp_rate: float
    mount_height_m: float
    offset_m: float = 0.0  # sensor ahead of the robot's centre along its heading

    def __post_init__(self) -> None:
        for k in ("rate_hz", "fov_deg", "max_range_m"):
            v = getattr(self, k)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"{self.name}: {k} must be positive, got {v!r}")
        for k in ("rate_jitter", "min_range_m", "noise_m", "occlusion_radius_m", "fp_rate"):
            v = getattr(self, k)
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"{self.name}: {k} must be >= 0, got {v!r}")
        for k in ("p_drop", "p_detect", "p_detect_sitting", "p_clutter"):
            v = getattr(self, k)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{self.name}: {k} must be in [0, 1], got {v!r}")
        if self.fov_deg > 360:
            raise ValueError(f"{self.name}: fov_deg must be <= 360, got {self.fov_deg!r}")
        if self.min_range_m >= self.max_range_m:
            raise ValueError(f"{self.name}: min_range_m must be < max_range_m")
        if self.rate_jitter >= 0.5:
            raise ValueError(f"{self.name}: rate_jitter must be < 0.5 (captures stay ordered)")


def LegDetector(**overrides) -> DetectorSpec:  # noqa: N802 -- reads as a class at call sites
    """The ROS ``leg_detector`` (Arras et al. [12], wg-perception/people) on the Sick S300 laser (§II-A).

    Values and sources:

    - ``rate_hz=12.5``: the S300 at its 80 ms basic response time (datasheet); within 10-15 Hz. Jitter 5 %,
      no drops (assumption).
    - ``fov_deg=270``: the S300's scanning angle (datasheet; §II-A: "a wider field of view than a camera").
    - ``min_range_m=0.1``, ``max_range_m=8.0``: legs are too sparse in the scan beyond ~8 m (the S300's
      warning-field range; assumption for the detector's useful range).
    - ``noise_m=0.09``: the leg pair's centre vs the body centre, per axis (assumption, 8-10 cm).
    - ``p_detect=0.85``: Arras et al. report ~90 % true positives on office data; lower for a moving robot
      (assumption). ``p_detect_sitting=0.8``: legs under a chair remain visible (assumption; the seed only
      says the upper-body detector fails on sitting people, §IV).
    - ``occlusion_radius_m=0.2``: half the width of two legs at laser height (assumption).
    - ``p_clutter=0.15``: chair and table legs flicker in and out (assumption); ``fp_rate=0.2`` random false
      positives per scan (assumption; the AdaBoost classifier's false alarms in clutter).
    - ``mount_height_m=0.3``: laser at robot base height (Scitos G5; for documentation, the 2D model ignores
      it); ``offset_m=0``.
    """
    p = dict(name="leg_detector", rate_hz=12.5, rate_jitter=0.05, p_drop=0.0, fov_deg=270.0, min_range_m=0.1,
             max_range_m=8.0, noise_m=0.09, p_detect=0.85, p_detect_sitting=0.8, occlusion_radius_m=0.2,
             p_clutter=0.15, fp_rate=0.2, mount_height_m=0.3)
    p.update(overrides)
    return DetectorSpec(**p)


def UpperBodyDetector(**overrides) -> DetectorSpec:  # noqa: N802
    """The upper-body detector (Mitzel & Leibe [11], STRANDS port) on the Asus Xtion at 1.72 m (§II-A).

    Values and sources:

    - ``rate_hz=25``: "≈25fps which corresponds to the frame rate of the Asus Xtion" (§II-A); ``p_drop=0.1``
      frames lost to processing, so ~22.5 Hz effective (assumption); jitter 10 % (assumption).
    - ``fov_deg=58``: the Xtion's horizontal field of view (datasheet); the PTU looks along the heading.
    - ``min_range_m=0.5``, ``max_range_m=5.0``: closer, the upper body leaves the image; beyond ~5 m the
      depth template fails (assumption; the detector targets "close range", §II-A).
    - ``noise_m=0.05``: depth-based centre estimate (assumption).
    - ``p_detect=0.9`` (assumption); ``p_detect_sitting=0``: the template and ROI are for upright, walking or
      standing people, sitting people are missed (§II-A, §IV, Fig. 7(b)).
    - ``occlusion_radius_m=0.25``: half a shoulder width (assumption).
    - ``p_clutter=0`` (clutter is leg-like, not upper-body-like), ``fp_rate=0.02`` per frame: "few false
      positives" of a template on depth (assumption).
    - ``mount_height_m=1.72`` (§II-A), ``offset_m=0``.
    """
    p = dict(name="upper_body_detector", rate_hz=25.0, rate_jitter=0.1, p_drop=0.1, fov_deg=58.0,
             min_range_m=0.5, max_range_m=5.0, noise_m=0.05, p_detect=0.9, p_detect_sitting=0.0,
             occlusion_radius_m=0.25, p_clutter=0.0, fp_rate=0.02, mount_height_m=1.72)
    p.update(overrides)
    return DetectorSpec(**p)


def default_detectors() -> list[DetectorSpec]:
    """The seed's two detectors with their default parameters (names match the tracker config)."""
    return [LegDetector(), UpperBodyDetector()]


def occluded(sensor: np.ndarray, targets: np.ndarray, radius: float, valid: np.ndarray | None = None) -> np.ndarray:
    """``(N,)`` True where the segment from ``sensor`` ``(2,)`` to target ``i`` passes within ``radius`` of
    another, nearer target ``j`` (2D ray/circle test; all in one frame). ``valid`` masks possible occluders."""
    rel = np.asarray(targets, dtype=np.float64) - sensor
    n = len(rel)
    if n < 2 or radius <= 0:
        return np.zeros(n, dtype=bool)
    valid = np.ones(n, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    dist = np.linalg.norm(rel, axis=-1)
    u = rel / np.maximum(dist, 1e-12)[:, None]
    along = rel @ u.T  # along[j, i]: projection of occluder j on the ray to target i
    perp = np.abs(rel[:, None, 0] * u[None, :, 1] - rel[:, None, 1] * u[None, :, 0])
    blocks = (along > 0) & (along < dist[None, :]) & (perp < radius) & valid[:, None]
    np.fill_diagonal(blocks, False)
    return blocks.any(0)


def _interp_pose(t_gt: np.ndarray, pose: np.ndarray, tc: np.ndarray) -> np.ndarray:
    yaw = np.unwrap(pose[:, 2])
    return np.column_stack([np.interp(tc, t_gt, pose[:, 0]), np.interp(tc, t_gt, pose[:, 1]),
                            np.interp(tc, t_gt, yaw)])


def _in_view(rel: np.ndarray, yaw: float, spec: DetectorSpec) -> np.ndarray:
    d = np.linalg.norm(rel, axis=-1)
    bearing = np.arctan2(rel[:, 1], rel[:, 0]) - yaw
    bearing = np.angle(np.exp(1j * bearing))
    return (d >= spec.min_range_m) & (d <= spec.max_range_m) & (np.abs(np.degrees(bearing)) <= spec.fov_deg / 2)


def _random_in_view(rng: np.random.Generator, n: int, spec: DetectorSpec) -> np.ndarray:
    """``n`` points uniform over the sensor's view sector (sensor frame)."""
    r0, r1 = spec.min_range_m, spec.max_range_m
    r = np.sqrt(rng.uniform(r0**2, r1**2, n))
    a = np.radians(rng.uniform(-spec.fov_deg / 2, spec.fov_deg / 2, n))
    return np.column_stack([r * np.cos(a), r * np.sin(a)])


def detect(
    spec: DetectorSpec,
    t: np.ndarray,
    people: np.ndarray,
    robot_pose: np.ndarray,
    posture: np.ndarray | None = None,
    present: np.ndarray | None = None,
    clutter: np.ndarray | None = None,
    seed: int | np.random.Generator | None = 0,
) -> list[Detections]:
    """Messages of detector ``spec`` over ground truth ``people`` ``(P, T, 2)`` at times ``t`` ``(T,)``.

    ``robot_pose``: ``(T, 3)`` (world); ``posture``: ``(P, T)`` codes (``SITTING`` = 2; default all upright);
    ``present``: ``(P, T)`` bool (default: where positions are finite); ``clutter``: ``(M, 2)`` world.
    """
    t = np.asarray(t, dtype=np.float64)
    people = np.asarray(people, dtype=np.float64)
    robot_pose = np.asarray(robot_pose, dtype=np.float64)
    if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("t must be a strictly increasing 1D array of >= 2 times")
    if people.ndim != 3 or people.shape[1:] != (len(t), 2):
        raise ValueError(f"people must be (P, {len(t)}, 2), got {people.shape}")
    if robot_pose.shape != (len(t), 3):
        raise ValueError(f"robot_pose must be ({len(t)}, 3), got {robot_pose.shape}")
    P = people.shape[0]
    present = np.isfinite(people).all(-1) if present is None else np.asarray(present, dtype=bool)
    posture = np.zeros((P, len(t)), dtype=np.int8) if posture is None else np.asarray(posture)
    clutter = np.zeros((0, 2)) if clutter is None else np.asarray(clutter, dtype=np.float64).reshape(-1, 2)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

    period = 1.0 / spec.rate_hz
    n_cap = int(np.floor((t[-1] - t[0]) / period))
    tc = t[0] + period * (np.arange(n_cap) + 0.5) + rng.uniform(-spec.rate_jitter, spec.rate_jitter, n_cap) * period
    tc = tc[(tc >= t[0]) & (tc <= t[-1])]
    tc = tc[rng.random(len(tc)) >= spec.p_drop]
    pose = _interp_pose(t, robot_pose, tc)
    idx = np.clip(np.searchsorted(t, tc, side="right") - 1, 0, len(t) - 1)  # previous ground-truth frame
    filled = np.where(np.isfinite(people), people, 0.0)
    gx = np.stack([np.interp(tc, t, filled[p, :, 0]) for p in range(P)]) if P else np.zeros((0, len(tc)))
    gy = np.stack([np.interp(tc, t, filled[p, :, 1]) for p in range(P)]) if P else np.zeros((0, len(tc)))
    out: list[Detections] = []
    for c, tcap in enumerate(tc):
        yaw = pose[c, 2]
        sensor = pose[c, :2] + spec.offset_m * np.array([np.cos(yaw), np.sin(yaw)])
        pres = present[:, idx[c]] & present[:, min(idx[c] + 1, len(t) - 1)]
        xy = np.column_stack([gx[:, c], gy[:, c]])
        rel = xy - sensor
        cand = pres & _in_view(rel, yaw, spec)
        occ = occluded(sensor, xy, spec.occlusion_radius_m, valid=pres)
        vis = cand & ~occ
        p_det = np.where(posture[:, idx[c]] == SITTING, spec.p_detect_sitting, spec.p_detect)
        hit = vis & (rng.random(P) < p_det)
        det = [xy[hit]]
        src = [np.flatnonzero(hit)]
        if len(clutter) and spec.p_clutter > 0:
            crel = clutter - sensor
            cvis = _in_view(crel, yaw, spec)
            if pres.any():  # people occlude clutter too
                both = np.concatenate([xy[pres], clutter])
                cocc = occluded(sensor, both, spec.occlusion_radius_m)[int(pres.sum()):]
                cvis &= ~cocc
            cf = cvis & (rng.random(len(clutter)) < spec.p_clutter)
            det.append(clutter[cf])
            src.append(np.full(int(cf.sum()), -1))
        n_fp = int(rng.poisson(spec.fp_rate)) if spec.fp_rate > 0 else 0
        if n_fp:
            loc = _random_in_view(rng, n_fp, spec)
            cy, sy = np.cos(yaw), np.sin(yaw)
            det.append(sensor + loc @ np.array([[cy, sy], [-sy, cy]]))
            src.append(np.full(n_fp, -1))
        pos = np.concatenate(det) if det else np.zeros((0, 2))
        pos = pos + rng.normal(0.0, spec.noise_m, pos.shape)
        s = np.concatenate(src).astype(np.int64)
        perm = rng.permutation(len(pos))
        out.append(Detections(t=float(tcap), detector=spec.name, positions=pos[perm], source=s[perm]))
    return out


def detect_scene(scene, detectors: Sequence[DetectorSpec] | None = None, seed: int = 0) -> dict[str, list[Detections]]:
    """Run each detector on an ``OfficeScene``-like object (``t``, ``positions``, ``robot_pose``, and optional
    ``posture``, ``present``, ``clutter``); detector ``i`` uses its own stream seeded by ``(seed, i)``."""
    detectors = default_detectors() if detectors is None else list(detectors)
    names = [d.name for d in detectors]
    if len(set(names)) != len(names):
        raise ValueError(f"detector names must be unique, got {names}")
    return {d.name: detect(d, scene.t, scene.positions, scene.robot_pose, getattr(scene, "posture", None),
                           getattr(scene, "present", None), getattr(scene, "clutter", None),
                           np.random.default_rng([seed, i]))
            for i, d in enumerate(detectors)}


def merge_streams(*streams: Iterable[Detections] | dict) -> list[Detections]:
    """All detectors' messages in one time-ordered stream (ties broken by detector name).

    Pass lists of messages, or the dict of :func:`detect_scene`. Each item unpacks as
    ``(t, detector_name, positions)``.
    """
    msgs: list[Detections] = []
    for s in streams:
        if isinstance(s, dict):
            for v in s.values():
                msgs.extend(v)
        else:
            msgs.extend(s)
    return sorted(msgs, key=lambda m: (m.t, m.detector))
