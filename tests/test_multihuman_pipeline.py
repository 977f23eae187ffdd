"""The whole Fig. 7 pipeline in the multi-human tasks (issue 17 item 2): Eq. 23's filter between the IK and the MPC,
the MPC preset by name, the crossing stress script, and the bench's aggregation rules."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hriml.bench.multihuman import summarise
from hriml.robot.filters import FirstOrderFilter
from hriml.sim import multihuman as mh


def test_eq23_filters_the_ik_reference_before_the_mpc():
    a = mh.FILTER_ALPHA
    assert a == pytest.approx(np.exp(-1.0 / 3.0))  # the seed's T_s = 1, tau = 3 (§5.5)
    robot = mh.SimulatedUR5(filter=FirstOrderFilter(alpha=a))
    prev = robot.q.copy()  # the filter starts from the robot's joints
    for _ in range(20):
        robot.step(mh.PLACE, None)
        np.testing.assert_allclose(robot.q_ref, a * prev + (1.0 - a) * robot.q_ref_raw, atol=1e-12)  # Eq. 23
        prev = robot.q_ref.copy()
    assert np.abs(robot.q_ref - robot.q_ref_raw).max() > 1e-3  # it lags a moving reference
    bare = mh.SimulatedUR5(filter=None)
    bare.step(mh.PLACE, None)
    np.testing.assert_array_equal(bare.q_ref, bare.q_ref_raw)


def test_mpc_preset_by_name_and_a_clear_error_for_an_unknown_one():
    assert mh.mpc_config("seed") == mh.MPCConfig()
    with pytest.raises(ValueError, match=r"mpc preset 'fast': expected one of \['seed'"):
        mh.run_task("safety_static", mpc="fast")


def test_the_crossing_hands_swap_sides_at_the_same_time():
    people = mh._people("safety_crossing", 0, np.random.default_rng(0), 30.0)
    ts = np.arange(0.0, 30.0, 0.05)
    y = np.array([[p.hand(t)[1] for p in people] for t in ts])  # (T, 2)
    order = np.sign(y[:, 0] - y[:, 1])
    on_path = np.array([[abs(p.hand(t)[0] - mh.PICK[0]) < 0.12 for p in people] for t in ts]).all(axis=1)
    flips = np.flatnonzero((order[1:] != order[:-1]) & on_path[1:])
    assert len(flips) >= 2  # they pass each other above the path, more than once in 30 s
    mid_y = 0.5 * (mh.PICK[1] + mh.PLACE[1])
    assert np.all(np.abs(y[flips + 1] - mid_y).max(axis=1) < 0.1)  # near the path's middle


def test_summarise_means_shares_sums_counts_and_takes_the_extremes():
    runs = pd.DataFrame({"scenario": ["a", "a", "b"], "perception": ["t"] * 3, "filter": [True] * 3,
                         "safety_rate": [0.5, 1.0, 0.25], "contacts": [1, 2, 0], "sep_min_m": [0.1, -0.02, 0.3],
                         "v_near_max_mps": [0.4, 0.7, 0.1], "psd_share": [0.2, 0.4, 0.0]})
    s = summarise(runs).set_index("scenario")
    assert s.loc["a", "safety_rate"] == pytest.approx(0.75) and s.loc["a", "seeds"] == 2
    assert s.loc["a", "safety_rate_sd"] == pytest.approx(np.std([0.5, 1.0], ddof=1))
    assert s.loc["a", "contacts"] == 3 and s.loc["a", "sep_min_m"] == -0.02 and s.loc["a", "v_near_max_mps"] == 0.7
    assert s.loc["a", "psd_share"] == pytest.approx(0.3) and s.loc["b", "safety_rate_sd"] == 0.0
    runs["contact_pairs"] = ["forearm/spine-chest:1", "forearm/spine-chest:1;wrist1/head:1", float("nan")]
    s = summarise(runs).set_index("scenario")  # pairs summed over the seeds (NaN: a trial without contacts, read back)
    assert s.loc["a", "contact_pairs"] == "forearm/spine-chest:2;wrist1/head:1" and s.loc["b", "contact_pairs"] == ""


class _FixedTarget:
    """A target generator that always returns the same target (the potential field's output, for the IK's tests)."""

    def __init__(self, target):
        self.target = np.asarray(target, dtype=np.float64)

    def step(self, ee, goal, people=None):
        return self.target.copy()


def test_ik_branch_tells_the_eight_solutions_of_a_pose_apart():
    from hriml.robot.ur5 import fk, ik, ik_branch

    rng = np.random.default_rng(3)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 6)
        Q = ik(fk(q))
        branches = [ik_branch(x) for x in Q]
        assert len(set(branches)) == len(Q) >= 2
        assert ik_branch(q) in branches
    assert ik_branch(mh.HOME_Q) == (1, -1, -1)  # shoulder +, wrist -, elbow up (q3 < 0)


def test_the_ik_reference_stays_on_the_arms_branch_and_is_pulled_back_toward_the_tool():
    """The static trial at 10.5 s before the fix: the potential field's target (clamped to the 0.9 R shell) has its
    nearest IK solution on the other shoulder branch, 2.1 rad of joint 1 away; the loop sent it to the MPC and the
    arm swung round through the workspace. Now the reference stays on the arm's branch, on the segment from the tool
    toward the target."""
    from hriml.robot.ur5 import R_DOWN, fk, ik_branch, ik_position

    q0 = np.array([-0.21, -1.92, -1.28, 1.63, -1.57, 1.36])
    target = np.array([0.297, -0.519, 0.566])
    nearest = ik_position(target, q_ref=q0)  # what the loop used to send
    assert ik_branch(nearest) != ik_branch(q0) and np.abs(nearest - q0).max() > 2.0
    robot = mh.SimulatedUR5(q0=q0, targets=_FixedTarget(target), filter=None)
    ee = robot.ee
    robot.step(mh.PLACE, None)
    ref = robot.q_ref_raw
    assert ik_branch(ref) == ik_branch(q0)
    assert abs(ref[0] - q0[0]) < 1.0  # joint 1 does not swing round
    assert robot.n_unreachable == 1  # the target itself is out of the branch's reach
    T = fk(ref)
    np.testing.assert_allclose(T[:3, :3], R_DOWN, atol=1e-8)
    p = T[:3, 3]
    s = float((p - ee) @ (target - ee) / np.sum((target - ee) ** 2))
    assert 0.3 < s < 1.0  # pulled back part of the way, not kept at the tool
    np.testing.assert_allclose(p, ee + s * (target - ee), atol=1e-8)  # on the segment tool -> target
    free = mh.SimulatedUR5(targets=_FixedTarget(mh.PLACE), filter=None)  # a reachable target is the nearest IK
    free.step(mh.PLACE, None)
    np.testing.assert_allclose(free.q_ref_raw, ik_position(mh.PLACE, q_ref=mh.HOME_Q), atol=1e-12)
    assert free.n_unreachable == 0


def test_targets_below_the_table_top_are_lifted_to_the_clearance():
    from hriml.robot.ur5 import fk

    robot = mh.SimulatedUR5(targets=_FixedTarget([0.45, 0.10, -0.30]), filter=None)
    robot.step(mh.PLACE, None)
    assert fk(robot.q_ref_raw)[2, 3] == pytest.approx(mh.TABLE_CLEARANCE_M, abs=1e-9)
    np.testing.assert_allclose(fk(robot.q_ref_raw)[:2, 3], [0.45, 0.10], atol=1e-9)
