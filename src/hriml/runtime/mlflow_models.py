"""Exported forecasters as MLflow models: logged with a signature and an input example, registered under a name
with an alias (``candidate``), and opened again from a ``models:/<name>@<alias>`` (or ``models:/<name>/<version>``,
``runs:/<run>/<path>``) URI by :func:`hriml.runtime.predictor.load_predictor`.

- :func:`log_onnx_model`: ``mlflow.onnx.log_model`` of an ``hriml-export`` file into an existing run (the
  checkpoint's training run), the signature inferred from an example window and ONNX Runtime's forecast of it;
  with ``registered_name`` a new model version, and ``alias`` pointed at it;
- :func:`download_model`: the local ``.onnx`` file of a model URI (MLflow downloads the version's artifacts);
  a registered name or alias that does not exist is one ``ValueError`` listing the names there are.

Hand-written glue over MLflow's client; MLflow is imported inside the functions (the robot's runtime opens a
local ``.onnx`` without it).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from hriml.mlflow_uri import kept_tracking_uri
from hriml.onnx_sessions import open_session

__all__ = ["MODEL_URI_PREFIXES", "download_model", "is_model_uri", "log_onnx_model"]

MODEL_URI_PREFIXES = ("models:/", "runs:/")


def is_model_uri(path) -> bool:
    """Whether ``path`` names an MLflow model (``models:/...``, ``runs:/...``) rather than a file."""
    return isinstance(path, str) and path.startswith(MODEL_URI_PREFIXES)


def _tracking_uri(tracking_uri: str | None) -> str:
    """The given URI, else ``$MLFLOW_TRACKING_URI``, else the local store ``sqlite:///<cwd>/mlruns/mlflow.db``."""
    if tracking_uri:
        return tracking_uri
    if os.environ.get("MLFLOW_TRACKING_URI"):
        return os.environ["MLFLOW_TRACKING_URI"]
    return f"sqlite:///{(Path.cwd() / 'mlruns' / 'mlflow.db').resolve()}"


def log_onnx_model(run_id: str, path: Path, example: np.ndarray, tracking_uri: str | None = None,
                   registered_name: str | None = None, alias: str | None = "candidate") -> dict:
    """Log the forecaster file ``path`` as the MLflow model ``forecaster`` of run ``run_id``; returns
    ``{"model_uri", "run_id", "registered_name", "version", "alias"}`` (the last three ``None`` without a name)."""
    import onnx  # heavy optional dependency: the model is logged as a loaded ModelProto
    from mlflow.models import infer_signature  # heavy optional dependency: only when an export is logged

    session = open_session(path, threads=1)
    prediction = session.run(None, {"past": example.astype(np.float32)})[0]
    signature = infer_signature(example.astype(np.float32), prediction)
    with kept_tracking_uri(_tracking_uri(tracking_uri)) as mlflow, mlflow.start_run(run_id=run_id):
        info = mlflow.onnx.log_model(onnx.load(str(path)), name="forecaster", signature=signature,
                                     input_example=example.astype(np.float32), registered_model_name=registered_name,
                                     save_as_external_data=False, onnx_execution_providers=["CPUExecutionProvider"])
        out = {"model_uri": info.model_uri, "run_id": run_id, "registered_name": registered_name, "version": None,
               "alias": None}
        if registered_name:
            version = str(info.registered_model_version)
            if alias:
                mlflow.MlflowClient().set_registered_model_alias(registered_name, alias, version)
            out.update(version=version, alias=alias)
    return out


def _check_registered(uri: str, client) -> None:
    """A ``models:/<name>@<alias>`` or ``models:/<name>/<version>`` whose name or alias is unknown: one error."""
    ref = uri[len("models:/"):]
    name, alias = (ref.split("@", 1) + [None])[:2] if "@" in ref else (ref.split("/", 1)[0], None)
    names = sorted(m.name for m in client.search_registered_models())
    if name not in names:
        raise ValueError(f"{uri}: no registered model {name!r} in {client.tracking_uri}; registered: "
                         f"{', '.join(names) or 'none'} (hriml-export ckpt=... register=<name> registers one)")
    if alias is not None:
        aliases = sorted(client.get_registered_model(name).aliases)
        if alias not in aliases:
            raise ValueError(f"{uri}: model {name!r} has no alias {alias!r}; its aliases: "
                             f"{', '.join(aliases) or 'none'}")


def download_model(uri: str, dst: Path | None = None, tracking_uri: str | None = None) -> Path:
    """The ``.onnx`` file of the MLflow model ``uri``, downloaded to ``dst`` (default: a fresh temporary folder)."""
    with kept_tracking_uri(_tracking_uri(tracking_uri)) as mlflow:
        if uri.startswith("models:/"):
            _check_registered(uri, mlflow.MlflowClient())
        folder = Path(dst) if dst is not None else Path(tempfile.mkdtemp(prefix="hriml_model_"))
        local = Path(mlflow.artifacts.download_artifacts(artifact_uri=uri, dst_path=str(folder)))
    files = sorted(local.rglob("*.onnx")) if local.is_dir() else [local]
    if len(files) != 1 or files[0].suffix != ".onnx":
        raise ValueError(f"{uri}: expected one .onnx file in the model, found {[f.name for f in files]}")
    return files[0]
