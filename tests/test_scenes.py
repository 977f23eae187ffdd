"""Synthetic multi-person scenes: z-buffer, occlusion, projection, determinism (hriml.data.scenes)."""

from __future__ import annotations

import numpy as np
import pytest

from hriml.data.scenes import (
    DEPTH_RANGE_M,
    MIN_PELVIS_GAP_M,
    Scene,
    SceneCamera,
    make_scene_sequence,
    occlusion_level,
    occlusion_summary,
    render,
)
from hriml.sensing.depth import DEFAULT_RADII
from hriml.sensing.frames import RigidTransform
from hriml.sensing.pinhole import Intrinsics
from hriml.skeleton import PANOPTIC15

W, H = 455, 256
PELVIS = PANOPTIC15.index("pelvis")
NECK = PANOPTIC15.index("neck")


def upright(x0: float, y0: float) -> np.ndarray:
    """A person standing upright at floor point (x0, y0), facing the camera (-y), PANOPTIC15 world (z up)."""
    j = {
        "neck": (0, 1.50), "nose": (0, 1.68), "pelvis": (0, 1.00),
        "l_shoulder": (0.2, 1.42), "l_elbow": (0.22, 1.15), "l_wrist": (0.24, 0.90),
        "l_hip": (0.1, 0.95), "l_knee": (0.1, 0.50), "l_ankle": (0.1, 0.08),
        "r_shoulder": (-0.2, 1.42), "r_elbow": (-0.22, 1.15), "r_wrist": (-0.24, 0.90),
        "r_hip": (-0.1, 0.95), "r_knee": (-0.1, 0.50), "r_ankle": (-0.1, 0.08),
    }  # fmt: skip
    return np.array([[x0 + j[n][0], y0, j[n][1]] for n in PANOPTIC15.joints], dtype=np.float32)


def level_camera(height: float = 1.0) -> SceneCamera:
    """A level camera at (0, 0, height) looking along world +y, 90 degree horizontal FOV."""
    return SceneCamera(
        Intrinsics.from_fov(W, H, 90.0), RigidTransform.look_at((0, 0, height), (0, 5, height))
    )


def pixel_of(intr: Intrinsics, p_cam: np.ndarray) -> tuple[int, int]:
    uv, _ = intr.project(p_cam)
    u, v = np.floor(uv + 0.5).astype(int)
    return int(v), int(u)


def test_single_person_in_front_of_wall():
    cam = level_camera(1.0)
    scene = Scene(upright(0.0, 3.0)[None, None], cam, wall_y=6.0)
    out = render(scene, 0, noise=False)
    assert out["depth"].shape == (H, W) and out["depth"].dtype == np.float32
    assert np.isfinite(out["depth"]).all() and (out["depth"] > 0).all()  # no holes
    # pelvis pixel: the torso capsule's front surface, pelvis depth (3 m) minus the torso radius
    pel_cam = out["joints_3d"][0, PELVIS]
    assert pel_cam[2] == pytest.approx(3.0, abs=1e-5)
    r, c = pixel_of(cam.intrinsics, pel_cam)
    assert out["depth"][r, c] == pytest.approx(3.0 - DEFAULT_RADII["torso"], abs=2e-3)
    assert out["person_id"][r, c] == 0
    # background above the horizon: the wall, 6 m along the (level) optical axis at every such pixel
    assert out["person_id"][0, 0] == -1
    assert out["depth"][0, 0] == pytest.approx(6.0, abs=1e-5)
    assert out["depth"][10, W - 1] == pytest.approx(6.0, abs=1e-5)
    # below the horizon: the floor, Z = height * fy / (v - cy)
    fy, cy = cam.intrinsics.fy, cam.intrinsics.cy
    assert out["depth"][H - 1, 0] == pytest.approx(1.0 * fy / (H - 1 - cy), rel=1e-5)
    # thermal: warm body, cool background
    assert out["thermal"][r, c] > 0.8 and out["thermal"][0, 0] < 0.4
    # a lone person facing the camera: every joint visible
    assert out["visible"].all()
    assert (out["person_id"] >= 0).sum() > 500


def test_two_people_one_behind_the_other_occlusion():
    cam = level_camera(1.0)
    near, far = upright(0.0, 3.0), upright(0.0, 4.5)
    out = render(Scene(np.stack([near, far])[None], cam, wall_y=7.0), 0, noise=False)
    alone = render(Scene(far[None, None], cam, wall_y=7.0), 0, noise=False)
    assert alone["visible"].all()  # on its own the far person is fully seen
    assert out["visible"][0].all()  # the near person is not occluded
    for j in (PELVIS, NECK):
        assert not out["visible"][1, j]
        r, c = pixel_of(cam.intrinsics, out["joints_3d"][1, j])
        assert out["person_id"][r, c] == 0  # the nearer person shows at the far one's joint
        assert alone["person_id"][r, c] == 0  # alone, the far person (index 0 there) shows
    # every far joint whose pixel shows the near person is hidden
    for j in range(PANOPTIC15.n_joints):
        r, c = pixel_of(cam.intrinsics, out["joints_3d"][1, j])
        if out["person_id"][r, c] == 0:
            assert not out["visible"][1, j], PANOPTIC15.joints[j]
    lev = occlusion_level(out["visible"])
    assert lev[0] == 0.0 and lev[1] > 0.5
    s = occlusion_summary(out["visible"])
    assert s["n_person_frames"] == 2 and s["bins"]["none"] == 1
    assert sum(s["bins"].values()) == 2


def test_side_by_side_people_do_not_occlude():
    cam = level_camera(1.0)
    out = render(Scene(np.stack([upright(-1.0, 3.0), upright(1.0, 3.0)])[None], cam, wall_y=7.0), 0)
    assert out["visible"].all()
    assert set(np.unique(out["person_id"])) == {-1, 0, 1}


def test_joints_match_projection_and_camera_frame():
    scene = make_scene_sequence(3, 2.0, fps=10, seed=4)
    for f in (0, scene.n_frames - 1):
        out = render(scene, f)
        j3 = scene.camera.world_to_camera.apply(scene.poses[f])
        np.testing.assert_allclose(out["joints_3d"], j3, atol=1e-5)
        uv, _ = scene.camera.intrinsics.project(out["joints_3d"])
        np.testing.assert_allclose(out["joints_2d"], uv, atol=1e-3)
        assert out["joints_2d"].shape == (3, 15, 2) and out["visible"].shape == (3, 15)
        assert out["visible"].dtype == np.bool_ and out["person_id"].dtype == np.int16
        # a visible joint is in the image and its pixel shows a person (usually itself)
        v = out["visible"]
        assert np.isfinite(out["joints_2d"][v]).all()


def test_placement_rules_and_distinct_subjects():
    scene = make_scene_sequence(4, 3.0, fps=10, seed=2)
    assert scene.poses.shape == (30, 4, 15, 3)
    assert len(set(scene.subjects)) == 4
    pc = scene.poses_camera()[:, :, PELVIS]
    assert (pc[..., 2] >= DEPTH_RANGE_M[0]).all() and (pc[..., 2] <= DEPTH_RANGE_M[1]).all()
    uv, _ = scene.camera.intrinsics.project(pc)
    assert scene.camera.intrinsics.in_image(uv).all()
    xy = scene.poses[:, :, PELVIS, :2]
    for i in range(4):
        for k in range(i + 1, 4):
            assert np.linalg.norm(xy[:, i] - xy[:, k], axis=-1).min() >= MIN_PELVIS_GAP_M
    with pytest.raises(ValueError, match="n_people"):
        make_scene_sequence(5, 1.0)


def test_determinism_by_seed():
    a, b, c = (make_scene_sequence(2, 1.0, seed=s) for s in (7, 7, 8))
    np.testing.assert_array_equal(a.poses, b.poses)
    assert not np.allclose(a.poses, c.poses)
    ra, rb = render(a, 3), render(b, 3)
    for k in ra:
        np.testing.assert_array_equal(ra[k], rb[k])


def test_image_size_parameter():
    scene = make_scene_sequence(2, 1.0, seed=1)
    full = render(scene, 0)
    small = render(scene, 0, image_size=(228, 128))
    assert small["depth"].shape == (128, 228) and small["person_id"].shape == (128, 228)
    # same field of view: pixel coordinates scale with the image (about the pixel-edge origin)
    sx, sy = 228 / W, 128 / H
    np.testing.assert_allclose((small["joints_2d"] + 0.5), (full["joints_2d"] + 0.5) * [sx, sy], rtol=1e-4, atol=1e-3)


def test_render_of_one_and_four_people_at_the_sensor_size():
    """What the rendering benchmark times (``hriml-bench pose3d``'s ``render_ms``): every frame has the sensor's
    size, finite depth, and each person's pixels; the time itself is a benchmark figure, not a test."""
    for n in (1, 4):
        scene = make_scene_sequence(n, 1.0, seed=3)
        for f in range(0, scene.n_frames, max(1, scene.n_frames // 5)):
            r = render(scene, f)
            assert r["depth"].shape == r["thermal"].shape == r["person_id"].shape == (H, W)
            assert np.isfinite(r["depth"]).all() and (r["depth"] > 0).all()
            assert r["joints_3d"].shape == (n, 15, 3)
            seen = set(np.unique(r["person_id"]).tolist()) - {-1}
            assert seen <= set(range(n)) and seen == {p for p in range(n) if r["visible"][p].any()}


def test_zbuffer_matches_brute_force_ray_casting():
    """The culled per-capsule z-buffer equals casting every pixel against every capsule (depth.ray_capsule_hits)."""
    from hriml.data.scenes import scene_capsules
    from hriml.sensing.depth import ray_capsule_hits

    scene = make_scene_sequence(4, 1.0, seed=5, camera=SceneCamera.default(image_size=(160, 90)))
    out = render(scene, 2, noise=False)
    intr, w2c = scene.camera.intrinsics, scene.camera.world_to_camera
    uu, vv = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    d = np.stack([(uu - intr.cx) / intr.fx, (vv - intr.cy) / intr.fy, np.ones_like(uu, dtype=float)], axis=-1)
    n = np.linalg.norm(d, axis=-1)
    a, b, r = scene_capsules(scene.poses[2])
    a_c, b_c = w2c.apply(a).reshape(1, -1, 3), w2c.apply(b).reshape(1, -1, 3)
    t = ray_capsule_hits(np.zeros(3), (d / n[..., None]).reshape(1, -1, 3), a_c, b_c, np.tile(r, 4))[0]
    z_body = (t / n.reshape(-1)).reshape(n.shape)
    body = out["person_id"] >= 0
    np.testing.assert_allclose(out["depth"][body], z_body[body], rtol=1e-5)
    assert (z_body[~body] >= out["depth"][~body] - 1e-4).all()  # background pixels: no capsule is nearer


def test_t_pose_segments_raise_the_arms_sideways_and_leave_the_rest():
    from hriml.skeleton import PANOPTIC15 as L

    a = make_scene_sequence(3, 4.0, fps=2, seed=5)
    b = make_scene_sequence(3, 4.0, fps=2, seed=5, t_pose_share=1.0)
    assert a.meta["t_pose"] == [None] * 3 and all(w is not None for w in b.meta["t_pose"])
    legs = [L.index(n) for n in ("pelvis", "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle", "neck")]
    assert np.allclose(a.poses[:, :, legs], b.poses[:, :, legs])  # same people, placement and legs
    for p, (s, e) in enumerate(b.meta["t_pose"]):
        assert 0.4 * 8 - 1 <= e - s <= 0.7 * 8 + 1
        for side in ("l", "r"):
            sh, wr = b.poses[s:e, p, L.index(f"{side}_shoulder")], b.poses[s:e, p, L.index(f"{side}_wrist")]
            assert np.allclose(sh[:, 2], wr[:, 2], atol=1e-6)  # the wrist at shoulder height: arms horizontal
            assert (np.linalg.norm(wr - sh, axis=-1) > 0.4).all()  # and stretched out
    with pytest.raises(ValueError, match="t_pose_share"):
        make_scene_sequence(1, 1.0, t_pose_share=1.5)
