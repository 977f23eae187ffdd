"""The simple forecasters a user would try before a neural one, as ``nn.Module`` s (fitted in
:mod:`hriml.training.fitted_baselines`).

- :class:`DampedVelocity` ``(B, T, J, 3) -> (B, t_out, J, 3)``, world frame: the last frame-to-frame velocity
  ``v = x_T - x_{T-1}``, decayed by ``d`` per frame: ``x_{T+k} = x_T + v (d + d^2 + ... + d^k)``. ``d = 0``
  is zero-velocity, ``d = 1`` constant-velocity.
- :class:`LastFramesLinear` ``(B, T, F) -> (B, t_out, F)``, the network of a :class:`PoseForecaster` (body
  frame): a linear map of the last ``n_frames`` poses, residual to the last one,
  ``y_k = x_T + W_k [x_{T-n+1} - x_T, ..., x_{T-1} - x_T] + b_k``; ridge regression fits ``W``, ``b``
  (the simplest learned model). ``W = 0, b = 0`` is zero-velocity.

Hand-written: each is a few lines of tensor algebra.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["DampedVelocity", "LastFramesLinear"]


class DampedVelocity(nn.Module):
    """``x_{T+k} = x_T + v sum_{i=1..k} d^i`` with ``v = x_T - x_{T-1}`` and ``0 <= d <= 1``."""

    def __init__(self, t_out: int, decay: float = 0.5):
        super().__init__()
        if not 0.0 <= float(decay) <= 1.0:
            raise ValueError(f"DampedVelocity: decay must be in [0, 1], got {decay!r}")
        self.t_out = int(t_out)
        self.register_buffer("decay", torch.tensor(float(decay)))

    def gains(self) -> torch.Tensor:
        """``(t_out,)``: ``sum_{i=1..k} d^i`` for ``k = 1..t_out``."""
        return torch.cumsum(self.decay ** torch.arange(1, self.t_out + 1, dtype=torch.float32), 0)

    def forward(self, past: torch.Tensor) -> torch.Tensor:
        last, v = past[:, -1:], past[:, -1:] - past[:, -2:-1]
        return last + v * self.gains().to(past.dtype).view(1, -1, 1, 1)


class LastFramesLinear(nn.Module):
    """``y_k = x_T + W_k [x_{T-n+1..T-1} - x_T] + b_k`` over flattened features ``F``."""

    output = "point"

    def __init__(self, n_features: int, t_out: int, n_frames: int = 10):
        super().__init__()
        if int(n_frames) < 2:
            raise ValueError(f"LastFramesLinear: n_frames must be >= 2, got {n_frames!r}")
        self.n_features, self.t_out, self.n_frames = int(n_features), int(t_out), int(n_frames)
        self.linear = nn.Linear((self.n_frames - 1) * self.n_features, self.t_out * self.n_features)
        nn.init.zeros_(self.linear.weight)
        nn.init.zeros_(self.linear.bias)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, (n_frames - 1) F)``: the last frames before the last, relative to the last."""
        if x.shape[1] < self.n_frames:
            raise ValueError(f"LastFramesLinear: needs {self.n_frames} past frames, got {x.shape[1]}")
        last = x[:, -1:]
        return (x[:, -self.n_frames:-1] - last).reshape(x.shape[0], -1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        delta = self.linear(self.features(x)).reshape(x.shape[0], self.t_out, self.n_features)
        return x[:, -1:] + delta
