"""Human-robot separation (issue 17 item 3): the segment-segment distance on closed-form cases and against a dense
sampling, the UR5's link capsules on its kinematics, and the safety monitor's separation, contacts, protective
separation distance and speeds on set-ups whose answers are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hriml.robot.collision import LINK_NAMES, LINK_RADII, capsule_distance, segment_distance, ur5_link_capsules
from hriml.robot.ur5 import fk, fk_all
from hriml.sensing.depth import body_capsules, capsule_names
from hriml.sim.separation import SafetyMonitor, pairs_text, parse_pairs
from hriml.sim.zones import SpeedSeparationZone

X, Y, Z = np.eye(3)


@pytest.mark.parametrize(
    ("p1", "q1", "p2", "q2", "dist", "s", "t"),
    [
        (-X, X, -Y + 2 * Z, Y + 2 * Z, 2.0, 0.5, 0.5),  # skew, perpendicular: the common normal's length
        (0 * X, 2 * X, X + Y, 3 * X + Y, 1.0, None, None),  # parallel, overlapping: the lines' distance
        (0 * X, X, 3 * X + 4 * Y, 5 * X + 4 * Y, math.hypot(2, 4), 1.0, 0.0),  # parallel, disjoint: end to end
        (0 * X, 2 * X, X - Y, X + Y, 0.0, 0.5, 0.5),  # crossing
        (0 * X, X, 3 * X, 5 * X, 2.0, 1.0, 0.0),  # collinear, disjoint
        (-Y, Y, 3 * X, 3 * X, 3.0, 0.5, 0.0),  # a point against a segment (projection inside)
        (2 * X + 2 * Y, 2 * X + 2 * Y, 0 * X, Y, math.sqrt(5), 0.0, 1.0),  # a point against a segment (nearest end)
        (X, X, 4 * X + 4 * Y, 4 * X + 4 * Y, 5.0, 0.0, 0.0),  # two points
        (0 * X, X, 2 * X + Y, 2 * X + Y + Z, math.sqrt(2), 1.0, 0.0),  # skew, both clamped at ends
    ],
)
def test_segment_distance_closed_form(p1, q1, p2, q2, dist, s, t):
    d, s_, t_ = segment_distance(p1, q1, p2, q2)
    assert float(d) == pytest.approx(dist, abs=1e-12)
    if s is not None:
        assert (float(s_), float(t_)) == pytest.approx((s, t), abs=1e-12)
    d2, _, _ = segment_distance(p2, q2, p1, q1)
    assert float(d2) == pytest.approx(dist, abs=1e-12)  # symmetric


def test_segment_distance_matches_dense_sampling_and_its_points_realise_it():
    rng = np.random.default_rng(0)
    p1, q1, p2, q2 = rng.normal(size=(4, 60, 3))
    q2[:10] = p2[:10] + 1e-3 * (q1[:10] - p1[:10])  # nearly parallel pairs too
    d, s, t = segment_distance(p1, q1, p2, q2)
    g = np.linspace(0.0, 1.0, 201)
    a = p1[:, None] + g[None, :, None] * (q1 - p1)[:, None]  # (60, 201, 3)
    b = p2[:, None] + g[None, :, None] * (q2 - p2)[:, None]
    brute = np.linalg.norm(a[:, :, None] - b[:, None], axis=-1).min(axis=(1, 2))
    step = np.maximum(np.linalg.norm(q1 - p1, axis=1), np.linalg.norm(q2 - p2, axis=1)) / 200
    assert np.all(d <= brute + 1e-12) and np.all(brute - d <= step)  # never above the sampled minimum, close to it
    gap = np.linalg.norm(p1 + s[:, None] * (q1 - p1) - p2 - t[:, None] * (q2 - p2), axis=1)
    np.testing.assert_allclose(gap, d, atol=1e-12)
    assert np.all((0 <= s) & (s <= 1) & (0 <= t) & (t <= 1))


def test_capsule_distance_subtracts_the_radii_and_goes_negative_inside():
    assert float(capsule_distance(-X, X, 0.1, -Y + Z, Y + Z, 0.2)) == pytest.approx(0.7)
    assert float(capsule_distance(-X, X, 0.6, -Y + Z, Y + Z, 0.6)) == pytest.approx(-0.2)


def test_ur5_link_capsules_follow_the_arm():
    q = np.array([0.3, -1.2, 1.4, -1.7, -1.571, 0.2])
    a, b, r = ur5_link_capsules(q)
    F = fk_all(q)
    assert a.shape == b.shape == (9, 3) and np.allclose(r, LINK_RADII)
    np.testing.assert_allclose(a[1:], b[:-1], atol=1e-12)  # one chain from the base to the tool
    np.testing.assert_allclose(b[-1], fk(q)[:3, 3], atol=1e-12)  # it ends at the flange (tool length 0)
    np.testing.assert_allclose(b[5], F[4, :3, 3], atol=1e-12)  # wrist 1 ends at the DH origin o_4
    lengths = np.linalg.norm(b - a, axis=1)  # the UR5's published link lengths and offsets
    np.testing.assert_allclose(lengths[:8], [0.089159, 0.13585, 0.425, 0.1197, 0.39225, 0.10915 - 0.01615, 0.09465,
                                             0.0823], atol=1e-9)


def _person_at(x: float) -> np.ndarray:
    """An INHARD17 pose collapsed onto one point at ``(x, 0, 0.3)``: every capsule a sphere of its radius there."""
    return np.tile([x, 0.0, 0.3], (1, 17, 1)).astype(np.float64)


def test_monitor_separation_contacts_and_protective_distance_on_a_static_arm():
    q = np.array([0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0])  # the arm straight up
    a, b, r = ur5_link_capsules(q)
    mon = SafetyMonitor(dt=0.02, near_m=0.3)
    _, _, body_r = body_capsules(_person_at(0.0), "INHARD17")
    outer_r = max(rr for rr, n in zip(body_r, capsule_names("INHARD17")) if n != "torso")  # the outermost sphere
    for x in (1.0, 0.5, 0.05, 0.5):
        mon.update(_person_at(x), [True], q)
    m = mon.metrics()
    # the nearest robot capsule to (x, 0, 0.3) is the vertical upper arm / base column near the z axis
    d_axis = min(float(capsule_distance(a[k], b[k], r[k], [0.05, 0, 0.3], [0.05, 0, 0.3], outer_r))
                 for k in range(9))
    assert m["sep_min_m"] == pytest.approx(d_axis, abs=1e-9) and d_axis < 0
    assert m["contacts"] == 1 and m["contact_s"] == pytest.approx(0.02)
    (pair, n), = parse_pairs(m["contact_pairs"]).items()  # which robot capsule met which body capsule
    link, part = pair.split("/")
    k = int(np.argmin([float(capsule_distance(a[j], b[j], r[j], [0.05, 0, 0.3], [0.05, 0, 0.3], outer_r))
                       for j in range(9)]))
    assert n == 1 and link == LINK_NAMES[k] and part in capsule_names("INHARD17")
    assert m["v_max_mps"] == 0.0 and m["v_near_max_mps"] == 0.0  # the arm never moved
    s_p = SpeedSeparationZone().protective_distance(0.0, 0.0)  # 1.6 m/s x 0.4 s + Z_d + Z_r = 0.70 m
    assert s_p == pytest.approx(0.70)
    seps = [float(capsule_distance(a, b, r, [x, 0, 0.3], [x, 0, 0.3], outer_r).min()) for x in (1.0, 0.5, 0.05, 0.5)]
    assert m["psd_s"] == pytest.approx(0.02 * sum(s < s_p for s in seps))
    assert m["near_s"] == pytest.approx(0.02 * sum(s < 0.3 for s in seps))


def test_monitor_speed_of_a_turning_arm_is_omega_times_radius():
    mon = SafetyMonitor(dt=0.01, near_m=10.0)
    omega = 1.0  # rad/s about joint 1 (the vertical base axis)
    q = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
    far = _person_at(0.0) + np.array([0.0, 0.0, 5.0])  # somebody far above: always "near" (10 m)
    for k in range(3):
        mon.update(far, [True], q + np.array([omega * 0.01 * k, 0, 0, 0, 0, 0]))
    a, b, _ = ur5_link_capsules(q)
    radius = np.hypot(np.r_[a[:, 0], b[:, 0]], np.r_[a[:, 1], b[:, 1]]).max()  # the farthest point from the axis
    chord = 2 * radius * math.sin(omega * 0.01 / 2) / 0.01  # finite difference over one step
    assert mon.metrics()["v_near_max_mps"] == pytest.approx(chord, rel=1e-9)
    assert chord == pytest.approx(omega * radius, rel=1e-4)


def test_monitor_guards_only_the_guarded_people():
    q = np.array([0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0])
    mon = SafetyMonitor(dt=0.02)
    assert mon.update(np.stack([_person_at(0.1)[0], _person_at(2.0)[0]]), [False, True], q) > 1.0
    assert mon.metrics()["contacts"] == 0
    assert SafetyMonitor(dt=0.02).metrics()["sep_min_m"] is None  # nobody guarded: no separation, not a number


def test_contact_pairs_text_round_trips_most_frequent_first():
    text = pairs_text({"wrist1/spine-chest": 1, "forearm/spine-chest": 3, "elbow/head": 1})
    assert text == "forearm/spine-chest:3;elbow/head:1;wrist1/spine-chest:1"
    assert parse_pairs(text) == {"forearm/spine-chest": 3, "elbow/head": 1, "wrist1/spine-chest": 1}
    assert parse_pairs("") == {} and parse_pairs(float("nan")) == {} and pairs_text({}) == ""
