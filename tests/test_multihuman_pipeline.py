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
