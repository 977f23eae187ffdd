"""Exported forecasters as registered MLflow models (issue 16): logged with a signature and an input example,
registered under a name with the alias ``candidate``, and opened again by ``load_predictor("models:/...")``."""

from __future__ import annotations

import os

import numpy as np
import pytest

from hriml.mlflow_uri import kept_tracking_uri
from hriml.runtime.export import export_onnx, parity_poses
from hriml.runtime.mlflow_models import log_onnx_model
from hriml.runtime.predictor import OnnxPredictor, load_predictor
from test_predictor import FPS, T_IN, tiny_checkpoint


@pytest.fixture(scope="module")
def registered(tmp_path_factory):
    root = tmp_path_factory.mktemp("mlflow_models")
    mp = pytest.MonkeyPatch()
    uri = f"sqlite:///{root / 'mlflow.db'}"
    mp.setenv("MLFLOW_TRACKING_URI", uri)
    from mlflow.tracking._tracking_service import utils as state  # MLflow's global URI, which has no getter

    mp.setattr(state, "_tracking_uri", f"sqlite:///{root / 'stale.db'}")  # as an earlier in-process run may leave it
    mp.chdir(root)  # artifacts of the new run go under the store's default location, inside root
    ckpt = tiny_checkpoint(root, "seq2seq_t2v64")
    first = export_onnx(ckpt, log_to_mlflow=True, register="forecaster_t2v64")
    info = first.mlflow_model  # a second version of the same file, logged into the same run
    second = log_onnx_model(info["run_id"], first.path, parity_poses("INHARD17", FPS, 2, T_IN), None,
                            "forecaster_t2v64", "candidate")
    yield first, second, uri
    mp.undo()


def test_each_export_is_a_new_version_and_the_alias_follows_the_newest(registered):
    first, second, uri = registered
    assert first.mlflow_model["registered_name"] == "forecaster_t2v64" == second["registered_name"]
    assert int(second["version"]) == int(first.mlflow_model["version"]) + 1
    import mlflow  # the client, as a user would read the registry

    client = mlflow.MlflowClient(tracking_uri=uri, registry_uri=uri)
    assert str(client.get_model_version_by_alias("forecaster_t2v64", "candidate").version) == second["version"]


def test_the_model_has_a_signature_and_an_input_example(registered):
    with kept_tracking_uri(registered[2]) as mlflow:
        info = mlflow.models.get_model_info(registered[0].mlflow_model["model_uri"])
    inputs, outputs = info.signature.inputs.to_dict()[0], info.signature.outputs.to_dict()[0]
    assert inputs["tensor-spec"]["dtype"] == "float32" and tuple(inputs["tensor-spec"]["shape"][1:]) == (T_IN, 17, 3)
    assert tuple(outputs["tensor-spec"]["shape"][2:]) == (17, 3)
    assert info.saved_input_example_info is not None


def test_load_predictor_opens_the_alias_and_forecasts_as_the_file(registered):
    first, second, _ = registered
    past = parity_poses("INHARD17", FPS, 3, T_IN + 4, seed=2)
    by_alias = load_predictor("models:/forecaster_t2v64@candidate", threads=1)
    by_version = load_predictor(f"models:/forecaster_t2v64/{second['version']}", threads=1)
    assert isinstance(by_alias, OnnxPredictor)
    ref = load_predictor(first.path, threads=1).predict(past)
    np.testing.assert_array_equal(by_alias.predict(past), ref)
    np.testing.assert_array_equal(by_version.predict(past), ref)


def test_an_unknown_name_or_alias_lists_what_there_is(registered):
    with pytest.raises(ValueError, match=r"no registered model 'nope' .* registered: forecaster_t2v64"):
        load_predictor("models:/nope@candidate")
    with pytest.raises(ValueError, match=r"has no alias 'production'; its aliases: candidate"):
        load_predictor("models:/forecaster_t2v64@production")


def test_the_global_tracking_uri_and_its_variable_come_back_as_they_were(monkeypatch):
    from mlflow.tracking._tracking_service import utils as state  # the global value, which has no public getter

    monkeypatch.setattr(state, "_tracking_uri", "sqlite:///a.db")  # as Lightning's logger leaves it
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "sqlite:///b.db")
    with kept_tracking_uri("sqlite:///c.db") as mlflow:
        assert mlflow.get_tracking_uri() == "sqlite:///c.db"
    assert (state._tracking_uri, os.environ["MLFLOW_TRACKING_URI"]) == ("sqlite:///a.db", "sqlite:///b.db")
    monkeypatch.setattr(state, "_tracking_uri", None)
    monkeypatch.delenv("MLFLOW_TRACKING_URI")
    with kept_tracking_uri("sqlite:///c.db"):
        pass
    assert state._tracking_uri is None and "MLFLOW_TRACKING_URI" not in os.environ


def test_settings_are_parameters_and_runs_name_their_code(tmp_path, monkeypatch):
    import subprocess

    import mlflow  # as above

    import hriml
    from hriml.training.tracking import log_run

    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    monkeypatch.chdir(tmp_path)
    rid = log_run("settings", "r", {"seed": 3, "fps": 15.0, "t_in": 30, "model/mpjpe_mm_1000": 41.5})
    run = mlflow.MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'mlflow.db'}").get_run(rid)
    assert run.data.metrics == {"test/model/mpjpe_mm_1000": 41.5}
    assert {k: run.data.params[k] for k in ("test/seed", "test/fps", "test/t_in")} == \
        {"test/seed": "3", "test/fps": "15.0", "test/t_in": "30"}
    assert run.data.tags["hriml.version"] == hriml.__version__
    # tmp_path is no git checkout: the commit is unknown, not made up
    assert run.data.tags["hriml.git_commit"] == "unknown"
    head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=hriml.__file__.rsplit(
        "/src/", 1)[0])
    if head.returncode == 0:  # inside this repository the tag is its HEAD
        monkeypatch.chdir(hriml.__file__.rsplit("/src/", 1)[0])
        from hriml.training.tracking import source_tags

        assert source_tags()["mlflow.source.git.commit"] == head.stdout.strip()
