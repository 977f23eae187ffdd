"""Hostile inputs for the people tracker (issue 13, item 7) and the QTC thresholds (item 11).

Tracker: clutter must not grow the creation chains quadratically (a detection that extends a chain starts no
chain of its own; at most ``max_pending_chains`` chains; gating through candidate pairs, not dense
``N x M`` matrices), while an uncluttered scene gives exactly what it gave before (golden values recorded
with the tracker as it was before this change). Timing targets live in
``experiments/people_tracker_speed/bench.py``, not here.
"""

from __future__ import annotations

import itertools
import math
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from hriml.perception import people_tracker as pt
from hriml.perception.people_tracker import (
    DetectorConfig,
    PeopleTracker,
    TrackerConfig,
    jpda_probabilities,
    load_tracker_config,
    nearest_neighbour,
    nn_jpda,
)
from hriml.qsr.qtc import OnlineQTC, qtc_states

CONF = Path(__file__).resolve().parents[1] / "src" / "hriml" / "conf" / "people_tracker" / "default.yaml"
BAD_THRESHOLDS = ["abc", True, None, float("nan"), float("inf"), -0.1, [0.1]]


def leg_config(alg="NN", **kw) -> TrackerConfig:
    return TrackerConfig(detectors={"leg": DetectorConfig("leg", (0.2, 0.2), alg)}, **kw)


def two_detector_config(alg) -> TrackerConfig:
    return TrackerConfig(clutter_density=0.02, detectors={"leg": DetectorConfig("leg", (0.2, 0.2), alg),
                                                          "ub": DetectorConfig("ub", (0.5, 0.5), alg)})


# ------------------------------------------------------------------------------------- chain growth
def test_detection_extending_a_chain_starts_no_new_chain():
    tr = PeopleTracker(leg_config())
    z = np.array([[1.0, 2.0]])
    for k in range(4):
        tr.add_detections("leg", 0.1 * k, z)
        assert tr.pending_chains == 1, k  # was k + 1: every extending detection also started a chain
    tr.add_detections("leg", 0.4, z)
    assert len(tr) == 1 and tr.pending_chains == 0


def test_stale_chains_pruned_by_seq_time():
    tr = PeopleTracker(leg_config())
    rng = np.random.default_rng(0)
    for k in range(3):
        tr.add_detections("leg", 0.1 * k, rng.uniform(-50, 50, (200, 2)))
    assert tr.pending_chains > 100
    tr.add_detections("leg", 0.2 + 0.5, np.array([[500.0, 500.0]]))  # 0.5 s > seq_time = 0.2 s later
    assert tr.pending_chains == 1


def test_chains_bounded_keeps_the_best_supported():
    """1000 far-apart clutter detections per message against a bound of 50 chains: the person's chain
    (more detections than any clutter chain) survives and becomes a track. Among chains of equal support
    and age the later detections of a message are dropped first, so the person comes first in message 0."""
    tr = PeopleTracker(leg_config(max_pending_chains=50))
    rng = np.random.default_rng(1)
    person = np.array([[0.0, 0.0]])
    for k in range(5):
        clutter = rng.uniform(100, 1100, (1000, 2))  # ~1 per 1000 m^2: clutter never links
        tr.add_detections("leg", 0.1 * k, np.concatenate([person, clutter]))
        assert tr.pending_chains <= 50
    assert tr.stats["chains_dropped"] > 0
    ids, xy, _ = tr.arrays()
    assert ids.tolist() == [0] and np.allclose(xy, person)


@pytest.mark.parametrize("alg, det, noise", [("NN", "leg", 0.2), ("NNJPDA", "ub", 0.5)])
def test_ten_thousand_clutter_detections_bounded(alg, det, noise):
    """10,000 uniform detections over 20 m x 20 m per message: the chain table stays within its bound and
    memory stays modest (the dense pass needed ~4.9 GB on the second message and raised MemoryError on
    the third). Six messages, so that clutter tracks exist and the association runs at that size too."""
    tr = PeopleTracker(TrackerConfig(detectors={det: DetectorConfig(det, (noise, noise), alg)}))
    rng = np.random.default_rng(2)
    tracemalloc.start()
    try:
        for k in range(6):
            tr.add_detections(det, 0.04 * k, rng.uniform(-10, 10, (10_000, 2)))
            assert tr.pending_chains <= tr.config.max_pending_chains == 1000
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 500e6, f"peak traced memory {peak / 1e6:.0f} MB"
    assert len(tr) > 0 and tr.stats["chains_dropped"] > 0


# ------------------------------------------------------------------------- normal scenes unchanged
def _scene(n_clutter, seconds, seed=11):
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(-5, 5, (10, 2))
    v = rng.normal(0, 0.5, (10, 2))
    msgs = [(0.1 * k, "leg", 0.2) for k in range(int(seconds / 0.1))]
    msgs += [(0.04 * k, "ub", 0.5) for k in range(int(seconds / 0.04))]
    msgs.sort(key=lambda m: (m[0], m[1]))
    out = []
    for t, det, s in msgs:
        z = p0 + v * t + rng.normal(0, s, p0.shape)
        out.append((det, t, np.concatenate([z, rng.uniform(-10, 10, (n_clutter, 2))])))
    return out


# (tracks, sum of ids, tracks created, weighted sum of all positions over time, trace of the summed P),
# recorded with the tracker before this change (dense gating, unbounded chains)
GOLDEN = {
    ("NN", 0): (10, 48, 11, -3556.138082, 1.099649818),
    ("NN", 30): (98, 6249, 120, -13692.03721, 169.381702057),
    ("NNJPDA", 0): (10, 48, 11, -3576.190676, 1.096036108),
    ("NNJPDA", 30): (98, 6741, 129, -8765.371544, 207.048910357),
}


@pytest.mark.parametrize("tree", [False, True], ids=["default", "kdtree-only"])
@pytest.mark.parametrize("alg, n_clutter", list(GOLDEN))
def test_scene_results_unchanged(alg, n_clutter, tree, monkeypatch):
    """10 people, two asynchronous detectors, without and with light clutter (30 per message): the same
    tracks, ids and states as the dense implementation, also when every candidate pair comes from the
    KD-tree (``_DENSE_PAIRS = 0``)."""
    if tree:
        monkeypatch.setattr(pt, "_DENSE_PAIRS", 0, raising=False)
    tr = PeopleTracker(two_detector_config(alg))
    trace = 0.0
    for m in _scene(n_clutter, 4.0 if n_clutter == 0 else 2.0):
        tr.add_detections(*m)
        ids, xy, _ = tr.arrays()
        trace += float((xy.sum(axis=1) * (1 + ids % 7)).sum())
    ids, _, _ = tr.arrays()
    cov_trace = float(np.trace(np.sum([t.covariance for t in tr.tracks()], axis=0)))
    n, id_sum, created, ref_trace, ref_cov = GOLDEN[(alg, n_clutter)]
    assert (ids.size, int(ids.sum()), tr.stats["tracks_created"]) == (n, id_sum, created)
    assert trace == pytest.approx(ref_trace, abs=1e-5)
    assert cov_trace == pytest.approx(ref_cov, abs=1e-8)


# --------------------------------------------------------------- association helpers vs references
def _ref_greedy_nn(cost, gated):
    """The former sequential implementation of bayestracking's greedy NN."""
    rows, cols = np.nonzero(gated)
    out, used_r, used_c = [], set(), set()
    for k in np.argsort(cost[rows, cols], kind="stable"):
        r, c = int(rows[k]), int(cols[k])
        if r not in used_r and c not in used_c:
            used_r.add(r)
            used_c.add(c)
            out.append((r, c))
    return sorted(out)


def _ref_nn_jpda(beta, min_p):
    rows, cols = np.nonzero(beta > min_p)
    out, used_t, used_r = [], set(), set()
    for k in np.argsort(-beta[rows, cols], kind="stable"):
        r, c = int(rows[k]), int(cols[k])
        if c in used_t or (r > 0 and r in used_r):
            continue
        used_t.add(c)
        if r > 0:
            used_r.add(r)
            out.append((r - 1, c))
    return sorted(out)


@pytest.mark.parametrize("rounds", [32, 1])
def test_greedy_matching_equals_sequential(rounds, monkeypatch):
    """Random gated cost matrices (with exact ties), also when the vectorised rounds stop after one and
    the sequential tail finishes."""
    monkeypatch.setattr(pt, "_GREEDY_ROUNDS", rounds, raising=False)
    rng = np.random.default_rng(3)
    for trial in range(60):
        m, k = rng.integers(1, 40, 2)
        gated = rng.random((m, k)) < rng.uniform(0.05, 0.6)
        cost = rng.integers(0, 6, (m, k)).astype(float) if trial % 2 else rng.normal(0, 1, (m, k))
        d, t = nearest_neighbour(cost, gated)
        assert sorted(zip(d.tolist(), t.tolist())) == _ref_greedy_nn(cost, gated), trial
        beta = np.where(np.vstack([np.ones((1, k), bool), gated]), rng.integers(0, 5, (m + 1, k)) / 4.0, 0.0)
        d, t = nn_jpda(beta, 0.1)
        assert sorted(zip(d.tolist(), t.tolist())) == _ref_nn_jpda(beta, 0.1), trial


def test_candidate_pairs_contain_every_pair_in_radius():
    rng = np.random.default_rng(4)
    for n, m in ((30, 20), (400, 300)):  # dense path, KD-tree path
        pts, ctr = rng.uniform(-10, 10, (n, 2)), rng.uniform(-10, 10, (m, 2))
        radius = rng.uniform(0.2, 3.0, m)
        radius[::17] = np.inf
        p, c = pt.candidate_pairs(pts, ctr, radius)
        got = set(zip(p.tolist(), c.tolist()))
        d = np.linalg.norm(pts[:, None] - ctr[None], axis=2)
        want = set(zip(*[a.tolist() for a in np.nonzero(d <= radius[None])]))
        assert want <= got and len(got) == len(set(zip(p.tolist(), c.tolist())))


def test_joint_event_count_and_large_cluster_fallback():
    rng = np.random.default_rng(5)
    for _ in range(30):
        gated = rng.random(tuple(rng.integers(1, 5, 2))) < 0.6
        brute = sum(
            1 for a in itertools.product(*[[-1] + list(np.flatnonzero(g)) for g in gated])
            if len([j for j in a if j >= 0]) == len({j for j in a if j >= 0})
        )
        assert pt._joint_event_count(gated) == brute
    # a full 10 x 6 cluster has more than 200,000 joint events: greedy-NN fallback, found without enumerating
    assert pt._joint_event_count(np.ones((10, 6), bool)) > 200_001
    beta, fb = jpda_probabilities(np.ones((10, 6), bool), np.zeros((10, 6)))
    assert fb.all() and np.isnan(beta).all()


# ------------------------------------------------------------------------------------------ config
def test_max_pending_chains_config():
    cfg = load_tracker_config(OmegaConf.load(CONF))
    assert cfg.max_pending_chains == 1000
    seed_yaml = {"bayes_people_tracker": {"filter_type": "UKF", "cv_noise_params": {"x": 1.4, "y": 1.4},
                 "detectors": {"my_detector": {"topic": "/my_topic", "cartesian_noise_params": {"x": 0.5, "y": 0.5},
                                               "matching_algorithm": "NNJPDA"}}}}
    assert load_tracker_config(seed_yaml).max_pending_chains == 1000
    seed_yaml["bayes_people_tracker"]["creation"] = {"max_pending_chains": 20}
    assert load_tracker_config(seed_yaml).max_pending_chains == 20
    for bad in ("abc", 0, True, 2.5, None, math.nan):
        with pytest.raises(ValueError, match="max_pending_chains"):
            leg_config(max_pending_chains=bad)


# --------------------------------------------------------------------------------------- QTC thresholds
K = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.5]])
L = np.array([[5.0, 0.0], [4.0, 0.0], [3.5, 0.5]])


@pytest.mark.parametrize("bad", BAD_THRESHOLDS, ids=repr)
def test_qtc_states_quantisation_threshold_is_one_value_error(bad):
    with pytest.raises(ValueError, match=r"quantisation_threshold must be a finite number >= 0"):
        qtc_states(K, L, "qtcc", quantisation_threshold=bad)


@pytest.mark.parametrize("bad", BAD_THRESHOLDS, ids=repr)
def test_qtc_states_distance_threshold_is_one_value_error(bad):
    with pytest.raises(ValueError, match=r"distance_threshold must be a finite number >= 0"):
        qtc_states(K, L, "qtcbc", distance_threshold=bad)


@pytest.mark.parametrize("bad", BAD_THRESHOLDS, ids=repr)
def test_online_qtc_quantisation_threshold_is_one_value_error(bad):
    with pytest.raises(ValueError, match=r"quantisation_threshold must be a finite number >= 0"):
        OnlineQTC(bad)


def test_qtc_thresholds_accept_numbers():
    ref = qtc_states(K, L, "qtcbc", quantisation_threshold=0.1, distance_threshold=1.22).strings()
    for q, d in ((np.float64(0.1), np.float32(1.22)), (np.array(0.1), 1.22)):
        assert qtc_states(K, L, "qtcbc", quantisation_threshold=q, distance_threshold=d).strings() == ref
    assert OnlineQTC(0).q == 0.0


def test_jpda_fallback_clusters_match_full_components():
    """The hub shortcut (components without the pairs of detections gating more than
    ``max_cluster_tracks`` tracks) falls back on exactly the tracks whose full gate cluster is joint and
    too large."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rng = np.random.default_rng(6)
    for trial in range(150):
        m, k = rng.integers(1, 30, 2)
        gated = rng.random((m, k)) < rng.uniform(0.02, 0.4)
        max_t, max_d = int(rng.integers(1, 5)), int(rng.integers(1, 7))
        _, fallback = jpda_probabilities(gated, rng.normal(-2, 1, (m, k)), max_cluster_tracks=max_t,
                                         max_cluster_detections=max_d)
        r, c = np.nonzero(gated)
        _, lab = connected_components(coo_matrix((np.ones(r.size), (r, m + c)), shape=(m + k,) * 2), directed=False)
        expect = np.zeros(k, dtype=bool)
        for cl in np.unique(lab):
            dets, trks = np.flatnonzero(lab[:m] == cl), np.flatnonzero(lab[m:] == cl)
            joint = (gated[dets].sum(axis=1) >= 2).any()
            expect[trks] = joint and (len(trks) > max_t or len(dets) > max_d)
        assert np.array_equal(fallback, expect), trial
