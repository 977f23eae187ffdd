"""``hriml-train``: train a model (Hydra app; ``hriml-train --help`` lists the config groups).

``task`` picks what is trained: ``forecast`` (default, the seed-001 pose forecaster), ``pose3d`` (the
multi-person 3D pose CNN, :func:`hriml.training.pose3d_module.train_pose3d`), ``action`` (the action
classifier, :func:`hriml.training.action_module.train_action_task`) or ``qtc_hmm`` (the QTC HMMs of seed 003's
pass-by experiment, :func:`hriml.training.qtc_hmm_task.train_qtc_hmm_task`). The forecaster's run writes into its run
folder: ``config.yaml`` (resolved), ``checkpoints/{best,last}.ckpt``, ``metrics.json``, ``metrics.csv`` (per
future frame), ``summary.{csv,md}`` and ``figures/*.png``; the same go to an MLflow run.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from lightning.pytorch.utilities.exceptions import SIGTERMException
from omegaconf import DictConfig, OmegaConf

from hriml.apps._cli import check_config_types, user_errors
from hriml.checks import NonFiniteError
from hriml.files import atomic_write_text

#: Keys whose type a typo would otherwise reveal late, with a message that does not name them.
TRAIN_TYPES = {"seed": int, "threads": (int, type(None)), "trainer.max_steps": int,
               "trainer.val_check_interval": (int, float, type(None)), "data.batch_size": int, "optim.lr": float,
               "optim.weight_decay": float, "data.fps": float}

log = logging.getLogger("hriml.train")


def run_dir_of(cfg: DictConfig) -> Path:
    try:
        return Path(HydraConfig.get().runtime.output_dir)
    except ValueError:  # composed outside a Hydra app (tests, notebooks)
        return Path(cfg.get("run_dir") or "outputs/train/manual")


def _resume_path(cfg: DictConfig, run_dir: Path) -> str | None:
    ckpt = cfg.get("ckpt_path")
    if not ckpt:
        return None
    path = run_dir / "checkpoints" / "last.ckpt" if str(ckpt) == "last" else Path(str(ckpt))
    if not path.is_file():
        raise FileNotFoundError(
            f"ckpt_path={ckpt}: no checkpoint at {path} (to resume a run, pass hydra.run.dir=<its folder> ckpt_path=last)"
        )
    return str(path)


def build_module(cfg: DictConfig, dm):
    """The LightningModule for ``cfg.model`` with body-frame scales measured on ``dm``'s training split."""
    from hriml.models.pose_forecaster import PoseForecaster
    from hriml.training.forecast_module import ForecastModule

    probe = PoseForecaster(torch.nn.Identity(), dm.layout, cfg.model.canonicalize)
    scale = dm.axis_scale(lambda past: probe.to_body(past), isotropic=cfg.model.get("scale", "isotropic") == "isotropic")
    return ForecastModule(
        net=OmegaConf.to_container(cfg.model.net, resolve=True),
        layout=dm.layout, t_in=dm.t_in, t_out=dm.t_out, fps=dm.fps,
        canonicalize=cfg.model.canonicalize, scale=tuple(float(s) for s in scale),
        lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay, nll_weight=cfg.model.get("nll_weight", 1.0),
        scheduler=cfg.optim.scheduler, loss=cfg.model.get("loss", "mse"),
        name=cfg.model.name, input_noise_m=cfg.augment.input_noise_m,
        velocity_weight=cfg.model.get("velocity_weight", 0.0), mirror=cfg.augment.get("mirror", False),
    )


def _fit_linear_part(cfg: DictConfig, dm, module) -> None:
    """A network with a linear forecast inside (siMLPe's ``linear_history``) starts from that forecast's ridge
    regression on the training split (``model.ridge_alpha``; null leaves it at zero, the last pose)."""
    linear = getattr(module.forecaster.net, "linear", None)
    alpha = cfg.model.get("ridge_alpha")
    if linear is None or alpha is None:
        return
    from hriml.training.fitted_baselines import fit_last_frames

    t0 = time.perf_counter()
    fit_last_frames(module.forecaster, linear, dm.dataset("train"), float(alpha), seed=int(cfg.seed))
    log.info("linear part: ridge regression (alpha %g) on the training split in %.1fs", float(alpha),
             time.perf_counter() - t0)


def lightning_trainer(cfg: DictConfig, run_dir: Path):
    """``(trainer, mlflow_logger or None, callbacks)`` of ``cfg.trainer`` / ``cfg.callbacks`` / ``cfg.logger``,
    checkpoints into ``<run_dir>/checkpoints`` (shared by every Lightning task)."""
    from hydra.utils import instantiate
    from lightning.pytorch.loggers import MLFlowLogger

    from hriml.training.tracking import ensure_experiment, resolve_tracking_uri

    loggers, mlf = [], None
    if cfg.logger.get("enabled"):
        uri, art = resolve_tracking_uri(cfg.logger.tracking_uri, Path.cwd())
        ensure_experiment(uri, cfg.logger.experiment_name, art)
        mlf = MLFlowLogger(experiment_name=cfg.logger.experiment_name, tracking_uri=uri, run_name=cfg.logger.run_name,
                           artifact_location=art, log_model=False)
        loggers.append(mlf)
        log.info("MLflow: %s (experiment %s)", uri, cfg.logger.experiment_name)
    callbacks = [instantiate(c) for c in cfg.callbacks.values()]
    for c in callbacks:
        if hasattr(c, "dirpath"):  # ModelCheckpoint (best.ckpt) and LastCheckpoint (last.ckpt)
            c.dirpath = str(run_dir / "checkpoints")
    trainer = instantiate(cfg.trainer, logger=loggers or False, callbacks=callbacks, default_root_dir=str(run_dir))
    return trainer, mlf, callbacks


def train(cfg: DictConfig) -> dict:
    """Train ``cfg.task.name``'s model, pick the best checkpoint on validation, evaluate it on the test split;
    return its metrics."""
    task = (cfg.get("task") or {}).get("name", "forecast")
    if task not in ("forecast", "pose3d", "action", "qtc_hmm"):
        raise ValueError(f"task: expected forecast, pose3d, action or qtc_hmm, got {task!r}")
    if task == "forecast":
        return train_forecast(cfg)
    import lightning as L

    run_dir = run_dir_of(cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    logging.getLogger("lightning.pytorch").propagate = False
    atomic_write_text(run_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    L.seed_everything(int(cfg.seed), workers=True)
    if cfg.get("threads"):
        torch.set_num_threads(int(cfg.threads))
    if task == "pose3d":
        from hriml.training.pose3d_module import train_pose3d

        return train_pose3d(cfg, run_dir)
    if task == "qtc_hmm":
        from hriml.training.qtc_hmm_task import train_qtc_hmm_task

        return train_qtc_hmm_task(cfg, run_dir)
    from hriml.training.action_module import train_action_task

    return train_action_task(cfg, run_dir)


def train_forecast(cfg: DictConfig) -> dict:
    """The forecaster: train, pick the best checkpoint on validation, evaluate it on the test split."""
    import lightning as L
    from hydra.utils import instantiate

    from hriml.training.checkpoint import init_from_checkpoint, load_forecast_module
    from hriml.training.evaluation import evaluate_forecaster, plot_results, write_results

    run_dir = run_dir_of(cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    logging.getLogger("lightning.pytorch").propagate = False  # Lightning prints its own lines; don't echo them
    atomic_write_text(run_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    resume = _resume_path(cfg, run_dir)
    L.seed_everything(int(cfg.seed), workers=True)
    if cfg.get("threads"):
        torch.set_num_threads(int(cfg.threads))

    t0 = time.perf_counter()
    dm = instantiate(cfg.data, _convert_="all")
    dm.setup("fit")
    module = build_module(cfg, dm)
    if cfg.get("init_from"):
        if resume:
            raise ValueError("init_from and ckpt_path together: resume a run (ckpt_path) or start one from another "
                             "run's weights (init_from), not both")
        init_from_checkpoint(module, cfg.init_from)
        log.info("weights from %s (fine-tuning)", cfg.init_from)
    elif not resume:
        _fit_linear_part(cfg, dm, module)
    log.info("data: %d train / %d val windows (%d+%d frames at %g FPS, layout %s) in %.1fs",
             len(dm.dataset("train")), len(dm.dataset("val")), dm.t_in, dm.t_out, dm.fps, dm.layout,
             time.perf_counter() - t0)
    from hriml.models.seq2seq import count_parameters

    n_params = count_parameters(module.forecaster.net)
    log.info("model %s: %d parameters", cfg.model.name, n_params)

    trainer, mlf, callbacks = lightning_trainer(cfg, run_dir)
    if mlf is not None:
        flat = {k: v for k, v in _flatten(OmegaConf.to_container(cfg, resolve=True)).items() if k != "hydra"}
        mlf.log_hyperparams({**flat, "n_params": n_params})
    t_fit = time.perf_counter()
    trainer.fit(module, datamodule=dm, ckpt_path=resume, weights_only=True)
    fit_s = time.perf_counter() - t_fit

    ckpt_cb = next(c for c in callbacks if hasattr(c, "best_model_path"))
    best = ckpt_cb.best_model_path or str(run_dir / "checkpoints" / "last.ckpt")
    best_val = float(ckpt_cb.best_model_score) if ckpt_cb.best_model_score is not None else math.inf
    best_module = load_forecast_module(best)
    split = cfg.evaluate.split
    result = evaluate_forecaster(best_module.forecaster, dm.dataset(split), dm.fps, radius=cfg.evaluate.radius,
                                 beam_width=cfg.model.net.get("beam_width"))
    extra = {"model": cfg.model.name, "seed": int(cfg.seed), "n_params": n_params,
             "hidden_size": int(cfg.model.net.get("hidden_size") or 0), "fit_seconds": fit_s, "steps": int(trainer.global_step),
             "best_checkpoint": str(best), f"best_{ckpt_cb.monitor.replace('/', '_')}": best_val, "split": split, "layout": dm.layout, "t_in": dm.t_in, "t_out": dm.t_out}
    metrics = write_results(result, run_dir, dm.fps, extra, title=f"{cfg.model.name} (seed {cfg.seed}) on the {split} split")
    figures = plot_results(result, run_dir / "figures", dm.layout, dm.fps) if cfg.evaluate.figures else []
    log.info("trained %d steps in %.0fs; %s split:\n%s", trainer.global_step, fit_s, split,
             (run_dir / "summary.md").read_text().split("\n\n", 1)[-1])
    if mlf is not None:
        files = [run_dir / p for p in ["config.yaml", "metrics.json", "metrics.csv", "summary.md", "summary.csv"]]
        metrics = log_run_to_mlflow(mlf, run_dir, metrics, files, figures)
    return metrics


def log_run_to_mlflow(mlf, run_dir: Path, metrics: dict, files, figures) -> dict:
    """The finished run to its MLflow run: finite numeric ``metrics`` as ``test/<key>``, ``files`` (those that
    exist), ``figures`` under ``figures/``, the checkpoints under ``checkpoints/``; ``mlflow_run_id`` is added
    to ``metrics`` and ``<run_dir>/metrics.json`` rewritten. Returns the metrics."""
    import math

    client, rid = mlf.experiment, mlf.run_id
    for k, v in metrics.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            client.log_metric(rid, f"test/{k}", float(v))
    for p in files:
        if Path(p).is_file():
            client.log_artifact(rid, str(p))
    for p in figures:
        client.log_artifact(rid, str(p), "figures")
    for p in sorted((run_dir / "checkpoints").glob("*.ckpt")):
        client.log_artifact(rid, str(p), "checkpoints")
    metrics["mlflow_run_id"] = rid
    atomic_write_text(run_dir / "metrics.json", json.dumps(metrics, indent=2, default=float))
    return metrics


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _in_multirun() -> bool:
    try:
        return HydraConfig.get().mode == RunMode.MULTIRUN
    except ValueError:  # no Hydra app
        return False


def _diverged(cfg: DictConfig, error: NonFiniteError) -> float:
    """A sweep job whose model diverged: logged loudly, recorded in ``<run>/diverged.json``, objective ``+inf``."""
    run_dir = run_dir_of(cfg)
    log.error("DIVERGED: %s; this job's sweep objective is +inf (%s)", error, run_dir)
    atomic_write_text(run_dir / "diverged.json", json.dumps({"status": "diverged", "error": str(error)}, indent=2))
    return math.inf


@hydra.main(config_path="../conf", config_name="train", version_base="1.3")
@user_errors("hriml-train")
def main(cfg: DictConfig) -> float:
    """Train; return the sweep objective (the forecaster: its best ``val/mpjpe_mm_1000``, so a sweep tunes on
    the validation split and never on the test split; ``+inf`` when not finite or never validated). A diverged model (non-finite loss or predictions)
    ends a single run with an error (exit 2); in a multirun (``-m``) the job returns ``+inf`` instead, so the
    sweep goes on and never picks it, and its folder holds ``diverged.json``. SIGTERM saves ``last.ckpt`` and
    exits 143."""
    check_config_types(cfg, TRAIN_TYPES)
    try:
        metrics = train(cfg)
    except NonFiniteError as e:
        if _in_multirun():
            return _diverged(cfg, e)
        raise
    except SIGTERMException:
        log.error("hriml-train: stopped by SIGTERM; resume with hydra.run.dir=%s ckpt_path=last", run_dir_of(cfg))
        sys.exit(143)
    # the sweep objective of each task; the forecaster's is its best validation score, never a test-split figure
    for key in ("best_val_mpjpe_mm_1000", "depth/mpjpe_mm", "accuracy"):
        if key in metrics:
            value = float(metrics[key])
            return value if math.isfinite(value) else math.inf
    return math.inf


if __name__ == "__main__":
    main()
