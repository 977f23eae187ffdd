"""The ``hriml-train`` tasks, built from ``conf/task/<name>.yaml`` (``task._target_``) and run by
:func:`hriml.training.runner.run_task`.

- :class:`ForecastTask` (``task=forecast``, the default): the seed-001 pose forecaster; its settings are the
  ``data`` and ``model`` groups and the ``optim``, ``augment``, ``evaluate`` and ``init_from`` keys.
- :class:`Pose3DTask` (``task=pose3d``): the multi-person 3D pose CNN of seed 002; its settings: ``pose3d``.
- :class:`ActionTask` (``task=action``): seed 002's action classifier; its settings: ``action``.
- :class:`QtcHmmTask` (``task=qtc_hmm``): the QTC HMMs of seed 003's pass-by experiment; settings: ``qtc_hmm``.

The first three are trained by the shared Lightning trainer (``trainer``, ``callbacks``, ``ckpt_path``); the QTC
HMMs train themselves. A task's composed config holds its own keys only; an unknown key is one error naming it
(Hydra's struct mode; a ``+key=`` that gets past it is named by the task's own check).
"""

from __future__ import annotations

import inspect
import json
import logging
import time
from pathlib import Path

import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from hriml.data.action_samples import ActionDataModule
from hriml.data.pose3d_frames import Pose3DDataModule
from hriml.files import atomic_write_text
from hriml.models.pose3d import Pose3DNet
from hriml.models.pose_forecaster import PoseForecaster
from hriml.models.seq2seq import count_parameters
from hriml.training.action_module import build_action_module, evaluate_action, load_best, write_classifier
from hriml.training.checkpoint import init_from_checkpoint, load_forecast_module
from hriml.training.evaluation import evaluate_forecaster, plot_results, write_results
from hriml.training.fitted_baselines import fit_last_frames
from hriml.training.forecast_module import ForecastModule
from hriml.training.pose3d_module import Pose3DModule, report_pose3d
from hriml.training.qtc_hmm_task import TEST_SETS, run_passby_experiment
from hriml.training.runner import Fitted, LightningTask, Outcome, PlainTask

__all__ = ["ForecastTask", "Pose3DTask", "ActionTask", "QtcHmmTask", "build_forecast_module", "fit_linear_part"]

log = logging.getLogger("hriml.train")


# ------------------------------------------------------------------------------------------ the forecaster
def build_forecast_module(cfg: DictConfig, dm) -> ForecastModule:
    """The LightningModule for ``cfg.model`` with body-frame scales measured on ``dm``'s training split."""
    probe = PoseForecaster(torch.nn.Identity(), dm.layout, cfg.model.canonicalize)
    isotropic = cfg.model.get("scale", "isotropic") == "isotropic"
    scale = dm.axis_scale(lambda past: probe.to_body(past), isotropic=isotropic)
    return ForecastModule(
        net=OmegaConf.to_container(cfg.model.net, resolve=True),
        layout=dm.layout, t_in=dm.t_in, t_out=dm.t_out, fps=dm.fps,
        canonicalize=cfg.model.canonicalize, scale=tuple(float(s) for s in scale),
        lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay, nll_weight=cfg.model.get("nll_weight", 1.0),
        scheduler=cfg.optim.scheduler, loss=cfg.model.get("loss", "mse"),
        name=cfg.model.name, input_noise_m=cfg.augment.input_noise_m,
        velocity_weight=cfg.model.get("velocity_weight", 0.0), mirror=cfg.augment.get("mirror", False),
    )


def fit_linear_part(cfg: DictConfig, dm, module: ForecastModule) -> None:
    """A network with a linear forecast inside (siMLPe's ``linear_history``) starts from that forecast's ridge
    regression on the training split (``model.ridge_alpha``; null leaves it at zero, the last pose)."""
    linear = getattr(module.forecaster.net, "linear", None)
    alpha = cfg.model.get("ridge_alpha")
    if linear is None or alpha is None:
        return
    t0 = time.perf_counter()
    fit_last_frames(module.forecaster, linear, dm.dataset("train"), float(alpha), seed=int(cfg.seed))
    log.info("linear part: ridge regression (alpha %g) on the training split in %.1fs", float(alpha),
             time.perf_counter() - t0)


class ForecastTask(LightningTask):
    """The forecaster: train, pick the best checkpoint on validation, evaluate it on ``evaluate.split``. The run
    folder gets ``checkpoints/{best,last}.ckpt``, ``metrics.json``, ``metrics.csv`` (per future frame),
    ``summary.{csv,md}``, the per-joint tables and ``figures/*.png``."""

    name = "forecast"
    objective = "best_val_mpjpe_mm_1000"  # a sweep tunes on the validation split, never on the test split

    def setup(self, cfg: DictConfig, resume: str | None) -> Fitted:
        t0 = time.perf_counter()
        dm = instantiate(cfg.data, _convert_="all")
        dm.setup("fit")
        module = build_forecast_module(cfg, dm)
        if cfg.get("init_from"):
            if resume:
                raise ValueError("init_from and ckpt_path together: resume a run (ckpt_path) or start one from "
                                 "another run's weights (init_from), not both")
            init_from_checkpoint(module, cfg.init_from)
            log.info("weights from %s (fine-tuning)", cfg.init_from)
        elif not resume:
            fit_linear_part(cfg, dm, module)
        log.info("data: %d train / %d val windows (%d+%d frames at %g FPS, layout %s) in %.1fs",
                 len(dm.dataset("train")), len(dm.dataset("val")), dm.t_in, dm.t_out, dm.fps, dm.layout,
                 time.perf_counter() - t0)
        n_params = count_parameters(module.forecaster.net)
        log.info("model %s: %d parameters", cfg.model.name, n_params)
        return Fitted(module, dm, n_params)

    def evaluate(self, cfg: DictConfig, fitted: Fitted, run_dir: Path) -> Outcome:
        dm, split = fitted.datamodule, cfg.evaluate.split
        best_module = load_forecast_module(fitted.best)
        result = evaluate_forecaster(best_module.forecaster, dm.dataset(split), dm.fps, radius=cfg.evaluate.radius,
                                     beam_width=cfg.model.net.get("beam_width"))
        extra = {"model": cfg.model.name, "seed": int(cfg.seed), "n_params": fitted.n_params,
                 "hidden_size": int(cfg.model.net.get("hidden_size") or 0), "fit_seconds": fitted.fit_seconds,
                 "steps": fitted.steps, "best_checkpoint": str(fitted.best),
                 f"best_{fitted.monitor.replace('/', '_')}": fitted.best_score, "split": split, "layout": dm.layout,
                 "t_in": dm.t_in, "t_out": dm.t_out}
        metrics = write_results(result, run_dir, dm.fps, extra,
                                title=f"{cfg.model.name} (seed {cfg.seed}) on the {split} split")
        figures = plot_results(result, run_dir / "figures", dm.layout, dm.fps) if cfg.evaluate.figures else []
        log.info("trained %d steps in %.0fs; %s split:\n%s", fitted.steps, fitted.fit_seconds, split,
                 (run_dir / "summary.md").read_text().split("\n\n", 1)[-1])
        files = [run_dir / p for p in ["config.yaml", "metrics.json", "metrics.csv", "summary.md", "summary.csv"]]
        return Outcome(metrics, files, figures)


# ------------------------------------------------------------------------------------------ the 3D pose CNN
def _check_pose3d_keys(tc: dict) -> None:
    """One clear error for an unknown key of the ``pose3d`` config (a ``+key=`` override gets past Hydra)."""
    blocks = {"data": Pose3DDataModule.__init__, "net": Pose3DNet.__init__, "loss": None, "optim": None,
              "evaluate": None}
    allowed = {"loss": {"w_2d", "w_loc", "w_sup"}, "optim": {"lr", "weight_decay", "scheduler"},
               "evaluate": {"match_px", "figures"}}
    for name, fn in blocks.items():
        ok = allowed.get(name) or set(inspect.signature(fn).parameters) - {"self", "seed", "in_channels"}
        given = tc.get(name)
        if not isinstance(given, dict):
            raise ValueError(f"pose3d.{name}: expected a mapping of {sorted(ok)}, got {given!r}")
        bad = sorted(set(given) - ok)
        if bad:
            raise ValueError(f"pose3d.{name}: unknown keys {bad}; expected some of {sorted(ok)}")
    extra = sorted(set(tc) - set(blocks))
    if extra:
        raise ValueError(f"pose3d: unknown keys {extra}; expected {sorted(blocks)}")


class Pose3DTask(LightningTask):
    """The 3D pose CNN (``pose3d.data``, ``net``, ``loss``, ``optim``, ``evaluate``): train, keep the best
    checkpoint on ``val/mpjpe_mm``, then :func:`~hriml.training.pose3d_module.report_pose3d` on the test scenes."""

    name = "pose3d"
    objective = "depth/mpjpe_mm"

    @staticmethod
    def settings(cfg: DictConfig) -> dict:
        """The checked ``pose3d`` block of ``cfg``."""
        tc = OmegaConf.to_container(cfg.pose3d, resolve=True)
        _check_pose3d_keys(tc)
        return tc

    def setup(self, cfg: DictConfig, resume: str | None) -> Fitted:
        tc = self.settings(cfg)
        data = dict(tc["data"])
        t0 = time.perf_counter()
        dm = Pose3DDataModule(**data, seed=int(cfg.seed))
        dm.setup("fit")
        K = dm.dataset("train").camera.intrinsics.K
        net_kw = dict(tc["net"])
        net_kw["in_channels"] = len(data.get("channels", ("depth", "thermal")))
        module = Pose3DModule(net=net_kw, K=K.tolist(), **tc["loss"], **tc["optim"])
        n_params = sum(p.numel() for p in module.net.parameters())
        log.info("data: %d train / %d val frames (%d / %d scenes of %s people) in %.0f s; Pose3DNet: %d parameters",
                 len(dm.dataset("train")), len(dm.dataset("val")), dm.n["train"], dm.n["val"], list(dm.kw["people"]),
                 time.perf_counter() - t0, n_params)
        return Fitted(module, dm, n_params)

    def evaluate(self, cfg: DictConfig, fitted: Fitted, run_dir: Path) -> Outcome:
        tc = self.settings(cfg)
        extra = {"seed": int(cfg.seed), "n_params": fitted.n_params, "fit_seconds": fitted.fit_seconds,
                 "steps": fitted.steps}
        metrics = report_pose3d(fitted.best, run_dir, dict(tc["data"]), tc["evaluate"], extra,
                                test=fitted.datamodule.dataset("test"))
        files = sorted(run_dir.glob("*.md")) + sorted(run_dir.glob("*.csv")) + [run_dir / "metrics.json",
                                                                              run_dir / "config.yaml"]
        return Outcome(metrics, files, sorted((run_dir / "figures").glob("*.png")))


# ------------------------------------------------------------------------------------------ the action classifier
_ACTION_KEYS = {"n_per_class", "epochs", "batch_size", "lr", "hidden", "n_subjects", "test_subjects", "log_every"}


class ActionTask(LightningTask):
    """The action classifier (``cfg.action``), trained by the shared Lightning trainer (``trainer/action.yaml``,
    ``callbacks/action.yaml``: ``action.epochs`` epochs, ``checkpoints/last.ckpt`` at the end of each). There is
    no validation split, so the best checkpoint is the last one; it is scored on the held-out subjects. The run
    folder gets ``action_classifier.pt``, ``confusion.{csv,md}`` and ``metrics.json`` (``accuracy`` in %).
    ``result``: the last evaluated run's :func:`~hriml.training.action_module.train_action` dict."""

    name = "action"
    objective = "accuracy"
    result: dict | None = None

    @staticmethod
    def settings(cfg: DictConfig) -> dict:
        """The checked ``action`` block of ``cfg``."""
        a = OmegaConf.to_container(cfg.action, resolve=True)
        unknown = sorted(set(a) - _ACTION_KEYS)
        if unknown:
            raise ValueError(f"action: unknown keys {unknown}; expected some of {sorted(_ACTION_KEYS)}")
        return a

    def setup(self, cfg: DictConfig, resume: str | None) -> Fitted:
        a = self.settings(cfg)
        log.info("action classifier: %d samples per class, %d epochs, batch %d, Adagrad lr %g", a["n_per_class"],
                 a["epochs"], a["batch_size"], a["lr"])
        dm = ActionDataModule(a["n_per_class"], a["n_subjects"], a["test_subjects"], a["batch_size"], int(cfg.seed))
        dm.setup("fit")
        module = build_action_module(a["hidden"], a["lr"], int(cfg.seed))
        return Fitted(module, dm, sum(p.numel() for p in module.net.parameters()))

    def evaluate(self, cfg: DictConfig, fitted: Fitted, run_dir: Path) -> Outcome:
        a, dm, seed = self.settings(cfg), fitted.datamodule, int(cfg.seed)
        losses = load_best(fitted.module, fitted.best)
        r = {**evaluate_action(fitted.module.net, dm.test_pixels, dm.test_labels), "train_time_s": fitted.fit_seconds,
             "data_time_s": dm.data_time_s, "n_train": dm.n_train, "n_test": dm.n_test,
             "test_subjects": dm.test_subjects, "model": fitted.module.net, "losses": losses}
        write_classifier(r, run_dir, a, seed)
        self.result = r
        metrics = {"task": "action", "seed": seed, "accuracy": r["accuracy"],
                   **{f"per_class/{k}": v for k, v in r["per_class"].items()}, "n_train": r["n_train"],
                   "n_test": r["n_test"], "train_time_s": r["train_time_s"], "data_time_s": r["data_time_s"],
                   "epochs": len(losses), "final_train_loss": losses[-1] if losses else float("nan"),
                   "test_subjects": r["test_subjects"], "checkpoint": str(run_dir / "action_classifier.pt")}
        atomic_write_text(run_dir / "metrics.json", json.dumps(metrics, indent=2, default=float))
        log.info("action classifier: %.2f %% on the held-out subjects %s (%d samples); trained in %.1f s\n%s",
                 r["accuracy"], ", ".join(r["test_subjects"]), r["n_test"], r["train_time_s"],
                 (run_dir / "confusion.md").read_text().split("\n\n", 1)[-1])
        files = [run_dir / f for f in ("config.yaml", "metrics.json", "confusion.csv", "confusion.md",
                                       "action_classifier.pt")]
        return Outcome(metrics, files)


# ------------------------------------------------------------------------------------------ the plain tasks
class QtcHmmTask(PlainTask):
    """The pass-by HMMs: :func:`~hriml.training.qtc_hmm_task.run_passby_experiment` with ``cfg.qtc_hmm`` into the
    run folder; ``accuracy``: the side accuracy on the tracked robot-human pass-bys (%)."""

    name = "qtc_hmm"
    objective = "accuracy"
    param_prefixes = ("qtc_hmm.", "seed", "task.")

    def run(self, cfg: DictConfig, run_dir: Path) -> Outcome:
        run_dir = Path(run_dir)
        metrics = run_passby_experiment(OmegaConf.to_container(cfg.qtc_hmm, resolve=True), int(cfg.seed), run_dir)
        logging.getLogger("hriml.qtc_hmm").info(
            "qtc_hmm: side accuracy %.1f %% [%.1f, %.1f] on tracked robot-human pass-bys (seed: 78.57-85.71 %%)\n%s",
            metrics["robot_human_tracked/side_accuracy"], metrics["robot_human_tracked/side_ci_low"],
            metrics["robot_human_tracked/side_ci_high"], (run_dir / "results.md").read_text().split("\n\n", 2)[-1])
        files = [run_dir / f for f in ("results.csv", "results.md", "qtc_hmm.npz",
                                       *(f"confusion_{s}.{e}" for s in TEST_SETS for e in ("csv", "md")))]
        figures = [run_dir / "figures" / f"hmm_{lab}.png" for lab in ("left_mid", "right_mid")]
        return Outcome(metrics, files, figures)
