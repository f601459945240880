"""Stage: control. LQR (paper section 4.1) with SciPy, SLICOT or CasADi behind the Riccati
equation; every solution verified (:mod:`acld.control.riccati`).

``J = 1/2 int (x^T Q x + u^T R u) dt``, ``u = -K x``, ``K = R^-1 B^T S`` with ``S`` the
stabilising solution of ``A^T S + S A - S B R^-1 B^T S + Q = 0``. :func:`lqr` follows
python-control: it returns ``(K, S, E)``, ``E`` the closed-loop eigenvalues, and
the default ``method="auto"`` (the one default of every Riccati solve in acld) tries the
optional fast backend (SLICOT, ``slycot``) and falls back to SciPy where SLICOT finds no
stabilising solution or its answer fails the verification. The returned triple also
carries the verification figures (``.riccati``: the solver used, backward error, proven
forward error, condition estimate, Newton refinement steps).

``method="scipy"``
    ``scipy.linalg.solve_continuous_are`` (QZ on the extended pencil, balanced).
``method="slycot"``
    SLICOT's ``SB02MD`` (Schur vectors of the Hamiltonian) through ``slycot``; an
    optional dependency (``pip install acld[fast]``): asking for it without ``slycot``
    raises.
``method="casadi"``
    The CasADi function :func:`~acld.control.adjoints.care_function` (our own ordered
    Schur form of the Hamiltonian, with an exact derivative).

Whatever the method, the solution is checked the same way (backward error, a Newton
step's forward-error estimate, refinement where it helps, a condition estimate) and
refused with those figures where it cannot be shown accurate to
:data:`~acld.control.riccati.FORWARD_TOLERANCE`. The CasADi blocks of the tuner live in
:mod:`acld.control.adjoints` (re-exported here).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg.blas import ddot

from acld.checks import one_of
from acld.control.adjoints import (CARE_FUNCTION_SOLVERS, care_function,  # noqa: F401
                                   lyapunov_function, min_damping_function,
                                   solve_care_casadi, solve_lyapunov)
from acld.control.riccati import (RiccatiSolution, care, is_diagonal,  # noqa: F401
                                  slycot_available, verify_care)
from acld.control.riccati import solve_care as _solve_care
from acld.control.riccati import solve_care_schur  # noqa: F401
from acld.errors import ModelError
from acld.modes.modal import oscillatory_indices

METHODS = ("auto", "scipy", "slycot", "casadi")


def default_method() -> str:
    """The one default of every Riccati solve (lqr, lqg, tuning, every law): ``"auto"``,
    SLICOT where installed, then SciPy where SLICOT's answer fails
    (:mod:`acld.control.care_solvers`)."""
    return "auto"


def _finite(m: np.ndarray) -> bool:
    # (A finite sum of squares proves every entry finite at a third of isfinite's cost;
    # an overflowing one, entries above 1e154, is decided entry by entry.)
    flat = m.ravel(order="K")
    return not flat.size or math.isfinite(ddot(flat, flat)) or bool(np.isfinite(m).all())


def _matrix(name: str, value, shape: tuple[int, int]) -> np.ndarray:
    m = np.asarray(value, dtype=float)
    if m.ndim != 2:
        m = np.atleast_2d(m)
    if m.shape != shape:
        raise ModelError(f"{name}: must have shape {shape}, got {m.shape}")
    if not _finite(m):
        raise ModelError(f"{name}: must be finite")
    return m


def _check_weight(name: str, m: np.ndarray) -> None:
    """``Q`` symmetric positive semi-definite, ``R`` symmetric positive definite."""
    d = m.diagonal()
    # (A diagonal weight, the common case, is symmetric and needs no eigen-solve.)
    if m.shape[0] == 1 or np.count_nonzero(m) == np.count_nonzero(d):
        smallest = float(d.min())
    else:
        if not np.array_equal(m, m.T) and \
                np.max(np.abs(m - m.T)) > 1e-12 * max(np.max(np.abs(m)), 1e-300):
            raise ModelError(f"{name}: must be symmetric")
        smallest = float(np.linalg.eigvalsh(m).min())
    if name == "Q" and smallest < 0 and smallest < -1e-12 * max(np.max(np.abs(m)), 1e-300):
        raise ModelError(f"Q: must be positive semi-definite (smallest eigenvalue "
                         f"{smallest:.3g})")
    if name == "R" and smallest <= 0:
        raise ModelError(f"R: must be positive definite (smallest eigenvalue "
                         f"{smallest:.3g})")


def validate_weights(q, r, n_states: int, n_inputs: int) -> tuple[np.ndarray, np.ndarray]:
    """Check ``Q`` (symmetric PSD, ``n x n``) and ``R`` (symmetric PD, ``m x m``).

    Parameters
    ----------
    q, r : array_like
        The weights.
    n_states, n_inputs : int
        Expected sizes.

    Returns
    -------
    tuple of numpy.ndarray
        ``(Q, R)`` as 2-D float arrays.

    Raises
    ------
    ModelError
        Naming the weight and the rule it breaks.
    """
    q = _matrix("Q", q, (n_states, n_states))
    r = _matrix("R", r, (n_inputs, n_inputs))
    _check_weight("Q", q)
    _check_weight("R", r)
    return q, r


def solve_care(a, b, q, r, method: str | None = None) -> np.ndarray:
    """The bare CARE solve of :func:`lqr` (no argument checks, no verification).

    Parameters
    ----------
    a, b, q, r : numpy.ndarray
        ``(n, n), (n, m), (n, n), (m, m)`` float arrays.
    method : {None, "auto", "scipy", "slycot", "casadi"}
        See :func:`lqr`; ``"auto"`` falls back to SciPy where SLICOT finds no
        stabilising solution.

    Returns
    -------
    numpy.ndarray
        ``S``.

    Raises
    ------
    NumericalError
        Where the solver finds no stabilising solution.
    """
    method = default_method() if method is None else method
    if method == "casadi":
        return solve_care_casadi(a, b, q, r)
    return _solve_care(a, b, q, r, method)


class LqrResult(tuple):
    """``(K, S, E)`` as python-control returns it, with the verification figures.

    Parameters
    ----------
    solution : RiccatiSolution
        The verified solution: ``S``, ``E`` and (unless ``gain`` is given) ``K``.
    gain : numpy.ndarray, optional
        ``K`` in other units (:func:`design_lqr`: volts per state unit).

    Attributes
    ----------
    riccati : RiccatiSolution
        Backward error, estimated forward error, condition estimate, refinement steps.
    """

    def __new__(cls, solution: RiccatiSolution, gain=None):
        k = solution.gain if gain is None else gain
        result = super().__new__(cls, (k, solution.x, solution.poles))
        result.riccati = solution
        return result


def lqr(a, b, q, r, method: str | None = "auto") -> LqrResult:
    """Linear quadratic regulator.

    .. math:: J = \\frac{1}{2}\\int_0^\\infty (x^T Q x + u^T R u)\\,dt, \\quad u = -K x

    Parameters
    ----------
    a : array_like, shape (n, n)
        State matrix.
    b : array_like, shape (n, m)
        Input matrix.
    q : array_like, shape (n, n)
        State weight, symmetric positive semi-definite.
    r : array_like or float, shape (m, m)
        Input weight, symmetric positive definite.
    method : {"auto", None, "scipy", "slycot", "casadi"}
        Riccati solver; ``"auto"`` (or ``None``): SLICOT where installed, then SciPy
        where SLICOT finds no stabilising solution or its answer fails the verification
        (``.riccati.solver`` says which gave the answer, ``.riccati.fallback`` why).

    Returns
    -------
    LqrResult
        ``(K, S, E)``: the gain ``K = R^-1 B^T S`` (``m x n``), the stabilising solution
        ``S`` of the CARE and the closed-loop eigenvalues ``E`` of ``A - B K``; its
        ``riccati`` attribute holds the verification figures.

    Raises
    ------
    ModelError
        For invalid weights, shapes or method, or ``"slycot"`` without ``slycot``.
    NumericalError
        If the CARE has no stabilising solution (with the uncontrollable unstable
        eigenvalues), or the solution cannot be verified to the tolerance (with its
        backward error, estimated forward error and condition estimate).
    """
    if method != "auto":
        method = default_method() if method is None else one_of("method", method, METHODS)
    a = np.asarray(a, dtype=float)
    n = a.shape[0] if a.ndim == 2 else 1
    if n == 0 or a.size == 0:
        raise ModelError(f"A: needs at least one state, got shape {a.shape}")
    a = _matrix("A", a, (n, n))
    b = np.asarray(b, dtype=float)
    b = b.reshape(n, -1) if b.ndim < 2 else b
    b = _matrix("B", b, (n, b.shape[1]))
    q, r = validate_weights(q, r, n, b.shape[1])
    if method == "casadi":
        return LqrResult(verify_care(a, b, q, r, solve_care_casadi(a, b, q, r), method))
    return LqrResult(care(a, b, q, r, method))


def closed_loop_modes(eigenvalues: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz) and damping ratios of the oscillatory closed-loop eigenvalues,
    ascending in frequency.

    Parameters
    ----------
    eigenvalues : array_like of complex
        Closed-loop eigenvalues (rad/s).
    """
    lam = np.asarray(eigenvalues)[oscillatory_indices(eigenvalues)]
    return np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam) + 0.0  # (no -0.0)


def diagonal_weights(model, q, r) -> tuple[np.ndarray, np.ndarray]:
    """``(Q, R)`` as matrices from the forms :func:`design_lqr` accepts.

    Parameters
    ----------
    model : ReducedModel
        Gives the sizes (``n_states``, ``n_voltages``).
    q : array_like
        ``(n, n)`` matrix, the ``n`` diagonal entries, or one number for ``Q = q I``.
    r : array_like
        ``(m, m)`` matrix, the ``m`` diagonal entries (one per voltage), or one number
        for ``R = r I``.

    Returns
    -------
    tuple of numpy.ndarray

    Raises
    ------
    ModelError
        If a length does not match the model, or a diagonal entry is out of range.
    """
    n, m = model.n_states, model.n_voltages
    out = []
    rules = {"Q": "must be positive semi-definite", "R": "must be positive definite"}
    for name, w, size in (("Q", q, n), ("R", r, m)):
        w = np.asarray(w, dtype=float)
        if w.ndim == 0:
            w = np.full(size, float(w))
        if w.ndim == 1:
            if w.size != size:
                raise ModelError(f"{name}: needs {size} diagonal entries, got {w.size}")
            bad = w < 0 if name == "Q" else w <= 0
            if np.any(bad) or not np.all(np.isfinite(w)):
                raise ModelError(f"{name}: {rules[name]} (diagonal "
                                 f"{', '.join(f'{v:g}' for v in w)})")
            w = np.diag(w)
        out.append(w)
    return out[0], out[1]


def design_lqr(model, q, r, method: str | None = "auto"):
    """LQR on a :class:`~acld.reduce.models.ReducedModel` with its documented scaling.

    ``Q`` weighs the model's (scaled) modal states and ``R`` each patch voltage in units
    of ``model.voltage_scale`` (100 V by default), so ``Q = I`` and ``R = 1`` mean "1 mm
    of modal tip displacement costs as much as 100 V".

    Parameters
    ----------
    model : ReducedModel
    q : array_like
        ``(n, n)`` matrix, the ``n`` diagonal entries, or one number.
    r : array_like
        ``(m, m)`` matrix, one entry per voltage, or one number for every voltage.
    method : {"auto", None, "scipy", "slycot", "casadi"}
        See :func:`lqr`.

    Returns
    -------
    LqrResult
        ``(K, S, E)``: the gain in volts per state unit (``u [V] = -K x``), the Riccati
        solution in the scaled units and the closed-loop eigenvalues; ``.riccati`` the
        verification figures.
    """
    q, r = diagonal_weights(model, q, r)
    result = lqr(model.a, model.control_input_matrix(), q, r, method=method)
    return LqrResult(result.riccati, gain=result[0] * model.voltage_scale)

