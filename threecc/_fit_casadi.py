"""The CasADi backend of :func:`threecc.fit`: the whole fit as one NLP for IPOPT.

Formulation: single shooting with exact forward sensitivities. The decision variables are the
log values of the free parameters only; the states follow from the discretised model, one
CasADi step function mapped over each recording (``mapaccum``), so the NLP stays tiny however
long the recordings are. The step is

- ``"euler"``: ``x + h f(x)`` with ``f`` the model's own CasADi expressions
  (:func:`threecc._casadi.symbolic_derivatives`), the very scheme of ``simulate(method="euler")``;
- ``"exact"``: the closed-form solution over the hold interval, built from
  :func:`threecc._model.coefficients`, with the switch out of relaxation (``M_A`` falling to
  ``TL``, at a closed-form time) resolved inside the interval.

CasADi differentiates the step symbolically (first and second order); carrying those
derivatives along the recursion gives the states' exact sensitivities ``dx/dq`` and
``d²x/dq²`` in one pass, hence the exact gradient and Hessian of the least-squares objective.
With few parameters and many steps this is several times cheaper than CasADi's reverse mode
through the mapped recursion. IPOPT calls the objective, gradient and Hessian at the same
iterate, so one pass serves all three (they are cached by iterate).

Why not multiple shooting or collocation: they add two variables per sample (30 000 for the
Jang recording) to gain robustness against unstable dynamics, which the 3CC-r does not have
(every regime is a stable linear system), and collocation would only approximate the kinks of
the right-hand side that the closed form handles exactly.

The ``"exact"`` step resolves the entry into the ``LIMITED`` regime (the resting pool running
out, ``M_F`` reaching ``100 - TL``) by Newton's method, which costs several times more per step;
it is built only when the trajectory gets there. It does not resolve a return from LIMITED to
DRIVE inside one interval (which needs ``M_F`` above the LIMITED equilibrium, about 87 %MVC
with the thesis's parameters). At the optimum the predictions are checked against
:func:`threecc.simulate`; if they differ, the result reports failure and says to use the SciPy
backend.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from threecc._casadi import SymbolicParams, symbolic_derivatives
from threecc._fit_problem import MODEL_PARAMETERS, Outcome, Problem
from threecc._model import DRIVE, LIMITED, RELAX, coefficients

#: Hessians the CasADi backend can give IPOPT.
# Largest difference (%MVC) between the CasADi trajectory and the package's simulation at the
# optimum that still counts as the same model: rounding over 10^5 steps stays far below it.
_AGREEMENT = 1e-7
_coefficients = getattr(coefficients, "py_func", coefficients)  # numba's pure-Python original
_MESSAGES = {
    "Solve_Succeeded": "converged (IPOPT: optimal solution found)",
    "Solved_To_Acceptable_Level": "converged to IPOPT's acceptable level",
    "Search_Direction_Becomes_Too_Small": "converged (IPOPT: step below tol)",
    "Maximum_Iterations_Exceeded": "IPOPT reached the iteration limit (max_iter)",
}
_CONVERGED = tuple(list(_MESSAGES)[:3])
# Newton iterations for the time the resting pool runs out inside an interval: from the
# secant start two already reach rounding level for holds of 0.5 to 60 s at 45 to 80 %MVC;
# four leave a margin, and the check against simulate() catches any that would not do.
_NEWTON = 4
# A solve ends when the best objective improved by less than _FTOL (relative; SciPy's
# default ftol) over the last _STALL_ITERATIONS iterations.
_STALL_ITERATIONS = 5
_FTOL = 1e-8
# Log-parameter distance to a bound within which the optimum is polished (see `solve`).
_NEAR_BOUND = 1.0


def _triangular(MA, MF, coef, tau):
    """Closed-form state after `tau` s in a regime with ``a12 = 0`` (DRIVE and RELAX)."""
    a11, _, a21, a22, b1 = coef
    MA_eq = -b1 / a11
    MF_eq = -a21 * MA_eq / a22
    y1 = MA - MA_eq
    y2 = MF - MF_eq
    e22 = ca.exp(a22 * tau)
    gap = a11 - a22
    nonzero = gap != 0
    # (exp(a11 τ) - exp(a22 τ)) / (a11 - a22) without cancellation, and its limit τ exp(a22 τ).
    mixed = ca.if_else(
        nonzero, e22 * ca.expm1(gap * tau) / ca.if_else(nonzero, gap, 1.0), tau * e22
    )
    return MA_eq + y1 * ca.exp(a11 * tau), MF_eq + y2 * e22 + a21 * y1 * mixed


def _general(MA, MF, coef, tau):
    """Closed-form state after `tau` s in any regime (LIMITED has ``a12 = -L_D``).

    ``exp(Aτ) = c0 I + c1 (A - sI)`` from the eigenvalues ``s ± sqrt(disc)``, real or complex,
    as in :func:`threecc._kernels.propagate`; square roots only of positive arguments, so that
    no branch left unused can put a NaN into a derivative.
    """
    a11, a12, a21, a22, b1 = coef
    det = a11 * a22 - a12 * a21
    MA_eq = -a22 * b1 / det
    MF_eq = a21 * b1 / det
    y1 = MA - MA_eq
    y2 = MF - MF_eq
    s = 0.5 * (a11 + a22)
    half_gap = 0.5 * (a11 - a22)
    disc = half_gap * half_gap + a12 * a21
    real = disc > 0
    delta = ca.if_else(real, ca.sqrt(ca.if_else(real, disc, 1.0)), 0.0)
    distinct = delta > 0
    phi = ca.if_else(
        distinct, -ca.expm1(-2.0 * delta * tau) / (2.0 * ca.if_else(distinct, delta, 1.0)), tau
    )
    e1 = ca.exp(det / (s - delta) * tau)  # the slow eigenvalue from Vieta: no cancellation
    omega = ca.sqrt(ca.if_else(real, 1.0, -disc))
    es = ca.exp(s * tau)
    c0 = ca.if_else(real, e1 * (1.0 - delta * phi), es * ca.cos(omega * tau))
    c1 = ca.if_else(real, e1 * phi, es * ca.sin(omega * tau) / omega)
    return (
        MA_eq + c0 * y1 + c1 * (half_gap * y1 + a12 * y2),
        MF_eq + c0 * y2 + c1 * (a21 * y1 - half_gap * y2),
    )


def _exact_step(MA, MF, TL, h, p: SymbolicParams, exhaustion: bool = False):
    """``(M_A, M_F)`` after holding `TL` for `h` s.

    Written as RELAX for ``τ1`` then the regime entered for ``τ2 = h - τ1`` (one of them zero
    unless the interval switches), so every case shares the same closed-form propagations.
    With `exhaustion`, the second part may also be LIMITED (the resting pool has run out), or
    DRIVE until ``M_F`` reaches ``100 - TL`` and LIMITED after: that time has no closed form
    and comes from Newton's method from the secant of the interval, whose iterates CasADi
    differentiates like the rest (their derivatives converge with them).
    """
    relax_recovery = ca.if_else(TL == 0, p.recovery_resting, p.recovery_holding)
    drive = _coefficients(DRIVE, TL, p.F, p.R, relax_recovery, p.LD, p.LR)
    relax = _coefficients(RELAX, TL, p.F, p.R, relax_recovery, p.LD, p.LR)
    relaxing = MA >= TL
    loaded = TL > 0
    # RELAX: M_A decays towards LR TL / (LR + F) < TL and crosses TL at a closed-form time.
    rate = -relax[0]
    gap = TL - relax[4] / rate
    ratio = ca.if_else(relaxing * loaded, (MA - TL) / ca.if_else(loaded, gap, 1.0), 0.0)
    switch_time = ca.log1p(ratio) / rate
    switches = relaxing * loaded * (switch_time < h)
    tau_relax = ca.if_else(relaxing, ca.if_else(switches, switch_time, h), 0.0)
    MA_1, MF_1 = _triangular(MA, MF, relax, tau_relax)
    MA_1 = ca.if_else(switches, TL, MA_1)  # land on the surface exactly, as the kernel does
    rest = ca.if_else(relaxing * (1 - switches), 0.0, h - tau_relax)
    MA_d, MF_d = _triangular(MA_1, MF_1, drive, rest)
    if not exhaustion:
        return MA_d, MF_d
    limited = _coefficients(LIMITED, TL, p.F, p.R, relax_recovery, p.LD, p.LR)
    surface = 100.0 - TL
    starts_limited = (MF_1 >= surface) * (rest > 0)
    crosses = (1 - starts_limited) * (MF_d >= surface) * (rest > 0)
    rise = ca.if_else(crosses, MF_d - MF_1, 1.0)
    tau = ca.if_else(crosses, rest * (surface - MF_1) / rise, 0.0)
    for _ in range(_NEWTON):
        MA_t, MF_t = _triangular(MA_1, MF_1, drive, tau)
        slope = drive[2] * MA_t + drive[3] * MF_t  # dM_F/dτ = F M_A - R M_F
        slope = ca.if_else(crosses * (slope > 0), slope, 1.0)
        tau = ca.fmin(ca.fmax(tau - ca.if_else(crosses, MF_t - surface, 0.0) / slope, 0.0), rest)
    MA_c, _ = _triangular(MA_1, MF_1, drive, tau)
    MA_x, MF_x = _general(MA_c, surface, limited, rest - tau)
    MA_l, MF_l = _general(MA_1, MF_1, limited, rest)
    return (
        ca.if_else(starts_limited, MA_l, ca.if_else(crosses, MA_x, MA_d)),
        ca.if_else(starts_limited, MF_l, ca.if_else(crosses, MF_x, MF_d)),
    )


def _euler_step(MA, MF, TL, h, p: SymbolicParams):
    dMA, dMF = symbolic_derivatives(MA, MF, TL, p)
    return MA + h * dMA, MF + h * dMF


class _Layout:
    """Where the state, its first and its second sensitivities sit in the augmented vector."""

    def __init__(self, k: int):
        self.k = k
        self.n0 = 2
        self.n1 = 2 + 2 * k
        self.n2 = 2 + 2 * k + 2 * k * k

    def first(self, c: int, j: int) -> int:
        return 2 + c + 2 * j

    def second(self, c: int, a: int, b: int) -> int:
        return 2 + 2 * self.k + c * self.k * self.k + a + self.k * b


def _step_functions(problem: Problem, dynamic: list[str], exhaustion: bool = False):
    """SX step functions of the state, with first and with second sensitivities."""
    k = len(dynamic)
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 2)  # target load, interval length
    q = ca.SX.sym("q", k)
    values = {name: getattr(problem.base, name) for name in MODEL_PARAMETERS}
    for j, name in enumerate(dynamic):
        values[name] = ca.exp(q[j])
    p = SymbolicParams(*(values[name] for name in MODEL_PARAMETERS), problem.base.recovery)
    if problem.method == "exact":
        x_next = ca.vertcat(*_exact_step(x[0], x[1], u[0], u[1], p, exhaustion))
    else:
        x_next = ca.vertcat(*_euler_step(x[0], x[1], u[0], u[1], p))
    layout = _Layout(k)
    f0 = ca.Function("step0", [x, u, q], [x_next])
    if k == 0:
        return f0, f0, f0, layout
    S = ca.SX.sym("S", 2, k)
    v = ca.vertcat(x, q)
    jac = ca.jacobian(x_next, v)
    A = jac[:, :2]
    S_next = A @ S + jac[:, 2:]
    z1 = ca.vertcat(x, ca.vec(S))
    f1 = ca.Function("step1", [z1, u, q], [ca.cse(ca.vertcat(x_next, ca.vec(S_next)))])
    # Second order: d²x'/dq² = Σ_a A[c, a] T_a + Wᵀ ∇²x'_c W with W = d(x, q)/dq = [S; I].
    T = [ca.SX.sym(f"T{c}", k, k) for c in range(2)]
    W = ca.vertcat(S, ca.SX.eye(k))
    T_next = [
        A[c, 0] * T[0] + A[c, 1] * T[1] + W.T @ ca.jacobian(jac[c, :].T, v) @ W for c in range(2)
    ]
    z2 = ca.vertcat(z1, *(ca.vec(t) for t in T))
    out2 = ca.vertcat(x_next, ca.vec(S_next), *(ca.vec(t) for t in T_next))
    f2 = ca.Function("step2", [z2, u, q], [ca.cse(out2)])
    return f0, f1, f2, layout


class _Model:
    """The discretised model with its sensitivities, evaluated at the observed samples."""

    def __init__(self, problem: Problem, exhaustion: bool = False):
        self.problem = problem
        self.dynamic = [name for name in problem.free if name in MODEL_PARAMETERS]
        *self._steps, self.layout = _step_functions(problem, self.dynamic, exhaustion)
        self.k = len(problem.free)
        self.slope_index = problem.free.index("slope") if "slope" in problem.free else None
        self._widths = (self.layout.n0, self.layout.n1, self.layout.n2)
        # Only the observed samples leave CasADi: each group's columns among them.
        self._columns = []
        self._positions = []
        for series in problem.series:
            columns = np.unique(np.concatenate([g.index for g in series.groups]))
            self._columns.append(columns)
            self._positions.append([np.searchsorted(columns, g.index) for g in series.groups])
        self._functions: dict[int, list[ca.Function]] = {}

    def _build(self, order: int) -> list:
        """Per recording, ``q -> augmented states at the observed samples`` (width, n_obs).

        Bound to NumPy arrays through CasADi's function buffers: an evaluation converts
        nothing, which matters when the output has 10^5 entries.
        """
        q = ca.MX.sym("q", len(self.dynamic))
        evaluators = []
        for series, columns in zip(self.problem.series, self._columns, strict=True):
            n = series.t.size - 1
            z0 = np.zeros(self._widths[order])
            if series.state0 is not None:
                z0[:2] = series.state0[:2]
            u = ca.DM(np.vstack([series.load[:-1], np.diff(series.t)]))
            Z = ca.horzcat(ca.DM(z0), self._steps[order].mapaccum(n)(z0, u, q))
            function = ca.Function(f"states{order}", [q], [Z[:, columns.tolist()]])
            buffer, evaluate = function.buffer()
            argument = np.zeros(len(self.dynamic))
            result = np.zeros(self._widths[order] * columns.size)
            buffer.set_arg(0, memoryview(argument))
            buffer.set_res(0, memoryview(result))
            # Keep the function and buffers alive with the arrays they point into.
            evaluators.append((function, buffer, evaluate, argument, result))
        return evaluators

    def states(self, q: np.ndarray, order: int) -> list[np.ndarray]:
        if order not in self._functions:
            self._functions[order] = self._build(order)
        out = []
        for *_, evaluate, argument, result in self._functions[order]:
            argument[:] = q[: len(self.dynamic)]
            evaluate()
            out.append(result.reshape(self._widths[order], -1, order="F").copy())
        return out

    def residuals(self, q: np.ndarray, order: int):
        """Weighted residuals ``e`` (m,), their Jacobian (m, k) and second derivatives (m, k, k)."""
        layout, k, kd = self.layout, self.k, len(self.dynamic)
        slope = np.exp(q[self.slope_index]) if self.slope_index is not None else None
        slope = self.problem.slope if slope is None else slope
        E, G, H = [], [], []
        states = self.states(q, order)
        for series, Z, positions in zip(self.problem.series, states, self._positions, strict=True):
            for g, position in zip(series.groups, positions, strict=True):
                Zg = Z[:, position]
                if g.kind == "MR":
                    weights, offset = {0: -1.0, 1: -1.0}, 100.0
                else:
                    weights, offset = ({0: 1.0} if g.kind == "MA" else {1: 1.0}), 0.0
                scale = g.weight * (slope if g.kind == "borg" else 1.0)

                def combine(row, weights=weights, Zg=Zg):
                    return sum(w * Zg[row(c)] for c, w in weights.items())

                y = offset + combine(lambda c: c)
                E.append(scale * y - g.weight * g.data)
                if order < 1:
                    continue
                J = np.zeros((y.size, k))
                for j in range(kd):
                    J[:, j] = scale * combine(lambda c, j=j: layout.first(c, j))
                if self.slope_index is not None and g.kind == "borg":
                    J[:, self.slope_index] = scale * y  # d(s y)/d(log s) = s y
                G.append(J)
                if order < 2:
                    continue
                D2 = np.zeros((y.size, k, k))
                for a in range(kd):
                    for b in range(kd):
                        D2[:, a, b] = scale * combine(lambda c, a=a, b=b: layout.second(c, a, b))
                if self.slope_index is not None and g.kind == "borg":
                    s = self.slope_index
                    D2[:, s, :] = J
                    D2[:, :, s] = J
                    D2[:, s, s] = scale * y
                H.append(D2)
        e = np.concatenate(E)
        J = np.concatenate(G) if G else None
        D2 = np.concatenate(H) if H else None
        return e, J, D2


class _Oracle:
    """Objective, gradient and Hessian of ``½|e|²`` for IPOPT, one model pass per iterate."""

    def __init__(self, model: _Model, hessian: str, callback):
        self.model = model
        self.hessian = hessian
        self.callback = callback
        self.order = 2 if hessian == "exact" else 1
        self._cache: dict[int, tuple[bytes, tuple]] = {}
        self.evaluations = 0

    def evaluate(self, q: np.ndarray, order: int):
        key = q.tobytes()
        for cached_order in range(order, 3):
            hit = self._cache.get(cached_order)
            if hit is not None and hit[0] == key:
                return hit[1]
        result = self.model.residuals(q, order)
        self._cache[order] = (key, result)
        self.evaluations += 1
        if self.callback is not None:
            e = result[0]
            self.callback(self.evaluations, float(np.sqrt(np.mean(e * e))))
        return result

    def value(self, q):
        e = self.evaluate(q, 0)[0]
        return 0.5 * float(e @ e)

    def gradient(self, q):
        # The Hessian is asked for at the same iterate next: compute what it needs now.
        e, J, _ = self.evaluate(q, self.order)
        return 0.5 * float(e @ e), J.T @ e

    def jacobian(self, q):
        """Jacobian of the weighted residuals (m, k), from the cache when IPOPT just asked."""
        return self.evaluate(q, 1)[1]

    def hess(self, q):
        e, J, D2 = self.evaluate(q, self.order)
        H = J.T @ J
        if self.hessian == "exact":
            H = H + np.einsum("i,iab->ab", e, D2)
        return np.triu(H)


class _Stall(ca.Callback):
    """IPOPT iteration callback that stops once the objective no longer improves.

    Where the load grazes the relaxation surface (a small load drop that leaves ``M_A`` just
    at ``TL``, common with noisy loads under the thesis's reading) the objective has kinks:
    IPOPT's gradient test then never passes and its line search creeps. Like SciPy's `ftol`,
    an improvement of the best objective by less than `ftol` (relative) over
    :data:`_STALL_ITERATIONS` iterations ends the solve as converged.
    """

    def __init__(self, n: int, ftol: float):
        ca.Callback.__init__(self)
        self.n, self.ftol = n, ftol
        self.best: list[float] = []
        self.stalled = False
        self.construct("threecc_fit_stall", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.n)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        f = float(arg[ca.nlpsol_out().index("f")])
        self.best.append(min(f, self.best[-1]) if self.best else f)
        if len(self.best) > _STALL_ITERATIONS:
            before = self.best[-1 - _STALL_ITERATIONS]
            self.stalled = before - self.best[-1] <= self.ftol * abs(before)
        return [1 if self.stalled else 0]


class _Call(ca.Callback):
    """A Python function of dense arguments as a CasADi function (for IPOPT's oracles)."""

    def __init__(self, name, shapes_in, shapes_out, function, jacobian=None):
        ca.Callback.__init__(self)
        self.shapes_in, self.shapes_out, self.function = shapes_in, shapes_out, function
        self.jacobian = jacobian
        self._derivative = None  # CasADi keeps no reference to it: we must
        self.construct(name, {})

    def has_jacobian(self):
        return self.jacobian is not None

    def get_jacobian(self, name, inames, onames, opts):
        # Inputs: the nominal inputs and outputs; output: d(output)/d(input), one block.
        (rows, _), (cols, _) = self.shapes_out[0], self.shapes_in[0]
        self._derivative = _Call(
            name,
            list(self.shapes_in) + list(self.shapes_out),
            [(rows, cols)],
            lambda *args: self.jacobian(*args[: len(self.shapes_in)]),
        )
        return self._derivative

    def get_n_in(self):
        return len(self.shapes_in)

    def get_n_out(self):
        return len(self.shapes_out)

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(*self.shapes_in[i])

    def get_sparsity_out(self, i):
        shape = self.shapes_out[i]
        if shape[0] == shape[1] and shape[0] > 1:
            return ca.Sparsity.upper(shape[0])
        return ca.Sparsity.dense(*shape)

    def eval(self, arg):
        out = self.function(*(np.asarray(a, dtype=float) for a in arg))
        out = out if isinstance(out, tuple) else (out,)
        return [ca.DM(np.reshape(o, shape)) for o, shape in zip(out, self.shapes_out, strict=True)]


def _exhausted(trajectories) -> bool:
    """Whether any trajectory reaches the LIMITED regime (the resting pool has run out)."""
    return any(np.any((tr.MF >= 100.0 - tr.load) & (tr.MA < tr.load)) for tr in trajectories)


def solve(problem: Problem, q0: np.ndarray, max_iter, tol, hessian: str = "exact") -> Outcome:
    """Fit with IPOPT; returns the optimum, the exact Jacobian there and the solver's verdict.

    The ``"exact"`` step that can enter the LIMITED regime costs several times more per
    evaluation, so it is used only when the trajectory gets there: from the start if it does
    at the starting values, else when the check at the optimum shows that it does there.
    """
    exhaustion = problem.method == "exact" and _exhausted(problem.simulate(q0))
    budget = max_iter if max_iter is not None else 200
    outcome = _solve(problem, q0, budget, tol, hessian, exhaustion)
    if outcome.mismatch and problem.method == "exact" and not exhaustion:
        used, evaluations = outcome.niter, outcome.nfev
        start = outcome.q if np.all(np.isfinite(outcome.q)) else q0
        outcome = _solve(problem, start, max(budget - used, 1), tol, hessian, True)
        outcome = dataclasses.replace(
            outcome, niter=outcome.niter + used, nfev=outcome.nfev + evaluations
        )
    return Outcome(
        q=outcome.q,
        jacobian=outcome.jacobian,
        success=outcome.success,
        message=outcome.message,
        nfev=outcome.nfev,
        niter=outcome.niter,
        trajectories=outcome.trajectories,
    )


@dataclasses.dataclass(frozen=True)
class _Attempt:
    q: np.ndarray
    jacobian: np.ndarray
    success: bool
    message: str
    nfev: int
    niter: int
    trajectories: list
    mismatch: bool


def _solve(problem: Problem, q0, budget: int, tol, hessian: str, exhaustion: bool) -> _Attempt:
    k = len(problem.free)
    model = _Model(problem, exhaustion)
    oracle = _Oracle(model, hessian, problem.callback)
    # IPOPT only calls the three oracles; the Jacobian of `f` is there because CasADi's
    # set-up of the NLP differentiates the objective expression once.
    f = _Call(
        "threecc_f",
        [(k, 1)],
        [(1, 1)],
        lambda q: oracle.value(q.ravel()),
        jacobian=lambda q: oracle.gradient(q.ravel())[1],
    )
    grad_f = _Call(
        "threecc_grad_f",
        [(k, 1), (0, 1)],
        [(1, 1), (k, 1)],
        lambda q, p: oracle.gradient(q.ravel()),
    )
    hess_lag = _Call(
        "threecc_hess_lag",
        [(k, 1), (0, 1), (1, 1), (0, 1)],
        [(k, k)],
        lambda q, p, lam_f, lam_g: lam_f.item() * oracle.hess(q.ravel()),
    )
    q = ca.MX.sym("q", k)
    nlp = {"x": q, "f": f(q)}
    common = {
        "grad_f": grad_f,
        "hess_lag": hess_lag,
        "print_time": False,
        "error_on_fail": False,
    }
    # A first solve to IPOPT's default tolerance: tighter, it would chase the objective's
    # rounding noise near the optimum (the line search fails there again and again).
    ipopt = {"print_level": 0, "sb": "yes", "tol": max(tol, 1e-8), "max_iter": budget}
    stall = _Stall(k, max(tol, _FTOL))
    options = {**common, "ipopt": ipopt, "iteration_callback": stall}
    solver = ca.nlpsol("threecc_fit", "ipopt", nlp, options)
    solution = solver(x0=q0, lbx=problem.lower, ubx=problem.upper)
    stats = solver.stats()
    q_opt = np.asarray(solution["x"], dtype=float).ravel()
    iterations = int(stats["iter_count"])
    converged = stats["return_status"] in _CONVERGED or stall.stalled
    # IPOPT scales the objective by its gradient at the start, which is huge next to the
    # gradient at the optimum: its barrier then holds a parameter visibly off an active bound
    # (r = 1.002 instead of 1). Near a bound, a short second solve from the optimum with the
    # objective in units of the residual variance (a unit of gradient is then a standard
    # error) removes that.
    e = oracle.evaluate(q_opt, 0)[0]
    variance = float(e @ e) / (e.size - k)
    distance = np.minimum(q_opt - problem.lower, problem.upper - q_opt)
    near_bound = bool(np.any(distance < _NEAR_BOUND))
    if converged and near_bound and variance > 0.0 and iterations < budget:
        polish = {
            **ipopt,
            "tol": tol,
            # SciPy's `xtol`: in these units the gradient test may sit below the objective's
            # rounding noise, and then a step below 1e-9 (relative) is the end.
            "tiny_step_tol": max(tol, 1e-9),
            "nlp_scaling_method": "none",
            "obj_scaling_factor": 1.0 / variance,
            "mu_init": 1e-9,
            "warm_start_init_point": "yes",
            "warm_start_bound_push": 1e-12,
            "warm_start_slack_bound_push": 1e-12,
            "warm_start_mult_bound_push": 1e-12,
            "max_iter": budget - iterations,
        }
        stall = _Stall(k, max(tol, _FTOL))
        options = {**common, "ipopt": polish, "iteration_callback": stall}
        solver = ca.nlpsol("threecc_fit_polish", "ipopt", nlp, options)
        solution = solver(x0=q_opt, lbx=problem.lower, ubx=problem.upper, lam_x0=solution["lam_x"])
        stats = solver.stats()
        q_opt = np.asarray(solution["x"], dtype=float).ravel()
        iterations += int(stats["iter_count"])
        converged = stats["return_status"] in _CONVERGED or stall.stalled
    jacobian = oracle.jacobian(q_opt)
    success = converged
    if stall.stalled:
        message = f"converged (the objective improved by less than {max(tol, _FTOL):g})"
    else:
        message = _MESSAGES.get(stats["return_status"], f"IPOPT: {stats['return_status']}")

    # The discretisation must be the package's model at the optimum (see the module notes):
    # compare the predictions at every observation with those of threecc.simulate.
    reference = problem.simulate(q_opt)
    data, weight, *_ = problem._observed
    e_reference = weight * (problem.predictions(q_opt, reference) - data)
    e_casadi = oracle.evaluate(q_opt, 0)[0]
    mismatch = np.abs(e_casadi - e_reference) / weight
    mismatched = not np.max(mismatch) <= _AGREEMENT
    if mismatched:
        first = int(np.argmax(~(mismatch <= _AGREEMENT)))
        recording = problem._observed[4][first]
        series, traj = problem.series[recording], reference[recording]
        limited = np.flatnonzero((traj.MF >= 100.0 - traj.load) & (traj.MA < traj.load))
        when = f" from t = {series.t[limited[0]]:g} s" if limited.size else ""
        success = False
        message = (
            f"the fitted trajectory of {series.name} switches between exhausting the resting "
            f"pool (M_F >= 100 - TL){when} and not in a way the CasADi 'exact' "
            f"discretisation does not resolve (its predictions differ from simulate() by up "
            f"to {np.max(mismatch):.3g}); use backend='scipy'"
        )
    return _Attempt(
        q=q_opt,
        jacobian=jacobian,
        success=success,
        message=message,
        nfev=oracle.evaluations,
        niter=iterations,
        trajectories=reference,
        mismatch=mismatched,
    )
