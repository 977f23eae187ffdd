"""Tests of the Bayesian multi-sensor people tracker (seed 003 §II-B, §II-E)."""

from __future__ import annotations

import math
import uuid
from pathlib import Path

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import ExtendedKalmanFilter as FpEKF
from filterpy.kalman import MerweScaledSigmaPoints
from filterpy.kalman import UnscentedKalmanFilter as FpUKF
from omegaconf import OmegaConf
from scipy.linalg import block_diag
from scipy.stats import chi2

from hriml.perception.people_tracker import (
    CartesianObservationModel,
    ConstantVelocityModel,
    DetectorConfig,
    ExtendedKalmanFilter,
    PeopleTracker,
    TrackerConfig,
    UnscentedKalmanFilter,
    gate_threshold,
    jpda_probabilities,
    kalman_update,
    load_tracker_config,
    nn_jpda,
    track_uuid,
)

CONF = Path(__file__).resolve().parents[1] / "src" / "hriml" / "conf" / "people_tracker" / "default.yaml"

# the seed's §II-E example, copied as written
SEED_YAML = """
bayes_people_tracker:
  filter_type: 'UKF'
  cv_noise_params:
    x: 1.4
    y: 1.4
  detectors:
    my_detector:
      topic: '/my_topic'
      cartesian_noise_params:
        x: 0.5
        y: 0.5
      matching_algorithm: 'NNJPDA'
"""


def make_config(alg="NN", filter_type="UKF", noises=(("leg_detector", 0.2),), **kw) -> TrackerConfig:
    dets = {name: DetectorConfig(name=name, noise_xy=(s, s), matching_algorithm=alg) for name, s in noises}
    return TrackerConfig(detectors=dets, filter_type=filter_type, **kw)


def feed_line(tr, det, p0, v, ts, sigma, rng):
    for t in ts:
        tr.add_detections(det, t, (np.asarray(p0) + np.asarray(v) * t + rng.normal(0, sigma, 2))[None])


# --------------------------------------------------------------------------------------- filter references
def _fx(x, dt):
    F = np.array([[1, dt, 0, 0], [0, 1, 0, 0], [0, 0, 1, dt], [0, 0, 0, 1.0]])
    return F @ x


def _hx(x):
    return x[[0, 2]]


def _Q(dt, q):
    return block_diag(Q_discrete_white_noise(2, dt, q[0] ** 2), Q_discrete_white_noise(2, dt, q[1] ** 2))


def _random_run(seed, K=3, steps=25):
    rng = np.random.default_rng(seed)
    x0 = rng.normal(0, 2, (K, 4))
    A = rng.normal(0, 0.5, (K, 4, 4))
    P0 = A @ A.transpose(0, 2, 1) + 0.1 * np.eye(4)
    dts = rng.uniform(0.01, 0.3, (steps, K))
    zs = rng.normal(0, 3, (steps, K, 2))
    return x0, P0, dts, zs


@pytest.mark.parametrize("seed", [0, 1])
def test_ukf_matches_filterpy_step_by_step(seed):
    q, r = (1.4, 0.9), (0.5, 0.3)
    motion, obs = ConstantVelocityModel(q), CartesianObservationModel(r)
    ours = UnscentedKalmanFilter(4, alpha=1.0, beta=0.0, kappa=-1.0)
    x0, P0, dts, zs = _random_run(seed)
    refs = []
    for k in range(x0.shape[0]):
        f = FpUKF(dim_x=4, dim_z=2, dt=0.1, hx=_hx, fx=_fx,
                  points=MerweScaledSigmaPoints(4, alpha=1.0, beta=0.0, kappa=-1.0))
        f.x, f.P, f.R = x0[k].copy(), P0[k].copy(), np.diag(np.square(r))
        refs.append(f)
    x, P = x0.copy(), P0.copy()
    for dt, z in zip(dts, zs):
        x, P = ours.predict(x, P, dt, motion)
        zp, Pzz, Pxz = ours.predict_observation(x, P, obs)
        x, P = kalman_update(x, P, z, zp, Pzz + obs.R, Pxz)
        for k, f in enumerate(refs):
            f.Q = _Q(dt[k], q)
            f.predict(dt=dt[k])
            f.update(z[k])
            np.testing.assert_allclose(x[k], f.x, rtol=0, atol=1e-9)
            np.testing.assert_allclose(P[k], f.P, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", [2, 3])
def test_ekf_matches_filterpy_step_by_step(seed):
    q, r = (0.8, 1.6), (0.2, 0.4)
    motion, obs = ConstantVelocityModel(q), CartesianObservationModel(r)
    ours = ExtendedKalmanFilter()
    x0, P0, dts, zs = _random_run(seed)
    H = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0]])
    refs = []
    for k in range(x0.shape[0]):
        f = FpEKF(dim_x=4, dim_z=2)
        f.x, f.P, f.R = x0[k].copy(), P0[k].copy(), np.diag(np.square(r))
        refs.append(f)
    x, P = x0.copy(), P0.copy()
    for dt, z in zip(dts, zs):
        x, P = ours.predict(x, P, dt, motion)
        zp, Pzz, Pxz = ours.predict_observation(x, P, obs)
        x, P = kalman_update(x, P, z, zp, Pzz + obs.R, Pxz)
        for k, f in enumerate(refs):
            f.F = np.array([[1, dt[k], 0, 0], [0, 1, 0, 0], [0, 0, 1, dt[k]], [0, 0, 0, 1.0]])
            f.Q = _Q(dt[k], q)
            f.predict()
            f.update(z[k], HJacobian=lambda s: H, Hx=_hx)
            np.testing.assert_allclose(x[k], f.x, rtol=0, atol=1e-9)
            np.testing.assert_allclose(P[k], f.P, rtol=0, atol=1e-9)


def test_gate_is_bayestracking_fixed_gate():
    # bayestracking AssociationMatrix::gate(2) = 3.035 (Mahalanobis distance, "2 dof @ P=0.01")
    assert math.sqrt(gate_threshold(0.99)) == pytest.approx(3.035, abs=1e-3)


# -------------------------------------------------------------------------------------------------- JPDA
def test_jpda_closed_form_one_track_two_detections():
    pd, c = 0.8, 0.2
    ll = np.log(np.array([[0.9], [0.3]]))
    beta, fb = jpda_probabilities(np.ones((2, 1), bool), ll, pd, c)
    # events: both clutter C^2 (1-Pd); z1 -> t: C Pd L1; z2 -> t: C Pd L2
    w = np.array([c * c * (1 - pd), c * pd * 0.9, c * pd * 0.3])
    np.testing.assert_allclose(beta[:, 0], w / w.sum(), atol=1e-12)
    assert not fb.any()


def test_jpda_enumeration_two_tracks_sum_to_one():
    rng = np.random.default_rng(4)
    gated = np.array([[1, 1, 0], [1, 1, 1], [0, 1, 1], [1, 0, 0]], bool)
    ll = rng.normal(-1, 1, gated.shape)
    beta, fb = jpda_probabilities(gated, ll)
    assert not fb.any()
    assert np.all(beta >= -1e-12) and np.all(beta[1:][~gated] == 0)
    np.testing.assert_allclose(beta.sum(axis=0), 1.0, atol=1e-12)  # with the miss hypothesis
    assert np.all(beta[1:].sum(axis=0) <= 1.0 + 1e-12)
    # brute force over all joint events
    from itertools import product

    M, K = gated.shape
    ref = np.zeros((M + 1, K))
    tot = 0.0
    for a in product(*[[-1] + list(np.flatnonzero(g)) for g in gated]):
        used = [j for j in a if j >= 0]
        if len(used) != len(set(used)):
            continue
        w = 0.2 ** a.count(-1) * 0.8 ** len(used) * 0.2 ** (K - len(used))
        w *= np.prod([math.exp(ll[i, j]) for i, j in enumerate(a) if j >= 0])
        tot += w
        for i, j in enumerate(a):
            if j >= 0:
                ref[i + 1, j] += w
    ref /= tot
    ref[0] = 1 - ref[1:].sum(axis=0)
    np.testing.assert_allclose(beta, ref, atol=1e-12)


def test_jpda_large_cluster_falls_back():
    gated = np.ones((8, 8), bool)
    beta, fb = jpda_probabilities(gated, np.zeros((8, 8)), max_cluster_tracks=6)
    assert fb.all() and np.isnan(beta).all()
    cfg = make_config("NNJPDA", jpda_max_cluster_tracks=2)
    tr = PeopleTracker(cfg)
    p = np.array([[0.0, 0], [0.3, 0], [0.6, 0]])
    for k in range(8):
        tr.add_detections("leg_detector", 0.1 * k, p + [[0.01 * k, 0]] * 3)
    assert tr.stats["jpda_fallbacks"] > 0 and len(tr) >= 1


def test_nnjpda_greedy_picks_largest_beta():
    beta = np.array([[0.1, 0.3], [0.8, 0.6], [0.1, 0.1]])  # rows: miss, z0, z1
    d, t = nn_jpda(beta, 0.1)
    assert list(zip(d, t)) == [(0, 0)]  # z0 -> t0 (0.8); then t1: miss 0.3 beats z1 0.1 (not > minP)


@pytest.mark.parametrize("filter_type", ["UKF", "EKF"])
def test_nn_and_nnjpda_agree_when_well_separated(filter_type):
    out = {}
    for alg in ("NN", "NNJPDA"):
        rng = np.random.default_rng(5)
        tr = PeopleTracker(make_config(alg, filter_type))
        p0 = np.array([[0.0, 0], [6, 0], [0, 6], [6, 6]])
        v = np.array([[0.5, 0], [0, 0.5], [-0.5, 0], [0.3, -0.3]])
        for k in range(60):
            t = 0.1 * k
            # detections noisier than 0.1 m would sometimes land in the outer gate ring, where NNJPDA's
            # "missed" (C (1 - Pd)) beats Pd N(nu; 0, S) and it rightly differs from NN
            tr.add_detections("leg_detector", t, p0 + v * t + rng.normal(0, 0.1, p0.shape))
        out[alg] = tr.arrays()
    np.testing.assert_array_equal(out["NN"][0], out["NNJPDA"][0])
    np.testing.assert_allclose(out["NN"][1], out["NNJPDA"][1], atol=1e-12)


# ------------------------------------------------------------------------------------------------ tracking
@pytest.mark.parametrize("filter_type", ["UKF", "EKF"])
def test_single_person_constant_velocity(filter_type):
    sigma = 0.2
    rng = np.random.default_rng(6)
    tr = PeopleTracker(make_config("NNJPDA", filter_type))
    p0, v = np.array([1.0, -2.0]), np.array([0.8, 0.5])
    errs, ids = [], set()
    for k in range(150):
        t = 0.1 * k
        tr.add_detections("leg_detector", t, (p0 + v * t + rng.normal(0, sigma, 2))[None])
        tracks = tr.tracks()
        if tracks:
            assert len(tracks) == 1
            ids.add(tracks[0].id)
            if k >= 30:
                errs.append(np.linalg.norm(tracks[0].position - (p0 + v * t)))
    assert ids == {0}
    # filtered position error is below the raw detection error: RMS of |e| for raw 2D noise is sigma*sqrt(2)
    rms = float(np.sqrt(np.mean(np.square(errs))))
    assert rms < sigma * math.sqrt(2) * 0.8
    trk = tr.tracks()[0]
    np.testing.assert_allclose(trk.velocity, v, atol=0.35)
    assert trk.orientation == pytest.approx(math.atan2(trk.velocity[1], trk.velocity[0]))
    assert trk.uuid == track_uuid(0) == str(uuid.UUID(trk.uuid))
    assert trk.covariance.shape == (4, 4)


@pytest.mark.parametrize("alg", ["NN", "NNJPDA"])
def test_two_people_crossing_far_apart_keep_ids(alg):
    rng = np.random.default_rng(7)
    tr = PeopleTracker(make_config(alg))
    p0 = np.array([[-5.0, 0.0], [5.0, 3.0]])
    v = np.array([[1.0, 0.0], [-1.0, 0.0]])  # pass each other 3 m apart at t = 5 s
    hist = {}
    for k in range(100):
        t = 0.1 * k
        tr.add_detections("leg_detector", t, p0 + v * t + rng.normal(0, 0.2, p0.shape))
        ids, xy, _ = tr.arrays()
        for i, p in zip(ids, xy):
            who = int(np.argmin(np.linalg.norm(p0 + v * t - p, axis=1)))
            hist.setdefault(int(i), set()).add(who)
    assert sorted(hist) == [0, 1] and all(len(s) == 1 for s in hist.values())


def test_creation_needs_stable_chain_and_deletion_by_variance():
    cfg = make_config("NN")
    assert (cfg.seq_size, cfg.seq_time, cfg.std_limit) == (5, 0.2, 1.0)
    tr = PeopleTracker(cfg)
    z = np.array([[2.0, 1.0]])
    for k in range(4):
        tr.add_detections("leg_detector", 0.1 * k, z)
    assert len(tr) == 0
    tr.add_detections("leg_detector", 0.4, z)
    assert len(tr) == 1
    # a chain broken by a gap > seq_time does not create a track
    tr2 = PeopleTracker(cfg)
    for t in (0.0, 0.1, 0.2, 0.5, 0.6, 0.7, 0.8):
        tr2.add_detections("leg_detector", t, z)
    assert len(tr2) == 0
    tr2.add_detections("leg_detector", 0.9, z)
    assert len(tr2) == 1
    # a far detection does not extend a chain
    tr3 = PeopleTracker(cfg)
    for k in range(5):
        tr3.add_detections("leg_detector", 0.1 * k, z + [[3.0 * (k == 4), 0]])
    assert len(tr3) == 0

    # deletion: after the last update, one prediction by D gives (per axis, CV model, discrete Q)
    # var(D) = P00 + 2 D P01 + D^2 P11 + q^2 D^4 / 4; deleted when var_x + var_y > std_limit^2
    trk = tr.tracks()[0]
    P, q = trk.covariance, cfg.cv_noise_xy[0]

    def var_sum(D):
        return sum(P[i, i] + 2 * D * P[i, i + 1] + D * D * P[i + 1, i + 1] + q * q * D**4 / 4 for i in (0, 2))

    lo, hi = 0.0, 10.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if var_sum(mid) <= cfg.std_limit**2 else (lo, mid)
    t_del = trk.t + hi
    tr_a = PeopleTracker(cfg)
    tr_b = PeopleTracker(cfg)
    for k in range(5):
        tr_a.add_detections("leg_detector", 0.1 * k, z)
        tr_b.add_detections("leg_detector", 0.1 * k, z)
    tr_a.predict(t_del - 1e-6)
    assert len(tr_a) == 1
    np.testing.assert_allclose(tr_a.tracks()[0].covariance[[0, 2], [0, 2]].sum(), var_sum(hi - 1e-6), rtol=1e-9)
    tr_b.predict(t_del + 1e-6)
    assert len(tr_b) == 0 and tr_b.stats["tracks_deleted"] == 1
    # ids are never reused
    for k in range(5):
        tr_b.add_detections("leg_detector", t_del + 0.1 * (k + 1), z)
    assert [t.id for t in tr_b.tracks()] == [1]


def _two_detector_run(seed, use, interleave=True, alg="NN", clutter_density=0.2):
    """3 people; leg_detector at 10 Hz (sigma 0.2), upper_body_detector at 25 Hz (sigma 0.5)."""
    cfg = make_config(alg, noises=(("leg_detector", 0.2), ("upper_body_detector", 0.5)),
                      clutter_density=clutter_density)
    rng = np.random.default_rng(seed)
    p0 = np.array([[0.0, 0.0], [4.0, 4.0], [-4.0, 5.0]])
    v = np.array([[0.6, 0.2], [-0.3, 0.5], [0.4, -0.4]])
    msgs = []
    if "leg" in use:
        msgs += [(0.1 * k, "leg_detector", 0.2) for k in range(100)]
    if "ub" in use:
        msgs += [(0.04 * k, "upper_body_detector", 0.5) for k in range(250)]
    msgs.sort(key=lambda m: (m[0], m[1] if interleave else m[1][::-1]))
    tr = PeopleTracker(cfg)
    for t, det, s in msgs:
        tr.add_detections(det, t, p0 + v * t + rng.normal(0, s, p0.shape))
    tr.predict(10.0)
    return tr, p0 + v * 10.0


@pytest.mark.parametrize("use", [("leg",), ("ub",), ("leg", "ub")])
@pytest.mark.parametrize("alg, clutter", [("NN", 0.2), ("NNJPDA", 0.02)])
def test_asynchronous_detectors_same_track_set(use, alg, clutter):
    """Property: whichever detectors feed it and however equal stamps are ordered, the tracker ends with
    one track per person, the first three ids (no id switch on a person), within 0.6 m of the truth.
    NNJPDA with bayestracking's C = 0.2 / m^2 declares a 0.5 m detector's outer-gate detections "missed"
    (C (1 - Pd) > Pd N(nu; 0, S)) and loses tracks; C = 0.02 is used for it here."""
    finals = []
    for order in (True, False):
        tr, truth = _two_detector_run(8, use, order, alg, clutter)
        ids, xy, _ = tr.arrays()
        assert sorted(ids.tolist()) == [0, 1, 2], (use, order, ids)
        d = np.linalg.norm(xy[:, None] - truth[None], axis=2)
        assert sorted(np.argmin(d, axis=1)) == [0, 1, 2]
        assert d.min(axis=1).max() < 0.6
        finals.append(dict(zip(ids.tolist(), np.argmin(d, axis=1).tolist())))
    assert finals[0] == finals[1]


def test_initial_covariance_strands_and_chain_noise():
    z = np.array([[1.0, 1.0]])
    for from_chain, expect in ((False, [0.04, 1.0, 0.04, 1.0]), (True, [0.25, 0.5 / 0.4**2, 0.25, 0.5 / 0.4**2])):
        tr = PeopleTracker(make_config(noises=(("ub", 0.5),), init_from_chain_noise=from_chain))
        for k in range(5):
            tr.add_detections("ub", 0.1 * k, z + [[0.1 * k, 0.0]])
        (trk,) = tr.tracks()
        np.testing.assert_allclose(np.diag(trk.covariance), expect)
        np.testing.assert_allclose(trk.velocity, [1.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(trk.position, [1.4, 1.0])


def test_two_detections_of_one_message_do_not_chain_each_other():
    tr = PeopleTracker(make_config())
    pair = np.array([[0.0, 0.0], [0.1, 0.0]])  # two legs side by side, within the link gate
    for k in range(3):
        tr.add_detections("leg_detector", 0.1 * k, pair)
    assert len(tr) == 0  # 6 detections but only 3 messages: no chain of 5
    tr.add_detections("leg_detector", 0.3, pair)
    tr.add_detections("leg_detector", 0.4, pair)
    assert len(tr) == 2  # two chains of 5 (one per detection stream), not more


def test_zero_dt_still_updates():
    tr = PeopleTracker(make_config("NN", noises=(("a", 0.2), ("b", 0.2))))
    z = np.array([[0.0, 0.0]])
    for k in range(5):
        tr.add_detections("a", 0.1 * k, z)
    P1 = tr.tracks()[0].covariance
    tr.add_detections("b", 0.4, z)  # same stamp: no prediction, an update
    P2 = tr.tracks()[0].covariance
    assert P2[0, 0] < P1[0, 0] and tr.tracks()[0].t == 0.4


def test_empty_messages_and_arrays():
    tr = PeopleTracker(make_config())
    tr.add_detections("leg_detector", 0.0, np.zeros((0, 2)))
    tr.add_detections("leg_detector", 0.1, [])
    ids, xy, vxy = tr.arrays()
    assert ids.dtype == np.int64 and ids.shape == (0,) and xy.shape == (0, 2) and vxy.shape == (0, 2)
    assert tr.tracks() == []


# ---------------------------------------------------------------------------------------------- config
def test_seed_example_loads():
    cfg = load_tracker_config(OmegaConf.create(SEED_YAML))
    assert cfg.filter_type == "UKF" and cfg.cv_noise_xy == (1.4, 1.4)
    det = cfg.detectors["my_detector"]
    assert det.noise_xy == (0.5, 0.5) and det.matching_algorithm == "NNJPDA" and det.topic == "/my_topic"
    assert cfg.gate_probability == 0.99
    inner = OmegaConf.create(SEED_YAML)["bayes_people_tracker"]
    assert load_tracker_config(inner) == cfg
    tr = PeopleTracker(OmegaConf.create(SEED_YAML))
    tr.add_detections("my_detector", 0.0, [[1.0, 2.0]])


def test_default_yaml_loads():
    cfg = load_tracker_config(OmegaConf.load(CONF))
    assert set(cfg.detectors) == {"leg_detector", "upper_body_detector"}
    assert cfg.detectors["leg_detector"].noise_xy == (0.2, 0.2)
    assert cfg.detectors["upper_body_detector"].noise_xy == (0.5, 0.5)
    assert cfg.gate_probability == pytest.approx(0.99) and cfg.std_limit == 1.0
    assert cfg.detector_seq("leg_detector") == (5, 0.2)
    assert chi2.ppf(cfg.gate_probability, 2) == pytest.approx(9.2103, abs=1e-3)


@pytest.mark.parametrize(
    "path, value, match",
    [
        (("filter_type",), "PF", "filter_type"),
        (("detectors", "my_detector", "matching_algorithm"), "JPDA", "matching_algorithm"),
        (("detectors", "my_detector", "cartesian_noise_params", "x"), -0.5, "cartesian_noise_params.x"),
        (("cv_noise_params", "y"), -1.0, "cv_noise_params.y"),
        (("detectors", "my_detector", "colour"), "red", "colour"),
        (("bogus",), 1, "bogus"),
        (("gate_probability",), 1.5, "gate_probability"),
        (("creation", "seq_size"), 1, "seq_size"),
    ],
)
def test_bad_config_values(path, value, match):
    d = OmegaConf.to_container(OmegaConf.create(SEED_YAML))
    node = d["bayes_people_tracker"]
    for p in path[:-1]:
        node = node.setdefault(p, {})
    node[path[-1]] = value
    with pytest.raises(ValueError, match=match):
        load_tracker_config(d)


# ------------------------------------------------------------------------------------------- bad inputs
def test_bad_inputs():
    tr = PeopleTracker(make_config(noises=(("leg_detector", 0.2), ("upper_body_detector", 0.5))))
    with pytest.raises(ValueError, match="NaN or inf"):
        tr.add_detections("leg_detector", 0.0, [[np.nan, 0.0]])
    with pytest.raises(ValueError, match="NaN or inf"):
        tr.add_detections("leg_detector", 0.0, [[np.inf, 0.0]])
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        tr.add_detections("leg_detector", 0.0, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="'sonar'.*leg_detector.*upper_body_detector"):
        tr.add_detections("sonar", 0.0, np.zeros((1, 2)))
    tr.add_detections("leg_detector", 1.0, np.zeros((1, 2)))
    with pytest.raises(ValueError, match="backwards"):
        tr.add_detections("upper_body_detector", 0.5, np.zeros((1, 2)))
    with pytest.raises(ValueError, match="backwards"):
        tr.predict(0.9)
    with pytest.raises(ValueError, match="finite"):
        tr.predict(float("nan"))
    tr.add_detections("upper_body_detector", 1.0, np.zeros((1, 2)))  # equal time is fine
