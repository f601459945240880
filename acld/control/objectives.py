"""Objectives for tuning the LQR weights (paper sections 4.2-4.3): one registry, one
definition per objective for both tuners.

The design variables are ``theta = (q_1, ..., q_n, r_1, ..., r_m)``: ``Q = diag(q)`` on the
documented (scaled) modal states and ``R = diag(r)``, one weight per patch voltage in
units of ``V_ref``. Every objective is "lower is better" and is evaluated from a reference
initial condition ``x0``: by default the static deflection under a tip load whose tip
displacement is the release deflection, i.e. the paper's free vibration after the load is
withdrawn.

Each objective is written once, as a formula over a small set of operations
(:class:`NumpyOps` or :class:`CasadiOps`): evaluated with NumPy/SciPy it is the PSO's
objective and the reference; built with CasADi it gives the same value and its exact
gradient by reverse mode through :func:`acld.control.lqr.care_function` (its value from
SLICOT where installed, else our Schur solver),
:func:`acld.control.lqr.lyapunov_function` and :func:`acld.control.lqr.min_damping_function`
(implicit-function-theorem adjoints, one Lyapunov solve each). Adding an objective is one
decorated function in this file; an unknown name raises.

``"paper"``
    The paper's literal fitness, the optimal LQR index ``J = 1/2 x0^T S(Q, R) x0``. It is
    ill-posed: the optimal cost falls as the weights fall, so minimising it drives every
    weight to its lower bound (docs/paper-notes.md). Kept for comparison.
``"closed_loop"`` (default)
    A closed-loop cost with evaluation weights that do not move with the design:
    ``J = int_0^inf ((y_tip / d_ref)^2 + w_u |V / V_ref|^2) dt`` for the release from
    ``x0``, computed exactly from a Lyapunov equation ``A_cl^T P + P A_cl + W = 0``
    (``J = x0^T P x0``), times ``1 + 100 sum_i e_i^2`` where
    ``e_i = max(0, Vbar_i / V_max,i - 1)`` is the excess over patch ``i``'s rating of
    ``Vbar_i``, a bound on ``|V_i(t)|`` for every ``t >= 0`` (:func:`peak_voltage_bound`).
``"damping"``
    ``-min_k zeta_k``: the lowest closed-loop damping ratio of the retained modes,
    maximised, plus ``10 sum_i e_i^2`` for the same limits.

Voltage limits and the release deflection
    ``V_max,i`` is each patch's actuator rating, ``model.voltage_ratings_v`` (from
    ``[patches.piezo] max_voltage``; by default
    :data:`acld.model.config.DEFAULT_MAX_FIELD_V_PER_M` x the piezo thickness, 381 V for the
    paper's 0.762 mm layer). The default release deflection is
    :data:`acld.model.config.RELEASE_DISPLACEMENT_M` = 1 mm at the tip (the same release
    for tune, lqr, sweep and optimise): the reference amplitude that
    docs/paper-notes.md takes for the modal normalisation ("scale it by a reference of 1 mm", the
    normalisation that gives the paper's orders of magnitude), L/260 for the paper's
    0.2616 m beam, a free-vibration amplitude a lab rig reaches and a controller must
    handle without exceeding its rating. (The previous default, 200 V per 0.1 mm at
    release, let the tuned designs ask about 1800 V per mm of a 381 V actuator.)

    The limit is on the whole response, not on ``V_i(0)`` alone: ``x^T P x`` never
    increases along the closed loop, so ``|V_i(t)| <= V_ref sqrt(x0^T P x0 k_i P^-1
    k_i^T)``. A limit on ``V_i(0)`` alone is not enough: the structure-1 design it gave
    asked 382 V at release and 652 V 12.6 ms later (velocity feedback grows as the beam
    swings); under the bound the tuned designs peak at 359 V (PSO) and 375 V (CasADi) in
    simulation. ``acld lqr`` warns when a simulated peak exceeds a rating and
    ``--saturate`` shows what clipping does.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from acld.checks import number, one_of
from acld.control.lqr import care_function, default_method, slycot_available, solve_care
from acld.errors import AcldError, ModelError
# The one release deflection (module docstring: the choice and its source).
from acld.model.config import RELEASE_DISPLACEMENT_M
from acld.modes.modal import oscillatory_indices
from acld.reduce.models import (TIP_DISPLACEMENT, TIP_VELOCITY, ReducedModel,
                                require_tip_outputs)
# The registry and the operations live in their own modules; their names are found here
# too (acld.control.objectives.get_objective, ...), as before.
from acld.control import registry
from acld.control.ops import CasadiOps, NumpyOps
from acld.control.registry import (OBJECTIVE_KINDS, OBJECTIVES, Objective,  # noqa: F401
                                   get_objective, objectives, register_objective)

#: Reference initial conditions: release of a static tip deflection, or a tip impulse
#: (whose response energy is also the variance under white noise at the tip: the H2 norm).
INITIAL_CONDITIONS = ("release", "impulse")
#: Default evaluation weight on ``|V / V_ref|^2``.
VOLTAGE_WEIGHT = 1e-3
#: Default bounds of every weight (the paper's, section 5).
DEFAULT_BOUNDS = (0.01, 100.0)
CLOSED_LOOP_PENALTY = 100.0
DAMPING_PENALTY = 10.0


def objective(name: str, gradient: str):
    """Register ``formula`` as the objective ``name`` (a decorator).

    Parameters
    ----------
    name : str
        Registry key.
    gradient : str
        How its gradient is obtained.
    """
    def register(formula):
        register_objective(Objective(name, formula, gradient))
        return formula
    return register


@objective("paper", gradient="reverse mode through the CARE adjoint (one Lyapunov solve)")
def _paper(ops, problem, design):
    return 0.5 * ops.quad(design.s, problem.x0)


def _cost_lyapunov(ops, problem, design):
    """``P`` of the closed-loop cost: ``A_cl^T P + P A_cl + c c^T + w_u K^T K = 0``."""
    weight = ops.outer(problem.output) + problem.voltage_weight * (design.k.T @ design.k)
    return ops.lyapunov(design.a_cl, weight)


def peak_voltage_bound(ops, problem, design, p):
    """A bound on every ``|V_i(t)|``, ``t >= 0``, after the release from ``x0`` (V).

    ``x^T P x`` never increases along the closed loop (``d/dt x^T P x = -x^T W x``), and
    ``|k_i x| <= sqrt(k_i P^-1 k_i^T) sqrt(x^T P x)`` (Cauchy-Schwarz in the ``P`` inner
    product), so ``|V_i(t)| <= V_ref sqrt(x0^T P x0 * k_i P^-1 k_i^T)``.

    Parameters
    ----------
    ops : NumpyOps or CasadiOps
    problem : TuningProblem
    design : namespace
        As for an objective formula.
    p : array
        The cost's Lyapunov solution, ``A_cl^T P + P A_cl + c c^T + w_u K^T K = 0``.
    """
    return problem.voltage_scale * ops.sqrt(ops.quad(p, problem.x0)
                                            * ops.gain_norms(p, design.k))


@objective("closed_loop", gradient="reverse mode through the Lyapunov and CARE adjoints")
def _closed_loop(ops, problem, design):
    p = _cost_lyapunov(ops, problem, design)
    bound = peak_voltage_bound(ops, problem, design, p)
    excess = ops.excess_squared(bound, problem.voltage_limits_v)
    return ops.quad(p, problem.x0) * (1.0 + CLOSED_LOOP_PENALTY * excess)


@objective("damping", gradient="eigenvalue perturbation of the lowest-damped mode, then "
                               "the Lyapunov and CARE adjoints")
def _damping(ops, problem, design):
    p = _cost_lyapunov(ops, problem, design)
    bound = peak_voltage_bound(ops, problem, design, p)
    excess = ops.excess_squared(bound, problem.voltage_limits_v)
    return -ops.min_damping(design.a_cl) + DAMPING_PENALTY * excess


@dataclass(frozen=True)
class TuningProblem:
    """A weight-tuning problem on one reduced model.

    Attributes
    ----------
    objective : str
        A key of :data:`OBJECTIVES`.
    a : numpy.ndarray, shape (n, n)
        State matrix (scaled modal states).
    b : numpy.ndarray, shape (n, m)
        Voltage inputs in units of ``voltage_scale``, one column per patch.
    x0 : numpy.ndarray, shape (n,)
        Reference initial state.
    output : numpy.ndarray, shape (n,)
        ``y_tip / d_ref`` as a row on the state.
    voltage_scale : float
        ``V_ref`` (V).
    voltage_weight : float
        ``w_u``.
    voltage_limits_v : numpy.ndarray, shape (m,)
        ``V_max,i`` (V): the limit on each voltage over the response to ``x0``.
    lower, upper : numpy.ndarray, shape (n + m,)
        Bounds on ``theta``.
    reference_displacement_m : float
        ``d_ref`` (m) of the model's state normalisation (``model.reference_displacement``).
    normalisation : str
        The model's normalisation.
    release_displacement_m : float
        Tip deflection (m) of the release ``x0`` (for ``initial="impulse"``, the
        amplitude whose first-mode velocity the impulse gives).
    initial : str
        One of :data:`INITIAL_CONDITIONS`.
    """

    objective: str
    a: np.ndarray
    b: np.ndarray
    x0: np.ndarray
    output: np.ndarray
    voltage_scale: float
    voltage_weight: float
    voltage_limits_v: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    reference_displacement_m: float = 1.0
    normalisation: str = ""
    release_displacement_m: float = RELEASE_DISPLACEMENT_M
    initial: str = "release"

    @property
    def n_states(self) -> int:
        """``n``."""
        return self.a.shape[0]

    @property
    def n_voltages(self) -> int:
        """``m``: voltage inputs, one ``R`` entry each."""
        return self.b.shape[1]

    @property
    def dimension(self) -> int:
        """``n + m``, the length of ``theta``."""
        return self.n_states + self.n_voltages

    def split(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """``theta -> (q, r)``, the diagonals of ``Q`` and ``R``.

        Parameters
        ----------
        theta : array_like, shape (n + m,)
        """
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.a.shape[0] + self.b.shape[1],):
            raise ModelError(f"theta: needs {self.dimension} entries ({self.n_states} q, "
                             f"{self.n_voltages} r), got shape {theta.shape}")
        return theta[:self.n_states], theta[self.n_states:]

    def summary(self) -> dict:
        """JSON-ready description of the problem (sizes, normalisation, limits)."""
        return {"objective": self.objective, "initial": self.initial,
                "n_states": self.n_states, "n_voltages": self.n_voltages,
                "normalisation": self.normalisation,
                "reference_displacement_m": self.reference_displacement_m,
                "release_displacement_m": self.release_displacement_m,
                "voltage_scale_v": self.voltage_scale, "voltage_weight": self.voltage_weight,
                "voltage_limits_v": self.voltage_limits_v.tolist(),
                "bounds": [float(self.lower.min()), float(self.upper.max())]}


def _limits(model: ReducedModel, voltage_limit_v) -> np.ndarray:
    m = model.n_voltages
    if voltage_limit_v is None:
        ratings = np.asarray(model.voltage_ratings_v, dtype=float)
        if ratings.shape != (m,):
            raise ModelError(f"model: has {ratings.size} voltage ratings for {m} voltage "
                             f"inputs; pass voltage_limit_v")
        return ratings
    limits = np.atleast_1d(np.asarray(voltage_limit_v, dtype=float))
    if limits.size == 1:
        limits = np.full(m, limits[0])
    if limits.shape != (m,) or not np.all(np.isfinite(limits)) or np.any(limits <= 0):
        raise ModelError(f"voltage_limit_v: one positive limit or {m} (one per voltage), "
                         f"got {voltage_limit_v!r}")
    return limits


def make_problem(model: ReducedModel, objective: str = "closed_loop",
                 bounds: tuple[float, float] = DEFAULT_BOUNDS,
                 voltage_weight: float = VOLTAGE_WEIGHT,
                 voltage_limit_v=None,
                 release_displacement: float = RELEASE_DISPLACEMENT_M,
                 initial: str = "release") -> TuningProblem:
    """Set up a tuning problem for every patch voltage of ``model``.

    Parameters
    ----------
    model : ReducedModel
    objective : str
        A key of :data:`OBJECTIVES`.
    bounds : (float, float)
        Lower and upper bound of every weight (the paper: 0.01 and 100).
    voltage_weight : float
        ``w_u`` of the closed-loop objective.
    voltage_limit_v : float or sequence of float, optional
        ``V_max`` (V) over the response, one for all voltages or one per voltage; default
        each patch's rating ``model.voltage_ratings_v``.
    release_displacement : float
        Tip deflection (m) released at ``t = 0`` (default 1 mm, module docstring).
    initial : {"release", "impulse"}
        ``x0``: the static deflection under a tip load (tip displacement
        ``release_displacement``), or the state just after a tip impulse scaled so that
        the tip velocity is ``|lambda_1| release_displacement`` (the velocity of a
        first-mode vibration of that amplitude).

    Returns
    -------
    TuningProblem

    Raises
    ------
    ModelError
        For an unknown objective, bounds that are empty or non-positive, or limits that
        do not match the voltages.
    """
    get_objective(objective)
    if len(tuple(bounds)) != 2:
        raise ModelError(f"bounds: needs (lower, upper), got {bounds!r}")
    lo, hi = (float(v) for v in bounds)
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo <= 0:
        raise ModelError(f"bounds: must be positive and finite, got {bounds!r}")
    if hi <= lo:
        raise ModelError(f"bounds: empty range, lower {lo:g} >= upper {hi:g}")
    voltage_weight = number("voltage_weight", voltage_weight, positive=True)
    release = number("release_displacement", release_displacement, positive=True)
    one_of("initial", initial, INITIAL_CONDITIONS)
    if model.n_voltages < 1:
        raise ModelError("model: has no voltage input to tune")
    require_tip_outputs(model, "objective")
    limits = _limits(model, voltage_limit_v)
    f = model.disturbance_input()
    if initial == "release":
        x0 = -np.linalg.solve(model.a, f)
        tip = model.c[TIP_DISPLACEMENT] @ x0
        target = release
    else:
        x0 = f.copy()
        tip = model.c[TIP_VELOCITY] @ x0 + model.d[TIP_VELOCITY, model.disturbance_column]
        target = abs(model.eigenvalues[0]) * release
    if abs(tip) < 1e-300:
        raise ModelError("model: the tip disturbance does not reach the tip")
    d_ref = float(model.reference_displacement)
    n, m = model.n_states, model.n_voltages
    return TuningProblem(objective=objective, a=model.a, b=model.control_input_matrix(),
                         x0=x0 * (target / tip), output=model.c[TIP_DISPLACEMENT] / d_ref,
                         voltage_scale=float(model.voltage_scale),
                         voltage_weight=voltage_weight, voltage_limits_v=limits,
                         lower=np.full(n + m, lo), upper=np.full(n + m, hi),
                         reference_displacement_m=d_ref, normalisation=model.normalisation,
                         release_displacement_m=release, initial=initial)


@dataclass(frozen=True)
class Evaluation:
    """One design evaluated: the objective and the figures behind it.

    Attributes
    ----------
    value : float
        The objective (``inf`` where the design is not stabilising).
    gain_v : numpy.ndarray, shape (m, n)
        ``K`` in volts per state unit.
    release_voltage_v : numpy.ndarray, shape (m,)
        ``V_i(0)`` (V), each patch's voltage at the release from ``x0``.
    damping_ratios : numpy.ndarray
        Closed-loop damping ratios of the oscillatory modes, ascending frequency.
    stable : bool
    """

    value: float
    gain_v: np.ndarray
    release_voltage_v: np.ndarray
    damping_ratios: np.ndarray
    stable: bool

    @property
    def peak_release_voltage_v(self) -> float:
        """``max_i |V_i(0)|`` (V)."""
        return float(np.max(np.abs(self.release_voltage_v)))


def _failed(problem: TuningProblem) -> Evaluation:
    n, m = problem.n_states, problem.n_voltages
    return Evaluation(np.inf, np.zeros((m, n)), np.full(m, np.nan), np.zeros(0), False)


def evaluate(problem: TuningProblem, theta, method: str | None = None) -> Evaluation:
    """Evaluate one design with NumPy/SciPy (the reference path, and the PSO's).

    Parameters
    ----------
    problem : TuningProblem
    theta : array_like
        ``(q_1, ..., q_n, r_1, ..., r_m)``.
    method : {None, "auto", "scipy", "slycot"}
        CARE backend (see :func:`acld.control.lqr.lqr`); ``None``: the one default,
        ``"auto"`` (SLICOT where installed, SciPy where SLICOT finds no solution).

    Returns
    -------
    Evaluation
        ``value = inf`` where the Riccati equation has no stabilising solution.
    """
    q, r = problem.split(theta)
    a, b = problem.a, problem.b
    if r.min() <= 0 or q.min() < 0:
        return _failed(problem)
    try:
        s = solve_care(a, b, np.diag(q), np.diag(r), default_method() if method is None
                       else method)
    except (AcldError, np.linalg.LinAlgError, ValueError):
        return _failed(problem)
    k = (b.T @ s) / r[:, None]
    a_cl = a - b @ k
    lam = np.linalg.eigvals(a_cl)
    stable = bool(np.all(np.isfinite(lam)) and lam.real.max() < 0)
    osc = lam[oscillatory_indices(lam)] if stable else np.zeros(0, complex)
    zeta = -osc.real / np.abs(osc)
    gain_v = k * problem.voltage_scale
    v0 = -gain_v @ problem.x0
    if not stable:
        return Evaluation(np.inf, gain_v, v0, zeta, False)
    design = SimpleNamespace(s=0.5 * (s + s.T), k=k, a_cl=a_cl, release_voltage_v=v0)
    # (make_problem checked the name.)
    try:
        with np.errstate(invalid="ignore"):
            value = float(registry.OBJECTIVES[problem.objective].formula(NumpyOps, problem, design))
    except np.linalg.LinAlgError:  # e.g. a singular P in the voltage bound
        value = np.inf
    return Evaluation(value if np.isfinite(value) else np.inf, gain_v, v0, zeta, stable)


def casadi_objective_function(objective_name: str, n: int, m: int):
    """CasADi function ``(z, a, b, x0, output, voltage_scale, voltage_weight, limits) ->
    (J, dJ/dz)`` with ``theta = 10^z``, built once per objective and size (cached).

    Parameters
    ----------
    objective_name : str
        A key of :data:`OBJECTIVES`.
    n, m : int
        States and voltages.

    Returns
    -------
    casadi.Function
    """
    return _casadi_objective_function(get_objective(objective_name).name, n, m)


def _casadi_objective_function(name: str, n: int, m: int):
    key = (name, n, m)
    if key not in _CASADI_CACHE:
        import casadi as ca

        z = ca.MX.sym("z", n + m)
        sym = SimpleNamespace(a=ca.MX.sym("a", n, n), b=ca.MX.sym("b", n, m),
                              x0=ca.MX.sym("x0", n), output=ca.MX.sym("output", n),
                              voltage_scale=ca.MX.sym("voltage_scale"),
                              voltage_weight=ca.MX.sym("voltage_weight"),
                              voltage_limits_v=ca.MX.sym("voltage_limits_v", m))
        theta = 10 ** z
        q, r = theta[:n], theta[n:]
        solver = "slycot" if slycot_available() else "schur"
        s = care_function(n, m, solver)(sym.a, sym.b, ca.diag(q), ca.diag(r))
        k = ca.diag(1 / r) @ (sym.b.T @ s)
        design = SimpleNamespace(s=s, k=k, a_cl=sym.a - sym.b @ k,
                                 release_voltage_v=-sym.voltage_scale * (k @ sym.x0))
        j = registry.OBJECTIVES[name].formula(CasadiOps, sym, design)
        inputs = [z, sym.a, sym.b, sym.x0, sym.output, sym.voltage_scale, sym.voltage_weight,
                  sym.voltage_limits_v]
        names = ["z", "a", "b", "x0", "output", "voltage_scale", "voltage_weight",
                 "voltage_limits_v"]
        _CASADI_CACHE[key] = ca.Function(f"objective_{name}_{n}_{m}", inputs,
                                         [j, ca.gradient(j, z)], names, ["j", "grad"])
    return _CASADI_CACHE[key]


_CASADI_CACHE: dict = {}
