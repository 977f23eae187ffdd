"""The best any controller could track a joint reference under the seed's limits: an offline bound for the MPC.

Given the whole reference ``r_0..r_T`` (rad, one column per joint) sampled at the control step ``dt``, the start
state ``(q_0, qdot_0)`` and the limits ``|qdot| <= qdot_max``, ``|qddot| <= qddot_max``, :func:`best_tracking`
solves, per joint, the one long-horizon QP

    min  sum_{k >= start} (q_k - r_k)^2
    s.t. q_{k+1} = q_k + dt qdot_k + dt^2/2 u_k,  qdot_{k+1} = qdot_k + dt u_k   (Eq. 18 at the 50 Hz step)
         |qdot_k| <= qdot_max (k = 1..T),  |u_k| <= qddot_max (k = 0..T-1)

over the whole trajectory at once — it knows the reference's future, so no causal controller with the same
limits and the same plant tracks better in the sum of squared joint errors over the same samples (``start``
leaves out a start-up transient, the samples the benchmark's RMS leaves out).

Solved by OSQP (not hand-written) in the sparse formulation: states and accelerations are all variables and
the dynamics are equality rows, so the matrices have O(T) entries. The variables are scaled to one unit of
position (``q``, ``w = dt qdot``, ``a = dt^2 u``, all rad) — the long chain is far better conditioned for ADMM
that way (~2e4 iterations at eps 1e-8 for 2000 steps instead of ~2e5). OSQP's tolerances are absolute and
relative 1e-8 in those units: the limits hold to ~1e-4 relative (``BoundResult.max_violation`` reports it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from hriml.checks import finite_number
from hriml.quiet import fd1_silenced

__all__ = ["BoundResult", "best_tracking"]


@dataclass
class BoundResult:
    """``q``, ``qdot`` (T + 1, J) and ``u`` (T, J) of the best trajectory; ``rms`` the RMS of ``q - r`` over the
    samples ``start..T`` and all joints; ``max_violation`` the largest excess of |qdot| (rad/s) or |u|
    (rad/s^2) over its limit; ``iterations`` OSQP's per joint."""

    q: np.ndarray
    qdot: np.ndarray
    u: np.ndarray
    rms: float
    max_violation: float
    iterations: list[int]


def _problem(T: int, start: int):
    """``(P, A)`` of one joint's QP in the scaled variables ``[q_0..q_T, w_0..w_T, a_0..a_{T-1}]``."""
    nq = T + 1
    n = 2 * nq + T
    weight = np.zeros(n)
    weight[start:nq] = 2.0
    k = np.arange(T)
    # q_{k+1} - q_k - w_k - a_k / 2 = 0 ;  w_{k+1} - w_k - a_k = 0  (Eq. 18 scaled by dt)
    rows = np.r_[np.repeat(k, 4), np.repeat(T + k, 3)]
    cols = np.r_[np.stack([k + 1, k, nq + k, 2 * nq + k], 1).ravel(), np.stack([nq + k + 1, nq + k, 2 * nq + k],
                                                                              1).ravel()]
    vals = np.r_[np.tile([1.0, -1.0, -1.0, -0.5], T), np.tile([1.0, -1.0, -1.0], T)]
    dyn = sp.csc_matrix((vals, (rows, cols)), shape=(2 * T, n))
    return sp.diags(weight, format="csc"), sp.vstack([dyn, sp.identity(n, format="csc")], format="csc")


def best_tracking(reference, q0, qdot0, dt: float = 0.02, qdot_max: float = 1.5, qddot_max: float = 3.0,
                  start: int = 1, eps: float = 1e-8) -> BoundResult:
    """The bound of the module docstring for ``reference`` (T + 1, J) from ``q0``, ``qdot0`` (J,); ``start``:
    the first sample counted (1 = all after the initial state). Raises ``ValueError`` on bad input (an
    infeasible start ``|qdot0| > qdot_max`` included) and ``RuntimeError`` when OSQP does not solve."""
    import osqp  # optional (the [test] extra): the reference QP solver, only for this offline bound

    r = np.asarray(reference, dtype=np.float64)
    if r.ndim != 2 or r.shape[0] < 2 or not np.isfinite(r).all():
        raise ValueError(f"best_tracking: reference must be a finite (T + 1, J) array with T >= 1, got shape "
                         f"{r.shape}" + ("" if r.ndim != 2 or np.isfinite(r).all() else " with non-finite values"))
    T, J = r.shape[0] - 1, r.shape[1]
    q0 = np.asarray(q0, dtype=np.float64).reshape(-1)
    v0 = np.asarray(qdot0, dtype=np.float64).reshape(-1)
    if q0.shape != (J,) or v0.shape != (J,) or not (np.isfinite(q0).all() and np.isfinite(v0).all()):
        raise ValueError(f"best_tracking: q0 and qdot0 must be finite, one value per joint ({J}); got "
                         f"{q0.tolist()}, {v0.tolist()}")
    dt = finite_number("best_tracking: dt", dt, low=0.0, strict=True)
    vmax = finite_number("best_tracking: qdot_max", qdot_max, low=0.0, strict=True)
    amax = finite_number("best_tracking: qddot_max", qddot_max, low=0.0, strict=True)
    if np.abs(v0).max() > vmax:
        raise ValueError(f"best_tracking: qdot0 must be within qdot_max = {vmax}, got {v0.tolist()}")
    if not isinstance(start, (int, np.integer)) or not 0 <= start <= T:
        raise ValueError(f"best_tracking: start must be an integer in [0, {T}], got {start!r}")
    nq = T + 1
    P, A = _problem(T, int(start))
    big = 1e20  # OSQP's "no bound"
    box = np.r_[np.full(nq, big), np.full(nq, vmax * dt), np.full(T, amax * dt * dt)]
    q, w, a, its = np.empty((nq, J)), np.empty((nq, J)), np.empty((T, J)), []
    for j in range(J):
        lo, hi = np.r_[np.zeros(2 * T), -box], np.r_[np.zeros(2 * T), box]
        lo[2 * T], hi[2 * T] = q0[j], q0[j]
        lo[2 * T + nq], hi[2 * T + nq] = v0[j] * dt, v0[j] * dt
        lin = np.zeros(2 * nq + T)
        lin[start:nq] = -2.0 * r[start:, j]
        solver = osqp.OSQP()
        with fd1_silenced():  # OSQP's C code prints polishing notes to fd 1 even when not verbose
            solver.setup(P=P, q=lin, A=A, l=lo, u=hi, eps_abs=eps, eps_rel=eps, polishing=True, verbose=False,
                         max_iter=1_000_000)
            res = solver.solve(raise_error=False)
        if res.info.status != "solved" or res.x is None or not np.isfinite(res.x).all():
            raise RuntimeError(f"best_tracking: OSQP did not solve joint {j}: {res.info.status}")
        q[:, j], w[:, j], a[:, j] = res.x[:nq], res.x[nq:2 * nq], res.x[2 * nq:]
        its.append(int(res.info.iter))
    qdot, u = w / dt, a / (dt * dt)
    viol = max(float(np.abs(qdot).max()) - vmax, float(np.abs(u).max()) - amax, 0.0)
    rms = float(np.sqrt(np.mean((q[start:] - r[start:]) ** 2)))
    return BoundResult(q=q, qdot=qdot, u=u, rms=rms, max_violation=viol, iterations=its)
