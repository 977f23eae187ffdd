"""MLflow tracking: a local SQLite store by default, ``MLFLOW_TRACKING_URI`` for a shared server.

Every run of ``hriml-train`` and ``hriml-replay`` is written by :func:`write_run` (metrics, parameters, curves,
files, figures, checkpoints): into the run Lightning's logger opened (the Lightning tasks,
:mod:`hriml.training.runner`) or into a new one (:func:`log_run`: the other tasks and the replays).

The file store (``./mlruns`` as a tracking URI) is refused by current MLflow, so the default is
``sqlite:///<root>/mlruns/mlflow.db`` with artefacts in ``<root>/mlruns/artifacts``. Parallel sweep jobs on
one SQLite file can collide while creating the experiment: :func:`ensure_experiment` is called once by the
sweep's Hydra callback before the jobs start and retries on a locked database.
"""

from __future__ import annotations

import contextlib
import math
import numbers
import os
import subprocess
import time
import warnings
from pathlib import Path

from hydra.experimental.callback import Callback

import hriml

__all__ = ["resolve_tracking_uri", "ensure_experiment", "short_http_retries", "MlflowSweepSetup", "flatten",
           "write_run", "log_run", "log_replay_run", "warn_not_logged", "source_tags", "SETTINGS"]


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
    from mlflow.tracking import MlflowClient  # mlflow is slow to import: only a logged run needs it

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


class MlflowSweepSetup(Callback):
    """Hydra callback: create the MLflow experiment once, before a multirun's jobs start."""

    def __init__(self, experiment_name: str = "hriml", tracking_uri: str | None = None, root: str = "."):
        self.experiment_name, self.tracking_uri, self.root = experiment_name, tracking_uri, root

    def on_multirun_start(self, config, **kwargs) -> None:
        uri, art = resolve_tracking_uri(self.tracking_uri, self.root)
        ensure_experiment(uri, self.experiment_name, art)


def warn_not_logged(what: str, e: BaseException, stacklevel: int = 3) -> None:
    """One ``RuntimeWarning`` "<what> written, but not logged to MLflow: <error>" (the files on disk stand),
    pointing at the caller of the function that tried to log (``stacklevel``: 3, that function's caller)."""
    msg = str(e).strip().splitlines()[0][:200] if str(e).strip() else type(e).__name__
    warnings.warn(f"{what} written, but not logged to MLflow: {type(e).__name__}: {msg}", RuntimeWarning,
                  stacklevel=stacklevel)


def flatten(d: dict, prefix: str = "") -> dict:
    """A nested dict as one level with dotted keys (``{"a": {"b": 1}}`` -> ``{"a.b": 1}``)."""
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


#: numbers in a run's metrics that are settings, not results: logged as parameters (``test/seed``), never metrics
SETTINGS = frozenset({"seed", "fps", "t_in", "t_out", "n_params", "hidden_size", "steps", "threads", "radius",
                      "beam_width", "n_windows", "n_files", "epochs", "batch_size", "repetitions", "lead_s"})


def _finite(metrics: dict) -> list[tuple[str, float]]:
    return [(k, float(v)) for k, v in metrics.items() if k not in SETTINGS
            and isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(float(v))]


def unlogged(held: dict[str, str], params: dict) -> dict:
    """``params`` less those a run already holds (``held``); one whose value changed since (a resumed run's
    ``ckpt_path``, ``trainer.max_steps``, ``test/steps``) becomes ``resume/<key>``: MLflow keeps a parameter's
    first value and refuses another."""
    out = {}
    for k, v in params.items():
        if k not in held:
            out[k] = v
        elif held[k] != str(v)[:500]:
            out[f"resume/{k}"] = v
    return out


def source_tags() -> dict[str, str]:
    """Tags that say which code made a run: the hriml version, and the git commit of the working folder (with
    ``-dirty`` when it has uncommitted changes; ``unknown`` outside a git checkout)."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, timeout=10).stdout.strip()
        commit = head.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    return {"hriml.version": hriml.__version__, "hriml.git_commit": commit,
            "mlflow.source.git.commit": commit.removesuffix("-dirty")}


def write_run(client, rid: str, metrics: dict, *, metric_prefix: str = "test/", params: dict | None = None,
              curves: dict[str, list[float]] | None = None, files=(), figures=(), checkpoints=(),
              folder: Path | None = None, tags: dict[str, str] | None = None) -> None:
    """A finished run into MLflow run ``rid`` of ``client`` (an ``MlflowClient``): ``params`` (values cut at 500
    characters), ``curves`` (name -> value per step, the first 1000 finite ones), the finite numeric ``metrics``
    as ``<metric_prefix><key>`` (step 0), the ``files`` that exist at the run's root, ``figures`` under
    ``figures/``, ``checkpoints`` under ``checkpoints/`` and the whole ``folder``'s contents. Numbers of
    ``metrics`` that are settings (:data:`SETTINGS`: seed, fps, window sizes ...) go to the parameters as
    ``<metric_prefix><key>``; the run is tagged with :func:`source_tags`."""
    from mlflow.entities import Metric, Param, RunTag  # mlflow is slow to import: only a logged run needs it

    now = int(time.time() * 1000)
    settings = {f"{metric_prefix}{k}": v for k, v in metrics.items() if k in SETTINGS}
    held = client.get_run(rid).data.params
    items = [Param(k, str(v)[:500]) for k, v in unlogged(held, {**(params or {}), **settings}).items()]
    client.log_batch(rid, tags=[RunTag(k, str(v)) for k, v in {**source_tags(), **(tags or {})}.items()])
    for i in range(0, len(items), 100):  # MLflow takes 100 parameters a batch
        client.log_batch(rid, params=items[i:i + 100])
    for name, values in (curves or {}).items():
        client.log_batch(rid, metrics=[Metric(name, float(v), now, i) for i, v in enumerate(values)
                                       if math.isfinite(v)][:1000])
    finite = _finite(metrics)
    for i in range(0, len(finite), 1000):  # and 1000 metrics
        client.log_batch(rid, metrics=[Metric(f"{metric_prefix}{k}", v, now, 0) for k, v in finite[i:i + 1000]])
    for p in files:
        if Path(p).is_file():
            client.log_artifact(rid, str(p))
    for sub, paths in (("figures", figures), ("checkpoints", checkpoints)):
        for p in paths:
            if Path(p).is_file():
                client.log_artifact(rid, str(p), sub)
    if folder is not None:
        client.log_artifacts(rid, str(folder))


def log_run(experiment: str, run_name: str | None, metrics: dict, *, tracking_uri: str | None = None,
            what: str = "run", **content) -> str | None:
    """A new, finished run of MLflow experiment ``experiment`` (``tracking_uri``: :func:`resolve_tracking_uri`)
    holding :func:`write_run`'s ``metrics`` and ``content``; returns its id. Best effort: an unreachable or
    locked store warns ("<what> written, but not logged to MLflow") and returns ``None`` (the files on disk
    stand)."""
    try:
        from mlflow.tracking import MlflowClient  # mlflow is slow to import: only a logged run needs it

        with short_http_retries():
            uri, art = resolve_tracking_uri(tracking_uri, Path.cwd())
            client = MlflowClient(tracking_uri=uri)
            exp = ensure_experiment(uri, experiment, art)
            rid = client.create_run(exp, run_name=run_name).info.run_id
            write_run(client, rid, metrics, **content)
            client.set_terminated(rid)
        return rid
    except Exception as e:  # unreachable server or a locked store: the run folder stands  # noqa: BLE001
        warn_not_logged(what, e, stacklevel=4)
        return None


def log_replay_run(run_name: str, params: dict, metrics: dict, out: Path) -> str | None:
    """One run of MLflow experiment ``hriml-replay`` (every ``hriml-replay`` scenario): ``params``, the finite
    numeric ``metrics``, the run folder ``out`` as artefacts. Best effort: an unreachable store or a locked one
    warns and returns ``None`` (the results on disk stand)."""
    return log_run("hriml-replay", run_name, metrics, what="replay", metric_prefix="", params=params, folder=out)
