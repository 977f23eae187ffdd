"""The seed's thermal + depth sensing rig, simulated end to end (§II), with its rate, lag and noise.

Pipeline of :meth:`ThermalDepthRig.observe`, vectorised over frames and joints:

1. capture times from the detector's rate (OpenPose on thermal images runs at 13-15 FPS, §II): intervals
   uniform in ``[1/15, 1/13]`` s, some frames dropped;
2. ground truth (world frame) interpolated linearly at the capture times;
3. thermal pixels of the joints (extrinsics ``world_from_thermal`` + ``OPTRIS_PI450``) plus the detector's
   pixel noise; a joint outside the image, behind the camera or randomly missed is missing;
4. depth pixels by the calibrated mapping ``H`` (Eq. 1);
5. a depth reading at that pixel from the body's surface (``depth.read_depth``: capsules, a wall, noise,
   holes, range);
6. Eq. 6 with the *thermal* pixel, the *thermal* intrinsics and the depth reading as ``Z``, exactly as the
   seed does (it ignores the small thermal-depth baseline), then to the world frame;
7. arrival times = capture + OpenPose lag (0.09-0.13 s, an assumption: the seed reports the lag as
   noticeable but gives no figure), made non-decreasing.

Missing joints are NaN with confidence 0. A detected joint has confidence 1 (OpenPose's part-affinity
scores are not modelled).

:meth:`ThermalDepthRig.calibrate` simulates the seed's calibration: a person moves in front of both sensors,
a detector with pixel noise runs on the thermal image and on the depth-registered RGB image, and the joint
pixels are the correspondences for the pseudo-inverse fit (Eqs. 2-5) and, for comparison, the DLT.

Default geometry: the world frame is the robot base (z up); the rig sits on the robot, the thermal camera
1.2 m above the base looking horizontally along +y (so world y is the depth axis, as in the seed's Table 2;
world x is image right, world z image up); the depth sensor is parallel to it, 5 cm to its right (+x).
The 80 x 54 degree thermal lens (``pinhole.OPTRIS_PI450``) sees heights 0.44-1.96 m at 1.5 m, the whole
upper body; about 5 % of UPPER8 joints are missing on the default motion (detector misses, depth holes,
self-occlusion, and depth pixels that the thermal-to-depth mapping puts beside a thin limb, which grows
when the person stands nearer than the calibration distance: the homography holds for one depth only).
Pass ``world_from_thermal`` to aim it elsewhere.

Hand-written: a simulation of this particular rig; the geometry lives in ``frames``, ``pinhole``,
``homography`` and ``depth``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from hriml.sensing.depth import DepthNoise, PlaneBackground, body_capsules, read_depth
from hriml.sensing.frames import RigidTransform
from hriml.sensing.homography import apply_homography, compare_fits, fit_dlt, fit_pseudo_inverse
from hriml.sensing.pinhole import ASTRA_S_DEPTH, OPTRIS_PI450, Intrinsics, back_project
from hriml.skeleton import check_poses, get_layout

__all__ = [
    "CalibrationReport",
    "DetectorModel",
    "Observation",
    "ThermalDepthRig",
    "default_thermal_from_depth",
    "default_world_from_thermal",
]

MAPPINGS = ("pseudo_inverse", "dlt")


def default_world_from_thermal() -> RigidTransform:
    """Thermal camera 1.2 m above the robot base, looking horizontally along world +y."""
    return RigidTransform.look_at((0.0, 0.0, 1.2), (0.0, 1.0, 1.2), src="thermal", dst="world")


def default_thermal_from_depth() -> RigidTransform:
    """Depth sensor parallel to the thermal camera, 5 cm to its right (thermal +x)."""
    return RigidTransform.translation((0.05, 0.0, 0.0), src="depth", dst="thermal")


@dataclass
class DetectorModel:
    """OpenPose on thermal images (§II: 13-15 FPS).

    ``fps_range``: the inter-frame interval is uniform in ``[1/fps_hi, 1/fps_lo]`` s. ``lag_s``:
    capture-to-arrival latency per frame, uniform in the range (assumed; the seed gives none).
    ``pixel_noise_px``: Gaussian sd per pixel coordinate. ``joint_miss_prob``: a joint is not detected;
    ``frame_drop_prob``: a whole frame is lost.
    """

    fps_range: tuple[float, float] = (13.0, 15.0)
    lag_s: tuple[float, float] = (0.09, 0.13)
    pixel_noise_px: float = 1.5
    joint_miss_prob: float = 0.03
    frame_drop_prob: float = 0.01

    def __post_init__(self) -> None:
        lo, hi = self.fps_range
        if not (0 < lo <= hi):
            raise ValueError(f"DetectorModel.fps_range: expected 0 < low <= high, got {self.fps_range}")
        lo, hi = self.lag_s
        if not (0 <= lo <= hi):
            raise ValueError(f"DetectorModel.lag_s: expected 0 <= low <= high, got {self.lag_s}")
        if not self.pixel_noise_px >= 0:
            raise ValueError(f"DetectorModel.pixel_noise_px: expected >= 0, got {self.pixel_noise_px}")
        for name in ("joint_miss_prob", "frame_drop_prob"):
            p = getattr(self, name)
            if not (0 <= p < 1):
                raise ValueError(f"DetectorModel.{name}: expected a probability in [0, 1), got {p}")

    def capture_times(self, t0: float, t1: float, rng: np.random.Generator) -> np.ndarray:
        """Capture times in ``[t0, t1]``: the first at ``t0``, then intervals uniform in ``[1/fps_hi, 1/fps_lo]``;
        each frame dropped with ``frame_drop_prob``."""
        lo, hi = 1.0 / self.fps_range[1], 1.0 / self.fps_range[0]
        n = int(np.ceil((t1 - t0) / lo)) + 2
        tc = t0 + np.concatenate([[0.0], np.cumsum(rng.uniform(lo, hi, n))])
        tc = tc[tc <= t1]
        keep = rng.random(tc.size) >= self.frame_drop_prob
        return tc[keep]


@dataclass
class CalibrationReport:
    """Result of :meth:`ThermalDepthRig.calibrate`: both thermal-px -> depth-px fits and their in-sample errors."""

    H_pseudo_inverse: np.ndarray
    H_dlt: np.ndarray
    table: pd.DataFrame
    n: int
    chosen: str = "pseudo_inverse"


@dataclass
class Observation:
    """What the rig delivers: joints at capture times, in the world frame, with arrival times.

    ``capture_t (F,)`` s; ``arrival_t (F,)`` s (capture + detector lag, non-decreasing); ``joints (F, J, 3)``
    float32 metres (NaN = missing); ``confidence (F, J)`` float32 (0 = missing, 1 = detected); ``truth
    (F, J, 3)`` float32: the joint centres at the capture times. ``joints`` are what the seed's method
    measures: a point on the body's surface seen along the thermal ray, so they sit a limb radius or so
    nearer the camera (world -y by default) than ``truth``; that offset is part of the error.
    """

    capture_t: np.ndarray
    arrival_t: np.ndarray
    joints: np.ndarray
    confidence: np.ndarray
    truth: np.ndarray
    layout: str
    frame: str = "world"

    def __len__(self) -> int:
        return len(self.capture_t)

    @property
    def valid(self) -> np.ndarray:
        """``(F, J)`` mask of detected joints."""
        return self.confidence > 0

    def axis_errors(self) -> pd.DataFrame:
        """Error ``joints - truth`` over detected joints, per world axis and overall (metres).

        Index ``axis`` = ``x, y, z, overall``; columns ``rms_m``, ``bias_m`` (mean), ``sd_m`` (population sd,
        so ``rms^2 = bias^2 + sd^2``), ``n_valid``, ``missing_share`` (share of joint observations missing,
        the same in every row). Overall: ``rms`` of the Euclidean error (Eq. 12), ``bias`` the norm of the
        mean error vector, ``sd`` the square root of the summed per-axis variances.
        """
        v = self.valid
        e = (self.joints[v].astype(np.float64) - self.truth[v].astype(np.float64)).reshape(-1, 3)
        n = len(e)
        miss = float(1.0 - v.mean()) if v.size else float("nan")
        rows = []
        with np.errstate(invalid="ignore"):
            mean = e.mean(axis=0) if n else np.full(3, np.nan)
            var = e.var(axis=0) if n else np.full(3, np.nan)
            for k, ax in enumerate("xyz"):
                rms = float(np.sqrt(np.mean(e[:, k] ** 2))) if n else float("nan")
                rows.append({"axis": ax, "rms_m": rms, "bias_m": float(mean[k]), "sd_m": float(np.sqrt(var[k]))})
            rms = float(np.sqrt(np.mean(np.sum(e**2, axis=1)))) if n else float("nan")
            rows.append({"axis": "overall", "rms_m": rms, "bias_m": float(np.linalg.norm(mean)),
                         "sd_m": float(np.sqrt(var.sum()))})  # fmt: skip
        df = pd.DataFrame(rows).set_index("axis")
        df["n_valid"] = n
        df["missing_share"] = miss
        return df


class ThermalDepthRig:
    """The seed's sensing system: OpenPose on a thermal camera + depth from a depth sensor (§II).

    Parameters: ``layout`` of the delivered joints; ``thermal`` / ``depth`` intrinsics;
    ``world_from_thermal`` (``thermal -> world``; default :func:`default_world_from_thermal`);
    ``thermal_from_depth`` (``depth -> thermal``; default :func:`default_thermal_from_depth`);
    ``detector`` (:class:`DetectorModel`), ``depth_noise`` (:class:`DepthNoise`), ``background``
    (:class:`PlaneBackground`, default a wall behind the person); ``mapping``: which fit becomes ``self.H``
    (``"pseudo_inverse"``, the seed's, or ``"dlt"``); ``seed``; ``radii``: capsule radii overrides
    (see ``depth.DEFAULT_RADII``); ``calibration_motion``: the calibration person's motion when
    :meth:`calibrate` is given none, a function ``(duration_s, fps=, layout=, seed=) -> (t, poses_world)`` such
    as :func:`hriml.data.worker.person_in_front` (the sensing room knows no motion generator of its own).

    After :meth:`calibrate`: ``H`` (thermal px -> depth px, Eq. 1) and ``calibration_`` (the report).
    """

    def __init__(
        self,
        layout: str = "UPPER8",
        thermal: Intrinsics = OPTRIS_PI450,
        depth: Intrinsics = ASTRA_S_DEPTH,
        world_from_thermal: RigidTransform | None = None,
        thermal_from_depth: RigidTransform | None = None,
        detector: DetectorModel | None = None,
        depth_noise: DepthNoise | None = None,
        background: PlaneBackground | None = None,
        mapping: str = "pseudo_inverse",
        seed: int = 0,
        radii: dict[str, float] | None = None,
        calibration_motion: Callable | None = None,
    ):
        self.layout = get_layout(layout).name
        self.calibration_motion = calibration_motion
        self.thermal, self.depth = thermal, depth
        self.world_from_thermal = default_world_from_thermal() if world_from_thermal is None else world_from_thermal
        self.thermal_from_depth = default_thermal_from_depth() if thermal_from_depth is None else thermal_from_depth
        for tf, src, dst, what in (
            (self.world_from_thermal, "thermal", "world", "world_from_thermal"),
            (self.thermal_from_depth, "depth", "thermal", "thermal_from_depth"),
        ):
            if not isinstance(tf, RigidTransform) or (tf.src, tf.dst) != (src, dst):
                got = f"{tf.src!r} -> {tf.dst!r}" if isinstance(tf, RigidTransform) else type(tf).__name__
                raise ValueError(f"ThermalDepthRig.{what}: expected a RigidTransform {src!r} -> {dst!r}, got {got}")
        self.detector = DetectorModel() if detector is None else detector
        self.depth_noise = DepthNoise() if depth_noise is None else depth_noise
        self.background = PlaneBackground() if background is None else background
        if mapping not in MAPPINGS:
            raise ValueError(f"ThermalDepthRig.mapping: expected one of {MAPPINGS}, got {mapping!r}")
        self.mapping = mapping
        self.seed = seed
        self.radii = radii
        self.H: np.ndarray | None = None
        self.calibration_: CalibrationReport | None = None
        self._rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))

    @property
    def world_from_depth(self) -> RigidTransform:
        """``depth -> world`` = ``world_from_thermal ∘ thermal_from_depth``."""
        return self.world_from_thermal @ self.thermal_from_depth

    def _rng_for(self, seed, stream: int) -> np.random.Generator:
        if seed is None:
            return self._rng if stream == 2 else np.random.default_rng(np.random.SeedSequence([self.seed, stream]))
        return np.random.default_rng(seed)

    def _detect(self, points_world: np.ndarray, intr: Intrinsics, cam_from_world: RigidTransform,
                rng: np.random.Generator) -> np.ndarray:  # fmt: skip
        """Detector pixels ``(F, J, 2)`` of world points in one camera: projection + noise; NaN = missed."""
        uv, z = intr.project(cam_from_world.apply(points_world))
        noisy = uv + rng.standard_normal(uv.shape) * self.detector.pixel_noise_px
        ok = intr.in_image(uv) & intr.in_image(noisy) & (z > 0)
        ok &= rng.random(ok.shape) >= self.detector.joint_miss_prob
        return np.where(ok[..., None], noisy, np.nan)

    # ------------------------------------------------------------------ calibration (Eqs. 2-5)
    def calibrate(self, poses_world=None, n_frames: int = 600, seed=None) -> CalibrationReport:
        """Fit the thermal -> depth pixel mapping from simulated joint correspondences; set ``self.H``.

        ``poses_world (F, J, 3)`` (world frame, the rig's layout): the calibration person, one detector frame
        per pose; default ``n_frames`` frames of the rig's ``calibration_motion`` (e.g. one subject 1.2-1.8 m away,
        at the detector's nominal 15 FPS). The detector (pixel noise, misses) runs on the thermal image and on the
        depth-registered image; joints seen in both are the correspondences. Both fits are made; the one
        named by ``self.mapping`` becomes ``self.H``.
        """
        rng = self._rng_for(seed, 1)
        if poses_world is None:
            if not n_frames >= 4:
                raise ValueError(f"calibrate: n_frames expected >= 4, got {n_frames}")
            if self.calibration_motion is None:
                raise ValueError("calibrate: no poses_world and no calibration_motion; pass the calibration person's "
                                 "poses or build the rig with calibration_motion=hriml.data.worker.person_in_front")
            motion_seed = np.random.SeedSequence([self.seed if seed is None else int(seed), 3])
            _, poses_world = self.calibration_motion(n_frames / 15.0, fps=15.0, layout=self.layout, seed=motion_seed)
        P = check_poses(poses_world, self.layout, "calibrate: poses_world").astype(np.float64)
        uv_th = self._detect(P, self.thermal, self.world_from_thermal.inverse(), rng)
        uv_d = self._detect(P, self.depth, self.world_from_depth.inverse(), rng)
        ok = np.isfinite(uv_th).all(-1) & np.isfinite(uv_d).all(-1)
        src, dst = uv_th[ok], uv_d[ok]
        H_pi, H_dlt = fit_pseudo_inverse(src, dst), fit_dlt(src, dst)
        report = CalibrationReport(H_pi, H_dlt, compare_fits(src, dst), len(src), self.mapping)
        self.H = H_pi if self.mapping == "pseudo_inverse" else H_dlt
        self.calibration_ = report
        return report

    # ------------------------------------------------------------------ observation
    def observe(self, t, poses_world, seed=None) -> Observation:
        """Simulate the rig watching ground-truth motion ``poses_world (T, J, 3)`` (world frame, the rig's layout,
        finite) sampled at times ``t (T,)`` (s, strictly increasing; a high rate such as 120 Hz)."""
        t = np.asarray(t, dtype=np.float64)
        if t.ndim != 1 or t.size < 2 or not np.isfinite(t).all() or not (np.diff(t) > 0).all():
            raise ValueError(f"observe: t expected a finite, strictly increasing (T >= 2,) array, got shape {t.shape}")
        P = check_poses(poses_world, self.layout, "observe: poses_world", allow_nan=False).astype(np.float64)
        if len(P) != len(t):
            raise ValueError(f"observe: poses_world has {len(P)} frames but t has {len(t)}; expected one pose per time")
        if self.H is None:
            self.calibrate()
        rng = self._rng_for(seed, 2)
        # 1. capture times; 2. truth at capture times (linear interpolation)
        tc = self.detector.capture_times(float(t[0]), float(t[-1]), rng)
        k = np.clip(np.searchsorted(t, tc, side="right") - 1, 0, len(t) - 2)
        w = ((tc - t[k]) / (t[k + 1] - t[k]))[:, None, None]
        truth = P[k] + w * (P[k + 1] - P[k])
        # 3. thermal pixels + detector noise (NaN = missing)
        uv_th = self._detect(truth, self.thermal, self.world_from_thermal.inverse(), rng)
        # 4. depth pixels by the calibrated mapping (Eq. 1); 5. depth reading off the body's surface
        uv_d = apply_homography(self.H, uv_th)
        caps = body_capsules(truth, self.layout, self.radii)
        Z = read_depth(uv_d, self.depth, self.world_from_depth, caps, self.background, self.depth_noise, rng)
        # 6. Eq. 6 with the thermal pixel, thermal intrinsics and the depth reading, then to the world frame
        p_th = back_project(uv_th[..., 0], uv_th[..., 1], Z, self.thermal, missing="nan")
        joints = self.world_from_thermal.apply(p_th)
        valid = np.isfinite(joints).all(axis=-1)
        joints[~valid] = np.nan
        # 7. arrival = capture + lag, non-decreasing (results come out of one detector in order)
        lo, hi = self.detector.lag_s
        arrival = np.maximum.accumulate(tc + rng.uniform(lo, hi, tc.size)) if tc.size else tc.copy()
        return Observation(
            capture_t=tc,
            arrival_t=arrival,
            joints=joints.astype(np.float32),
            confidence=valid.astype(np.float32),
            truth=truth.astype(np.float32),
            layout=self.layout,
        )

    def __repr__(self) -> str:
        return (
            f"ThermalDepthRig(layout={self.layout!r}, mapping={self.mapping!r}, seed={self.seed}, "
            f"calibrated={self.H is not None})"
        )
