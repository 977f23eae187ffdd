"""Joint-space model predictive control of the seed (§4.2, Eqs. 17-22, Algorithm 3), solved by PANOC inside an
augmented-Lagrangian (ALM) loop, batched over joints with NumPy.

The problem, per joint. The seed's weights are diagonal (``Q = diag(10, 4)`` on ``[q - q_ref, qdot - qdot_ref]``,
``R = 2``), the joints are independent double integrators and the constraints are per joint, so Eq. 19 has no
coupling once the reference is in joint space — as in Fig. 7, where IK turns the end-effector goal into
per-joint errors e_i. (Eq. 19's terminal constraint ``f_kin(q_N) = T_goal`` is the one coupling term; it is
not imposed here: with N = 4 stages it is infeasible for any goal further than a few tenths of a radian.)::

    x = [q, qdot],  u = qddot                                                          (Eq. 17)
    q_{k+1} = q_k + qdot_k ts + 1/2 u_k ts^2,   qdot_{k+1} = qdot_k + u_k ts              (Eq. 18, exact ZOH)
    min_u  L = sum_{k=0}^{N-1} [(x_k - x_ref)' Q (x_k - x_ref) + R u_k^2]
               + (x_N - x_ref)' Q_N (x_N - x_ref),       Q_N = Q                         (Eqs. 19a, 21)
    s.t.   |u_k| <= qddot_max            (U, a box: PANOC's projection, Eq. 20)
           |qdot_k| <= qdot_max, k=1..N  (X, the state constraint: the ALM, Eq. 22 and Algorithm 3)

(The seed prints Eq. 18 with ``1/2 u t_s``; the exact discretisation of Eq. 17 is ``1/2 u t_s^2``.) The
decisions are the N accelerations and the states are eliminated through Eq. 18 (single shooting, as in OpEn),
so ``qdot_{1..N} = qdot_0 + u B'`` is linear in u and the cost is ``1/2 u H u' + p u' + f0`` with one (N, N)
matrix ``H`` shared by all joints.

Solver, written here after
- PANOC: L. Stella, A. Themelis, P. Sopasakis, P. Patrinos, "A simple and efficient algorithm for nonlinear
  model predictive control", IEEE CDC 2017 (and its implementation in OpEn) — the projected-gradient
  (forward-backward) step of Eq. 20 with ``gamma = 0.95 / L``, quasi-Newton directions on the fixed-point
  residual ``r = u - Pi_U(u - gamma grad psi(u))`` and a line search on the forward-backward envelope
  ``phi(u) = psi(u) - grad psi(u)' r + |r|^2 / (2 gamma)`` that blends the quasi-Newton step with the safe
  projected-gradient step. Directions: L-BFGS (``direction="lbfgs"``, the paper's and OpEn's), or the Newton
  direction of the residual map on the current piece of the piecewise-quadratic ``psi`` (``"newton"``; exact
  here because the Hessian of each piece is known; same globalisation, the same fixed points, fewer
  iterations — see ``experiments/mpc/README.md``);
- ALM: P. Sopasakis, E. Fresk, P. Patrinos, "OpEn: Code generation for embedded nonconvex optimization",
  IFAC 2020 (the Rust solver the seed used) — the constraint ``F1(u) = qdot_{1..N}(u) in C`` (a box),
  ``psi(u; y, c) = f(u) + c/2 dist_C(F1(u) + y/c)^2`` (Eq. 22 for a set constraint: equal to
  ``L + y'g + c/2 |g|^2`` up to a term free of u), residual ``g = F1(u) - Pi_C(F1(u) + y/c)``, and the seed's
  Algorithm 3: stop when ``|g|_inf <= tol``; if ``|g|`` fell to 0.75 of its last value ``y <- y + c g``,
  else ``c <- 2 c``.

Every joint (every row of a batch) carries its own multipliers, penalty and convergence flag, so a batch of
rows is exactly a set of independent single-joint problems (``solve_batch``). ``L = |H| + c |B|^2`` is the
Lipschitz constant of ``grad psi``, known in closed form, so PANOC needs no step-size estimation.

Infeasible start: when ``|qdot_0| > qdot_max + ts * qddot_max`` no admissible u brings ``qdot_1`` inside the
limit. That joint's velocity bound at stage k is then relaxed to ``max(qdot_max, |qdot_0| - k ts qddot_max)``
— what braking at full deceleration reaches — so the problem stays feasible and its solution brakes at
``qddot_max`` until the joint is back within the limit. ``MPCSolution.relaxed`` marks such joints and
:meth:`JointMPC.step` warns (``RuntimeWarning``) when it returns their command. Starts with
``qdot_max < |qdot_0| <= qdot_max + ts qddot_max`` need no relaxation (stage 1 is reachable).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hriml.checks import finite_number

__all__ = [
    "MPCConfig",
    "MPCSolution",
    "JointMPC",
    "SolverNotConverged",
    "ClosedLoop",
    "safe_stop",
    "rollout",
    "simulate",
    "horizon_matrices",
]

if hasattr(np, "vecdot"):  # NumPy >= 2.0: one gufunc call per row-wise dot product
    _rowdot = np.vecdot
else:  # pragma: no cover

    def _rowdot(a, b):
        return np.add.reduce(a * b, axis=-1)


@dataclass(frozen=True)
class MPCConfig:
    """Parameters of the seed's joint MPC (§5.5: N = 4, ts = 0.16 s, 1.5 rad/s, 3 rad/s^2, Q = [10, 4], R = 2)
    and of its PANOC + ALM solver.

    ``tol``: the ALM constraint tolerance (Algorithm 3 line 3, ``|g|_inf`` in rad/s). ``opt_tol``: PANOC's
    tolerance on ``|r|_inf / gamma`` (the projected gradient of the inner problem). ``max_inner`` bounds each
    inner PANOC solve, ``max_outer`` the ALM iterations. ``penalty0``: the initial penalty c_0; it is multiplied
    by ``penalty_factor`` (Alg. 3: 2) when ``|g|`` did not fall to ``decrease`` (Alg. 3: 0.75) of its previous
    value, up to ``penalty_max``. c_0 = 1e4 because the constraint sees u only through ``ts``: the ALM
    contracts the multiplier error by about ``1 / (1 + c ts^2 / lambda(H))`` per outer iteration, ~0.02 at
    c = 1e4 but ~0.95 at c = 10 (measured: ~1.2-1.4 outer iterations per warm-started step at 1e4).
    ``direction``: ``"lbfgs"`` (memory ``lbfgs_memory``) or ``"newton"`` (module docstring).
    """

    horizon: int = 4
    ts: float = 0.16
    qdot_max: float = 1.5
    qddot_max: float = 3.0
    Q: tuple[float, float] = (10.0, 4.0)
    R: float = 2.0
    tol: float = 1e-6
    opt_tol: float = 1e-6
    max_outer: int = 30
    max_inner: int = 200
    lbfgs_memory: int = 5
    direction: str = "lbfgs"
    penalty0: float = 1e4
    penalty_factor: float = 2.0
    decrease: float = 0.75
    penalty_max: float = 1e9

    def __post_init__(self):
        for name in ("horizon", "max_outer", "max_inner", "lbfgs_memory"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise ValueError(f"MPCConfig: {name} must be an integer >= 1, got {v!r}")
        for name in ("ts", "qdot_max", "qddot_max", "R", "tol", "opt_tol", "penalty0", "penalty_max"):
            finite_number(f"MPCConfig: {name}", getattr(self, name), low=0.0, strict=True)
        finite_number("MPCConfig: penalty_factor", self.penalty_factor, low=1.0, strict=True)
        d = finite_number("MPCConfig: decrease", self.decrease, low=0.0, strict=True)
        if d >= 1.0:
            raise ValueError(f"MPCConfig: decrease must be in (0, 1), got {self.decrease!r}")
        if self.direction not in ("lbfgs", "newton"):
            raise ValueError(f"MPCConfig: direction must be 'lbfgs' or 'newton', got {self.direction!r}")
        if not isinstance(self.Q, (tuple, list)) or len(self.Q) != 2:
            raise ValueError(f"MPCConfig: Q must be (position weight, velocity weight), got {self.Q!r}")
        for i, w in enumerate(self.Q):
            finite_number(f"MPCConfig: Q[{i}]", w, low=0.0)


@dataclass
class MPCSolution:
    """One MPC solve; arrays have one row per joint (per problem of a batch).

    ``u`` (M, N): the accelerations u_0..u_{N-1} (rad/s^2); ``u0`` (M,): the first, the command; ``cost`` (M,):
    Eq. 21 per joint (stage 0 included); ``max_violation``: the largest violation, over all rows and stages, of
    the velocity bounds by the predicted ``qdot_1..qdot_N`` (rad/s) and of the box on u (rad/s^2);
    ``outer_iters``: ALM iterations; ``inner_iters``: PANOC iterations summed over them (each batched over all
    rows); ``converged``: every row met ``tol`` and ``opt_tol`` within the limits; ``seconds``: wall time of
    the call. ``multipliers`` (M, N) and ``penalty`` (M,) are the ALM state (warm starts), ``relaxed`` (M,)
    marks rows whose start was infeasible (module docstring), ``joint_converged`` (M,) the per-row flags.
    """

    u: np.ndarray
    u0: np.ndarray
    cost: np.ndarray
    max_violation: float
    outer_iters: int
    inner_iters: int
    converged: bool
    seconds: float
    multipliers: np.ndarray = field(repr=False)
    penalty: np.ndarray = field(repr=False)
    relaxed: np.ndarray = field(repr=False)
    joint_converged: np.ndarray = field(repr=False)
    _memory: _LBFGSMemory | None = field(default=None, repr=False)


class SolverNotConverged(RuntimeError):
    """The MPC did not meet its tolerances within the iteration limits; ``.solution`` holds what it reached."""

    def __init__(self, message: str, solution: MPCSolution):
        super().__init__(message)
        self.solution = solution


def horizon_matrices(horizon: int, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)``, each (N, N), of Eq. 18 applied k times: ``q_k = q_0 + k ts qdot_0 + (u A')_k`` and
    ``qdot_k = qdot_0 + (u B')_k`` for k = 1..N and ``u = (u_0..u_{N-1})``."""
    k = np.arange(1, horizon + 1)[:, None]
    j = np.arange(horizon)[None, :]
    below = j < k
    return np.where(below, ts * ts * (k - j - 0.5), 0.0), np.where(below, ts, 0.0)


def rollout(q, qdot, u, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 18 over control sequences, vectorised: ``q``, ``qdot`` shaped (...), ``u`` shaped (..., N).

    Returns ``(q_pred, qdot_pred)``, each (..., N + 1), stage 0 being the given state; ``u_k`` is held over
    ``[k ts, (k + 1) ts)`` (zero-order hold, for which Eq. 18 is the exact solution of Eq. 17).
    """
    q = np.asarray(q, dtype=np.float64)[..., None]
    qdot = np.asarray(qdot, dtype=np.float64)[..., None]
    u = np.asarray(u, dtype=np.float64)
    v = np.concatenate([qdot, qdot + np.cumsum(u * ts, axis=-1)], axis=-1)
    dq = v[..., :-1] * ts + 0.5 * ts * ts * u
    return np.concatenate([q, q + np.cumsum(dq, axis=-1)], axis=-1), v


def safe_stop(qdot, qddot_max: float, dt: float) -> np.ndarray:
    """The fallback command when the MPC cannot be trusted: brake every joint at maximum deceleration.

    Returns the acceleration ``-sign(qdot) min(qddot_max, |qdot| / dt)`` (same shape as ``qdot``): full
    deceleration, reduced in the last period so that the joint stops at ``qdot = 0`` instead of reversing. It
    ignores the position reference. Use it for the period after a :class:`SolverNotConverged`; the next period
    solves again (from the warm start the failed solve left).
    """
    v = np.asarray(qdot, dtype=np.float64)
    if not np.isfinite(v).all():
        raise ValueError(f"safe_stop: qdot must be finite, got {v.tolist()}")
    a = finite_number("safe_stop: qddot_max", qddot_max, low=0.0, strict=True)
    dt = finite_number("safe_stop: dt", dt, low=0.0, strict=True)
    return -np.sign(v) * np.minimum(a, np.abs(v) / dt)


def _vector(what: str, value, n: int | None) -> np.ndarray:
    try:
        x = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"JointMPC: {what} must be a numeric array ({e})") from None
    if x.ndim != 1 or x.shape[0] == 0 or (n is not None and x.shape[0] != n):
        want = f"({n},)" if n is not None else "(M,) with M >= 1"
        raise ValueError(f"JointMPC: {what} must have shape {want}, one value per joint; got {x.shape}")
    if not np.isfinite(x).all():
        i = int(np.flatnonzero(~np.isfinite(x))[0])
        raise ValueError(f"JointMPC: {what}[{i}] is not finite ({x[i]!r})")
    return x


class JointMPC:
    """The seed's joint MPC (§4.2) for ``n_joints`` independent joints, solved by PANOC + ALM (module docstring).

    ``solve`` is stateless (pass ``warm_start``); ``step`` keeps the last solution as its warm start, as the
    50 Hz loop does, and raises :class:`SolverNotConverged` rather than return an unverified command;
    ``solve_batch`` solves any number of independent single-joint problems in one call.
    """

    def __init__(self, config: MPCConfig | None = None, n_joints: int = 6):
        self.config = cfg = config if config is not None else MPCConfig()
        if not isinstance(cfg, MPCConfig):
            raise ValueError(f"JointMPC: config must be an MPCConfig, got {type(config).__name__}")
        if not isinstance(n_joints, (int, np.integer)) or isinstance(n_joints, bool) or n_joints < 1:
            raise ValueError(f"JointMPC: n_joints must be an integer >= 1, got {n_joints!r}")
        self.n_joints = int(n_joints)
        N = cfg.horizon
        self.A, self.B = horizon_matrices(N, cfg.ts)
        qp, qv = float(cfg.Q[0]), float(cfg.Q[1])
        # f(u) = 1/2 u H u' + p u' + f0 per joint, grad f = u H + p
        self.H = 2.0 * (qp * self.A.T @ self.A + qv * self.B.T @ self.B + cfg.R * np.eye(N))
        self._Lf = float(np.linalg.eigvalsh(self.H)[-1])
        self._LB = float(np.linalg.eigvalsh(self.B.T @ self.B)[-1])
        self._pA = 2.0 * qp * self.A  # p = (q_free - q_ref) @ pA + (qdot_0 - qdot_ref) pB
        self._pB = 2.0 * qv * self.B.sum(axis=0)
        self._Bt = np.ascontiguousarray(self.B.T)
        self._kts = cfg.ts * np.arange(1, N + 1)
        # B_A' B_A for every set A of stages whose velocity bound is violated (bit k: stage k + 1)
        self._pow2 = 1 << np.arange(N)
        self._hess_piece = np.stack([self.B.T @ np.diag([float(a >> k & 1) for k in range(N)]) @ self.B
                                     for a in range(1 << N)])
        self._last: MPCSolution | None = None

    # ------------------------------------------------------------------ public API
    def solve(self, q, qdot, q_ref, qdot_ref=None, warm_start=None) -> MPCSolution:
        """Solve the MPC at the state ``(q, qdot)`` (each ``(n_joints,)``, rad and rad/s) toward ``q_ref``
        (rad) and ``qdot_ref`` (rad/s, default 0). ``warm_start``: a previous :class:`MPCSolution` (its u,
        multipliers and L-BFGS memory; ignored if it has another shape) or an ``(n_joints, N)`` control
        sequence."""
        return self._solve_checked(q, qdot, q_ref, qdot_ref, warm_start, self.n_joints)

    def solve_batch(self, q, qdot, q_ref, qdot_ref=None, warm_start=None) -> MPCSolution:
        """:meth:`solve` for ``M`` independent single-joint problems, every input shaped ``(M,)``."""
        return self._solve_checked(q, qdot, q_ref, qdot_ref, warm_start, None)

    def step(self, q, qdot, q_ref, qdot_ref=None) -> np.ndarray:
        """One control period: solve, warm-started from the previous step, and return the first action
        ``u0`` (``(n_joints,)``, rad/s^2).

        Raises :class:`SolverNotConverged` (carrying the solution) when the tolerances were not met within the
        iteration limits — apply :func:`safe_stop` for that period. Warns (``RuntimeWarning``) when a joint
        started beyond its velocity limit; the command then brakes it at full deceleration.
        """
        sol = self.solve(q, qdot, q_ref, qdot_ref, warm_start=self._last)
        self._last = sol
        if not sol.converged:
            bad = np.flatnonzero(~sol.joint_converged).tolist()
            raise SolverNotConverged(
                f"JointMPC: not converged within {self.config.max_outer} outer / {self.config.max_inner} inner "
                f"iterations (joints {bad}, max violation {sol.max_violation:.3g})", sol)
        if sol.relaxed.any():
            warnings.warn(f"JointMPC: joints {np.flatnonzero(sol.relaxed).tolist()} start beyond qdot_max = "
                          f"{self.config.qdot_max} rad/s by more than one stage of braking; their velocity "
                          "bound is relaxed to full braking", RuntimeWarning, stacklevel=2)
        return sol.u0

    @property
    def last_solution(self) -> MPCSolution | None:
        """The solution of the latest :meth:`step` (its warm start for the next one)."""
        return self._last

    def reset(self) -> None:
        """Forget the warm start kept by :meth:`step`."""
        self._last = None

    def objective(self, q, qdot, q_ref, u, qdot_ref=None) -> np.ndarray:
        """Eq. 21 for control sequences ``u`` (M, N) from states ``q``, ``qdot`` (M,), by :func:`rollout`."""
        cfg = self.config
        qs, vs = rollout(q, qdot, u, cfg.ts)
        vr = 0.0 if qdot_ref is None else np.asarray(qdot_ref, dtype=np.float64)[..., None]
        eq = qs - np.asarray(q_ref, dtype=np.float64)[..., None]
        ev = vs - vr
        return cfg.Q[0] * (eq * eq).sum(-1) + cfg.Q[1] * (ev * ev).sum(-1) + cfg.R * (np.asarray(u) ** 2).sum(-1)

    # ------------------------------------------------------------------ internals
    def _solve_checked(self, q, qdot, q_ref, qdot_ref, warm_start, n) -> MPCSolution:
        t0 = time.perf_counter()
        q = _vector("q", q, n)
        M = q.shape[0]
        qdot = _vector("qdot", qdot, M)
        q_ref = _vector("q_ref", q_ref, M)
        qdot_ref = None if qdot_ref is None else _vector("qdot_ref", qdot_ref, M)
        N = self.config.horizon
        u = y = mem = None
        if isinstance(warm_start, MPCSolution):
            if warm_start.u.shape == (M, N):
                u, y, mem = warm_start.u, warm_start.multipliers, warm_start._memory
        elif warm_start is not None:
            u = np.asarray(warm_start, dtype=np.float64)
            if u.shape != (M, N) or not np.isfinite(u).all():
                raise ValueError(f"JointMPC: warm_start must be an MPCSolution or a finite ({M}, {N}) array, "
                                 f"got shape {u.shape}")
        sol = self._solve(q, qdot, q_ref, qdot_ref, u, y, mem)
        sol.seconds = time.perf_counter() - t0
        return sol

    def _solve(self, q0, v0, qr, vr, u, y, mem) -> MPCSolution:
        """Algorithm 3 for every row. The penalty restarts at c_0 each solve (warm starts carry u, y and the
        L-BFGS memory): a penalty that only grows would make every later solve stiffer."""
        cfg = self.config
        M, N = q0.shape[0], cfg.horizon
        amax, vmax, tol = cfg.qddot_max, cfg.qdot_max, cfg.tol
        mx, mn = np.maximum, np.minimum
        # problem data: f(u) = 1/2 u H u' + p u' + f0;  F1(u) = qdot_{1..N} = v0 + u B'
        d0 = q0 - qr
        eq = d0[:, None] + v0[:, None] * self._kts  # free response q_k - q_ref, k = 1..N
        ev = v0 if vr is None else v0 - vr
        p = eq @ self._pA + ev[:, None] * self._pB
        v0c = v0[:, None]
        speed = np.abs(v0)
        relaxed = speed > vmax + cfg.ts * amax
        bnd = np.full((M, N), vmax)
        if relaxed.any():  # infeasible start: relax to full braking (module docstring)
            bnd = mx(bnd, (speed[:, None] - self._kts * amax) * relaxed[:, None])
        lo = -bnd
        u = np.zeros((M, N)) if u is None else mn(mx(u, -amax), amax)
        y = np.zeros((M, N)) if y is None else y
        c = np.full(M, cfg.penalty0)
        if cfg.direction == "newton":
            mem = None
        elif mem is None or mem.S.shape != (cfg.lbfgs_memory, M, N):
            mem = _LBFGSMemory(cfg.lbfgs_memory, M, N)
        else:
            mem = mem.copy()
        done = np.zeros(M, dtype=bool)
        g_prev = np.full(M, np.inf)
        inner_total = outer = 0
        for outer in range(1, cfg.max_outer + 1):  # noqa: B007 (the count is reported after the loop)
            cc = c[:, None]
            yc = y / cc
            gamma = 0.95 / (self._Lf + c * self._LB)
            u, it, ok = _panoc(u, self.H, p, self._Bt, self.B, v0c + yc, bnd, c, gamma, amax, cfg.opt_tol,
                               cfg.max_inner, mem, ~done, self._hess_piece, self._pow2)
            inner_total += it
            F1 = v0c + u @ self._Bt
            z = F1 + yc
            piz = mn(mx(z, lo), bnd)
            gn = np.maximum.reduce(np.abs(F1 - piz), 1)  # Alg. 3: |g|_inf, g = F1(u) - Pi_C(F1(u) + y / c)
            conv = (gn <= tol) & ok
            if done.any():
                conv &= ~done
            if conv.all():
                done = conv
                break
            todo = ~done & ~conv
            better = todo & (gn <= cfg.decrease * g_prev)
            y = np.where(better[:, None], cc * (z - piz), y)  # Alg. 3 line 6: y + c g
            c = np.where(todo & ~better, mn(c * cfg.penalty_factor, cfg.penalty_max), c)  # line 9
            g_prev = np.where(todo, gn, g_prev)
            done = done | conv
            if done.all():
                break
        viol = max(float((np.abs(F1) - bnd).max()), float(np.abs(u).max()) - amax, 0.0)
        f0 = cfg.Q[0] * (_rowdot(eq, eq) + d0 * d0) + cfg.Q[1] * (N + 1) * ev * ev
        cost = _rowdot(u, 0.5 * (u @ self.H) + p) + f0
        return MPCSolution(u=u, u0=u[:, 0].copy(), cost=cost, max_violation=viol, outer_iters=outer,
                           inner_iters=inner_total, converged=bool(done.all()), seconds=0.0, multipliers=y,
                           penalty=c, relaxed=relaxed, joint_converged=done, _memory=mem)


class _LBFGSMemory:
    """The L-BFGS pairs ``(s, y)`` of every row: a ring buffer shared by the rows, ``rho = 0`` marking a slot
    that is empty or rejected for a row. The pairs are kept across ALM iterations and, through warm starts,
    across control steps: they describe the curvature of the residual map, which depends on the penalty ``c``
    (and ``gamma``, a function of c) and on the active sets, not on the multipliers or the state; rows whose
    ``c`` changed are forgotten (OpEn likewise resets L-BFGS when gamma changes)."""

    __slots__ = ("S", "Y", "rho", "h0", "head", "n", "c")

    def __init__(self, memory: int, M: int, N: int):
        self.S = np.zeros((memory, M, N))
        self.Y = np.zeros((memory, M, N))
        self.rho = np.zeros((memory, M))
        self.h0 = np.ones(M)
        self.head = 0
        self.n = 0
        self.c = np.full(M, np.nan)

    def copy(self) -> _LBFGSMemory:
        m = object.__new__(_LBFGSMemory)
        m.S, m.Y, m.rho, m.h0, m.c = self.S.copy(), self.Y.copy(), self.rho.copy(), self.h0.copy(), self.c.copy()
        m.head, m.n = self.head, self.n
        return m

    def use(self, c: np.ndarray) -> None:
        changed = c != self.c
        if changed.any():
            self.rho[:, changed] = 0.0
            self.h0[changed] = 1.0
            self.c = c.copy()


_MAX_BACKTRACK = 10  # halvings of tau before the projected-gradient step (tau = 0)
_SIGMA = 0.5 * 0.05  # FBE decrease: beta (1 - gamma L) / (2 gamma) |r|^2 with beta = 0.5, gamma L = 0.95


def _panoc(u, H, p, Bt, B, w, bnd, c, gamma, amax, tol, max_iter, mem, active, hess_piece, pow2):
    """PANOC (Stella et al. 2017; OpEn) on ``psi(u) = 1/2 u H u' + p u' + c/2 dist_C(u B' + w)^2`` over
    ``|u| <= amax``, row-wise for a batch of independent problems; rows with ``active = False`` stay as they are.

    Each iteration: forward-backward step ``u_bar = Pi_U(u - gamma grad psi(u))`` (Eq. 20), fixed-point residual
    ``r = u - u_bar``, a direction ``d``, and ``u+ = u - (1 - tau) r + tau d`` with the largest ``tau`` in
    1, 1/2, ..., 1/2^9, 0 for which the forward-backward envelope
    ``phi(u) = psi(u) - grad psi(u)' r + |r|^2 / (2 gamma)`` decreases by ``beta (1 - gamma L) / (2 gamma) |r|^2``;
    ``tau = 0`` is the projected-gradient step, which always does (``gamma = 0.95 / L``). Stops when
    ``|r|_inf / gamma <= tol`` (OpEn's criterion).

    Directions: with ``mem`` (an :class:`_LBFGSMemory`), ``d = -H_k r`` by the L-BFGS two-loop recursion on the
    pairs ``s = u+ - u``, ``y = r+ - r`` with the cautious update ``s'y > 1e-12 |s|^2`` (PANOC as published
    and in OpEn). With ``mem = None``, the Newton direction of the residual map on the current piece of psi:
    components where the box is active move onto it (``d_i = -r_i``), the others solve
    ``(grad^2 psi d)_i = -grad psi_i`` with ``grad^2 psi = H + c B_A' B_A`` (``hess_piece[A]``, A the violated
    velocity bounds).

    Returns ``(u_bar, iterations, converged)``: the projected point of the last iterate (inside the box by
    construction), the number of batched iterations, and per row whether it met ``tol``.
    """
    M, N = u.shape
    mx, mn, dot = np.maximum, np.minimum, _rowdot
    absmax = np.maximum.reduce
    lbfgs = mem is not None
    if lbfgs:
        mem.use(c)
        memory = mem.S.shape[0]
        S, Y, RHO = mem.S, mem.Y, mem.rho
    else:
        c3 = c[:, None, None]
        eye = np.eye(N, dtype=bool)
        scale_free = 1.0 / gamma[:, None] - 1.0
    cc = c[:, None]
    gc = gamma[:, None]
    half_c = 0.5 * c
    inv2g = 0.5 / gamma
    lo = -bnd
    sig = _SIGMA * inv2g
    thr = tol * gamma

    def evaluate(u):
        uH = u @ H
        z = u @ Bt + w
        e = z - mn(mx(z, lo), bnd)
        g = uH + p + cc * (e @ B)
        fw = u - gc * g
        r = u - mn(mx(fw, -amax), amax)
        rr = dot(r, r)
        phi = dot(u, 0.5 * uH + p) + half_c * dot(e, e) - dot(g, r) + inv2g * rr
        return r, phi, rr, z, fw

    r, phi, rr, z, fw = evaluate(u)
    act = active & (absmax(np.abs(r), 1) > thr)
    it = 0
    while it < max_iter and act.any():
        it += 1
        ra = r * act[:, None]
        if lbfgs:  # d = -H_k r, two-loop recursion over the stored pairs, newest first
            q = ra.copy()
            head = mem.head
            alphas = []
            for i in range(mem.n):
                k = (head - 1 - i) % memory
                a = RHO[k] * dot(S[k], q)
                q -= a[:, None] * Y[k]
                alphas.append((k, a))
            q *= mem.h0[:, None]
            for k, a in reversed(alphas):
                q += (a - RHO[k] * dot(Y[k], q))[:, None] * S[k]
            d = -q
        else:  # Newton direction of the residual map on the current piece
            free = np.abs(fw) < amax
            hess = H + c3 * hess_piece[((z < lo) | (z > bnd)) @ pow2]
            K = np.where(free[:, :, None], hess, eye)
            d = np.linalg.solve(K, (-ra * (1.0 + free * scale_free))[:, :, None])[:, :, 0]
        # FBE line search: u+ = u - r + tau (r + d), tau = 1, 1/2, ..., then 0 (the projected-gradient step)
        target = phi - sig * (rr * act)
        target += 1e-14 * np.abs(target)
        u_new = u + d
        r_n, phi_n, rr_n, z_n, fw_n = evaluate(u_new)
        ok = phi_n <= target
        if not ok.all():
            step = ra + d
            tau = np.ones(M)
            for ls in range(_MAX_BACKTRACK):
                tau = np.where(ok, tau, 0.0 if ls == _MAX_BACKTRACK - 1 else 0.5 * tau)
                u_new = u - ra + tau[:, None] * step
                r_n, phi_n, rr_n, z_n, fw_n = evaluate(u_new)
                ok = phi_n <= target
                if ok.all():
                    break
        if lbfgs:  # L-BFGS memory, cautious update
            s = u_new - u
            yv = r_n - r
            sy = dot(s, yv)
            good = sy > 1e-12 * dot(s, s)
            if good.any():
                S[head] = s
                Y[head] = yv
                RHO[head] = np.where(good, 1.0 / np.where(good, sy, 1.0), 0.0)
                mem.h0 = np.where(good, sy / np.where(good, dot(yv, yv), 1.0), mem.h0)
                mem.head = (head + 1) % memory
                mem.n = min(mem.n + 1, memory)
        u, r, phi, rr, z, fw = u_new, r_n, phi_n, rr_n, z_n, fw_n
        act &= absmax(np.abs(r), 1) > thr
    conv = absmax(np.abs(r), 1) <= thr
    ub = u - r
    if not active.all():
        conv |= ~active
        ub = np.where(active[:, None], ub, u)
    return ub, it, conv


@dataclass
class ClosedLoop:
    """Time series of :func:`simulate`. ``t`` (T + 1,); ``q``, ``qdot``, ``q_ref`` (T + 1, J) at each ``t``, the
    last row the state at the end; ``u`` (T, J) the acceleration held over each period; ``seconds``,
    ``outer_iters``, ``inner_iters`` (T,) per solve; ``fallback`` (T,) whether :func:`safe_stop` replaced the
    MPC's command in that period."""

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    q_ref: np.ndarray
    u: np.ndarray
    seconds: np.ndarray
    outer_iters: np.ndarray
    inner_iters: np.ndarray
    fallback: np.ndarray


def simulate(mpc: JointMPC, q0, qdot0, q_ref_fn: Callable[[float], np.ndarray] | np.ndarray, duration: float,
             dt: float = 0.02, on_failure: str = "raise") -> ClosedLoop:
    """The closed loop of §5.5: every ``dt`` (50 Hz) read ``(q, qdot)``, solve the MPC warm-started from the
    previous period (:meth:`JointMPC.step`), apply ``u0`` for one period to the exact double integrator
    (Eq. 17: ``q += qdot dt + u dt^2 / 2``, ``qdot += u dt``), repeat.

    ``q_ref_fn(t)`` gives the joint reference (rad) at time ``t`` (s); a constant array is accepted too.
    ``on_failure``: ``"raise"`` lets :class:`SolverNotConverged` propagate; ``"safe_stop"`` applies
    :func:`safe_stop` for that period and records it in ``fallback``. Resets the controller's warm start.
    """
    if on_failure not in ("raise", "safe_stop"):
        raise ValueError(f"simulate: on_failure must be 'raise' or 'safe_stop', got {on_failure!r}")
    duration = finite_number("simulate: duration", duration, low=0.0, strict=True)
    dt = finite_number("simulate: dt", dt, low=0.0, strict=True)
    J = mpc.n_joints
    q = _vector("q0", q0, J).copy()
    v = _vector("qdot0", qdot0, J).copy()
    if callable(q_ref_fn):
        ref_fn = q_ref_fn
    else:
        const = _vector("q_ref", q_ref_fn, J)

        def ref_fn(t):
            return const

    T = max(1, int(round(duration / dt)))
    qs, vs, rs = np.empty((T + 1, J)), np.empty((T + 1, J)), np.empty((T + 1, J))
    us = np.empty((T, J))
    secs, outs, ins = np.empty(T), np.zeros(T, dtype=int), np.zeros(T, dtype=int)
    fb = np.zeros(T, dtype=bool)
    mpc.reset()
    for i in range(T):
        r = np.asarray(ref_fn(i * dt), dtype=np.float64)
        qs[i], vs[i], rs[i] = q, v, r
        try:
            a = mpc.step(q, v, r)
            sol = mpc.last_solution
        except SolverNotConverged as e:
            if on_failure == "raise":
                raise
            sol = e.solution
            a = safe_stop(v, mpc.config.qddot_max, dt)
            fb[i] = True
        secs[i], outs[i], ins[i] = sol.seconds, sol.outer_iters, sol.inner_iters
        us[i] = a
        q = q + v * dt + 0.5 * dt * dt * a
        v = v + a * dt
    qs[T], vs[T], rs[T] = q, v, np.asarray(ref_fn(T * dt), dtype=np.float64)
    return ClosedLoop(t=np.arange(T + 1) * dt, q=qs, qdot=vs, q_ref=rs, u=us, seconds=secs, outer_iters=outs,
                      inner_iters=ins, fallback=fb)
