"""Greedy 3D skeleton tracker (seed 002 §3.5, Eq. 9, Algorithm 2) and its motmetrics evaluation."""

import numpy as np
import pytest

from hriml.bench.tracker import main
from hriml.perception.skeleton_tracker import SkeletonTracker, correspondence_cost, correspondence_cost_matrix
from hriml.perception.tracking_eval import (
    PRESETS,
    TrackingSequence,
    _occluded,
    corrupt,
    evaluate,
    make_room_sequence,
    switch_causes,
)

N = 15


def _person(rng, centre):
    return (np.asarray(centre, float) + rng.normal(0, 0.2, (N, 3))).astype(np.float64)


def test_eq9_translation_closed_form():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(N, 3))
    d = np.array([0.03, -0.04, 0.12])
    al = np.ones(N, bool)
    assert correspondence_cost(a, a + d, al, al) == pytest.approx(np.linalg.norm(d))  # 0.13


def test_eq9_absent_joints_excluded_and_no_common_joint_inf():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(N, 3))
    b = a.copy()
    b[:5] += 100.0  # far off, but absent in b -> must not count
    b[5:] += [0.1, 0, 0]
    wa = np.ones(N, bool)
    wb = np.r_[np.zeros(5, bool), np.ones(N - 5, bool)]
    assert correspondence_cost(a, b, wa, wb) == pytest.approx(0.1)
    # joints 0..4 only in a, 5..14 only in b
    assert correspondence_cost(a, b, ~wb, wb) == np.inf
    # all-pairs version agrees, NaN at absent joints is fine
    bn = b.copy()
    bn[:5] = np.nan
    C = correspondence_cost_matrix(np.stack([a, a]), bn[None], np.stack([wa, ~wb]), wb[None])
    assert C.shape == (2, 1)
    assert C[0, 0] == pytest.approx(0.1) and C[1, 0] == np.inf


def test_swapped_order_keeps_ids():
    rng = np.random.default_rng(2)
    A, B = _person(rng, [0, 0, 1]), _person(rng, [3, 0, 1])
    tr = SkeletonTracker()
    first = tr.update(np.stack([A, B]))
    assert sorted(first.tolist()) == [0, 1]
    idA, idB = first
    for t in range(1, 50):
        step = np.array([0.01 * t, 0, 0])
        frame = [A + step, B - step]
        order = [1, 0] if t % 2 else [0, 1]
        ids = tr.update(np.stack([frame[i] for i in order]))
        assert dict(zip(order, ids.tolist())) == {0: idA, 1: idB}


@pytest.mark.parametrize("gap,same", [(5, True), (29, True), (31, False), (45, False)])
def test_missing_person_recovers_within_tau(gap, same):
    rng = np.random.default_rng(3)
    A, B = _person(rng, [0, 0, 1]), _person(rng, [3, 0, 1])
    tr = SkeletonTracker(tau=30)
    idA, idB = tr.update(np.stack([A, B]))
    for _ in range(gap):  # A missing for `gap` frames
        assert tr.update(B[None]).tolist() == [idB]
    ids = tr.update(np.stack([B, A]))
    assert ids[0] == idB
    assert (ids[1] == idA) == same
    if not same:
        assert ids[1] not in (idA, idB)


def test_newcomer_gets_unique_new_id_and_ids_not_reused():
    rng = np.random.default_rng(4)
    A, B, C = (_person(rng, c) for c in ([0, 0, 1], [3, 0, 1], [0, 3, 1]))
    tr = SkeletonTracker(tau=5)
    ids0 = tr.update(np.stack([A, B]))
    ids1 = tr.update(np.stack([C, A, B]))
    assert ids1[1:].tolist() == ids0.tolist()
    assert ids1[0] not in ids0
    for _ in range(6):
        tr.update(C[None])
    ids2 = tr.update(np.stack([A]))  # A beyond tau: new ID, never an old one
    assert ids2[0] not in set(ids0.tolist()) | {ids1[0]}


def test_empty_frames_and_skeleton_without_joints():
    rng = np.random.default_rng(5)
    A = _person(rng, [0, 0, 1])
    tr = SkeletonTracker(tau=3)
    (idA,) = tr.update(A[None])
    out = tr.update(np.empty((0, N, 3)))
    assert out.shape == (0,)
    assert tr.update(np.empty((0, N, 3))).shape == (0,)
    assert tr.update(A[None]).tolist() == [idA]  # empty frames are frames: 2 empties + this < tau
    for _ in range(3):
        tr.update(np.empty((0, N, 3)))
    assert tr.update(A[None])[0] != idA  # 3 empty frames: t-1..t-3 hold nothing
    ghost = np.full((N, 3), np.nan)
    ids = tr.update(np.stack([ghost, A]))
    assert ids[0] == -1 and ids[1] >= 0
    tr.reset()
    assert tr.update(A[None]).tolist() == [0]


def test_bad_input_raises_named_error():
    tr = SkeletonTracker()
    with pytest.raises(ValueError, match="skeletons"):
        tr.update(np.zeros((2, 17, 3)))
    with pytest.raises(ValueError, match="skeletons"):
        tr.update(np.zeros((15, 3)))
    with pytest.raises(ValueError, match="present"):
        tr.update(np.zeros((2, 15, 3)), np.ones((2, 14), bool))
    with pytest.raises(ValueError, match="present"):
        x = np.zeros((1, 15, 3))
        x[0, 0] = np.nan
        tr.update(x, np.ones((1, 15), bool))
    with pytest.raises(ValueError, match="tau"):
        SkeletonTracker(tau=0)
    with pytest.raises(ValueError, match="a and b"):
        correspondence_cost(np.zeros((15, 3)), np.zeros((14, 3)), np.ones(15), np.ones(14))


def _two_walkers(T=60):
    t = np.arange(T)[:, None, None]
    rng = np.random.default_rng(6)
    base = rng.normal(0, 0.2, (2, 1, N, 3))
    gt = np.stack([base[0] + np.array([0.01, 0, 0]) * t, base[1] + np.array([3.0, 0, 0]) - np.array([0.01, 0, 0]) * t])
    return gt.astype(np.float32)


def test_motmetrics_ids_zero_on_clean_sequence():
    seq = corrupt(_two_walkers(), seed=0, noise_m=0.005, joint_dropout=0.1, burst_rate=0.0, occlusion=False)
    r = evaluate(SkeletonTracker(), seq)
    assert r["IDS"] == 0 and r["n_ids"] == 2 and r["F"] == 60 and r["norm_IDS"] == 0


class _SwapTracker(SkeletonTracker):
    """Deliberately swaps the two IDs from frame 30 on."""

    def update(self, skeletons, present=None):
        ids = super().update(skeletons, present)
        return 1 - ids if self.n_frames > 30 else ids


def test_motmetrics_ids_positive_on_deliberate_swap():
    seq = corrupt(_two_walkers(), seed=0, noise_m=0.005, burst_rate=0.0, occlusion=False)
    r = evaluate(_SwapTracker(), seq)
    assert r["IDS"] == 2  # both people switch once
    assert r["norm_IDS"] == pytest.approx(2 / 2 / 60)


def test_room_sequence_smoke():
    gt = make_room_sequence(3, seed=0, n_frames=90)
    assert gt.shape == (3, 90, 15, 3) and np.isfinite(gt).all()
    seq = corrupt(gt, seed=0)
    assert isinstance(seq, TrackingSequence) and len(seq.frames) == 90
    r = evaluate(SkeletonTracker(tau=30), seq)
    assert r["TP"] == 3 and r["IDS"] >= 0


@pytest.mark.parametrize("motion_compensation,same", [(False, False), (True, True)])
def test_motion_compensation_walks_through_a_10_frame_miss(motion_compensation, same):
    """A walks at 4 cm/frame (1.2 m/s at 30 FPS), unseen for 10 frames: reappears 11 x 4 = 44 cm from where
    it vanished (Eq. 9 = 0.44 > 0.2: new ID for the seed's algorithm) but exactly where its last velocity
    puts it (Eq. 9 = 0: same ID with the option). B stands still throughout."""
    rng = np.random.default_rng(7)
    A, B = _person(rng, [0, 0, 1]), _person(rng, [3, 3, 1])
    v = np.array([0.04, 0.0, 0.0])
    tr = SkeletonTracker(tau=30, motion_compensation=motion_compensation)
    for t in range(10):  # seen walking
        idA, idB = tr.update(np.stack([A + t * v, B]))
    for _ in range(10, 20):  # missed 10 frames
        assert tr.update(B[None]).tolist() == [idB]
    ids = tr.update(np.stack([B, A + 20 * v]))
    assert ids[0] == idB
    assert (ids[1] == idA) == same
    assert correspondence_cost(A + 20 * v, A + 9 * v, np.ones(N, bool), np.ones(N, bool)) == pytest.approx(0.44)


def test_motion_compensation_off_by_default_and_static_people_unchanged():
    assert SkeletonTracker().motion_compensation is False
    rng = np.random.default_rng(8)
    A, B = _person(rng, [0, 0, 1]), _person(rng, [3, 0, 1])
    for mc in (False, True):  # standing still: zero velocity, both recover after a 20-frame miss
        tr = SkeletonTracker(tau=30, motion_compensation=mc)
        idA, idB = tr.update(np.stack([A, B]))
        for _ in range(20):
            tr.update(B[None])
        assert tr.update(np.stack([A, B])).tolist() == [idA, idB]
    with pytest.raises(ValueError, match="velocity_window"):
        SkeletonTracker(velocity_window=0)


def test_switch_causes_sorts_changes():
    # person 0: id 0, missed 2 frames, fresh id 2 (beyond_zeta); person 1: id 1, then id 0 (swap),
    # person 0 missed 40 frames then fresh id 3 (beyond_tau, tau 30)
    ids = [np.array([0, 1]), np.array([1]), np.array([1]), np.array([2, 0])] + [np.array([0])] * 40 + [np.array([3])]
    who = [np.array([0, 1]), np.array([1]), np.array([1]), np.array([0, 1])] + [np.array([1])] * 40 + [np.array([0])]
    seq = TrackingSequence(gt=np.zeros((2, len(ids), N, 3)), frames=[None] * len(ids), frame_gt=who, fps=30.0)
    assert switch_causes(ids, seq, tau=30) == {"beyond_tau": 1, "beyond_zeta": 1, "swap": 1, "jump": 0}


def _standing(x, y, T=1):
    s = np.zeros((T, N, 3))
    s[..., 0], s[..., 1] = x, y
    s[:, 0, 2], s[:, 1, 2], s[:, 2, 2] = 1.5, 1.6, 0.95  # neck, nose, pelvis heights
    return s


def test_root_occlusion_sees_over_a_head_floor_model_does_not():
    # camera at (0, -4.5, 2.5); occluder at y = -2; target just behind it (y = -1.5: the line of sight to its
    # neck is 1.67 m high at the occluder, in its head) or far behind (y = 2: 2.12 m high, over its head)
    near = np.stack([_standing(0, -2), _standing(0, -1.5)])
    far = np.stack([_standing(0, -2), _standing(0, 2)])
    assert _occluded(near, model="root")[1, 0] and _occluded(near, model="floor")[1, 0]
    assert not _occluded(far, model="root")[1, 0] and _occluded(far, model="floor")[1, 0]
    assert not _occluded(near, model="root")[0, 0]  # the nearer one is never hidden


def test_presets_and_cli(tmp_path):
    assert set(PRESETS) == {"seed_like", "stress"}
    gt = make_room_sequence(2, seed=0, n_frames=60)
    for kw in PRESETS.values():
        assert len(corrupt(gt, seed=0, **kw).frames) == 60
    main(["--out", str(tmp_path), "--seeds", "0", "--frames", "60", "--preset", "seed_like"])
    import pandas as pd

    t = pd.read_csv(tmp_path / "table3.csv")
    assert set(t["preset"]) == {"seed_like"} and set(t["motion_compensation"]) == {False, True}
    assert len(t) == 2 * 2 * 3 and {"ids_beyond_tau", "ids_swap", "meets_seed"} <= set(t.columns)
