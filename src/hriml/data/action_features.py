"""The action classifier's labels and input features, light enough for the robot's runtime (NumPy only): the
perception chain classifies with these without the synthetic action generator of :mod:`hriml.data.actions`.

- :data:`ACTIONS`: the four actions of seed 002 (§3.3), in the classifier's output order;
- :func:`check_pixels`: 2D joint pixels as float32 ``(N, 15, 2)`` in the PANOPTIC15 order, or one clear error;
- :func:`normalise_2d`: pixels relative to the neck, divided by the 2D torso length (seed 002's normalisation);
- :func:`features_2d`: the classifier's input rows, normalised coordinates (NaN -> 0) then visibility flags.
"""

from __future__ import annotations

import numpy as np

from hriml.skeleton import PANOPTIC15

__all__ = ["ACTIONS", "UNKNOWN", "check_pixels", "features_2d", "labels_of", "normalise_2d"]

ACTIONS: tuple[str, ...] = ("T-Pose", "Sit", "Stand", "Operate")
UNKNOWN = -1  #: label ``predict`` gives a person it cannot classify (no neck or pelvis)

_NECK = PANOPTIC15.index("neck")
_PELVIS = PANOPTIC15.index("pelvis")


def check_pixels(X, what: str = "X_pixels", n_joints: int = PANOPTIC15.n_joints) -> np.ndarray:
    """``X`` as float32 ``(N, J, 2)`` (a single ``(J, 2)`` pose becomes ``N = 1``); ``ValueError`` otherwise."""
    arr = np.asarray(X, dtype=np.float32)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] != (n_joints, 2):
        raise ValueError(
            f"{what}: expected 2D joint pixels shaped (N, {n_joints}, 2) or ({n_joints}, 2) in the PANOPTIC15 "
            f"order, got {tuple(np.shape(X))}"
        )
    return arr


def normalise_2d(X) -> np.ndarray:
    """Pixels ``(N, 15, 2)`` -> ``(X - neck) / |neck - pelvis|`` (float32, same shape).

    Missing joints (NaN) stay NaN; a sample without a finite neck or pelvis, or with a 2D torso shorter than
    1 px, is all NaN (it cannot be normalised).
    """
    X = check_pixels(X, "normalise_2d: X")
    neck, pel = X[:, _NECK], X[:, _PELVIS]
    scale = np.linalg.norm(neck - pel, axis=-1)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(scale) & (scale >= 1.0)
    out = np.full_like(X, np.nan)
    out[ok] = (X[ok] - neck[ok, None]) / scale[ok, None, None]
    return out


def features_2d(X_pixels) -> tuple[np.ndarray, np.ndarray]:
    """``(features (N, 3 J) float32, ok (N,) bool)``: normalised coordinates (NaN -> 0) then visibility flags.

    ``ok`` is False where the sample could not be normalised (its features are all zero).
    """
    Xn = normalise_2d(X_pixels)
    ok = np.isfinite(Xn[:, 0]).all(axis=-1)  # the neck is (0, 0) exactly where normalisation worked
    vis = np.isfinite(Xn).all(axis=-1)
    coords = np.where(vis[..., None], Xn, 0.0).reshape(len(Xn), 2 * Xn.shape[1])  # explicit: N may be 0
    return np.concatenate([coords, vis.astype(np.float32)], axis=1).astype(np.float32), ok


def labels_of(p: np.ndarray) -> np.ndarray:
    """Class probabilities ``(N, n_classes)`` (NaN rows: unknown) -> labels ``(N,)`` int64, ``UNKNOWN`` where NaN."""
    ok = np.isfinite(p).all(axis=1)
    out = np.full(len(p), UNKNOWN, dtype=np.int64)
    out[ok] = p[ok].argmax(axis=1)
    return out
