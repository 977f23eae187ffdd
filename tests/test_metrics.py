"""Metrics and baselines against closed-form cases."""

import numpy as np
import pytest
import torch

from hriml.training.metrics import (
    accuracy_per_step,
    constant_velocity,
    horizon_frame,
    mpjpe_per_step,
    summarize,
    zero_velocity,
)


def test_horizons_at_15_fps_map_to_frames_5_11_15():
    assert [horizon_frame(ms, 15) for ms in (330, 720, 1000)] == [5, 11, 15]
    assert horizon_frame(1000, 30) == 30
    with pytest.raises(ValueError):
        horizon_frame(10, 15)


def test_mpjpe_is_mean_euclidean_distance_per_step():
    target = torch.zeros(2, 3, 4, 3)
    pred = target.clone()
    pred[..., 0] = torch.tensor([0.1, 0.2, 0.3]).view(1, 3, 1)  # step k off by 0.1 k along x
    pred[1, :, 0, 1] = 0.4  # one joint of one sample also off along y
    d = np.sqrt(np.array([0.1, 0.2, 0.3])[:, None] ** 2 + 0.4 ** 2)
    expected = (3 * np.array([0.1, 0.2, 0.3]) * 2 + d[:, 0] + np.array([0.1, 0.2, 0.3])) / 8
    np.testing.assert_allclose(mpjpe_per_step(pred, target).numpy(), expected, rtol=1e-6)


def test_mpjpe_ignores_missing_targets():
    target = torch.zeros(1, 1, 2, 3)
    target[0, 0, 1] = float("nan")
    pred = torch.full_like(target, 0.0)
    pred[0, 0, 0, 2] = 0.5
    assert mpjpe_per_step(pred, target).item() == pytest.approx(0.5)


def test_accuracy_counts_joints_within_radius():
    target = torch.zeros(1, 2, 4, 3)
    pred = target.clone()
    pred[0, 0, :, 0] = torch.tensor([0.05, 0.099, 0.101, 0.5])
    pred[0, 1, :, 0] = 1.0
    np.testing.assert_allclose(accuracy_per_step(pred, target, 0.10).numpy(), [0.5, 0.0])


def test_baselines_are_exact_on_their_own_motion():
    t = torch.arange(10, dtype=torch.float32)
    static = torch.ones(2, 10, 3, 3)
    linear = torch.stack([0.1 * t, -0.2 * t, 0.05 * t], -1)[None, :, None, :].expand(2, 10, 3, 3)
    past, future = linear[:, :7], linear[:, 7:]
    assert torch.allclose(constant_velocity(past, 3), future, atol=1e-6)
    assert torch.allclose(zero_velocity(static[:, :7], 3), static[:, 7:])
    assert torch.allclose(zero_velocity(past, 3), past[:, -1:].expand(-1, 3, -1, -1))


def test_summarize_picks_the_horizon_frames():
    mp = np.arange(1, 16) / 1000.0
    out = summarize({"mpjpe": mp, "accuracy": np.ones(15)}, 15)
    assert out["mpjpe_mm_330"] == pytest.approx(5) and out["mpjpe_mm_1000"] == pytest.approx(15)
    assert out["acc_pct"] == pytest.approx(100)


# --- pose-relative MPJPE and the breakdowns (issue 14) --------------------------------------------------------

def _upper8(b=2, t=3, seed=0):
    return torch.from_numpy(np.random.default_rng(seed).normal(0, 0.3, (b, t, 8, 3))).float()


def test_reference_joint_is_the_neck_else_the_root():
    from hriml.training.metrics import reference_joint

    assert reference_joint("UPPER8")[1] == "neck" and reference_joint("INHARD17")[1] == "neck"


def test_pose_relative_error_ignores_the_bodys_translation_and_leaves_the_reference_out():
    from hriml.training.metrics import mpjpe_relative_per_step

    target = _upper8()
    shift = torch.tensor([0.3, -0.4, 0.0])  # the whole body 0.5 m off: world error 0.5 m, pose error 0
    assert torch.allclose(mpjpe_per_step(target + shift, target), torch.full((3,), 0.5))
    assert torch.allclose(mpjpe_relative_per_step(target + shift, target, "UPPER8"), torch.zeros(3), atol=1e-6)
    pred = target.clone()
    pred[..., 3, :] += torch.tensor([0.0, 0.0, 0.7])  # one of the 7 non-reference joints 0.7 m off
    assert torch.allclose(mpjpe_relative_per_step(pred, target, "UPPER8"), torch.full((3,), 0.1), atol=1e-6)
    neck = target.clone()
    neck[..., 0, :] += torch.tensor([0.0, 0.7, 0.0])  # the neck 0.7 m off moves every other joint relative to it
    assert torch.allclose(mpjpe_relative_per_step(neck, target, "UPPER8"), torch.full((3,), 0.7), atol=1e-6)


def test_per_joint_error_and_nan_prediction():
    from hriml.checks import NonFiniteError
    from hriml.training.metrics import mpjpe_per_joint, mpjpe_relative_per_step

    target = _upper8(b=4)
    pred = target.clone()
    pred[:2, :, 5, 0] += 0.2  # joint 5 off by 0.2 m in half the windows
    per_joint = mpjpe_per_joint(pred, target)
    assert per_joint.shape == (3, 8)
    assert torch.allclose(per_joint[:, 5], torch.full((3,), 0.1)) and per_joint[:, :5].abs().max() < 1e-7
    pred[0, 0, 2, 1] = float("nan")
    with pytest.raises(NonFiniteError):
        mpjpe_relative_per_step(pred, target, "UPPER8")


def test_evaluation_reports_world_and_pose_relative_per_file_and_joint(tmp_path):
    from hriml.data.sequence import MotionSequence
    from hriml.data.windows import WindowDataset
    from hriml.training.evaluation import evaluate_forecaster, write_results

    rng = np.random.default_rng(1)
    still = np.repeat(rng.normal(0, 0.2, (1, 8, 3)), 60, axis=0).astype(np.float32)  # a still body
    walk = still + (np.arange(60)[:, None, None] * np.array([0.02, 0.0, 0.0])).astype(np.float32)  # 0.3 m/s
    seqs = [MotionSequence(poses=p, fps=15.0, layout="UPPER8", source=f"/data/{n}.bvh")
            for p, n in ((still, "still"), (walk, "walk"))]
    ds = WindowDataset(seqs, 30, 15, stride=5, name="two files")

    class Still(torch.nn.Module):  # the zero-velocity forecaster as a "model"
        def forward(self, past):
            return zero_velocity(past, 15)

    result = evaluate_forecaster(Still(), ds, 15.0)
    per_file = result["per_file"].query("method == 'model' and step == 15").set_index("file")
    assert per_file.loc["still.bvh", "mpjpe_mm"] == pytest.approx(0.0, abs=1e-3)
    assert per_file.loc["walk.bvh", "mpjpe_mm"] == pytest.approx(15 * 20.0, rel=1e-4)  # 15 frames x 2 cm
    assert per_file.loc["walk.bvh", "rel_mpjpe_mm"] == pytest.approx(0.0, abs=1e-3)  # a pure translation
    metrics = write_results(result, tmp_path, 15.0)
    assert metrics["model/rel_mpjpe_mm_1000"] == pytest.approx(0.0, abs=1e-3)
    assert metrics["model/mpjpe_mm_1000"] == pytest.approx(150.0, rel=1e-4)  # half the windows walk
    assert "the neck subtracted" in (tmp_path / "summary.md").read_text()
    assert {"per_joint.md", "per_file.md", "per_file.csv", "per_joint.csv"} <= {p.name for p in tmp_path.iterdir()}
