"""siMLPe: the non-recurrent MLP baseline of Guo et al., "Back to MLP: A Simple Baseline for Human Motion
Prediction" (WACV 2023), in hriml's forecaster interface.

The model maps the last ``t_in`` poses ``past`` (B, T_in, F) — F = 3 * joints, in the scaled body frame —
to the next ``t_out`` poses (B, t_out, F). It has no recurrence: the whole window is one matrix.

With N = max(t_in, t_out) frames and D the orthonormal DCT-II matrix of size N, D[k, i] = w_k cos(pi (i + 1/2) k / N),
w_0 = sqrt(1/N), w_k = sqrt(2/N):

    x   = [x_1 .. x_T, x_T .. x_T]          pad with the last pose to N frames (only when t_out > t_in)
    z   = D x                               DCT along time                     (B, N, F)
    z   = W_in z                            linear along the feature axis      (F -> H)
    h_0 = z^T                               time on the last axis              (B, F, N)
    h_l = h_{l-1} + LN(T_l h_{l-1})         block l: temporal FC (N x N) + layer norm, residual
    h   = h_0 + h_L                         the outer residual around the blocks
    y   = D^T (W_out h^T)                   linear along the feature axis (H -> F), IDCT (D^-1 = D^T)
    out = x_T + y[:, :t_out]                residual on the last observed pose, first t_out frames
    out = L(x) + y[:, :t_out]               with linear_history = n > 0: residual on a linear forecast instead,
                                            L(x) = x_T + W [x_{T-n+1} - x_T, ..., x_{T-1} - x_T] + b
                                            (a LastFramesLinear; ridge-fitted before training, see below)

``norm_axis`` picks the layer norm's axis: ``spatial`` (over the F features of each DCT coefficient, the
paper's best) or ``temporal`` (over the N coefficients of each feature).

Follows the official implementation (github.com/dulucas/siMLPe, ``exps/baseline_h36m/model.py``, ``mlp.py``,
``train.py``): the DCT on the input and the IDCT on the output as fixed matmuls (``get_dct_matrix``,
``deriv_input`` / ``deriv_output`` with the last input frame as offset); ``motion_fc_in`` / ``motion_fc_out``
along the feature axis (``temporal_fc=False``), the ``arr0`` / ``arr1`` permutes around the blocks; each
``MLPblock`` is ``x + norm0(fc0(x))`` with ``fc0 = Temporal_FC`` (N x N) and its weights Xavier-uniform with
gain 1e-8, bias 0; the ``LN`` (spatial, axis 1 of (B, F, N)) and ``LN_v2`` (temporal, last axis) norms with
eps 1e-5 and a learnt scale and shift; the outer residual ``motion_feats + motion_transformer(motion_feats)``.
Differences: the official ``motion_fc_out`` is Xavier with gain 1e-8; here it is exactly zero, so a fresh model
*is* the zero-velocity forecaster (like :class:`~hriml.models.seq2seq.Seq2SeqForecaster`'s residual head).
The official default is 48 blocks (hidden width = the feature dimension, time width = the input length) and a
position + velocity loss; hriml's config (``conf/model/simlpe.yaml``) uses 16 blocks for CPU training and
ForecastModule's losses (``mpjpe``, the official position term). Padding for t_out > t_in follows the
official code's "predict the input length and keep the first t_out" by growing the window with the last pose.

``linear_history`` (hriml's addition, not the paper's): on a few minutes of real motion, a ridge regression from
the last frames is as good as siMLPe (``experiments/real_motion``). With ``linear_history = n`` the MLP learns a
correction to that linear forecast: ``hriml-train`` solves the linear part's ridge normal equations on the
training split before the first step (``model.ridge_alpha``; :func:`hriml.training.fitted_baselines.fit_last_frames`),
and the zero-initialised MLP output makes the untrained model exactly that ridge forecaster.

Export: no data-dependent control flow; the DCT is a buffer, so the TorchScript exporter writes one graph.
A longer input uses its last ``t_in`` frames (a ``Slice``), so the exported graph keeps a dynamic time axis.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from hriml.models.linear_baselines import LastFramesLinear

__all__ = ["SiMLPe", "dct_matrix"]


def dct_matrix(n: int) -> Tensor:
    """The orthonormal DCT-II matrix (n, n): D[k, i] = w_k cos(pi (i + 1/2) k / n); D D^T = I, so IDCT = D^T."""
    k = torch.arange(n, dtype=torch.float64)[:, None]
    i = torch.arange(n, dtype=torch.float64)[None, :]
    d = torch.cos(math.pi * (i + 0.5) * k / n) * math.sqrt(2.0 / n)
    d[0] = d[0] / math.sqrt(2.0)  # w_0 = sqrt(1/n)
    return d.float()


class AxisLayerNorm(nn.Module):
    """Layer norm of a (B, F, N) tensor over ``axis`` (1: features, "spatial"; 2: DCT coefficients,
    "temporal"), with a learnt scale and shift of that axis' size; the official ``LN`` / ``LN_v2``."""

    def __init__(self, size: int, axis: int, eps: float = 1e-5):
        super().__init__()
        self.axis, self.eps = axis, eps
        shape = [1, 1, 1]
        shape[axis] = size
        self.alpha = nn.Parameter(torch.ones(shape))
        self.beta = nn.Parameter(torch.zeros(shape))

    def forward(self, x: Tensor) -> Tensor:
        mean = x.mean(dim=self.axis, keepdim=True)
        var = ((x - mean) ** 2).mean(dim=self.axis, keepdim=True)
        return (x - mean) / torch.sqrt(var + self.eps) * self.alpha + self.beta


class MLPBlock(nn.Module):
    """h -> h + LN(T h): a linear layer along the time (DCT) axis of h (B, F, N), a layer norm, a residual."""

    def __init__(self, n_features: int, n_frames: int, norm_axis: str):
        super().__init__()
        self.temporal_fc = nn.Linear(n_frames, n_frames)
        self.norm = AxisLayerNorm(n_features, 1) if norm_axis == "spatial" else AxisLayerNorm(n_frames, 2)
        nn.init.xavier_uniform_(self.temporal_fc.weight, gain=1e-8)  # official: each block starts near identity
        nn.init.zeros_(self.temporal_fc.bias)

    def forward(self, h: Tensor) -> Tensor:
        return h + self.norm(self.temporal_fc(h))


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


class SiMLPe(nn.Module):
    """siMLPe pose forecaster, past (B, T, F) -> future (B, t_out, F); the last ``t_in`` frames are used.

    ``t_in`` is the data's window length (ForecastModule passes it, like ``n_features`` and ``t_out``);
    ``n_blocks`` MLP blocks, layer norm along ``norm_axis`` (``spatial`` | ``temporal``); ``hidden_dim`` channels
    inside the blocks (``None``: the feature dimension F, as in the paper, where F = 66 for 22 joints; a wider
    H gives a few-joint layout such as UPPER8, F = 24, the paper's capacity); ``linear_history`` > 0: the
    output is a residual on a linear forecast from that many last frames (``self.linear``) instead of on the
    last pose.
    """

    output = "point"  # no likelihood: no beam search

    def __init__(self, n_features: int, t_out: int, t_in: int, n_blocks: int = 16, norm_axis: str = "spatial",
                 hidden_dim: int | None = None, linear_history: int = 0):
        super().__init__()
        hidden_dim = n_features if hidden_dim is None else hidden_dim
        for name, value, low in [("n_features", n_features, 1), ("t_out", t_out, 1), ("t_in", t_in, 1),
                                 ("n_blocks", n_blocks, 0), ("hidden_dim", hidden_dim, 1),
                                 ("linear_history", linear_history, 0)]:
            if isinstance(value, bool) or int(value) != value or value < low:
                raise ValueError(f"SiMLPe: {name} must be an integer >= {low}, got {value!r}")
        if norm_axis not in ("spatial", "temporal"):
            raise ValueError(f"SiMLPe: norm_axis must be 'spatial' or 'temporal', got {norm_axis!r}")
        self.n_features, self.t_out, self.t_in = int(n_features), int(t_out), int(t_in)
        if linear_history and not 2 <= linear_history <= t_in:
            raise ValueError(f"SiMLPe: linear_history must be 0 (off) or 2..t_in = {t_in} frames, "
                             f"got {linear_history!r}")
        self.n_blocks, self.norm_axis, self.hidden_dim = int(n_blocks), norm_axis, int(hidden_dim)
        self.linear_history = int(linear_history)
        # the linear forecast the MLP corrects (zero-initialised: the last pose, until it is ridge-fitted)
        self.linear = LastFramesLinear(self.n_features, self.t_out, self.linear_history) if linear_history else None
        H = self.hidden_dim
        self.n_frames = N = max(self.t_in, self.t_out)  # the window the DCT covers (padded if t_out > t_in)
        self.register_buffer("dct", dct_matrix(N), persistent=False)  # fixed: rebuilt from N, not saved

        self.fc_in = nn.Linear(self.n_features, H)  # W_in, along the feature axis (F -> H)
        self.blocks = nn.Sequential(*[MLPBlock(H, N, norm_axis) for _ in range(self.n_blocks)])
        self.fc_out = nn.Linear(H, self.n_features)  # W_out, along the feature axis (H -> F)
        nn.init.zeros_(self.fc_out.weight)  # y = 0: a fresh model is the zero-velocity forecaster
        nn.init.zeros_(self.fc_out.bias)

    def _check_past(self, past: Tensor) -> None:
        if torch.jit.is_tracing() or torch.onnx.is_in_onnx_export():
            return
        if past.dim() != 3 or past.shape[1] < self.t_in or past.shape[2] != self.n_features:
            raise ValueError(f"SiMLPe: past must be shaped (batch, T >= t_in = {self.t_in}, {self.n_features}), "
                             f"got {tuple(past.shape)}")

    def forward(self, past: Tensor) -> Tensor:
        """past (B, T >= t_in, F) -> future (B, t_out, F)."""
        self._check_past(past)
        x = past[:, -self.t_in:]  # the last t_in frames, as the DCT is sized for them
        base = x[:, -1:] if self.linear is None else self.linear(x)  # x_T (B, 1, F) or L(x) (B, t_out, F)
        last = x[:, -1:]
        if self.n_frames > self.t_in:  # pad with the last pose to N frames
            x = torch.cat([x, last.repeat(1, self.n_frames - self.t_in, 1)], dim=1)
        z = self.fc_in(torch.matmul(self.dct, x))  # DCT along time, then W_in along features  (B, N, F)
        h = z.transpose(1, 2)  # arr0: (B, F, N), time on the last axis for the temporal FCs
        h = h + self.blocks(h)  # blocks, with the outer residual
        y = self.fc_out(h.transpose(1, 2))  # arr1, then W_out  (B, N, F)
        y = torch.matmul(self.dct.t(), y)  # IDCT (D^-1 = D^T)
        return base + y[:, :self.t_out]  # residual on the last observed pose (or the linear forecast)
