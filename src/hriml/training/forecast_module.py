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
from hriml.training.metrics import HORIZONS_MS, check_loss, horizon_frame

__all__ = ["ForecastModule", "MODEL_KIND"]

MODEL_KIND = kinds.FORECASTER


class ForecastModule(L.LightningModule):
    """Trains a :class:`PoseForecaster` around the network described by ``net`` (a Hydra ``_target_`` dict).

    The loss is the MSE between predicted and true future poses in the scaled body frame (seed: MSE;
    ``loss="mpjpe"`` trains on the metric instead). A mixture-output network (``output: gmm``, for beam search)
    adds ``nll_weight`` times the mixture NLL. Adam at the seed's lr, decayed by a cosine schedule over
    ``max_steps`` unless ``scheduler="none"``.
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
    ):
        super().__init__()
        input_noise_m = _noise(input_noise_m)
        _check_hparams(layout, t_in, t_out, fps, scale, lr, weight_decay, scheduler, loss)
        self.save_hyperparameters()
        n_features = get_layout(layout).n_joints * 3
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
        b, t, j, _ = x.shape
        x, y = x.reshape(b, t, j * 3), y.reshape(b, -1, j * 3)
        if self.gmm:
            pred, dist = fc.net.forward_with_dist(x)
            mse = torch.mean((pred - y) ** 2)
            nll = gmm_nll(y, dist["logits"], dist["means"], dist["log_scales"])
            self.log("train/nll", nll, prog_bar=False)
            return mse + self.hparams.nll_weight * nll
        pred = fc.net(x)
        if self.hparams.loss == "mpjpe":  # mean Euclidean joint error in metres
            return torch.linalg.vector_norm((pred - y).reshape(b, -1, j, 3) * fc.scale, dim=-1).mean()
        return torch.mean((pred - y) ** 2)  # seed: MSE

    def training_step(self, batch, batch_idx):
        loss = check_loss(self._loss(*batch), self.global_step, self.hparams.lr)
        self.log("train/loss", loss, prog_bar=True)
        return loss

    def on_validation_epoch_start(self) -> None:
        self._val = {"err": 0.0, "n": 0, "loss": 0.0, "batches": 0}

    def validation_step(self, batch, batch_idx):
        past, future = batch
        pred = self.forecaster(past)
        err = torch.linalg.vector_norm(pred - future, dim=-1).mean(dim=(0, 2))  # per future frame
        self._val["err"] = self._val["err"] + err * past.shape[0]
        self._val["n"] += past.shape[0]
        self._val["loss"] += float(self._loss(past, future))
        self._val["batches"] += 1

    def on_validation_epoch_end(self) -> None:
        v = self._val
        if not v or v["n"] == 0:
            return
        per_step = v["err"] / v["n"]
        if not bool(torch.isfinite(per_step).all()):
            raise NonFiniteError(f"validation at step {self.global_step}: the model's predictions are NaN or "
                                 "infinite (a diverged run); it is not scored")
        for ms in HORIZONS_MS:
            k = horizon_frame(ms, self.hparams.fps)
            if k <= len(per_step):
                self.log(f"val/mpjpe_mm_{ms}", per_step[k - 1] * 1000.0, prog_bar=ms == 1000)
        self.log("val/loss", v["loss"] / max(v["batches"], 1))

    def configure_optimizers(self):
        opt = torch.optim.Adam(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
        steps = getattr(self.trainer, "max_steps", -1) if self._trainer is not None else -1
        if self.hparams.scheduler == "none" or steps is None or steps <= 0:
            return opt
        # cosine decay of the seed's lr over the run: the last of 3000 batch-8 steps are not spent at lr 0.005
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=steps)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}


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
    if loss not in ("mse", "mpjpe"):
        raise ValueError(f"model.loss must be mse or mpjpe, got {loss!r}")
