"""The robot's runtime without the workbench (issue 16): a fresh process loads and runs an exported forecaster, the
3D pose CNN chain with its ONNX action classifier, and the QTC HMM classifier (NumPy and ONNX twins), and neither
torch, Lightning, Hydra nor MLflow is imported; every third-party package it imports is a base dependency of
``pyproject.toml`` (what ``pip install hriml`` brings, without the ``train`` extra). Providers are checked by name.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tomllib

import hriml
from hriml.data.scenes import make_scene_sequence, render
from hriml.models.action import ActionClassifier
from hriml.models.pose3d import Pose3DNet
from hriml.onnx_sessions import check_providers
from hriml.qsr.hmm import QTCClassifier
from hriml.qsr.hmm_onnx import export_classifier
from hriml.runtime.export import parity_poses
from hriml.runtime.export_action import export_action
from hriml.runtime.export_pose3d import export_pose3d
from test_predictor import FPS, T_IN, tiny_export
from test_qtc_hmm import passing_chain

ROOT = Path(hriml.__file__).resolve().parents[2]
# imported when present, needed by nobody: site.py's _distutils_hack; numpy.f2py's optional encoding detection
INCIDENTAL = {"setuptools", "charset-normalizer"}
HEAVY = ("torch", "lightning", "pytorch_lightning", "hydra", "mlflow", "omegaconf")

SCRIPT = r"""
import json, sys, importlib.metadata as md
import numpy as np
from hriml.runtime import load_predictor
from hriml.perception.chain import PerceptionChain
from hriml.qsr.hmm import QTCClassifier
from hriml.qsr.hmm_onnx import OnnxQTCClassifier

d = sys.argv[1]
inputs = np.load(d + "/inputs.npz")
forecast = load_predictor(d + "/forecaster.onnx", threads=1).predict(inputs["past"])
chain = PerceptionChain(d + "/pose3d.onnx", action=d + "/action.onnx", n_operators=1, threads=1)
found = chain.step(inputs["image"], inputs["K"])
chains = [np.load(d + "/chains.npz")[k] for k in ("a", "b")]
qtc_np = QTCClassifier.load(d + "/qtc.npz").predict_many(chains)
qtc_ort = OnnxQTCClassifier(d + "/qtc.onnx").predict(chains)
top = {m.split(".")[0] for m in sys.modules} - set(sys.stdlib_module_names)
dists = md.packages_distributions()
print(json.dumps({"forecast_shape": list(forecast.shape), "forecast_finite": bool(np.isfinite(forecast).all()),
                  "people": len(found), "actions": found.actions.tolist(), "qtc": [qtc_np, qtc_ort],
                  "modules": sorted(top),
                  "distributions": sorted({x for m in top for x in dists.get(m, [])} - {"hriml"})}))
"""


def _base_dependencies() -> set[str]:
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    return {re.split(r"[<>=!~\[; ]", d, maxsplit=1)[0].lower().replace("_", "-") for d in deps}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The three exported models and their inputs, made here with the workbench (torch)."""
    d = tmp_path_factory.mktemp("light_runtime")
    _, report = tiny_export(tmp_path_factory, "seq2seq_t2v64")
    (d / "forecaster.onnx").write_bytes(report.path.read_bytes())
    export_pose3d(Pose3DNet(in_channels=2).eval(), d / "pose3d.onnx", checks=((1, 128, 200),))
    export_action(ActionClassifier().eval(), d / "action.onnx")
    rng = np.random.default_rng(3)
    qtc = QTCClassifier("seed").fit({"left": [passing_chain(-1, rng) for _ in range(6)],
                                     "right": [passing_chain(1, rng) for _ in range(6)]})
    qtc.save(d / "qtc.npz")
    np.savez(d / "chains.npz", a=passing_chain(-1, rng), b=passing_chain(1, rng))
    export_classifier(qtc, d / "qtc.onnx")
    scene = make_scene_sequence(2, 1.0, seed=0)
    r = render(scene, 0, image_size=(200, 128))
    image = np.stack([r["depth"], r["thermal"]]).astype(np.float32)
    K = scene.camera.resized((200, 128)).intrinsics.K
    np.savez(d / "inputs.npz", past=parity_poses("INHARD17", FPS, 2, T_IN, seed=1), image=image, K=K)
    return d


@pytest.fixture(scope="module")
def light_run(exported):
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(exported)], capture_output=True, text=True, timeout=300,
                         cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_runtime_runs_all_three_models_without_the_workbench(light_run):
    assert light_run["forecast_shape"][0] == 2 and light_run["forecast_finite"]
    assert len(light_run["actions"]) == light_run["people"]
    assert light_run["qtc"][0] == light_run["qtc"][1] == ["left", "right"]
    assert not set(HEAVY) & set(light_run["modules"]), "the runtime imported the workbench"


def test_every_package_the_runtime_imports_is_a_base_dependency(light_run):
    base = _base_dependencies()
    used = {d.lower().replace("_", "-") for d in light_run["distributions"]} - INCIDENTAL
    assert not {"torch", "lightning", "hydra-core", "mlflow", "omegaconf"} & base, "the base install is the runtime"
    assert used <= base, f"imported by the runtime but not in the base dependencies: {sorted(used - base)}"


def test_providers_are_checked_by_name():
    assert check_providers(None) == ["CPUExecutionProvider"] == check_providers("cpu")
    with pytest.raises(ValueError, match=r"NoSuchExecutionProvider not installed .* installed: .*CPUExecutionProvider"):
        check_providers(["NoSuchExecutionProvider"])
    with pytest.raises(ValueError, match="providers: expected a provider name"):
        check_providers([3])
