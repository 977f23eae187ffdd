"""Seed 001: MEDIAPIPE33 / KINECT25 layouts, the five joint angles, the two-link IK branch by branch."""

import math

import numpy as np
import pytest

from hriml.robot.humanoid import ANGLES, fk_2link, frontal_coordinates, ik_2link, ik_joint_angles, joint_angles
from hriml.skeleton import INHARD17, KINECT25, LAYOUTS, MEDIAPIPE33, UPPER8, convert_layout, get_layout

# ------------------------------------------------------------------------------------------- layouts


def test_layouts_registered_and_well_formed():
    for lay in (MEDIAPIPE33, KINECT25):
        assert LAYOUTS[lay.name] is lay and get_layout(lay.name.lower()) is lay
        roots = [i for i, p in enumerate(lay.parents) if p < 0]
        assert len(roots) == 1
        for i in range(lay.n_joints):  # every joint reaches the root without a cycle
            seen, j = set(), i
            while lay.parents[j] >= 0:
                assert j not in seen
                seen.add(j)
                j = lay.parents[j]
            assert j == roots[0]
        assert all(n == n.lower() and " " not in n for n in lay.joints)
    # MediaPipe PoseLandmark indices (official order)
    mp = {"nose": 0, "left_eye_inner": 1, "right_eye_inner": 4, "left_ear": 7, "right_ear": 8, "mouth_right": 10,
          "left_shoulder": 11, "right_shoulder": 12, "left_wrist": 15, "right_thumb": 22, "left_hip": 23,
          "right_heel": 30, "right_foot_index": 32}
    assert MEDIAPIPE33.n_joints == 33 and all(MEDIAPIPE33.index(k) == v for k, v in mp.items())
    # Kinect v2 JointType indices
    kn = {"spine_base": 0, "spine_mid": 1, "neck": 2, "head": 3, "shoulder_left": 4, "hand_left": 7,
          "shoulder_right": 8, "hip_left": 12, "foot_right": 19, "spine_shoulder": 20, "hand_tip_left": 21,
          "thumb_left": 22, "thumb_right": 24}
    assert KINECT25.n_joints == 25 and all(KINECT25.index(k) == v for k, v in kn.items())
    par = dict(zip(KINECT25.joints, [KINECT25.joints[p] if p >= 0 else None for p in KINECT25.parents]))
    assert par["neck"] == "spine_shoulder" and par["shoulder_left"] == "spine_shoulder"
    assert par["spine_shoulder"] == "spine_mid" and par["hip_right"] == "spine_base"


def test_convert_to_upper8_with_derived_joints():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5, 33, 3)).astype(np.float32)
    y = convert_layout(x, "MEDIAPIPE33", "UPPER8")
    ix = MEDIAPIPE33.index
    assert y.shape == (5, 8, 3) and y.dtype == np.float32
    np.testing.assert_allclose(y[:, UPPER8.index("neck")], (x[:, ix("left_shoulder")] + x[:, ix("right_shoulder")]) / 2,
                               rtol=1e-6)
    ears = (x[:, ix("left_ear")] + x[:, ix("right_ear")]) / 2
    np.testing.assert_allclose(y[:, UPPER8.index("head")], ears, rtol=1e-6)
    np.testing.assert_array_equal(y[:, UPPER8.index("r_elbow")], x[:, ix("right_elbow")])
    x[2, ix("left_ear")] = np.nan  # a derived joint is NaN where a source is
    y = convert_layout(x, "MEDIAPIPE33", "UPPER8")
    assert np.isnan(y[2, UPPER8.index("head")]).all() and np.isfinite(y[[0, 1, 3, 4]]).all()

    k = rng.normal(size=(3, 25, 3))
    yk = convert_layout(k, "KINECT25", "UPPER8")
    for j, src in [("neck", "neck"), ("head", "head"), ("l_shoulder", "shoulder_left"), ("r_wrist", "wrist_right")]:
        np.testing.assert_array_equal(yk[:, UPPER8.index(j)], k[:, KINECT25.index(src)])
    # existing behaviour unchanged
    h = rng.normal(size=(2, 17, 3))
    expected = h[:, [INHARD17.index(j) for j in UPPER8.joints]]
    np.testing.assert_array_equal(convert_layout(h, "INHARD17", "UPPER8"), expected)
    with pytest.raises(ValueError, match="lacks joints"):
        convert_layout(yk, "UPPER8", "INHARD17")
    with pytest.raises(ValueError, match="lacks joints"):
        convert_layout(k, "KINECT25", "INHARD17")


# ------------------------------------------------------------------------------ hand-built postures


def _rot(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _person(angles, frame=None, forward_offsets=None):
    """Joint dict of a person whose arms lie in the frontal plane with the given angles (deg).

    Body axes before ``frame``: forward +x, left +y, up +z. ``angles``: LSE, LEW, RSE, REW, head (tilt to
    the left). ``forward_offsets``: joint -> metres moved along +x (out of the plane)."""
    fwd, left, up = np.eye(3)
    pelvis = np.array([0.0, 0.0, 1.0])
    neck = pelvis + 0.5 * up
    J = {"pelvis": pelvis, "neck": neck, "l_hip": pelvis + 0.1 * left, "r_hip": pelvis - 0.1 * left}
    for s, out in (("l", left), ("r", -left)):
        S = neck + 0.2 * out  # at the neck's height, so that MediaPipe's derived neck is the neck
        t1, t2 = math.radians(angles[f"{s.upper()}SE"]), math.radians(angles[f"{s.upper()}EW"])
        E = S + 0.30 * (math.cos(t1) * out + math.sin(t1) * up)
        W = E + 0.25 * (math.cos(t1 + t2) * out + math.sin(t1 + t2) * up)
        J[f"{s}_shoulder"], J[f"{s}_elbow"], J[f"{s}_wrist"] = S, E, W
    h = math.radians(angles["head"])
    J["head"] = neck + 0.15 * (math.sin(h) * left + math.cos(h) * up)
    for j, d in (forward_offsets or {}).items():
        J[j] = J[j] + d * fwd
    if frame is not None:
        R, t = frame
        J = {k: R @ v + t for k, v in J.items()}
    return J


def _to_layout(J, layout, rng):
    """Fill a layout's array from the joint dict; joints the angles must not use get random positions."""
    lay = get_layout(layout)
    x = rng.normal(size=(lay.n_joints, 3))
    ear = 0.05 * np.cross(J["head"] - J["neck"], [0, 0, 1.0])  # any symmetric pair around the head

    def put(name, v):
        x[lay.index(name)] = v

    if lay.name == "MEDIAPIPE33":
        for s, side in (("l", "left"), ("r", "right")):
            for j in ("shoulder", "elbow", "wrist", "hip"):
                put(f"{side}_{j}", J[f"{s}_{j}"])
        put("left_ear", J["head"] + ear)
        put("right_ear", J["head"] - ear)
    elif lay.name == "KINECT25":
        for s, side in (("l", "left"), ("r", "right")):
            for j in ("shoulder", "elbow", "wrist", "hip"):
                put(f"{j}_{side}", J[f"{s}_{j}"])
        put("spine_base", J["pelvis"])
        put("neck", J["neck"])
        put("head", J["head"])
    else:
        for j in lay.joints:
            if j in J:
                put(j, J[j])
    return x


CASES = [
    dict(LSE=0, LEW=90, RSE=-90, REW=90, head=0),  # left arm out, forearm up; right arm down, forearm out
    dict(LSE=30, LEW=-45, RSE=30, REW=-45, head=12),
    dict(LSE=-60, LEW=120, RSE=75, REW=-20, head=-20),
    dict(LSE=-135, LEW=0, RSE=170, REW=-150, head=35),
]


@pytest.mark.parametrize("layout", ["MEDIAPIPE33", "KINECT25", "INHARD17"])
def test_known_angles_any_frame(layout):
    rng = np.random.default_rng(1)
    for case in CASES:
        frame = (_rot(rng), rng.normal(size=3))
        x = _to_layout(_person(case, frame), layout, rng)
        a = joint_angles(x[None], layout)
        for k in ANGLES:
            assert a[k].shape == (1,)
            assert a[k][0] == pytest.approx(case[k], abs=1e-6), (layout, k, case)


def test_head_angle_follows_each_layouts_neck_definition():
    # MediaPipe's neck is the shoulders' midpoint, so its head tilt is measured from there
    rng = np.random.default_rng(2)
    J = _person(dict(LSE=0, LEW=0, RSE=0, REW=0, head=0))
    J["head"] = J["neck"] + np.array([0.0, 0.05, 0.15])  # tilted to the left of the cervical neck
    for s in ("l_shoulder", "r_shoulder"):  # shoulders 6 cm below the cervical neck
        J[s] = J[s] - np.array([0.0, 0.0, 0.06])
    x = _to_layout(J, "MEDIAPIPE33", rng)
    neck_mp = (J["l_shoulder"] + J["r_shoulder"]) / 2
    v = J["head"] - neck_mp
    assert joint_angles(x[None], "MEDIAPIPE33")["head"][0] == pytest.approx(math.degrees(math.atan2(v[1], v[2])))
    assert joint_angles(_to_layout(J, "KINECT25", rng)[None], "KINECT25")["head"][0] == pytest.approx(
        math.degrees(math.atan2(0.05, 0.15)))


def test_sign_convention_planes_and_mirror_symmetry():
    up = joint_angles(_to_layout(_person(dict(LSE=40, LEW=30, RSE=40, REW=30, head=5)), "KINECT25",
                                 np.random.default_rng(0))[None], "KINECT25")
    down = joint_angles(_to_layout(_person(dict(LSE=-40, LEW=-30, RSE=-40, REW=-30, head=-5)), "KINECT25",
                                   np.random.default_rng(0))[None], "KINECT25")
    assert up["LSE"][0] > 0 and up["RSE"][0] > 0 and down["LSE"][0] < 0 and down["RSE"][0] < 0
    assert up["LEW"][0] > 0 and down["LEW"][0] < 0 and up["head"][0] > 0 and down["head"][0] < 0
    assert up["LSE"][0] == pytest.approx(up["RSE"][0]) and up["LEW"][0] == pytest.approx(up["REW"][0])
    # a left-right mirrored body gives equal left and right angles for a symmetric pose
    rng = np.random.default_rng(3)
    J = _person(dict(LSE=10, LEW=50, RSE=10, REW=50, head=0), frame=(_rot(rng), np.zeros(3)))
    a = joint_angles(_to_layout(J, "INHARD17", rng)[None], "INHARD17")
    assert a["LSE"][0] == pytest.approx(a["RSE"][0]) and a["LEW"][0] == pytest.approx(a["REW"][0])


def test_out_of_plane_components_are_projected_away():
    rng = np.random.default_rng(4)
    case = dict(LSE=20, LEW=60, RSE=-70, REW=30, head=10)
    J = _person(case, forward_offsets={"l_wrist": 0.2, "r_elbow": -0.1, "r_wrist": 0.15, "head": 0.05})
    a = joint_angles(_to_layout(J, "KINECT25", rng)[None], "KINECT25")
    for k in ANGLES:
        assert a[k][0] == pytest.approx(case[k], abs=1e-9)


def test_angles_are_the_ik_solution_with_the_measured_elbow():
    rng = np.random.default_rng(5)
    x = rng.normal(0, 0.3, size=(50, 17, 3)) + np.array([0, 0, 1.0])
    a = joint_angles(x, "INHARD17", degrees=False)
    fc = frontal_coordinates(x, "INHARD17")
    for t in range(50):
        e, w = fc.elbow["l"][t], fc.wrist["l"][t]
        sols = ik_2link(w[0], w[1], np.linalg.norm(e), np.linalg.norm(w - e), tol=1e-12)
        d = [abs(math.remainder(s1 - a["LSE"][t], 2 * math.pi)) + abs(math.remainder(s2 - a["LEW"][t], 2 * math.pi))
             for s1, s2 in sols]
        assert min(d) < 1e-6


def test_upper8_uses_world_up_and_image_plane_normal():
    rng = np.random.default_rng(6)
    case = dict(LSE=15, LEW=-30, RSE=-80, REW=100, head=-8)
    yaw = 0.7
    R = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
    J = _person(case, frame=(R, np.array([1.0, 2.0, 0.0])))
    a = joint_angles(_to_layout(J, "UPPER8", rng)[None], "UPPER8")  # no pelvis: world +z is up
    for k in ANGLES:
        assert a[k][0] == pytest.approx(case[k], abs=1e-9)
    # a fixed plane: the camera in front of the person (optical axis = -forward), either sign of normal
    for n in (R[:, 0], -R[:, 0]):
        b = joint_angles(_to_layout(J, "KINECT25", rng)[None], "KINECT25", normal=n)
        for k in ANGLES:
            assert b[k][0] == pytest.approx(case[k], abs=1e-9)
    with pytest.raises(ValueError, match="needs a pelvis"):
        joint_angles(_to_layout(J, "UPPER8", rng)[None], "UPPER8", up="trunk")


def test_nan_landmarks_give_nan_angles_only_where_used():
    rng = np.random.default_rng(7)
    x = np.stack([_to_layout(_person(CASES[1]), "MEDIAPIPE33", rng) for _ in range(4)])
    ix = MEDIAPIPE33.index
    x[1, ix("left_wrist")] = np.nan  # LEW only
    x[2, ix("right_shoulder"), 0] = np.nan  # the body frame: every angle
    x[3, ix("left_ear")] = np.nan  # head only
    a = joint_angles(x, "MEDIAPIPE33")
    assert all(np.isfinite(a[k][0]) for k in ANGLES)
    assert np.isnan(a["LEW"][1]) and all(np.isfinite(a[k][1]) for k in ("LSE", "RSE", "REW", "head"))
    assert all(np.isnan(a[k][2]) for k in ANGLES)
    assert np.isnan(a["head"][3]) and all(np.isfinite(a[k][3]) for k in ("LSE", "RSE", "LEW", "REW"))
    # an arm pointing straight along the plane normal has no direction in the plane: NaN, not 0
    J = _person(CASES[0])
    J["l_elbow"] = J["l_shoulder"] + np.array([0.3, 0, 0])
    b = joint_angles(_to_layout(J, "KINECT25", rng)[None], "KINECT25")
    assert np.isnan(b["LSE"][0]) and np.isnan(b["LEW"][0]) and np.isfinite(b["RSE"][0])
    with pytest.raises(ValueError, match=r"expected shape \(T, 25, 3\)"):
        joint_angles(x, "KINECT25")


# -------------------------------------------------------------------------------- two-link IK (§2.1)


def _close(a, b, tol=1e-9):
    return abs(math.remainder(a - b, 2 * math.pi)) < tol


def test_ik_branch_unreachable():
    assert ik_2link(2.5, 0.1, 1.0, 1.2) == []  # step 2: cos > 1, beyond reach
    assert ik_2link(0.1, 0.0, 1.0, 0.5) == []  # cos < -1: inside |l1 - l2| (missing from the listing)


def test_ik_branch_straight_arm():
    l1, l2 = 0.3, 0.25
    th = 0.8
    sols = ik_2link((l1 + l2) * math.cos(th), (l1 + l2) * math.sin(th), l1, l2)  # step 3: cos = 1
    assert len(sols) == 1 and _close(sols[0][0], th) and sols[0][1] == 0.0


def test_ik_branch_folded_arm_x_nonzero():
    th = -2.0
    for l1, l2 in ((0.3, 0.2), (0.2, 0.3)):  # step 4: cos = -1, X != 0
        r = abs(l1 - l2)
        x, y = r * math.cos(th), r * math.sin(th)
        sols = ik_2link(x, y, l1, l2)
        assert len(sols) == 1 and sols[0][1] == pytest.approx(math.pi)
        expect = th if l1 > l2 else th + math.pi  # the listing's atan2(Y1, X1) holds for l1 > l2 only
        assert _close(sols[0][0], expect)
        assert fk_2link(*sols[0], l1, l2) == pytest.approx((x, y), abs=1e-12)


def test_ik_branch_folded_arm_at_origin():
    sols = ik_2link(0.0, 0.0, 0.25, 0.25)  # step 5: cos = -1, X = 0: any theta1 solves it
    assert len(sols) == 1 and sols[0] == (pytest.approx(math.pi / 2), pytest.approx(math.pi))
    t1, t2 = ik_2link(0.0, 0.0, 0.25, 0.25, theta1_free=1.0)[0]
    assert t1 == 1.0 and 0 < t1 < math.pi
    for any_t1 in np.linspace(-3, 3, 7):
        assert fk_2link(any_t1, t2, 0.25, 0.25) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_ik_branch_general_two_solutions():
    l1, l2 = 1.0, 1.0
    sols = ik_2link(1.0, 1.0, l1, l2)  # steps 6-8
    assert len(sols) == 2
    (a1, b1), (a2, b2) = sols
    assert b1 == pytest.approx(math.pi / 2) and b2 == pytest.approx(-math.pi / 2)  # +- arccos(0)
    assert {round(a1, 12), round(a2, 12)} == {0.0, round(math.pi / 2, 12)}  # elbow at (1, 0) or (0, 1)
    for s in sols:
        assert fk_2link(*s, l1, l2) == pytest.approx((1.0, 1.0), abs=1e-12)


def test_ik_fk_round_trip_random_targets():
    rng = np.random.default_rng(8)
    for _ in range(500):
        l1, l2 = rng.uniform(0.05, 1.0, 2)
        t1, t2 = rng.uniform(-math.pi, math.pi), rng.uniform(-3.1, 3.1)
        x, y = fk_2link(t1, t2, l1, l2)
        sols = ik_2link(x, y, l1, l2)
        assert 1 <= len(sols) <= 2
        for s in sols:
            assert fk_2link(*s, l1, l2) == pytest.approx((x, y), abs=1e-9)
            assert -math.pi < s[0] <= math.pi
        assert any(_close(s1, t1, 1e-6) and _close(s2, t2, 1e-6) for s1, s2 in sols)
    xs, ys = fk_2link(np.zeros(3), np.array([0.0, math.pi / 2, math.pi]), 1.0, 1.0)
    np.testing.assert_allclose(xs, [2.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(ys, [0.0, 1.0, 0.0], atol=1e-12)


def test_ik_refuses_bad_input():
    with pytest.raises(ValueError, match="x must be a finite number"):
        ik_2link(float("nan"), 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="l2 must be a finite number > 0"):
        ik_2link(1.0, 0.0, 1.0, 0.0)


def test_ik_joint_angles_reproduce_in_plane_angles_with_proportional_robot():
    rng = np.random.default_rng(9)
    cases = [dict(LSE=20, LEW=60, RSE=-70, REW=30, head=10), dict(LSE=-100, LEW=-40, RSE=10, REW=120, head=0)]
    x = np.stack([_to_layout(_person(c, (_rot(rng), rng.normal(size=3))), "KINECT25", rng) for c in cases])
    k = 0.4  # robot = 0.4 x the human arm (0.30 + 0.25 m)
    a = ik_joint_angles(x, "KINECT25", 0.30 * k, 0.25 * k)
    for t, c in enumerate(cases):
        for name in ANGLES:
            assert a[name][t] == pytest.approx(c[name], abs=1e-6)
    # a robot whose forearm is too short to reach the scaled wrist target of a folded human arm: NaN
    folded = _to_layout(_person(dict(LSE=0, LEW=170, RSE=0, REW=0, head=0)), "KINECT25", rng)
    b = ik_joint_angles(folded[None], "KINECT25", 0.50, 0.05, arm_length=0.55)
    assert np.isnan(b["LSE"][0]) and np.isfinite(b["RSE"][0])


def test_table2_script_smoke(tmp_path):
    from hriml.bench import humanoid_table2

    humanoid_table2.main(["--out", str(tmp_path), "--subjects", "1", "--duration", "4"])
    import pandas as pd

    df = pd.read_csv(tmp_path / "table2.csv")
    assert set(df.angle) == set(ANGLES) and {"robot vs Kinect", "robot vs MediaPipe"} <= set(df.comparison)
    assert (df.n > 0).all() and np.isfinite(df.sd_deg).all()
    md = (tmp_path / "table2.md").read_text()
    assert "LSE angles" in md and "head angles" in md
