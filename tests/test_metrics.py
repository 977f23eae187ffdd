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
