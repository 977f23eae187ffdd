"""MLflow tracking: a local SQLite store by default, ``MLFLOW_TRACKING_URI`` for a shared server.

The file store (``./mlruns`` as a tracking URI) is refused by current MLflow, so the default is
``sqlite:///<root>/mlruns/mlflow.db`` with artefacts in ``<root>/mlruns/artifacts``. Parallel sweep jobs on
one SQLite file can collide while creating the experiment: :func:`ensure_experiment` is called once by the
sweep's Hydra callback before the jobs start and retries on a locked database.
"""

from __future__ import annotations

import contextlib
import logging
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


def log_plain_run(cfg, run_dir: Path, metrics: dict, *, what: str, param_prefixes: tuple[str, ...],
                  files: tuple[str, ...] = (), figures: tuple[str, ...] = (),
                  curves: dict[str, list[float]] | None = None) -> str | None:
    """One MLflow run for a task trained without Lightning (``task=action``, ``task=qtc_hmm``): the config keys
    starting with ``param_prefixes`` as params, ``curves`` (name -> value per step), the finite numeric
    ``metrics`` as ``test/<key>``, the run folder's ``files`` and ``figures`` (paths relative to ``run_dir``).
    Best effort: an unreachable store warns and returns ``None`` (the files on disk stand)."""
    import math

    from omegaconf import OmegaConf

    try:
        from mlflow.entities import Metric, Param
        from mlflow.tracking import MlflowClient

        from hriml.apps.train import _flatten

        with short_http_retries():
            uri, art = resolve_tracking_uri(cfg.logger.tracking_uri, Path.cwd())
            exp = ensure_experiment(uri, cfg.logger.experiment_name, art)
            client = MlflowClient(tracking_uri=uri)
            rid = client.create_run(exp, run_name=cfg.logger.run_name).info.run_id
            flat = {k: v for k, v in _flatten(OmegaConf.to_container(cfg, resolve=True)).items()
                    if k.startswith(param_prefixes)}
            now = int(time.time() * 1000)
            client.log_batch(rid, params=[Param(k, str(v)[:500]) for k, v in flat.items()])
            for name, values in (curves or {}).items():
                client.log_batch(rid, metrics=[Metric(name, float(v), now, i) for i, v in enumerate(values)
                                               if math.isfinite(v)][:1000])
            client.log_batch(rid, metrics=[Metric(f"test/{k}", float(v), now, 0) for k, v in metrics.items()
                                           if isinstance(v, (int, float)) and not isinstance(v, bool)
                                           and math.isfinite(v)])
            for name in ("config.yaml", "metrics.json", *files):
                if (Path(run_dir) / name).is_file():
                    client.log_artifact(rid, str(Path(run_dir) / name))
            for name in figures:
                if (Path(run_dir) / name).is_file():
                    client.log_artifact(rid, str(Path(run_dir) / name), "figures")
            client.set_terminated(rid)
        logging.getLogger("hriml.tracking").info("MLflow: %s (experiment %s, run %s)", uri,
                                                 cfg.logger.experiment_name, rid)
        return rid
    except Exception as e:  # unreachable server or a locked store: the run folder stands  # noqa: BLE001
        warn_not_logged(what, e)
        return None


def log_replay_run(run_name: str, params: dict, metrics: dict, out: Path) -> str | None:
    """One run of MLflow experiment ``hriml-replay`` (every ``hriml-replay`` scenario): ``params``, the finite
    numeric ``metrics``, the run folder ``out`` as artefacts. Best effort: an unreachable store or a locked one
    warns and returns ``None`` (the results on disk stand)."""
    import math
    import numbers

    try:
        from mlflow.entities import Metric, Param
        from mlflow.tracking import MlflowClient

        with short_http_retries():
            uri, art = resolve_tracking_uri(None, Path.cwd())
            client = MlflowClient(tracking_uri=uri)
            exp = ensure_experiment(uri, "hriml-replay", art)
            rid = client.create_run(exp, run_name=run_name).info.run_id
            now = int(time.time() * 1000)
            client.log_batch(rid, params=[Param(k, str(v)[:500]) for k, v in params.items()])
            finite = [(k, float(v)) for k, v in metrics.items()
                      if isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(float(v))]
            for i in range(0, len(finite), 1000):
                client.log_batch(rid, metrics=[Metric(k, v, now, 0) for k, v in finite[i:i + 1000]])
            client.log_artifacts(rid, str(out))
            client.set_terminated(rid)
        return rid
    except Exception as e:  # noqa: BLE001
        warn_not_logged("replay", e)
        return None
