"""Issue 13, training side: a diverged run is never a score, a killed run resumes as if never killed, a
checkpoint is data and never code, and the command lines answer bad input with one line naming it."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import lightning as L
import pytest
import torch
from hydra import compose, initialize_config_module
from lightning.pytorch.utilities.exceptions import SIGTERMException

import hriml.apps.train as train_app
from hriml.checks import NonFiniteError
from hriml.training import runner
from hriml.training.checkpoint import load_checkpoint, load_forecast_module
from hriml.training.metrics import accuracy_per_step, mpjpe_per_step

# a small synthetic set: 3 subjects of 12 s, one each for val and test
TINY = ["experiment=smoke", "logger=none", "evaluate.figures=false", "callbacks.progress_bar.refresh_rate=0",
        "data.synthetic.n_subjects=3", "data.synthetic.duration_s=12.0", "data.synthetic.val_subjects=[S02]",
        "data.synthetic.test_subjects=[S03]"]


def _cfg(run_dir: Path, *overrides: str):
    with initialize_config_module("hriml.conf", version_base="1.3"):
        return compose("train", overrides=[*TINY, f"+run_dir={run_dir}", *overrides])


class _KillAt(L.Callback):
    """Stops the run at ``step`` the way Lightning stops it on SIGTERM (between two steps)."""

    def __init__(self, step: int, exc: type[BaseException] = SIGTERMException):
        self.step, self.exc = step, exc

    def on_train_batch_end(self, trainer, *args):
        if trainer.global_step == self.step:
            raise self.exc()


def _train(monkeypatch, cfg, *extra_callbacks):
    real = runner.lightning_trainer

    def with_extra(c, run_dir, **kw):
        trainer, mlf, callbacks = real(c, run_dir, **kw)
        trainer.callbacks.extend(extra_callbacks)
        return trainer, mlf, callbacks

    monkeypatch.setattr(runner, "lightning_trainer", with_extra)
    return train_app.train(cfg)


def _env(tmp_path: Path) -> dict:
    env = dict(os.environ, MLFLOW_TRACKING_URI=f"sqlite:///{tmp_path / 'mlflow.db'}", HYDRA_FULL_ERROR="0")
    env.pop("HRIML_DEBUG", None)
    return env


def _cli(module: str, args: list[str], tmp_path: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *args], cwd=tmp_path, env=_env(tmp_path),
                          capture_output=True, text=True, timeout=timeout)


# --- 1. a diverged model is never scored ------------------------------------------------------------------

def test_nan_prediction_is_an_error_and_nan_target_is_left_out():
    target = torch.zeros(2, 3, 4, 3)
    pred = torch.full_like(target, 0.1)
    target[0, :, 1] = float("nan")  # a joint the recording lacks: left out of the mean
    expected = math.sqrt(3 * 0.01)
    assert torch.allclose(mpjpe_per_step(pred, target), torch.full((3,), expected))
    assert torch.allclose(accuracy_per_step(pred, target, radius=0.2), torch.ones(3))
    pred[1, 2, 3, 0] = float("nan")  # a prediction of a known joint
    with pytest.raises(NonFiniteError, match="1 of 21 predicted joints are NaN"):
        mpjpe_per_step(pred, target)
    pred[1, 2, 3, 0] = float("inf")
    with pytest.raises(NonFiniteError):
        accuracy_per_step(pred, target)
    pred[1, 2, 3, 0] = 0.1
    pred[0, 0, 1] = float("nan")  # NaN prediction where the target is missing too: nothing to score
    assert torch.isfinite(mpjpe_per_step(pred, target)).all()


def test_diverged_run_fails_loudly_and_a_nan_checkpoint_is_not_scored(tmp_path):
    run = tmp_path / "run"
    with pytest.raises(NonFiniteError, match="training diverged at step"):
        train_app.train(_cfg(run, "trainer.max_steps=20", "trainer.val_check_interval=10", "optim.lr=1e30"))
    assert not (run / "metrics.json").exists()
    # a checkpoint whose weights are NaN: the evaluation refuses it instead of printing 0.0 mm
    good = tmp_path / "good"
    train_app.train(_cfg(good, "trainer.max_steps=4", "trainer.val_check_interval=2"))
    ckpt = load_checkpoint(good / "checkpoints" / "best.ckpt")
    ckpt["state_dict"] = {k: torch.full_like(v, float("nan")) if v.is_floating_point() else v
                          for k, v in ckpt["state_dict"].items()}
    torch.save(ckpt, tmp_path / "nan.ckpt")
    with initialize_config_module("hriml.conf", version_base="1.3"):
        ecfg = compose("evaluate", overrides=[f"ckpt={tmp_path / 'nan.ckpt'}", f"out_dir={tmp_path / 'eval'}",
                                              "figures=false", *[o for o in TINY if o.startswith("data.")]])
    from hriml.apps.evaluate import evaluate

    with pytest.raises(NonFiniteError):
        evaluate(ecfg)


def test_every_task_stops_on_a_non_finite_loss():
    from hriml.training.action_module import ActionModule
    from hriml.training.metrics import check_loss

    assert check_loss(torch.tensor(0.5), 3, 0.01) == 0.5
    with pytest.raises(NonFiniteError, match=r"training diverged at step 3: train/loss is nan \(lr=0.01\)"):
        check_loss(torch.tensor(float("nan")), 3, 0.01)
    action = ActionModule(n_joints=15, hidden=(8, 8, 8, 8))
    x = torch.full((4, action.net.n_features), float("nan"))
    with pytest.raises(NonFiniteError, match="training diverged"):
        action.training_step((x, torch.zeros(4, dtype=torch.long)), 0)


def test_a_sweep_gets_inf_for_a_diverged_job_and_goes_on(tmp_path):
    p = _cli("hriml.apps.train", ["-m", *TINY, "trainer.max_steps=6", "trainer.val_check_interval=3",
                                  "optim.lr=1e30,0.005", f"hydra.sweep.dir={tmp_path / 'sweep'}"], tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "DIVERGED" in p.stderr + p.stdout
    jobs = sorted((tmp_path / "sweep").iterdir())
    diverged = [j for j in jobs if (j / "diverged.json").exists()]
    finished = [j for j in jobs if (j / "metrics.json").exists()]
    assert len(diverged) == 1 and len(finished) == 1
    assert json.loads((diverged[0] / "diverged.json").read_text())["status"] == "diverged"


# --- 2. a resumed run is the same run ---------------------------------------------------------------------

RESUME = ["data.batch_size=64", "trainer.max_steps=30", "trainer.val_check_interval=10",
          "callbacks.last_checkpoint.every_n_steps=5"]


def _weights(path: Path) -> dict:
    return load_checkpoint(path)["state_dict"]


@pytest.fixture(scope="module")
def whole_run(tmp_path_factory) -> tuple[Path, dict]:
    run = tmp_path_factory.mktemp("whole")
    return run, train_app.train(_cfg(run, *RESUME))


# 2 batches per epoch: step 7 is mid-epoch after a cadence save, step 10 ends an epoch where a validation and
# a cadence save fall too
@pytest.mark.parametrize("kill_at", [7, 10])
def test_resumed_run_reproduces_the_uninterrupted_one_bit_for_bit(tmp_path, monkeypatch, whole_run, kill_at):
    whole_dir, whole = whole_run
    killed = tmp_path / "killed"
    with pytest.raises(SIGTERMException):
        _train(monkeypatch, _cfg(killed, *RESUME), _KillAt(kill_at))
    assert load_checkpoint(killed / "checkpoints" / "last.ckpt")["global_step"] == kill_at  # saved on SIGTERM
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        resumed = _train(monkeypatch, _cfg(killed, *RESUME, "ckpt_path=last"))
    assert not any("not resumable" in str(w.message) for w in record)
    assert resumed["steps"] == whole["steps"] == 30
    a, b = _weights(whole_dir / "checkpoints" / "last.ckpt"), _weights(killed / "checkpoints" / "last.ckpt")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert resumed["model/mpjpe_mm_1000"] == whole["model/mpjpe_mm_1000"]


# --- 5. a kill loses at most the checkpoint cadence ---------------------------------------------------------

def test_last_checkpoint_is_written_on_a_clock_before_any_validation(tmp_path, monkeypatch):
    """A hard kill (nothing saved at the moment of death) before the first validation: last.ckpt is there."""
    run = tmp_path / "run"
    with pytest.raises(RuntimeError, match="hard kill"):
        _train(monkeypatch, _cfg(run, "trainer.max_steps=40", "trainer.val_check_interval=40",
                                 "callbacks.last_checkpoint.every_s=0.001"),
               _KillAt(9, lambda: RuntimeError("hard kill")))
    assert not (run / "checkpoints" / "best.ckpt").exists()
    assert load_checkpoint(run / "checkpoints" / "last.ckpt")["global_step"] == 9


def test_default_config_saves_last_every_minute_independent_of_validation():
    with initialize_config_module("hriml.conf", version_base="1.3"):
        cfg = compose("train")
    assert cfg.callbacks.last_checkpoint.every_s == 60
    assert cfg.callbacks.model_checkpoint.save_last is False  # last.ckpt has one writer


def test_sigterm_saves_last_and_the_run_resumes(tmp_path):
    run = tmp_path / "run"
    args = [*TINY, "trainer.max_steps=100000", "trainer.val_check_interval=100000", f"hydra.run.dir={run}"]
    last = run / "checkpoints" / "last.ckpt"
    proc = subprocess.Popen([sys.executable, "-m", "hriml.apps.train", *args,
                             "callbacks.last_checkpoint.every_n_steps=50",
                             "callbacks.last_checkpoint.every_s=100000"],  # no time-based save on a slow machine
                            cwd=tmp_path, env=_env(tmp_path),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 600  # a loaded 2-core machine took over 240 s to step 50
        while not last.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)  # the first cadence save: the run is in its training loop
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 143, out[-3000:]
    step = load_checkpoint(last)["global_step"]
    assert step >= 50, out[-3000:]
    p = _cli("hriml.apps.train", [*args[:-3], f"trainer.max_steps={step + 3}", "trainer.val_check_interval=3",
                                  f"hydra.run.dir={run}", "ckpt_path=last"], tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    assert json.loads((run / "metrics.json").read_text())["steps"] == step + 3


# --- 4 and 9. a checkpoint is data: validated, never code ------------------------------------------------

@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory) -> dict:
    run = tmp_path_factory.mktemp("ckpt")
    train_app.train(_cfg(run, "trainer.max_steps=2", "trainer.val_check_interval=2"))
    return load_checkpoint(run / "checkpoints" / "best.ckpt")


def _crafted(tmp_path: Path, ckpt: dict, **hp) -> Path:
    bad = dict(ckpt, hyper_parameters={**ckpt["hyper_parameters"], **hp})
    torch.save(bad, tmp_path / "crafted.ckpt")
    return tmp_path / "crafted.ckpt"


def test_checkpoint_cannot_choose_what_gets_built(tmp_path, tiny_ckpt):
    marker = tmp_path / "pwned"
    net = dict(tiny_ckpt["hyper_parameters"]["net"])
    for target in ("os.system", "builtins.exec", "subprocess.Popen"):
        path = _crafted(tmp_path, tiny_ckpt, net={**net, "_target_": target})
        with pytest.raises(ValueError, match=f"_target_='{target}': not a forecasting network"):
            load_forecast_module(path)
    nested = {**net, "hidden_size": {"_target_": "os.system", "command": f"touch {marker}"}}
    with pytest.raises(ValueError, match="not plain values"):
        load_forecast_module(_crafted(tmp_path, tiny_ckpt, net=nested))
    with pytest.raises(ValueError, match="are not settings of an hriml forecaster"):
        load_forecast_module(_crafted(tmp_path, tiny_ckpt, _target_="os.system"))
    assert not marker.exists()


@pytest.mark.parametrize("key,value,match", [
    ("fps", -15.0, "fps must be a finite number > 0"),
    ("fps", float("nan"), "fps must be"),
    ("t_in", 0, "t_in"),
    ("t_out", 2.5, "t_out"),
    ("layout", "NOPE17", "unknown joint layout"),
    ("scale", [1.0, 0.0, 1.0], "scale"),
    ("lr", "abc", "optim.lr"),
])
def test_checkpoint_hyper_parameters_are_validated_on_load(tmp_path, tiny_ckpt, key, value, match):
    with pytest.raises(ValueError, match=match) as e:
        load_forecast_module(_crafted(tmp_path, tiny_ckpt, **{key: value}))
    assert "crafted.ckpt" in str(e.value)


def test_checkpoint_without_required_settings_is_one_clear_error(tmp_path, tiny_ckpt):
    hp = dict(tiny_ckpt["hyper_parameters"])
    del hp["net"]
    torch.save(dict(tiny_ckpt, hyper_parameters=hp), tmp_path / "nonet.ckpt")
    with pytest.raises(ValueError, match="nonet.ckpt: bad hyper_parameters"):
        load_forecast_module(tmp_path / "nonet.ckpt")


# --- 11. clear errors instead of tracebacks ----------------------------------------------------------------

@pytest.mark.parametrize("module,args,expected", [
    ("hriml.apps.evaluate", [], "ckpt is required"),
    ("hriml.apps.export", [], "ckpt is required"),
    ("hriml.apps.evaluate", ["ckpt=x.ckpt", "data=bvh"], "data.paths is required"),
    ("hriml.apps.train", ["seed=abc"], "seed='abc': expected a whole number"),
    ("hriml.apps.train", ["trainer.max_steps=abc"], "trainer.max_steps='abc': expected a whole number"),
])
def test_command_lines_answer_bad_input_with_one_line(tmp_path, module, args, expected):
    p = _cli(module, args, tmp_path, timeout=120)
    assert p.returncode == 2, p.stderr[-2000:]
    assert expected in p.stderr and "Traceback" not in p.stderr, p.stderr[-2000:]
