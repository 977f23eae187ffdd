"""Training inputs as the robot sees them: clean sequences replayed through the simulated thermal + depth rig.

Forecasters trained on clean poses meet, on the robot, what :class:`hriml.sensing.ThermalDepthRig` delivers:
pixel noise, a noisier depth axis, joints read on the body's *surface* (each one biased toward the camera by
about its limb's radius), self-occlusion and missing joints. "Train on what the robot sees": the model's
past window is the rig's observation of a sequence, its target stays the sequence's clean future, so the
network learns to denoise and to undo the surface bias.

:func:`observe_sequence` (one sequence, in its own ``world`` frame):

1. *placement*: one rigid yaw + translation per sequence puts it in front of the rig (the rig's default
   geometry: world = robot base, z up, cameras 1.2 m high looking along +y). The sequence's mean heading
   (the horizontal normal of the right -> left shoulder line, ``forward = (d_y, -d_x)``, averaged as unit
   vectors) is turned to face the rig (world -y), and its mean reference joint (the pelvis where the
   layout has one, else the neck) goes to ``x = 0, y = d``, ``d`` uniform in ``distance_m``; z unchanged;
2. ``rig.observe`` on the placed frames at the sequence's own times (its rate), i.e. capture at 13-15 FPS,
   drops, misses, depth holes, surface readings;
3. back onto the sequence's frame grid: per joint, linear interpolation between its valid observations by
   *capture* time (the detector's lag does not matter offline), the first / last valid value held at the
   edges; then the placement is undone, so the result lies in the sequence's frame, frame by frame aligned
   with ``seq.poses``.

A joint missing (NaN) in the clean sequence is filled in time (linear, edges held) only for the rig to look
at it and is NaN again in the result, so such frames stay excluded from windows. A joint the rig never sees
in a sequence (e.g. INHARD17's knees and ankles, below the cameras' view) is a ``ValueError`` naming the
sequence and the joint: nothing to interpolate from. Use the layout the rig delivers, ``UPPER8``.

:func:`observe_splits` does this for whole splits (copies; the inputs are not mutated) and stores the result
in ``meta["observed"]``, which :class:`hriml.data.windows.WindowDataset` then uses as the past window.
Sequence ``k`` of split ``i`` (the splits' order in the dict) draws from ``SeedSequence([seed, i, k])``, so
the observed data set is a pure function of the seed.

Hand-written, because no library simulates this rig: the rig is :mod:`hriml.sensing`'s own model of the
seed's thermal + depth sensing; this module only places a sequence in front of it and resamples the result.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from hriml.data.sequence import MotionSequence
from hriml.data.worker import person_in_front
from hriml.sensing import DepthNoise, DetectorModel, ThermalDepthRig
from hriml.skeleton import get_layout

__all__ = ["DEFAULT_RIG", "DEFAULT_SPLITS", "DEFAULT_DISTANCE_M", "observe_sequence", "observe_splits",
           "observed_options"]

#: the rig of ``conf/scenario/hand_following.yaml`` (``rig:``), the one ``hriml-replay`` observes people with
DEFAULT_RIG: dict = {
    "mapping": "pseudo_inverse",
    "detector": {"fps_range": [13.0, 15.0], "lag_s": [0.09, 0.13], "pixel_noise_px": 1.5, "joint_miss_prob": 0.03,
                 "frame_drop_prob": 0.01},
    "depth_noise": {"sigma0_m": 0.004, "k_per_m": 0.004, "hole_prob": 0.02, "min_range_m": 0.4,
                    "max_range_m": 2.0},
}
DEFAULT_SPLITS: tuple[str, ...] = ("train", "val", "test")
DEFAULT_DISTANCE_M: tuple[float, float] = (1.2, 1.6)
_OPTION_KEYS = ("splits", "distance_m", "seed", "rig")
_RIG_KEYS = ("mapping", "detector", "depth_noise")
_FACING = -np.pi / 2  # heading that faces the rig at the origin looking along +y: world -y


def _name(seq: MotionSequence) -> str:
    what = seq.source or "unnamed"
    return f"sequence {what!r} (subject {seq.subject!r})" if seq.subject else f"sequence {what!r}"


def _check_distance(distance_m, what: str = "distance_m") -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in distance_m)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected [low, high] in metres, got {distance_m!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi):
        raise ValueError(f"{what}: expected 0 < low <= high (metres), got {distance_m!r}")
    return lo, hi


def _fill_in_time(P: np.ndarray, times: np.ndarray, what: str, joints: Sequence[str]) -> np.ndarray:
    """``P (T, J, 3)`` with NaN joints linearly interpolated in time (edges held); all-NaN joint -> ValueError."""
    ok = np.isfinite(P).all(axis=-1)
    if ok.all():
        return P
    out = P.copy()
    for j in range(P.shape[1]):
        if ok[:, j].all():
            continue
        if not ok[:, j].any():
            raise ValueError(f"observe_sequence: {what}: joint {joints[j]!r} is missing in every frame; "
                             "the rig cannot be shown a joint that never exists")
        for c in range(3):
            out[:, j, c] = np.interp(times, times[ok[:, j]], P[ok[:, j], j, c])
    return out


def _placement(P: np.ndarray, layout, d: float, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Rotation ``R`` (3, 3, about z) and translation ``b`` (3,) with ``placed = P @ R.T + b``."""
    lay = get_layout(layout)
    for j in ("r_shoulder", "l_shoulder", "neck"):
        if j not in lay.joints:
            raise ValueError(f"observe_sequence: {what}: layout {lay.name} has no {j!r}; the placement needs "
                             "both shoulders and the neck")
    sh = P[:, lay.index("l_shoulder"), :2] - P[:, lay.index("r_shoulder"), :2]
    fwd = np.stack([sh[:, 1], -sh[:, 0]], axis=-1)  # (right -> left) x z_up: the facing direction
    n = np.linalg.norm(fwd, axis=-1, keepdims=True)
    mean = (fwd / np.maximum(n, 1e-12)).mean(axis=0)  # finite: the joints are filled in time
    if not (np.isfinite(mean).all() and np.linalg.norm(mean) > 1e-6):
        raise ValueError(f"observe_sequence: {what}: no mean heading (the shoulders turn all the way round)")
    phi = _FACING - np.arctan2(mean[1], mean[0])
    c, s = np.cos(phi), np.sin(phi)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    ref = lay.index("pelvis") if "pelvis" in lay.joints else lay.index("neck")
    centre = P[:, ref].mean(axis=0)
    centre[2] = 0.0  # z unchanged
    b = np.array([0.0, d, 0.0]) - R @ centre
    return R, b


def observe_sequence(seq: MotionSequence, rig, seed, distance_m=DEFAULT_DISTANCE_M, *,
                     name: str | None = None) -> np.ndarray:
    """What ``rig`` (a :class:`hriml.sensing.ThermalDepthRig` in ``seq``'s layout) sees of ``seq``, back on
    ``seq``'s frame grid and in ``seq``'s ``world`` frame: ``(T, J, 3)`` float32 aligned with ``seq.poses``
    (see the module docstring). ``seed``: int or ``SeedSequence`` (distance draw and sensor noise).
    ``name``: how errors name the sequence (default: its source and subject)."""
    what = name or _name(seq)
    lay = get_layout(seq.layout)
    if get_layout(rig.layout).name != lay.name:
        raise ValueError(f"observe_sequence: {what} is in layout {lay.name} but the rig delivers {rig.layout}")
    if len(seq) < 2:
        raise ValueError(f"observe_sequence: {what} has {len(seq)} frame(s); the rig needs at least 2")
    lo, hi = _check_distance(distance_m, "observe_sequence: distance_m")
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    place_ss, sensor_ss = ss.spawn(2)
    d = float(np.random.default_rng(place_ss).uniform(lo, hi))
    t = seq.times
    P = seq.poses.astype(np.float64)
    clean_ok = np.isfinite(P).all(axis=-1)
    filled = _fill_in_time(P, t, what, lay.joints)
    R, b = _placement(filled, lay, d, what)
    placed = filled @ R.T + b
    obs = rig.observe(t, placed, seed=sensor_ss)
    out = np.empty_like(P)
    valid = obs.valid
    for j, joint in enumerate(lay.joints):
        v = valid[:, j]
        if not v.any():
            raise ValueError(
                f"observe_sequence: {what}: joint {joint!r} is never observed by the rig in "
                f"{len(obs)} frames (out of the cameras' view at {d:.2f} m?); observe the joints the rig "
                "delivers (layout UPPER8)"
            )
        tc = obs.capture_t[v]
        for c in range(3):
            out[:, j, c] = np.interp(t, tc, obs.joints[v, j, c].astype(np.float64))
    out = (out - b) @ R  # undo placed = P R^T + b
    out[~clean_ok] = np.nan
    return out.astype(np.float32)


def observed_options(opts) -> dict:
    """Validated ``data.observed`` options with defaults: ``{splits, distance_m, seed, rig}``; ``None`` /
    ``False`` -> ``None`` (off), ``True`` or ``{}`` -> all defaults. Unknown keys -> ``ValueError``."""
    if opts is None or opts is False:
        return None
    if opts is True:
        opts = {}
    if not isinstance(opts, Mapping):
        raise ValueError(f"data.observed: expected null (off) or a mapping with keys {list(_OPTION_KEYS)}, "
                         f"got {opts!r}")
    unknown = [k for k in opts if k not in _OPTION_KEYS]
    if unknown:
        raise ValueError(f"data.observed: unknown key(s) {unknown}; expected some of {list(_OPTION_KEYS)}")
    splits = opts.get("splits")
    splits = list(DEFAULT_SPLITS) if splits is None else [splits] if isinstance(splits, str) else list(splits)
    bad = [s for s in splits if s not in DEFAULT_SPLITS]
    if bad:
        raise ValueError(f"data.observed.splits: unknown split(s) {bad}; expected some of {list(DEFAULT_SPLITS)}")
    rig = opts.get("rig")
    seed = opts.get("seed")
    seed = 0 if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"data.observed.seed: expected an integer >= 0, got {seed!r}")
    distance = opts.get("distance_m")
    return {
        "splits": splits,
        "distance_m": list(_check_distance(DEFAULT_DISTANCE_M if distance is None else distance,
                                           "data.observed.distance_m")),
        "seed": int(seed),
        "rig": _rig_config(DEFAULT_RIG if rig is None else rig, "data.observed.rig"),
    }


def _rig_config(rig_cfg, what: str = "rig_cfg") -> dict:
    """Check the keys of a scenario-style ``rig:`` block; return it with plain dicts. A key left out takes the
    default of ``ThermalDepthRig`` / ``DetectorModel`` / ``DepthNoise`` (the same values as :data:`DEFAULT_RIG`)."""
    if not isinstance(rig_cfg, Mapping):
        raise ValueError(f"{what}: expected a mapping with keys {list(_RIG_KEYS)}, got {rig_cfg!r}")
    unknown = [k for k in rig_cfg if k not in _RIG_KEYS]
    if unknown:
        raise ValueError(f"{what}: unknown key(s) {unknown}; expected some of {list(_RIG_KEYS)}")
    out = {"mapping": rig_cfg.get("mapping", "pseudo_inverse")}
    for key, cls in (("detector", DetectorModel), ("depth_noise", DepthNoise)):
        sub = rig_cfg.get(key) or {}
        if not isinstance(sub, Mapping):
            raise ValueError(f"{what}.{key}: expected a mapping, got {sub!r}")
        fields = [f.name for f in dataclasses.fields(cls)]
        bad = [k for k in sub if k not in fields]
        if bad:
            raise ValueError(f"{what}.{key}: unknown key(s) {bad}; expected some of {fields}")
        out[key] = dict(sub)
    return out


def _build_rig(layout: str, rig_cfg: dict, seed: int):
    det = rig_cfg["detector"]
    det = {k: tuple(v) if isinstance(v, (list, tuple)) else v for k, v in det.items()}
    try:
        rig = ThermalDepthRig(layout=layout, detector=DetectorModel(**det),
                              depth_noise=DepthNoise(**rig_cfg["depth_noise"]), mapping=rig_cfg["mapping"], seed=seed,
                              calibration_motion=person_in_front)
    except (TypeError, ValueError) as e:
        raise ValueError(f"rig: {e}") from None
    rig.calibrate()  # once per rig: the seed's calibration, from the rig's own seed
    return rig


def observe_splits(splits: dict[str, list[MotionSequence]], rig_cfg: dict | None = None,
                   splits_to_observe=DEFAULT_SPLITS, seed: int = 0,
                   distance_m=DEFAULT_DISTANCE_M) -> dict[str, list[MotionSequence]]:
    """A copy of ``splits`` whose ``splits_to_observe`` sequences carry ``meta["observed"]`` (from
    :func:`observe_sequence`); the other splits' lists are copied, their sequences shared. ``rig_cfg``: the
    keys of a scenario's ``rig:`` block (``mapping``, ``detector``, ``depth_noise``; default
    :data:`DEFAULT_RIG`); one rig per layout, seeded with ``seed`` and calibrated once."""
    cfg = _rig_config(DEFAULT_RIG if rig_cfg is None else rig_cfg, "observe_splits: rig_cfg")
    chosen = [splits_to_observe] if isinstance(splits_to_observe, str) else list(splits_to_observe)
    unknown = [s for s in chosen if s not in splits]
    if unknown:
        raise ValueError(f"observe_splits: unknown split(s) {unknown}; expected some of {list(splits)}")
    distance_m = _check_distance(distance_m, "observe_splits: distance_m")
    rigs: dict[str, object] = {}
    out: dict[str, list[MotionSequence]] = {}
    for i, (name, seqs) in enumerate(splits.items()):
        if name not in chosen:
            out[name] = list(seqs)
            continue
        new = []
        for k, s in enumerate(seqs):
            if s.layout not in rigs:
                rigs[s.layout] = _build_rig(s.layout, cfg, int(seed))
            label = f"{name} sequence {k} ({s.source or 'unnamed'}, subject {s.subject or '?'})"
            obs = observe_sequence(s, rigs[s.layout], np.random.SeedSequence([int(seed), i, k]), distance_m, name=label)
            new.append(dataclasses.replace(s, meta={**s.meta, "observed": obs}))
        out[name] = new
    return out
