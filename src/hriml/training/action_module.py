"""Training the seed's (002, §5.2) action recognizer, and operator identification by T-pose (§3.4).

Recipe (§5.2): Adagrad, lr 3e-3, batch 512, cross-entropy, 100 epochs, on the synthetic action data of
``hriml.data.actions`` (CPU, Lightning). The held-out split is by subject: ``test_subjects`` of the 16
synthetic subjects (drawn with the seed) never appear in training. ``train_action`` writes into ``out_dir``:

- ``confusion.csv`` / ``confusion.md``: rows = true action, columns = predicted action, percent of the row,
  plus each class's accuracy (the diagonal) and its sample count. (The seed's Table II prints the transpose:
  its *columns* sum to 100, so its columns are the true classes.)
- ``action_classifier.pt``: ``{"kind", "state_dict", "hparams", "actions", "normalisation"}``, loadable with
  ``torch.load(path, weights_only=True)``; ``load_action_classifier`` rebuilds the network.

``train_action_task`` is the run of ``hriml-train task=action`` (``conf/task/action.yaml``): ``train_action``
into the run folder, plus ``metrics.json`` and, with ``logger.enabled``, one MLflow run (``MlflowClient``:
parameters, the per-epoch training loss, the test metrics and the run folder's files).

Hand-written: the data split, the confusion tables and the run's files; Lightning runs the training loop and
MLflow stores the run.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Mapping, Sequence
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

__all__ = ["ActionModule", "train_action", "train_action_task", "confusion_matrix", "identify_operators",
           "load_action_classifier", "MODEL_KIND"]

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


def load_action_classifier(path) -> ActionClassifier:
    """The :class:`ActionClassifier` saved by ``train_action`` (``torch.load(weights_only=True)``), eval mode."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"action checkpoint {p}: no such file")
    ck = torch.load(p, map_location="cpu", weights_only=True)
    if not isinstance(ck, dict) or ck.get("kind") != MODEL_KIND:
        raise ValueError(f"action checkpoint {p}: expected kind {MODEL_KIND!r}, found "
                         f"{ck.get('kind') if isinstance(ck, dict) else type(ck).__name__!r}")
    hp = ck["hparams"]
    net = ActionClassifier(hp["n_joints"], tuple(hp["hidden"]), hp["n_classes"])
    net.load_state_dict(ck["state_dict"])
    return net.eval()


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
        out = Path(out_dir)
        extra = (f"Data: make_action_dataset(n_per_class={n_per_class}, seed={seed}); train {int(tr.sum())} samples, "
                 f"test {int(te.sum())} samples of subjects {', '.join(result['test_subjects'])}. "
                 f"Training: {epochs} epochs, batch {batch_size}, Adagrad lr {lr}, {t_train:.1f} s on CPU. "
                 f"Overall accuracy {acc:.2f} %.")
        _write_confusion(C, out, extra)
        _atomic_torch_save({
            "kind": MODEL_KIND, "state_dict": net.state_dict(),
            "hparams": {"n_joints": 15, "hidden": list(hidden), "n_classes": len(ACTIONS), "lr": lr,
                        "epochs": epochs, "batch_size": batch_size, "seed": seed, "n_per_class": n_per_class},
            "actions": list(ACTIONS), "normalisation": "hriml.data.actions.normalise_2d (neck, |neck-pelvis|)",
        }, out / "action_classifier.pt")  # fmt: skip
        result["out_dir"] = str(out)
    return result


def train_action_task(cfg, run_dir: Path) -> dict:
    """``hriml-train task=action``: :func:`train_action` with ``cfg.action`` into ``run_dir``, then
    ``metrics.json`` and (``cfg.logger.enabled``) an MLflow run; returns the metrics (``accuracy`` in %)."""
    from omegaconf import OmegaConf

    run_dir = Path(run_dir)
    a = OmegaConf.to_container(cfg.action, resolve=True)
    known = {"n_per_class", "epochs", "batch_size", "lr", "hidden", "n_subjects", "test_subjects", "log_every"}
    unknown = sorted(set(a) - known)
    if unknown:
        raise ValueError(f"action: unknown keys {unknown}; expected some of {sorted(known)}")
    a.setdefault("log_every", 10)
    log.info("action classifier: %d samples per class, %d epochs, batch %d, Adagrad lr %g", a.get("n_per_class", 8000),
             a.get("epochs", 100), a.get("batch_size", 512), a.get("lr", 3e-3))
    r = train_action(**{**a, "hidden": tuple(a.get("hidden", (256, 256, 128, 64)))}, seed=int(cfg.seed),
                     out_dir=run_dir)
    metrics = {"task": "action", "seed": int(cfg.seed), "accuracy": r["accuracy"],
               **{f"per_class/{k}": v for k, v in r["per_class"].items()}, "n_train": r["n_train"],
               "n_test": r["n_test"], "train_time_s": r["train_time_s"], "data_time_s": r["data_time_s"],
               "epochs": len(r["losses"]), "final_train_loss": r["losses"][-1] if r["losses"] else float("nan"),
               "test_subjects": r["test_subjects"], "checkpoint": str(run_dir / "action_classifier.pt")}
    atomic_write_text(run_dir / "metrics.json", json.dumps(metrics, indent=2, default=float))
    log.info("action classifier: %.2f %% on the held-out subjects %s (%d samples); trained in %.1f s\n%s",
             r["accuracy"], ", ".join(r["test_subjects"]), r["n_test"], r["train_time_s"],
             (run_dir / "confusion.md").read_text().split("\n\n", 1)[-1])
    if cfg.logger.get("enabled"):
        rid = _log_action_mlflow(cfg, run_dir, metrics, r["losses"])
        if rid:
            metrics["mlflow_run_id"] = rid
            atomic_write_text(run_dir / "metrics.json", json.dumps(metrics, indent=2, default=float))
    return metrics


def _log_action_mlflow(cfg, run_dir: Path, metrics: dict, losses: list[float]) -> str | None:
    """One MLflow run: the flattened config, the loss per epoch, the test metrics, the run folder's files."""
    from hriml.training.tracking import log_plain_run

    return log_plain_run(cfg, run_dir, metrics, what="action run", param_prefixes=("action.", "seed", "task."),
                         files=("confusion.csv", "confusion.md", "action_classifier.pt"),
                         curves={"train/loss": losses})


def _label_name(v) -> str | None:
    if v is None:
        return None
    if isinstance(v, str):
        return v
    v = int(v)
    return ACTIONS[v] if 0 <= v < len(ACTIONS) else None


def identify_operators(labels_per_person_over_time, n_operators: int) -> set:
    """Person ids that become operators: the first ``n_operators`` people seen in T-Pose (§3.4).

    ``labels_per_person_over_time``: either a sequence of frames, each a mapping ``person_id -> label``, or a
    mapping ``person_id -> sequence of labels`` (one per frame; ``None`` where the person is absent). A label
    is an action name or an index into ``ACTIONS`` (``-1`` = unknown). Rules: frames are scanned in order; a
    person's first T-Pose makes them an operator while fewer than ``n_operators`` are set (a T-pose is valid
    once: an operator stays one, and once the quota is full every later T-pose is ignored). Several new
    T-posers in one frame than free places: the lowest ids (sorted order) win.
    """
    if int(n_operators) != n_operators or n_operators < 0:
        raise ValueError(f"identify_operators: n_operators must be an integer >= 0, got {n_operators!r}")
    n_operators = int(n_operators)
    if isinstance(labels_per_person_over_time, Mapping):
        seqs = {pid: list(v) for pid, v in labels_per_person_over_time.items()}
        T = max((len(v) for v in seqs.values()), default=0)
        frames = [{pid: v[t] for pid, v in seqs.items() if t < len(v) and v[t] is not None} for t in range(T)]
    elif isinstance(labels_per_person_over_time, Sequence) and not isinstance(labels_per_person_over_time, str):
        frames = list(labels_per_person_over_time)
        for t, f in enumerate(frames):
            if not isinstance(f, Mapping):
                raise ValueError(f"identify_operators: frame {t} must map person id -> label, got {type(f).__name__}")
    else:
        raise ValueError("identify_operators: expected a sequence of {person_id: label} frames or a mapping "
                         f"person_id -> labels, got {type(labels_per_person_over_time).__name__}")
    ops: set = set()
    for f in frames:
        if len(ops) >= n_operators:
            break
        new = [pid for pid, lab in f.items() if _label_name(lab) == "T-Pose" and pid not in ops]
        for pid in sorted(new, key=lambda p: (str(type(p)), p)):
            if len(ops) < n_operators:
                ops.add(pid)
    return ops
