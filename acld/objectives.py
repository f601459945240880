"""Objectives for tuning the LQR weights (paper sections 4.2-4.3), one definition for both
tuners.

The design variables are ``theta = (q_1, ..., q_n, r)``: ``Q = diag(q)`` on the documented
(scaled) modal states and ``R = r`` on the voltage in units of ``V_ref``. Every objective is
"lower is better" and is evaluated from a reference initial condition ``x0``: the static
deflection under a tip load scaled so that the tip displacement is ``d_ref`` (1 mm), i.e.
the paper's free vibration after the load is withdrawn.

``"paper"``
    The paper's literal fitness, the optimal LQR index ``J = 1/2 x0^T S(Q, R) x0``. It is
    ill-posed: the optimal cost falls as the weights fall, so minimising it drives every
    weight to its lower bound (NOTES.md). Kept for comparison.
``"closed_loop"`` (default)
    A closed-loop cost with evaluation weights that do not move with the design:
    ``J = int_0^inf ((y_tip / d_ref)^2 + w_u (V / V_ref)^2) dt`` for the release from
    ``x0``, computed exactly from a Lyapunov equation, times ``1 + 100 e^2`` where
    ``e = max(0, |V(0)| / V_max - 1)`` is the excess of the voltage at release over the
    limit ``V_max``.
``"damping"``
    ``-min_k zeta_k``: the lowest closed-loop damping ratio of the retained modes,
    maximised, plus ``10 e^2`` for the same voltage limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .errors import ModelError
from .models import ReducedModel
from .truncate import REFERENCE_DISPLACEMENT_M

OBJECTIVES = ("closed_loop", "paper", "damping")
#: Reference initial conditions: release of a static tip deflection, or a tip impulse
#: (whose response energy is also the variance under white noise at the tip: the H2 norm).
INITIAL_CONDITIONS = ("release", "impulse")
#: Default evaluation weight on (V / V_ref)^2 and voltage limit at release (V).
VOLTAGE_WEIGHT = 1e-3
VOLTAGE_LIMIT_V = 200.0
#: Tip deflection (m) from whose release the voltage limit is judged.
RELEASE_DISPLACEMENT_M = 1e-4
CLOSED_LOOP_PENALTY = 100.0
DAMPING_PENALTY = 10.0


@dataclass(frozen=True)
class TuningProblem:
    """A weight-tuning problem on one reduced model.

    Attributes
    ----------
    objective : str
        One of ``OBJECTIVES``.
    a : numpy.ndarray
        State matrix (scaled modal states).
    b : numpy.ndarray, shape (n, 1)
        Voltage input in units of ``voltage_scale``.
    x0 : numpy.ndarray
        Reference initial state (1 mm static tip deflection).
    output : numpy.ndarray, shape (n,)
        ``y_tip / d_ref`` as a row on the state.
    voltage_scale : float
        ``V_ref`` (V).
    voltage_weight : float
        ``w_u``.
    voltage_limit : float
        ``V_max`` (V) at release.
    lower, upper : numpy.ndarray
        Bounds on ``theta`` (``n + 1`` entries).
    """

    objective: str
    a: np.ndarray
    b: np.ndarray
    x0: np.ndarray
    output: np.ndarray
    voltage_scale: float
    voltage_weight: float
    voltage_limit: float
    lower: np.ndarray
    upper: np.ndarray

    @property
    def n_states(self) -> int:
        return self.a.shape[0]

    @property
    def dimension(self) -> int:
        return self.n_states + 1


def make_problem(model: ReducedModel, objective: str = "closed_loop",
                 bounds: tuple[float, float] = (0.01, 100.0),
                 voltage_weight: float = VOLTAGE_WEIGHT,
                 voltage_limit: float = VOLTAGE_LIMIT_V,
                 release_displacement: float = RELEASE_DISPLACEMENT_M,
                 initial: str = "release") -> TuningProblem:
    """Set up a tuning problem for the first patch's voltage of ``model``.

    Parameters
    ----------
    model : ReducedModel
    objective : {"closed_loop", "paper", "damping"}
    bounds : (float, float)
        Lower and upper bound of every weight (the paper: 0.01 and 100).
    voltage_weight : float
        ``w_u`` of the closed-loop objective.
    voltage_limit : float
        ``V_max`` (V) at release from a tip deflection of ``release_displacement``.
    release_displacement : float
        Tip deflection (m) whose release the voltage limit applies to.
    initial : {"release", "impulse"}
        ``x0``: the static deflection under a tip load (tip displacement ``d_ref``), or the
        state just after a tip impulse scaled so that the tip velocity is
        ``|lambda_1| d_ref`` (the velocity of a ``d_ref`` first-mode vibration).

    Returns
    -------
    TuningProblem

    Raises
    ------
    ModelError
        For an unknown objective or bounds that are empty or non-positive.
    """
    if objective not in OBJECTIVES:
        raise ModelError(f"objective: unknown {objective!r} (choose from {', '.join(OBJECTIVES)})")
    lo, hi = (float(v) for v in bounds)
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo <= 0:
        raise ModelError(f"bounds: must be positive and finite, got {bounds!r}")
    if hi <= lo:
        raise ModelError(f"bounds: empty range, lower {lo:g} >= upper {hi:g}")
    if not voltage_weight > 0:
        raise ModelError(f"voltage_weight: must be positive, got {voltage_weight!r}")
    if not voltage_limit > 0:
        raise ModelError(f"voltage_limit: must be positive, got {voltage_limit!r}")
    if not release_displacement > 0:
        raise ModelError(f"release_displacement: must be positive, got {release_displacement!r}")
    if initial not in INITIAL_CONDITIONS:
        raise ModelError(f"initial: unknown {initial!r} "
                         f"(choose from {', '.join(INITIAL_CONDITIONS)})")
    nv = model.n_voltages
    d_ref = REFERENCE_DISPLACEMENT_M
    if initial == "release":
        x0 = -np.linalg.solve(model.a, model.b[:, nv])
        tip = model.c[0] @ x0
        target = d_ref
    else:
        x0 = model.b[:, nv].copy()
        tip = model.c[1] @ x0 + model.d[1, nv]
        target = abs(model.eigenvalues[0]) * d_ref
    if abs(tip) < 1e-300:
        raise ModelError("model: the tip disturbance does not reach the tip")
    n = model.a.shape[0]
    return TuningProblem(objective=objective, a=model.a, b=model.control_input_matrix()[:, :1],
                         x0=x0 * (target / tip), output=model.c[0] / d_ref,
                         voltage_scale=model.voltage_scale, voltage_weight=float(voltage_weight),
                         # The voltage is linear in x0: judge the limit at the 1 mm x0.
                         voltage_limit=float(voltage_limit) * d_ref / release_displacement,
                         lower=np.full(n + 1, lo),
                         upper=np.full(n + 1, hi))


@dataclass(frozen=True)
class Evaluation:
    """One design evaluated: the objective and the figures behind it."""

    value: float
    gain_v: np.ndarray
    release_voltage_v: float
    damping_ratios: np.ndarray
    stable: bool


def voltage_excess(release_voltage_v: float, limit_v: float) -> float:
    """``max(0, |V(0)| / V_max - 1)``.

    Parameters
    ----------
    release_voltage_v : float
        ``V(0)`` (V).
    limit_v : float
        ``V_max`` (V).
    """
    return max(0.0, abs(release_voltage_v) / limit_v - 1.0)


def evaluate(problem: TuningProblem, theta: np.ndarray) -> Evaluation:
    """Evaluate one design with SciPy (the reference path, and the PSO's).

    Parameters
    ----------
    problem : TuningProblem
    theta : numpy.ndarray
        ``(q_1, ..., q_n, r)``.

    Returns
    -------
    Evaluation
        ``value = inf`` where the Riccati equation has no stabilising solution.
    """
    theta = np.asarray(theta, dtype=float)
    n = problem.n_states
    q, r = theta[:n], theta[n]
    a, b = problem.a, problem.b
    try:
        s = sla.solve_continuous_are(a, b, np.diag(q), np.array([[r]]))
    except (np.linalg.LinAlgError, ValueError):
        return Evaluation(np.inf, np.zeros(n), np.nan, np.zeros(0), False)
    k = (b.T @ s) / r
    a_cl = a - b @ k
    lam = np.linalg.eigvals(a_cl)
    stable = bool(lam.real.max() < 0)
    osc = lam[lam.imag > 0]
    osc = osc[np.argsort(np.abs(osc))]
    zeta = -osc.real / np.abs(osc)  # mode order (ascending frequency)
    gain_v = k[0] * problem.voltage_scale
    v0 = float(-gain_v @ problem.x0)
    if not stable:
        return Evaluation(np.inf, gain_v, v0, zeta, False)
    excess = voltage_excess(v0, problem.voltage_limit)
    if problem.objective == "paper":
        value = 0.5 * float(problem.x0 @ s @ problem.x0)
    elif problem.objective == "closed_loop":
        weight = np.outer(problem.output, problem.output) + problem.voltage_weight * (k.T @ k)
        p = sla.solve_continuous_lyapunov(a_cl.T, -weight)
        value = float(problem.x0 @ p @ problem.x0) * (1.0 + CLOSED_LOOP_PENALTY * excess**2)
    else:
        value = -float(zeta.min()) + DAMPING_PENALTY * excess**2
    return Evaluation(value, gain_v, v0, zeta, stable)
