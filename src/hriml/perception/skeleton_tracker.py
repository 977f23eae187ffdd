"""Greedy multi-person 3D skeleton tracker of the multi-person 3D pose seed (002, §3.5, Algorithm 2).

Hand-written from the seed's own description (no tracking library): every frame brings an unordered set of
3D skeletons; each inherits the ID of the skeleton it corresponds to best in the previous frame, greedily
in increasing correspondence cost (Eq. 9) while the cost is below ``zeta_min``. Skeletons left unpaired are
matched against the frame before (t-2), then t-3, ... down to t-tau (the search scope); whatever is still
unpaired then gets a new unique ID.

Units: metres (any frame, the same for all frames), so Eq. 9's ``zeta_min = 0.2`` is a mean joint
distance of 20 cm.

Option (off by default, so the default is the seed's algorithm): ``motion_compensation=True`` changes only
the search back over t-2 ... t-tau. A skeleton last seen at t_s = t - L (L >= 2) is compared, by Eq. 9 with
the same ``zeta_min``, with itself moved by its last velocity, ``s^{t_s} + L v``, where ``v`` is the mean
joint displacement per frame of that person over its last few appearances (up to ``velocity_window``
frames). A person who walks on while missed is then looked for where they would be, not where they
vanished. The pairing at t-1 is unchanged (one frame of walking is a few cm).
"""

from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["correspondence_cost", "correspondence_cost_matrix", "mean_joint_distances", "SkeletonTracker"]


def correspondence_cost(a: np.ndarray, b: np.ndarray, alpha_a: np.ndarray, alpha_b: np.ndarray) -> float:
    """Eq. 9: mean Euclidean joint distance between skeletons ``a`` and ``b`` ``(N, 3)`` over the joints
    present in both (``alpha_a``, ``alpha_b`` ``(N,)``: 1/True = present). ``inf`` when no joint is common.
    """
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    wa, wb = np.asarray(alpha_a, dtype=bool), np.asarray(alpha_b, dtype=bool)
    if a.ndim != 2 or a.shape[1] != 3 or b.shape != a.shape:
        raise ValueError(f"correspondence_cost: a and b must both be (N, 3), got {a.shape} and {b.shape}")
    if wa.shape != (a.shape[0],) or wb.shape != (a.shape[0],):
        raise ValueError(f"correspondence_cost: alpha_a, alpha_b must be ({a.shape[0]},), got {wa.shape}, {wb.shape}")
    w = wa & wb
    if not w.any():
        return float("inf")
    return float(np.linalg.norm(a[w] - b[w], axis=-1).mean())  # Eq. 9


def correspondence_cost_matrix(
    A: np.ndarray, B: np.ndarray, alpha_A: np.ndarray, alpha_B: np.ndarray
) -> np.ndarray:
    """Eq. 9 for all pairs: ``A`` ``(Ka, N, 3)``, ``B`` ``(Kb, N, 3)``, presence ``(Ka, N)``, ``(Kb, N)`` ->
    ``(Ka, Kb)`` costs, ``inf`` where a pair has no common joint. Absent joints may hold NaN."""
    A, B = np.asarray(A, dtype=np.float64), np.asarray(B, dtype=np.float64)
    wA, wB = np.asarray(alpha_A, dtype=bool), np.asarray(alpha_B, dtype=bool)
    if A.ndim != 3 or B.ndim != 3 or A.shape[1:] != B.shape[1:] or A.shape[2] != 3:
        raise ValueError(f"correspondence_cost_matrix: A, B must be (Ka, N, 3), (Kb, N, 3), got {A.shape}, {B.shape}")
    if wA.shape != A.shape[:2] or wB.shape != B.shape[:2]:
        raise ValueError(
            f"correspondence_cost_matrix: alpha_A, alpha_B must be {A.shape[:2]}, {B.shape[:2]}, "
            f"got {wA.shape}, {wB.shape}"
        )
    return _cost_matrix(np.where(wA[..., None], A, 0.0), np.where(wB[..., None], B, 0.0), wA, wB)


def mean_joint_distances(A: np.ndarray, B: np.ndarray, present_A: np.ndarray, present_B: np.ndarray) -> np.ndarray:
    """Eq. 9's cost in any dimension: ``A`` ``(Ka, N, D)``, ``B`` ``(Kb, N, D)`` (3D metres, 2D pixels, ...),
    presence ``(Ka, N)``, ``(Kb, N)`` -> ``(Ka, Kb)`` mean joint distance over the joints present in both,
    ``inf`` where a pair shares none. Absent joints may hold NaN. For matching people to ground truth
    (``hriml.training.pose3d_module.match_people``, ``hriml.sim.perception_replay``)."""
    A, B = np.asarray(A, dtype=np.float64), np.asarray(B, dtype=np.float64)
    wA, wB = np.asarray(present_A, dtype=bool), np.asarray(present_B, dtype=bool)
    return _cost_matrix(np.where(wA[..., None], A, 0.0), np.where(wB[..., None], B, 0.0), wA, wB)


def _cost_matrix(A: np.ndarray, B: np.ndarray, wA: np.ndarray, wB: np.ndarray) -> np.ndarray:
    """Eq. 9 all pairs on NaN-free arrays (absent joints zero-filled); no checks (the tracker's hot path)."""
    w = wA[:, None, :] & wB[None, :, :]  # (Ka, Kb, N): alpha_I * alpha_J
    d = np.sqrt(((A[:, None] - B[None]) ** 2).sum(-1))  # (Ka, Kb, N) joint distances
    num = (d * w).sum(-1)
    den = w.sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, num / np.maximum(den, 1), np.inf)


class SkeletonTracker:
    """Greedy 3D skeleton tracker (seed 002, Algorithm 2).

    ``update(skeletons, present)`` takes one frame's unordered skeletons ``(K, N, 3)`` (metres) and returns
    their IDs ``(K,)`` (int64). ``present`` ``(K, N)`` bool is the seed's alpha; ``None`` = the joints with
    finite coordinates (a NaN joint is absent). IDs are 0, 1, 2, ... in order of first appearance and never
    reused. A skeleton with no present joint cannot be compared with anything and gets ``-1`` (no ID); it
    is not kept for later matching. An empty frame (``K = 0``) returns an empty array and still counts as a
    frame of the history (it ages the search scope).

    Parameters: ``zeta_min`` (Eq. 9 threshold, metres; a pair is valid when ``cost < zeta_min``),
    ``tau`` (search scope: frames t-1 ... t-tau are searched), ``n_joints`` (N, 15 for PANOPTIC15),
    ``motion_compensation`` (off = the seed's Algorithm 2; on = in the search over t-2 ... t-tau, compare
    with the lost skeleton moved by its last velocity, see the module docstring), ``velocity_window``
    (frames over which that velocity is measured, >= 1).
    """

    def __init__(self, zeta_min: float = 0.2, tau: int = 30, n_joints: int = 15,
                 motion_compensation: bool = False, velocity_window: int = 5):
        if not (np.isfinite(zeta_min) and zeta_min > 0):
            raise ValueError(f"SkeletonTracker: zeta_min must be a positive number (metres), got {zeta_min!r}")
        if int(tau) != tau or tau < 1:
            raise ValueError(f"SkeletonTracker: tau (search scope in frames) must be an integer >= 1, got {tau!r}")
        if int(n_joints) != n_joints or n_joints < 1:
            raise ValueError(f"SkeletonTracker: n_joints must be an integer >= 1, got {n_joints!r}")
        if int(velocity_window) != velocity_window or velocity_window < 1:
            raise ValueError(f"SkeletonTracker: velocity_window must be an integer >= 1, got {velocity_window!r}")
        self.zeta_min = float(zeta_min)
        self.tau = int(tau)
        self.n_joints = int(n_joints)
        self.motion_compensation = bool(motion_compensation)
        self.velocity_window = int(velocity_window)
        self.reset()

    def reset(self) -> None:
        """Forget the history and restart IDs at 0."""
        # history[-1] is frame t-1; each entry: (zero-filled poses (K,N,3), present (K,N), ids (K,),
        # velocities (K,3) in metres/frame, zeros unless motion_compensation)
        self._history: deque[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=self.tau)
        # motion_compensation only: id -> (frame number, pose, present) of its last appearances
        self._seen: dict[int, deque[tuple[int, np.ndarray, np.ndarray]]] = {}
        self._next_id = 0
        self.n_frames = 0

    def _check(self, skeletons, present) -> tuple[np.ndarray, np.ndarray]:
        X = np.asarray(skeletons, dtype=np.float64)
        N = self.n_joints
        if X.ndim == 2 and X.shape[0] == 0:  # tolerate np.empty((0, 0)) / [] -> empty frame
            X = X.reshape(0, N, 3)
        if X.ndim == 1 and X.size == 0:
            X = X.reshape(0, N, 3)
        if X.ndim != 3 or X.shape[1:] != (N, 3):
            raise ValueError(f"SkeletonTracker.update: skeletons must be (K, {N}, 3), got {X.shape}")
        finite = np.isfinite(X).all(-1)
        if present is None:
            P = finite
        else:
            P = np.asarray(present)
            if P.shape != X.shape[:2]:
                raise ValueError(f"SkeletonTracker.update: present must be (K, N) = {X.shape[:2]}, got {P.shape}")
            P = P.astype(bool)
            if (P & ~finite).any():
                raise ValueError("SkeletonTracker.update: present marks joints whose coordinates are NaN/inf")
        return np.where(P[..., None], X, 0.0), P

    def update(self, skeletons: np.ndarray, present: np.ndarray | None = None) -> np.ndarray:
        """Assign IDs to one frame's skeletons ``(K, N, 3)`` (see the class docstring); returns ``(K,)``."""
        X, P = self._check(skeletons, present)
        K = X.shape[0]
        ids = np.full(K, -1, dtype=np.int64)
        unpaired = P.any(1)  # skeletons with no joint get no ID
        zeta_min = self.zeta_min
        taken: set[int] = set()
        # Algorithm 2: t_s = t-1, t-2, ..., t-tau while some skeleton is unpaired
        for lag, (Xs, Ps, ids_s, Vs) in enumerate(reversed(self._history), start=1):
            if not unpaired.any():
                break
            if len(ids_s) == 0:
                continue
            if self.motion_compensation and lag >= 2:
                Xs = Xs + lag * Vs[:, None, :]  # the lost skeleton moved by its last velocity
            rows = np.flatnonzero(unpaired)
            C = _cost_matrix(X[rows], Xs, P[rows], Ps)  # Eq. 9, (n_unpaired, K_s)
            flat = np.argsort(C, axis=None, kind="stable")
            n_valid = int(np.searchsorted(C.ravel()[flat], zeta_min, side="left"))  # cost < zeta_min
            kb = C.shape[1]
            used_cols: set[int] = set()
            for f in flat[:n_valid].tolist():  # increasing cost: first valid association wins
                r, c = divmod(f, kb)
                i = rows[r]
                if not unpaired[i] or c in used_cols:
                    continue
                pid = int(ids_s[c])
                if pid in taken:  # that person is already claimed in this frame (redundant pair)
                    continue
                ids[i] = pid
                unpaired[i] = False
                used_cols.add(c)
                taken.add(pid)
        # still unpaired after t - tau: new people
        for i in np.flatnonzero(unpaired):
            ids[i] = self._next_id
            self._next_id += 1
        keep = ids >= 0
        Xk, Pk, idk = X[keep], P[keep], ids[keep]
        V = self._velocities(Xk, Pk, idk) if self.motion_compensation else np.zeros((len(idk), 3))
        self._history.append((Xk, Pk, idk, V))
        self.n_frames += 1
        return ids

    def _velocities(self, X: np.ndarray, P: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """Per skeleton: mean displacement per frame of the joints present both now and at its oldest
        appearance within ``velocity_window`` frames (zeros for a new or long-lost person); updates the
        record of appearances and forgets people not seen within ``tau`` frames."""
        t = self.n_frames
        V = np.zeros((len(ids), 3))
        for k, pid in enumerate(ids.tolist()):
            past = self._seen.setdefault(pid, deque())
            while past and t - past[0][0] > self.velocity_window:
                past.popleft()
            if past:
                t0, X0, P0 = past[0]
                w = P[k] & P0
                if w.any():
                    V[k] = (X[k][w] - X0[w]).mean(0) / (t - t0)
            past.append((t, X[k], P[k]))
        for pid in [p for p, past in self._seen.items() if t - past[-1][0] > self.tau]:
            del self._seen[pid]
        return V

    def track(self, frames, presents=None) -> list[np.ndarray]:
        """``update`` over a list of frames; returns the list of ID arrays."""
        if presents is None:
            presents = [None] * len(frames)
        return [self.update(f, p) for f, p in zip(frames, presents)]
