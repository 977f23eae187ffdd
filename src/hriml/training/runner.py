"""One runner for every ``hriml-train`` task (the task objects of :mod:`hriml.training.tasks`).

:func:`run_task` prepares the run folder (``config.yaml``, the seed, torch's threads), then

- a :class:`LightningTask` (the forecaster, the 3D pose CNN, the action classifier): builds Lightning's trainer
  from ``cfg.trainer``, ``cfg.callbacks`` and ``cfg.logger`` (checkpoints in ``<run>/checkpoints``), resumes from
  ``ckpt_path``, logs the config as the MLflow run's parameters, fits, picks the best checkpoint (the
  ``ModelCheckpoint``'s, else ``last.ckpt``) and has the task evaluate it;
- a :class:`PlainTask` (the QTC HMMs, trained without the shared trainer): runs it;

and writes the finished run to MLflow with :func:`hriml.training.tracking.write_run` when ``logger.enabled``
(into the run Lightning's logger opened, or a new one), adding ``mlflow_run_id`` to ``metrics.json``.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import lightning as L
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from lightning.pytorch.loggers import MLFlowLogger
from omegaconf import DictConfig, OmegaConf

from hriml.files import atomic_write_text
from hriml.mlflow_uri import kept_tracking_uri
from hriml.training.tracking import ensure_experiment, flatten, log_run, resolve_tracking_uri, unlogged, write_run

__all__ = ["Task", "LightningTask", "PlainTask", "Fitted", "Outcome", "run_task", "run_dir_of", "resume_path",
           "lightning_trainer", "config_params"]

log = logging.getLogger("hriml.train")


@dataclass
class Fitted:
    """A Lightning task's model and data (from :meth:`LightningTask.setup`), and what the fit made of them."""

    module: L.LightningModule
    datamodule: L.LightningDataModule
    n_params: int
    fit_seconds: float = 0.0
    steps: int = 0
    best: str = ""  # the checkpoint to evaluate
    best_score: float = math.inf  # its monitored validation value (inf: never validated)
    monitor: str = ""  # the ModelCheckpoint's monitored key, e.g. val/mpjpe_mm_1000


@dataclass
class Outcome:
    """A task's metrics (already in ``<run>/metrics.json``) and what goes with them to its MLflow run."""

    metrics: dict
    files: list = field(default_factory=list)  # paths; those that exist go to the run's root
    figures: list = field(default_factory=list)  # paths, to figures/
    curves: dict | None = None  # name -> value per step (a plain task's own training curve)


class Task:
    """A ``hriml-train`` task, built from ``cfg.task`` (its ``_target_``; ``name`` is the task's name).
    ``objective``: the metrics key a sweep (``-m``) optimises."""

    name = "task"
    objective = ""

    def __init__(self, name: str | None = None):
        if name is not None:
            self.name = str(name)


class LightningTask(Task):
    """A task trained by the shared Lightning trainer (``cfg.trainer``, ``cfg.callbacks``, ``ckpt_path``)."""

    def setup(self, cfg: DictConfig, resume: str | None) -> Fitted:
        """The LightningModule and the data module of this run (``resume``: the checkpoint the fit resumes)."""
        raise NotImplementedError

    def evaluate(self, cfg: DictConfig, fitted: Fitted, run_dir: Path) -> Outcome:
        """Evaluate ``fitted.best``; write the run's tables and ``metrics.json`` into ``run_dir``."""
        raise NotImplementedError


class PlainTask(Task):
    """A task that trains itself; ``param_prefixes``: the config keys logged as its MLflow run's parameters."""

    param_prefixes: tuple[str, ...] = ("seed", "task.")

    def run(self, cfg: DictConfig, run_dir: Path) -> Outcome:
        """Train and evaluate; write the run's files and ``metrics.json`` into ``run_dir``."""
        raise NotImplementedError


def run_dir_of(cfg: DictConfig) -> Path:
    """The Hydra app's run folder, else ``cfg.run_dir`` (composed outside a Hydra app: tests, notebooks)."""
    try:
        return Path(HydraConfig.get().runtime.output_dir)
    except ValueError:  # composed outside a Hydra app (tests, notebooks)
        return Path(cfg.get("run_dir") or "outputs/train/manual")


def resume_path(cfg: DictConfig, run_dir: Path) -> str | None:
    """The checkpoint ``cfg.ckpt_path`` names (``last``: ``<run_dir>/checkpoints/last.ckpt``), or ``None``."""
    ckpt = cfg.get("ckpt_path")
    if not ckpt:
        return None
    path = run_dir / "checkpoints" / "last.ckpt" if str(ckpt) == "last" else Path(str(ckpt))
    if not path.is_file():
        raise FileNotFoundError(f"ckpt_path={ckpt}: no checkpoint at {path} (to resume a run, pass "
                                "hydra.run.dir=<its folder> ckpt_path=last)")
    return str(path)


RUN_ID_FILE = "mlflow_run_id.txt"  # in the run folder: the MLflow run a resumed training continues


def lightning_trainer(cfg: DictConfig, run_dir: Path, resume: bool = False):
    """``(trainer, mlflow_logger or None, callbacks)`` of ``cfg.trainer`` / ``cfg.callbacks`` / ``cfg.logger``,
    checkpoints into ``<run_dir>/checkpoints`` (shared by every Lightning task). The MLflow run's id is kept in
    ``<run_dir>/mlflow_run_id.txt``; a ``resume`` continues that run (same curves, one run per training)."""
    loggers, mlf = [], None
    if cfg.logger.get("enabled"):
        uri, art = resolve_tracking_uri(cfg.logger.tracking_uri, Path.cwd())
        ensure_experiment(uri, cfg.logger.experiment_name, art)
        saved = run_dir / RUN_ID_FILE
        run_id = saved.read_text().strip() if resume and saved.is_file() else None
        mlf = MLFlowLogger(experiment_name=cfg.logger.experiment_name, tracking_uri=uri, run_name=cfg.logger.run_name,
                           artifact_location=art, log_model=False, run_id=run_id)
        atomic_write_text(saved, mlf.run_id)  # creates the run now, so a kill before the end still names it
        loggers.append(mlf)
        log.info("MLflow: %s (experiment %s, run %s%s)", uri, cfg.logger.experiment_name, mlf.run_id,
                 ", continued" if run_id else "")
    callbacks = [instantiate(c) for c in cfg.callbacks.values()]
    for c in callbacks:
        if hasattr(c, "dirpath"):  # ModelCheckpoint (best.ckpt) and LastCheckpoint (last.ckpt)
            c.dirpath = str(run_dir / "checkpoints")
    trainer = instantiate(cfg.trainer, logger=loggers or False, callbacks=callbacks, default_root_dir=str(run_dir))
    return trainer, mlf, callbacks


def config_params(cfg: DictConfig, prefixes: tuple[str, ...] | None = None) -> dict:
    """The resolved config as flat MLflow parameters (``prefixes``: only the keys starting with one of them)."""
    flat = {k: v for k, v in flatten(OmegaConf.to_container(cfg, resolve=True)).items() if k != "hydra"}
    return flat if prefixes is None else {k: v for k, v in flat.items() if k.startswith(prefixes)}


def _prepare(cfg: DictConfig, run_dir: Path) -> None:
    """The run folder with the resolved ``config.yaml``; the seed everywhere; torch's threads (``cfg.threads``)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    logging.getLogger("lightning.pytorch").propagate = False  # Lightning prints its own lines; don't echo them
    atomic_write_text(run_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    L.seed_everything(int(cfg.seed), workers=True)
    if cfg.get("threads"):
        torch.set_num_threads(int(cfg.threads))


def _new_params(mlf: MLFlowLogger, params: dict) -> dict:
    """``params`` for the (possibly continued) run of ``mlf`` (:func:`hriml.training.tracking.unlogged`)."""
    return unlogged(mlf.experiment.get_run(mlf.run_id).data.params, params)


def _with_run_id(metrics: dict, rid: str | None, run_dir: Path) -> dict:
    """``mlflow_run_id`` added to ``metrics`` and ``<run_dir>/metrics.json`` rewritten (nothing without a run)."""
    if rid:
        metrics["mlflow_run_id"] = rid
        atomic_write_text(run_dir / "metrics.json", json.dumps(metrics, indent=2, default=float))
    return metrics


def _fit(task: LightningTask, cfg: DictConfig, run_dir: Path) -> dict:
    """Trainer, resume, parameters, fit, best checkpoint, the task's evaluation, the MLflow run."""
    resume = resume_path(cfg, run_dir)
    fitted = task.setup(cfg, resume)
    trainer, mlf, callbacks = lightning_trainer(cfg, run_dir, resume=resume is not None)
    if mlf is not None:
        mlf.log_hyperparams(_new_params(mlf, {**config_params(cfg), "n_params": fitted.n_params}))
    t_fit = time.perf_counter()
    trainer.fit(fitted.module, datamodule=fitted.datamodule, ckpt_path=resume, weights_only=True)
    fitted.fit_seconds, fitted.steps = time.perf_counter() - t_fit, int(trainer.global_step)
    ckpt_cb = next(c for c in callbacks if hasattr(c, "best_model_path"))
    fitted.best = ckpt_cb.best_model_path or str(run_dir / "checkpoints" / "last.ckpt")
    fitted.best_score = float(ckpt_cb.best_model_score) if ckpt_cb.best_model_score is not None else math.inf
    fitted.monitor = ckpt_cb.monitor
    out = task.evaluate(cfg, fitted, run_dir)
    if mlf is None:
        return out.metrics
    write_run(mlf.experiment, mlf.run_id, out.metrics, files=out.files, figures=out.figures,
              checkpoints=sorted((run_dir / "checkpoints").glob("*.ckpt")))
    return _with_run_id(out.metrics, mlf.run_id, run_dir)


def _run_plain(task: PlainTask, cfg: DictConfig, run_dir: Path) -> dict:
    """The task's own run, then (``logger.enabled``) a new MLflow run with its config keys, curve and files."""
    out = task.run(cfg, run_dir)
    if not cfg.logger.get("enabled"):
        return out.metrics
    rid = log_run(cfg.logger.experiment_name, cfg.logger.run_name, out.metrics, tracking_uri=cfg.logger.tracking_uri,
                  what=f"{task.name} run", params=config_params(cfg, task.param_prefixes), curves=out.curves,
                  files=[run_dir / "config.yaml", run_dir / "metrics.json", *out.files], figures=out.figures)
    if rid:
        logging.getLogger("hriml.tracking").info("MLflow: experiment %s, run %s", cfg.logger.experiment_name, rid)
    return _with_run_id(out.metrics, rid, run_dir)


def run_task(task: Task, cfg: DictConfig, run_dir: str | Path | None = None) -> dict:
    """Run ``task`` on the composed config ``cfg`` into ``run_dir`` (default :func:`run_dir_of`); its metrics."""
    run_dir = Path(run_dir) if run_dir is not None else run_dir_of(cfg)
    _prepare(cfg, run_dir)
    if isinstance(task, LightningTask):
        if not cfg.logger.get("enabled"):
            return _fit(task, cfg, run_dir)
        with kept_tracking_uri():  # Lightning's MLFlowLogger sets MLflow's global URI and never restores it
            return _fit(task, cfg, run_dir)
    if isinstance(task, PlainTask):
        return _run_plain(task, cfg, run_dir)
    raise ValueError(f"task: {type(task).__name__} is neither a LightningTask nor a PlainTask")
