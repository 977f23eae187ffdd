"""Rig-observed training inputs (hriml.data.observed) and their path through WindowDataset / ForecastDataModule.

Expectations, independent of the code under test:
- noise-free rig (no pixel or depth noise, no holes, misses or drops, coincident camera centres): the rig
  reads the body's surface on the thermal ray, so each joint moves towards the camera by the radius of the
  largest capsule ending at it (test_sensing_rig.py's closed form). The camera's position in the sequence's own
  frame follows from the placement's definition alone: ``distance_m`` in front of the mean neck, along the
  mean facing direction, 1.2 m high. Tolerance 3 mm (depth pixel rounding, oblique entry into a limb).
  Bounds for the shift along the facing direction, for any joint the thermal camera sees: at least the
  smallest radius (forearm, 35 mm) times the cosine of the largest off-axis angle of its 80 x 54 degree view
  (atan(hypot(tan 40, tan 27)) = 44.5 deg, cos = 0.713) less the 3 mm tolerance, i.e. >= 22 mm; at most the
  largest radius (head, 0.10 m) + 3 mm; and a displacement no longer than 0.15 m;
- default noise: the depth sensor's axial noise (sd 4 mm + 4 mm/m^2 z^2, ~12 mm at 1.4 m) exceeds the
  lateral error of 1.5 px of detector noise (1.5 px x 1.4 m / 228 px focal length, ~9 mm), so the error along
  the direction the person faced the rig exceeds the sideways one, joint by joint.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

import hriml.conf
from hriml.data.datamodule import ForecastDataModule, load_sources
from hriml.data.observed import DEFAULT_RIG, observe_sequence, observe_splits
from hriml.data.sequence import MotionSequence
from hriml.data.windows import WindowDataset
from hriml.data.worker import person_in_front
from hriml.sensing import DepthNoise, DetectorModel, RigidTransform, ThermalDepthRig
from hriml.skeleton import UPPER8

CONF = Path(hriml.conf.__file__).resolve().parent
EXACT_DETECTOR = DetectorModel(fps_range=(15.0, 15.0), lag_s=(0.0, 0.0), pixel_noise_px=0.0,
                               joint_miss_prob=0.0, frame_drop_prob=0.0)  # fmt: skip
EXACT_DEPTH = DepthNoise(sigma0_m=0.0, k_per_m=0.0, hole_prob=0.0)
# radius of the largest capsule ending at each joint (hriml.sensing.depth.DEFAULT_RADII; see test_sensing_rig)
RADIUS = {"neck": 0.06, "head": 0.10, "r_shoulder": 0.06, "r_elbow": 0.045, "r_wrist": 0.035,
          "l_shoulder": 0.06, "l_elbow": 0.045, "l_wrist": 0.035}  # fmt: skip
YAW, ORIGIN = 2.3, np.array([2.0, -1.0, 0.0])  # where the figure stands in its own world frame
SMALL = dict(n_subjects=3, sequences_per_subject=1, duration_s=8.0, val_subjects=["S02"], test_subjects=["S03"])
Rig = partial(ThermalDepthRig, calibration_motion=person_in_front)  # the calibration person of the seed's rig


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _figure(T=150, fps=15.0, wrist_z=0.92) -> tuple[MotionSequence, np.ndarray]:
    """A frontal UPPER8 figure (arms lowered sideways, no self-occlusion) swaying 0.1 m back and forth
    (21 mm per frame at most) and 0.05 m sideways, facing world direction ``_rz(YAW) @ -y`` at ``ORIGIN``:
    ``(sequence, unit facing direction)``."""
    base = {
        "neck": (0.0, 0.0, 1.40), "head": (0.0, 0.0, 1.52),
        "r_shoulder": (-0.19, 0.0, 1.36), "r_elbow": (-0.30, 0.0, 1.08), "r_wrist": (-0.38, 0.0, wrist_z),
        "l_shoulder": (0.19, 0.0, 1.36), "l_elbow": (0.30, 0.0, 1.08), "l_wrist": (0.38, 0.0, wrist_z),
    }  # fmt: skip
    t = np.arange(T) / fps
    P = np.array([base[j] for j in UPPER8.joints])[None].repeat(T, 0)  # faces -y, its right is -x
    P[:, :, 0] += 0.05 * np.sin(2 * np.pi * 0.4 * t)[:, None]
    P[:, :, 1] += 0.1 * np.sin(2 * np.pi * 0.5 * t)[:, None]
    R = _rz(YAW)
    world = P @ R.T + ORIGIN
    return MotionSequence(world.astype(np.float32), fps, "UPPER8", subject="FIG", source="figure"), R @ [0, -1.0, 0]


@pytest.fixture(scope="module")
def exact_rig():
    rig = Rig(thermal_from_depth=RigidTransform.identity("depth", "thermal"), detector=EXACT_DETECTOR,
                          depth_noise=EXACT_DEPTH, seed=1)  # fmt: skip
    rig.calibrate()
    return rig


@pytest.fixture(scope="module")
def default_rig():
    rig = Rig(seed=2)
    rig.calibrate()
    return rig


def test_noise_free_rig_gives_the_surface_points_in_the_sequence_frame(exact_rig):
    seq, fwd = _figure()
    obs = observe_sequence(seq, exact_rig, seed=5, distance_m=(1.4, 1.4))
    assert obs.shape == seq.poses.shape and obs.dtype == np.float32 and np.isfinite(obs).all()
    P = seq.poses.astype(np.float64)
    neck = P[:, UPPER8.index("neck")].mean(axis=0)
    cam = np.array([neck[0], neck[1], 0.0]) + 1.4 * fwd
    cam[2] = 1.2  # the rig 1.4 m in front of the mean neck, facing the person, 1.2 m high
    ray = P - cam
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    radius = np.array([RADIUS[j] for j in UPPER8.joints])
    expected = P - radius[None, :, None] * ray  # each joint moved towards the camera by its limb's radius
    err = np.linalg.norm(obs - expected, axis=-1)
    assert err.max() < 3e-3, f"max deviation from the surface point {err.max() * 1e3:.2f} mm"
    # frame alignment: against the neighbouring frame the deviation is many times larger (the body moves)
    shifted = np.linalg.norm(obs[1:] - expected[:-1], axis=-1)
    assert np.median(shifted) > 5 * np.median(err) and shifted.max() > 0.01
    # towards the rig, i.e. along the direction the person faces, within the bounds of the docstring
    d = (obs - P).astype(np.float64)
    along = d @ fwd
    assert along.min() >= 0.022 and along.max() <= 0.103
    assert np.linalg.norm(d, axis=-1).max() <= 0.15


def test_default_noise_is_larger_along_the_facing_direction(default_rig):
    seq, fwd = _figure(T=450)
    side = np.cross([0.0, 0.0, 1.0], fwd)
    obs = observe_sequence(seq, default_rig, seed=7)
    e = (obs - seq.poses).astype(np.float64)
    ok = np.isfinite(e).all(axis=-1)
    assert ok.all()  # gaps are interpolated; every joint of this figure is in view
    sd_fwd, sd_side = (e @ fwd).std(axis=0), (e @ side).std(axis=0)
    for j, name in enumerate(UPPER8.joints):
        assert sd_fwd[j] > sd_side[j], f"{name}: sd {sd_fwd[j] * 1e3:.1f} mm along vs {sd_side[j] * 1e3:.1f} mm aside"
    # the surface bias: towards the rig on average, by no more than the largest radius plus noise
    bias = (e @ fwd).mean(axis=0)
    assert (bias > 0.02).all() and (bias < 0.15).all()


def test_a_joint_the_rig_never_sees_is_named(exact_rig):
    seq, _ = _figure(T=60, wrist_z=0.3)  # hands far below the thermal view
    with pytest.raises(ValueError, match=r"'FIG'.*joint 'r_wrist' is never observed"):
        observe_sequence(seq, exact_rig, seed=0)
    wrong = MotionSequence(np.zeros((20, 17, 3), np.float32), 15.0, "INHARD17")
    with pytest.raises(ValueError, match="layout INHARD17 but the rig delivers UPPER8"):
        observe_sequence(wrong, exact_rig, seed=0)


def test_missing_clean_joints_stay_missing(default_rig):
    seq, _ = _figure(T=90)
    P = seq.poses.copy()
    P[20:25, UPPER8.index("r_wrist")] = np.nan
    obs = observe_sequence(MotionSequence(P, 15.0, "UPPER8", subject="GAP"), default_rig, seed=1)
    assert np.isnan(obs[20:25, UPPER8.index("r_wrist")]).all()
    assert np.isfinite(np.delete(obs, np.s_[20:25], axis=0)).all() and np.isfinite(obs[20:25, :4]).all()
    P[:, UPPER8.index("l_elbow")] = np.nan
    with pytest.raises(ValueError, match="'GAP'.*joint 'l_elbow' is missing in every frame"):
        observe_sequence(MotionSequence(P, 15.0, "UPPER8", subject="GAP"), default_rig, seed=1)


def test_windows_pair_observed_past_with_clean_future():
    rng = np.random.default_rng(0)
    clean = rng.normal(size=(60, 8, 3)).astype(np.float32)
    observed = clean + 100.0  # a marker: any item read from the wrong array shows at once
    observed[10, 3] = np.nan  # missing in the observed input only
    seq = MotionSequence(clean, 15.0, "UPPER8", meta={"observed": observed})
    ds = WindowDataset([seq], 30, 15)
    assert ds.observed
    assert ds.n_skipped == 11 and len(ds) == 60 - 45 + 1 - 11  # windows starting at 0..10 hold frame 10
    for i in range(len(ds)):
        start = 11 + i
        past, future = ds[i]
        np.testing.assert_array_equal(past.numpy(), observed[start : start + 30])
        np.testing.assert_array_equal(future.numpy(), clean[start + 30 : start + 45])
    bad = MotionSequence(clean, 15.0, "UPPER8", meta={"observed": observed[:-1]})
    with pytest.raises(ValueError, match=r"meta\['observed'\].*\(59, 8, 3\).*\(60, 8, 3\)"):
        WindowDataset([bad], 30, 15)


@pytest.fixture(scope="module")
def small_splits():
    return load_sources(dict(source="synthetic", fps=15.0, layout="UPPER8", synthetic=SMALL))


def test_observe_splits_copies_and_is_a_function_of_the_seed(small_splits):
    a = observe_splits(small_splits, DEFAULT_RIG, ["train", "val", "test"], seed=3, distance_m=(1.2, 1.6))
    assert all("observed" not in s.meta for v in small_splits.values() for s in v)  # inputs untouched
    for k, v in a.items():
        for s, s0 in zip(v, small_splits[k]):
            assert s.meta["observed"].shape == s0.poses.shape
            np.testing.assert_array_equal(s.poses, s0.poses)  # the clean targets stay
    only_test = observe_splits(small_splits, DEFAULT_RIG, ["test"], seed=3, distance_m=(1.2, 1.6))
    assert all("observed" not in s.meta for k in ("train", "val") for s in only_test[k])
    # the same seed gives the same data, whichever other splits are observed; another seed other data
    np.testing.assert_array_equal(only_test["test"][0].meta["observed"], a["test"][0].meta["observed"])
    other = observe_splits(small_splits, DEFAULT_RIG, ["test"], seed=4, distance_m=(1.2, 1.6))
    assert not np.allclose(other["test"][0].meta["observed"], a["test"][0].meta["observed"], equal_nan=True)


def test_datamodule_builds_observed_datasets():
    dm = ForecastDataModule(layout="UPPER8", synthetic=SMALL, observed={"splits": ["train", "val", "test"], "seed": 1})
    dm.setup()
    for split in ("train", "val", "test"):
        ds = dm.dataset(split)
        assert ds.observed and len(ds) > 0
        past, future = ds[len(ds) // 2]
        assert past.shape == (30, 8, 3) and future.shape == (15, 8, 3)
        assert np.isfinite(past.numpy()).all() and np.isfinite(future.numpy()).all()
    seq = dm.splits["train"][0]
    ds = dm.dataset("train")
    start = int(ds._index[0, 1])
    past, future = ds[0]
    np.testing.assert_array_equal(past.numpy(), seq.meta["observed"][start : start + 30])
    np.testing.assert_array_equal(future.numpy(), seq.poses[start + 30 : start + 45])
    gap = np.linalg.norm(past.numpy() - seq.poses[start : start + 30], axis=-1)
    assert 0.01 < np.nanmean(gap) < 0.2  # the rig's error: centimetres, not zero, not metres


@pytest.mark.parametrize("observed,named", [
    ({"split": ["train"]}, "split"),
    ({"rig": {"mappping": "dlt"}}, "mappping"),
    ({"rig": {"detector": {"fps": 15}}}, "fps"),
    ({"rig": {"depth_noise": {"sigma_m": 0.01}}}, "sigma_m"),
    ({"splits": ["training"]}, "training"),
])  # fmt: skip
def test_bad_option_keys_are_named(observed, named):
    with pytest.raises(ValueError, match=named):
        ForecastDataModule(layout="UPPER8", synthetic=SMALL, observed=observed)


def test_default_rig_and_preset_match_the_hand_following_scenario():
    scenario = OmegaConf.to_container(OmegaConf.load(CONF / "scenario" / "hand_following.yaml"))["rig"]
    assert DEFAULT_RIG == scenario
    preset = OmegaConf.to_container(OmegaConf.load(CONF / "experiment" / "replay_rig.yaml"))
    assert preset["data"]["layout"] == "UPPER8" and preset["data"]["observed"]["rig"] == scenario
    for name in ("synthetic", "bvh", "csv", "inhard"):
        assert OmegaConf.load(CONF / "data" / f"{name}.yaml").observed is None
