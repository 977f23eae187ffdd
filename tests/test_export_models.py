"""hriml-export for the 3D pose CNN and the action classifier: kind detection, ONNX output equal to PyTorch,
per-kind defaults, MLflow logging, clear errors for bad files, and no file left after a parity failure."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch
from hydra import compose, initialize_config_module

import hriml.runtime.export_action as export_action_mod
from hriml.apps.export import checkpoint_kind, export
from hriml.data.actions import make_action_dataset
from hriml.models.action import features_2d
from hriml.perception.operators import load_action_classifier
from hriml.runtime.export import ParityError
from hriml.training.action_module import train_action
from hriml.training.pose3d_module import MODEL_KIND as POSE3D_KIND
from hriml.training.pose3d_module import Pose3DModule, load_pose3d_net

TINY_NET = {"width": 0.5, "stages": 1, "head_channels": 16, "res_blocks": 1, "in_channels": 2}


def _cfg(ckpt, *overrides):
    with initialize_config_module("hriml.conf", version_base="1.3"):
        return compose("export", overrides=[f"ckpt={ckpt}", *overrides])


@pytest.fixture(scope="module")
def pose3d_ckpt(tmp_path_factory) -> Path:
    """A Lightning-format checkpoint of a tiny, untrained Pose3DModule at ``<run>/checkpoints/best.ckpt``."""
    torch.manual_seed(0)
    module = Pose3DModule(net=TINY_NET)
    path = tmp_path_factory.mktemp("pose3d_run") / "checkpoints" / "best.ckpt"
    path.parent.mkdir()
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams)}, path)
    return path


@pytest.fixture(scope="module")
def action_ckpt(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("action_run")
    train_action(n_per_class=60, epochs=1, batch_size=64, seed=0, out_dir=run)
    return run / "action_classifier.pt"


@pytest.fixture(scope="module")
def scene_image() -> np.ndarray:
    """One rendered depth + thermal frame ``(1, 2, H, W)`` float32 of a two-person synthetic scene."""
    from hriml.data.scenes import make_scene_sequence, render

    r = render(make_scene_sequence(2, 1.0, fps=10, seed=3), 0)
    return np.stack([r["depth"], r["thermal"]])[None].astype(np.float32)


def test_kinds_are_read_from_the_files(pose3d_ckpt, action_ckpt):
    assert load_pose3d_net(pose3d_ckpt).backbone.stem[0].in_channels == 2
    assert checkpoint_kind(pose3d_ckpt) == "pose3d"
    assert checkpoint_kind(action_ckpt) == "action"


def test_pose3d_export_matches_the_network_on_a_depth_thermal_image(pose3d_ckpt, scene_image):
    res = export(_cfg(pose3d_ckpt))
    out = pose3d_ckpt.parent.parent / "export" / "pose3d.onnx"
    assert res["kind"] == "pose3d" and res["path"] == out.resolve() and out.is_file()
    assert res["tolerance"] == 1e-4 and set(res["parity"]) == {(1, 256, 455), (2, 128, 200), (3, 192, 320)}
    assert res["max_error"] <= 1e-4 and res["mlflow_run_id"] is None  # no metrics.json: nothing to log to
    onnx.checker.check_model(onnx.load(str(out)))
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    got = dict(zip(["heatmaps", "pafs", "locmaps"], sess.run(None, {"image": scene_image})))
    ref = load_pose3d_net(pose3d_ckpt).predict(torch.from_numpy(scene_image))
    for k, v in ref.items():
        assert got[k].shape == tuple(v.shape)
        np.testing.assert_allclose(got[k], v.numpy(), atol=1e-4, rtol=0)


def test_action_export_matches_the_classifier_and_logs_to_mlflow(action_ckpt, tmp_path, monkeypatch, capsys):
    from mlflow.tracking import MlflowClient

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    client = MlflowClient(tracking_uri=uri)
    rid = client.create_run(client.create_experiment("export-models", (tmp_path / "art").as_uri())).info.run_id
    metrics = action_ckpt.parent / "metrics.json"
    metrics.write_text(json.dumps({"mlflow_run_id": rid}))
    try:
        res = export(_cfg(action_ckpt))
    finally:
        metrics.unlink()
    out = action_ckpt.parent / "export" / "action_classifier.onnx"
    assert res["path"] == out.resolve() and out.is_file() and res["mlflow_run_id"] == rid
    assert res["tolerance"] == 1e-5 and res["max_error"] <= 1e-5
    assert set(res["parity"]) == {(s, b) for s in ("samples", "random") for b in (1, 7, 64)}
    printed = capsys.readouterr().out
    assert "parity (tolerance 1e-05)" in printed and "| inputs" in printed and "max abs(ORT - PyTorch)" in printed
    assert [a.path for a in client.list_artifacts(rid, "onnx")] == ["onnx/action_classifier.onnx"]
    assert client.get_run(rid).data.metrics["export/parity_max_abs"] == pytest.approx(res["max_error"])

    model = onnx.load(str(out))
    meta = {p.key: p.value for p in model.metadata_props}
    assert json.loads(meta["hriml.actions"]) == ["T-Pose", "Sit", "Stand", "Operate"]
    assert meta["hriml.kind"] == "hriml.action_classifier/1"
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["features"] and [o.name for o in sess.get_outputs()] == ["logits"]
    X, _, _ = make_action_dataset(25, seed=11)  # 100 people, some joints missing
    feats, ok = features_2d(X)
    logits = sess.run(["logits"], {"features": feats})[0]
    net = load_action_classifier(action_ckpt)
    with torch.no_grad():
        np.testing.assert_allclose(logits, net(torch.from_numpy(feats)).numpy(), atol=1e-5, rtol=0)
    np.testing.assert_array_equal(np.where(ok, logits.argmax(1), -1), net.predict(X))


def test_user_options_apply_to_the_other_kinds(action_ckpt, pose3d_ckpt, tmp_path):
    res = export(_cfg(action_ckpt, "tolerance=0.5", "batch_sizes=[3]", f"out={tmp_path / 'a.onnx'}"))
    assert res["tolerance"] == 0.5 and set(res["parity"]) == {("samples", 3), ("random", 3)}
    assert (tmp_path / "a.onnx").is_file()
    with pytest.raises(ValueError, match=r"lengths=.*forecasters only"):
        export(_cfg(pose3d_ckpt, "lengths=[5]"))
    with pytest.raises(ValueError, match=r"out=.*must end in \.onnx"):
        export(_cfg(action_ckpt, f"out={tmp_path / 'a.txt'}"))
    with pytest.raises(ValueError, match="tolerance must be a finite number >= 0"):
        export(_cfg(action_ckpt, "tolerance=-1"))


def test_bad_files_are_one_clear_error_naming_them(tmp_path):
    junk = tmp_path / "junk.pt"
    for k in range(60):  # random bytes trip torch.load in several ways (UnpicklingError, IndexError, KeyError, ...)
        junk.write_bytes(np.random.default_rng(k).bytes(256))
        with pytest.raises(ValueError, match=rf"ckpt={junk}: not a readable PyTorch checkpoint.*expected a checkpoint"):
            export(_cfg(junk))
    other = tmp_path / "other.pt"
    torch.save({"kind": "someone.else/3", "state_dict": {}}, other)
    with pytest.raises(ValueError, match=rf"ckpt={other}: unknown model kind 'someone.else/3'.*{POSE3D_KIND}"):
        export(_cfg(other))
    lightning = tmp_path / "other.ckpt"
    torch.save({"state_dict": {}, "hyper_parameters": {"kind": "x/1"}}, lightning)
    with pytest.raises(ValueError, match=rf"ckpt={lightning}: unknown model kind 'x/1'.*hriml.action_classifier/1"):
        export(_cfg(lightning))
    with pytest.raises(FileNotFoundError, match=rf"ckpt={tmp_path / 'missing.ckpt'}: no such checkpoint"):
        export(_cfg(tmp_path / "missing.ckpt"))


def test_parity_failure_leaves_no_file(action_ckpt, pose3d_ckpt, tmp_path, monkeypatch):
    real_run = export_action_mod._run_logits
    monkeypatch.setattr(export_action_mod, "_run_logits", lambda s, x: real_run(s, x) + 1e-3)
    out = tmp_path / "action" / "a.onnx"
    with pytest.raises(ParityError, match=r"differs from PyTorch by 0\.001.*nothing was written"):
        export(_cfg(action_ckpt, f"out={out}"))
    assert not out.parent.exists() or not any(out.parent.iterdir())

    class Corrupt(ort.InferenceSession):
        def run(self, *a, **k):
            return [o + 1.0 for o in super().run(*a, **k)]

    monkeypatch.setattr(ort, "InferenceSession", Corrupt)
    out = tmp_path / "pose3d" / "p.onnx"
    with pytest.raises(ParityError, match="nothing was written"):
        export(_cfg(pose3d_ckpt, f"out={out}"))
    assert not any(out.parent.iterdir())  # neither the file nor a temporary one


def test_cli_exports_an_action_classifier_and_refuses_an_unknown_kind(action_ckpt, tmp_path):
    env = dict(os.environ, HYDRA_FULL_ERROR="0", OMP_NUM_THREADS="1")
    env.pop("HRIML_DEBUG", None)
    out = tmp_path / "cli.onnx"
    cmd = [sys.executable, "-m", "hriml.apps.export", f"ckpt={action_ckpt}", f"out={out}", "mlflow=false",
           f"hydra.run.dir={tmp_path / 'hydra'}"]
    p = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert out.is_file() and "parity (tolerance 1e-05)" in p.stdout
    # tolerance given on the command line applies even at the forecaster's default value
    p = subprocess.run(cmd[:-1] + ["tolerance=1e-4", f"hydra.run.dir={tmp_path / 'hydra2'}"], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and "parity (tolerance 0.0001)" in p.stdout, p.stderr[-2000:]
    other = tmp_path / "other.pt"
    torch.save({"kind": "someone.else/3", "state_dict": {}}, other)
    p = subprocess.run([sys.executable, "-m", "hriml.apps.export", f"ckpt={other}",
                        f"hydra.run.dir={tmp_path / 'hydra3'}"], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert p.stderr.strip().splitlines()[-1].startswith(f"hriml-export: error: ckpt={other}: unknown model kind")
