"""The command-line jobs end to end on a tiny run: train, resume, evaluate, Table 1, notebook, bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import torch
from hydra import compose, initialize_config_module
from hydra.errors import ConfigCompositionException
from omegaconf.errors import ConfigAttributeError, ConfigKeyError

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
SMOKE = ["experiment=smoke", "evaluate.figures=true"]


def _run(module: str, args: list[str], env: dict, cwd: Path, check: bool = True) -> subprocess.CompletedProcess:
    p = subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, env=env, capture_output=True, text=True,
                       timeout=600)
    if check and p.returncode != 0:
        raise AssertionError(f"{module} {args} failed ({p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")
    return p


@pytest.fixture(scope="session")
def env(tmp_path_factory) -> dict:
    tmp = tmp_path_factory.mktemp("mlflow")
    e = dict(os.environ, MLFLOW_TRACKING_URI=f"sqlite:///{tmp / 'mlflow.db'}", HYDRA_FULL_ERROR="0")
    e.pop("HRIML_DEBUG", None)
    return e


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory, env) -> Path:
    work = tmp_path_factory.mktemp("train")
    run = work / "sweep" / "0_smoke"
    _run("hriml.apps.train", SMOKE + [f"hydra.run.dir={run}", "seed=1"], env, work)
    return run


# --- configuration -----------------------------------------------------------------------------------------

def _compose(overrides, name="train", hydra_cfg=False):
    with initialize_config_module("hriml.conf", version_base="1.3"):
        return compose(name, overrides=overrides, return_hydra_config=hydra_cfg)


def test_default_config_is_the_papers_recipe():
    cfg = _compose([])
    net = cfg.model.net
    assert (net.time2vec, net.attention, net.residual, net.bidirectional, net.num_layers) == (64, True, True, True, 1)
    assert net.dropout == 0.1 and cfg.optim.lr == 0.005
    assert cfg.trainer.max_steps == 3000 and cfg.data.batch_size == 8
    assert (cfg.data.fps, cfg.data.past_s, cfg.data.future_s) == (15, 2.0, 1.0)


def test_overrides_as_hydra_users_expect():
    cfg = _compose(["model=seq2seq_base", "trainer.max_steps=500", "data.fps=15", "seed=3"])
    assert cfg.model.name == "seq2seq_base" and cfg.model.net.num_layers == 2 and not cfg.model.net.residual
    assert cfg.trainer.max_steps == 500 and cfg.seed == 3


def test_unknown_key_and_group_option_are_errors_that_name_them():
    with pytest.raises((ConfigCompositionException, ConfigAttributeError, ConfigKeyError), match="max_stepz"):
        _compose(["trainer.max_stepz=5"])
    with pytest.raises(ConfigCompositionException, match="seq2seq_nope"):
        _compose(["model=seq2seq_nope"])


def test_table1_sweep_covers_every_row_and_three_seeds_and_slurm_is_a_config_away():
    cfg = _compose(["experiment=table1_ablation"], hydra_cfg=True)
    params = cfg.hydra.sweeper.params
    models = params.model.split(",")
    assert len(models) == 9 and "seq2seq_beam" in models and "seq2seq_base" in models and "simlpe" in models
    assert len(params.seed.split(",")) >= 3
    assert "joblib" in cfg.hydra.launcher._target_.lower()
    slurm = _compose(["experiment=table1_ablation", "hydra/launcher=submitit_slurm"], hydra_cfg=True)
    assert "submitit" in slurm.hydra.launcher._target_.lower()
    for m in models:  # every row's config builds its network
        _compose([f"model={m}"])


# --- training ----------------------------------------------------------------------------------------------

def test_train_writes_config_checkpoints_metrics_figures(smoke_run):
    for f in ["config.yaml", "checkpoints/best.ckpt", "checkpoints/last.ckpt", "metrics.json", "metrics.csv",
              "summary.md", "figures/wrist_trajectories.png", "figures/error_vs_horizon.png"]:
        assert (smoke_run / f).is_file(), f
    m = json.loads((smoke_run / "metrics.json").read_text())
    assert m["model"] == "seq2seq_t2v64" and m["seed"] == 1 and m["steps"] == 40
    for method in ("model", "zero_velocity", "constant_velocity"):
        for ms in (330, 720, 1000):
            assert m[f"{method}/mpjpe_mm_{ms}"] > 0
            assert 0 <= m[f"{method}/acc_pct_{ms}"] <= 100
    # checkpoints load with weights_only=True (no pickled objects)
    ckpt = torch.load(smoke_run / "checkpoints/best.ckpt", weights_only=True)
    assert ckpt["hyper_parameters"]["kind"].startswith("hriml.pose_forecaster")


def test_train_logs_to_mlflow(smoke_run, env):
    from mlflow.tracking import MlflowClient

    m = json.loads((smoke_run / "metrics.json").read_text())
    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    run = client.get_run(m["mlflow_run_id"])
    assert run.data.metrics["test/model/mpjpe_mm_1000"] == pytest.approx(m["model/mpjpe_mm_1000"])
    assert "val/mpjpe_mm_1000" in run.data.metrics
    names = {a.path for a in client.list_artifacts(run.info.run_id)}
    assert {"config.yaml", "metrics.json", "figures", "checkpoints"} <= names


@pytest.mark.slow  # a second training run (~45 s); resuming is tested bit for bit in test_hostile_training
def test_resume_from_last_checkpoint(smoke_run, env, tmp_path):
    run = tmp_path / "resumed"
    import shutil

    shutil.copytree(smoke_run, run)
    _run("hriml.apps.train", SMOKE + [f"hydra.run.dir={run}", "seed=1", "ckpt_path=last", "trainer.max_steps=60",
                                      "logger=none"], env, tmp_path)
    assert json.loads((run / "metrics.json").read_text())["steps"] == 60


@pytest.mark.slow  # two training runs (~40 s)
def test_a_resumed_training_continues_its_mlflow_run(env, tmp_path):
    from mlflow.tracking import MlflowClient

    run = tmp_path / "run"
    _run("hriml.apps.train", SMOKE + [f"hydra.run.dir={run}", "seed=2", "trainer.max_steps=20",
                                      "evaluate.figures=false"], env, tmp_path)
    first = json.loads((run / "metrics.json").read_text())["mlflow_run_id"]
    assert (run / "mlflow_run_id.txt").read_text() == first
    _run("hriml.apps.train", SMOKE + [f"hydra.run.dir={run}", "seed=2", "trainer.max_steps=40", "ckpt_path=last",
                                      "evaluate.figures=false"], env, tmp_path)
    m = json.loads((run / "metrics.json").read_text())
    assert m["mlflow_run_id"] == first and m["steps"] == 40
    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    r = client.get_run(first)
    assert r.data.params["trainer.max_steps"] == "20" and r.data.params["resume/trainer.max_steps"] == "40"
    assert r.data.params["test/seed"] == "2" and "test/seed" not in r.data.metrics  # a setting, not a result
    steps = sorted(x.step for x in client.get_metric_history(first, "val/mpjpe_mm_1000"))
    assert len(steps) >= 2 and steps[0] < 20 <= steps[-1]  # one validation curve over both parts
    assert r.data.tags["hriml.version"] and r.data.tags["hriml.git_commit"]


def test_resume_without_checkpoint_is_a_clear_error(env, tmp_path):
    p = _run("hriml.apps.train", SMOKE + [f"hydra.run.dir={tmp_path / 'empty'}", "ckpt_path=last", "logger=none"],
             env, tmp_path, check=False)
    assert p.returncode == 2 and "ckpt_path=last: no checkpoint" in p.stderr


def test_unknown_override_on_the_command_line(env, tmp_path):
    p = _run("hriml.apps.train", ["trainer.max_stepz=5"], env, tmp_path, check=False)
    assert p.returncode != 0 and "max_stepz" in p.stderr


# --- evaluation ----------------------------------------------------------------------------------------------

def test_evaluate_on_synthetic_test_split(smoke_run, env, tmp_path):
    out = tmp_path / "eval"
    _run("hriml.apps.evaluate", [
        f"ckpt={smoke_run / 'checkpoints/best.ckpt'}", "data.synthetic.n_subjects=5",
        "data.synthetic.sequences_per_subject=1", "data.synthetic.duration_s=20", "data.synthetic.val_subjects=[S04]",
        "data.synthetic.test_subjects=[S05]", f"out_dir={out}"], env, tmp_path)
    summary = pd.read_csv(out / "summary.csv")
    assert list(summary["method"]) == ["model", "zero_velocity", "constant_velocity"]
    train_m = json.loads((smoke_run / "metrics.json").read_text())
    # same checkpoint, same test windows: the same numbers as the training job's own evaluation
    assert summary.loc[0, "mpjpe_mm_1000"] == pytest.approx(train_m["model/mpjpe_mm_1000"], rel=1e-4)
    assert (out / "figures/error_vs_horizon.png").is_file()
    # its own MLflow run, linked to the run that trained the model
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    run = client.get_run(json.loads((out / "metrics.json").read_text())["mlflow_run_id"])
    assert run.data.tags["hriml.model_run_id"] == train_m["mlflow_run_id"]
    assert client.get_experiment(run.info.experiment_id).name == "hriml-evaluate"
    assert run.data.metrics["test/model/mpjpe_mm_1000"] == pytest.approx(summary.loc[0, "mpjpe_mm_1000"])


def test_evaluate_on_real_bvh(smoke_run, env, tmp_path):
    out = tmp_path / "bvh"
    files = sorted(DATA.glob("*.bvh"))
    assert files, "tests/data holds trimmed BVH files"
    _run("hriml.apps.evaluate", [f"ckpt={smoke_run / 'checkpoints/best.ckpt'}", "data=bvh",
                                 f"data.paths=[{files[0]}]", f"out_dir={out}", "figures=false"], env, tmp_path)
    m = json.loads((out / "metrics.json").read_text())
    assert m["source"] == "bvh" and m["n_windows"] > 0 and m["zero_velocity/mpjpe_mm_1000"] > 0


def test_evaluate_bad_checkpoints(env, tmp_path):
    junk = tmp_path / "junk.ckpt"
    junk.write_text("not a checkpoint")
    p = _run("hriml.apps.evaluate", [f"ckpt={junk}"], env, tmp_path, check=False)
    assert p.returncode == 2 and "not a readable PyTorch checkpoint" in p.stderr
    other = tmp_path / "other.ckpt"
    torch.save({"state_dict": {}, "hyper_parameters": {"kind": "some.other.model"}}, other)
    p = _run("hriml.apps.evaluate", [f"ckpt={other}"], env, tmp_path, check=False)
    assert p.returncode == 2 and "expected an hriml pose-forecaster checkpoint" in p.stderr
    p = _run("hriml.apps.evaluate", [f"ckpt={tmp_path / 'missing.ckpt'}"], env, tmp_path, check=False)
    assert p.returncode == 2 and "no such checkpoint" in p.stderr


# --- Table 1 and the notebook ----------------------------------------------------------------------------

def test_table1_and_notebook_on_a_tiny_run(smoke_run, env, tmp_path):
    out = tmp_path / "table1"
    p = _run("hriml.apps.table1", [str(smoke_run.parent), "--out", str(out), "--repeats", "5"], env, tmp_path)
    table = pd.read_csv(out / "results.csv")
    assert list(table["model"]) == ["seq2seq_t2v64", "zero_velocity", "constant_velocity"]
    assert "MPJPE 1000 ms (mm)" in table.columns and "CPU time 330 ms (ms)" in table.columns
    md = (out / "results.md").read_text()
    assert "share of predicted joints within 10 cm" in md and "frame 5" in md
    assert "Regenerate" in p.stdout

    import jupytext
    from nbclient import NotebookClient

    nb = jupytext.read(ROOT / "notebooks" / "table1.py")
    os.environ["HRIML_TABLE1_DIR"] = str(out)
    os.environ["MLFLOW_TRACKING_URI"] = env["MLFLOW_TRACKING_URI"]
    try:
        client = NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}})
        client.execute()
    finally:
        os.environ.pop("HRIML_TABLE1_DIR")
        os.environ.pop("MLFLOW_TRACKING_URI")
    assert (out / "notebook_mpjpe_vs_horizon.png").is_file()


def test_forecaster_trains_on_the_upper_body_layout_too(env, tmp_path):
    run = tmp_path / "upper8"
    _run("hriml.apps.train", SMOKE + [f"hydra.run.dir={run}", "data.layout=UPPER8", "logger=none",
                                      "evaluate.figures=false", "model=seq2seq_am_rc_bi"], env, tmp_path)
    m = json.loads((run / "metrics.json").read_text())
    assert m["layout"] == "UPPER8" and m["model/mpjpe_mm_1000"] > 0
    ckpt = torch.load(run / "checkpoints/last.ckpt", weights_only=True)
    assert ckpt["hyper_parameters"]["layout"] == "UPPER8"
