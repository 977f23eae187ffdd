"""Simulated leg and upper-body detectors (seed 003 §II-A), tested from properties."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

import hriml
from hriml.data.pedestrians import SITTING, STANDING, make_office_scene
from hriml.perception.people_tracker import load_tracker_config
from hriml.sensing.people_detectors import (
    Detections,
    LegDetector,
    UpperBodyDetector,
    default_detectors,
    detect,
    detect_scene,
    merge_streams,
    occluded,
)

T = np.arange(0.0, 20.0 + 1e-9, 0.02)  # 50 Hz ground truth, 20 s


def _static(points, posture=None, robot=(0.0, 0.0, 0.0)):
    pts = np.asarray(points, dtype=float)
    people = np.repeat(pts[:, None, :], len(T), axis=1)
    pose = np.tile(np.asarray(robot, dtype=float), (len(T), 1))
    post = None if posture is None else np.repeat(np.asarray(posture)[:, None], len(T), axis=1)
    return people, pose, post


def _clean(spec_fn, **kw):
    base = dict(p_detect=1.0, p_detect_sitting=1.0, fp_rate=0.0, p_clutter=0.0, p_drop=0.0)
    base.update(kw)
    return spec_fn(**base)


def test_names_match_tracker_config():
    cfg = OmegaConf.load(Path(hriml.__file__).parent / "conf" / "people_tracker" / "default.yaml")
    configured = set(cfg.bayes_people_tracker.detectors)
    names = [d.name for d in default_detectors()]
    assert len(names) == len(set(names)) == 2 and set(names) == configured  # every detector has its tracker entry
    tracker = load_tracker_config(OmegaConf.to_container(cfg, resolve=True))
    assert set(tracker.detectors) == configured


@pytest.mark.parametrize("spec_fn, rate", [(LegDetector, 12.5), (UpperBodyDetector, 25.0 * 0.9)])
def test_rates(spec_fn, rate):
    spec = spec_fn()
    people, pose, _ = _static([[2.0, 0.0]])
    msgs = detect(spec, T, people, pose, seed=1)
    ts = np.array([m.t for m in msgs])
    assert np.all(np.diff(ts) > 0)
    assert len(msgs) / (T[-1] - T[0]) == pytest.approx(rate, rel=0.06)
    assert np.median(np.diff(ts)) == pytest.approx(1 / spec.rate_hz, rel=0.1)


@pytest.mark.parametrize("spec_fn", [LegDetector, UpperBodyDetector])
def test_noise_std_matches_parameter(spec_fn):
    spec = _clean(spec_fn)
    people, pose, _ = _static([[2.0, 0.3]])
    msgs = detect(spec, T, people, pose, seed=2)
    xy = np.concatenate([m.positions for m in msgs])
    assert len(xy) == len(msgs)  # one person, always detected
    err = xy - [2.0, 0.3]
    n = err.size
    # sample std of n normal draws: relative standard error ~ 1 / sqrt(2 n)
    assert err.std() == pytest.approx(spec.noise_m, rel=4 / np.sqrt(2 * n))
    assert np.abs(err.mean(0)).max() < 4 * spec.noise_m / np.sqrt(len(xy))


@pytest.mark.parametrize("spec_fn", [LegDetector, UpperBodyDetector])
def test_fov_and_range_respected(spec_fn):
    spec = _clean(spec_fn, noise_m=0.0)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-10, 10, (300, 2))
    # a moving, turning robot
    pose = np.column_stack([0.05 * T, 0.02 * T, 0.3 * T])
    people = np.repeat(pts[:, None, :], len(T), axis=1)
    msgs = detect(spec, T, people, pose, seed=3)
    n = 0
    for m in msgs:
        x, y, yaw = [np.interp(m.t, T, pose[:, i]) for i in range(3)]
        rel = m.positions - [x, y]
        d = np.linalg.norm(rel, axis=-1)
        b = np.degrees(np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - yaw))))
        assert (d >= spec.min_range_m - 1e-9).all() and (d <= spec.max_range_m + 1e-9).all()
        assert (np.abs(b) <= spec.fov_deg / 2 + 1e-9).all()
        n += len(d)
    assert n > 0
    # and everything in view is seen unless occluded
    m = msgs[len(msgs) // 2]
    x, y, yaw = [np.interp(m.t, T, pose[:, i]) for i in range(3)]
    rel = pts - [x, y]
    d = np.linalg.norm(rel, axis=-1)
    b = np.degrees(np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - yaw))))
    inview = (d >= spec.min_range_m) & (d <= spec.max_range_m) & (np.abs(b) <= spec.fov_deg / 2)
    occ = occluded(np.array([x, y]), pts, spec.occlusion_radius_m)
    assert len(m.positions) == int((inview & ~occ).sum())


def test_false_positives_stay_in_view():
    spec = LegDetector(fp_rate=3.0, p_clutter=0.0)
    people, pose, _ = _static([[50.0, 50.0]])  # nobody in range
    msgs = detect(spec, T, people, pose, seed=4)
    xy = np.concatenate([m.positions for m in msgs])
    assert len(xy) / len(msgs) == pytest.approx(3.0, rel=0.15)
    d = np.linalg.norm(xy, axis=-1)
    b = np.degrees(np.arctan2(xy[:, 1], xy[:, 0]))
    assert (d <= spec.max_range_m + 5 * spec.noise_m).all()
    assert (np.abs(b) <= 135 + 5).all()
    assert all((m.source == -1).all() for m in msgs)


def test_occlusion_person_behind_another_not_seen_by_laser():
    spec = _clean(LegDetector)
    # person 1 exactly behind person 0 along the beam; person 2 off the beam
    people, pose, _ = _static([[2.0, 0.0], [4.0, 0.0], [3.0, 1.5]])
    msgs = detect(spec, T, people, pose, seed=5)
    seen = np.concatenate([m.source for m in msgs])
    assert (seen == 1).sum() == 0
    assert (seen == 0).sum() == len(msgs) and (seen == 2).sum() == len(msgs)
    # moving the occluder sideways by more than the radius makes the hidden one visible
    people2, _, _ = _static([[2.0, 0.45], [4.0, 0.0], [3.0, 1.5]])
    seen2 = np.concatenate([m.source for m in detect(spec, T, people2, pose, seed=5)])
    assert (seen2 == 1).sum() == len(msgs)


def test_occluded_geometry():
    s = np.zeros(2)
    tg = np.array([[1.0, 0.0], [3.0, 0.1], [3.0, 2.0], [0.5, 0.0]])
    occ = occluded(s, tg, 0.2)
    assert occ.tolist() == [True, True, False, False]  # (0.5, 0) hides (1, 0) and (3, 0.1); (3, 2) is clear


def test_upper_body_misses_sitting_people_leg_detector_does_not():
    people, pose, post = _static([[2.0, 0.3], [3.0, -0.5]], posture=[SITTING, STANDING])
    ub = detect(UpperBodyDetector(fp_rate=0.0), T, people, pose, posture=post, seed=6)
    src = np.concatenate([m.source for m in ub])
    assert (src == 0).sum() == 0 and (src == 1).sum() > 0.7 * len(ub)
    legs = detect(LegDetector(fp_rate=0.0, p_clutter=0.0), T, people, pose, posture=post, seed=6)
    src = np.concatenate([m.source for m in legs])
    assert (src == 0).sum() == pytest.approx(0.8 * len(legs), rel=0.15)


def test_posture_flags_honoured_in_office_scene():
    sc = make_office_scene(6, 60.0, seed=2)
    d = detect_scene(sc, seed=0)
    for m in d["upper_body_detector"]:
        i = np.clip(np.searchsorted(sc.t, m.t, side="right") - 1, 0, len(sc.t) - 1)
        for p in m.source[m.source >= 0]:
            assert sc.posture[p, i] != SITTING
    assert sum((m.source >= 0).sum() for m in d["leg_detector"]) > 0


def test_clutter_flickers_and_absent_people_unseen():
    clutter = np.array([[2.0, 1.0], [3.0, -1.0]])
    spec = LegDetector(fp_rate=0.0, p_clutter=0.3, noise_m=0.0)
    people, pose, _ = _static([[2.0, -0.5]])
    present = np.zeros((1, len(T)), dtype=bool)
    msgs = detect(spec, T, people, pose, present=present, clutter=clutter, seed=7)
    xy = np.concatenate([m.positions for m in msgs])
    assert np.isin(xy.round(6), clutter).all()
    share = len(xy) / len(msgs) / len(clutter)
    assert share == pytest.approx(0.3, abs=0.08)


def test_determinism_and_merge():
    sc = make_office_scene(3, 30.0, seed=1)
    a, b = detect_scene(sc, seed=9), detect_scene(sc, seed=9)
    c = detect_scene(sc, seed=10)
    for k in a:
        assert len(a[k]) == len(b[k])
        assert all(np.array_equal(x.positions, y.positions) and x.t == y.t for x, y in zip(a[k], b[k]))
    assert any(not np.array_equal(x.positions, y.positions) for x, y in zip(a["leg_detector"], c["leg_detector"]))
    stream = merge_streams(a)
    assert len(stream) == sum(len(v) for v in a.values())
    ts = [m.t for m in stream]
    assert ts == sorted(ts)
    t, name, pos = stream[0]
    assert isinstance(stream[0], Detections) and name in a and pos.shape[1] == 2
    assert [(m.t, m.detector) for m in merge_streams(a["leg_detector"], a["upper_body_detector"])] == [
        (m.t, m.detector) for m in stream]


@pytest.mark.parametrize(
    "kw, name",
    [({"rate_hz": 0}, "rate_hz"), ({"noise_m": -0.1}, "noise_m"), ({"p_detect": 1.5}, "p_detect"),
     ({"min_range_m": 9.0}, "min_range_m"), ({"fov_deg": 400}, "fov_deg")],
)
def test_bad_parameters(kw, name):
    with pytest.raises(ValueError, match=name):
        LegDetector(**kw)


def test_bad_inputs():
    people, pose, _ = _static([[2.0, 0.0]])
    with pytest.raises(ValueError, match="people"):
        detect(LegDetector(), T, people[0], pose)
    with pytest.raises(ValueError, match="robot_pose"):
        detect(LegDetector(), T, people, pose[:, :2])
    with pytest.raises(ValueError, match="t must"):
        detect(LegDetector(), T[::-1], people, pose)
