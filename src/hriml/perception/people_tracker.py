"""Bayesian multi-sensor people tracker of seed 003 (§II-B, §II-E), after LCAS ``bayestracking`` and the
STRANDS ``bayes_people_tracker`` ROS wrapper (``simple_tracking.h``); hand-written Python, not a port.

Model
-----
State per track ``[x, vx, y, vy]`` (bayestracking's order), metres and m/s in the tracker's fixed frame.
Prediction: constant velocity with white acceleration noise of standard deviation ``cv_noise_params``
(m/s^2). The discrete process noise is bayestracking's ``CVModel``: ``Q = G diag(sx^2, sy^2) G'`` with
``G = [[dt^2/2, 0], [dt, 0], [0, dt^2/2], [0, dt]]`` (piecewise-constant acceleration over each step; the
same as ``filterpy.common.Q_discrete_white_noise(2, dt, var)`` per axis). ``dt`` is the time since the
track's last prediction/update; ``dt = 0`` (two messages with the same stamp) skips the prediction and
still updates. Observation: Cartesian ``z = [x, y]`` with ``R = diag(noise_x^2, noise_y^2)`` per detector.

Filters
-------
``UKF`` and ``EKF`` are hand-written and *batched* over tracks (arrays of means ``(K, 4)`` and covariances
``(K, 4, 4)``) to reach >= 1000 tracker updates per second with 10 people and 2 detectors on a 2-core CPU
(see ``experiments/people_tracker_speed``). The EKF linearises with the models' Jacobians; the UKF uses
Merwe scaled sigma points (``alpha=1, beta=0, kappa=-1`` by default, which is Julier's original unscented
transform with ``kappa = 3 - n`` as in Bayes++/bayestracking) with sigma points redrawn from the predicted
``(x, P)`` before each observation. With the linear CV + Cartesian models both reduce to the Kalman filter,
but any model with the same batched interface (:class:`ConstantVelocityModel`,
:class:`CartesianObservationModel`) can be plugged in. The tests compare both filters step by step with
``filterpy``'s ``UnscentedKalmanFilter`` / ``ExtendedKalmanFilter`` on random sequences (to ~1e-9).

Per detector message (:meth:`PeopleTracker.add_detections`), as bayestracking ``MultiTracker::process``:
predict all tracks to ``t``; gate each (detection, track) pair by the Mahalanobis distance with
``S = H P H' + R_detector`` (accepted if ``d^2 <= chi2.ppf(gate_probability, 2)``; 0.99 is bayestracking's
fixed gate 3.035); associate with the detector's algorithm; update; delete tracks with
``var(x) + var(y) > std_limit^2`` (STRANDS ``isLost``); use the unmatched detections for track creation.

- ``NN``: bayestracking's *greedy* nearest neighbour (``AssociationMatrix::computeNN``), repeatedly taking
  the smallest gated cost ``d^2 + ln|S|`` (``correlation_log``), not a global (Hungarian) assignment.
- ``NNJPDA``: JPDA association probabilities ``beta`` over the feasible joint events (each detection is
  clutter or one gated track, each track at most one detection), event weight
  ``prod N(nu; 0, S) * C^n_clutter * Pd^n_detected * (1 - Pd)^n_missed`` (``JPDA::getProbabilities``,
  ``Pd = 0.8``, ``C = 0.2``), enumerated per gate cluster (identical to the C++'s global enumeration,
  whose weights factorise over clusters); then ``getMultiNNJPDA``: repeatedly take the largest ``beta``
  above ``min_probability = 0.1`` among remaining tracks x (remaining detections + "missed"), assigning
  the detection (or nothing) to that track. Clusters with more than ``jpda_max_cluster_tracks`` tracks or
  ``jpda_max_cluster_detections`` detections fall back to greedy NN (messages with a fallback are counted
  in ``stats["jpda_fallbacks"]``). Where the C++ loops forever (no remaining ``beta`` above
  ``min_probability``) we stop. Caveat (C++ semantics):
  with ``C = 0.2`` per m^2, "missed" beats a detection when ``Pd N(nu; 0, S) < C (1 - Pd)``; for a 0.5 m
  detector that is the outer ring of the gate (d^2 > ~5), so an uncertain or slightly wrong track keeps
  ignoring its person and is lost; ``clutter_density = 0.02`` avoids it (see the speed experiment).
- Track creation (bayestracking ``createTracks`` + STRANDS ``initialize``): an unmatched detection extends
  each stored chain whose last detection is at most ``seq_time`` seconds older and within the Mahalanobis
  gate under ``R_1 + R_2`` (and ``max_link_distance`` metres if set); every unmatched detection that does
  not complete a chain also starts a chain of its own; chains whose last detection is older than
  ``seq_time`` are dropped. A chain reaching ``seq_size`` detections (over a non-zero time span) becomes a
  track at the last position with velocity ``(last - first) / (t_last - t_first)`` and covariance
  ``diag(0.2^2, 1, 0.2^2, 1)`` (raised to the chain's own noise when ``init_from_chain_noise``, see
  :class:`TrackerConfig`). Chains mix detectors, so creation does not depend on one detector's rate.
  Differences from the C++, which otherwise we follow: within one message a chain is extended only by its
  nearest linked detection (the C++ chains detections of the same message to each other, so two people
  side by side make a chain twice as fast); a detection that completes a chain creates one track and
  consumes every chain it extended (the C++ keeps them, and later completes them into duplicate tracks).

Ids are consecutive integers from 0, never reused; ``uuid`` is ``uuid5(TRACK_UUID_NAMESPACE, str(id))``.
"""

from __future__ import annotations

import math
import uuid
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.stats import chi2

from hriml.perception.people_tracker_config import DetectorConfig, TrackerConfig, load_tracker_config

__all__ = [
    "CartesianObservationModel",
    "ConstantVelocityModel",
    "DetectorConfig",
    "ExtendedKalmanFilter",
    "PeopleTracker",
    "TRACK_UUID_NAMESPACE",
    "Track",
    "TrackerConfig",
    "UnscentedKalmanFilter",
    "gate_threshold",
    "jpda_probabilities",
    "kalman_update",
    "load_tracker_config",
    "nearest_neighbour",
    "nn_jpda",
    "track_uuid",
]

TRACK_UUID_NAMESPACE = uuid.uuid5(uuid.NAMESPACE_DNS, "hriml.perception.people_tracker")
_LOG_2PI = math.log(2.0 * math.pi)


def track_uuid(track_id: int) -> str:
    """Deterministic UUID string of a track id."""
    return str(uuid.uuid5(TRACK_UUID_NAMESPACE, str(int(track_id))))


def gate_threshold(gate_probability: float, dof: int = 2) -> float:
    """Squared Mahalanobis gate ``chi2.ppf(gate_probability, dof)`` (9.2103 for 0.99 and 2 dof)."""
    return float(chi2.ppf(gate_probability, dof))


# ----------------------------------------------------------------------------------------------- models
class ConstantVelocityModel:
    """Constant velocity, state ``[x, vx, y, vy]``, white acceleration noise (std ``noise_xy``, m/s^2).

    Batched: ``f(x, dt)`` with ``x (..., 4)`` and ``dt`` broadcastable to ``x[..., 0]``;
    ``jacobian(x, dt)`` and ``Q(dt)`` return ``(K, 4, 4)`` for ``dt (K,)``.
    """

    x_size = 4

    def __init__(self, noise_xy: tuple[float, float]):
        self.q = np.array([noise_xy[0] ** 2, noise_xy[1] ** 2], dtype=np.float64)

    def f(self, x: np.ndarray, dt: np.ndarray) -> np.ndarray:
        out = x.copy()
        out[..., 0] += x[..., 1] * dt
        out[..., 2] += x[..., 3] * dt
        return out

    def jacobian(self, x: np.ndarray, dt: np.ndarray) -> np.ndarray:
        F = np.broadcast_to(np.eye(4), (dt.shape[0], 4, 4)).copy()
        F[:, 0, 1] = dt
        F[:, 2, 3] = dt
        return F

    def Q(self, dt: np.ndarray) -> np.ndarray:
        d2, d3, d4 = dt**2, dt**3 / 2.0, dt**4 / 4.0
        Q = np.zeros((dt.shape[0], 4, 4))
        for i, q in ((0, self.q[0]), (2, self.q[1])):
            Q[:, i, i] = d4 * q
            Q[:, i, i + 1] = Q[:, i + 1, i] = d3 * q
            Q[:, i + 1, i + 1] = d2 * q
        return Q


class CartesianObservationModel:
    """``z = [x, y]`` of state ``[x, vx, y, vy]``, ``R = diag(noise_x^2, noise_y^2)``. Batched ``h(x)``
    for ``x (..., 4)``, ``jacobian(x)`` ``(K, 2, 4)``."""

    z_size = 2
    _H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])

    def __init__(self, noise_xy: tuple[float, float]):
        self.R = np.diag([noise_xy[0] ** 2, noise_xy[1] ** 2]).astype(np.float64)

    def h(self, x: np.ndarray) -> np.ndarray:
        return x[..., ::2]

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self._H, (x.shape[0], 2, 4))


# ---------------------------------------------------------------------------------------------- filters
def _sym(P: np.ndarray) -> np.ndarray:
    return 0.5 * (P + P.transpose(0, 2, 1))


def _inv2(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse and determinant of a batch of 2x2 matrices ``(K, 2, 2)``."""
    a, b, c, d = S[:, 0, 0], S[:, 0, 1], S[:, 1, 0], S[:, 1, 1]
    det = a * d - b * c
    inv = np.empty_like(S)
    inv[:, 0, 0] = d / det
    inv[:, 0, 1] = -b / det
    inv[:, 1, 0] = -c / det
    inv[:, 1, 1] = a / det
    return inv, det


def kalman_update(x, P, z, zp, S, Pxz):
    """Batched Kalman correction: ``W = Pxz S^-1``, ``x + W (z - zp)``, ``P - W S W'``."""
    if S.shape[-1] == 2:
        Si, _ = _inv2(S)
    else:
        Si = np.linalg.inv(S)
    W = Pxz @ Si
    x = x + np.einsum("kij,kj->ki", W, z - zp)
    P = _sym(P - W @ S @ W.transpose(0, 2, 1))
    return x, P


class ExtendedKalmanFilter:
    """Batched EKF: ``x = f(x)``, ``P = F P F' + Q``; observation ``zp = h(x)``, ``Pzz = H P H'``,
    ``Pxz = P H'`` with the models' Jacobians ``F``, ``H`` evaluated at the current mean."""

    def predict(self, x, P, dt, model):
        F = model.jacobian(x, dt)
        return model.f(x, dt), _sym(F @ P @ F.transpose(0, 2, 1) + model.Q(dt))

    def predict_observation(self, x, P, obs):
        H = obs.jacobian(x)
        Pxz = P @ H.transpose(0, 2, 1)
        return obs.h(x), H @ Pxz, Pxz


class UnscentedKalmanFilter:
    """Batched UKF with Merwe scaled sigma points (``2n + 1`` points; ``lambda = alpha^2 (n + kappa) - n``,
    ``Wm0 = lambda / (n + lambda)``, ``Wc0 = Wm0 + 1 - alpha^2 + beta``, ``Wi = 1 / (2 (n + lambda))``).
    Additive process and observation noise; sigma points redrawn from ``(x, P)`` at each step."""

    def __init__(self, n: int = 4, alpha: float = 1.0, beta: float = 0.0, kappa: float = -1.0):
        lam = alpha**2 * (n + kappa) - n
        if n + lam <= 0:
            raise ValueError(f"UKF: n + lambda must be > 0, got {n + lam}")
        self.n, self.scale = n, n + lam
        self.Wm = np.full(2 * n + 1, 0.5 / (n + lam))
        self.Wc = self.Wm.copy()
        self.Wm[0] = lam / (n + lam)
        self.Wc[0] = lam / (n + lam) + 1.0 - alpha**2 + beta

    def sigma_points(self, x: np.ndarray, P: np.ndarray) -> np.ndarray:
        """``(K, 2n+1, n)``: ``x``, ``x + L[:, k]``, ``x - L[:, k]`` with ``L L' = (n + lambda) P``."""
        L = np.linalg.cholesky(self.scale * P).transpose(0, 2, 1)  # rows = columns of the lower factor
        xc = x[:, None, :]
        return np.concatenate([xc, xc + L, xc - L], axis=1)

    def _moments(self, Y: np.ndarray):
        mean = np.einsum("s,ksi->ki", self.Wm, Y)
        d = Y - mean[:, None, :]
        return mean, d

    def predict(self, x, P, dt, model):
        Y = model.f(self.sigma_points(x, P), dt[:, None])
        mean, d = self._moments(Y)
        return mean, _sym((d.transpose(0, 2, 1) * self.Wc) @ d + model.Q(dt))

    def predict_observation(self, x, P, obs):
        X = self.sigma_points(x, P)
        zp, dz = self._moments(obs.h(X))
        dx = X - x[:, None, :]
        dzw = dz.transpose(0, 2, 1) * self.Wc
        return zp, dzw @ dz, (dx.transpose(0, 2, 1) * self.Wc) @ dz


# ------------------------------------------------------------------------------------------ association
def nearest_neighbour(cost: np.ndarray, gated: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """bayestracking's greedy NN: repeatedly take the smallest gated ``cost[i, j]`` whose detection ``i``
    and track ``j`` are both still free. Returns matched ``(detections, tracks)`` index arrays."""
    rows, cols = np.nonzero(gated)
    if rows.size == 0:
        return rows, cols
    if np.bincount(rows).max() == 1 and np.bincount(cols).max() == 1:
        return rows, cols
    order = np.argsort(cost[rows, cols], kind="stable")
    used_r: set[int] = set()
    used_c: set[int] = set()
    mr, mc = [], []
    for k in order:
        r, c = int(rows[k]), int(cols[k])
        if r in used_r or c in used_c:
            continue
        used_r.add(r)
        used_c.add(c)
        mr.append(r)
        mc.append(c)
    return np.array(mr, dtype=np.intp), np.array(mc, dtype=np.intp)


def _enumerate_cluster(ll: np.ndarray, gated: np.ndarray, log_c: float, log_pd: float, log_1pd: float,
                       max_events: int) -> np.ndarray | None:
    """JPDA betas ``(m+1, n)`` of one cluster (``ll``, ``gated`` ``(m, n)``), or None if > max_events."""
    m, n = gated.shape
    choices = [np.flatnonzero(gated[i]) for i in range(m)]
    events: list[tuple[float, tuple[int, ...]]] = []
    assign = [-1] * m
    used = [False] * n

    def rec(i: int, logw: float, detected: int) -> bool:
        if len(events) > max_events:
            return False
        if i == m:
            events.append((logw + detected * log_pd + (n - detected) * log_1pd, tuple(assign)))
            return True
        assign[i] = -1
        if not rec(i + 1, logw + log_c, detected):
            return False
        for j in choices[i]:
            if not used[j]:
                used[j] = True
                assign[i] = int(j)
                ok = rec(i + 1, logw + ll[i, j], detected + 1)
                used[j] = False
                assign[i] = -1
                if not ok:
                    return False
        return True

    if not rec(0, 0.0, 0):
        return None
    logw = np.array([e[0] for e in events])
    p = np.exp(logw - logw.max())
    p /= p.sum()
    beta = np.zeros((m + 1, n))
    for pk, (_, a) in zip(p, events):
        for i, j in enumerate(a):
            if j >= 0:
                beta[i + 1, j] += pk
    beta[0] = 1.0 - beta[1:].sum(axis=0)
    return beta


def jpda_probabilities(gated: np.ndarray, log_lik: np.ndarray, detection_probability: float = 0.8,
                       clutter_density: float = 0.2, max_cluster_tracks: int = 6,
                       max_cluster_detections: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """JPDA association probabilities.

    ``gated`` ``(M, K)`` bool, ``log_lik`` ``(M, K)`` log Gaussian innovation densities. Returns
    ``beta`` ``(M + 1, K)`` (row 0: track missed, row ``1 + i``: detection ``i``; each column sums to 1)
    and ``fallback`` ``(K,)`` bool: tracks of clusters too large to enumerate (their betas are NaN).
    """
    M, K = gated.shape
    log_c, log_pd, log_1pd = math.log(clutter_density), math.log(detection_probability), math.log1p(
        -detection_probability)
    # closed form, exact for every track whose gated detections gate no other track
    A = np.full((M + 1, K), -np.inf)
    A[0] = log_c + log_1pd
    A[1:] = np.where(gated, log_pd + log_lik, -np.inf)
    A -= A.max(axis=0)
    beta = np.exp(A)
    beta /= beta.sum(axis=0)
    fallback = np.zeros(K, dtype=bool)
    shared = gated.sum(axis=1) >= 2
    if not shared.any():
        return beta, fallback
    rows, cols = np.nonzero(gated)
    graph = coo_matrix((np.ones(rows.size), (rows, M + cols)), shape=(M + K, M + K))
    _, labels = connected_components(graph, directed=False)
    for lab in np.unique(labels[:M][shared]):
        dets = np.flatnonzero(labels[:M] == lab)
        trks = np.flatnonzero(labels[M:] == lab)
        sub = None
        if len(trks) <= max_cluster_tracks and len(dets) <= max_cluster_detections:
            sub = _enumerate_cluster(log_lik[np.ix_(dets, trks)], gated[np.ix_(dets, trks)], log_c, log_pd,
                                     log_1pd, max_events=200_000)
        if sub is None:
            fallback[trks] = True
            beta[:, trks] = np.nan
            continue
        beta[:, trks] = 0.0
        beta[0, trks] = sub[0]
        beta[np.ix_(dets + 1, trks)] = sub[1:]
    return beta, fallback


def nn_jpda(beta: np.ndarray, min_probability: float = 0.1, tracks: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """bayestracking ``getMultiNNJPDA`` (one sensor): repeatedly take the largest ``beta[r, t]`` above
    ``min_probability`` over free tracks ``t`` and rows ``r`` (0 = missed, always available; ``1 + i`` =
    free detection ``i``); the track is then done, with detection ``i`` if ``r > 0``. Returns matched
    ``(detections, tracks)``. ``tracks``: optional subset of columns to consider."""
    cols = np.arange(beta.shape[1]) if tracks is None else np.asarray(tracks, dtype=np.intp)
    if cols.size == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    B = beta[:, cols]
    rows, cc = np.nonzero(B > min_probability)
    det_rows = rows > 0
    if np.bincount(rows[det_rows], minlength=1).max() <= 1:  # no detection is wanted twice
        best = np.argmax(np.where(B > min_probability, B, -1.0), axis=0)
        ok = (best > 0) & (B[best, np.arange(B.shape[1])] > min_probability)
        return best[ok] - 1, cols[ok]
    order = np.argsort(-B[rows, cc], kind="stable")
    used_t: set[int] = set()
    used_r: set[int] = set()
    mr, mc = [], []
    for k in order:
        r, c = int(rows[k]), int(cc[k])
        if c in used_t or (r > 0 and r in used_r):
            continue
        used_t.add(c)
        if r > 0:
            used_r.add(r)
            mr.append(r - 1)
            mc.append(int(cols[c]))
    return np.array(mr, dtype=np.intp), np.array(mc, dtype=np.intp)


# ------------------------------------------------------------------------------------------------ tracker
@dataclass(frozen=True)
class Track:
    """A confirmed track at time ``t``: ``position`` ``(2,)`` [x, y] m, ``velocity`` ``(2,)`` m/s,
    ``covariance`` ``(4, 4)`` of the state ``[x, vx, y, vy]``, ``orientation`` = atan2(vy, vx) (rad)."""

    id: int
    uuid: str
    t: float
    position: np.ndarray
    velocity: np.ndarray
    covariance: np.ndarray
    orientation: float


class PeopleTracker:
    """Multi-sensor multi-person tracker (see the module docstring).

    ``config``: a :class:`TrackerConfig` (or anything :func:`load_tracker_config` accepts). ``frame``: the
    fixed frame of all positions (kept as a label). ``motion_model`` / ``observation_model_factory``:
    optional replacements with the batched interface of :class:`ConstantVelocityModel` /
    :class:`CartesianObservationModel` (the factory is called with each detector's ``noise_xy``).
    """

    def __init__(self, config: TrackerConfig | Any, frame: str = "world", *, motion_model=None,
                 observation_model_factory=None):
        self.config = config if isinstance(config, TrackerConfig) else load_tracker_config(config)
        self.frame = frame
        cfg = self.config
        self.motion = motion_model if motion_model is not None else ConstantVelocityModel(cfg.cv_noise_xy)
        n = self.motion.x_size
        factory = observation_model_factory or CartesianObservationModel
        self._obs = {name: factory(det.noise_xy) for name, det in cfg.detectors.items()}
        if cfg.filter_type == "UKF":
            self.filter = UnscentedKalmanFilter(n, cfg.ukf_alpha, cfg.ukf_beta, cfg.ukf_kappa)
        else:
            self.filter = ExtendedKalmanFilter()
        self._gate2 = gate_threshold(cfg.gate_probability, 2)
        self._var_limit = cfg.std_limit**2
        self._x = np.zeros((0, n))
        self._P = np.zeros((0, n, n))
        self._tt = np.zeros(0)
        self._ids = np.zeros(0, dtype=np.int64)
        self._next_id = 0
        self._now: float | None = None
        # unmatched-detection chains: first/last time, position and variance, length
        self._sq_t0 = np.zeros(0)
        self._sq_z0 = np.zeros((0, 2))
        self._sq_t1 = np.zeros(0)
        self._sq_z1 = np.zeros((0, 2))
        self._sq_v0 = np.zeros((0, 2))
        self._sq_v1 = np.zeros((0, 2))
        self._sq_n = np.zeros(0, dtype=np.int64)
        self._init_P = np.diag([cfg.init_pos_std**2, cfg.init_vel_std**2] * 2)
        self.stats = {"updates": 0, "jpda_fallbacks": 0, "tracks_created": 0, "tracks_deleted": 0}

    # ------------------------------------------------------------------ public API
    def add_detections(self, detector: str, t: float, positions: np.ndarray) -> None:
        """Process one message of ``detector``: ``positions`` ``(N, 2)`` metres in the fixed frame (N may be
        0) stamped ``t`` seconds (non-decreasing over all calls)."""
        if detector not in self._obs:
            raise ValueError(f"detector {detector!r} is not configured; configured detectors: "
                             f"{sorted(self._obs)}")
        t = self._check_time(t, "add_detections")
        try:
            z = np.asarray(positions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"positions must be a numeric array of shape (N, 2), got {positions!r}") from None
        if z.size == 0:
            z = z.reshape(0, 2)
        if z.ndim != 2 or z.shape[1] != 2:
            raise ValueError(f"positions must have shape (N, 2), got {z.shape}")
        if not np.isfinite(z).all():
            raise ValueError("positions contains NaN or inf")
        self._now = t
        self._predict_to(t)
        self.stats["updates"] += 1
        if z.shape[0] == 0:
            self._prune()
            return
        obs = self._obs[detector]
        unmatched = np.ones(z.shape[0], dtype=bool)
        if self._ids.size:
            zp, Pzz, Pxz = self.filter.predict_observation(self._x, self._P, obs)
            S = Pzz + obs.R
            di, ti = self._associate(self.config.detectors[detector].matching_algorithm, z, zp, S)
            if di.size:
                self._x[ti], self._P[ti] = kalman_update(self._x[ti], self._P[ti], z[di], zp[ti], S[ti], Pxz[ti])
                unmatched[di] = False
        self._prune()
        if unmatched.any():
            self._create(detector, t, z[unmatched], np.diag(obs.R))

    def predict(self, t: float) -> None:
        """Advance all tracks to ``t`` without detections (and delete the lost ones)."""
        self._now = t = self._check_time(t, "predict")
        self._predict_to(t)
        self._prune()

    def tracks(self) -> list[Track]:
        """Confirmed tracks, by id."""
        out = []
        for k in np.argsort(self._ids):
            x = self._x[k]
            out.append(Track(id=int(self._ids[k]), uuid=track_uuid(self._ids[k]), t=float(self._tt[k]),
                             position=np.array([x[0], x[2]]), velocity=np.array([x[1], x[3]]),
                             covariance=self._P[k].copy(), orientation=math.atan2(x[3], x[1])))
        return out

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fast path: ids ``(K,)`` int64 (ascending), positions ``(K, 2)``, velocities ``(K, 2)``."""
        return self._ids.copy(), self._x[:, ::2].copy(), self._x[:, 1::2].copy()

    def __len__(self) -> int:
        return int(self._ids.size)

    # ------------------------------------------------------------------ internals
    def _check_time(self, t: float, where: str) -> float:
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise ValueError(f"{where}: t must be a number of seconds, got {t!r}") from None
        if not math.isfinite(t):
            raise ValueError(f"{where}: t must be finite, got {t!r}")
        if self._now is not None and t < self._now:
            raise ValueError(f"{where}: time went backwards (t={t!r} < last t={self._now!r})")
        return t

    def _predict_to(self, t: float) -> None:
        if not self._ids.size:
            return
        dt = t - self._tt
        move = dt > 0
        if move.all():
            self._x, self._P = self.filter.predict(self._x, self._P, dt, self.motion)
        elif move.any():
            self._x[move], self._P[move] = self.filter.predict(self._x[move], self._P[move], dt[move], self.motion)
        self._tt[:] = t

    def _associate(self, algorithm: str, z: np.ndarray, zp: np.ndarray, S: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        Si, det = _inv2(S)
        nu = z[:, None, :] - zp[None, :, :]  # (M, K, 2)
        n0, n1 = nu[..., 0], nu[..., 1]
        d2 = Si[:, 0, 0] * n0 * n0 + (Si[:, 0, 1] + Si[:, 1, 0]) * n0 * n1 + Si[:, 1, 1] * n1 * n1
        gated = d2 <= self._gate2
        logdet = np.log(det)
        if algorithm == "NN":
            return nearest_neighbour(d2 + logdet, gated)
        cfg = self.config
        log_lik = -0.5 * (d2 + 2.0 * _LOG_2PI + logdet)
        beta, fallback = jpda_probabilities(gated, log_lik, cfg.detection_probability, cfg.clutter_density,
                                            cfg.jpda_max_cluster_tracks, cfg.jpda_max_cluster_detections)
        if not fallback.any():
            return nn_jpda(beta, cfg.jpda_min_probability)
        self.stats["jpda_fallbacks"] += 1
        fb = np.flatnonzero(fallback)
        ok = np.flatnonzero(~fallback)
        fb_dets = gated[:, fb].any(axis=1)
        g_fb = gated.copy()
        g_fb[:, ok] = False
        g_fb[~fb_dets] = False
        d_a, t_a = nearest_neighbour(d2 + logdet, g_fb)
        d_b, t_b = nn_jpda(np.where(np.isnan(beta), 0.0, beta), cfg.jpda_min_probability, ok)
        return np.concatenate([d_a, d_b]), np.concatenate([t_a, t_b])

    def _prune(self) -> None:
        if not self._ids.size:
            return
        lost = self._P[:, 0, 0] + self._P[:, 2, 2] > self._var_limit
        if lost.any():
            keep = ~lost
            self.stats["tracks_deleted"] += int(lost.sum())
            self._x, self._P, self._tt, self._ids = self._x[keep], self._P[keep], self._tt[keep], self._ids[keep]

    def _create(self, detector: str, t: float, z: np.ndarray, var: np.ndarray) -> None:
        cfg = self.config
        seq_size, seq_time = cfg.detector_seq(detector)
        keep = t - self._sq_t1 <= seq_time
        if not keep.all():
            self._drop_chains(keep)
        new_x: list[list[float]] = []
        new_P: list[np.ndarray] = []
        fresh = np.ones(z.shape[0], dtype=bool)  # detections that start a chain of their own
        if self._sq_n.size:
            dz = z[:, None, :] - self._sq_z1[None, :, :]  # (U, C, 2)
            d2 = ((dz * dz) / (var + self._sq_v1)[None]).sum(axis=2)
            link = d2 <= self._gate2
            if cfg.max_link_distance is not None:
                link &= np.hypot(dz[..., 0], dz[..., 1]) <= cfg.max_link_distance
            linked = link.any(axis=0)
            best = np.argmin(np.where(link, d2, np.inf), axis=0)  # nearest detection of each chain
            consumed = np.zeros(self._sq_n.size, dtype=bool)
            for u in np.unique(best[linked]):
                ext = linked & (best == u)
                zi = z[u]
                self._sq_z1[ext] = zi
                self._sq_t1[ext] = t
                self._sq_v1[ext] = var
                self._sq_n[ext] += 1
                span = t - self._sq_t0
                done = np.flatnonzero(ext & (self._sq_n >= seq_size) & (span > 0))
                if done.size:
                    k = done[0]
                    v = (zi - self._sq_z0[k]) / span[k]
                    new_x.append([zi[0], v[0], zi[1], v[1]])
                    P0 = self._init_P.copy()
                    if cfg.init_from_chain_noise:  # at least the variances implied by the two detections
                        for a in (0, 1):
                            P0[2 * a, 2 * a] = max(P0[2 * a, 2 * a], var[a])
                            vv = (var[a] + self._sq_v0[k, a]) / span[k] ** 2
                            P0[2 * a + 1, 2 * a + 1] = max(P0[2 * a + 1, 2 * a + 1], vv)
                    new_P.append(P0)
                    consumed |= ext
                    fresh[u] = False
            if consumed.any():
                self._drop_chains(~consumed)
        new_z = z[fresh]
        if new_z.shape[0]:
            nz = new_z
            m = nz.shape[0]
            self._sq_t0 = np.concatenate([self._sq_t0, np.full(m, t)])
            self._sq_t1 = np.concatenate([self._sq_t1, np.full(m, t)])
            self._sq_z0 = np.concatenate([self._sq_z0, nz])
            self._sq_z1 = np.concatenate([self._sq_z1, nz])
            self._sq_v1 = np.concatenate([self._sq_v1, np.broadcast_to(var, (m, 2))])
            self._sq_v0 = np.concatenate([self._sq_v0, np.broadcast_to(var, (m, 2))])
            self._sq_n = np.concatenate([self._sq_n, np.ones(m, dtype=np.int64)])
        if new_x:
            m = len(new_x)
            self._x = np.concatenate([self._x, np.array(new_x)])
            self._P = np.concatenate([self._P, np.array(new_P)])
            self._tt = np.concatenate([self._tt, np.full(m, t)])
            self._ids = np.concatenate([self._ids, np.arange(self._next_id, self._next_id + m, dtype=np.int64)])
            self._next_id += m
            self.stats["tracks_created"] += m

    def _drop_chains(self, keep: np.ndarray) -> None:
        self._sq_t0, self._sq_z0, self._sq_t1 = self._sq_t0[keep], self._sq_z0[keep], self._sq_t1[keep]
        self._sq_z1, self._sq_v1, self._sq_n = self._sq_z1[keep], self._sq_v1[keep], self._sq_n[keep]
        self._sq_v0 = self._sq_v0[keep]
