"""MLflow's process-wide tracking URI, set for a block and then restored exactly as it was.

``mlflow.set_tracking_uri`` (called by hriml's model logging, and by Lightning's ``MLFlowLogger`` on every run)
changes a module-level variable *and* the ``MLFLOW_TRACKING_URI`` environment variable, and nothing undoes it: a
notebook that trains twice, or a test session that runs many, would log the second run into the first one's
store. :func:`kept_tracking_uri` brings both back. Hand-written glue: MLflow has no public way to read the
module-level value (``get_tracking_uri`` falls back to the environment), so its private name is read here, in one
place.
"""

from __future__ import annotations

import contextlib
import os

__all__ = ["kept_tracking_uri"]

_ENV = "MLFLOW_TRACKING_URI"


@contextlib.contextmanager
def kept_tracking_uri(uri: str | None = None):
    """Within the block MLflow's global tracking URI is ``uri`` (unchanged with ``None``); afterwards the global
    value and ``$MLFLOW_TRACKING_URI`` are both what they were before. Yields the ``mlflow`` module."""
    import mlflow  # heavy optional dependency: only where a run is logged or a model fetched
    from mlflow.tracking._tracking_service import utils as state  # the global value, which has no public getter

    before, before_env = state._tracking_uri, os.environ.get(_ENV)
    if uri is not None:
        mlflow.set_tracking_uri(uri)
    try:
        yield mlflow
    finally:
        mlflow.set_tracking_uri(before)  # None unsets it (and the variable, restored below)
        if before_env is None:
            os.environ.pop(_ENV, None)
        else:
            os.environ[_ENV] = before_env
