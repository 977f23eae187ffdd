"""MLflow tracking: a local SQLite store by default, ``MLFLOW_TRACKING_URI`` for a shared server.

The file store (``./mlruns`` as a tracking URI) is refused by current MLflow, so the default is
``sqlite:///<root>/mlruns/mlflow.db`` with artefacts in ``<root>/mlruns/artifacts``. Parallel sweep jobs on
one SQLite file can collide while creating the experiment: :func:`ensure_experiment` is called once by the
sweep's Hydra callback before the jobs start and retries on a locked database.
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

__all__ = ["resolve_tracking_uri", "ensure_experiment", "short_http_retries", "MlflowSweepSetup"]


def resolve_tracking_uri(configured: str | None, root: str | Path) -> tuple[str, str | None]:
    """``(tracking_uri, artifact_location)``: env var, then the config, then the local SQLite default."""
    uri = os.environ.get("MLFLOW_TRACKING_URI") or configured
    if uri:
        return str(uri), None
    store = Path(root).resolve() / "mlruns"
    store.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{store / 'mlflow.db'}", (store / "artifacts").as_uri()


@contextlib.contextmanager
def short_http_retries():
    """Unless the user set them, keep MLflow's HTTP retries short: a dead server warns instead of hanging."""
    saved = {k: os.environ.get(k) for k in ("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "MLFLOW_HTTP_REQUEST_TIMEOUT")}
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "1")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_TIMEOUT", "10")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def ensure_experiment(uri: str, name: str, artifact_location: str | None = None, tries: int = 10) -> str:
    """Id of the MLflow experiment ``name`` at ``uri``, created if missing (retrying a locked SQLite file)."""
    from mlflow.tracking import MlflowClient

    last = None
    for attempt in range(tries):
        try:
            client = MlflowClient(tracking_uri=uri)
            exp = client.get_experiment_by_name(name)
            if exp is not None:
                return exp.experiment_id
            return client.create_experiment(name, artifact_location=artifact_location)
        except Exception as e:  # sqlite "database is locked" or a concurrent create  # noqa: BLE001
            last = e
            time.sleep(0.5 + 0.5 * attempt)
    raise RuntimeError(f"MLflow tracking store {uri}: could not get or create experiment {name!r}: {last}")


try:
    from hydra.experimental.callback import Callback
except ImportError:  # pragma: no cover
    Callback = object


class MlflowSweepSetup(Callback):
    """Hydra callback: create the MLflow experiment once, before a multirun's jobs start."""

    def __init__(self, experiment_name: str = "hriml", tracking_uri: str | None = None, root: str = "."):
        self.experiment_name, self.tracking_uri, self.root = experiment_name, tracking_uri, root

    def on_multirun_start(self, config, **kwargs) -> None:
        uri, art = resolve_tracking_uri(self.tracking_uri, self.root)
        ensure_experiment(uri, self.experiment_name, art)


def warn_not_logged(what: str, e: BaseException) -> None:
    """One ``RuntimeWarning`` "<what> written, but not logged to MLflow: <error>" (the files on disk stand),
    pointing at the caller of the function that tried to log."""
    import warnings

    msg = str(e).strip().splitlines()[0][:200] if str(e).strip() else type(e).__name__
    warnings.warn(f"{what} written, but not logged to MLflow: {type(e).__name__}: {msg}", RuntimeWarning,
                  stacklevel=3)
