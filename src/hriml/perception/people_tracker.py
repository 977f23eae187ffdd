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
  gate under ``R_1 + R_2`` (and ``max_link_distance`` metres if set); an unmatched detection that extends
  no chain starts a chain of its own; chains whose last detection is older than ``seq_time`` are dropped,
  and at most ``max_pending_chains`` are kept (fewest detections dropped first, then the oldest last
  detection, then the latest started; ``stats["chains_dropped"]``). A chain reaching ``seq_size``
  detections (over a non-zero time span) becomes a track at the last position with velocity
  ``(last - first) / (t_last - t_first)`` and covariance
  ``diag(0.2^2, 1, 0.2^2, 1)`` (raised to the chain's own noise when ``init_from_chain_noise``, see
  :class:`TrackerConfig`). Chains mix detectors, so creation does not depend on one detector's rate.
  Differences from the C++, which otherwise we follow: within one message a chain is extended only by its
  nearest linked detection (the C++ chains detections of the same message to each other, so two people
  side by side make a chain twice as fast); a detection that completes a chain creates one track and
  consumes every chain it extended (the C++ keeps them, and later completes them into duplicate tracks);
  a detection that extends a chain starts no chain of its own (the C++ ``createTracks`` memorises every
  unmatched detection that completes nothing as a new sequence; such a chain repeats the extended
  chain's last detection with a later start and fewer detections, so it never changes which tracks are
  created, but it made the chain table grow by every clutter detection of every message: 10,000
  detections per message took 4.9 GB on the second message and raised MemoryError on the third); the
  bound on the number of chains is ours (the C++ has none).

Gating without dense matrices: the (detection, track) and (detection, chain) pairs are first narrowed to
candidates within a Euclidean radius that contains each gate (:func:`candidate_pairs`, a KD-tree above
``_DENSE_PAIRS`` pairs, every pair below), then the exact gate is evaluated on the candidates only, and
the association runs on the gated pairs (:func:`greedy_matching`, the pair form of the JPDA betas), so
memory and time grow with the number of nearby pairs rather than with ``N_tracks x N_detections``. The
result is the same as with the dense matrices (ties are broken by (detection, track) index as before;
only the JPDA normalising sums may add their terms in another order, a last-bit difference);
``tests/test_hostile_tracker.py`` checks the tracker against values recorded with the dense version.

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
from scipy.spatial import cKDTree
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
    "candidate_pairs",
    "gate_threshold",
    "greedy_matching",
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


# ------------------------------------------------------------------------------------- candidate pairs
_DENSE_PAIRS = 4096
"""Up to this many (point, centre) pairs every pair is a candidate: for a few people the dense pass is
cheaper than building a tree. Above it a KD-tree returns only the pairs within each centre's radius."""

_RADIUS_MARGIN = 1.0 + 1e-6
"""Relative slack on the Euclidean radius that bounds a Mahalanobis gate, so that rounding in the bound
never loses a pair that the exact gate accepts."""

_RADIUS_GROUP_RATIO = 1.25
"""Centres are queried in groups whose radii lie within this factor, each with its group's largest radius."""


def _radius_groups(radius: np.ndarray) -> list[np.ndarray]:
    """Indices of the centres, split into groups of radii within ``_RADIUS_GROUP_RATIO`` of the smallest."""
    r = np.maximum(radius, 1e-12)
    level = np.floor(np.log(r / r.min()) / math.log(_RADIUS_GROUP_RATIO)).astype(np.intp)
    order = np.argsort(level, kind="stable")
    return np.split(order, np.flatnonzero(np.diff(level[order])) + 1)


def candidate_pairs(points: np.ndarray, centres: np.ndarray, radius: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Candidate pairs for a gate: ``(point index, centre index)`` arrays holding every pair with
    ``|point - centre| <= radius[centre]`` (and possibly farther ones; the exact gate follows). Up to
    ``_DENSE_PAIRS`` pairs: all of them, by point then centre; above: in no particular order (the users
    break ties by index, not by position in these arrays).

    Hand-written on ``scipy.spatial.cKDTree.sparse_distance_matrix`` (a dual-tree search in C++) so that
    time and memory grow with the number of nearby pairs, not with ``N * M``: 10,000 clutter detections
    against 10,000 chains made the dense pass allocate several GB. Centres with a non-finite radius get
    every point."""
    n, m = points.shape[0], centres.shape[0]
    if n == 0 or m == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    if n * m <= _DENSE_PAIRS:
        p, c = np.divmod(np.arange(n * m, dtype=np.intp), m)
        return p, c
    wide = ~np.isfinite(radius)
    ps, cs = [], []
    if wide.any():
        w = np.flatnonzero(wide)
        ps.append(np.repeat(np.arange(n, dtype=np.intp), w.size))
        cs.append(np.tile(w, n))
    narrow = np.flatnonzero(~wide)
    if narrow.size:
        tree = cKDTree(points)
        for group in _radius_groups(radius[narrow]):
            idx = narrow[group]
            found = cKDTree(centres[idx]).sparse_distance_matrix(tree, float(radius[idx].max()),
                                                                 output_type="ndarray")
            near = found["v"] <= radius[idx][found["i"]]
            ps.append(found["j"][near].astype(np.intp))
            cs.append(idx[found["i"][near]])
    return np.concatenate(ps), np.concatenate(cs)


# ------------------------------------------------------------------------------------------ association
_GREEDY_ROUNDS = 32
"""Vectorised rounds of :func:`greedy_matching` before it finishes the remaining pairs one by one."""


_NO_TIE = np.iinfo(np.int64).max


def _first_per_group(group: np.ndarray, n_groups: int, cost: np.ndarray, tie: np.ndarray) -> np.ndarray:
    """Mask of the pairs that are first of their group in the order (cost, tie): two ``minimum.at``."""
    best = np.full(n_groups, np.inf)
    np.minimum.at(best, group, cost)
    cand = cost == best[group]
    first = np.full(n_groups, _NO_TIE)
    np.minimum.at(first, group[cand], tie[cand])
    return cand & (tie == first[group])


def greedy_matching(rows: np.ndarray, cols: np.ndarray, cost: np.ndarray, tie: np.ndarray) -> np.ndarray:
    """Greedy one-to-one matching of candidate pairs ``(rows[i], cols[i])`` taken by increasing
    ``(cost[i], tie[i])`` (``tie``: distinct integers breaking equal costs), a pair being skipped once its
    row or its column is taken. Returns the indices of the taken pairs, in that order.

    Hand-written so that heavy clutter costs neither a Python loop per pair nor a sort of all pairs: each
    round takes every *locally dominant* pair (first among the remaining pairs of both its row and its
    column) at once and removes the pairs that share a row or a column with them. With a strict order this
    gives exactly the sequential greedy result (a locally dominant pair has no better competitor left, so
    the sequential pass takes it too). After ``_GREEDY_ROUNDS`` rounds the rest is done sequentially, which
    bounds long chains of dependent pairs."""
    if rows.size == 0:
        return np.zeros(0, np.intp)
    tie = np.asarray(tie, dtype=np.int64)
    row_free = np.ones(int(rows.max()) + 1, bool)
    col_free = np.ones(int(cols.max()) + 1, bool)
    row_once = np.bincount(rows).max() == 1
    col_once = np.bincount(cols).max() == 1
    if row_once and col_once:  # no conflict at all (a few people, far apart): every pair is taken
        return np.lexsort((tie, cost))
    if row_once or col_once:  # no conflict on one side: each group of the other side takes its first pair
        out = np.flatnonzero(_first_per_group(cols, col_free.size, cost, tie) if row_once
                             else _first_per_group(rows, row_free.size, cost, tie))
        return out[np.lexsort((tie[out], cost[out]))]
    live = np.arange(rows.size)
    taken = []
    for _ in range(_GREEDY_ROUNDS):
        if live.size == 0:
            break
        r, c, k, t = rows[live], cols[live], cost[live], tie[live]
        win = live[_first_per_group(r, row_free.size, k, t) & _first_per_group(c, col_free.size, k, t)]
        taken.append(win)
        row_free[rows[win]] = False
        col_free[cols[win]] = False
        live = live[row_free[rows[live]] & col_free[cols[live]]]
    for i in live[np.lexsort((tie[live], cost[live]))].tolist():
        if row_free[rows[i]] and col_free[cols[i]]:
            row_free[rows[i]] = col_free[cols[i]] = False
            taken.append(np.array([i], dtype=np.intp))
    out = np.concatenate(taken)
    return out[np.lexsort((tie[out], cost[out]))]


def _greedy_nn(rows: np.ndarray, cols: np.ndarray, cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Greedy NN on gated pairs: smallest ``cost`` first, ties to the first in (detection, track) order."""
    k = greedy_matching(rows, cols, cost, rows.astype(np.int64) * (int(cols.max(initial=0)) + 1) + cols)
    return rows[k], cols[k]


def nearest_neighbour(cost: np.ndarray, gated: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """bayestracking's greedy NN: repeatedly take the smallest gated ``cost[i, j]`` whose detection ``i``
    and track ``j`` are both still free (ties: the first in row-major order). Returns matched
    ``(detections, tracks)`` index arrays."""
    rows, cols = np.nonzero(gated)
    return _greedy_nn(rows, cols, cost[rows, cols])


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


_MAX_JOINT_EVENTS = 200_000
"""Joint events enumerated per gate cluster at most; a cluster with more falls back to greedy NN."""


def _joint_event_count(gated: np.ndarray) -> int:
    """Number of feasible joint events of a cluster (each detection clutter or one gated track not yet
    used), by dynamic programming over the subsets of used tracks: hand-written so that a cluster whose
    enumeration would be abandoned (:func:`_enumerate_cluster` stops past ``max_events``) is recognised
    without generating its events first (~0.5 s of Python for a full 10 x 6 cluster)."""
    m, n = gated.shape
    masks = np.arange(1 << n)
    ways = np.zeros(1 << n, dtype=np.int64)
    ways[0] = 1
    for i in range(m):
        new = ways.copy()
        for j in np.flatnonzero(gated[i]):
            free = (masks & (1 << int(j))) == 0
            new[masks[free] | (1 << int(j))] += ways[free]
        ways = new
    return int(ways.sum())


def _few_joint_events(gated: np.ndarray) -> bool:
    """Whether :func:`_enumerate_cluster` completes (it gives up past ``_MAX_JOINT_EVENTS + 1`` events): the
    product of ``1 + gated tracks`` over the detections bounds the count; the exact count is computed
    only when the bound is too large."""
    if float(np.prod(1.0 + gated.sum(axis=1))) <= _MAX_JOINT_EVENTS + 1:
        return True
    return _joint_event_count(gated) <= _MAX_JOINT_EVENTS + 1


def _jpda_pairs(n_det: int, n_trk: int, rows: np.ndarray, cols: np.ndarray, log_lik: np.ndarray,
                detection_probability: float, clutter_density: float, max_cluster_tracks: int,
                max_cluster_detections: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """JPDA association probabilities on gated pairs (sorted by detection, then track).

    Returns ``beta_missed`` ``(n_trk,)``, ``beta`` ``(n_pairs,)`` (detection ``rows[i]`` -> track
    ``cols[i]``) and ``fallback`` ``(n_trk,)``: tracks of clusters too large to enumerate (NaN betas).
    Memory is O(pairs + tracks + detections); see :func:`jpda_probabilities` for the model."""
    log_c, log_pd = math.log(clutter_density), math.log(detection_probability)
    log_1pd = math.log1p(-detection_probability)
    # closed form, exact for every track whose gated detections gate no other track
    a_missed = log_c + log_1pd
    a_pair = log_pd + log_lik
    top = np.full(n_trk, a_missed)
    np.maximum.at(top, cols, a_pair)
    e_missed = np.exp(a_missed - top)
    e_pair = np.exp(a_pair - top[cols])
    total = e_missed.copy()
    np.add.at(total, cols, e_pair)
    beta_missed, beta = e_missed / total, e_pair / total[cols]
    fallback = np.zeros(n_trk, dtype=bool)
    n_gated = np.bincount(rows, minlength=n_det)
    shared = n_gated >= 2
    if not shared.any():
        return beta_missed, beta, fallback
    hub = n_gated > max_cluster_tracks
    labels, too_big = _gate_clusters(n_det, n_trk, rows, cols, hub)
    n_labels = too_big.size
    det_label, trk_label = labels[:n_det], labels[n_det:]
    joint = np.zeros(n_labels, dtype=bool)  # clusters where a detection gates two tracks
    joint[det_label[shared & ~hub]] = True  # (a hub is a node of its own here; its tracks are too_big)
    joint &= ~too_big
    small = (joint & (np.bincount(trk_label, minlength=n_labels) <= max_cluster_tracks)
             & (np.bincount(det_label, minlength=n_labels) <= max_cluster_detections))
    too_big |= joint & ~small
    for lab, dets, trks, idx in _clusters(labels, n_det, rows, np.flatnonzero(small)):
        li, lj = np.searchsorted(dets, rows[idx]), np.searchsorted(trks, cols[idx])
        gated = np.zeros((len(dets), len(trks)), dtype=bool)
        gated[li, lj] = True
        sub = None
        if _few_joint_events(gated):
            ll = np.zeros(gated.shape)
            ll[li, lj] = log_lik[idx]
            sub = _enumerate_cluster(ll, gated, log_c, log_pd, log_1pd, max_events=_MAX_JOINT_EVENTS)
        if sub is None:
            too_big[lab] = True
            continue
        beta_missed[trks] = sub[0]
        beta[idx] = sub[1 + li, lj]
    fallback = too_big[trk_label]
    beta_missed[fallback] = np.nan
    beta[fallback[cols]] = np.nan
    return beta_missed, beta, fallback


def _gate_clusters(n_det: int, n_trk: int, rows: np.ndarray, cols: np.ndarray, hub: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Connected components of the gate graph (node ``i < n_det``: detection ``i``; ``n_det + j``: track
    ``j``) as ``labels`` and ``too_big`` per label, where ``hub`` marks detections gating more tracks than a
    cluster may hold.

    Hand-written shortcut for clutter, where nearly every detection is a hub and the full graph is one
    giant cluster: components are computed without the hubs' pairs, and every component touching a hub is
    marked too big (it belongs to the hub's cluster, which has too many tracks; a hub is shared, so that
    cluster is a joint one). Components touching no hub are exactly the gate clusters without hubs."""
    keep = ~hub[rows]
    graph = coo_matrix((np.ones(int(keep.sum())), (rows[keep], n_det + cols[keep])), shape=(n_det + n_trk,) * 2)
    n_labels, labels = connected_components(graph, directed=False)
    too_big = np.zeros(n_labels, dtype=bool)
    too_big[labels[n_det + cols[~keep]]] = True
    return labels, too_big


def _clusters(labels: np.ndarray, n_det: int, rows: np.ndarray, wanted: np.ndarray):
    """For each label in ``wanted`` (clusters with at least one pair): ``(label, detections, tracks, pair
    indices)`` of that gate cluster, each ascending (node ``i < n_det`` is detection ``i``, node
    ``n_det + j`` track ``j``)."""
    if not wanted.size:
        return
    nodes = np.argsort(labels, kind="stable")
    node_lo, node_hi = (np.searchsorted(labels[nodes], wanted, side) for side in ("left", "right"))
    is_wanted = np.zeros(int(labels.max()) + 1, dtype=bool)
    is_wanted[wanted] = True
    sel = np.flatnonzero(is_wanted[labels[rows]])
    n = sel.size
    key = np.sort(labels[rows[sel]].astype(np.int64) * n + np.arange(n))  # by cluster, then pair
    pairs, pair_labels = sel[key % n], key // n
    pair_lo, pair_hi = (np.searchsorted(pair_labels, wanted, side) for side in ("left", "right"))
    for lab, a, b, pa, pb in zip(wanted, node_lo, node_hi, pair_lo, pair_hi):
        members = nodes[a:b]
        yield lab, members[members < n_det], members[members >= n_det] - n_det, pairs[pa:pb]


def jpda_probabilities(gated: np.ndarray, log_lik: np.ndarray, detection_probability: float = 0.8,
                       clutter_density: float = 0.2, max_cluster_tracks: int = 6,
                       max_cluster_detections: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """JPDA association probabilities.

    ``gated`` ``(M, K)`` bool, ``log_lik`` ``(M, K)`` log Gaussian innovation densities. Returns
    ``beta`` ``(M + 1, K)`` (row 0: track missed, row ``1 + i``: detection ``i``; each column sums to 1)
    and ``fallback`` ``(K,)`` bool: tracks of clusters too large to enumerate (their betas are NaN).
    The tracker calls the pair form (:func:`_jpda_pairs`) on its gated pairs; this is its dense view.
    """
    M, K = gated.shape
    rows, cols = np.nonzero(gated)
    beta_missed, beta_pairs, fallback = _jpda_pairs(M, K, rows, cols, log_lik[rows, cols], detection_probability,
                                                    clutter_density, max_cluster_tracks, max_cluster_detections)
    beta = np.zeros((M + 1, K))
    beta[0] = beta_missed
    beta[rows + 1, cols] = beta_pairs
    beta[:, fallback] = np.nan
    return beta, fallback


def _nn_jpda_pairs(n_det: int, beta_missed: np.ndarray, rows: np.ndarray, cols: np.ndarray, beta: np.ndarray,
                   min_probability: float, tracks: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``getMultiNNJPDA`` on the pair form of the betas (see :func:`nn_jpda`); ``tracks``: optional bool
    mask ``(K,)`` of the tracks to consider. Each track's "missed" gets a row of its own, so it never
    competes with another track's."""
    t_missed = np.flatnonzero(beta_missed > min_probability)
    p = np.flatnonzero(beta > min_probability)
    if tracks is not None:
        t_missed = t_missed[tracks[t_missed]]
        p = p[tracks[cols[p]]]
    value = np.concatenate([beta_missed[t_missed], beta[p]])
    grow = np.concatenate([n_det + t_missed, rows[p]])
    gcol = np.concatenate([t_missed, cols[p]])
    # ties: row-major order of the dense view, whose row 0 is "missed"
    tie = np.concatenate([t_missed, (rows[p] + 1) * beta_missed.size + cols[p]])
    k = greedy_matching(grow, gcol, -value, tie)
    k = k[k >= t_missed.size]
    return grow[k], gcol[k]


def nn_jpda(beta: np.ndarray, min_probability: float = 0.1, tracks: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """bayestracking ``getMultiNNJPDA`` (one sensor): repeatedly take the largest ``beta[r, t]`` above
    ``min_probability`` over free tracks ``t`` and rows ``r`` (0 = missed, always available; ``1 + i`` =
    free detection ``i``); the track is then done, with detection ``i`` if ``r > 0``. Returns matched
    ``(detections, tracks)``. ``tracks``: optional subset of columns to consider."""
    M = beta.shape[0] - 1
    mask = None
    if tracks is not None:
        mask = np.zeros(beta.shape[1], dtype=bool)
        mask[np.asarray(tracks, dtype=np.intp)] = True
    rows, cols = np.nonzero(beta[1:] > min_probability)
    return _nn_jpda_pairs(M, beta[0], rows, cols, beta[1:][rows, cols], min_probability, mask)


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


def _pair_mahalanobis(z: np.ndarray, zp: np.ndarray, Si: np.ndarray, rows: np.ndarray, cols: np.ndarray
                      ) -> np.ndarray:
    """``nu' Si nu`` of each pair, ``nu = z[rows] - zp[cols]``, ``Si`` ``(K, 2, 2)`` per track (its symmetric
    part counts); the same operations, in the same order, as the former dense ``(M, K)`` computation."""
    n0 = z[rows, 0] - zp[cols, 0]
    n1 = z[rows, 1] - zp[cols, 1]
    return Si[cols, 0, 0] * n0 * n0 + (Si[:, 0, 1] + Si[:, 1, 0])[cols] * n0 * n1 + Si[cols, 1, 1] * n1 * n1


def _gate_radius(Si: np.ndarray, gate2: float) -> np.ndarray:
    """Euclidean radius ``(K,)`` containing each track's Mahalanobis gate ``nu' Si nu <= gate2``:
    ``sqrt(gate2 / lambda_min)`` of the symmetric part of ``Si`` (inf where it is not positive definite)."""
    a, d = Si[:, 0, 0], Si[:, 1, 1]
    b = 0.5 * (Si[:, 0, 1] + Si[:, 1, 0])
    lam = 0.5 * (a + d) - np.hypot(0.5 * (a - d), b)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.sqrt(gate2 / lam) * _RADIUS_MARGIN
    return np.where(lam > 0, r, np.inf)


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
        self.stats = {"updates": 0, "jpda_fallbacks": 0, "tracks_created": 0, "tracks_deleted": 0,
                      "chains_dropped": 0}

    # ------------------------------------------------------------------ public API
    def add_detections(self, detector: str, t: float, positions: np.ndarray) -> None:
        """Process one message of ``detector``: ``positions`` ``(N, 2)`` metres in the fixed frame (N may be
        0) stamped ``t`` seconds (non-decreasing over all calls)."""
        if detector not in self._obs:
            raise ValueError(f"detector {detector!r} is not configured; configured detectors: "
                             f"{sorted(self._obs)}")
        t = self._check_time(t, "add_detections")
        what = f"add_detections({detector!r}, t={t:g}): positions"
        try:
            z = np.asarray(positions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{what} must be a numeric array of shape (N, 2), got {positions!r:.200}") from None
        if z.size == 0:
            z = z.reshape(0, 2)
        if z.ndim != 2 or z.shape[1] != 2:
            raise ValueError(f"{what} must have shape (N, 2) in metres, got {z.shape}")
        if not np.isfinite(z).all():
            row = int(np.flatnonzero(~np.isfinite(z).all(axis=1))[0])
            raise ValueError(f"{what}: detection {row} is NaN or inf ({z[row].tolist()}); drop missing detections")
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

    @property
    def pending_chains(self) -> int:
        """Number of stored creation chains (at most ``config.max_pending_chains``)."""
        return int(self._sq_n.size)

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

    def _gated_pairs(self, z: np.ndarray, zp: np.ndarray, Si: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(detection, track) pairs inside the Mahalanobis gate, sorted by detection then track, and their
        ``d^2``; only the candidates of :func:`candidate_pairs` are evaluated."""
        if z.shape[0] * zp.shape[0] <= _DENSE_PAIRS:  # no radius needed (the common case: a few people)
            rows, cols = np.divmod(np.arange(z.shape[0] * zp.shape[0], dtype=np.intp), zp.shape[0])
        else:
            rows, cols = candidate_pairs(z, zp, _gate_radius(Si, self._gate2))
        d2 = _pair_mahalanobis(z, zp, Si, rows, cols)
        inside = d2 <= self._gate2
        return rows[inside], cols[inside], d2[inside]

    def _associate(self, algorithm: str, z: np.ndarray, zp: np.ndarray, S: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        Si, det = _inv2(S)
        rows, cols, d2 = self._gated_pairs(z, zp, Si)
        logdet = np.log(det)[cols]
        if algorithm == "NN":
            return _greedy_nn(rows, cols, d2 + logdet)
        cfg = self.config
        log_lik = -0.5 * (d2 + 2.0 * _LOG_2PI + logdet)
        beta_missed, beta, fallback = _jpda_pairs(z.shape[0], zp.shape[0], rows, cols, log_lik,
                                                  cfg.detection_probability, cfg.clutter_density,
                                                  cfg.jpda_max_cluster_tracks, cfg.jpda_max_cluster_detections)
        if not fallback.any():
            return _nn_jpda_pairs(z.shape[0], beta_missed, rows, cols, beta, cfg.jpda_min_probability)
        self.stats["jpda_fallbacks"] += 1
        fb = fallback[cols]
        d_a, t_a = _greedy_nn(rows[fb], cols[fb], (d2 + logdet)[fb])
        d_b, t_b = _nn_jpda_pairs(z.shape[0], beta_missed, rows, cols, beta, cfg.jpda_min_probability, ~fallback)
        return np.concatenate([d_a, d_b]), np.concatenate([t_a, t_b])

    def _prune(self) -> None:
        if not self._ids.size:
            return
        lost = self._P[:, 0, 0] + self._P[:, 2, 2] > self._var_limit
        if lost.any():
            keep = ~lost
            self.stats["tracks_deleted"] += int(lost.sum())
            self._x, self._P, self._tt, self._ids = self._x[keep], self._P[keep], self._tt[keep], self._ids[keep]

    # ------------------------------------------------------------------ track creation
    def _create(self, detector: str, t: float, z: np.ndarray, var: np.ndarray) -> None:
        """Track creation from the unmatched detections ``z`` (module docstring, "Track creation")."""
        seq_size, seq_time = self.config.detector_seq(detector)
        keep = t - self._sq_t1 <= seq_time
        if not keep.all():
            self._drop_chains(keep)
        extended = np.zeros(z.shape[0], dtype=bool)
        if self._sq_n.size:
            best = self._nearest_linked(z, var)
            ext = np.flatnonzero(best >= 0)
            extended[best[ext]] = True
            self._sq_z1[ext] = z[best[ext]]
            self._sq_t1[ext] = t
            self._sq_v1[ext] = var
            self._sq_n[ext] += 1
            self._complete_chains(t, z, var, best, ext, seq_size)
        self._start_chains(t, z[~extended], var)
        self._bound_chains()

    def _nearest_linked(self, z: np.ndarray, var: np.ndarray) -> np.ndarray:
        """For each chain, the index of its nearest linked detection of ``z`` (-1: none). Linked: within the
        Mahalanobis gate under ``R_detection + R_last`` (and ``max_link_distance``); nearest: smallest ``d^2``,
        ties to the lower index. Only the candidate pairs of :func:`candidate_pairs` are evaluated."""
        scale = var + self._sq_v1
        radius = np.sqrt(self._gate2 * scale.max(axis=1)) * _RADIUS_MARGIN
        max_link = self.config.max_link_distance
        if max_link is not None:
            radius = np.minimum(radius, max_link * _RADIUS_MARGIN)
        u, c = candidate_pairs(z, self._sq_z1, radius)
        dz = z[u] - self._sq_z1[c]
        d2 = ((dz * dz) / scale[c]).sum(axis=1)
        link = d2 <= self._gate2
        if max_link is not None:
            link &= np.hypot(dz[:, 0], dz[:, 1]) <= max_link
        u, c, d2 = u[link], c[link], d2[link]
        n_chains = self._sq_n.size
        best_d2 = np.full(n_chains, np.inf)
        np.minimum.at(best_d2, c, d2)
        tie = d2 == best_d2[c]
        best = np.full(n_chains, z.shape[0], dtype=np.intp)
        np.minimum.at(best, c[tie], u[tie])
        best[best == z.shape[0]] = -1
        return best

    def _complete_chains(self, t: float, z: np.ndarray, var: np.ndarray, best: np.ndarray, ext: np.ndarray,
                         seq_size: int) -> None:
        """Chains just extended (``ext``) that reach ``seq_size`` detections over a non-zero time span become
        tracks: one per completing detection (from its lowest-index completed chain), in detection order;
        every chain that detection extended is consumed."""
        span = t - self._sq_t0
        done = ext[(self._sq_n[ext] >= seq_size) & (span[ext] > 0)]
        if not done.size:
            return
        dets, first = np.unique(best[done], return_index=True)
        self._add_tracks(t, z[dets], done[first], span, var)
        self._drop_chains(~np.isin(best, dets))

    def _add_tracks(self, t: float, zi: np.ndarray, k: np.ndarray, span: np.ndarray, var: np.ndarray) -> None:
        """New tracks at ``zi`` ``(m, 2)`` from chains ``k``: velocity (last - first) / span, covariance
        ``init_P`` (raised to the chain's noise when ``init_from_chain_noise``)."""
        m = k.size
        v = (zi - self._sq_z0[k]) / span[k][:, None]
        x = np.stack([zi[:, 0], v[:, 0], zi[:, 1], v[:, 1]], axis=1)
        P0 = np.repeat(self._init_P[None], m, axis=0)
        if self.config.init_from_chain_noise:  # at least the variances implied by the two detections
            for a in (0, 1):
                P0[:, 2 * a, 2 * a] = np.maximum(P0[:, 2 * a, 2 * a], var[a])
                vv = (var[a] + self._sq_v0[k, a]) / span[k] ** 2
                P0[:, 2 * a + 1, 2 * a + 1] = np.maximum(P0[:, 2 * a + 1, 2 * a + 1], vv)
        self._x = np.concatenate([self._x, x])
        self._P = np.concatenate([self._P, P0])
        self._tt = np.concatenate([self._tt, np.full(m, t)])
        self._ids = np.concatenate([self._ids, np.arange(self._next_id, self._next_id + m, dtype=np.int64)])
        self._next_id += m
        self.stats["tracks_created"] += m

    def _start_chains(self, t: float, nz: np.ndarray, var: np.ndarray) -> None:
        """One new chain per detection of ``nz`` (detections that extended no chain)."""
        m = nz.shape[0]
        if not m:
            return
        self._sq_t0 = np.concatenate([self._sq_t0, np.full(m, t)])
        self._sq_t1 = np.concatenate([self._sq_t1, np.full(m, t)])
        self._sq_z0 = np.concatenate([self._sq_z0, nz])
        self._sq_z1 = np.concatenate([self._sq_z1, nz])
        self._sq_v1 = np.concatenate([self._sq_v1, np.broadcast_to(var, (m, 2))])
        self._sq_v0 = np.concatenate([self._sq_v0, np.broadcast_to(var, (m, 2))])
        self._sq_n = np.concatenate([self._sq_n, np.ones(m, dtype=np.int64)])

    def _bound_chains(self) -> None:
        """Keep at most ``max_pending_chains`` chains: the least supported (fewest detections) are dropped
        first, then among equals those with the oldest last detection, then the most recently started."""
        n = self._sq_n.size
        limit = self.config.max_pending_chains
        if n <= limit:
            return
        order = np.lexsort((np.arange(n), -self._sq_t1, -self._sq_n))
        keep = np.zeros(n, dtype=bool)
        keep[order[:limit]] = True
        self.stats["chains_dropped"] += n - limit
        self._drop_chains(keep)

    def _drop_chains(self, keep: np.ndarray) -> None:
        self._sq_t0, self._sq_z0, self._sq_t1 = self._sq_t0[keep], self._sq_z0[keep], self._sq_t1[keep]
        self._sq_z1, self._sq_v1, self._sq_n = self._sq_z1[keep], self._sq_v1[keep], self._sq_n[keep]
        self._sq_v0 = self._sq_v0[keep]
