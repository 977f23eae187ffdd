"""The damped-velocity and ridge baselines against closed-form motion (issue 14)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hriml.data.sequence import MotionSequence
from hriml.data.windows import WindowDataset
from hriml.models.linear_baselines import DampedVelocity, LastFramesLinear
from hriml.training.fitted_baselines import fit_damped_velocity, fit_ridge
from hriml.training.metrics import constant_velocity, mpjpe_per_step, zero_velocity

BODY = np.array([[0, 0, 1.5], [0, 0, 1.7], [-0.2, 0, 1.45], [-0.22, 0, 1.15], [-0.22, 0.05, 0.9],
                 [0.2, 0, 1.45], [0.22, 0, 1.15], [0.22, 0.05, 0.9]], dtype=np.float32)  # UPPER8


def _windows(positions: np.ndarray) -> WindowDataset:
    """A body translated along ``positions`` ``(T, 3)``, as 30 + 15 frame windows at 15 FPS."""
    poses = (BODY[None] + positions[:, None, :]).astype(np.float32)
    return WindowDataset([MotionSequence(poses=poses, fps=15.0, layout="UPPER8", source="toy")], 30, 15)


def test_damped_velocity_spans_zero_and_constant_velocity():
    past = torch.from_numpy(np.random.default_rng(0).normal(size=(3, 30, 8, 3))).float()
    assert torch.allclose(DampedVelocity(15, 0.0)(past), zero_velocity(past, 15))
    assert torch.allclose(DampedVelocity(15, 1.0)(past), constant_velocity(past, 15), atol=1e-5)
    with pytest.raises(ValueError, match="decay"):
        DampedVelocity(15, 1.5)


def test_fitted_decay_recovers_the_motions_own():
    d = 0.8  # a walk slowing down: each step 0.8 times the one before
    steps = 0.05 * d ** np.arange(200)
    x = np.cumsum(steps)
    ds = _windows(np.stack([x, np.zeros_like(x), np.zeros_like(x)], 1))
    assert float(fit_damped_velocity(ds).decay) == pytest.approx(d, abs=2e-3)
    x = 0.02 * np.arange(200.0)  # constant velocity: d = 1
    assert float(fit_damped_velocity(_windows(np.stack([x, 0 * x, 0 * x], 1))).decay) == pytest.approx(1.0, abs=2e-3)


def test_ridge_learns_a_circle_that_beats_both_classic_baselines():
    t = np.arange(400) / 15.0
    circle = np.stack([np.cos(0.8 * t), np.sin(0.8 * t), 0 * t], 1) * 1.5  # walking a 1.5 m circle
    ds = _windows(circle.astype(np.float32))
    model = fit_ridge(ds, "UPPER8", n_frames=5)
    past, future = map(torch.stack, zip(*(ds[i] for i in range(len(ds)))))
    with torch.no_grad():
        ridge = mpjpe_per_step(model(past), future)[-1]
    zero = mpjpe_per_step(zero_velocity(past, 15), future)[-1]
    const = mpjpe_per_step(constant_velocity(past, 15), future)[-1]
    assert ridge < 0.1 * min(zero, const)


def test_a_fresh_linear_net_is_zero_velocity():
    net = LastFramesLinear(24, 15, n_frames=4)
    x = torch.randn(2, 30, 24)
    assert torch.equal(net(x), x[:, -1:].expand(-1, 15, -1))
    with pytest.raises(ValueError, match="needs 4 past frames"):
        net(torch.randn(2, 3, 24))


def test_fitted_baselines_are_rows_of_the_evaluation():
    from hriml.training.evaluation import evaluate_forecaster

    x = 0.02 * np.arange(120.0)
    ds = _windows(np.stack([x, 0 * x, 0 * x], 1))
    damped = fit_damped_velocity(ds)
    result = evaluate_forecaster(DampedVelocity(15, 0.0), ds, 15.0, others={"damped_velocity": damped})
    last = result["per_step"].query("step == 15").set_index("method")["mpjpe_mm"]
    assert list(last.index) == ["model", "zero_velocity", "constant_velocity", "damped_velocity"]
    assert last["damped_velocity"] == pytest.approx(last["constant_velocity"], abs=0.5)  # fitted d = 1
    assert last["model"] == pytest.approx(last["zero_velocity"])
