"""CMU Panoptic loader: body3DScene JSON, calibration JSON, Brown-Conrady projection (hriml.data.panoptic)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hriml.data.panoptic import load_body_file, load_calibration, load_panoptic_frames, project
from hriml.skeleton import PANOPTIC15


def joints19(offset_cm: float, low: dict[int, float] | None = None) -> list[float]:
    """Joint j at (offset + 10 j, 20 j, 300 + j) cm with confidence 0.5 (``low`` overrides confidences)."""
    out = []
    for j in range(19):
        out += [offset_cm + 10.0 * j, 20.0 * j, 300.0 + j, (low or {}).get(j, 0.5)]
    return out


def write_body(path, bodies, t=1234.5):
    path.write_text(json.dumps({"version": 0.7, "univTime": t, "fpsType": "hd_29_97", "bodies": bodies}))


def calib(cams):
    return {"calibDataSource": "test", "cameras": cams}


CAM = {
    "name": "00_16", "type": "hd", "resolution": [1920, 1080],
    "K": [[1000.0, 0.0, 960.0], [0.0, 1100.0, 540.0], [0.0, 0.0, 1.0]],
    "distCoef": [0.1, 0.01, 0.001, -0.002, 0.0005],
    "R": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    "t": [[10.0], [20.0], [300.0]],
}  # fmt: skip


def test_body_frames_metres_order_and_missing(tmp_path):
    folder = tmp_path / "hdPose3d_stage1_coco19"
    folder.mkdir()
    write_body(folder / "body3DScene_00000010.json", [{"id": 3, "joints19": joints19(0.0)}], t=2000.0)
    write_body(
        folder / "body3DScene_00000002.json",
        [{"id": 0, "joints19": joints19(0.0)}, {"id": 5, "joints19": joints19(100.0, {4: -1.0, 7: 0.05})}],
        t=1000.0,
    )
    frames = load_panoptic_frames(tmp_path)  # the sequence folder: finds the coco19 sub-folder
    assert [f.time for f in frames] == [1000.0, 2000.0]  # by frame number
    f = frames[0]
    assert f.ids.tolist() == [0, 5]
    assert f.joints.shape == (2, 15, 3) and f.confidence.shape == (2, 15)
    assert f.joints.dtype == np.float32
    # metres, first 15 coco19 joints in order: joint 2 (BodyCenter = pelvis) at (20, 40, 302) cm
    assert PANOPTIC15.joints[2] == "pelvis"
    np.testing.assert_allclose(f.joints[0, 2], [0.20, 0.40, 3.02], atol=1e-6)
    np.testing.assert_allclose(f.joints[1, 14], [1.0 + 1.40, 2.80, 3.14], atol=1e-6)
    # low confidence (-1 and 0.05) -> NaN joint, confidence 0; others keep theirs
    assert np.isnan(f.joints[1, 4]).all() and np.isnan(f.joints[1, 7]).all()
    assert f.confidence[1, 4] == 0 and f.confidence[1, 7] == 0
    assert np.isfinite(f.joints[0]).all() and np.allclose(f.confidence[0], 0.5)
    assert np.isfinite(f.joints[1, [0, 1, 2, 3, 5, 6, 8]]).all()


def test_empty_frame(tmp_path):
    write_body(tmp_path / "body3DScene_00000001.json", [])
    (f,) = load_panoptic_frames(tmp_path)
    assert f.joints.shape == (0, 15, 3) and f.ids.shape == (0,)


def test_calibration_and_projection_against_hand_computation(tmp_path):
    path = tmp_path / "calibration_test.json"
    path.write_text(json.dumps(calib([CAM])))
    cams = load_calibration(path)
    cam = cams["00_16"]
    intr, T = cam.intrinsics, cam.camera_from_world
    assert (intr.fx, intr.fy, intr.cx, intr.cy, intr.width, intr.height) == (1000, 1100, 960, 540, 1920, 1080)
    assert T.src == "world" and T.dst == "camera"
    np.testing.assert_allclose(T.t, [0.1, 0.2, 3.0])  # cm -> m
    X = np.array([0.5, 0.2, 1.0])  # m, world -> camera (0.6, 0.4, 4.0)
    x, y = 0.6 / 4.0, 0.4 / 4.0
    uv, z = project(X, cam, distortion=False)
    np.testing.assert_allclose(uv, [960 + 1000 * x, 540 + 1100 * y])
    assert z == pytest.approx(4.0)
    # Brown-Conrady by hand: k1, k2, p1, p2, k3 = 0.1, 0.01, 0.001, -0.002, 0.0005
    r2 = x * x + y * y
    radial = 1 + 0.1 * r2 + 0.01 * r2**2 + 0.0005 * r2**3
    xd = x * radial + 2 * 0.001 * x * y + (-0.002) * (r2 + 2 * x * x)
    yd = y * radial + 0.001 * (r2 + 2 * y * y) + 2 * (-0.002) * x * y
    uv, _ = project(X, cam)
    np.testing.assert_allclose(uv, [960 + 1000 * xd, 540 + 1100 * yd], rtol=1e-12)
    # NaN joints and points behind the camera give NaN pixels
    uv, _ = project(np.array([[np.nan, 0, 0], [0.0, 0.0, -5.0]]), cam)
    assert np.isnan(uv).all()


def test_rotation_is_world_to_camera(tmp_path):
    cam = dict(CAM, name="r", distCoef=[0, 0, 0, 0, 0], R=[[0, -1, 0], [1, 0, 0], [0, 0, 1]], t=[0, 0, 0])
    path = tmp_path / "calibration_r.json"
    path.write_text(json.dumps(calib([cam])))
    c = load_calibration(path)["r"]
    uv, z = project(np.array([1.0, 2.0, 5.0]), c)  # camera (-2, 1, 5)
    np.testing.assert_allclose(uv, [960 - 1000 * 2 / 5, 540 + 1100 * 1 / 5])
    assert z == pytest.approx(5.0)


def test_projection_matches_opencv(tmp_path):
    import cv2  # the [test] extra installs opencv-python-headless
    R = cv2.Rodrigues(np.array([0.1, -0.3, 0.2]))[0]
    cam = dict(CAM, R=R.tolist(), t=[[-20.0], [15.0], [400.0]])
    path = tmp_path / "calibration_cv.json"
    path.write_text(json.dumps(calib([cam])))
    c = load_calibration(path)["00_16"]
    X = np.random.default_rng(0).uniform(-1, 1, (20, 3))
    uv, _ = project(X, c)
    ref, _ = cv2.projectPoints(X, cv2.Rodrigues(R)[0], np.array([-0.2, 0.15, 4.0]), np.array(CAM["K"]),
                               np.array(CAM["distCoef"]))  # fmt: skip
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-6)


def test_bad_files_are_named(tmp_path):
    bad = tmp_path / "body3DScene_00000001.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="body3DScene_00000001.json.*JSON"):
        load_panoptic_frames(tmp_path)
    bad.write_text(json.dumps({"version": 0.7}))
    with pytest.raises(ValueError, match="body3DScene_00000001.json.*'bodies'"):
        load_body_file(bad)
    write_body(bad, [{"id": 0, "joints19": [1.0] * 12}])
    with pytest.raises(ValueError, match=r"body3DScene_00000001.json.*'bodies\[0\].joints19'.*76"):
        load_body_file(bad)
    write_body(bad, [{"id": 0}])
    with pytest.raises(ValueError, match=r"'bodies\[0\].joints19'"):
        load_body_file(bad)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="empty.*no body3DScene"):
        load_panoptic_frames(empty)
    cal = tmp_path / "calibration_bad.json"
    cal.write_text(json.dumps(calib([{k: v for k, v in CAM.items() if k != "K"}])))
    with pytest.raises(ValueError, match=r"calibration_bad.json.*'cameras\[0\].K'"):
        load_calibration(cal)
    cal.write_text(json.dumps(calib([dict(CAM, R=[[1, 0], [0, 1]])])))
    with pytest.raises(ValueError, match=r"calibration_bad.json.*'cameras\[0\].R'"):
        load_calibration(cal)
    cal.write_text(json.dumps(calib([dict(CAM, distCoef=[0.1, 0.2])])))
    with pytest.raises(ValueError, match=r"'cameras\[0\].distCoef'"):
        load_calibration(cal)
    cal.write_text(json.dumps({"cams": []}))
    with pytest.raises(ValueError, match=r"calibration_bad.json.*'cameras'"):
        load_calibration(cal)
    with pytest.raises(ValueError, match="calibration_missing.json.*cannot read"):
        load_calibration(tmp_path / "calibration_missing.json")
