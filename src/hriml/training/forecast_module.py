"""LightningModule for the Seq2Seq pose forecaster (the seed's recipe: Adam, lr 0.005, MSE)."""

from __future__ import annotations

import math

import lightning as L
import torch

from hriml import kinds
from hriml.checks import NonFiniteError, finite_number, whole_number
from hriml.models.pose_forecaster import PoseForecaster
from hriml.models.registry import build_forecast_net
from hriml.models.seq2seq import gmm_nll
from hriml.skeleton import get_layout
from hriml.training.metrics import HORIZONS_MS, check_loss, horizon_frame, mpjpe_relative_per_step, reference_joint

__all__ = ["ForecastModule", "MODEL_KIND"]

MODEL_KIND = kinds.FORECASTER


class ForecastModule(L.LightningModule):
    """Trains a :class:`PoseForecaster` around the network described by ``net`` (a Hydra ``_target_`` dict).

    The loss is the MSE between predicted and true future poses in the scaled body frame (seed: MSE;
    ``loss="mpjpe"`` trains on the metric instead; ``loss="pose_root"`` on the pose-relative MPJPE plus the
    reference joint's (neck's) own error, two terms of equal weight, so the pose is not drowned by the body's
    translation, which dominates the world error on real motion). ``velocity_weight`` adds siMLPe's velocity
    term: that weight times the same error of the frame-to-frame differences of the prediction (Guo et al. 2023,
    Eq. 3). ``mirror`` (training only) mirrors half of each batch left-right in the body frame (x -> -x, left and
    right joints swapped), which doubles the motion a small real data set shows. A mixture-output network
    (``output: gmm``, for beam search) adds ``nll_weight`` times the mixture NLL. Adam at the seed's lr, decayed by
    a cosine schedule over ``max_steps`` unless ``scheduler="none"``.
    Validation logs MPJPE in mm at the seed's horizons (``val/mpjpe_mm_1000`` selects the best checkpoint).

    Every hyper-parameter is checked here, so a config and a checkpoint are held to the same rules; ``net``
    builds only a registered network (:func:`~hriml.models.registry.build_forecast_net`). A non-finite training
    loss or validation error stops the run with :class:`~hriml.checks.NonFiniteError` (a diverged run is
    never scored or kept as "best").
    """

    def __init__(
        self,
        net: dict,
        layout: str,
        t_in: int,
        t_out: int,
        fps: float,
        canonicalize: str = "translate_yaw",
        scale: tuple[float, float, float] = (1.0, 1.0, 1.0),
        lr: float = 0.005,
        weight_decay: float = 0.0,
        nll_weight: float = 1.0,
        scheduler: str = "cosine",
        loss: str = "mse",
        name: str = "",
        kind: str = MODEL_KIND,
        input_noise_m=None,
        velocity_weight: float = 0.0,
        mirror: bool = False,
    ):
        super().__init__()
        input_noise_m = _noise(input_noise_m)
        _check_hparams(layout, t_in, t_out, fps, scale, lr, weight_decay, scheduler, loss)
        finite_number("model.velocity_weight", velocity_weight, 0.0)
        if not isinstance(mirror, bool):
            raise ValueError(f"augment.mirror must be true or false, got {mirror!r}")
        self.save_hyperparameters()
        n_features = get_layout(layout).n_joints * 3
        self._swap = mirror_permutation(layout)
        self._ref = reference_joint(layout)[0]
        network = build_forecast_net(net, n_features=n_features, t_out=int(t_out), t_in=int(t_in))
        self.forecaster = PoseForecaster(network, layout, canonicalize, [float(s) for s in scale], t_in=int(t_in))
        self._val = None

    @property
    def gmm(self) -> bool:
        return getattr(self.forecaster.net, "output", "point") == "gmm"

    def forward(self, past: torch.Tensor) -> torch.Tensor:
        return self.forecaster(past)

    def _noisy(self, past: torch.Tensor) -> torch.Tensor:
        """Sensor-noise augmentation (training only): i.i.d. Gaussian noise per frame and joint with the SDs
        of ``input_noise_m`` along the body's lateral, forward and up axes (the clean last pose's frame), so a
        forecaster learns what a depth sensor facing the person delivers (the depth axis is the noisy one)."""
        sd = torch.as_tensor(self.hparams.input_noise_m, dtype=past.dtype, device=past.device)
        _, _, rot = self.forecaster.to_body(past)
        noise = torch.randn_like(past) * sd
        return past + torch.einsum("btji,bic->btjc", noise, rot)  # body -> world axes

    def _loss(self, past: torch.Tensor, future: torch.Tensor) -> torch.Tensor:
        fc = self.forecaster
        if self.training and self.hparams.get("input_noise_m"):
            past = self._noisy(past)
        x, origin, rot = fc.to_body(past)
        y = torch.einsum("btjk,bik->btji", future - origin[:, None, None, :], rot) / fc.scale
        if self.training and self.hparams.get("mirror"):
            x, y = self._mirrored(x, y)
        b, t, j, _ = x.shape
        x, y = x.reshape(b, t, j * 3), y.reshape(b, -1, j * 3)
        if self.gmm:
            pred, dist = fc.net.forward_with_dist(x)
            mse = torch.mean((pred - y) ** 2)
            nll = gmm_nll(y, dist["logits"], dist["means"], dist["log_scales"])
            self.log("train/nll", nll, prog_bar=False)
            return mse + self.hparams.nll_weight * nll
        pred, y = fc.net(x).reshape(b, -1, j, 3), y.reshape(b, -1, j, 3)
        loss = self._point_loss(pred, y)
        if self.hparams.get("velocity_weight"):  # siMLPe Eq. 3: the same error on frame-to-frame differences
            loss = loss + self.hparams.velocity_weight * self._point_loss(pred.diff(dim=1), y.diff(dim=1))
        return loss

    def _point_loss(self, pred: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """``pred``, ``y`` (B, T, J, 3) in the scaled body frame -> the configured loss (a scalar)."""
        kind, scale = self.hparams.loss, self.forecaster.scale
        if kind == "mse":
            return torch.mean((pred - y) ** 2)  # seed: MSE
        err = (pred - y) * scale  # metres
        if kind == "pose_root":  # pose-relative MPJPE (reference joint left out) + the reference joint's error
            r = self._ref
            ref = err[:, :, r : r + 1]
            rel = torch.cat([err[:, :, :r], err[:, :, r + 1 :]], dim=2) - ref
            return torch.linalg.vector_norm(rel, dim=-1).mean() + torch.linalg.vector_norm(ref, dim=-1).mean()
        return torch.linalg.vector_norm(err, dim=-1).mean()  # mean Euclidean joint error in metres

    def _mirrored(self, x: torch.Tensor, y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Half of the batch (drawn from the global RNG, so a resumed run draws the same) mirrored left-right:
        the body frame's lateral axis x negated and left / right joints swapped, which keeps the body frame's
        convention (right shoulder -> left shoulder along +x)."""
        flip = torch.rand(x.shape[0], device=x.device) < 0.5
        sign = torch.tensor([-1.0, 1.0, 1.0], dtype=x.dtype, device=x.device)

        def mirror(a: torch.Tensor) -> torch.Tensor:
            return torch.where(flip[:, None, None, None], a[:, :, self._swap] * sign, a)

        return mirror(x), mirror(y)

    def training_step(self, batch, batch_idx):
        loss = check_loss(self._loss(*batch), self.global_step, self.hparams.lr)
        self.log("train/loss", loss, prog_bar=True)
        return loss

    def on_validation_epoch_start(self) -> None:
        self._val = {"err": 0.0, "rel": 0.0, "n": 0, "loss": 0.0, "batches": 0}

    def validation_step(self, batch, batch_idx):
        past, future = batch
        pred = self.forecaster(past)
        err = torch.linalg.vector_norm(pred - future, dim=-1).mean(dim=(0, 2))  # per future frame
        if not bool(torch.isfinite(err).all()):
            raise NonFiniteError(f"validation at step {self.global_step}: the model's predictions are NaN or "
                                 "infinite (a diverged run); it is not scored")
        rel = mpjpe_relative_per_step(pred, future, self.hparams.layout)  # pose-relative (neck), per frame
        self._val["err"] = self._val["err"] + err * past.shape[0]
        self._val["rel"] = self._val["rel"] + rel * past.shape[0]
        self._val["n"] += past.shape[0]
        self._val["loss"] += float(self._loss(past, future))
        self._val["batches"] += 1

    def on_validation_epoch_end(self) -> None:
        v = self._val
        if not v or v["n"] == 0:
            return
        per_step, rel = v["err"] / v["n"], v["rel"] / v["n"]
        for ms in HORIZONS_MS:
            k = horizon_frame(ms, self.hparams.fps)
            if k <= len(per_step):
                self.log(f"val/mpjpe_mm_{ms}", per_step[k - 1] * 1000.0, prog_bar=ms == 1000)
                self.log(f"val/rel_mpjpe_mm_{ms}", rel[k - 1] * 1000.0)
        self.log("val/loss", v["loss"] / max(v["batches"], 1))

    def configure_optimizers(self):
        opt = torch.optim.Adam(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
        steps = getattr(self.trainer, "max_steps", -1) if self._trainer is not None else -1
        if self.hparams.scheduler == "none" or steps is None or steps <= 0:
            return opt
        # cosine decay of the seed's lr over the run: the last of 3000 batch-8 steps are not spent at lr 0.005
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=steps)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}


def mirror_permutation(layout: str) -> list[int]:
    """Joint order of ``layout`` with every ``l_*`` joint and its ``r_*`` twin swapped (the mirror image)."""
    joints = list(get_layout(layout).joints)
    twin = {"l_": "r_", "r_": "l_"}
    return [joints.index(twin[n[:2]] + n[2:]) if n[:2] in twin and twin[n[:2]] + n[2:] in joints else i
            for i, n in enumerate(joints)]


def _noise(input_noise_m):
    if input_noise_m is None:
        return None
    try:
        noise = [float(v) for v in input_noise_m]
    except (TypeError, ValueError):
        noise = []
    if len(noise) != 3 or any(not (0 <= v < math.inf) for v in noise):
        raise ValueError("augment.input_noise_m: expected three standard deviations >= 0 in metres "
                         f"(body lateral, forward, up), got {input_noise_m!r}")
    return noise if any(noise) else None


def _check_hparams(layout, t_in, t_out, fps, scale, lr, weight_decay, scheduler, loss) -> None:
    """One ValueError naming the first hyper-parameter that no forecaster can have."""
    get_layout(layout)  # KeyError naming the known layouts
    whole_number("t_in (past frames)", t_in, 2)
    whole_number("t_out (future frames)", t_out, 1)
    finite_number("fps", fps, 0.0, strict=True)
    finite_number("optim.lr", lr, 0.0, strict=True)
    finite_number("optim.weight_decay", weight_decay, 0.0)
    try:
        scales = [float(s) for s in scale]
    except (TypeError, ValueError):
        scales = []
    if len(scales) != 3 or not all(0 < s < math.inf for s in scales):
        raise ValueError(f"scale: expected three body-frame scales > 0, got {scale!r}")
    if scheduler not in ("cosine", "none"):
        raise ValueError(f"optim.scheduler must be cosine or none, got {scheduler!r}")
    if loss not in ("mse", "mpjpe", "pose_root"):
        raise ValueError(f"model.loss must be mse, mpjpe or pose_root, got {loss!r}")
