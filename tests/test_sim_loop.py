"""The per-tick loop (hriml.sim.loop) against closed forms: a point moving at constant velocity, seen with a
fixed lag; and the scenarios' metrics against their definitions (Eq. 12, reaction times)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hriml.runtime.baselines import make_baseline
from hriml.sensing import Observation
from hriml.sim.loop import StageTimes, reference_stream, tick_times
from hriml.sim.scenarios import DangerZone, HandFollowing, check_predictor, make_zone
from hriml.sim.zones import RadiusZone, SpeedSeparationZone
from hriml.skeleton import UPPER8

J = UPPER8.n_joints
WRIST = UPPER8.index("r_wrist")
V = np.array([0.2, -0.1, 0.05])  # m/s
X0 = np.array([0.1, 1.2, 1.0])


def linear_observation(fps=15.0, duration=6.0, lag=0.1, drop=()):
    """Every joint at X0 + V t (+ a per-joint offset), captured exactly every 1/fps, arriving ``lag`` later."""
    cap = np.arange(0.0, duration, 1.0 / fps)
    keep = np.ones(len(cap), dtype=bool)
    for a, b in drop:
        keep &= ~((cap > a) & (cap < b))
    cap = cap[keep]
    offsets = np.linspace(-0.3, 0.3, J)[:, None] * np.array([1.0, 0.0, 0.5])
    joints = (X0 + V * cap[:, None])[:, None, :] + offsets[None]
    return Observation(capture_t=cap, arrival_t=cap + lag, joints=joints.astype(np.float32),
                       confidence=np.ones((len(cap), J), np.float32), truth=joints.astype(np.float32),
                       layout="UPPER8")


def test_tick_times():
    t = tick_times(0.0, 1.0, 50.0)
    assert len(t) == 51 and t[0] == 0.0 and t[-1] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="control_hz"):
        tick_times(0.0, 1.0, 0.0)


def test_zero_velocity_follows_the_newest_arrived_frame():
    obs = linear_observation(lag=0.1)
    ticks = tick_times(0.0, 6.0, 50.0)
    zv = make_baseline("zero_velocity", layout="UPPER8", fps=15.0, t_out=15)
    ref = reference_stream(obs, zv, ticks, WRIST, lead_s=0.3, online={"max_age_s": 0.35})
    arrived = np.searchsorted(obs.arrival_t, ticks, side="right") - 1  # newest frame arrived by each tick
    ok = arrived >= 0
    np.testing.assert_array_equal(ref.ok, ok)
    expect = obs.joints[arrived[ok], WRIST]
    np.testing.assert_allclose(ref.position[ok], expect, atol=1e-6)  # zero velocity: the lagged estimate
    assert np.isnan(ref.position[~ok]).all() and ref.n_held == 0
    # the measured velocity is the true one (exact for linear motion)
    np.testing.assert_allclose(ref.velocity[arrived >= 5], np.broadcast_to(V, (int((arrived >= 5).sum()), 3)),
                               atol=1e-5)


def test_constant_velocity_with_a_lead_compensates_the_lag_exactly():
    obs = linear_observation(lag=0.12)
    ticks = tick_times(0.0, 6.0, 50.0)
    cv = make_baseline("constant_velocity", layout="UPPER8", fps=15.0, t_out=15, fit_frames=3)
    lead = 0.3
    ref = reference_stream(obs, cv, ticks, WRIST, lead_s=lead, online={"max_age_s": 0.35})
    ok = ref.ok
    assert ok[ticks > 0.5].all()
    truth_ahead = obs.joints[0, WRIST] + V * (ticks[ok] + lead)[:, None]  # the joint lead_s after each tick
    np.testing.assert_allclose(ref.position[ok], truth_ahead, atol=1e-5)


def test_a_gap_in_the_stream_holds_the_last_reference_and_is_counted():
    obs = linear_observation(lag=0.1, drop=[(3.0, 3.6)])  # 0.6 s without frames: stale after max_age_s
    ticks = tick_times(0.0, 6.0, 50.0)
    zv = make_baseline("zero_velocity", layout="UPPER8", fps=15.0, t_out=15)
    ref = reference_stream(obs, zv, ticks, WRIST, lead_s=0.0, online={"max_age_s": 0.2})
    held = (ticks > 3.0 + 0.1 + 0.2) & (ticks < 3.6 + 0.1)
    assert ref.n_held == int((~ref.ok & (ticks > 0.2)).sum()) > 0
    assert not ref.ok[held].any()
    i = np.flatnonzero(held)
    np.testing.assert_allclose(ref.position[i], ref.position[i[0] - 1][None].repeat(len(i), 0))
    assert "older than" in ref.first_error or "old" in ref.first_error


def test_a_refusing_model_falls_back_to_the_newest_measurement():
    obs = linear_observation(lag=0.1)
    head = UPPER8.index("head")
    gone = (obs.capture_t > 3.0) & (obs.capture_t < 3.5)  # the head lost for 0.5 s: windows are refused
    obs.joints[gone, head] = np.nan
    obs.confidence[gone, head] = 0.0
    ticks = tick_times(0.0, 6.0, 50.0)
    cv = make_baseline("constant_velocity", layout="UPPER8", fps=15.0, t_out=15, fit_frames=10)
    ref = reference_stream(obs, cv, ticks, WRIST, lead_s=0.3, online={"max_age_s": 0.35, "max_missing_joint_s": 0.25})
    assert ref.n_fallback > 0 and ref.n_held == 0 and "head" in ref.first_error
    fb = ~ref.ok & (ticks > 1.0)
    arrived = np.searchsorted(obs.arrival_t, ticks[fb], side="right") - 1
    np.testing.assert_allclose(ref.position[fb], obs.joints[arrived, WRIST], atol=1e-6)  # the current estimate


def test_stage_times_real_time_factor():
    st = StageTimes(sim_s=60.0, truth_s=0.1, sensing_s=0.1, prediction_s=0.3, control_s=0.1, n_frames=840,
                    n_ticks=3000)
    assert st.wall_s == pytest.approx(0.6) and st.real_time_factor == pytest.approx(100.0)
    d = st.as_dict()
    assert d["prediction_us_per_tick"] == pytest.approx(100.0)


# --- scenarios --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def baselines():
    return {"zero_velocity": make_baseline("zero_velocity", layout="UPPER8", fps=15.0, t_out=15),
            "constant_velocity": make_baseline("constant_velocity", layout="UPPER8", fps=15.0, t_out=15,
                                               fit_frames=3)}


def test_hand_following_metrics_follow_eq12(baselines):
    scn = HandFollowing(duration_s=6.0, repetitions=2, speeds={"medium": 0.3})
    recs = scn.run(baselines, trace_reps=2)
    assert len(recs) == 2 * 2 and {r.predictor for r in recs} == set(baselines)
    for r in recs:
        m, tr = r.metrics, r.trace
        # Eq. 12: the overall RMSE is the root of the summed squared per-axis errors
        assert m["rmse"] == pytest.approx(math.sqrt(m["rmse_x"] ** 2 + m["rmse_y"] ** 2 + m["rmse_z"] ** 2))
        mv = tr["t"] >= tr["t_move"]
        err = tr["ee"][mv] - tr["hand"][mv]
        assert m["rmse"] == pytest.approx(float(np.sqrt((err ** 2).sum(1).mean())))
        assert 0.005 < m["rmse"] < 0.5
        assert r.times.real_time_factor > 1 and r.times.n_frames > 70
    # paired: both predictors of a repetition see the same frames (same count) and the same true hand
    a, b = recs[0], recs[1]
    assert a.rep == b.rep and a.times.n_frames == b.times.n_frames
    np.testing.assert_array_equal(a.trace["hand"], b.trace["hand"])
    # different repetitions draw different noise
    assert recs[0].metrics["rmse"] != recs[2].metrics["rmse"]


def test_danger_zone_reaction_times(baselines):
    scn = DangerZone(part="enter", planes=["XY"], repetitions=1)
    rec = {r.predictor: r for r in scn.run(baselines)}
    zv = rec["zero_velocity"].metrics
    # the true hand crosses 30 cm after (d_far - 0.3) / speed plus the UR5's acceleration ramp
    t_lin = (scn.d_far - 0.30) / scn.speed + 0.5 * scn.speed / scn.accel
    assert zv["true_time"] == pytest.approx(t_lin, abs=0.03)
    assert zv["reacted"] and zv["delay"] == pytest.approx(zv["reaction_time"] - zv["true_time"])
    tr = rec["zero_velocity"].trace
    i = np.searchsorted(tr["t"], tr["t_react"])
    assert tr["distance"][i] < 0.30 <= tr["distance"][i - 1]  # the first tick the estimate is inside
    # a prediction 0.3 s ahead of a hand approaching at 0.15 m/s reacts earlier than the lagged estimate
    assert rec["constant_velocity"].metrics["reaction_time"] < zv["reaction_time"]


def test_danger_zone_exit_starts_inside(baselines):
    scn = DangerZone(part="exit", planes=["XYZ"], repetitions=1)
    zv = {r.predictor: r for r in scn.run(baselines)}["zero_velocity"].metrics
    t_lin = (0.30 - scn.d_near) / scn.speed + 0.5 * scn.speed / scn.accel
    assert zv["true_time"] == pytest.approx(t_lin, abs=0.03)
    assert zv["reacted"] and zv["early_events"] == 0


def test_zone_config():
    z = make_zone({"rule": "radius", "radius": {"radius": 0.3}})
    assert isinstance(z, RadiusZone) and z.radius == 0.3 and z.protective_distance(1.0, 1.0) == 0.3
    z = make_zone({"rule": "radius", "radius": 0.25})
    assert isinstance(z, RadiusZone) and z.radius == 0.25
    z = make_zone({"rule": "iso15066", "radius": {"radius": 0.3}, "iso15066": {"T_r": 0.2, "T_s": 0.4, "C": 0.1}})
    assert isinstance(z, SpeedSeparationZone) and (z.T_r, z.T_s, z.C) == (0.2, 0.4, 0.1)
    with pytest.raises(ValueError, match="zone rule 'circle'"):
        make_zone({"rule": "circle"})
    with pytest.raises(ValueError, match="zone.iso15066"):
        make_zone({"rule": "iso15066", "iso15066": {"T_rr": 0.1}})


def test_predictors_that_do_not_fit_the_scenario_are_refused():
    inh = make_baseline("zero_velocity", layout="INHARD17", fps=15.0, t_out=15)
    with pytest.raises(ValueError, match=r"layout INHARD17 does not match the scenario's UPPER8"):
        check_predictor("m", inh, "UPPER8", 15.0, 0.3, 0.35)
    fast = make_baseline("zero_velocity", layout="UPPER8", fps=30.0, t_out=30)
    with pytest.raises(ValueError, match=r"runs at 30 FPS but the scenario streams at 15 FPS"):
        check_predictor("m", fast, "UPPER8", 15.0, 0.3, 0.35)
    short = make_baseline("zero_velocity", layout="UPPER8", fps=15.0, t_out=5)
    with pytest.raises(ValueError, match=r"forecasts 0.333 s ahead but the scenario needs 0.650 s"):
        check_predictor("m", short, "UPPER8", 15.0, 0.3, 0.35)


def test_bad_scenario_settings():
    with pytest.raises(ValueError, match="part"):
        DangerZone(part="inside")
    with pytest.raises(ValueError, match="planes"):
        DangerZone(planes=["XW"])
    with pytest.raises(ValueError, match="speeds.medium"):
        HandFollowing(speeds={"medium": 1.5})
    with pytest.raises(ValueError, match="scenario.rig.detector"):
        HandFollowing(rig={"detector": {"fps": 15}})
