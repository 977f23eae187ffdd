"""Pass-by encounters (hriml.data.encounters): the rule and the geometric labels on constructed walks with closed-form
closest points, sides and leads; the generator's labelled pass-bys; the trimmed real files; chains and the rule."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hriml.data.encounters import (
    Encounter,
    encounter_chain,
    extract_encounters,
    read_encounters,
    side_vote,
)
from hriml.data.eth_ucy import Trajectory, read_eth_ucy, resample_trajectory
from hriml.data.pedestrians import ONSET_LEAD_S, PASSBY_SIDES, PASSBY_TIMINGS, make_passby
from hriml.qsr.qtc import QTCChain
from hriml.training.qtc_hmm_task import QTCSettings, passby_chain

RATE = 10.0
DATA = Path(__file__).parent / "data" / "pedestrians"


def _grid(t0: float, t1: float) -> np.ndarray:
    return np.arange(round(t0 * RATE), round(t1 * RATE) + 1) / RATE


def _walk(person: int, t: np.ndarray, start, velocity) -> Trajectory:
    """A straight walk at constant velocity, on the grid, with its exact velocity."""
    v = np.tile(np.asarray(velocity, float), (len(t), 1))
    return Trajectory(person=person, t=t, xy=np.asarray(start, float) + (t - t[0])[:, None] * v, velocity=v)


def _legs(person: int, t: np.ndarray, start, legs) -> Trajectory:
    """Piecewise-constant velocities: ``legs`` = [(until_s, (vx, vy)), ...]; a leg's velocity holds up to and at
    its ``until_s``, the next one after it."""
    v = np.zeros((len(t), 2))
    lo = -np.inf
    for until, vel in legs:
        v[(t > lo) & (t <= until + 1e-9)] = vel
        lo = until + 1e-9
    xy = np.asarray(start, float) + np.concatenate([[[0.0, 0.0]], np.cumsum(v[1:] * np.diff(t)[:, None], axis=0)])
    return Trajectory(person=person, t=t, xy=xy, velocity=v)


def _one(encounters) -> Encounter:
    assert len(encounters) == 1, [(e.person_k, e.person_l, e.t_closest) for e in encounters]
    return encounters[0]


@pytest.mark.parametrize("offset, side", [(-0.5, "left"), (0.5, "right")])
def test_head_on_pass_closed_form(offset, side):
    # k along +x from x=-5, l along -x from x=5, 1.25 m/s each: level at t=4 s, distance |offset|
    t = _grid(0, 8)
    k, l = _walk(1, t, (-5, 0), (1.25, 0)), _walk(2, t, (5, offset), (-1.25, 0))  # noqa: E741
    e = _one(extract_encounters({1: k, 2: l}, RATE, scene="corridor"))
    assert (e.person_k, e.person_l, e.scene) == (1, 2, "corridor")
    assert e.t_closest == pytest.approx(4.0) and e.min_distance == pytest.approx(0.5)
    assert e.direction == "opposite" and e.angle_deg == pytest.approx(180.0)
    # l below k's line of walking (offset < 0) is on k's right: k passes it as when stepping to its left
    assert e.side == side
    # never on a collision course: the predicted miss distance is 0.5 m throughout
    assert e.timing == "none" and np.isnan(e.lead_s)
    np.testing.assert_allclose(e.t, t)  # the 5 s window reaches past both ends of the 8 s run
    assert e.labels == {"side": side, "timing": "none", "kind": "human_human", "class": f"{side}_none"}


def test_window_clips_the_encounter():
    t = _grid(0, 20)
    k, l = _walk(1, t, (-12, 0), (1.2, 0)), _walk(2, t, (12, 0.8), (-1.2, 0))  # noqa: E741 -- level at t=10
    e = _one(extract_encounters({1: k, 2: l}, RATE, window_s=3.0))
    np.testing.assert_allclose(e.t, _grid(7, 13))


@pytest.mark.parametrize("case", ["side_by_side", "too_far", "starts_closest", "shallow"])
def test_no_encounter(case):
    t = _grid(0, 8)
    k = _walk(1, t, (-5, 0), (1.25, 0))
    l = {  # noqa: E741
        "side_by_side": _walk(2, t, (-5, 1.0), (1.25, 0)),  # constant 1 m apart
        "too_far": _walk(2, t, (5, 2.5), (-1.25, 0)),  # closest 2.5 m
        "starts_closest": _walk(2, t, (-5, 0.5), (-1.25, 0)),  # apart from the first sample on
        "shallow": _walk(2, t, (-4.0, 0.9), (1.0, 0)),  # distance 1.35 -> 0.9 -> 1.1: no 1 m approach
    }[case]
    assert extract_encounters({1: k, 2: l}, RATE) == []


def test_max_distance_and_approach_are_parameters():
    t = _grid(0, 8)
    k, l = _walk(1, t, (-5, 0), (1.25, 0)), _walk(2, t, (5, 2.5), (-1.25, 0))  # noqa: E741
    assert _one(extract_encounters({1: k, 2: l}, RATE, max_distance_m=3.0)).min_distance == pytest.approx(2.5)
    # distance 10.3 m at both ends: an approach of 8 m is there, one of 9 m is not
    assert len(extract_encounters({1: k, 2: l}, RATE, max_distance_m=3.0, approach_m=7.5)) == 1
    assert extract_encounters({1: k, 2: l}, RATE, max_distance_m=3.0, approach_m=8.0) == []


def test_meeting_twice_gives_two_encounters_with_their_own_sides():
    # k stands at the origin; l walks past it along y=-0.5 to +x (t=0-8 s), then back (8-16 s)
    t = _grid(0, 16)
    k = _walk(1, t, (0, 0), (0, 0))
    l = _legs(2, t, (-6, -0.5), [(8.0, (1.5, 0)), (16.0, (-1.5, 0))])  # noqa: E741
    first, second = extract_encounters({1: k, 2: l}, RATE)
    assert first.t_closest == pytest.approx(4.0) and second.t_closest == pytest.approx(12.0)
    assert first.direction == second.direction == "standing" and np.isnan(first.angle_deg)
    # relative to l, k moves -x with l on its left (-y) first: k passes it on the right; then the reverse
    assert (first.side, second.side) == ("right", "left")


def test_overtaking_and_crossing():
    t = _grid(0, 9)
    k = _walk(1, t, (0, 0), (1.5, 0))
    slow = _walk(2, t, (3.2, 0.6), (0.7, 0))  # k catches up at t = 4 s with the slow one on its left
    e = _one(extract_encounters({1: k, 2: slow}, RATE))
    assert e.direction == "same" and e.angle_deg == pytest.approx(0.0)
    assert e.t_closest == pytest.approx(4.0) and e.min_distance == pytest.approx(0.6) and e.side == "right"
    across = _walk(3, t, (6.5, -6.75), (0, 1.5))  # crosses k's line at x = 6.5 at t = 4.5 s, k is there at 4.33
    e = _one(extract_encounters({1: k, 3: across}, RATE))
    assert e.direction == "crossing" and e.angle_deg == pytest.approx(90.0)


@pytest.mark.parametrize("t_on, timing", [(2.4, "early"), (3.0, "mid"), (3.5, "late")])
def test_lead_of_a_sidestep_closed_form(t_on, timing):
    # head-on on one line (a collision course) until t_on, then l steps to its left (-y) at 0.4 m/s: from then
    # on the predicted miss distance is the final one, so the onset is t_on exactly
    t = _grid(0, 10)
    k = _walk(1, t, (-6, 0), (1.2, 0))
    l = _legs(2, t, (6, 0), [(t_on, (-1.2, 0)), (10.0, (-1.2, -0.4))])  # noqa: E741
    r = np.column_stack([12 - 2.4 * t, -0.4 * np.clip(t - t_on, 0, None)])
    t_c = t[np.argmin(np.hypot(r[:, 0], r[:, 1]))]
    e = _one(extract_encounters({1: k, 2: l}, RATE))
    assert e.t_closest == pytest.approx(t_c)
    assert e.side == "left" and e.lead_s == pytest.approx(t_c - t_on) and e.timing == timing


def _annotated(pb, person: int, xy: np.ndarray) -> Trajectory:
    """The generator's 50 Hz truth taken every 0.4 s (2.5 Hz, like the recordings) and resampled like them."""
    every = int(round(0.4 * pb.fps))
    return resample_trajectory(Trajectory(person=person, t=pb.t[::every], xy=xy[::every]), RATE)


def test_labels_of_the_generators_pass_bys():
    # the generator's labels are known by construction: side exactly, timing from its onset (500 ms apart)
    hits, leads = 0, []
    for side in PASSBY_SIDES:
        for timing in PASSBY_TIMINGS:
            for seed in range(4):
                pb = make_passby(side, timing, seed, jitter_m=0.0)
                e = _one(extract_encounters({1: _annotated(pb, 1, pb.k), 2: _annotated(pb, 2, pb.l)}, RATE))
                assert e.direction == "opposite" and e.side == side
                assert e.t_closest == pytest.approx(pb.t_closest, abs=0.1)
                hits += e.timing == timing
                leads.append(e.lead_s - (pb.t_closest - (pb.onset_k + pb.onset_l) / 2))
    assert hits >= 0.9 * 24
    assert np.abs(leads).max() < 0.3


def test_real_encounters_agree_with_the_raw_annotations():
    # closest annotated frame and side recomputed from the file's rows (central differences), not the resampling
    n = 0
    for path in sorted(DATA.glob("*.txt")):
        rec = read_eth_ucy(path)
        for e in read_encounters(path):
            a, b = rec.trajectories[e.person_k], rec.trajectories[e.person_l]
            common, ia, ib = np.intersect1d(a.frames, b.frames, return_indices=True)
            ok = (ia > 0) & (ia < len(a) - 1) & (ib > 0) & (ib < len(b) - 1)
            d = np.hypot(*(b.xy[ib] - a.xy[ia]).T)
            i = int(np.argmin(d))
            if not ok[i] or d[i] > 2.0:
                continue  # the two are not annotated at the same instants (ETH's shifted phases)
            assert abs(e.t_closest - a.t[ia[i]]) <= 0.4 + 1e-9 and e.min_distance <= d[i] + 1e-9
            va = (a.xy[ia[i] + 1] - a.xy[ia[i] - 1]) / (a.t[ia[i] + 1] - a.t[ia[i] - 1])
            vb = (b.xy[ib[i] + 1] - b.xy[ib[i] - 1]) / (b.t[ib[i] + 1] - b.t[ib[i] - 1])
            rel, r = vb - va, b.xy[ib[i]] - a.xy[ia[i]]
            assert e.side == ("left" if rel[0] * r[1] - rel[1] * r[0] > 0 else "right")
            n += 1
    assert n >= 15


# ---------------------------------------------------------------------------------------------------------
# Chains and the rule baseline
# ---------------------------------------------------------------------------------------------------------


def _chain(states, stamps) -> QTCChain:
    n = len(states)
    return QTCChain(states=np.array(states, dtype=np.int8), timestamps=np.array(stamps, float), variant="qtcc",
                    is_b=np.zeros(n, bool), inserted=np.zeros(n, bool))


def test_side_vote_counts_side_symbols_up_to_the_closest_point():
    chain = _chain([[-1, -1, -1, -1], [-1, -1, -1, 0], [0, 0, 0, 0], [1, 1, 1, 1], [1, 1, 1, 1]], [1, 2, 3, 4, 5])
    assert side_vote(chain, 2.0) == "left"  # -3
    assert side_vote(chain, 4.0) == "left"  # -3 + 2
    assert side_vote(chain, 5.0) == "right"  # -3 + 4
    assert side_vote(_chain([[0, 0, -1, 1], [0, 0, 0, 0]], [1, 2]), 2.0) == "none"
    assert side_vote(chain, 0.5) == "none" and side_vote(None, 3.0) == "none"


def test_side_vote_refuses_qtcb():
    chain = QTCChain(states=np.zeros((2, 2), np.int8), timestamps=np.arange(2.0), variant="qtcb",
                     is_b=np.ones(2, bool), inserted=np.zeros(2, bool))
    with pytest.raises(ValueError, match="no side symbols"):
        side_vote(chain, 1.0)


@pytest.mark.parametrize("offset, side", [(-0.5, "left"), (0.5, "right")])
def test_annotated_chain_of_a_head_on_pass(offset, side):
    # both walk straight: until they are level each approaches the other and moves to the side of its line to
    # the other that makes c = d = '-' when l is on k's right (QTC_C's left), '+' otherwise; the step from level
    # runs along the perpendiculars of the double cross (a = b = 0); then both move away
    t = _grid(0, 8)
    k, l = _walk(1, t, (-5, 0), (1.25, 0)), _walk(2, t, (5, offset), (-1.25, 0))  # noqa: E741
    e = _one(extract_encounters({1: k, 2: l}, RATE))
    sign = -1 if side == "left" else 1
    raw = encounter_chain(e, quantisation_threshold=0.0, collapse=False, validate=False)
    before = raw.timestamps <= e.t_closest
    assert (raw.states[before] == [-1, -1, sign, sign]).all()
    np.testing.assert_array_equal(raw.states[~before][0], [0, 0, sign, sign])
    assert (raw.states[~before][1:] == [1, 1, sign, sign]).all()
    assert side_vote(encounter_chain(e), e.t_closest) == side


def test_tracked_chain_uses_the_tracks_on_the_window():
    t = _grid(0, 8)
    k, l = _walk(1, t, (-5, 0), (1.25, 0)), _walk(2, t, (5, -0.5), (-1.25, 0))  # noqa: E741
    e = _one(extract_encounters({1: k, 2: l}, RATE))
    # tracks at 20 Hz, shifted by one vector (QTC is translation invariant), l's track starting late
    tt = np.arange(0, 161) / 20.0
    shift = np.array([3.0, -7.0])
    tracks = {1: _walk(1, tt, np.array([-5, 0]) + shift, (1.25, 0)),
              2: _walk(2, tt[20:], np.array([5 - 1.25, -0.5]) + shift, (-1.25, 0))}
    tracked = encounter_chain(e, tracks, collapse=False, validate=False)
    annotated = encounter_chain(e, collapse=False, validate=False)
    assert tracked.timestamps[0] == pytest.approx(1.1)  # from the track's first time, 1 s, on
    np.testing.assert_array_equal(tracked.states, annotated.states[annotated.timestamps >= 1.1 - 1e-9])
    assert encounter_chain(e, {1: tracks[1]}) is None
    assert encounter_chain(e, {1: tracks[1], 2: _walk(2, np.array([8.0, 8.5]), (0, 0), (0, 0))}) is None


def test_to_passby_feeds_the_hmm_task_like_a_synthetic_pass_by():
    t = _grid(0, 10)
    k = _walk(1, t, (-6, 0), (1.2, 0))
    l = _legs(2, t, (6, 0), [(3.0, (-1.2, 0)), (10.0, (-1.2, -0.4))])  # noqa: E741
    e = _one(extract_encounters({1: k, 2: l}, RATE))
    pb = e.to_passby()
    assert pb.labels == {"side": "left", "timing": "mid", "kind": "human_human", "class": "left_mid"}
    assert pb.onset_k == pytest.approx(3.0) and pb.t_closest == e.t_closest and pb.fps == RATE
    np.testing.assert_array_equal(passby_chain(pb, QTCSettings(rate_hz=RATE)), encounter_chain(e).indices())
    assert set(ONSET_LEAD_S) == set(PASSBY_TIMINGS)


def test_bad_input():
    t = _grid(0, 2)
    good = _walk(1, t, (0, 0), (1, 0))
    off_grid = Trajectory(person=2, t=t + 0.03, xy=good.xy, velocity=good.velocity)
    with pytest.raises(ValueError, match="person 2's times are not on the grid"):
        extract_encounters({1: good, 2: off_grid}, RATE)
    with pytest.raises(ValueError, match="person 3 has no velocities"):
        extract_encounters({1: good, 3: Trajectory(person=3, t=t, xy=good.xy)}, RATE)
    with pytest.raises(ValueError, match="max_distance_m must be a finite number > 0"):
        extract_encounters({1: good}, RATE, max_distance_m=-1)
    with pytest.raises(ValueError, match="rate_hz must be a finite number > 0"):
        extract_encounters({1: good}, float("nan"))
