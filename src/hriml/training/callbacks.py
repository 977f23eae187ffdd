"""Lightning callbacks that keep a run's work: ``last.ckpt`` on a clock, on SIGTERM, and the RNG state in it.

- :class:`LastCheckpoint` writes ``<run>/checkpoints/last.ckpt`` every ``every_s`` seconds of training
  (default 60) or every ``every_n_steps`` steps, after each validation, at the end of training and when
  the process receives SIGTERM (a cluster's pre-emption, ``kill``, ``timeout``), so a kill loses at most
  ``every_s`` seconds. Lightning's ``ModelCheckpoint`` keeps ``best.ckpt``; it only saves at validation.
  Ctrl+C (SIGINT) can land in the middle of an optimiser step, so it saves nothing: the last periodic
  checkpoint is the one to resume from.
- :class:`RngState` stores the torch, NumPy and Python RNG states in every checkpoint and restores them when
  a run resumes, so dropout and the input-noise augmentation draw what the uninterrupted run would have.
  With :class:`~hriml.data.resumable.ResumableLoader` a resumed run reproduces the uninterrupted one.
"""

from __future__ import annotations

import logging
import random
import time
from pathlib import Path

import lightning as L
import numpy as np
import torch
from lightning.pytorch.utilities.exceptions import SIGTERMException

from hriml.checks import finite_number, whole_number

__all__ = ["LastCheckpoint", "RngState"]

log = logging.getLogger("hriml.train")


class LastCheckpoint(L.Callback):
    """``last.ckpt`` in ``dirpath`` on a time or step cadence, after validation, at the end and on SIGTERM."""

    def __init__(self, dirpath: str | None = None, every_s: float | None = 60.0, every_n_steps: int | None = None,
                 filename: str = "last.ckpt"):
        if every_s is not None:
            every_s = finite_number("callbacks.last_checkpoint.every_s", every_s, 0.0, strict=True)
        if every_n_steps is not None:
            every_n_steps = whole_number("callbacks.last_checkpoint.every_n_steps", every_n_steps, 1)
        self.dirpath, self.every_s, self.every_n_steps, self.filename = dirpath, every_s, every_n_steps, filename
        self._t_last = time.monotonic()
        self._step_last = -1

    @property
    def path(self) -> Path:
        if not self.dirpath:
            raise ValueError("LastCheckpoint: dirpath is not set")
        return Path(self.dirpath) / self.filename

    def save(self, trainer: L.Trainer, why: str) -> None:
        if trainer.global_step == self._step_last:
            return  # nothing new since the last save
        trainer.save_checkpoint(str(self.path), weights_only=False)  # the full state: resumable
        self._t_last, self._step_last = time.monotonic(), trainer.global_step
        log.debug("last.ckpt at step %d (%s)", trainer.global_step, why)

    def _due(self, step: int) -> bool:
        if self.every_n_steps is not None and step % self.every_n_steps == 0:
            return True
        return self.every_s is not None and time.monotonic() - self._t_last >= self.every_s

    def on_train_start(self, trainer, pl_module) -> None:
        self._t_last, self._step_last = time.monotonic(), trainer.global_step

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        if self._due(trainer.global_step):
            self.save(trainer, "cadence")

    def on_validation_end(self, trainer, pl_module) -> None:
        if not trainer.sanity_checking:
            self.save(trainer, "validation")

    def on_train_end(self, trainer, pl_module) -> None:
        self.save(trainer, "end of training")

    def on_exception(self, trainer, pl_module, exception: BaseException) -> None:
        if isinstance(exception, SIGTERMException):  # raised by Lightning between two steps: a consistent state
            self.save(trainer, "SIGTERM")
            log.warning("SIGTERM at step %d: saved %s; resume with the same hydra.run.dir and ckpt_path=last",
                        trainer.global_step, self.path)


class RngState(L.Callback):
    """The torch, NumPy and Python RNG states in each checkpoint (``checkpoint["hriml_rng"]``), restored on resume."""

    def __init__(self):
        self._pending: dict | None = None

    def on_save_checkpoint(self, trainer, pl_module, checkpoint: dict) -> None:
        name, keys, pos, has_gauss, gauss = np.random.get_state()
        checkpoint["hriml_rng"] = {
            "torch": torch.get_rng_state(),
            "numpy": {"name": name, "keys": torch.from_numpy(keys.astype(np.int64)), "pos": int(pos),
                      "has_gauss": int(has_gauss), "gauss": float(gauss)},
            "python": random.getstate(),
        }

    def on_load_checkpoint(self, trainer, pl_module, checkpoint: dict) -> None:
        self._pending = checkpoint.get("hriml_rng")

    def on_train_start(self, trainer, pl_module) -> None:
        state, self._pending = self._pending, None
        if not state:
            return
        torch.set_rng_state(state["torch"])
        n = state["numpy"]
        np.random.set_state((n["name"], n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"], n["gauss"]))
        random.setstate(state["python"])
