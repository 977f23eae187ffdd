"""Fit the simple baselines of :mod:`hriml.models.linear_baselines` on a training split of windows.

- :func:`fit_damped_velocity`: the decay ``d`` in ``[0, 1]`` that minimises the mean world-frame MPJPE over the
  training windows' future (a bounded scalar search, ``scipy.optimize.minimize_scalar``).
- :func:`fit_ridge`: a :class:`~hriml.models.pose_forecaster.PoseForecaster` around a
  :class:`~hriml.models.linear_baselines.LastFramesLinear` whose weights solve the ridge normal equations
  ``(X^T X + alpha n I) W = X^T Y`` in the forecaster's body frame (features and targets centred, so the bias
  is not penalised), ``X`` the last frames relative to the last, ``Y`` the future relative to the last.

Both are fitted on the training split only; the test split is never looked at.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.optimize import minimize_scalar

from hriml.models.linear_baselines import DampedVelocity, LastFramesLinear
from hriml.models.pose_forecaster import PoseForecaster
from hriml.training.metrics import mpjpe_per_step

__all__ = ["fit_damped_velocity", "fit_ridge"]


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
    past, future = _windows(ds, max_windows, seed)
    j = past.shape[2]
    net = LastFramesLinear(3 * j, ds.t_out, n_frames)
    fc = PoseForecaster(net, layout, canonicalize, t_in=max(n_frames, 2))
    with torch.no_grad():
        x_body, origin, rot = fc.to_body(past)
        y_body = torch.einsum("btjk,bik->btji", future - origin[:, None, None, :], rot)
        b = x_body.shape[0]
        x = net.features(x_body.reshape(b, x_body.shape[1], -1)).double()
        y = (y_body.reshape(b, ds.t_out, -1) - x_body.reshape(b, x_body.shape[1], -1)[:, -1:]).reshape(b, -1).double()
        xm, ym = x.mean(0), y.mean(0)
        xc, yc = x - xm, y - ym
        gram = xc.T @ xc
        penalty = alpha * float(torch.diagonal(gram).mean()) * torch.eye(gram.shape[0], dtype=gram.dtype)
        w = torch.linalg.solve(gram + penalty, xc.T @ yc)  # ridge normal equations
        net.linear.weight.copy_(w.T.float())
        net.linear.bias.copy_((ym - xm @ w).float())
    return fc.eval()
