"""Algorithm 1 (priority-redundancy association) on maps encoded from rendered ground truth: decoding what
the targets encode must give the people back (a round trip independent of any trained network)."""

from __future__ import annotations

import numpy as np
import pytest

from hriml.data.pose3d_targets import encode_targets
from hriml.data.scenes import make_scene_sequence, render
from hriml.models.pose3d import Pose3DNet, limbs_of
from hriml.perception.pose3d_inference import associate, find_peaks, paf_samples, paf_scores


def _frame(seed: int, n: int = 3):
    sc = make_scene_sequence(n, 1.0, fps=10, seed=seed)
    r = render(sc, 0)
    W, H = sc.camera.image_size
    t = encode_targets(r["joints_2d"], r["joints_3d"], r["visible"], limbs_of(), Pose3DNet.map_size(H, W))
    return sc, r, t


def test_find_peaks_is_subpixel_exact_on_a_gaussian():
    h, w, stride = 20, 30, 8
    ys, xs = np.mgrid[0:h, 0:w]
    x0, y0 = 11.3, 7.6  # map pixels
    hm = np.exp(-((xs - x0) ** 2 + (ys - y0) ** 2) / 2.0)[None]
    (pk,) = find_peaks(hm, 0.3, stride)
    assert len(pk) == 1
    np.testing.assert_allclose(pk[0, :2], [(x0 + 0.5) * stride - 0.5, (y0 + 0.5) * stride - 0.5], atol=1e-6)


@pytest.mark.parametrize("order", ["depth", "paf"])
def test_round_trip_recovers_every_person_with_a_visible_root(order):
    errs, hidden_errs = [], []
    for seed in range(4):
        sc, r, t = _frame(seed)
        people = associate(t["heatmaps"], t["pafs"], t["locmaps"], sc.camera.intrinsics.K, order=order)
        assert len(people) == int(r["visible"][:, 0].sum())  # a person needs a visible root (the neck)
        if order == "depth":
            depths = [p.root_depth for p in people]
            assert depths == sorted(depths)  # near to far
        for p in people:
            g = int(np.argmin([np.linalg.norm(p.joints_3d[0] - gt[0]) for gt in r["joints_3d"]]))
            e = np.linalg.norm(p.joints_3d - r["joints_3d"][g], axis=1)
            errs.append(e)
            hidden_errs.append(e[~r["visible"][g]])  # read from the base pose or the limb: redundancy
    e = np.concatenate(errs)
    assert np.mean(e) < 0.01 and np.percentile(e, 90) < 0.02
    h = np.concatenate(hidden_errs)
    assert len(h) > 0 and np.median(h) < 0.02


def _two_joint_maps(dx_px: float, paf_cover: float):
    """Maps of one 'person' on a 2-joint chain (neck -> nose of PANOPTIC15 is joint 0 -> 1): the neck peak at
    map (10, 10), the nose peak ``dx_px`` image pixels to the right; the PAF points along +x on the first
    ``paf_cover`` of the segment."""
    h, w = 32, 128
    ys, xs = np.mgrid[0:h, 0:w]
    hm = np.zeros((15, h, w))
    pf = np.zeros((28, h, w))
    lm = np.zeros((45, h, w))
    lm[2::3] = 3.0  # every joint 3 m deep
    x0 = 10
    x1 = x0 + dx_px / 8.0
    hm[0] = np.exp(-((xs - x0) ** 2 + (ys - 10) ** 2) / 2.0)
    hm[1] = np.exp(-((xs - x1) ** 2 + (ys - 10) ** 2) / 2.0)
    li = limbs_of().index((0, 1))
    on = (ys == 10) & (xs >= x0) & (xs <= x0 + paf_cover * (x1 - x0))
    pf[2 * li][on] = 1.0
    return hm, pf, lm


def test_connections_pass_openposes_sample_share_and_length_prior():
    K = np.array([[200.0, 0, 511.5], [0, 200.0, 127.5], [0, 0, 1]])
    hm, pf, lm = _two_joint_maps(80.0, 1.0)
    assert associate(hm, pf, lm, K)[0].detected[1]  # a short limb with a full PAF connects
    li = limbs_of().index((0, 1))
    hm, pf, lm = _two_joint_maps(80.0, 0.6)  # PAF mean ~0.6 > paf_min, but only 60 % of the samples
    assert paf_scores(pf[2 * li:2 * li + 2], np.array([[83.5, 83.5]]), np.array([[163.5, 83.5]]))[0, 0] > 0.5
    assert not associate(hm, pf, lm, K)[0].detected[1]
    assert associate(hm, pf, lm, K, min_frac=0.5)[0].detected[1]
    hm, pf, lm = _two_joint_maps(800.0, 1.0)  # a perfect PAF, but 800 px long in a 256 px high image:
    assert not associate(hm, pf, lm, K, paf_min=0.2)[0].detected[1]  # 1 + min(0.5 * 256 / 800 - 1, 0) = 0.16
    assert associate(hm, pf, lm, K, paf_min=0.1)[0].detected[1]
    assert associate(hm, pf, lm, K, paf_min=0.2, length_prior=False)[0].detected[1]


def test_paf_samples_are_the_dot_products_along_the_segment():
    pf = np.zeros((2, 4, 8))
    pf[0] = 1.0  # the field points along +x everywhere
    V, n = paf_samples(pf, np.array([[3.5, 3.5]]), np.array([[35.5, 3.5], [3.5, 27.5]]), stride=8, samples=5)
    assert V.shape == (1, 2, 5) and np.allclose(V[0, 0], 1.0) and np.allclose(V[0, 1], 0.0)
    assert np.allclose(n, [[32.0, 24.0]])


def test_empty_frame_and_bad_input():
    sc, r, t = _frame(0)
    zero = {k: np.zeros_like(v) for k, v in t.items()}
    assert associate(zero["heatmaps"], zero["pafs"], zero["locmaps"], sc.camera.intrinsics.K) == []
    with pytest.raises(ValueError, match="associate"):
        associate(t["heatmaps"][:5], t["pafs"], t["locmaps"], sc.camera.intrinsics.K)
    with pytest.raises(ValueError, match="order"):
        associate(t["heatmaps"], t["pafs"], t["locmaps"], sc.camera.intrinsics.K, order="score")
    with pytest.raises(ValueError, match="heatmaps"):
        find_peaks(np.zeros((4, 4)))


def test_hriml_bench_pose3d_writes_its_table(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "bench"
    r = subprocess.run([sys.executable, "-m", "hriml.apps.bench", "pose3d", "--calls", "2", "--out", str(out)],
                       capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    import pandas as pd

    df = pd.read_csv(out / "pose3d_runtime.csv")
    assert list(df["people"]) == [1, 2, 3, 4]
    assert (df["people_found"] <= df["people"]).all()
    assert (df[["cnn_ort_ms", "association_ms", "tracker_ms"]] > 0).all().all()


def test_bench_times_the_association_on_a_given_models_maps(tmp_path):
    import torch

    from hriml.bench.pose3d import bench_pose3d
    from hriml.runtime.export_pose3d import export_pose3d

    torch.manual_seed(0)
    onnx_path = tmp_path / "small.onnx"
    export_pose3d(Pose3DNet(width=0.5, stages=1, head_channels=16, res_blocks=1).eval(), onnx_path,
                  checks=((1, 64, 96),))
    df = bench_pose3d(people=(2,), calls=1, threads=1, model=onnx_path)
    assert {"association_cnn_ms", "people_found_cnn"} <= set(df.columns) and (df["association_cnn_ms"] > 0).all()
    with pytest.raises(FileNotFoundError, match="no such ONNX"):
        bench_pose3d(people=(1,), calls=1, model=tmp_path / "missing.onnx")


def test_find_peaks_finds_the_same_maxima_as_scipys_maximum_filter():
    from scipy.ndimage import maximum_filter

    rng = np.random.default_rng(3)
    hm = rng.random((15, 32, 57)) ** 4  # many local maxima, some on the border
    hm[2, 5, 7] = hm[2, 5, 8] = 0.9  # a plateau: both pixels are maxima for maximum_filter too
    ref = (hm == maximum_filter(hm, size=(1, 3, 3), mode="constant", cval=-np.inf)) & (hm > 0.3)
    got = find_peaks(hm, alpha_d=0.3)
    for j in range(15):
        assert len(got[j]) == int(ref[j].sum())
        assert np.allclose(np.sort(got[j][:, 2]), np.sort(hm[j][ref[j]]))
