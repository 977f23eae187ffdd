"""Configuration of the Bayesian multi-sensor people tracker (seed 003, §II-B and §II-E).

The YAML structure is the seed's (and STRANDS ``bayes_people_tracker/config/detectors.yaml``)::

    bayes_people_tracker:
      filter_type: 'UKF'            # UKF | EKF
      cv_noise_params: {x: 1.4, y: 1.4}
      detectors:
        my_detector:
          topic: '/my_topic'
          cartesian_noise_params: {x: 0.5, y: 0.5}
          matching_algorithm: 'NNJPDA'   # NN | NNJPDA

plus optional keys (all with defaults, sources given in :class:`TrackerConfig`): ``std_limit``,
``gate_probability``, ``creation`` (``seq_size``, ``seq_time``, ``max_link_distance``,
``max_pending_chains``), per-detector ``seq_size`` / ``seq_time`` (as STRANDS' ``addDetectorModel``),
``jpda`` (``detection_probability``, ``clutter_density``, ``min_probability``, ``max_cluster_tracks``,
``max_cluster_detections``),
``ukf`` (``alpha``, ``beta``, ``kappa``) and ``initial_std`` (``position``, ``velocity``).
``association_algorithm`` is accepted as a synonym of ``matching_algorithm`` (the seed's prose uses that
name) and ``observation_model`` may be given but must be ``CARTESIAN`` (the only model implemented).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

__all__ = ["DetectorConfig", "TrackerConfig", "load_tracker_config", "FILTER_TYPES", "MATCHING_ALGORITHMS"]

FILTER_TYPES = ("UKF", "EKF")
MATCHING_ALGORITHMS = ("NN", "NNJPDA")


def _positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'} and finite, got {value!r}")
    return v


def _integer(name: str, value: Any, lo: int) -> int:
    """``value`` as an int >= ``lo``; a bool, a non-integral number, a string or None is one ValueError."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or int(value) != value or value < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _pair(name: str, value: Any) -> tuple[float, float]:
    if isinstance(value, Mapping):
        _check_keys(name, value, {"x", "y"}, required={"x", "y"})
        value = (value["x"], value["y"])
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (x, y) or a mapping {{x:, y:}}, got {value!r}") from None
    return _positive(f"{name}.x", a), _positive(f"{name}.y", b)


def _check_keys(where: str, d: Mapping, allowed: set[str], required: set[str] = frozenset()) -> None:
    unknown = sorted(set(map(str, d)) - allowed)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    missing = sorted(required - set(d))
    if missing:
        raise ValueError(f"{where}: missing required key(s) {missing}")


@dataclass(frozen=True)
class DetectorConfig:
    """One detector (Cartesian observation model in the tracker's fixed frame).

    ``noise_xy``: standard deviations (m) of the Cartesian observation noise (``cartesian_noise_params``).
    ``seq_size`` / ``seq_time``: track creation from this detector's unmatched detections, a chain of at
    least ``seq_size`` detections with at most ``seq_time`` seconds between consecutive ones (STRANDS
    ``SimpleTracking::addDetectorModel`` defaults 5 and 0.2 s; ``None`` = use ``TrackerConfig``'s).
    """

    name: str
    noise_xy: tuple[float, float]
    matching_algorithm: str
    topic: str | None = None
    seq_size: int | None = None
    seq_time: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"detector name must be a non-empty string, got {self.name!r}")
        where = f"detectors.{self.name}"
        object.__setattr__(self, "noise_xy", _pair(f"{where}.cartesian_noise_params", self.noise_xy))
        if self.matching_algorithm not in MATCHING_ALGORITHMS:
            raise ValueError(f"{where}.matching_algorithm must be one of {list(MATCHING_ALGORITHMS)}, "
                             f"got {self.matching_algorithm!r}")
        if self.topic is not None and not isinstance(self.topic, str):
            raise ValueError(f"{where}.topic must be a string or None, got {self.topic!r}")
        if self.seq_size is not None:
            if isinstance(self.seq_size, bool) or int(self.seq_size) != self.seq_size or self.seq_size < 2:
                raise ValueError(f"{where}.seq_size must be an integer >= 2, got {self.seq_size!r}")
            object.__setattr__(self, "seq_size", int(self.seq_size))
        if self.seq_time is not None:
            object.__setattr__(self, "seq_time", _positive(f"{where}.seq_time", self.seq_time))


@dataclass(frozen=True, kw_only=True)
class TrackerConfig:
    """Tracker parameters. Defaults and their sources:

    - ``filter_type="UKF"``, ``cv_noise_xy=(1.4, 1.4)`` m/s^2: seed §II-E / STRANDS ``detectors.yaml``.
    - ``gate_probability=0.99``: chi-square, 2 dof. bayestracking's ``AssociationMatrix::gate(2)`` is the
      fixed Mahalanobis distance 3.035 ("2 dof @ P=0.01"), i.e. d^2 = 9.21 = chi2.ppf(0.99, 2).
    - ``std_limit=1.0`` m: STRANDS ``isLost``: a track is deleted when var(x) + var(y) > std_limit^2.
    - ``seq_size=5``, ``seq_time=0.2`` s: STRANDS ``addDetectorModel`` / bayestracking ``MultiTracker``
      defaults (minimum chain length; maximum time between consecutive detections of the chain).
    - ``max_link_distance=None``: consecutive chained detections must be within the Mahalanobis gate
      under R_1 + R_2 (bayestracking ``createTracks``); a number (m) adds a Euclidean limit as well.
    - ``max_pending_chains=1000``: ours (the C++ keeps every chain). At most this many creation chains are
      stored; beyond it the least supported (fewest detections) are dropped first, then among equals those
      with the oldest last detection, then the most recently started (counted in
      ``PeopleTracker.stats["chains_dropped"]``). Without a bound, clutter grows the chain table by every
      unmatched detection of every message within ``seq_time``. 1000 is ~20 times what 50 detections per
      message at 25 Hz keep within the default 0.2 s.
    - ``init_pos_std=0.2`` m, ``init_vel_std=1.0`` m/s: STRANDS ``MTRK::initialize`` (Cartesian).
    - ``init_from_chain_noise=True``: ours; the initial variances are at least those implied by the chain
      (position: R_last; velocity (last - first) / span: (R_first + R_last) / span^2). With fast detectors
      the STRANDS values are overconfident (5 detections at 25 Hz with 0.5 m noise give a velocity error
      of ~4 m/s against a stated 1 m/s, and the track runs away). ``False`` = STRANDS exactly.
    - ``detection_probability=0.8``, ``clutter_density=0.2``, ``jpda_min_probability=0.1``: bayestracking
      ``JPDA::getProbabilities(Pd=0.8, C=0.2)`` and ``getMultiNNJPDA(minP=0.1)``.
    - ``jpda_max_cluster_tracks=6``, ``jpda_max_cluster_detections=10``: ours (the C++ enumerates all
      joint events of all tracks); larger gate clusters fall back to greedy NN and are counted.
    - ``ukf_alpha=1.0``, ``ukf_beta=0.0``, ``ukf_kappa=-1.0``: Merwe scaled sigma points reducing to
      Julier's original unscented transform with kappa = 3 - n (n = 4), Bayes++ ``observe_Kappa``.
    """

    detectors: Mapping[str, DetectorConfig]
    filter_type: str = "UKF"
    cv_noise_xy: tuple[float, float] = (1.4, 1.4)
    gate_probability: float = 0.99
    std_limit: float = 1.0
    seq_size: int = 5
    seq_time: float = 0.2
    max_link_distance: float | None = None
    max_pending_chains: int = 1000
    init_pos_std: float = 0.2
    init_vel_std: float = 1.0
    init_from_chain_noise: bool = True
    detection_probability: float = 0.8
    clutter_density: float = 0.2
    jpda_min_probability: float = 0.1
    jpda_max_cluster_tracks: int = 6
    jpda_max_cluster_detections: int = 10
    ukf_alpha: float = 1.0
    ukf_beta: float = 0.0
    ukf_kappa: float = -1.0

    def __post_init__(self) -> None:
        if self.filter_type not in FILTER_TYPES:
            raise ValueError(f"filter_type must be one of {list(FILTER_TYPES)}, got {self.filter_type!r}")
        object.__setattr__(self, "cv_noise_xy", _pair("cv_noise_params", self.cv_noise_xy))
        if not isinstance(self.detectors, Mapping) or not self.detectors:
            raise ValueError("detectors: at least one detector must be configured")
        for key, det in self.detectors.items():
            if not isinstance(det, DetectorConfig):
                raise ValueError(f"detectors.{key} must be a DetectorConfig, got {type(det).__name__}")
            if det.name != key:
                raise ValueError(f"detectors.{key}: DetectorConfig.name is {det.name!r}, expected {key!r}")
        object.__setattr__(self, "detectors", MappingProxyType(dict(self.detectors)))
        p = float(self.gate_probability)
        if not 0.0 < p < 1.0:
            raise ValueError(f"gate_probability must be in (0, 1), got {self.gate_probability!r}")
        object.__setattr__(self, "gate_probability", p)
        for name in ("std_limit", "seq_time", "init_pos_std", "init_vel_std", "clutter_density"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        if self.max_link_distance is not None:
            object.__setattr__(self, "max_link_distance", _positive("max_link_distance", self.max_link_distance))
        for name in ("seq_size", "max_pending_chains", "jpda_max_cluster_tracks", "jpda_max_cluster_detections"):
            object.__setattr__(self, name, _integer(name, getattr(self, name), 2 if name == "seq_size" else 1))
        if not isinstance(self.init_from_chain_noise, bool):
            raise ValueError(f"initial_std.from_chain_noise must be a bool, got {self.init_from_chain_noise!r}")
        for name in ("detection_probability", "jpda_min_probability"):
            v = float(getattr(self, name))
            if not 0.0 < v < 1.0:
                raise ValueError(f"{name} must be in (0, 1), got {v!r}")
            object.__setattr__(self, name, v)
        alpha = float(self.ukf_alpha)
        if not math.isfinite(alpha) or alpha <= 0:
            raise ValueError(f"ukf.alpha must be > 0, got {self.ukf_alpha!r}")
        if not math.isfinite(float(self.ukf_beta)) or not math.isfinite(float(self.ukf_kappa)):
            raise ValueError("ukf.beta and ukf.kappa must be finite")
        if alpha**2 * (4 + float(self.ukf_kappa)) <= 0:
            raise ValueError(f"ukf: alpha^2 (n + kappa) must be > 0 (n = 4), got kappa={self.ukf_kappa!r}")

    def detector_seq(self, name: str) -> tuple[int, float]:
        """(seq_size, seq_time) used for detections of detector ``name``."""
        det = self.detectors[name]
        return (det.seq_size or self.seq_size, det.seq_time or self.seq_time)


_TOP_KEYS = {
    "filter_type", "cv_noise_params", "detectors", "std_limit", "gate_probability", "creation", "jpda", "ukf",
    "initial_std",
}
_DET_KEYS = {"topic", "cartesian_noise_params", "matching_algorithm", "association_algorithm", "observation_model",
             "seq_size", "seq_time"}
_SUB_KEYS = {
    "creation": {"seq_size": "seq_size", "seq_time": "seq_time", "max_link_distance": "max_link_distance",
                 "max_pending_chains": "max_pending_chains"},
    "jpda": {"detection_probability": "detection_probability", "clutter_density": "clutter_density",
             "min_probability": "jpda_min_probability", "max_cluster_tracks": "jpda_max_cluster_tracks",
             "max_cluster_detections": "jpda_max_cluster_detections"},
    "ukf": {"alpha": "ukf_alpha", "beta": "ukf_beta", "kappa": "ukf_kappa"},
    "initial_std": {"position": "init_pos_std", "velocity": "init_vel_std",
                    "from_chain_noise": "init_from_chain_noise"},
}


def _to_plain(cfg: Any) -> Any:
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf  # optional: the tracker runs without Hydra's configs
    except ImportError:  # pragma: no cover - omegaconf is a dependency
        return cfg
    if isinstance(cfg, (DictConfig, ListConfig)):
        return OmegaConf.to_container(cfg, resolve=True)
    return cfg


def load_tracker_config(cfg: Any) -> TrackerConfig:
    """Build a :class:`TrackerConfig` from a dict / OmegaConf node of the seed's YAML (with or without the
    top-level ``bayes_people_tracker:`` key). Unknown keys and bad values raise one ``ValueError`` naming
    the key (dotted path)."""
    cfg = _to_plain(cfg)
    if isinstance(cfg, TrackerConfig):
        return cfg
    if not isinstance(cfg, Mapping):
        raise ValueError(f"tracker config must be a mapping, got {type(cfg).__name__}")
    if set(cfg) == {"bayes_people_tracker"}:
        cfg = cfg["bayes_people_tracker"]
        if not isinstance(cfg, Mapping):
            raise ValueError("bayes_people_tracker must be a mapping")
    _check_keys("bayes_people_tracker", cfg, _TOP_KEYS, required={"detectors"})
    kwargs: dict[str, Any] = {}
    if "filter_type" in cfg:
        kwargs["filter_type"] = cfg["filter_type"]
    if "cv_noise_params" in cfg:
        kwargs["cv_noise_xy"] = _pair("cv_noise_params", cfg["cv_noise_params"])
    for key in ("std_limit", "gate_probability"):
        if key in cfg:
            kwargs[key] = cfg[key]
    for group, mapping in _SUB_KEYS.items():
        if group not in cfg or cfg[group] is None:
            continue
        sub = cfg[group]
        if not isinstance(sub, Mapping):
            raise ValueError(f"{group} must be a mapping, got {sub!r}")
        _check_keys(group, sub, set(mapping))
        for k, v in sub.items():
            kwargs[mapping[k]] = v
    dets = cfg["detectors"]
    if not isinstance(dets, Mapping) or not dets:
        raise ValueError("detectors must be a non-empty mapping of detector name -> parameters")
    detectors: dict[str, DetectorConfig] = {}
    for name, d in dets.items():
        where = f"detectors.{name}"
        if not isinstance(d, Mapping):
            raise ValueError(f"{where} must be a mapping, got {d!r}")
        _check_keys(where, d, _DET_KEYS, required={"cartesian_noise_params"})
        if "matching_algorithm" in d and "association_algorithm" in d:
            raise ValueError(f"{where}: give matching_algorithm or association_algorithm, not both")
        alg = d.get("matching_algorithm", d.get("association_algorithm"))
        if alg is None:
            raise ValueError(f"{where}.matching_algorithm is required (NN or NNJPDA)")
        om = d.get("observation_model", "CARTESIAN")
        if om != "CARTESIAN":
            raise ValueError(f"{where}.observation_model: only 'CARTESIAN' is implemented, got {om!r}")
        detectors[str(name)] = DetectorConfig(
            name=str(name),
            noise_xy=d["cartesian_noise_params"],
            matching_algorithm=alg,
            topic=d.get("topic"),
            seq_size=d.get("seq_size"),
            seq_time=d.get("seq_time"),
        )
    return TrackerConfig(detectors=detectors, **kwargs)
