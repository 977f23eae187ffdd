"""The multi-human tasks of seed 002 (hriml.sim.multihuman): the people's scripts against the minimum-jerk
closed form, the simulated UR5 within its limits, and the team metrics' definitions on short trials."""

from __future__ import annotations

import numpy as np
import pytest

from hriml.robot.mpc import JointMPC, MPCConfig
from hriml.sim.multihuman import HANDOVER, PICK, PLACE, HandScript, SimulatedUR5, run_task


def test_hand_script_follows_minimum_jerk_and_reports_activity():
    h = HandScript("op", "operator", rest=np.array([0.8, 0.15, 0.15]), reach_points=np.array([HANDOVER]))
    t1 = h.schedule(1.0, HANDOVER, 2.0)
    assert t1 == 3.0 and h.free_at == 3.0
    np.testing.assert_allclose(h.hand(0.5), h.rest)
    np.testing.assert_allclose(h.hand(2.0), 0.5 * (h.rest + HANDOVER))  # min-jerk: halfway at half time
    s = 0.25  # x(s) = 10 s^3 - 15 s^4 + 6 s^5 (Flash & Hogan)
    np.testing.assert_allclose(h.hand(1.5), h.rest + (HANDOVER - h.rest) * (10 * s**3 - 15 * s**4 + 6 * s**5))
    np.testing.assert_allclose(h.hand(5.0), HANDOVER)
    assert h.busy(2.0) and not h.busy(0.5) and not h.busy(3.5)
    h.hold(3.0, 10.0, active=False)
    assert not h.busy(5.0)
    h.interrupt(4.0)
    assert h.free_at == 4.0
    pose = h.poses(2.0)
    assert pose.shape == (17, 3) and np.allclose(pose[7], h.hand(2.0), atol=1e-5)  # INHARD17 r_wrist


def test_simulated_ur5_reaches_a_free_goal_within_its_limits():
    r = SimulatedUR5()
    for _ in range(600):
        ee = r.step(PLACE, None)
        assert np.abs(r.qdot).max() <= 1.5 + 1e-6
    assert np.linalg.norm(ee - PLACE) < 0.02
    assert r.n_not_converged == 0


def test_a_solver_that_does_not_converge_never_sends_its_command():
    mpc = JointMPC(MPCConfig(max_outer=1, max_inner=1))
    r = SimulatedUR5(mpc=mpc)
    for _ in range(50):
        r.step(PICK, None)
    assert r.n_not_converged > 0  # each refused step braked instead (safe_stop)
    assert np.abs(r.qdot).max() <= 1.5 + 1e-6


def test_team_metrics_follow_their_definitions():
    auto = run_task("autonomous", seed=0, n_blocks=1, max_time_s=60.0).metrics
    assert auto["effectiveness"] == 1.0 and auto["r_idle"] == 0.0  # the robot never waits for anybody
    # a non-operator is active only while interfering: C-ACT equals I-DEL (seed §5.6.4, case 1)
    assert auto["c_act"] == pytest.approx(auto["i_del"])
    assert auto["h_idle"] == pytest.approx(1.0 - auto["i_del"])
    multi = run_task("multi_operator", seed=0, n_blocks=2, max_time_s=80.0).metrics
    assert multi["effectiveness"] == 1.0 and multi["i_del"] == 0.0  # every person is an operator
    assert 0.0 < multi["r_idle"] < 1.0  # the robot waits for the task points
    for m in (auto, multi):
        assert 0.0 <= m["h_idle"] <= 1.0 and m["c_act"] <= 1.0 - m["r_idle"] + 1e-12
        assert m["efficiency_s"] == pytest.approx(m["duration_s"])


def test_safety_trial_counts_trajectories():
    m = run_task("safety_static", seed=0, n_trajectories=3, max_time_s=80.0).metrics
    assert m["trajectories"] == 3 and 0.0 <= m["safety_rate"] <= 1.0
    assert m["timeouts"] + m["contacts_5cm"] >= round(3 * (1 - m["safety_rate"]))
    assert m["closest_m"] > 0.0


def test_unknown_task():
    with pytest.raises(ValueError, match="task 'dance'"):
        run_task("dance")
