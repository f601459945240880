"""Stage: tune. LQR weights by particle swarm (paper section 4.2) and by CasADi gradients.

Both tuners minimise the same :mod:`acld.objectives` objective over the same bounds:

``pso``
    The paper's settings by default (inertia 0.5, c1 = 2, c2 = 0.2, 30 particles, 30
    iterations counting the initial swarm, so 900 evaluations), vectorised over the swarm,
    searching log10 of the weights (the bounds span four decades), reproducible from a
    seed. Particles can be evaluated by a process pool, one BLAS thread per worker.
``casadi``
    L-BFGS-B (SciPy) on log10 of the weights with exact gradients from CasADi: the CARE is
    a Newton rootfinder whose derivative comes from the implicit function theorem, the
    closed-loop cost a Lyapunov solve in the same graph. The CasADi function is built once
    per problem size and objective and reused for every evaluation; each solve is warm
    started from the previous one. Optionally started from a PSO result.

An evaluation with its gradient counts as one evaluation.
"""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from threadpoolctl import threadpool_limits

from .control import care_rootfinder, kleinman_start
from .errors import ModelError
from .objectives import (CLOSED_LOOP_PENALTY, DAMPING_PENALTY, Evaluation, TuningProblem,
                         evaluate)

METHODS = ("pso", "casadi", "both")


@dataclass(frozen=True)
class PSOSettings:
    """Particle swarm settings (defaults: the paper's, section 5)."""

    particles: int = 30
    iterations: int = 30
    inertia: float = 0.5
    c1: float = 2.0
    c2: float = 0.2

    def validate(self) -> None:
        for name in ("particles", "iterations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ModelError(f"{name}: must be a positive integer, got {v!r}")
        for name in ("inertia", "c1", "c2"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise ModelError(f"{name}: must be a non-negative number, got {v!r}")


@dataclass(frozen=True)
class TuningResult:
    """Outcome of one tuning run.

    Attributes
    ----------
    method : str
    objective : str
    q : numpy.ndarray
        Tuned diagonal of Q.
    r : float
        Tuned R.
    value : float
        Objective (lower is better).
    evaluations : int
        Objective evaluations, all restarts included (with gradient counted once).
    seconds : float
    history : numpy.ndarray
        Best value after each iteration (PSO) or each evaluation (CasADi).
    evaluation : Evaluation
        The best design's figures (gain, voltage at release, damping ratios).
    """

    method: str
    objective: str
    q: np.ndarray
    r: float
    value: float
    evaluations: int
    seconds: float
    history: np.ndarray = field(repr=False)
    evaluation: Evaluation = field(repr=False)

    @property
    def theta(self) -> np.ndarray:
        return np.append(self.q, self.r)

    def as_dict(self) -> dict:
        """JSON-ready summary (``method, objective, evaluations, seconds, q, r``...)."""
        return {"method": self.method, "objective": self.objective, "value": self.value,
                "evaluations": self.evaluations, "seconds": self.seconds,
                "q": self.q.tolist(), "r": self.r,
                "release_voltage_v": self.evaluation.release_voltage_v,
                "closed_loop_damping_ratios": self.evaluation.damping_ratios.tolist(),
                "history": self.history.tolist()}


def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ModelError(f"seed: must be an integer, got {seed!r}")
    return int(seed)


# -- PSO ---------------------------------------------------------------------------------

_WORKER_PROBLEM: TuningProblem | None = None


def _init_worker(problem: TuningProblem) -> None:
    global _WORKER_PROBLEM
    _WORKER_PROBLEM = problem
    threadpool_limits(1)


def _evaluate_chunk(thetas: np.ndarray) -> list[float]:
    return [evaluate(_WORKER_PROBLEM, t).value for t in thetas]


class _Progress:
    """A one-line progress bar on stderr, only when it is a terminal."""

    def __init__(self, total: int, label: str, enabled: bool):
        self.total, self.label = total, label
        self.enabled = enabled and sys.stderr.isatty()

    def update(self, done: int, best: float) -> None:
        if self.enabled:
            width = 30
            filled = int(width * done / self.total)
            sys.stderr.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] "
                             f"{done}/{self.total} best {best:.6g}")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


def pso(problem: TuningProblem, settings: PSOSettings = PSOSettings(), seed: int = 0,
        workers: int = 1, progress: bool = False) -> TuningResult:
    """Particle swarm optimisation of the weights (paper Eq. 36).

    Parameters
    ----------
    problem : TuningProblem
    settings : PSOSettings
    seed : int
        Seed of the random numbers (positions and r1, r2): equal seeds, equal runs.
    workers : int
        Processes evaluating particles (1: in this process).
    progress : bool
        Show a progress bar on stderr (only if it is a terminal).

    Returns
    -------
    TuningResult
    """
    settings.validate()
    rng = np.random.default_rng(_check_seed(seed))
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ModelError(f"workers: must be a positive integer, got {workers!r}")
    lo, hi = np.log10(problem.lower), np.log10(problem.upper)
    n, dim = settings.particles, problem.dimension
    x = lo + (hi - lo) * rng.random((n, dim))
    v = np.zeros((n, dim))
    vmax = hi - lo
    start = time.perf_counter()
    bar = _Progress(settings.iterations, f"PSO {problem.objective}", progress)
    pool = (ProcessPoolExecutor(max_workers=workers, initializer=_init_worker,
                                initargs=(problem,)) if workers > 1 else None)

    def values(positions: np.ndarray) -> np.ndarray:
        thetas = 10.0 ** positions
        if pool is None:
            with threadpool_limits(1):
                return np.array([evaluate(problem, t).value for t in thetas])
        chunks = np.array_split(thetas, workers)
        return np.concatenate([np.array(c) for c in pool.map(_evaluate_chunk, chunks)])

    try:
        f = values(x)
        best_x, best_f = x.copy(), f.copy()
        g = int(np.argmin(best_f))
        history = [best_f[g]]
        bar.update(1, best_f[g])
        for it in range(1, settings.iterations):
            r1, r2 = rng.random((n, dim)), rng.random((n, dim))
            v = (settings.inertia * v + settings.c1 * r1 * (best_x - x)
                 + settings.c2 * r2 * (best_x[g] - x))  # Eq. (36)
            v = np.clip(v, -vmax, vmax)
            x = np.clip(x + v, lo, hi)
            f = values(x)
            better = f < best_f
            best_x[better], best_f[better] = x[better], f[better]
            g = int(np.argmin(best_f))
            history.append(best_f[g])
            bar.update(it + 1, best_f[g])
    finally:
        bar.close()
        if pool is not None:
            pool.shutdown()
    theta = 10.0 ** best_x[g]
    best = evaluate(problem, theta)
    return TuningResult("pso", problem.objective, theta[:-1], float(theta[-1]), best.value,
                        n * settings.iterations, time.perf_counter() - start,
                        np.array(history), best)


# -- CasADi ------------------------------------------------------------------------------

@lru_cache(maxsize=8)
def _casadi_objective(n: int, objective: str):
    """``(log10 theta, S guess, problem data) -> (J, dJ/dlog10 theta, S, K, dK/dlog10 theta)``.

    Built once per state count and objective; every evaluation reuses it.
    """
    import casadi as ca

    z = ca.MX.sym("z", n + 1)
    iu = np.triu_indices(n)
    guess = ca.MX.sym("guess", len(iu[0]))
    a, b = ca.MX.sym("a", n, n), ca.MX.sym("b", n, 1)
    x0, out = ca.MX.sym("x0", n), ca.MX.sym("out", n)
    v_scale, w_u, v_max = ca.MX.sym("v_scale"), ca.MX.sym("w_u"), ca.MX.sym("v_max")
    p_scale, t_scale = ca.MX.sym("p_scale"), ca.MX.sym("t_scale")
    theta = 10 ** z
    q = ca.diag(theta[:n])
    r = theta[n]
    params = ca.vertcat(ca.vec(a), ca.vec(b), ca.vec(q), r, p_scale, t_scale)
    x = care_rootfinder(n, 1)(guess, params)
    s_up = x * p_scale
    s = ca.MX.zeros(n, n)
    for k, (i, j) in enumerate(zip(*iu)):
        s[i, j] = s_up[k]
        if i != j:
            s[j, i] = s_up[k]
    gain = (b.T @ s) / r  # 1 x n, voltage in units of V_ref
    v0 = -v_scale * (gain @ x0)
    excess = ca.fmax(0, ca.fabs(v0) / v_max - 1)
    if objective == "paper":
        j_val = 0.5 * (x0.T @ s @ x0)
    elif objective == "closed_loop":
        a_cl = a - b @ gain
        weight = out @ out.T + w_u * (gain.T @ gain)
        eye = ca.DM.eye(n)
        # vec(A^T P + P A) = (I kron A^T + A^T kron I) vec(P): an exact Lyapunov solve.
        lyap = ca.kron(eye, a_cl.T) + ca.kron(a_cl.T, eye)
        p = ca.reshape(ca.solve(lyap, -ca.vec(weight)), n, n)
        j_val = (x0.T @ p @ x0) * (1 + CLOSED_LOOP_PENALTY * excess**2)
    else:  # damping: J is assembled in NumPy from eigen-sensitivities of the gain
        j_val = DAMPING_PENALTY * excess**2
    inputs = [z, guess, a, b, x0, out, v_scale, w_u, v_max, p_scale, t_scale]
    names = ["z", "guess", "a", "b", "x0", "out", "v_scale", "w_u", "v_max", "p_scale",
             "t_scale"]
    return ca.Function(f"tune_{objective}_{n}", inputs,
                       [j_val, ca.gradient(j_val, z), s_up, gain, ca.jacobian(gain, z), v0],
                       names, ["j", "grad", "s", "gain", "dgain", "v0"])


class _BudgetSpent(Exception):
    """Raised inside the optimiser's callback when the evaluation budget is used up."""


class CasadiObjective:
    """The CasADi objective of one problem, warm-started from solve to solve."""

    def __init__(self, problem: TuningProblem):
        self.problem = problem
        n = problem.n_states
        self.function = _casadi_objective(n, problem.objective)
        self.iu = np.triu_indices(n)
        self.t_scale = float(np.max(np.abs(np.linalg.eigvals(problem.a))))
        self.guess: np.ndarray | None = None
        self.evaluations = 0

    def _start(self, theta: np.ndarray) -> np.ndarray:
        n = self.problem.n_states
        s0 = kleinman_start(self.problem.a, self.problem.b, np.diag(theta[:n]),
                            np.array([[theta[n]]]))
        return s0[self.iu]

    def __call__(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        """Objective and gradient at ``z = log10(theta)``."""
        self.evaluations += 1
        theta = 10.0 ** np.asarray(z, dtype=float)
        for attempt in range(2):
            guess = self.guess if (attempt == 0 and self.guess is not None) \
                else self._start(theta)
            p_scale = max(float(np.max(np.abs(guess))), 1e-300)
            try:
                out = self.function(z, guess / p_scale, self.problem.a, self.problem.b,
                                    self.problem.x0, self.problem.output,
                                    self.problem.voltage_scale, self.problem.voltage_weight,
                                    self.problem.voltage_limit, p_scale, self.t_scale)
            except RuntimeError:
                continue
            gain = np.asarray(out[3]).ravel()
            a_cl = self.problem.a - self.problem.b @ gain[None, :]
            lam, right = np.linalg.eig(a_cl)
            if lam.real.max() >= 0:  # Newton found a non-stabilising root: restart
                continue
            self.guess = np.asarray(out[2]).ravel()
            value = float(out[0])
            grad = np.asarray(out[1]).ravel()
            if self.problem.objective == "damping":
                d_zeta = _min_damping_gradient(lam, right, self.problem.b,
                                               np.asarray(out[4]))
                value += -d_zeta[0]
                grad = grad - d_zeta[1]
            return value, grad
        return 1e300, np.zeros_like(z)


def _min_damping_gradient(lam, right, b, dgain):
    """Lowest damping ratio of ``A - b k`` and its gradient through ``dk/dz``."""
    left = np.linalg.inv(right)  # rows are left eigenvectors, left @ right = I
    osc = np.flatnonzero(lam.imag > 0)
    zeta = -lam[osc].real / np.abs(lam[osc])
    i = osc[int(np.argmin(zeta))]
    mu = lam[i]
    # d lambda = y^H dA x with dA = -b dk (y^H x = 1 by construction of left)
    d_lambda = -(left[i] @ b[:, 0]) * (right[:, i] @ dgain)  # dgain: (n, n + 1)
    sigma, omega = mu.real, mu.imag
    mag = abs(mu)
    d_sigma, d_omega = d_lambda.real, d_lambda.imag
    d_zeta = -(d_sigma * mag**2 - sigma * (sigma * d_sigma + omega * d_omega)) / mag**3
    return float(-sigma / mag), np.asarray(d_zeta).ravel()


def tune_casadi(problem: TuningProblem, starts: np.ndarray | None = None,
                max_evaluations: int = 90, seed: int = 0) -> TuningResult:
    """Gradient-based tuning with CasADi derivatives (L-BFGS-B on log10 of the weights).

    Parameters
    ----------
    problem : TuningProblem
    starts : numpy.ndarray, optional
        Starting weights, one row each (e.g. a PSO result). Default: all weights 1, then
        seeded random points, until ``max_evaluations`` is spent.
    max_evaluations : int
        Budget over all starts.
    seed : int

    Returns
    -------
    TuningResult
    """
    from scipy.optimize import minimize

    rng = np.random.default_rng(_check_seed(seed))
    if isinstance(max_evaluations, bool) or not isinstance(max_evaluations, int) \
            or max_evaluations < 1:
        raise ModelError(f"max_evaluations: must be a positive integer, got {max_evaluations!r}")
    lo, hi = np.log10(problem.lower), np.log10(problem.upper)
    fixed = ([] if starts is None
             else [np.log10(np.asarray(s, float)) for s in np.atleast_2d(starts)])
    if starts is None:
        fixed.append(np.zeros(problem.dimension).clip(lo, hi))
    objective = CasadiObjective(problem)
    history, best_z, best_f = [], None, np.inf
    start_time = time.perf_counter()

    def tracked(z):
        nonlocal best_z, best_f
        if objective.evaluations >= max_evaluations:
            raise _BudgetSpent
        f, g = objective(z)
        if f < best_f:
            best_f, best_z = f, np.array(z, dtype=float)
        history.append(best_f)
        return f, g

    with threadpool_limits(1):
        k = 0
        while objective.evaluations < max_evaluations:
            z0 = fixed[k] if k < len(fixed) else lo + (hi - lo) * rng.random(problem.dimension)
            k += 1
            objective.guess = None
            left = max_evaluations - objective.evaluations
            try:
                minimize(tracked, np.clip(z0, lo, hi), jac=True, method="L-BFGS-B",
                         bounds=list(zip(lo, hi)),
                         options={"maxfun": left, "maxiter": left, "ftol": 1e-12,
                                  "gtol": 1e-10})
            except _BudgetSpent:
                break
            if starts is not None and k >= len(fixed):
                break
    theta = 10.0 ** best_z
    best = evaluate(problem, theta)
    return TuningResult("casadi", problem.objective, theta[:-1], float(theta[-1]), best.value,
                        objective.evaluations, time.perf_counter() - start_time,
                        np.array(history), best)


def default_workers() -> int:
    """Processes worth using for a PSO here: the available cores, at most 2 (see bench)."""
    return max(1, min(2, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                      else os.cpu_count() or 1))

