"""Forecasting metrics and the two classical baselines.

- MPJPE (mean per-joint position error): mean Euclidean distance between predicted and true joints, per
  future frame, in metres (tables print millimetres).
- Accuracy within a radius: the share of predicted joints that lie within ``radius`` (default 10 cm) of the
  true joint. The seed reports "prediction accuracy" without defining it; hriml uses this definition and
  prints it next to every table.
- Horizons: future frame ``k`` (1-based) at ``fps`` lies ``k / fps`` seconds ahead; the seed's horizons of
  330, 720 and 1000 ms map at 15 FPS to frames 5 (333 ms), 11 (733 ms) and 15 (1000 ms).
- World and pose-relative: MPJPE in the world frame is what the robot's sensor sees (the body's translation
  included); *pose-relative* MPJPE (:func:`mpjpe_relative_per_step`) subtracts the reference joint
  (:func:`reference_joint`: the neck where the layout has one, as the seed's eight upper-body joints do, else
  the layout's root) from every joint of prediction and truth and leaves the reference itself out: the pose
  alone, as motion-prediction benchmarks report it (Human3.6M's root-relative MPJPE).
- Missing data: a NaN *target* joint (a joint the recording lacks) is left out of the mean; a non-finite
  *prediction* where the target is known is a :class:`~hriml.checks.NonFiniteError` (a diverged or corrupt
  model is never scored, and never scored as perfect).
- Baselines: zero-velocity (repeat the last observed pose) and constant-velocity (extrapolate the last
  observed frame-to-frame velocity).
"""

from __future__ import annotations

import numpy as np
import torch

from hriml.checks import NonFiniteError
from hriml.skeleton import get_layout

__all__ = [
    "HORIZONS_MS",
    "horizon_frame",
    "mpjpe_per_step",
    "accuracy_per_step",
    "zero_velocity",
    "constant_velocity",
    "BASELINES",
    "check_loss",
    "reference_joint",
    "pose_relative",
    "mpjpe_relative_per_step",
    "mpjpe_per_joint",
]

HORIZONS_MS = (330, 720, 1000)


def horizon_frame(ms: float, fps: float) -> int:
    """1-based future frame closest to ``ms`` milliseconds ahead at ``fps`` (330 ms at 15 FPS -> 5)."""
    k = int(round(ms / 1000.0 * fps))
    if k < 1:
        raise ValueError(f"horizon {ms} ms is shorter than one frame at {fps} FPS")
    return k


def _dist(pred: torch.Tensor, target: torch.Tensor, what: str = "prediction") -> tuple[torch.Tensor, torch.Tensor]:
    """Joint distances ``(..., T, J)`` and the mask of known targets; a non-finite prediction of a known
    target joint raises :class:`NonFiniteError`."""
    if pred.shape != target.shape:
        raise ValueError(f"prediction shape {tuple(pred.shape)} differs from target shape {tuple(target.shape)}")
    known = torch.isfinite(target).all(dim=-1)
    bad = known & ~torch.isfinite(pred).all(dim=-1)
    if bool(bad.any()):
        n, total = int(bad.sum()), int(known.sum())
        raise NonFiniteError(f"{what}: {n} of {total} predicted joints are NaN or infinite where the truth is "
                             "known (a diverged or corrupt model); it is not scored")
    d = torch.linalg.vector_norm(torch.where(known[..., None], pred - target, torch.zeros_like(pred)), dim=-1)
    return d, known


def _per_step(values: torch.Tensor, known: torch.Tensor) -> torch.Tensor:
    dims = [i for i in range(values.ndim) if i != values.ndim - 2]
    return values.sum(dim=dims) / known.sum(dim=dims).clamp_min(1)


def mpjpe_per_step(pred: torch.Tensor, target: torch.Tensor, what: str = "prediction") -> torch.Tensor:
    """MPJPE per future frame ``(T,)`` in metres for poses ``(B, T, J, 3)``; NaN targets are ignored, a
    non-finite prediction of a known joint raises :class:`~hriml.checks.NonFiniteError`."""
    d, known = _dist(pred, target, what)
    return _per_step(d, known)


def reference_joint(layout: str) -> tuple[int, str]:
    """``(index, name)`` of the joint that pose-relative errors subtract: the neck, else the layout's root."""
    lay = get_layout(layout)
    if "neck" in lay.joints:
        return lay.index("neck"), "neck"
    root = list(lay.parents).index(-1)
    return root, lay.joints[root]


def pose_relative(poses: torch.Tensor, layout: str) -> torch.Tensor:
    """``poses`` ``(..., J, 3)`` minus their reference joint (:func:`reference_joint`), joint by joint."""
    k, _ = reference_joint(layout)
    return poses - poses[..., k : k + 1, :]


def mpjpe_relative_per_step(pred: torch.Tensor, target: torch.Tensor, layout: str,
                            what: str = "prediction") -> torch.Tensor:
    """Pose-relative MPJPE per future frame ``(T,)`` in metres: both sides relative to the reference joint,
    the reference joint itself left out (its error is zero by construction)."""
    _dist(pred, target, what)  # a non-finite prediction is an error before anything is subtracted
    k, _ = reference_joint(layout)
    keep = [j for j in range(pred.shape[-2]) if j != k]
    d, known = _dist(pose_relative(pred, layout)[..., keep, :], pose_relative(target, layout)[..., keep, :], what)
    return _per_step(d, known)


def mpjpe_per_joint(pred: torch.Tensor, target: torch.Tensor, what: str = "prediction") -> torch.Tensor:
    """MPJPE ``(T, J)`` in metres per future frame and joint, over the windows (the batch axis)."""
    d, known = _dist(pred, target, what)
    return (d.sum(dim=0) / known.sum(dim=0).clamp_min(1)).reshape(d.shape[-2], d.shape[-1])


def accuracy_per_step(pred: torch.Tensor, target: torch.Tensor, radius: float = 0.10,
                      what: str = "prediction") -> torch.Tensor:
    """Share of predicted joints within ``radius`` metres of the truth, per future frame ``(T,)``."""
    d, known = _dist(pred, target, what)
    return _per_step(((d <= radius) & known).float(), known)


def check_loss(loss: torch.Tensor, step: int, lr: float) -> torch.Tensor:
    """``loss`` if finite; else :class:`~hriml.checks.NonFiniteError` naming the step and the learning rate
    (every task's ``training_step`` calls this: a diverged run stops instead of being scored)."""
    if not bool(torch.isfinite(loss.detach()).all()):
        raise NonFiniteError(f"training diverged at step {step}: train/loss is {float(loss.detach())} "
                             f"(lr={lr:g}); lower the learning rate or check the data")
    return loss


def zero_velocity(past: torch.Tensor, t_out: int) -> torch.Tensor:
    """Repeat the last observed pose ``t_out`` times: ``(B, T_in, J, 3) -> (B, t_out, J, 3)``."""
    return past[:, -1:].expand(-1, t_out, -1, -1).clone()


def constant_velocity(past: torch.Tensor, t_out: int) -> torch.Tensor:
    """Extrapolate the last frame-to-frame velocity: ``x_{T+k} = x_T + k (x_T - x_{T-1})``."""
    if past.shape[1] < 2:
        raise ValueError("constant_velocity needs at least 2 past frames")
    v = past[:, -1] - past[:, -2]
    k = torch.arange(1, t_out + 1, dtype=past.dtype, device=past.device).view(1, -1, 1, 1)
    return past[:, -1:] + k * v[:, None]


BASELINES = {"zero_velocity": zero_velocity, "constant_velocity": constant_velocity}


def summarize(per_step: dict[str, np.ndarray], fps: float, horizons_ms=HORIZONS_MS) -> dict[str, float]:
    """Flatten per-step curves into ``{"mpjpe_mm_330": ..., "acc_pct": ...}`` at the given horizons."""
    out = {}
    mp, acc = np.asarray(per_step["mpjpe"]), np.asarray(per_step["accuracy"])
    for ms in horizons_ms:
        k = horizon_frame(ms, fps)
        if k <= len(mp):
            out[f"mpjpe_mm_{ms}"] = float(mp[k - 1] * 1000.0)
            out[f"acc_pct_{ms}"] = float(acc[k - 1] * 100.0)
    out["mpjpe_mm_mean"] = float(mp.mean() * 1000.0)
    out["acc_pct"] = float(acc.mean() * 100.0)
    return out
