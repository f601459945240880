"""Stage: control. LQR (paper section 4.1) with SciPy or CasADi solving the Riccati equation.

``J = 1/2 int (x^T Q x + u^T R u) dt``, ``u = -K x``, ``K = R^-1 B^T S`` with ``S`` the
stabilising solution of ``A^T S + S A - S B R^-1 B^T S + Q = 0``. :func:`lqr` follows
python-control: it returns ``(K, S, E)``, ``E`` the closed-loop eigenvalues.

``method="scipy"`` calls ``scipy.linalg.solve_continuous_are``. ``method="casadi"`` solves
the CARE as a root-finding problem (Newton on the upper triangle of ``S``), started from
the Lyapunov solution of the open loop when ``A`` is stable (Kleinman's start, which
converges to the stabilising root) and from SciPy's solution otherwise; derivatives with
respect to the weights then follow from the implicit function theorem (see
``acld.tune``). The CasADi function is built once per problem size and reused.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.linalg as sla

from .errors import ModelError, NumericalError
from .modal import oscillatory_indices

METHODS = ("scipy", "casadi")
#: Relative CARE residual above which a solution is rejected.
RESIDUAL_TOLERANCE = 1e-8


def _matrix(name: str, value, shape: tuple[int, int]) -> np.ndarray:
    m = np.atleast_2d(np.asarray(value, dtype=float))
    if m.shape != shape:
        raise ModelError(f"{name}: must have shape {shape}, got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ModelError(f"{name}: must be finite")
    return m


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
    for name, m in (("Q", q), ("R", r)):
        if np.max(np.abs(m - m.T)) > 1e-12 * max(np.max(np.abs(m)), 1e-300):
            raise ModelError(f"{name}: must be symmetric")
    q_min = np.linalg.eigvalsh(q).min()
    if q_min < -1e-12 * max(np.max(np.abs(q)), 1e-300):
        raise ModelError(f"Q: must be positive semi-definite (smallest eigenvalue {q_min:.3g})")
    r_min = np.linalg.eigvalsh(r).min()
    if r_min <= 0:
        raise ModelError(f"R: must be positive definite (smallest eigenvalue {r_min:.3g})")
    return q, r


def care_residual(a, b, q, r, s) -> float:
    """Relative CARE residual.

    Parameters
    ----------
    a, b, q, r, s : numpy.ndarray
        The equation's matrices and a candidate solution ``S``.

    Returns
    -------
    float
        ``||A^T S + S A - S B R^-1 B^T S + Q|| / (||Q|| + 2 ||A|| ||S||)``.
    """
    res = a.T @ s + s @ a - s @ b @ np.linalg.solve(r, b.T @ s) + q
    scale = np.linalg.norm(q) + 2 * np.linalg.norm(a) * np.linalg.norm(s)
    return float(np.linalg.norm(res) / max(scale, 1e-300))


def _uncontrollable_unstable(a, b) -> list[complex]:
    """Eigenvalues with Re >= 0 that fail the PBH rank test."""
    lam = np.linalg.eigvals(a)
    bad = []
    for mu in lam[lam.real >= -1e-12 * np.abs(lam).max()]:
        pbh = np.hstack([a - mu * np.eye(a.shape[0]), b])
        sv = np.linalg.svd(pbh, compute_uv=False)
        if sv[-1] <= 1e-10 * sv[0]:
            bad.append(mu)
    return bad


def _no_stabilising(a, b, detail: str) -> NumericalError:
    lam = np.linalg.eigvals(a)
    bad = _uncontrollable_unstable(a, b)
    figures = (f"uncontrollable eigenvalues with Re >= 0: "
               f"{', '.join(f'{z:.4g}' for z in bad)}" if bad else
               f"max Re(eig A) = {lam.real.max():.4g}")
    return NumericalError(f"Riccati: no stabilising solution ({detail}; {figures})")


def lqr(a, b, q, r, method: str = "scipy"):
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
    method : {"scipy", "casadi"}
        Riccati solver.

    Returns
    -------
    K : numpy.ndarray, shape (m, n)
        Gain, ``K = R^-1 B^T S``.
    S : numpy.ndarray, shape (n, n)
        Stabilising solution of the CARE.
    E : numpy.ndarray, shape (n,)
        Closed-loop eigenvalues of ``A - B K``.

    Raises
    ------
    ModelError
        For invalid weights, shapes or method.
    NumericalError
        If the CARE has no stabilising solution (with the uncontrollable unstable
        eigenvalues), or the solution fails its residual or stability check.
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    n = a.shape[0]
    a = _matrix("A", a, (n, n))
    b = np.asarray(b, dtype=float)
    b = b.reshape(n, -1) if b.ndim < 2 else b
    b = _matrix("B", b, (n, b.shape[1]))
    q, r = validate_weights(q, r, n, b.shape[1])
    if method == "scipy":
        try:
            s = sla.solve_continuous_are(a, b, q, r)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise _no_stabilising(a, b, f"SciPy: {exc}") from None
    elif method == "casadi":
        s = solve_care_casadi(a, b, q, r)
    else:
        raise ModelError(f"method: unknown {method!r} (choose from {', '.join(METHODS)})")
    s = 0.5 * (s + s.T)
    k = np.linalg.solve(r, b.T @ s)
    e = np.linalg.eigvals(a - b @ k)
    residual = care_residual(a, b, q, r, s)
    if not np.all(np.isfinite(s)) or residual > RESIDUAL_TOLERANCE:
        raise _no_stabilising(a, b, f"{method}: relative residual {residual:.2e}")
    if e.real.max() >= 0:
        raise _no_stabilising(a, b, f"{method}: closed loop not stable, "
                                    f"max Re(E) = {e.real.max():.4g}")
    return k, s, e


@lru_cache(maxsize=16)
def care_rootfinder(n: int, m: int):
    """CasADi Newton rootfinder for the CARE of size ``(n, m)`` (built once, cached).

    Unknowns: the upper triangle of ``X = S / p_scale``; parameters: ``vec(A), vec(B),
    vec(Q), vec(R), p_scale, t_scale``. The residual is divided by ``t_scale * p_scale``
    (time scaled by a reference rate) so that its tolerance is relative.
    """
    import casadi as ca

    iu = np.triu_indices(n)
    x = ca.SX.sym("x", len(iu[0]))
    a, b = ca.SX.sym("a", n, n), ca.SX.sym("b", n, m)
    q, r = ca.SX.sym("q", n, n), ca.SX.sym("r", m, m)
    p_scale, t_scale = ca.SX.sym("p_scale"), ca.SX.sym("t_scale")
    s = _symmetric_from_upper(ca, x, n, iu) * p_scale
    res = (a.T @ s + s @ a - s @ b @ ca.solve(r, b.T) @ s + q) / (t_scale * p_scale)
    g = ca.vertcat(*[res[i, j] for i, j in zip(*iu)])
    params = ca.vertcat(ca.vec(a), ca.vec(b), ca.vec(q), ca.vec(r), p_scale, t_scale)
    return ca.rootfinder("care", "newton", {"x": x, "p": params, "g": g},
                         {"abstol": 1e-13, "max_iter": 100, "error_on_fail": True})


def _symmetric_from_upper(ca, x, n, iu):
    s = ca.SX.zeros(n, n)
    for k, (i, j) in enumerate(zip(*iu)):
        s[i, j] = x[k]
        s[j, i] = x[k]
    return s


def kleinman_start(a, b, q, r) -> np.ndarray:
    """A start from which Newton converges to the stabilising CARE root.

    Parameters
    ----------
    a, b, q, r : numpy.ndarray
        The CARE's matrices.

    The open-loop Lyapunov solution ``A^T S + S A + Q = 0`` when ``A`` is stable (the
    first step of Kleinman's iteration with ``K = 0``); otherwise SciPy's solution.
    """
    if np.linalg.eigvals(a).real.max() < 0:
        return sla.solve_continuous_lyapunov(a.T, -q)
    try:
        return sla.solve_continuous_are(a, b, q, r)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise _no_stabilising(a, b, f"no stabilising start: {exc}") from None


def solve_care_casadi(a, b, q, r, start: np.ndarray | None = None) -> np.ndarray:
    """Solve the CARE with the cached CasADi rootfinder.

    Parameters
    ----------
    a, b, q, r : numpy.ndarray
    start : numpy.ndarray, optional
        Initial ``S``; default :func:`kleinman_start`.

    Returns
    -------
    numpy.ndarray
        ``S``.

    Raises
    ------
    NumericalError
        If Newton does not converge.
    """
    n, m = b.shape
    s0 = kleinman_start(a, b, q, r) if start is None else start
    p_scale = max(float(np.max(np.abs(s0))), 1e-300)
    t_scale = max(float(np.max(np.abs(np.linalg.eigvals(a)))), 1e-300)
    iu = np.triu_indices(n)
    params = np.concatenate([a.ravel("F"), b.ravel("F"), q.ravel("F"), r.ravel("F"),
                             [p_scale, t_scale]])
    solver = care_rootfinder(n, m)
    try:
        x = np.asarray(solver(s0[iu] / p_scale, params)).ravel()
    except RuntimeError as exc:
        raise _no_stabilising(a, b, f"CasADi Newton failed: {str(exc).splitlines()[0]}") \
            from None
    s = np.zeros((n, n))
    s[iu] = x * p_scale
    return s + np.triu(s, 1).T


def closed_loop_modes(eigenvalues: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz) and damping ratios of the oscillatory closed-loop eigenvalues,
    ascending in frequency.

    Parameters
    ----------
    eigenvalues : array_like of complex
    """
    lam = np.asarray(eigenvalues)[oscillatory_indices(eigenvalues)]
    return np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam)


def design_lqr(model, q, r, method: str = "scipy"):
    """LQR on a :class:`~acld.truncate.ReducedModel` with its documented scaling.

    ``Q`` weighs the model's (scaled) modal states and ``R`` the voltage in units of
    ``model.voltage_scale`` (100 V by default), so ``Q = I`` and ``R = 1`` mean "1 mm of
    modal tip displacement costs as much as 100 V".

    Parameters
    ----------
    model : ReducedModel
    q : array_like
        ``(n, n)`` matrix or the ``n`` diagonal entries.
    r : array_like or float
        ``(m, m)`` matrix or scalar for one patch.
    method : {"scipy", "casadi"}

    Returns
    -------
    K : numpy.ndarray
        Gain in volts per state unit (``u [V] = -K x``).
    S : numpy.ndarray
        Riccati solution in the scaled units.
    E : numpy.ndarray
        Closed-loop eigenvalues.
    """
    n, m = model.a.shape[0], model.n_voltages
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        if q.size != n:
            raise ModelError(f"Q: needs {n} diagonal entries, got {q.size}")
        if np.any(q < 0):
            raise ModelError("Q: diagonal entries must be >= 0")
        q = np.diag(q)
    r = np.asarray(r, dtype=float)
    if r.ndim == 0:
        r = np.full((m, m), 0.0) + np.eye(m) * float(r)
    k_hat, s, e = lqr(model.a, model.control_input_matrix(), q, r, method=method)
    return k_hat * model.voltage_scale, s, e
