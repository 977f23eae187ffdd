"""The simulated thermal + depth rig (hriml.sensing.rig): calibration, the observation pipeline, timing, noise.

Expectations: with every noise source off and an exactly affine thermal->depth map, the rig must return the
body's surface point on the thermal ray through the joint, i.e. the joint moved towards the camera by the
radius of the largest capsule ending at it (a closed form for a sphere; tolerance 3 mm, which covers the
depth pixel rounding and oblique entry into a limb's cylinder); the rest are properties of the stated
models (rates, lags, NaN conventions, the noisier depth axis of the seed's §V).
"""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest

from hriml.data.worker import person_in_front
from hriml.sensing import (
    DepthNoise,
    DetectorModel,
    RigidTransform,
    ThermalDepthRig,
)
from hriml.skeleton import UPPER8

EXACT_DETECTOR = DetectorModel(fps_range=(15.0, 15.0), lag_s=(0.0, 0.0), pixel_noise_px=0.0,
                               joint_miss_prob=0.0, frame_drop_prob=0.0)  # fmt: skip
EXACT_DEPTH = DepthNoise(sigma0_m=0.0, k_per_m=0.0, hole_prob=0.0)
Rig = partial(ThermalDepthRig, calibration_motion=person_in_front)  # the calibration person of the seed's rig


@pytest.fixture(scope="module")
def default_motion():
    return person_in_front(20.0, distance_m=1.5, seed=11)


@pytest.fixture(scope="module")
def default_obs(default_motion):
    rig = Rig(seed=3)
    return rig, rig.observe(*default_motion)


def _figure(T=360, fps=120.0):
    """A hand-built UPPER8 figure facing the rig (arms lowered sideways, in a frontal plane), swaying
    slowly in x and y: ``(t, poses, radius per joint of the largest capsule ending at it)``."""
    base = {
        "neck": (0.0, 0.0, 1.40), "head": (0.0, 0.0, 1.52),
        "r_shoulder": (-0.19, 0.0, 1.36), "r_elbow": (-0.30, 0.0, 1.08), "r_wrist": (-0.38, 0.0, 0.92),
        "l_shoulder": (0.19, 0.0, 1.36), "l_elbow": (0.30, 0.0, 1.08), "l_wrist": (0.38, 0.0, 0.92),
    }  # fmt: skip
    # head sphere 0.10; neck: shoulder girdle 0.06 > neck 0.055; shoulder: girdle 0.06 > upper arm 0.045;
    # elbow: upper arm 0.045 > forearm 0.035; wrist: forearm 0.035
    radius = {"neck": 0.06, "head": 0.10, "r_shoulder": 0.06, "r_elbow": 0.045, "r_wrist": 0.035,
              "l_shoulder": 0.06, "l_elbow": 0.045, "l_wrist": 0.035}  # fmt: skip
    t = np.arange(T) / fps
    P = np.array([base[j] for j in UPPER8.joints])[None].repeat(T, 0)
    P[:, :, 0] += 0.05 * np.sin(2 * np.pi * 0.4 * t)[:, None]
    P[:, :, 1] += 1.5 + 0.1 * np.sin(2 * np.pi * 0.3 * t)[:, None]
    return t, P.astype(np.float32), np.array([radius[j] for j in UPPER8.joints])


def test_noise_free_rig_recovers_the_surface_points():
    rig = Rig(
        thermal_from_depth=RigidTransform.identity("depth", "thermal"),  # coincident centres: H exactly affine
        detector=EXACT_DETECTOR,
        depth_noise=EXACT_DEPTH,
        seed=1,
    )
    rep = rig.calibrate()
    assert (rep.table["rms_px"] < 1e-6).all()  # the thermal->depth map is exactly affine here
    np.testing.assert_allclose(rig.H[2], [0.0, 0.0, 1.0], atol=1e-12)
    t, P, radius = _figure()
    obs = rig.observe(t, P)
    assert obs.valid.all(), "every joint is in view, with no noise nothing may be missing"
    cam = rig.world_from_thermal.t
    ray = obs.truth.astype(np.float64) - cam
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    expected = obs.truth - radius[None, :, None] * ray  # the joint moved towards the camera by the radius
    err = np.linalg.norm(obs.joints - expected, axis=-1)
    assert err.max() < 3e-3, f"max deviation from the surface point {err.max() * 1e3:.2f} mm"
    # the offset is along the depth axis (world y), towards the camera
    d = (obs.joints - obs.truth).astype(np.float64)
    assert (d[..., 1] < -0.03).all()
    assert np.abs(d[..., [0, 2]]).max() < 0.5 * np.abs(d[..., 1]).min() + 0.03
    # capture times: exactly 1/15 s apart with no jitter, lag zero
    np.testing.assert_allclose(np.diff(obs.capture_t), 1 / 15, atol=1e-12)
    np.testing.assert_allclose(obs.arrival_t, obs.capture_t)


def test_default_noise_is_largest_along_the_depth_axis(default_obs):
    _, obs = default_obs
    tab = obs.axis_errors()
    assert list(tab.index) == ["x", "y", "z", "overall"]
    sd = tab["sd_m"]
    assert sd["y"] > sd["x"] and sd["y"] > sd["z"]
    # rms^2 = bias^2 + sd^2, per axis and overall
    np.testing.assert_allclose(tab["rms_m"] ** 2, tab["bias_m"] ** 2 + tab["sd_m"] ** 2, rtol=1e-9)
    assert tab["missing_share"].iloc[0] == pytest.approx(1 - obs.valid.mean())
    # the depth reading is the body's surface: world y is biased towards the camera
    assert tab.loc["y", "bias_m"] < -0.02


def test_capture_intervals_and_lag(default_obs):
    rig, obs = default_obs
    lo, hi = 1 / 15, 1 / 13
    dt = np.diff(obs.capture_t)
    single = (dt >= lo - 1e-12) & (dt <= hi + 1e-12)
    assert single.mean() > 0.95
    assert (dt[~single] >= 2 * lo - 1e-12).all()  # the others span dropped frames
    assert obs.capture_t[0] >= 0.0 and obs.capture_t[-1] <= 20.0
    lag = obs.arrival_t - obs.capture_t
    assert lag.min() >= 0.09 - 1e-12 and lag.max() <= 0.13 + 1e-12
    assert (np.diff(obs.arrival_t) >= 0).all()
    # no drops: every interval within [1/15, 1/13]
    rig2 = Rig(detector=DetectorModel(frame_drop_prob=0.0), seed=4)
    rig2.H = rig.H
    dt2 = np.diff(rig2.observe(*_figure()[:2]).capture_t)
    assert dt2.min() >= lo - 1e-12 and dt2.max() <= hi + 1e-12


def test_missing_joints_are_nan_with_zero_confidence(default_motion):
    rig = Rig(depth_noise=DepthNoise(hole_prob=0.3), seed=5)
    obs = rig.observe(*default_motion)
    assert obs.joints.dtype == np.float32 and obs.confidence.dtype == np.float32
    assert obs.joints.shape == obs.truth.shape == (len(obs), 8, 3)
    missing = obs.confidence == 0
    assert 0.3 < missing.mean() < 0.6
    assert np.isnan(obs.joints[missing]).all()
    assert np.isfinite(obs.joints[~missing]).all()
    assert set(np.unique(obs.confidence)) <= {0.0, 1.0}
    # never a silent zero: a detected joint is in front of the camera, at range > min range
    p_cam = rig.world_from_thermal.inverse().apply(obs.joints[~missing])
    assert (p_cam[:, 2] >= 0.3).all()
    assert np.isfinite(obs.truth).all()


def test_bad_input_is_a_clear_value_error():
    rig = Rig()
    t, P, _ = _figure(T=50)
    with pytest.raises(ValueError, match=r"poses_world.*\(T, 8, 3\)"):
        rig.observe(t, np.zeros((50, 17, 3)))
    bad = P.copy()
    bad[10, 3, 1] = np.nan
    with pytest.raises(ValueError, match=r"poses_world.*NaN.*frame 10.*r_elbow"):
        rig.observe(t, bad)
    with pytest.raises(ValueError, match="t has 49"):
        rig.observe(t[:-1], P)
    with pytest.raises(ValueError, match="strictly increasing"):
        rig.observe(t[::-1], P)
    with pytest.raises(ValueError, match="mapping"):
        Rig(mapping="ransac")
    with pytest.raises(ValueError, match="world_from_thermal"):
        Rig(world_from_thermal=RigidTransform.identity("camera", "world"))
    with pytest.raises(ValueError, match="fps_range"):
        DetectorModel(fps_range=(15.0, 13.0))


def test_observe_calibrates_on_first_use_and_is_seeded():
    t, P, _ = _figure(T=240)
    a, b = Rig(seed=7), Rig(seed=7)
    assert a.H is None
    oa, ob = a.observe(t, P), b.observe(t, P)
    assert a.H is not None and a.calibration_ is not None
    np.testing.assert_array_equal(oa.joints, ob.joints)
    np.testing.assert_array_equal(oa.capture_t, ob.capture_t)
    oc = a.observe(t, P, seed=123)
    assert not np.array_equal(np.nan_to_num(oa.joints), np.nan_to_num(oc.joints))


def test_default_calibration_fits_both_mappings():
    rig = Rig(mapping="dlt", seed=2)
    rep = rig.calibrate()
    np.testing.assert_array_equal(rig.H, rep.H_dlt)
    assert rep.n == rep.table.loc["dlt", "n"] > 1000
    np.testing.assert_allclose(rep.H_pseudo_inverse[2], [0.0, 0.0, 1.0], atol=1e-12)
    # pixel noise on both images (1.5 px each) plus the 5 cm baseline's parallax: a few pixels, no more
    assert 1.5 < rep.table.loc["pseudo_inverse", "rms_px"] < 10.0
    # parallel cameras: the best map is nearly affine, so the projective DLT (which minimises an algebraic,
    # not the transfer, error) and the affine pseudo-inverse end up within a few percent of each other
    assert rep.table.loc["dlt", "rms_px"] == pytest.approx(rep.table.loc["pseudo_inverse", "rms_px"], rel=0.05)
    # close to the intrinsics' scale ratio (parallel cameras): fx_d / fx_th, fy_d / fy_th
    assert rep.H_pseudo_inverse[0, 0] == pytest.approx(rig.depth.fx / rig.thermal.fx, rel=0.05)
    assert rep.H_pseudo_inverse[1, 1] == pytest.approx(rig.depth.fy / rig.thermal.fy, rel=0.05)


def test_person_in_front_faces_the_rig():
    t, P = person_in_front(5.0, distance_m=1.6, lateral_m=0.2, seed=0)
    assert P.shape == (600, 8, 3) and P.dtype == np.float32
    np.testing.assert_allclose(np.diff(t), 1 / 120)
    neck = P[:, UPPER8.index("neck")]
    assert np.abs(np.median(neck[:, 1]) - 1.6) < 0.3 and np.abs(np.median(neck[:, 0]) - 0.2) < 0.3
    # facing -y: the left shoulder is at larger world x than the right (the person's left = world +x)
    assert (P[:, UPPER8.index("l_shoulder"), 0] > P[:, UPPER8.index("r_shoulder"), 0]).mean() > 0.95


def test_calibration_without_poses_or_a_calibration_motion_names_both():
    rig = ThermalDepthRig(seed=1)
    with pytest.raises(ValueError, match="no poses_world and no calibration_motion"):
        rig.calibrate()
    rep = rig.calibrate(person_in_front(40.0, fps=15.0, seed=2)[1])  # given poses: no motion needed
    assert rep.n > 0 and rig.H is not None and rig.H.shape == (3, 3)
