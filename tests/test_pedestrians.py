"""Ground-truth people motion (seed 003 §III): office scenes and pass-by encounters, tested from properties."""

from __future__ import annotations

import numpy as np
import pytest

from hriml.data.pedestrians import (
    ONSET_LEAD_S,
    PASSBY_KINDS,
    PASSBY_SIDES,
    PASSBY_TIMINGS,
    SITTING,
    STANDING,
    WALKING,
    make_office_scene,
    make_passby,
    make_passby_set,
)


@pytest.fixture(scope="module")
def scene():
    return make_office_scene(n_people=6, duration_s=120.0, seed=3)


def test_scene_shapes_and_presence(scene):
    P, T = scene.n_people, len(scene)
    assert scene.positions.shape == (P, T, 2) and scene.velocities.shape == (P, T, 2)
    assert scene.posture.shape == (P, T) and scene.robot_pose.shape == (T, 3)
    assert np.allclose(np.diff(scene.t), 1 / scene.fps)
    assert np.array_equal(np.isfinite(scene.positions).all(-1), scene.present)
    assert np.array_equal(scene.posture >= 0, scene.present)
    W, H = 16.0, 10.0
    xy = scene.positions[scene.present]
    assert (xy[:, 0] >= -0.1).all() and (xy[:, 0] <= W + 0.1).all()
    assert (xy[:, 1] >= -0.1).all() and (xy[:, 1] <= H + 0.1).all()


def test_walking_speeds_realistic(scene):
    st = scene.stats()
    ws = np.array([w["mean_speed"] for w in scene.walks])
    assert len(ws) >= 10
    assert (ws >= 1.0 - 1e-9).all() and (ws <= 1.4 + 1e-9).all()
    # finite differences agree with the stored velocities and stay below a brisk walk
    v_fd = np.gradient(scene.positions, scene.t, axis=1)
    sp = np.linalg.norm(v_fd, axis=-1)
    walking = scene.posture == WALKING
    inner = walking & np.roll(walking, 1, 1) & np.roll(walking, -1, 1)
    assert np.nanmax(sp[inner]) < 2.0
    assert np.allclose(v_fd[inner], scene.velocities[inner], atol=0.05)
    assert 1.0 <= st["walking_frame_speed_mps"]["mean"] <= 1.4
    # not walking = not moving
    still = scene.present & ~walking
    assert np.allclose(scene.velocities[still], 0.0)


def test_postures_and_sitting_at_desks(scene):
    assert {WALKING, STANDING, SITTING} <= set(np.unique(scene.posture).tolist())
    seats = scene.pois["desk"]
    sit = scene.posture == SITTING
    d = np.linalg.norm(scene.positions[sit][:, None, :] - seats[None], axis=-1).min(1)
    assert (d < 1e-9).all()  # everyone seated sits on a desk seat
    assert len(scene.sits) >= 1
    assert all(s["t1"] > s["t0"] for s in scene.sits)


def test_gait_sway_at_half_step_frequency():
    # one long walk: the lateral offset from the straight line oscillates with ~1 Hz (stride = 2 steps ~ 2 Hz)
    sc = make_office_scene(n_people=3, duration_s=120.0, seed=5)
    w = max(sc.walks, key=lambda w: w["length"])
    p = w["person"]
    m = (sc.t > w["t0"] + 1.0) & (sc.t < w["t1"] - 1.0)
    xy = sc.positions[p, m]
    u = w["to_xy"] - w["from_xy"]
    u /= np.linalg.norm(u)
    lat = (xy - w["from_xy"]) @ np.array([-u[1], u[0]])  # offset from the straight line between the POIs
    assert 0.01 < np.abs(lat).max() <= 0.03 + 1e-9
    spec = np.abs(np.fft.rfft(lat))
    f = np.fft.rfftfreq(len(lat), 1 / sc.fps)
    f_peak = f[1:][np.argmax(spec[1:])]
    assert 0.6 < f_peak < 1.3


def test_paths_cross_and_robot_motion(scene):
    st = scene.stats()
    assert st["min_person_distance_m"] < 1.0
    rs = np.linalg.norm(np.gradient(scene.robot_pose[:, :2], scene.t, axis=0), axis=-1)
    assert rs.max() <= 0.6 + 1e-6
    moving = rs > 0.05
    assert moving.mean() > 0.3
    yaw_rate = np.gradient(np.unwrap(scene.robot_pose[:, 2]), scene.t)
    assert np.abs(yaw_rate).max() > 0.3  # it turns
    # non-holonomic: it moves along its heading
    h = np.column_stack([np.cos(scene.robot_pose[:, 2]), np.sin(scene.robot_pose[:, 2])])
    v = np.gradient(scene.robot_pose[:, :2], scene.t, axis=0)
    lateral = np.abs(v[:, 0] * h[:, 1] - v[:, 1] * h[:, 0])
    assert np.percentile(lateral[moving], 95) < 0.02
    assert 0.3 <= st["robot_speed_mps"]["max"] <= 0.6 + 1e-6


def test_scene_determinism_and_stats(scene):
    a = make_office_scene(4, 60.0, seed=11)
    b = make_office_scene(4, 60.0, seed=11)
    c = make_office_scene(4, 60.0, seed=12)
    assert np.array_equal(a.positions, b.positions, equal_nan=True)
    assert np.array_equal(a.robot_pose, b.robot_pose)
    assert not np.array_equal(a.positions, c.positions, equal_nan=True)
    st = scene.stats()
    assert abs(sum(st["posture_share"].values()) - 1.0) < 1e-9
    assert 0 < st["mean_people_present"] <= scene.n_people


@pytest.mark.parametrize(
    "kwargs, name",
    [({"n_people": 0}, "n_people"), ({"duration_s": 0.0}, "duration_s"), ({"duration_s": -5}, "duration_s"),
     ({"fps": 0}, "fps"), ({"n_people": 2.5}, "n_people")],
)
def test_scene_bad_input(kwargs, name):
    with pytest.raises(ValueError, match=name):
        make_office_scene(**kwargs)


def _lateral_at_closest(pb):
    i = int(np.argmin(np.abs(pb.t - pb.t_closest)))
    j = int(np.argmin(np.abs(pb.t - 0.3)))
    return pb.k[i, 1] - pb.k[j, 1], pb.l[i, 1] - pb.l[j, 1]


def _qtc_c_sign(pb, when):
    """Sign of k's movement relative to the line k -> l at time ``when`` (QTC c: - left, + right)."""
    i = int(np.argmin(np.abs(pb.t - when)))
    dk = pb.k[i + 1] - pb.k[i - 1]
    kl = pb.l[i] - pb.k[i]
    cross = kl[0] * dk[1] - kl[1] * dk[0]  # > 0: k moves to the left of the line k -> l
    return "-" if cross > 0 else "+"


@pytest.mark.parametrize("kind", PASSBY_KINDS)
@pytest.mark.parametrize("side", PASSBY_SIDES)
def test_passby_side_follows_qtc(side, kind):
    for seed in range(5):
        pb = make_passby(side, "mid", seed=seed, kind=kind)
        dk, dl = _lateral_at_closest(pb)
        # k heads +x: left = +y; l heads -x: left = -y
        assert np.sign(dk) == (1 if side == "left" else -1)
        assert 0.4 < abs(dk) < 1.0
        if kind == "human_human":
            assert np.sign(dl) == (-1 if side == "left" else 1)
            assert pb.onset_l is not None
        else:
            assert abs(dl) < 1e-9 and pb.onset_l is None and pb.robot_pose is not None
            v = np.linalg.norm(np.diff(pb.robot_pose[:, :2], axis=0), axis=-1) * pb.fps
            assert 0.4 <= v.mean() <= 0.6 and np.ptp(v) < 1e-9  # straight, constant speed
        # QTC c during the circumvention (halfway between onset and closest approach)
        c = _qtc_c_sign(pb, 0.5 * (pb.onset_k + pb.t_closest) + 0.2)
        assert c == ("-" if side == "left" else "+")


def test_passby_onsets_500ms_apart_and_closest_approach():
    for kind in PASSBY_KINDS:
        pbs = {tm: make_passby("right", tm, seed=7, kind=kind) for tm in PASSBY_TIMINGS}
        assert pbs["mid"].onset_k - pbs["early"].onset_k == pytest.approx(0.5, abs=1e-9)
        assert pbs["late"].onset_k - pbs["mid"].onset_k == pytest.approx(0.5, abs=1e-9)
        for tm, pb in pbs.items():
            assert pb.t_closest - pb.onset_k == pytest.approx(ONSET_LEAD_S[tm], abs=0.1 + 1e-9)
            i = int(np.argmin(np.abs(pb.t - pb.t_closest)))
            assert abs(pb.k[i, 0] - pb.l[i, 0]) < 0.1  # level at t_closest
            # no lateral movement before the onset (beyond the jitter)
            before = pb.t < pb.onset_k - 0.05
            assert np.ptp(pb.k[before, 1]) < 0.06
            assert pb.labels == {"side": "right", "timing": tm, "kind": kind, "class": f"right_{tm}"}


def test_passby_variation_speeds_and_jitter():
    pbs = [make_passby("left", "early", seed=s) for s in range(20)]
    offs = np.array([p.params["offset_k_m"] for p in pbs])
    assert (offs >= 0.5).all() and (offs <= 0.9).all() and np.ptp(offs) > 0.1
    d0 = np.array([p.params["start_distance_m"] for p in pbs])
    assert np.ptp(d0) > 0.5
    for p in pbs[:3]:
        v = np.linalg.norm(np.diff(p.k[:40], axis=0), axis=-1).sum() / (p.t[39] - p.t[0])
        assert 0.9 < v < 1.6
        # 1 cm motion-capture jitter: the second difference of a smooth walk is ~ noise * sqrt(6)
        dd = np.diff(p.k[:40, 1], 2)
        assert 0.015 < dd.std() < 0.035
    clean = make_passby("left", "early", seed=0, kind="robot_human")
    assert np.abs(np.diff(clean.k[:40, 1], 2)).max() < 1e-6
    a, b = make_passby("left", "late", seed=4), make_passby("left", "late", seed=4)
    assert np.array_equal(a.k, b.k) and np.array_equal(a.l, b.l)


def test_passby_set():
    s = make_passby_set(2, kind="robot_human", seed=1)
    assert len(s) == 12
    assert sorted({p.labels["class"] for p in s}) == sorted(f"{a}_{b}" for a in PASSBY_SIDES for b in PASSBY_TIMINGS)


@pytest.mark.parametrize(
    "args, kwargs, name",
    [(("up", "mid"), {}, "side"), (("left", "soon"), {}, "timing"), (("left", "mid"), {"kind": "robot_robot"}, "kind"),
     (("left", "mid"), {"fps": 0}, "fps"), (("left", "mid"), {"after_s": -1}, "after_s")],
)
def test_passby_bad_input(args, kwargs, name):
    with pytest.raises(ValueError, match=name):
        make_passby(*args, **kwargs)
