"""The deployable forecaster: body-centred normalisation around a sequence network.

``PoseForecaster`` maps past poses ``(B, T_in, J, 3)`` in any frame (metres, z up) to future poses
``(B, T_out, J, 3)`` in the same frame. Before the network it moves each window into a *canonical body
frame* taken from the last observed pose: origin at the joints' centroid, rotated about z so that the
shoulder line (right -> left) points along +x; coordinates are then divided by per-axis scales learnt from
the training data. After the network it undoes both. This makes the forecast independent of where the
person stands and which way they face, which the seed's camera-frame input does not need but a model
trained on one data set and run on another does. Written by hand (a few tensor ops); everything is plain
torch so it exports to ONNX as one graph.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from hriml.skeleton import get_layout

__all__ = ["PoseForecaster", "canonical_frame"]


def canonical_frame(last: torch.Tensor, r_sh: int, l_sh: int, yaw: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
    """Origin ``(B, 3)`` and rotation ``(B, 3, 3)`` of the body frame of poses ``last`` ``(B, J, 3)``.

    ``x_canonical = (x - origin) @ R.T``. The rotation is about z only, built from the unit shoulder
    direction (no atan2, so it exports to ONNX); with ``yaw=False`` it is the identity.
    """
    origin = last.mean(dim=1)
    b = last.shape[0]
    if not yaw:
        return origin, torch.eye(3, dtype=last.dtype, device=last.device).expand(b, 3, 3)
    d = last[:, l_sh, :2] - last[:, r_sh, :2]
    d = d / d.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    c, s = d[:, 0], d[:, 1]
    zero, one = torch.zeros_like(c), torch.ones_like(c)
    rot = torch.stack(
        [torch.stack([c, s, zero], -1), torch.stack([-s, c, zero], -1), torch.stack([zero, zero, one], -1)], 1
    )
    return origin, rot


class PoseForecaster(nn.Module):
    """Body-frame normalisation + a sequence network ``(B, T, F) -> (B, t_out, F)`` with ``F = 3 J``."""

    def __init__(self, net: nn.Module, layout: str, canonicalize: str = "translate_yaw", scale=(1.0, 1.0, 1.0),
                 t_in: int = 1):
        super().__init__()
        self.t_in = int(t_in)  # frames the network was trained on; predict() refuses shorter windows
        if canonicalize not in ("none", "translate", "translate_yaw"):
            raise ValueError(f"canonicalize must be none, translate or translate_yaw, got {canonicalize!r}")
        self.net = net
        self.layout = get_layout(layout).name
        self.n_joints = get_layout(layout).n_joints
        self.canonicalize = canonicalize
        lay = get_layout(layout)
        self._r_sh, self._l_sh = lay.index("r_shoulder"), lay.index("l_shoulder")
        self.register_buffer("scale", torch.as_tensor(scale, dtype=torch.float32).reshape(3))

    @property
    def t_out(self) -> int:
        return self.net.t_out

    def to_body(self, past: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Canonical, scaled ``past`` ``(B, T, J, 3)`` plus the ``origin`` and ``rot`` to undo it."""
        origin, rot = canonical_frame(past[:, -1], self._r_sh, self._l_sh, yaw=self.canonicalize == "translate_yaw")
        if self.canonicalize == "none":
            origin = torch.zeros_like(origin)
        x = torch.einsum("btjk,bik->btji", past - origin[:, None, None, :], rot)
        return x / self.scale, origin, rot

    def from_body(self, y: torch.Tensor, origin: torch.Tensor, rot: torch.Tensor) -> torch.Tensor:
        y = y * self.scale
        return torch.einsum("btji,bik->btjk", y, rot) + origin[:, None, None, :]

    def forward(self, past: torch.Tensor) -> torch.Tensor:
        b, t, j, _ = past.shape
        x, origin, rot = self.to_body(past)
        y = self.net(x.reshape(b, t, j * 3)).reshape(b, -1, j, 3)
        return self.from_body(y, origin, rot)

    def check_input(self, past: torch.Tensor, min_frames: int = 1, what: str = "past poses") -> None:
        """Raise ``ValueError`` unless ``past`` is ``(B, T>=min_frames, J, 3)`` for this layout and finite."""
        if past.ndim != 4 or past.shape[2] != self.n_joints or past.shape[3] != 3:
            raise ValueError(
                f"{what}: expected shape (B, T, {self.n_joints}, 3) for layout {self.layout}, got {tuple(past.shape)}"
            )
        if past.shape[1] < min_frames:
            raise ValueError(f"{what}: window of {past.shape[1]} frames is shorter than the model's input of "
                             f"{min_frames}")
        if not torch.isfinite(past).all():
            raise ValueError(f"{what}: contains NaN/inf joints; the forecaster needs complete poses (fill gaps first)")

    @torch.no_grad()
    def predict(self, past) -> np.ndarray:
        """NumPy in, NumPy out: ``(T, J, 3)`` or ``(B, T, J, 3)`` past poses -> future poses of the same rank.

        Checks the layout, the window length (at least the ``t_in`` frames the model was trained on; the
        last ``t_in`` are used) and that no joint is missing, each with a clear ``ValueError``.
        """
        arr = np.asarray(past, dtype=np.float32)
        single = arr.ndim == 3
        x = torch.from_numpy(arr[None] if single else arr)
        self.check_input(x, min_frames=self.t_in)
        was_training = self.training
        self.eval()
        y = self(x[:, -self.t_in:]).numpy()
        self.train(was_training)
        return y[0] if single else y

    def beam_search(self, past: torch.Tensor, beam_width: int, top_k: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
        """Top ``top_k`` trajectories ``(B, K, t_out, J, 3)`` and log-likelihoods ``(B, K)`` of a mixture net."""
        b, t, j, _ = past.shape
        x, origin, rot = self.to_body(past)
        traj, scores = self.net.beam_search(x.reshape(b, t, j * 3), beam_width=beam_width, top_k=top_k)
        k = traj.shape[1]
        y = traj.reshape(b * k, -1, j, 3)
        out = self.from_body(y, origin.repeat_interleave(k, 0), rot.repeat_interleave(k, 0))
        return out.reshape(b, k, -1, j, 3), scores
