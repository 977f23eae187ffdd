"""Training the seed's (002, §5.2) action recognizer (its operator identification by T-pose, §3.4, and the
classifier's loader are in :mod:`hriml.perception.operators`).

Recipe (§5.2): Adagrad, lr 3e-3, batch 512, cross-entropy, 100 epochs, on the synthetic action data of
``hriml.data.actions`` (CPU, Lightning). The held-out split is by subject
(:class:`~hriml.data.action_samples.ActionDataModule`): ``test_subjects`` of the 16 synthetic subjects (drawn
with the seed) never appear in training.

``hriml-train task=action`` (``conf/task/action.yaml``, :class:`hriml.training.tasks.ActionTask`) trains it with
the shared runner (:func:`hriml.training.runner.run_task`: Lightning's trainer from ``trainer/action.yaml`` and
``callbacks/action.yaml``, resume from ``ckpt_path``, fit, best checkpoint, one MLflow run); :func:`train_action`
is the same run from Python. The run folder gets:

- ``checkpoints/last.ckpt``: written at the end of every epoch (resume with ``ckpt_path=last``); there is no
  validation split, so the best checkpoint is the last one.
- ``confusion.csv`` / ``confusion.md``: rows = true action, columns = predicted action, percent of the row,
  plus each class's accuracy (the diagonal) and its sample count. (The seed's Table II prints the transpose:
  its *columns* sum to 100, so its columns are the true classes.)
- ``action_classifier.pt``: ``{"kind", "state_dict", "hparams", "actions", "normalisation"}``, loadable with
  ``torch.load(path, weights_only=True)``; :func:`~hriml.perception.operators.load_action_classifier`
  rebuilds the network (``hriml-export`` reads it too).
- ``metrics.json`` and ``config.yaml``; with ``logger.enabled``, an MLflow run (the parameters, the per-epoch
  training loss, the test metrics and these files).

Hand-written: the data split, the confusion tables and the run's files; Lightning runs the training loop and
MLflow stores the run.
"""

from __future__ import annotations

import logging
import tempfile
import time
from pathlib import Path

import lightning as L
import numpy as np
import torch
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from hydra.utils import instantiate
from omegaconf import DictConfig

from hriml import kinds
from hriml.data.actions import ACTIONS
from hriml.files import atomic_write, atomic_write_text
from hriml.models.action import ActionClassifier
from hriml.training.checkpoint import load_checkpoint
from hriml.training.metrics import check_loss
from hriml.training.runner import run_task

__all__ = ["ActionModule", "EpochLog", "build_action_module", "load_best", "evaluate_action", "train_action",
           "write_classifier", "confusion_matrix", "MODEL_KIND"]

log = logging.getLogger("hriml.train")

MODEL_KIND = kinds.ACTION_CLASSIFIER


class ActionModule(L.LightningModule):
    """Wraps :class:`ActionClassifier`: cross-entropy, Adagrad at the seed's lr 3e-3."""

    def __init__(self, n_joints: int = 15, hidden=(256, 256, 128, 64), n_classes: int = len(ACTIONS),
                 lr: float = 3e-3):
        super().__init__()
        self.save_hyperparameters()
        self.net = ActionClassifier(n_joints, hidden, n_classes)
        self.loss = torch.nn.CrossEntropyLoss()

    def forward(self, x):
        return self.net(x)

    def training_step(self, batch, batch_idx):
        x, y = batch
        loss = check_loss(self.loss(self.net(x), y), self.global_step, self.hparams.lr)
        self.log("train/loss", loss, on_step=False, on_epoch=True)
        return loss

    def configure_optimizers(self):
        return torch.optim.Adagrad(self.parameters(), lr=self.hparams.lr)


class EpochLog(L.Callback):
    """Keeps the mean training loss of every epoch (``losses``, also in each checkpoint, so a resumed run has them
    all); logs a line every ``every`` epochs (0: never)."""

    def __init__(self, every: int = 0):
        self.every, self.losses = int(every), []
        self.t0 = time.perf_counter()

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        loss = trainer.callback_metrics.get("train/loss")
        self.losses.append(float(loss) if loss is not None else float("nan"))
        e = trainer.current_epoch + 1
        if self.every and (e % self.every == 0 or e == trainer.max_epochs):
            log.info("epoch %d/%d: train loss %.4f (%.1f s)", e, trainer.max_epochs, self.losses[-1],
                     time.perf_counter() - self.t0)

    def state_dict(self) -> dict:
        return {"losses": list(self.losses)}

    def load_state_dict(self, state_dict: dict) -> None:
        self.losses = list(state_dict["losses"])


def confusion_matrix(y_true, y_pred, n_classes: int = len(ACTIONS)) -> np.ndarray:
    """Counts ``(n_classes, n_classes)``: rows true, columns predicted (labels ``-1`` are not counted)."""
    y_true, y_pred = np.asarray(y_true), np.asarray(y_pred)
    C = np.zeros((n_classes, n_classes), dtype=np.int64)
    ok = (y_pred >= 0) & (y_true >= 0)
    np.add.at(C, (y_true[ok], y_pred[ok]), 1)
    return C


def _write_confusion(C: np.ndarray, out: Path, extra: str = "") -> dict:
    pct = 100.0 * C / np.maximum(C.sum(axis=1, keepdims=True), 1)
    acc = {a: float(pct[i, i]) for i, a in enumerate(ACTIONS)}
    lines = ["true\\predicted," + ",".join(ACTIONS) + ",n"]
    for i, a in enumerate(ACTIONS):
        lines.append(a + "," + ",".join(f"{v:.2f}" for v in pct[i]) + f",{int(C[i].sum())}")
    atomic_write_text(out / "confusion.csv", "\n".join(lines) + "\n")
    md = ["# Action recognition: confusion on the held-out subjects", "",
          "Rows: true action; columns: predicted action; percent of the row (the seed's Table II is the transpose).",
          "", "| true \\ predicted | " + " | ".join(ACTIONS) + " | n |", "|---" * (len(ACTIONS) + 2) + "|"]
    for i, a in enumerate(ACTIONS):
        md.append(f"| {a} | " + " | ".join(f"{v:.1f}" for v in pct[i]) + f" | {int(C[i].sum())} |")
    md += ["", "Per-class accuracy (%): " + ", ".join(f"{a} {v:.1f}" for a, v in acc.items()), ""]
    if extra:
        md += [extra, ""]
    atomic_write_text(out / "confusion.md", "\n".join(md))
    return acc


def _atomic_torch_save(obj, path: Path) -> None:
    atomic_write(path, lambda tmp: torch.save(obj, tmp))


def build_action_module(hidden, lr: float, seed: int) -> ActionModule:
    """An untrained :class:`ActionModule` whose weights are drawn right after seeding everything with ``seed``."""
    L.seed_everything(seed, workers=False, verbose=False)
    return ActionModule(15, tuple(int(h) for h in hidden), len(ACTIONS), lr)


def load_best(module: ActionModule, path: str | Path) -> list[float]:
    """Load the weights of the run's checkpoint ``path`` into ``module``; return the run's mean training loss per
    epoch (the :class:`EpochLog` state in it: every epoch, also those before a resume)."""
    ckpt = load_checkpoint(path)
    module.load_state_dict(ckpt["state_dict"])
    return list(ckpt.get("callbacks", {}).get(EpochLog.__qualname__, {}).get("losses", []))


def evaluate_action(net: ActionClassifier, test_pixels: np.ndarray, test_labels: np.ndarray) -> dict:
    """``{"accuracy", "per_class" (action -> %), "confusion" (counts, rows true)}`` of ``net`` on the test samples
    (one that cannot be normalised is predicted ``-1`` and not counted)."""
    pred = net.eval().predict(test_pixels)
    C = confusion_matrix(test_labels, pred)
    acc = float(np.trace(C) / max(C.sum(), 1) * 100.0)
    per_class = {a: float(100.0 * C[i, i] / max(C[i].sum(), 1)) for i, a in enumerate(ACTIONS)}
    return {"accuracy": acc, "per_class": per_class, "confusion": C}


def train_action(
    n_per_class: int = 8000,
    epochs: int = 100,
    batch_size: int = 512,
    seed: int = 0,
    out_dir=None,
    lr: float = 3e-3,
    hidden=(256, 256, 128, 64),
    n_subjects: int = 16,
    test_subjects: int = 4,
    log_every: int = 0,
) -> dict:
    """``hriml-train task=action logger=none`` with these settings, from Python: the same task, trainer and
    callbacks (:func:`~hriml.training.runner.run_task`) into the run folder ``out_dir`` (``None``: a temporary
    folder, removed afterwards).

    Returns ``{"accuracy", "per_class" (action -> %), "confusion" (counts, rows true), "train_time_s",
    "data_time_s", "n_train", "n_test", "test_subjects", "model" (the trained ActionClassifier), "out_dir", "losses"
    (mean training loss per epoch)}``. ``log_every``: log a progress line every that many epochs (0: silent).
    """
    settings = {"n_per_class": int(n_per_class), "epochs": int(epochs), "batch_size": int(batch_size),
                "lr": repr(float(lr)), "hidden": "[" + ",".join(str(int(h)) for h in hidden) + "]",
                "n_subjects": int(n_subjects), "test_subjects": int(test_subjects), "log_every": int(log_every)}
    cfg = _compose_train(["task=action", "logger=none", f"seed={int(seed)}",
                          *(f"action.{k}={v}" for k, v in settings.items())])
    task = instantiate(cfg.task)
    with tempfile.TemporaryDirectory(prefix="hriml_action_") as tmp:
        run_task(task, cfg, out_dir if out_dir is not None else tmp)
    return {**task.result, "out_dir": None if out_dir is None else str(out_dir)}


def _compose_train(overrides: list[str]) -> DictConfig:
    """``hriml-train``'s config with ``overrides`` (inside a Hydra app or ``initialize()`` block: with its own)."""
    if GlobalHydra.instance().is_initialized():
        return compose("train", overrides=overrides)
    with initialize_config_module("hriml.conf", version_base="1.3"):
        return compose("train", overrides=overrides)


def write_classifier(result: dict, out: Path, settings: dict, seed: int) -> None:
    """``confusion.{csv,md}`` and ``action_classifier.pt`` (the trained ``result["model"]``) of an action run's
    ``result`` (see :func:`train_action`; ``settings``: its ``action`` config, ``seed`` its seed) into ``out``."""
    hp = {"n_joints": 15, "hidden": [int(h) for h in settings["hidden"]], "n_classes": len(ACTIONS),
          "lr": settings["lr"], "epochs": settings["epochs"], "batch_size": settings["batch_size"], "seed": int(seed),
          "n_per_class": settings["n_per_class"]}
    extra = (f"Data: make_action_dataset(n_per_class={hp['n_per_class']}, seed={hp['seed']}); train "
             f"{result['n_train']} samples, test {result['n_test']} samples of subjects "
             f"{', '.join(result['test_subjects'])}. Training: {hp['epochs']} epochs, batch {hp['batch_size']}, "
             f"Adagrad lr {hp['lr']}, {result['train_time_s']:.1f} s on CPU. "
             f"Overall accuracy {result['accuracy']:.2f} %.")
    _write_confusion(result["confusion"], out, extra)
    _atomic_torch_save({
        "kind": MODEL_KIND, "state_dict": result["model"].state_dict(), "hparams": hp,
        "actions": list(ACTIONS), "normalisation": "hriml.data.actions.normalise_2d (neck, |neck-pelvis|)",
    }, out / "action_classifier.pt")  # fmt: skip
