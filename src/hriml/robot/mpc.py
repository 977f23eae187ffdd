"""Joint-space model predictive control of the seed (§4.2, Eqs. 17-22, Algorithm 3), solved by PANOC inside an
augmented-Lagrangian (ALM) loop, batched over joints with NumPy.

The problem, per joint. The seed's weights are diagonal (``Q = diag(10, 4)`` on ``[q - q_ref, qdot - qdot_ref]``,
``R = 2``), the joints are independent double integrators and the constraints are per joint, so Eq. 19 has no
coupling once the reference is in joint space — as in Fig. 7, where IK turns the end-effector goal into
per-joint errors e_i. (Eq. 19's terminal constraint ``f_kin(q_N) = T_goal`` becomes ``q_N = q_ref,N`` per joint
once IK has run. The seed preset does not impose it — with N = 4 stages of 0.16 s it is infeasible from rest
for any goal further than ~0.6 rad; the tracking presets add it, "Terminal constraint" below.)::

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

Presets (:data:`PRESETS`, :func:`preset`, ``MPCConfig.from_name``, ``JointMPC("tracking")``). ``"seed"`` is
``MPCConfig()``, §5.5 as printed, unchanged bit for bit by every option below (all default off).
``"tracking"`` combines the options that make the loop follow a moving reference (issue 17): a long horizon
of 20 ms stages (one per control period, so a preview of the reference lines up with the stages) with move
blocking, retuned Q, R, the ramp reference for point references, and the ``"ssn"`` inner solver; its structure
and weights were chosen on tuning references only (``hriml-bench mpc-tracking``, ``experiments/mpc/README.md``,
where the terminal cost came out as no help at this horizon). ``"tracking_hard"`` is the same with the hard
terminal constraint (and the default ``terminal_weight`` as its fallback's cost).

Terminal constraint (``terminal``): ``"none"`` (the seed); ``"soft"``: the terminal cost
``terminal_weight (q_N - r_N)^2`` added to l_N (Eq. 19's constraint as a penalty; ``Q_N``, default Q, is
l_N's own weight); ``"hard"``: the equality ``q_N = r_N`` as one more ALM row ``F(u) = q_N(u) - r_N in {0}``
(Algorithm 3 treats it like the velocity rows), on top of the soft cost (which is zero wherever the equality
holds). Before each solve the interval of ``q_N`` that admissible moves reach is computed in closed form
(:meth:`JointMPC.terminal_reach`); where ``r_N`` is outside it (or within 1e-6 rad of its edge) no admissible
move sequence satisfies the equality, and that joint is solved with the soft terminal cost alone: the
documented fallback, the soft preset's own solution. ``MPCSolution.terminal_infeasible`` flags such joints on
every solve, and :meth:`JointMPC.step` warns (``RuntimeWarning``, naming the preset, the joints and the state)
once per controller (again after :meth:`JointMPC.reset`).

Move blocking (``blocks``): the N stage accelerations are ``u E'`` for ``n_moves = len(blocks)`` decisions,
each held over a block of consecutive stages (:func:`block_matrix`). Within a block qdot is linear in k, so the
velocity bound holds at every stage iff it holds at the block's two ends: the ALM's velocity rows are the block
ends (every stage without blocking, the seed). Long horizons then cost few decisions and rows.

References: a point ``q_ref`` (M,) is held over the horizon (``reference="hold"``, the seed's ``x_ref``) or
extrapolated at ``qdot_ref`` (``"ramp"``: ``r_k = q_ref + k ts qdot_ref``); a trajectory (M, N + 1) at the
stage times — a preview, e.g. a forecast of the wrist — is used as given, whatever ``reference`` says.

Inner solver (``inner``): ``"panoc"`` (the seed's, above) or ``"ssn"``, for the stiff problems of long
horizons with a large Q / R (condition numbers of H ~1e5-1e6: PANOC's projected-gradient fallback crawls and
its Newton direction's line search keeps failing where many box components change at once). With ``"ssn"`` the
box on u becomes ALM rows as well, and the same Algorithm 3 runs with an unconstrained inner problem minimised
by semismooth Newton with an exact line search on the piecewise quadratic (QPALM's inner method: B. Hermans,
A. Themelis, P. Patrinos, Math. Prog. Comp. 2022). Before the ALM, the active set of the warm start (the signs
of its multipliers) is tried directly: the KKT system on that set (``G_A H^-1 G_A'``, precomputed ``H^-1``)
gives the optimum exactly when every row holds and every multiplier has the right sign; up to
``_KKT_TRIES`` primal-dual active-set corrections follow (violated rows join, wrong-signed ones leave), and only
the joints still unsolved run the ALM, whose result is then solved exactly on its active set the same way
(OSQP's polishing). Most 50 Hz steps end at the first or second KKT solve (``outer_iters`` 0). Both inner
solvers reach the same optimum (``tests/test_mpc_tracking.py``); the applied u is clipped to the box exactly.
"""

from __future__ import annotations

import dataclasses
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
    "block_matrix",
    "PRESETS",
    "preset",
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

    The tracking options, all off by default (the seed), are in the module docstring: ``Q_N`` (l_N's weights,
    default Q), ``terminal`` (``"none"`` / ``"soft"`` / ``"hard"``) and ``terminal_weight``, ``blocks`` (move
    blocking: stage counts adding up to ``horizon``), ``reference`` (``"hold"`` / ``"ramp"``) and ``inner``
    (``"panoc"`` / ``"ssn"``).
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
    Q_N: tuple[float, float] | None = None
    terminal: str = "none"
    terminal_weight: float = 1e3
    blocks: tuple[int, ...] | None = None
    reference: str = "hold"
    inner: str = "panoc"

    @classmethod
    def from_name(cls, name: str) -> MPCConfig:
        """The named preset (:func:`preset`)."""
        return preset(name)

    @property
    def preset_name(self) -> str | None:
        """The name of the preset this config equals (:data:`PRESETS`), else ``None``."""
        return next((k for k, v in PRESETS.items() if v == self), None)

    @property
    def n_moves(self) -> int:
        """The number of decisions per joint: one per block of stages (``blocks``), else one per stage."""
        return self.horizon if self.blocks is None else len(self.blocks)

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
        self._check_tracking_fields()

    def _check_tracking_fields(self):
        if self.Q_N is not None:
            if not isinstance(self.Q_N, (tuple, list)) or len(self.Q_N) != 2:
                raise ValueError(f"MPCConfig: Q_N must be None or (position weight, velocity weight), got {self.Q_N!r}")
            for i, w in enumerate(self.Q_N):
                finite_number(f"MPCConfig: Q_N[{i}]", w, low=0.0)
        if self.terminal not in ("none", "soft", "hard"):
            raise ValueError(f"MPCConfig: terminal must be 'none', 'soft' or 'hard', got {self.terminal!r}")
        finite_number("MPCConfig: terminal_weight", self.terminal_weight, low=0.0)
        if self.inner not in ("panoc", "ssn"):
            raise ValueError(f"MPCConfig: inner must be 'panoc' or 'ssn', got {self.inner!r}")
        if self.reference not in ("hold", "ramp"):
            raise ValueError(f"MPCConfig: reference must be 'hold' or 'ramp', got {self.reference!r}")
        if self.blocks is not None:
            b = self.blocks
            if (not isinstance(b, (tuple, list)) or not b or any(not isinstance(n, (int, np.integer))
                                                               or isinstance(n, bool) or n < 1 for n in b)):
                raise ValueError(f"MPCConfig: blocks must be None or a tuple of integers >= 1, got {b!r}")
            if sum(b) != self.horizon:
                raise ValueError(f"MPCConfig: blocks must add up to horizon = {self.horizon}, got {b!r} "
                                 f"(sum {sum(b)})")


#: The named configurations (module docstring, "Presets"): ``preset(name)`` / ``MPCConfig.from_name(name)``.
PRESETS: dict[str, MPCConfig] = {
    "seed": MPCConfig(),
    # chosen by hriml-bench mpc-tracking's tuning on seeds 100-104 (experiments/mpc/tuning.md), never the test seeds
    "tracking": MPCConfig(horizon=75, ts=0.02, blocks=(1, 1, 1, 2, 3, 4, 6, 8, 12, 16, 21), Q=(1000.0, 0.1),
                          R=1e-3, terminal="none", reference="ramp", inner="ssn", penalty0=1e6),
}
PRESETS["tracking_hard"] = dataclasses.replace(PRESETS["tracking"], terminal="hard")


def preset(name: str) -> MPCConfig:
    """The :class:`MPCConfig` of a named preset: ``"seed"`` (§5.5 as printed, the default) or ``"tracking"``
    / ``"tracking_hard"`` (module docstring, "Presets")."""
    if name not in PRESETS:
        raise ValueError(f"hriml.robot.mpc.preset: unknown preset {name!r}; expected one of {sorted(PRESETS)}")
    return PRESETS[name]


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
    ``u`` has one column per move (``config.n_moves``: fewer than N with move blocking). ``terminal_infeasible``
    (M,): with ``terminal="hard"``, the rows whose terminal equality was out of reach and were solved with the
    soft terminal cost instead (module docstring, "Terminal constraint"); ``None`` for the other modes. With
    ``inner="ssn"`` the multipliers have a column per box row too, and ``outer_iters`` is 0 when the KKT
    solves on the warm start's active set already gave the optimum.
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
    terminal_infeasible: np.ndarray | None = field(default=None, repr=False)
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


def block_matrix(horizon: int, blocks: tuple[int, ...] | None) -> np.ndarray:
    """``E`` (N, n_moves): stage k's acceleration is ``(u_blocks E')_k`` — move blocking holds one decision over
    each block of consecutive stages (``blocks`` their lengths); ``None``: the identity (one move per stage)."""
    if blocks is None:
        return np.eye(horizon)
    return np.repeat(np.eye(len(blocks)), blocks, axis=0)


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


def _reference(what: str, value, M: int, N: int, like: np.ndarray | None = None) -> np.ndarray:
    """A point reference (M,) or a trajectory over the stages 0..N, (M, N + 1); ``qdot_ref`` (``like`` the
    checked ``q_ref``) is a point or a trajectory with ``q_ref``'s shape."""
    try:
        x = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"JointMPC: {what} must be a numeric array ({e})") from None
    if x.ndim == 2:
        if x.shape != (M, N + 1) or (like is not None and like.ndim != 2):
            want = f"({M}, {N + 1}) (stages 0..N)" if like is None or like.ndim == 2 else f"({M},) like q_ref"
            raise ValueError(f"JointMPC: {what} must have shape ({M},) or {want}; got {x.shape}")
        if not np.isfinite(x).all():
            i, k = (int(v[0]) for v in np.nonzero(~np.isfinite(x)))
            raise ValueError(f"JointMPC: {what}[{i}, {k}] is not finite ({x[i, k]!r})")
        return x
    return _vector(what, x, M)


class JointMPC:
    """The seed's joint MPC (§4.2) for ``n_joints`` independent joints, solved by PANOC + ALM (module docstring).

    ``solve`` is stateless (pass ``warm_start``); ``step`` keeps the last solution as its warm start, as the
    50 Hz loop does, and raises :class:`SolverNotConverged` rather than return an unverified command;
    ``solve_batch`` solves any number of independent single-joint problems in one call.
    """

    def __init__(self, config: MPCConfig | str | None = None, n_joints: int = 6):
        self.config = cfg = preset(config) if isinstance(config, str) else (
            config if config is not None else MPCConfig())
        if not isinstance(cfg, MPCConfig):
            raise ValueError(f"JointMPC: config must be an MPCConfig, got {type(config).__name__}")
        if not isinstance(n_joints, (int, np.integer)) or isinstance(n_joints, bool) or n_joints < 1:
            raise ValueError(f"JointMPC: n_joints must be an integer >= 1, got {n_joints!r}")
        self.n_joints = int(n_joints)
        N = cfg.horizon
        self.E = block_matrix(N, cfg.blocks)  # move blocking: u_stages = u E'
        A0, B0 = horizon_matrices(N, cfg.ts)
        self.A, self.B = A0 @ self.E, B0 @ self.E  # q_k, qdot_k (k = 1..N) as functions of the moves
        wq, wv = self._stage_weights()
        # f(u) = 1/2 u H u' + p u' + f0 per joint, grad f = u H + p (Eq. 21 with Q_N and the terminal cost)
        self.H = 2.0 * ((self.A.T * wq) @ self.A + (self.B.T * wv) @ self.B + cfg.R * (self.E.T @ self.E))
        self._Lf = float(np.linalg.eigvalsh(self.H)[-1])
        # the ALM's constraint rows F(u) = off + u G': qdot at the end of every block (qdot_1..qdot_N without
        # blocking; within a block qdot is linear in k, so its bound holds at every stage iff it holds at the
        # block's ends), and q_N with the hard terminal (Eq. 19)
        self._ends = np.cumsum(cfg.blocks or (1,) * N) - 1
        Gv = self.B[self._ends]
        G = np.vstack([Gv, self.A[-1:]]) if cfg.terminal == "hard" else Gv
        self._G, self._Gt = G, np.ascontiguousarray(G.T)
        nm = cfg.n_moves
        # inner="ssn": the box |u| <= qddot_max is ALM rows too (below G's), the inner problem unconstrained
        self._Gs = np.vstack([G, np.eye(nm)]) if cfg.inner == "ssn" else None
        self._Gst = None if self._Gs is None else np.ascontiguousarray(self._Gs.T)
        self._n_rows = G.shape[0] + (nm if cfg.inner == "ssn" else 0)  # the multipliers' columns
        if self._Gs is not None:  # the KKT solves of inner="ssn" (_kkt): H^-1 G' and G H^-1 G', once
            self._HinvGt = np.linalg.solve(self.H, self._Gst)
            self._S = self._Gs @ self._HinvGt
            self._Hinv = np.linalg.inv(self.H)
            self._kkt_reg = 1e-12 * float(self._S.diagonal().max())
            self._GsHinv = self._Gs @ self._Hinv
        self._LB = float(np.linalg.eigvalsh(G.T @ G)[-1])
        self._wq, self._wv = wq, wv
        # uniform weights (the seed: no Q_N, no terminal cost): the seed's own expressions, bit for bit
        self._uniform = bool((wq == wq[0]).all() and (wv == wv[0]).all())
        self._pA = (2.0 * wq)[:, None] * self.A  # p = (q_free - q_ref) @ pA + (qdot_0 - qdot_ref) @ pBm
        self._pBm = (2.0 * wv)[:, None] * self.B
        self._pB = 2.0 * wv[0] * self.B.sum(axis=0) if self._uniform else self._pBm.sum(axis=0)
        self._kts = cfg.ts * np.arange(1, N + 1)
        # G_A' G_A for every set A of violated constraint rows (bit k: row k), when there are few rows
        nc = G.shape[0]
        self._pow2 = 1 << np.arange(nc)
        self._hess_piece = (np.stack([G.T @ np.diag([float(a >> k & 1) for k in range(nc)]) @ G
                                      for a in range(1 << nc)]) if nc <= _MAX_PIECE_ROWS else None)
        self._warned_terminal = False
        self._last: MPCSolution | None = None

    # ------------------------------------------------------------------ public API
    def solve(self, q, qdot, q_ref, qdot_ref=None, warm_start=None) -> MPCSolution:
        """Solve the MPC at the state ``(q, qdot)`` (each ``(n_joints,)``, rad and rad/s) toward ``q_ref``
        (rad) and ``qdot_ref`` (rad/s, default 0): points ``(n_joints,)`` (held or ramped over the horizon,
        ``MPCConfig.reference``) or trajectories ``(n_joints, N + 1)`` at the stage times 0, ts, ..., N ts
        (a preview of the reference). ``warm_start``: a previous :class:`MPCSolution` (its u, multipliers and
        L-BFGS memory; ignored if it has another shape) or an ``(n_joints, n_moves)`` move sequence."""
        return self._solve_checked(q, qdot, q_ref, qdot_ref, warm_start, self.n_joints)

    def solve_batch(self, q, qdot, q_ref, qdot_ref=None, warm_start=None) -> MPCSolution:
        """:meth:`solve` for ``M`` independent single-joint problems, every input shaped ``(M,)``."""
        return self._solve_checked(q, qdot, q_ref, qdot_ref, warm_start, None)

    def step(self, q, qdot, q_ref, qdot_ref=None) -> np.ndarray:
        """One control period: solve, warm-started from the previous step, and return the first action
        ``u0`` (``(n_joints,)``, rad/s^2).

        Raises :class:`SolverNotConverged` (carrying the solution) when the tolerances were not met within the
        iteration limits — apply :func:`safe_stop` for that period. Warns (``RuntimeWarning``) when a joint
        started beyond its velocity limit; the command then brakes it at full deceleration. With
        ``terminal="hard"``, warns once per controller (until :meth:`reset`) when the terminal equality is out of
        reach for some joint; those joints are solved with the soft terminal cost (module docstring).
        """
        sol = self.solve(q, qdot, q_ref, qdot_ref, warm_start=self._last)
        self._last = sol
        if sol.terminal_infeasible is not None and sol.terminal_infeasible.any() and not self._warned_terminal:
            self._warned_terminal = True
            self._warn_terminal(sol, q, qdot)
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

    def _warn_terminal(self, sol: MPCSolution, q, qdot) -> None:
        cfg = self.config
        bad = np.flatnonzero(sol.terminal_infeasible)
        name = cfg.preset_name
        who = f"preset {name!r}" if name else "a custom MPCConfig"
        warnings.warn(
            f"JointMPC ({who}, terminal='hard'): the terminal constraint of Eq. 19 (q_N = q_ref_N after "
            f"{cfg.horizon * cfg.ts:g} s) is out of reach for joints {bad.tolist()} from the state "
            f"q = {np.round(np.asarray(q, float)[bad], 4).tolist()} rad, qdot = "
            f"{np.round(np.asarray(qdot, float)[bad], 4).tolist()} rad/s under the limits; those joints use "
            f"the soft terminal cost (terminal_weight = {cfg.terminal_weight:g}) instead. Warned once per "
            "controller; every solve flags such joints in MPCSolution.terminal_infeasible", RuntimeWarning,
            stacklevel=3)

    @property
    def last_solution(self) -> MPCSolution | None:
        """The solution of the latest :meth:`step` (its warm start for the next one)."""
        return self._last

    def reset(self) -> None:
        """Forget the warm start kept by :meth:`step` (and re-arm the once-only terminal warning)."""
        self._last = None
        self._warned_terminal = False

    def objective(self, q, qdot, q_ref, u, qdot_ref=None) -> np.ndarray:
        """Eq. 21 (with Q_N and the terminal cost of the config) for move sequences ``u`` (M, n_moves) from
        states ``q``, ``qdot`` (M,), by :func:`rollout` of the stage accelerations ``u E'``; ``q_ref`` /
        ``qdot_ref`` as in :meth:`solve` (points or (M, N + 1) trajectories, :meth:`stage_references`)."""
        cfg = self.config
        ustage = np.asarray(u, dtype=np.float64) @ self.E.T
        qs, vs = rollout(q, qdot, ustage, cfg.ts)
        r, rd = self.stage_references(q_ref, qdot_ref)
        eq, ev = qs - r, vs - rd
        if self._uniform:  # the seed's expression (bit for bit)
            return cfg.Q[0] * (eq * eq).sum(-1) + cfg.Q[1] * (ev * ev).sum(-1) + cfg.R * (ustage**2).sum(-1)
        wq, wv = np.r_[cfg.Q[0], self._wq], np.r_[cfg.Q[1], self._wv]
        return (eq * eq * wq).sum(-1) + (ev * ev * wv).sum(-1) + cfg.R * (ustage**2).sum(-1)

    # ------------------------------------------------------------------ internals
    def _stage_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """Weights of (q_k - r_k)^2 and (qdot_k - rdot_k)^2 for k = 1..N: Q, the last Q_N (Eq. 19's l_N), plus
        the terminal cost ``terminal_weight`` on q_N with ``terminal`` "soft" or "hard" (zero on the hard
        problem's feasible set, the fallback's cost where the equality is out of reach)."""
        cfg = self.config
        N = cfg.horizon
        wq, wv = np.full(N, float(cfg.Q[0])), np.full(N, float(cfg.Q[1]))
        if cfg.Q_N is not None:
            wq[-1], wv[-1] = cfg.Q_N
        if cfg.terminal != "none":
            wq[-1] += cfg.terminal_weight
        return wq, wv

    def stage_references(self, q_ref, qdot_ref=None) -> tuple[np.ndarray, np.ndarray]:
        """``(r, rdot)``, each (M, N + 1): the reference of stages 0..N that the cost compares with. A point
        reference (M,) is held over the horizon (``reference="hold"``, the seed) or extrapolated at
        ``qdot_ref`` (``"ramp"``: ``r_k = q_ref + k ts qdot_ref``); an (M, N + 1) trajectory is used as given,
        with ``qdot_ref`` (M,) held or (M, N + 1) as given (default 0)."""
        q_ref = np.asarray(q_ref, dtype=np.float64)
        N = self.config.horizon
        vr = np.zeros(q_ref.shape[:1]) if qdot_ref is None else np.asarray(qdot_ref, dtype=np.float64)
        if q_ref.ndim == 2:
            return q_ref, np.broadcast_to(vr if vr.ndim == 2 else vr[:, None], q_ref.shape)
        k = np.arange(N + 1) * self.config.ts
        ramp = vr[..., None] * k if self.config.reference == "ramp" else 0.0 * k
        return q_ref[..., None] + ramp, np.broadcast_to(vr[..., None], q_ref.shape + (N + 1,))

    def terminal_reach(self, qdot, bound=None) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``, each (M,): the interval of ``q_N - q_free_N`` (``q_free_N = q_0 + N ts qdot_0``) that
        some admissible move sequence reaches from ``qdot`` (M,): |u| <= qddot_max and the velocity bounds of
        the solver's rows, ``|qdot_k| <= bound[:, k - 1]`` at the last stage k of every block (``bound`` (M, N),
        default qdot_max at every stage). Greedy and exact: q_N - q_free_N grows with every block-end velocity
        (a block of n stages moves ``n ts (qdot_start + qdot_end) / 2`` beyond the free response's share), and
        accelerating each block as hard as the box and its end's bound allow maximises every block-end velocity
        (the largest reachable end velocity of a block grows with its start); the lower end mirrors it."""
        cfg = self.config
        v0 = np.asarray(qdot, dtype=np.float64)
        bnd = (np.full((v0.shape[0], cfg.horizon), cfg.qdot_max) if bound is None
               else np.asarray(bound, dtype=np.float64))[:, self._ends]
        blocks = cfg.blocks or (1,) * cfg.horizon
        up = np.empty((2, v0.shape[0], len(blocks)))
        for side, v in enumerate((v0.copy(), -v0)):  # the lower end: the upper end of the mirrored problem
            for b, n in enumerate(blocks):
                ub = np.minimum(cfg.qddot_max, (bnd[:, b] - v) / (n * cfg.ts))
                up[side, :, b] = ub
                v = v + n * cfg.ts * ub
        a = self.A[-1]
        return -(up[1] @ a), up[0] @ a

    def _solve_checked(self, q, qdot, q_ref, qdot_ref, warm_start, n) -> MPCSolution:
        t0 = time.perf_counter()
        q = _vector("q", q, n)
        M = q.shape[0]
        qdot = _vector("qdot", qdot, M)
        N, nm = self.config.horizon, self.config.n_moves
        q_ref = _reference("q_ref", q_ref, M, N)
        qdot_ref = None if qdot_ref is None else _reference("qdot_ref", qdot_ref, M, N, like=q_ref)
        u = y = mem = None
        if isinstance(warm_start, MPCSolution):
            if warm_start.u.shape == (M, nm) and warm_start.multipliers.shape == (M, self._n_rows):
                u, y, mem = warm_start.u, warm_start.multipliers, warm_start._memory
        elif warm_start is not None:
            u = np.asarray(warm_start, dtype=np.float64)
            if u.shape != (M, nm) or not np.isfinite(u).all():
                raise ValueError(f"JointMPC: warm_start must be an MPCSolution or a finite ({M}, {nm}) array, "
                                 f"got shape {u.shape}")
        sol = self._solve(q, qdot, q_ref, qdot_ref, u, y, mem)
        sol.seconds = time.perf_counter() - t0
        return sol

    def _linear_term(self, q0, v0, qr, vr):
        """``(p, f0, eq)`` of f(u) = 1/2 u H u' + p u' + f0, and the free response errors ``eq`` (M, N) of
        q_k - r_k (k = 1..N), for the references of :meth:`stage_references`."""
        cfg = self.config
        wq, wv = self._wq, self._wv
        if qr.ndim == 1:  # a point reference: held (the seed) or extrapolated at qdot_ref ("ramp")
            d0 = q0 - qr
            ev = v0 if vr is None else v0 - vr
            eq = d0[:, None] + (ev if cfg.reference == "ramp" else v0)[:, None] * self._kts
            p = eq @ self._pA + ev[:, None] * self._pB
            if self._uniform:  # the seed's expression (bit for bit)
                f0 = cfg.Q[0] * (_rowdot(eq, eq) + d0 * d0) + cfg.Q[1] * (cfg.horizon + 1) * ev * ev
            else:
                f0 = _rowdot(eq * wq, eq) + cfg.Q[0] * d0 * d0 + (wv.sum() + cfg.Q[1]) * ev * ev
            return p, f0, eq
        # a trajectory over stages 0..N; qdot_ref a point (held) or a trajectory
        d0 = q0 - qr[:, 0]
        eq = q0[:, None] - qr[:, 1:] + v0[:, None] * self._kts
        vrk = 0.0 if vr is None else (vr if vr.ndim == 2 else vr[:, None])
        evk = np.broadcast_to(v0[:, None] - vrk, qr.shape)
        p = eq @ self._pA + evk[:, 1:] @ self._pBm
        f0 = (_rowdot(eq * wq, eq) + cfg.Q[0] * d0 * d0 + _rowdot(evk[:, 1:] * wv, evk[:, 1:])
              + cfg.Q[1] * evk[:, 0] ** 2)
        return p, f0, eq

    def _bounds(self, v0, eq):
        """``(off, lo, hi, relaxed, infeasible)``: the ALM's rows ``F(u) = off + u G'`` in ``[lo, hi]`` — the
        velocity bounds at the block ends (relaxed to full braking after an infeasible start) and, with
        ``terminal="hard"``, ``q_N = r_N`` where it is reachable, unbounded (the soft cost alone) where it is
        not."""
        cfg = self.config
        M, N = v0.shape[0], cfg.horizon
        speed = np.abs(v0)
        relaxed = speed > cfg.qdot_max + cfg.ts * cfg.qddot_max
        bnd = np.full((M, N), cfg.qdot_max)
        if relaxed.any():  # infeasible start: relax to full braking (module docstring)
            bnd = np.maximum(bnd, (speed[:, None] - self._kts * cfg.qddot_max) * relaxed[:, None])
        if cfg.terminal != "hard":
            if cfg.blocks is not None:
                bnd = bnd[:, self._ends]
            return v0[:, None], -bnd, bnd, relaxed, None
        r_lo, r_hi = self.terminal_reach(v0, bnd)
        need = -eq[:, -1]  # q_N - q_free_N that puts q_N on r_N
        infeasible = (need < r_lo + _REACH_MARGIN) | (need > r_hi - _REACH_MARGIN)
        t_lo = np.where(infeasible, -np.inf, 0.0)[:, None]
        bnd = bnd[:, self._ends]
        off = np.concatenate([np.repeat(v0[:, None], bnd.shape[1], axis=1), eq[:, -1:]], axis=1)
        return off, np.hstack([-bnd, t_lo]), np.hstack([bnd, -t_lo]), relaxed, infeasible

    def _solve(self, q0, v0, qr, vr, u, y, mem) -> MPCSolution:
        """Algorithm 3 for every row. The penalty restarts at c_0 each solve (warm starts carry u, y and the
        L-BFGS memory): a penalty that only grows would make every later solve stiffer."""
        cfg = self.config
        M, nm, nc = q0.shape[0], cfg.n_moves, self._n_rows
        amax, tol = cfg.qddot_max, cfg.tol
        mx, mn = np.maximum, np.minimum
        p, f0, eq = self._linear_term(q0, v0, qr, vr)
        off, lo, hi, relaxed, infeasible = self._bounds(v0, eq)
        ssn = cfg.inner == "ssn"
        G, Gt = (self._Gs, self._Gst) if ssn else (self._G, self._Gt)
        if ssn:  # the box as rows: F(u) = [off + u G', u] in [[lo, hi], [-amax, amax]]
            nv = self._G.shape[0]
            full = np.empty((3, M, nc))
            full[0, :, :nv], full[1, :, :nv], full[2, :, :nv] = off, lo, hi
            full[0, :, nv:], full[1, :, nv:], full[2, :, nv:] = 0.0, -amax, amax
            off, lo, hi = full
        u = np.zeros((M, nm)) if u is None else mn(mx(u, -amax), amax)
        y = np.zeros((M, nc)) if y is None else y
        if infeasible is not None:
            y = np.where(np.isinf(hi), 0.0, y)
        c = np.full(M, cfg.penalty0)
        if cfg.direction == "newton" or ssn:
            mem = None
        elif mem is None or mem.S.shape != (cfg.lbfgs_memory, M, nm):
            mem = _LBFGSMemory(cfg.lbfgs_memory, M, nm)
        else:
            mem = mem.copy()
        done = np.zeros(M, dtype=bool)
        F1 = None
        if ssn:  # the warm start's active set (its multipliers' signs) is nearly the new one (cold: none)
            kkt = _KKTData(self, p, off, lo, hi, tol, cfg.terminal == "hard")
            side = np.sign(y)
            for k in range(_KKT_TRIES):  # primal-dual active-set steps: a row that a guess violates joins,
                u_k, y_k, F_k, ok = kkt.solve(side)  # one whose multiplier has the wrong sign leaves
                if k == 0 and ok.all():
                    u, y, F1, done = u_k, y_k, F_k, ok
                    break
                ok &= ~done  # rows not solved keep the warm start (a failed guess's u, y are no start for the ALM)
                u, y = np.where(ok[:, None], u_k, u), np.where(ok[:, None], y_k, y)
                done |= ok
                if done.all():
                    break
                side = np.where(F_k > kkt.hi_t, 1.0,
                                np.where(F_k < kkt.lo_t, -1.0, np.where(y_k * side > 0.0, side, 0.0)))
        g_prev = np.full(M, np.inf)
        inner_total = outer = 0
        if F1 is None:
            F1 = off + u @ Gt
        for outer in range(1, cfg.max_outer + 1 if not done.all() else 1):  # noqa: B007 (reported below)
            cc = c[:, None]
            yc = y / cc
            if ssn:
                u, it, ok = _ssn(u, self.H, p, Gt, G, off + yc, lo, hi, c, cfg.opt_tol, cfg.max_inner, ~done)
            else:
                gamma = 0.95 / (self._Lf + c * self._LB)
                u, it, ok = _panoc(u, self.H, p, Gt, G, off + yc, lo, hi, c, gamma, amax, cfg.opt_tol,
                                   cfg.max_inner, mem, ~done, self._hess_piece, self._pow2)
            inner_total += it
            F1 = off + u @ Gt
            z = F1 + yc
            piz = mn(mx(z, lo), hi)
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
        if ssn:
            if outer:  # the active set the ALM found, solved exactly (rows where it is not optimal keep the ALM's)
                z = F1 + y / c[:, None]
                side = np.sign(z - mn(mx(z, lo), hi))
                u_k, y_k, _, ok = kkt.solve(side)
                ok &= done
                u, y = np.where(ok[:, None], u_k, u), np.where(ok[:, None], y_k, y)
                F1 = off + u @ Gt
            if (np.abs(u) > amax).any():  # the box rows hold to tol: apply the box exactly (qdot moves <= N ts tol)
                u = mn(mx(u, -amax), amax)
                F1 = off + u @ Gt
        viol = max(float(mx(F1 - hi, lo - F1).max()), float(np.abs(u).max()) - amax, 0.0)
        cost = _rowdot(u, 0.5 * (u @ self.H) + p) + f0
        return MPCSolution(u=u, u0=u[:, 0].copy(), cost=cost, max_violation=viol, outer_iters=outer,
                           inner_iters=inner_total, converged=bool(done.all()), seconds=0.0, multipliers=y,
                           penalty=c, relaxed=relaxed, joint_converged=done, terminal_infeasible=infeasible,
                           _memory=mem)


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


_REACH_MARGIN = 1e-6  # rad: a terminal target this close to the edge of its reachable interval counts as out of reach
_MAX_PIECE_ROWS = 8  # Newton: tabulate G_A' G_A for up to 2^8 sets of violated rows, else form it per iteration
_KKT_TRIES = 8  # ssn: active-set guesses from the warm start before the ALM runs
_EDGE = 1e-9  # ssn: a row this close to the edge of its interval counts as on the active piece
_MAX_BACKTRACK = 10  # halvings of tau before the projected-gradient step (tau = 0)
_SIGMA = 0.5 * 0.05  # FBE decrease: beta (1 - gamma L) / (2 gamma) |r|^2 with beta = 0.5, gamma L = 0.95


def _panoc(u, H, p, Bt, B, w, lo, bnd, c, gamma, amax, tol, max_iter, mem, active, hess_piece, pow2):
    """PANOC (Stella et al. 2017; OpEn) on ``psi(u) = 1/2 u H u' + p u' + c/2 dist_C(u B' + w)^2`` over
    ``|u| <= amax``, ``C`` the box ``[lo, bnd]`` (per row and constraint row), row-wise for a batch of
    independent problems; rows with ``active = False`` stay as they are.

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
            viol = (z < lo) | (z > bnd)
            if hess_piece is not None:
                hess = H + c3 * hess_piece[viol @ pow2]
            else:  # many constraint rows: G_A' G_A formed for this iteration's violated set A
                hess = H + c3 * ((Bt * viol[:, None, :]) @ B)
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


def _ssn(u, H, p, Gt, G, w, lo, hi, c, tol, max_iter, active):
    """The inner solver of ``inner="ssn"``: semismooth Newton with an exact line search on the convex
    piecewise quadratic ``psi(u) = 1/2 u H u' + p u' + c/2 dist_C(u G' + w)^2`` (``C`` the box ``[lo, hi]``
    per row; no projection, the box on u is rows of ``G`` here), row-wise for a batch of independent problems
    — the inner method of QPALM (B. Hermans, A. Themelis, P. Patrinos, "QPALM: a proximal augmented Lagrangian
    method for nonconvex quadratic programs", Math. Prog. Comp. 2022), without its proximal term (R > 0
    makes psi strongly convex).

    Each iteration: the Newton direction of psi on its current piece, ``d = -(H + c G_A' G_A)^-1 grad psi``
    (A the rows outside their interval), and the exact minimiser ``t`` of ``psi(u + t d)``: its derivative
    is piecewise linear and nondecreasing in ``t`` with kinks where a row crosses ``lo`` or ``hi``, so it is
    evaluated at every kink and interpolated on the segment where it changes sign (no tolerance, no
    backtracking). The conditioning of H does not slow it, unlike the projected-gradient steps PANOC falls back
    on. Stops when ``|grad psi|_inf <= tol`` (PANOC's ``|r|_inf / gamma`` without the box). Returns
    ``(u, iterations, converged)``; rows with ``active = False`` stay as they are.
    """
    absmax, dot = np.maximum.reduce, _rowdot
    cc, c3 = c[:, None], c[:, None, None]

    def state(u):
        uH = u @ H
        z = u @ Gt + w
        e = z - np.minimum(np.maximum(z, lo), hi)
        return uH, z, e, uH + p + cc * (e @ G)

    uH, z, e, g = state(u)
    act = active & (absmax(np.abs(g), 1) > tol)
    it = 0
    while it < max_iter and act.any():
        it += 1
        # the piece: rows outside their interval, and rows on its edge (where the exact step below stops)
        out = (z < lo + _EDGE) | (z > hi - _EDGE)
        d = -np.linalg.solve(H + c3 * ((Gt * out[:, None, :]) @ G), g[:, :, None])[:, :, 0] * act[:, None]
        # psi(u + t d)' = gd + t dHd + c sum_i dz_i e_i(t), e_i(t) the excess of z_i + t dz_i over [lo_i, hi_i]
        dz = d @ Gt
        dHd = dot(d @ H, d)
        gd = dot(d, uH + p)
        with np.errstate(divide="ignore", invalid="ignore"):
            kinks = np.concatenate([(lo - z) / dz, (hi - z) / dz], axis=1)
        kinks = np.where(np.isfinite(kinks) & (kinks >= 0.0), kinks, np.inf)
        if (kinks[act] > 1.0).all():  # no row changes side before the Newton point: psi is quadratic there
            step = np.ones(u.shape[0])
        else:
            step = _exact_step(kinks, z, dz, dHd, gd, lo, hi, c)
        step = np.where(act, step, 0.0)
        u = u + step[:, None] * d
        uH, z, e, g = state(u)
        act &= absmax(np.abs(g), 1) > tol
    conv = (absmax(np.abs(g), 1) <= tol) | ~active
    return u, it, conv


class _KKTData:
    """The QP ``min 1/2 u H u' + p u'`` s.t. ``lo <= off + u G' <= hi`` (``G`` = ``mpc._Gs``, rows (M, R)), solved
    on guessed active sets (:meth:`solve`). With the active rows' equalities ``G_A u' = b_A``:
    ``u = u_free - y G H^-1`` and ``F = off + u G' = F_free - y S``, ``S = G H^-1 G'`` (precomputed), where
    ``(S_AA + 1e-12 s I) y_A = F_free,A - b_A`` (``u_free = -p H^-1`` the unconstrained optimum; the tiny
    regularisation, ``s`` the largest diagonal of S, keeps dependent active rows solvable)."""

    __slots__ = ("mpc", "u_free", "F_free", "lo", "hi", "lo_t", "hi_t", "fixed")

    def __init__(self, mpc, p, off, lo, hi, tol, has_fixed):
        self.mpc, self.lo, self.hi = mpc, lo, hi
        self.u_free = -(p @ mpc._Hinv)
        self.F_free = off + self.u_free @ mpc._Gst
        self.lo_t, self.hi_t = lo - tol, hi + tol
        self.fixed = (lo == hi) if has_fixed else False

    def solve(self, side):
        """``side`` (M, R): +1 / -1 where a row is taken to sit on ``hi`` / ``lo`` (rows with ``lo == hi``
        always), 0 where it is taken to be free. Returns ``(u, y, F, ok)``: ``ok`` where the guess was right —
        every row within ``[lo - tol, hi + tol]`` (the ALM's own tolerance) and every multiplier of the right
        sign — so ``u`` is the optimum (the KKT conditions suffice for a convex QP) and ``y`` its multipliers in
        the ALM's convention (``y > 0`` pushing a row down from ``hi``)."""
        mpc = self.mpc
        M, R = self.F_free.shape
        on = (side != 0) | self.fixed
        rhs = np.where(on, self.F_free - np.where(side < 0, self.lo, self.hi), 0.0)
        K = mpc._S * (on[:, :, None] & on[:, None, :])
        K.reshape(M, R * R)[:, :: R + 1] += np.where(on, mpc._kkt_reg, 1.0)
        y = np.linalg.solve(K, rhs[:, :, None])[:, :, 0]
        F = self.F_free - y @ mpc._S
        ok = ((F >= self.lo_t) & (F <= self.hi_t) & (self.fixed | (y * side >= -1e-9))).all(axis=1)
        return self.u_free - y @ mpc._GsHinv, y, F, ok


def _exact_step(kinks, z, dz, dHd, gd, lo, hi, c):
    """The minimiser ``t > 0`` of ``psi(u + t d)`` (:func:`_ssn`), row-wise: ``kinks`` (M, 2 R) the ``t`` where a
    row crosses ``lo`` or ``hi`` (``inf`` for none), ``z`` (M, R) the rows at ``u``, ``dz`` their change along
    ``d``, ``dHd`` and ``gd`` = ``d' (H u + p)`` (M,): psi' is ``gd + t dHd + c sum_i dz_i e_i(t)``."""
    dot = _rowdot
    cc = c[:, None]
    finite = np.isfinite(kinks)
    t = np.where(finite, kinks, 0.0)
    zt = z[:, None, :] + t[:, :, None] * dz[:, None, :]
    et = zt - np.minimum(np.maximum(zt, lo[:, None, :]), hi[:, None, :])
    slope = gd[:, None] + t * dHd[:, None] + cc * (et * dz[:, None, :]).sum(axis=2)
    below = finite & (slope < 0.0)
    t_lo = np.where(below, kinks, 0.0).max(axis=1)  # the last kink where psi(u + t d) still falls (or 0)
    z_lo = z + t_lo[:, None] * dz
    s_lo = gd + t_lo * dHd + c * dot(z_lo - np.minimum(np.maximum(z_lo, lo), hi), dz)
    rising = np.where(finite & ~below, kinks, np.inf)
    k_hi = rising.argmin(axis=1)  # the first kink where it no longer falls
    rows = np.arange(k_hi.size)
    t_hi, s_hi = rising[rows, k_hi], slope[rows, k_hi]
    # no kink after t_lo: the rows outside their interval stay so, psi'' = dHd + c sum_outside dz^2
    z_far = z_lo + dz
    curv = dHd + c * dot(dz * ((z_far < lo) | (z_far > hi)), dz)
    last = ~np.isfinite(t_hi)
    # psi' is linear between t_lo and t_hi (or beyond t_lo): its zero
    span = np.where(last, 1.0, t_hi - t_lo)
    rise = np.where(last, curv, s_hi - s_lo)
    step = t_lo - s_lo * span / np.where(rise > 0.0, rise, np.inf)
    return step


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
