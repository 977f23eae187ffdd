"""Training the seed's (002, §5.2) action recognizer (its operator identification by T-pose, §3.4, and the
classifier's loader are in :mod:`hriml.perception.operators`).

Recipe (§5.2): Adagrad, lr 3e-3, batch 512, cross-entropy, 100 epochs, on the synthetic action data of
``hriml.data.actions`` (CPU, Lightning). The held-out split is by subject: ``test_subjects`` of the 16
synthetic subjects (drawn with the seed) never appear in training. ``train_action`` writes into ``out_dir``:

- ``confusion.csv`` / ``confusion.md``: rows = true action, columns = predicted action, percent of the row,
  plus each class's accuracy (the diagonal) and its sample count. (The seed's Table II prints the transpose:
  its *columns* sum to 100, so its columns are the true classes.)
- ``action_classifier.pt``: ``{"kind", "state_dict", "hparams", "actions", "normalisation"}``, loadable with
  ``torch.load(path, weights_only=True)``; :func:`~hriml.perception.operators.load_action_classifier`
  rebuilds the network.

``hriml-train task=action`` (``conf/task/action.yaml``, :class:`hriml.training.tasks.ActionTask`) runs
``train_action`` into the run folder, plus ``metrics.json`` and, with ``logger.enabled``, one MLflow run
(parameters, the per-epoch training loss, the test metrics and the run folder's files).

Hand-written: the data split, the confusion tables and the run's files; Lightning runs the training loop and
MLflow stores the run.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, TensorDataset

from hriml import kinds
from hriml.data.actions import ACTIONS, make_action_dataset
from hriml.files import atomic_write, atomic_write_text
from hriml.models.action import ActionClassifier, features_2d
from hriml.training.metrics import check_loss

__all__ = ["ActionModule", "train_action", "confusion_matrix", "MODEL_KIND"]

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


class _EpochLog(L.Callback):
    """Keeps the mean training loss of every epoch; logs a line every ``every`` epochs (0: never)."""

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
    """Generate the data, train with Lightning on the CPU, evaluate on held-out subjects.

    Returns ``{"accuracy", "per_class" (action -> %), "confusion" (counts, rows true), "train_time_s",
    "n_train", "n_test", "test_subjects", "model" (the trained ActionClassifier), "out_dir", "losses" (mean
    training loss per epoch)}``. ``log_every``: log a progress line every that many epochs (0: silent).
    """
    if not 0 < test_subjects < n_subjects:
        raise ValueError(f"train_action: test_subjects must be in 1..{n_subjects - 1}, got {test_subjects}")
    t0 = time.perf_counter()
    X, y, meta = make_action_dataset(n_per_class, seed=seed, n_subjects=n_subjects)
    t_data = time.perf_counter() - t0
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7E5]))
    test_ids = np.sort(rng.choice(n_subjects, test_subjects, replace=False))
    test = np.isin(meta["subject"], test_ids)
    feats, ok = features_2d(X)
    tr, te = ~test & ok, test & ok
    L.seed_everything(seed, workers=False, verbose=False)
    module = ActionModule(15, hidden, len(ACTIONS), lr)
    ds = TensorDataset(torch.from_numpy(feats[tr]), torch.from_numpy(y[tr]))
    loader = DataLoader(ds, batch_size=batch_size, shuffle=True, generator=torch.Generator().manual_seed(seed))
    progress = _EpochLog(log_every)
    trainer = L.Trainer(max_epochs=epochs, accelerator="cpu", devices=1, logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False, deterministic=False,
                        callbacks=[progress])
    t1 = time.perf_counter()
    trainer.fit(module, loader)
    t_train = time.perf_counter() - t1
    net = module.net.eval()
    pred = net.predict(X[test])
    C = confusion_matrix(y[test], pred)
    acc = float(np.trace(C) / max(C.sum(), 1) * 100.0)
    per_class = {a: float(100.0 * C[i, i] / max(C[i].sum(), 1)) for i, a in enumerate(ACTIONS)}
    result = {
        "accuracy": acc, "per_class": per_class, "confusion": C, "train_time_s": t_train, "data_time_s": t_data,
        "n_train": int(tr.sum()), "n_test": int(te.sum()),
        "test_subjects": [meta["subject_ids"][i] for i in test_ids], "model": net, "out_dir": None,
        "losses": progress.losses,
    }  # fmt: skip
    if out_dir is not None:
        hp = {"n_joints": 15, "hidden": list(hidden), "n_classes": len(ACTIONS), "lr": lr, "epochs": epochs,
              "batch_size": batch_size, "seed": seed, "n_per_class": n_per_class}
        _write_classifier(result, Path(out_dir), hp)
    return result


def _write_classifier(result: dict, out: Path, hp: dict) -> None:
    """``confusion.{csv,md}`` and ``action_classifier.pt`` of :func:`train_action`'s ``result`` (``hp``: its
    settings) into ``out``; sets ``result["out_dir"]``."""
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
    result["out_dir"] = str(out)
