"""Stage: tune. LQR weights by particle swarm (paper section 4.2) and by CasADi gradients.

Both tuners minimise the same registered :mod:`acld.control.objectives` objective over the same
bounds, on ``theta = (q_1..q_n, r_1..r_m)`` (one ``R`` entry per patch voltage):

``pso``
    The paper's settings by default (inertia 0.5, c1 = 2, c2 = 0.2, 30 particles, 30
    iterations counting the initial swarm, so 900 evaluations), vectorised over the swarm,
    searching log10 of the weights (the bounds span four decades), reproducible from a
    seed. Particles can be evaluated by an :class:`acld.study.pool.WorkerPool` (one BLAS thread
    per worker), created once per run (or passed in by the caller for several runs).
``casadi``
    L-BFGS-B (SciPy) on log10 of the weights with exact gradients from CasADi: the
    objective's CasADi form (:func:`acld.control.objectives.casadi_objective_function`), whose
    CARE and Lyapunov blocks are Schur solves with implicit-function-theorem adjoints, so
    one value and gradient cost one CARE and a few Lyapunov solves at any state count.
    The function is built once per objective and size and reused. Optionally started from
    a PSO result.

An evaluation with its gradient counts as one evaluation. The weights of a result are
written as :func:`weights_document` by :func:`acld.io.weights.save_weights`
(``acld tune --output``) and read back by :func:`acld.io.weights.load_weights`
(``acld lqr --weights``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from acld.checks import integer, number, seed as check_seed
from acld.errors import ModelError
from acld.io.progress import Progress
from acld.io.weights import WEIGHTS_FORMAT
from acld.control.objectives import Evaluation, TuningProblem, casadi_objective_function, evaluate
from acld.study.pool import WorkerPool, check_workers, idle_cores

METHODS = ("pso", "casadi", "both")
#: Default CasADi evaluation budget (a tenth of the paper's 900 PSO evaluations).
CASADI_EVALUATIONS = 90


@dataclass(frozen=True)
class PSOSettings:
    """Particle swarm settings (defaults: the paper's, section 5).

    Attributes
    ----------
    particles, iterations : int
        Swarm size and iterations (the initial swarm counts as the first).
    inertia, c1, c2 : float
        Eq. (36)'s coefficients.
    """

    particles: int = 30
    iterations: int = 30
    inertia: float = 0.5
    c1: float = 2.0
    c2: float = 0.2

    def validate(self) -> None:
        """Raise :class:`ModelError` for a non-positive size or a negative coefficient."""
        for name in ("particles", "iterations"):
            integer(name, getattr(self, name), minimum=1)
        for name in ("inertia", "c1", "c2"):
            number(name, getattr(self, name), minimum=0.0)


@dataclass(frozen=True)
class TuningResult:
    """Outcome of one tuning run.

    Attributes
    ----------
    method : str
    objective : str
    q : numpy.ndarray, shape (n,)
        Tuned diagonal of Q.
    r : numpy.ndarray, shape (m,)
        Tuned diagonal of R, one entry per voltage.
    value : float
        Objective (lower is better).
    evaluations : int
        Objective evaluations made, all restarts included (with gradient counted once).
    seconds : float
    history : numpy.ndarray
        Best value after each iteration (PSO) or each evaluation (CasADi).
    evaluation : Evaluation
        The best design's figures (gain, voltages at release, damping ratios).
    """

    method: str
    objective: str
    q: np.ndarray
    r: np.ndarray
    value: float
    evaluations: int
    seconds: float
    history: np.ndarray = field(repr=False)
    evaluation: Evaluation = field(repr=False)

    @property
    def theta(self) -> np.ndarray:
        """``(q_1..q_n, r_1..r_m)``."""
        return np.concatenate([self.q, self.r])

    def as_dict(self) -> dict:
        """JSON-ready summary (``method, objective, value, evaluations, seconds, q, r``,
        voltages at release per patch, closed-loop damping ratios, history)."""
        return {"method": self.method, "objective": self.objective, "value": self.value,
                "evaluations": self.evaluations, "seconds": self.seconds,
                "q": self.q.tolist(), "r": self.r.tolist(),
                "release_voltage_v": self.evaluation.release_voltage_v.tolist(),
                "closed_loop_damping_ratios": self.evaluation.damping_ratios.tolist(),
                "history": self.history.tolist()}


def _result(method, problem, theta, best, evaluations, start, history) -> TuningResult:
    q, r = problem.split(theta)
    return TuningResult(method, problem.objective, q, r, best.value, evaluations,
                        time.perf_counter() - start, np.array(history), best)


# -- PSO ---------------------------------------------------------------------------------

_WORKER_PROBLEM: TuningProblem | None = None


def _receive_problem(problem: TuningProblem) -> None:
    global _WORKER_PROBLEM
    _WORKER_PROBLEM = problem


def _evaluate_chunk(thetas: np.ndarray) -> list[Evaluation]:
    return [evaluate(_WORKER_PROBLEM, t) for t in thetas]


def _evaluate_chunk_of(task) -> list[Evaluation]:
    problem, thetas = task
    return [evaluate(problem, t) for t in thetas]


def pso(problem: TuningProblem, settings: PSOSettings = PSOSettings(), seed: int = 0,
        workers: int = 1, progress: bool = False, pool: WorkerPool | None = None
        ) -> TuningResult:
    """Particle swarm optimisation of the weights (paper Eq. 36).

    Parameters
    ----------
    problem : TuningProblem
    settings : PSOSettings
    seed : int
        Seed of the random numbers (positions and r1, r2): equal seeds, equal runs.
    workers : int
        Processes evaluating particles (1: in this process); ignored with ``pool``.
    progress : bool
        Show a progress bar on stderr (only if it is a terminal).
    pool : WorkerPool, optional
        A pool the caller keeps for several runs (the problem then travels with each
        chunk); default: one pool of ``workers`` for this run, if ``workers > 1``.

    Returns
    -------
    TuningResult
    """
    settings.validate()
    rng = np.random.default_rng(check_seed(seed))
    if pool is None:
        workers = check_workers(workers)
    lo, hi = np.log10(problem.lower), np.log10(problem.upper)
    n, dim = settings.particles, problem.dimension
    x = lo + (hi - lo) * rng.random((n, dim))
    v = np.zeros((n, dim))
    vmax = hi - lo
    start = time.perf_counter()
    bar = Progress(settings.iterations, f"PSO {problem.objective}", progress, "iteration")
    own_pool = (WorkerPool(workers, _receive_problem, (problem,))
                if pool is None and workers > 1 else None)
    evaluations = 0

    def values(positions: np.ndarray) -> list[Evaluation]:
        nonlocal evaluations
        thetas = 10.0 ** positions
        if own_pool is not None:
            chunks = np.array_split(thetas, own_pool.workers)
            out = [e for c in own_pool.map(_evaluate_chunk, chunks) for e in c]
        elif pool is not None:
            chunks = [(problem, c) for c in np.array_split(thetas, pool.workers)]
            out = [e for c in pool.map(_evaluate_chunk_of, chunks) for e in c]
        else:
            with threadpool_limits(1):
                out = [evaluate(problem, t) for t in thetas]
        evaluations += len(out)
        return out

    try:
        evs = values(x)
        f = np.array([e.value for e in evs])
        best_x, best_f, best_ev = x.copy(), f.copy(), list(evs)
        g = int(np.argmin(best_f))
        history = [best_f[g]]
        bar.set(1, best=f"{best_f[g]:.6g}")
        for it in range(1, settings.iterations):
            r1, r2 = rng.random((n, dim)), rng.random((n, dim))
            v = (settings.inertia * v + settings.c1 * r1 * (best_x - x)
                 + settings.c2 * r2 * (best_x[g] - x))  # Eq. (36)
            v = np.clip(v, -vmax, vmax)
            x = np.clip(x + v, lo, hi)
            evs = values(x)
            f = np.array([e.value for e in evs])
            for i in np.flatnonzero(f < best_f):
                best_x[i], best_f[i], best_ev[i] = x[i], f[i], evs[i]
            g = int(np.argmin(best_f))
            history.append(best_f[g])
            bar.set(it + 1, best=f"{best_f[g]:.6g}")
    except BaseException:
        if own_pool is not None:
            own_pool.terminate()
        raise
    finally:
        bar.close()
    if own_pool is not None:
        own_pool.close()
    return _result("pso", problem, 10.0 ** best_x[g], best_ev[g], evaluations, start, history)


# -- CasADi ------------------------------------------------------------------------------

class _BudgetSpent(Exception):
    """Raised inside the optimiser's callback when the evaluation budget is used up."""


#: Objective value returned to the optimiser where a design has no stabilising solution.
INFEASIBLE_VALUE = 1e300


class CasadiObjective:
    """The CasADi objective and gradient of one problem (``z = log10 theta``).

    Parameters
    ----------
    problem : TuningProblem
    """

    def __init__(self, problem: TuningProblem):
        self.problem = problem
        self.function = casadi_objective_function(problem.objective, problem.n_states,
                                                  problem.n_voltages)
        self.data = (problem.a, problem.b, problem.x0, problem.output, problem.voltage_scale,
                     problem.voltage_weight, problem.voltage_limits_v)
        self.evaluations = 0

    def __call__(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        """Objective and gradient at ``z = log10(theta)``; :data:`INFEASIBLE_VALUE` and a
        zero gradient where the CARE has no stabilising solution.

        Parameters
        ----------
        z : numpy.ndarray, shape (n + m,)
        """
        self.evaluations += 1
        z = np.asarray(z, dtype=float)
        try:
            j, grad = self.function(z, *self.data)
        except RuntimeError:
            return INFEASIBLE_VALUE, np.zeros_like(z)
        value = float(j)
        if not np.isfinite(value):
            return INFEASIBLE_VALUE, np.zeros_like(z)
        return value, np.asarray(grad, dtype=float).ravel()


def tune_casadi(problem: TuningProblem, starts: np.ndarray | None = None,
                max_evaluations: int = CASADI_EVALUATIONS, seed: int = 0,
                progress: bool = False) -> TuningResult:
    """Gradient-based tuning with CasADi derivatives (L-BFGS-B on log10 of the weights).

    Parameters
    ----------
    problem : TuningProblem
    starts : numpy.ndarray, optional
        Starting weights, one row each (e.g. a PSO result). Default: all weights 1, then
        seeded random points, until ``max_evaluations`` is spent.
    max_evaluations : int
        Budget of objective-and-gradient evaluations over all starts (the final NumPy
        evaluation of the best point, for its figures, is not counted).
    seed : int
    progress : bool
        Show a progress bar of the evaluation budget on stderr (only if it is a terminal).

    Returns
    -------
    TuningResult
    """
    from scipy.optimize import minimize

    rng = np.random.default_rng(check_seed(seed))
    max_evaluations = integer("max_evaluations", max_evaluations, minimum=1)
    lo, hi = np.log10(problem.lower), np.log10(problem.upper)
    if starts is None:
        fixed = [np.zeros(problem.dimension).clip(lo, hi)]
    else:
        starts = np.atleast_2d(np.asarray(starts, dtype=float))
        if starts.shape[1] != problem.dimension or np.any(starts <= 0):
            raise ModelError(f"starts: rows of {problem.dimension} positive weights, got "
                             f"shape {starts.shape}")
        fixed = [np.log10(s) for s in starts]
    objective = CasadiObjective(problem)
    history, best_z, best_f = [], None, np.inf
    start_time = time.perf_counter()
    bar = Progress(max_evaluations, f"CasADi {problem.objective}", enabled=progress,
                   unit="evaluation")

    def tracked(z):
        nonlocal best_z, best_f
        if objective.evaluations >= max_evaluations:
            raise _BudgetSpent
        f, g = objective(z)
        if f < best_f:
            best_f, best_z = f, np.array(z, dtype=float)
        history.append(best_f)
        bar.update(1, best=f"{best_f:.6g}")
        return f, g

    with threadpool_limits(1), bar:
        k = 0
        while objective.evaluations < max_evaluations:
            z0 = fixed[k] if k < len(fixed) else lo + (hi - lo) * rng.random(problem.dimension)
            k += 1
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
        if best_z is None:
            raise ModelError("tune_casadi: no start gave a stabilising design")
        theta = 10.0 ** best_z
        best = evaluate(problem, theta)
    return _result("casadi", problem, theta, best, objective.evaluations, start_time, history)


def default_workers() -> int:
    """Processes worth using for a PSO here: the idle cores, at most 2
    (:func:`acld.study.pool.idle_cores`; a PSO evaluation is about a millisecond, so more
    workers gain little against the cost of starting them)."""
    return min(2, idle_cores())


# -- Weights files -----------------------------------------------------------------------

def weights_document(result: TuningResult, problem: TuningProblem, model) -> dict:
    """What ``acld tune --output`` writes: the weights and what they were tuned for.

    Parameters
    ----------
    result : TuningResult
    problem : TuningProblem
    model : ReducedModel
        The model tuned on (its state and input names, frequencies, normalisation).

    Returns
    -------
    dict
        ``format, q (per state), r (per voltage), objective, method, value, problem,
        model``.
    """
    return {"format": WEIGHTS_FORMAT, "q": result.q.tolist(), "r": result.r.tolist(),
            "objective": result.objective, "method": result.method, "value": result.value,
            "release_voltage_v": result.evaluation.release_voltage_v.tolist(),
            "problem": problem.summary(),
            "model": {"state_names": list(model.state_names),
                      "voltage_names": list(model.input_names[model.voltage_columns]),
                      "frequencies_hz": model.frequencies_hz.tolist(),
                      "normalisation": model.normalisation,
                      "reference_displacement_m": model.reference_displacement,
                      "voltage_scale_v": model.voltage_scale,
                      "voltage_ratings_v": list(model.voltage_ratings_v)}}
