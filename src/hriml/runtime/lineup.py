"""The predictors a replay or a benchmark compares, by name: trained models from their files and the baselines.

Hand-written: naming and wiring of :func:`~hriml.runtime.predictor.load_predictor` and
:func:`~hriml.runtime.baselines.make_baseline`.
"""

from __future__ import annotations

from pathlib import Path

from hriml.runtime.baselines import make_baseline
from hriml.runtime.predictor import load_predictor

__all__ = ["build_predictors"]


def build_predictors(models, baselines, layout: str, fps: float, threads: int | None, cv_frames: int) -> dict:
    """``name -> Predictor``: the models by file stem (made unique), then the baselines by name."""
    out: dict = {}
    for m in models or []:
        p = load_predictor(str(m), threads=threads)
        name = Path(str(m)).stem
        base, i = name, 2
        while name in out:
            name, i = f"{base}_{i}", i + 1
        out[name] = p
    for b in baselines or []:
        kw = {"fit_frames": int(cv_frames)} if b == "constant_velocity" else {}
        out[b] = make_baseline(b, layout=layout, fps=fps, t_out=int(round(fps)), **kw)
    if not out:
        raise ValueError("nothing to replay: give models=[...] and/or baselines=[zero_velocity, constant_velocity]")
    return out
