"""Fit the simple baselines of :mod:`hriml.models.linear_baselines` on a training split of windows.

- :func:`fit_damped_velocity`: the decay ``d`` in ``[0, 1]`` that minimises the mean world-frame MPJPE over the
  training windows' future (a bounded scalar search, ``scipy.optimize.minimize_scalar``).
- :func:`fit_ridge`: a :class:`~hriml.models.pose_forecaster.PoseForecaster` around a
  :class:`~hriml.models.linear_baselines.LastFramesLinear` whose weights solve the ridge normal equations
  ``(X^T X + alpha n I) W = X^T Y`` in the forecaster's body frame (features and targets centred, so the bias
  is not penalised), ``X`` the last frames relative to the last, ``Y`` the future relative to the last.
- :func:`fit_last_frames`: the same solve for a :class:`LastFramesLinear` inside another forecaster (siMLPe's
  ``linear_history`` part), in that forecaster's scaled body frame.

Both are fitted on the training split only; the test split is never looked at.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.optimize import minimize_scalar

from hriml.checks import finite_number
from hriml.models.linear_baselines import DampedVelocity, LastFramesLinear
from hriml.models.pose_forecaster import PoseForecaster
from hriml.training.metrics import mpjpe_per_step

__all__ = ["fit_damped_velocity", "fit_last_frames", "fit_ridge"]


def _windows(ds, max_windows: int | None, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """All (or a seeded sample of ``max_windows``) training windows as ``(past, future)`` tensors."""
    idx = np.arange(len(ds))
    if max_windows is not None and len(idx) > max_windows:
        idx = np.sort(np.random.default_rng(seed).choice(idx, size=max_windows, replace=False))
    past, future = zip(*(ds[int(i)] for i in idx))
    return torch.stack(past), torch.stack(future)


def fit_damped_velocity(ds, max_windows: int | None = 20000, seed: int = 0) -> DampedVelocity:
    """The damped-velocity forecaster whose decay fits the training windows ``ds`` best (mean MPJPE)."""
    past, future = _windows(ds, max_windows, seed)
    model = DampedVelocity(ds.t_out)

    def loss(d: float) -> float:
        model.decay.fill_(float(d))
        with torch.no_grad():
            return float(mpjpe_per_step(model(past), future).mean())

    best = minimize_scalar(loss, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-4})
    model.decay.fill_(float(best.x))
    return model.eval()


def fit_ridge(ds, layout: str, n_frames: int = 10, alpha: float = 1e-3, canonicalize: str = "translate_yaw",
              max_windows: int | None = 50000, seed: int = 0) -> PoseForecaster:
    """A ridge regression from the last ``n_frames`` poses to the future, in the body frame (``alpha``: the
    penalty relative to the mean feature variance)."""
    j = ds[0][0].shape[1]
    net = LastFramesLinear(3 * j, ds.t_out, n_frames)
    fc = PoseForecaster(net, layout, canonicalize, t_in=max(n_frames, 2))
    fit_last_frames(fc, net, ds, alpha, max_windows, seed)
    return fc.eval()


def fit_last_frames(fc: PoseForecaster, linear: LastFramesLinear, ds, alpha: float = 1e-3,
                    max_windows: int | None = 50000, seed: int = 0) -> LastFramesLinear:
    """Set ``linear`` (a :class:`LastFramesLinear` inside ``fc``'s network, or the network itself) to the ridge
    regression of the training windows ``ds``' future on their past, both in ``fc``'s scaled body frame; returns
    it. The penalty ``alpha`` is relative to the mean feature variance, so it does not depend on the scale."""
    finite_number("ridge alpha", alpha, 0.0)
    past, future = _windows(ds, max_windows, seed)
    with torch.no_grad():
        x_body, origin, rot = fc.to_body(past)
        y_body = torch.einsum("btjk,bik->btji", future - origin[:, None, None, :], rot) / fc.scale
        b = x_body.shape[0]
        x_flat = x_body.reshape(b, x_body.shape[1], -1)
        x = linear.features(x_flat).double()
        y = (y_body.reshape(b, ds.t_out, -1) - x_flat[:, -1:]).reshape(b, -1).double()
        xm, ym = x.mean(0), y.mean(0)
        xc, yc = x - xm, y - ym
        gram = xc.T @ xc
        penalty = alpha * float(torch.diagonal(gram).mean()) * torch.eye(gram.shape[0], dtype=gram.dtype)
        w = torch.linalg.solve(gram + penalty, xc.T @ yc)  # ridge normal equations
        linear.linear.weight.copy_(w.T.float())
        linear.linear.bias.copy_((ym - xm @ w).float())
    return linear
