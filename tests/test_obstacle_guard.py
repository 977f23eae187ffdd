"""Bad perception never steers the robot into a person (issue 17, "Bad input"): the obstacle memory holds missing
joints and dropped people, and stale perception stops the robot.

Property used: with a person standing still, a gap in perception (NaN joints, the person dropped) must change
nothing — the robot's path equals the one with every frame — while the same gap without the memory lets the
attraction pull the tool toward the person (so the property can fail)."""

from __future__ import annotations

import numpy as np
import pytest

from hriml.robot.filters import FirstOrderFilter
from hriml.robot.obstacles import ObstacleMemory
from hriml.robot.ur5 import ik_position
from hriml.sim.multihuman import FILTER_ALPHA, HOME_Q, PICK, PLACE, Percept, SimulatedUR5, run_task


def test_memory_holds_missing_joints_and_dropped_people_for_hold_s():
    mem = ObstacleMemory(hold_s=1.0, max_age_s=0.3)
    a = np.arange(2 * 4 * 3, dtype=float).reshape(2, 4, 3)
    mem.update(0.0, a, ids=[7, 9])
    b = a[:1].copy()
    b[0, 2] = np.nan  # person 7 loses joint 2, person 9 is dropped
    mem.update(0.5, b + 100.0, ids=[7])
    held = mem.obstacles(0.6)
    assert held.shape == (2, 4, 3)
    np.testing.assert_array_equal(held[0, [0, 1, 3]], a[0, [0, 1, 3]] + 100.0)  # the newest sightings
    np.testing.assert_array_equal(held[0, 2], a[0, 2])  # the missing joint where it was last seen
    np.testing.assert_array_equal(held[1], a[1])  # the dropped person where it was last seen
    assert not mem.stale(0.6) and mem.stale(0.81)
    late = mem.obstacles(1.2)  # 1.2 s after the first frame: joint 2 of 7 and all of 9 are forgotten
    assert late.shape == (1, 4, 3) and np.isnan(late[0, 2]).all() and np.isfinite(late[0, [0, 1, 3]]).all()
    assert mem.obstacles(1.6).shape == (0, 4, 3)


def test_memory_refuses_bad_frames():
    mem = ObstacleMemory()
    with pytest.raises(ValueError, match=r"joints expected \(P, J, 3\)"):
        mem.update(0.0, np.zeros((4, 3)))
    with pytest.raises(ValueError, match="infinite"):
        mem.update(0.0, np.full((1, 4, 3), np.inf))
    with pytest.raises(ValueError, match="distinct track ids"):
        mem.update(0.0, np.zeros((2, 4, 3)), ids=[1, 1])
    assert mem.stale(0.0)  # no frame yet: stale


Q0 = ik_position(PICK, q_ref=HOME_Q)  # the tool at PICK, elbow up


def _wall() -> np.ndarray:
    """17 joints on a 6 cm ring (and its centre) across the straight line from PICK to PLACE, 40 % of the way: a
    person standing in the way."""
    u = (PLACE - PICK) / np.linalg.norm(PLACE - PICK)
    v1 = np.cross(u, [0.0, 0.0, 1.0])
    v1 /= np.linalg.norm(v1)
    v2 = np.cross(u, v1)
    c = PICK + 0.4 * (PLACE - PICK)
    th = np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False)
    return np.vstack([c, c + 0.06 * (np.cos(th)[:, None] * v1 + np.sin(th)[:, None] * v2)])


def _drive(frames_at, memory: bool, steps: int = 80):
    """The seed's chain (with the filter) from PICK toward PLACE past the person of ``_wall``; perception at
    10 Hz from ``frames_at(k, person)``; the tool's distance to the person's nearest joint after each step."""
    person = _wall()
    robot = SimulatedUR5(q0=Q0, filter=FirstOrderFilter(alpha=FILTER_ALPHA))
    mem, last, dist = ObstacleMemory(hold_s=1.0, max_age_s=0.3), None, []
    for k in range(steps):
        if k % 5 == 0:
            last = frames_at(k, person)
            mem.update(k * 0.02, last)
        people = mem.obstacles(k * 0.02) if memory else last
        ee = robot.step(PLACE, people)
        dist.append(np.linalg.norm(person - ee, axis=1).min())
    return np.array(dist)


GAP = range(50, 75)  # 0.5 s of bad frames, from 1 s on


def _every_frame(k, person):
    return person[None]


def _all_nan(k, person):  # the person's row is there, every joint NaN
    return np.full((1, 17, 3), np.nan) if k in GAP else person[None]


def _some_nan(k, person):  # twelve joints missing
    p = person[None].copy()
    if k in GAP:
        p[0, :12] = np.nan
    return p


def _dropped(k, person):  # the person is not in the frame at all
    return np.zeros((0, 17, 3)) if k in GAP else person[None]


@pytest.mark.parametrize("gap", [_all_nan, _some_nan, _dropped])
def test_a_gap_in_perception_never_moves_the_robot_toward_a_still_person(gap):
    full = _drive(_every_frame, memory=True)
    assert full[GAP[0]] < 0.30  # the person repels the tool when the gap starts
    np.testing.assert_allclose(_drive(gap, memory=True), full, atol=1e-12)  # held: nothing changes
    if gap is not _some_nan:  # without the memory, the tool heads for the person (the test can fail)
        blind = _drive(gap, memory=False)
        assert blind[GAP[-1] + 1] < full[GAP[-1] + 1] - 0.03


def test_stale_perception_stops_the_robot():
    class Freezes:  # good frames until 1 s, then the same old frame over and over
        def __call__(self, t, truth):
            stamp = min(t, 1.0)
            return Percept(truth, np.zeros(len(truth), bool), ids=np.arange(len(truth)), stamp=stamp)

    res = run_task("safety_dynamic", seed=0, n_trajectories=5, max_time_s=4.0, perception=Freezes(), max_age_s=0.3)
    ee = res.ee_path
    assert res.metrics["stopped_steps"] > 0
    moved = np.linalg.norm(np.diff(ee, axis=0), axis=1)
    assert moved[:50].max() > 1e-3  # it was moving before the frames froze
    # stale after 1.3 s; braking from <= 1.5 rad/s at 3 rad/s^2 takes <= 0.5 s: standing still from 1.9 s on
    assert moved[95:].max() < 1e-9
    fresh = run_task("safety_dynamic", seed=0, n_trajectories=5, max_time_s=4.0,
                     perception=lambda t, truth: Percept(truth, np.zeros(len(truth), bool)))
    assert fresh.metrics["stopped_steps"] == 0


def test_no_frame_at_all_is_stale_too():
    res = run_task("safety_static", seed=0, n_trajectories=5, max_time_s=2.0, perception=lambda t, truth: None)
    assert res.metrics["stopped_steps"] == len(res.ee_path)  # never a frame: the robot never moves
    assert np.ptp(res.ee_path, axis=0).max() < 1e-12
