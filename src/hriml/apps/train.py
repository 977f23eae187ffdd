"""``hriml-train``: train a model (Hydra app; ``hriml-train --help`` lists the config groups).

``task`` picks what is trained (``conf/task/<name>.yaml``, a task object of :mod:`hriml.training.tasks` built
from its ``_target_`` and run by :func:`hriml.training.runner.run_task`): ``forecast`` (default, the seed-001
pose forecaster), ``pose3d`` (the multi-person 3D pose CNN), ``action`` (the action classifier) or ``qtc_hmm``
(the QTC HMMs of seed 003's pass-by experiment). The forecaster's run writes into its run folder:
``config.yaml`` (resolved), ``checkpoints/{best,last}.ckpt``, ``metrics.json``, ``metrics.csv`` (per future
frame), ``summary.{csv,md}`` and ``figures/*.png``; the same go to an MLflow run.
"""

from __future__ import annotations

import json
import logging
import math
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from hydra.utils import instantiate
from omegaconf import DictConfig

from hriml.apps._cli import check_config_types, fast_help, user_errors
from hriml.checks import NonFiniteError
from hriml.files import atomic_write_text

#: Keys whose type a typo would otherwise reveal late, with a message that does not name them (a task's
#: config without one of them skips it).
TRAIN_TYPES = {"seed": int, "threads": (int, type(None)), "trainer.max_steps": int,
               "trainer.val_check_interval": (int, float, type(None)), "data.batch_size": int, "optim.lr": float,
               "optim.weight_decay": float, "data.fps": float}

log = logging.getLogger("hriml.train")


def _run_dir(cfg: DictConfig) -> Path:
    """The run folder (:func:`hriml.training.runner.run_dir_of`)."""
    from hriml.training.runner import run_dir_of  # torch and Lightning: keeps hriml-train --help fast

    return run_dir_of(cfg)


def train(cfg: DictConfig, task=None) -> dict:
    """Run ``task`` (default: the one ``cfg.task`` builds) on ``cfg``; return its metrics."""
    from hriml.training.runner import run_task  # torch and Lightning: keeps hriml-train --help fast

    return run_task(task if task is not None else instantiate(cfg.task), cfg)


def _in_multirun() -> bool:
    try:
        return HydraConfig.get().mode == RunMode.MULTIRUN
    except ValueError:  # no Hydra app
        return False


def _diverged(cfg: DictConfig, error: NonFiniteError) -> float:
    """A sweep job whose model diverged: logged loudly, recorded in ``<run>/diverged.json``, objective ``+inf``."""
    run_dir = _run_dir(cfg)
    log.error("DIVERGED: %s; this job's sweep objective is +inf (%s)", error, run_dir)
    atomic_write_text(run_dir / "diverged.json", json.dumps({"status": "diverged", "error": str(error)}, indent=2))
    return math.inf


def _objective(metrics: dict, key: str) -> float:
    """The sweep objective: ``metrics[key]``, ``+inf`` when absent or not finite."""
    value = float(metrics.get(key, math.inf))
    return value if math.isfinite(value) else math.inf


@fast_help("hriml-train", "train", "train a model (the task=... group: forecast, pose3d, action, qtc_hmm), pick its "
           "best checkpoint on validation and evaluate it on the test split")
@hydra.main(config_path="../conf", config_name="train", version_base="1.3")
@user_errors("hriml-train")
def main(cfg: DictConfig) -> float:
    """Train; return the sweep objective (the task's ``objective`` metric; the forecaster's is its best
    ``val/mpjpe_mm_1000``, so a sweep tunes on the validation split and never on the test split; ``+inf`` when
    not finite or never validated). A diverged model (non-finite loss or predictions) ends a single run with an
    error (exit 2); in a multirun (``-m``) the job returns ``+inf`` instead, so the sweep goes on and never picks
    it, and its folder holds ``diverged.json``. SIGTERM saves ``last.ckpt`` and exits 143."""
    from lightning.pytorch.utilities.exceptions import SIGTERMException  # Lightning: keeps --help fast

    check_config_types(cfg, TRAIN_TYPES)
    task = instantiate(cfg.task)
    try:
        metrics = train(cfg, task)
    except NonFiniteError as e:
        if _in_multirun():
            return _diverged(cfg, e)
        raise
    except SIGTERMException:
        log.error("hriml-train: stopped by SIGTERM; resume with hydra.run.dir=%s ckpt_path=last", _run_dir(cfg))
        sys.exit(143)
    return _objective(metrics, task.objective)


if __name__ == "__main__":
    main()
