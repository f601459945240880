"""Stage: control. The bare solvers of the continuous-time algebraic Riccati equation
(CARE) ``A^T X + X A - X G X + Q = 0``, ``G = B R^-1 B^T``, unverified
(:mod:`acld.control.riccati` verifies what they return).

``"scipy"``
    ``scipy.linalg.solve_continuous_are`` (QZ on the extended pencil, balanced).
``"slycot"``
    SLICOT's ``SB02MD`` (ordered Schur form of the Hamiltonian), optional (``slycot``).
``"schur"``
    Our own Laub method (:func:`solve_care_schur`, the value behind the CasADi route).
``"auto"``, the default of every Riccati solve in acld
    SLICOT where installed (about 4x faster than SciPy at 40-200 states), and SciPy where
    SLICOT finds no stabilising solution or its answer fails the verification (e.g. the
    roll-off filter's Kalman equation on structure 1); SciPy where SLICOT is not
    installed. The result names the solver that gave it.
"""

from __future__ import annotations

import importlib.util
import warnings
from functools import lru_cache

import numpy as np
import scipy.linalg as sla

from acld.errors import ModelError, NumericalError

#: Solvers :func:`solve_care` knows; ``"auto"`` is the default (module docstring).
SOLVERS = ("auto", "scipy", "slycot", "schur")
#: SB02MD's workspace, in doubles per state (its minimum is 6).
SB02MD_WORKSPACE = 64


@lru_cache(maxsize=1)
def slycot_available() -> bool:
    """Whether the optional SLICOT backend (``slycot``) can be imported."""
    return importlib.util.find_spec("slycot") is not None


def auto_order() -> tuple[str, ...]:
    """The solvers ``"auto"`` tries, in order: SLICOT (where installed), then SciPy."""
    return ("slycot", "scipy") if slycot_available() else ("scipy",)


def is_diagonal(m: np.ndarray) -> bool:
    """Whether a square matrix has no off-diagonal non-zero.

    Parameters
    ----------
    m : numpy.ndarray
        A square matrix.
    """
    return m.shape[0] == 1 or np.count_nonzero(m) == np.count_nonzero(np.diagonal(m))


def gain(r, b, x) -> np.ndarray:
    """``K = R^-1 B^T X`` (a division where ``R`` is diagonal).

    Parameters
    ----------
    r, b, x : numpy.ndarray
        ``(m, m)``, ``(n, m)``, ``(n, n)``.

    Returns
    -------
    numpy.ndarray, shape (m, n)
    """
    btx = b.T @ x
    if is_diagonal(r):
        return btx / np.diagonal(r)[:, None]
    return np.linalg.solve(r, btx)


def input_weight(b, r) -> np.ndarray:
    """``G = B R^-1 B^T`` as ``W W^T``, ``W = B L^-T`` with ``R = L L^T`` (Cholesky; a
    division where ``R`` is diagonal): what SLICOT's ``SB02MT`` computes, without its
    wrapper's cost (a tenth of the whole LQR at 8 states).

    Parameters
    ----------
    b, r : numpy.ndarray
        ``(n, m)`` and ``(m, m)``, ``R`` symmetric positive definite.

    Returns
    -------
    numpy.ndarray, shape (n, n)
    """
    if is_diagonal(r):
        w = b / np.sqrt(np.diagonal(r))
    else:
        w = sla.solve_triangular(np.linalg.cholesky(r), b.T, lower=True).T
    return w @ w.T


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


def no_stabilising(a, b, detail: str) -> NumericalError:
    """The error for a CARE without a (usable) stabilising solution, with the figures.

    Parameters
    ----------
    a, b : numpy.ndarray
        The system, for the uncontrollable unstable eigenvalues or ``max Re(eig A)``.
    detail : str
        What the solver or the verification found.

    Returns
    -------
    NumericalError
    """
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return NumericalError(f"Riccati: no stabilising solution ({detail})")
    lam = np.linalg.eigvals(a)
    bad = _uncontrollable_unstable(a, b)
    figures = (f"uncontrollable eigenvalues with Re >= 0: "
               f"{', '.join(f'{z:.4g}' for z in bad)}" if bad else
               f"max Re(eig A) = {lam.real.max():.4g}")
    return NumericalError(f"Riccati: no stabilising solution ({detail}; {figures})")


def solve_care_schur(a, b, q, r) -> np.ndarray:
    """Stabilising CARE solution by Laub's method (ordered real Schur form of the
    Hamiltonian); the value behind the CasADi route.

    Parameters
    ----------
    a, b, q, r : numpy.ndarray
        ``(n, n), (n, m), (n, n), (m, m)``.

    Returns
    -------
    numpy.ndarray
        ``X = U21 U11^-1`` from the Schur vectors ``[U11; U21]`` of the stable subspace.

    Raises
    ------
    NumericalError
        If the Hamiltonian has eigenvalues on the imaginary axis (no ``n``-dimensional
        stable subspace) or ``U11`` is singular.
    """
    n = a.shape[0]
    g = b @ np.linalg.solve(r, b.T)
    h = np.block([[a, -g], [-q, -a.T]])
    _, u, sdim = sla.schur(h, output="real", sort="lhp")
    if sdim != n:
        raise no_stabilising(a, b, f"Schur: {sdim} of {n} Hamiltonian eigenvalues in the "
                                   f"open left half-plane")
    u11, u21 = u[:n, :n], u[n:, :n]
    rcond = 1.0 / np.linalg.cond(u11)
    if not rcond > 1e-12:
        raise no_stabilising(a, b, f"Schur: U11 singular (reciprocal condition {rcond:.2e})")
    return np.linalg.solve(u11.T, u21.T).T


@lru_cache(maxsize=1)
def _slicot():
    """SLICOT's CARE routines and error (imported once: an import statement costs a few
    microseconds even when the module is loaded, a tenth of SB02MD's time at 8 states)."""
    try:
        from slycot import sb02md
    except ImportError:
        raise ModelError("method: 'slycot' needs the optional package slycot "
                         "(pip install 'acld[fast]')") from None
    from slycot.exceptions import SlycotError

    return sb02md, SlycotError


def _fortran(m) -> np.ndarray:
    # SB02MT/SB02MD overwrite their Fortran-ordered arguments: give them copies.
    return np.array(m, dtype=float, order="F")


def solve_care_slycot(a, b, q, r, schur: bool = False):
    """Stabilising CARE solution by SLICOT's ``SB02MD`` (``slycot``, optional).

    Parameters
    ----------
    a, b, q, r : numpy.ndarray
        ``(n, n), (n, m), (n, n), (m, m)``.
    schur : bool
        Also return SLICOT's ordered Schur form of the Hamiltonian, which the
        verification turns into the closed loop's (:mod:`acld.control.riccati`).

    Returns
    -------
    numpy.ndarray or tuple
        ``X``; with ``schur``, ``(X, (S, U, w))``: the Schur form ``S`` (stable block
        first), its orthogonal vectors ``U`` and its eigenvalues ``w`` (``2n``).

    Raises
    ------
    ModelError
        Without ``slycot``.
    NumericalError
        Where SLICOT finds no stabilising solution.
    """
    sb02md, SlycotError = _slicot()
    n = b.shape[0]
    try:
        # (The workspace SLICOT asks for "optimum performance": slycot's default, its
        # minimum 6n, runs the blocked LAPACK inside unblocked, 12% slower at 200 states.)
        g = _fortran(input_weight(b, r))
        x, _, w, s, u, _ = sb02md(n, _fortran(a), g, _fortran(q), "C",
                                  ldwork=SB02MD_WORKSPACE * max(n, 1))
    except (SlycotError, ValueError, ArithmeticError) as exc:
        text = " ".join(str(exc).split()).rstrip(" ;.")
        raise no_stabilising(a, b, f"SLICOT SB02MD: {text}") from None
    return (x, (s, u, w)) if schur else x


def solve_care(a, b, q, r, solver: str = "auto") -> np.ndarray:
    """The bare CARE solve, unverified (the tuner's inner loop;
    :func:`acld.control.riccati.care` verifies).

    Parameters
    ----------
    a, b, q, r : numpy.ndarray
        ``(n, n), (n, m), (n, n), (m, m)`` float arrays.
    solver : {"auto", "scipy", "slycot", "schur"}
        See the module docstring; ``"auto"`` here falls back to SciPy where SLICOT finds
        no stabilising solution (there is no verification to fail).

    Returns
    -------
    numpy.ndarray
        ``X``.

    Raises
    ------
    NumericalError
        Where the solver (for ``"auto"``, each solver) finds no stabilising solution.
    """
    if solver == "auto":
        *first, last = auto_order()
        for name in first:
            try:
                return solve_care(a, b, q, r, name)
            except NumericalError:
                pass
        return solve_care(a, b, q, r, last)
    if solver == "slycot":  # (SLICOT does not warn)
        return solve_care_slycot(a, b, q, r)
    # (Extreme data make the solvers warn on their way to a failure or an inaccurate
    # answer; both are reported with figures instead, by the solver or the verification.)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        if solver == "schur":
            return solve_care_schur(a, b, q, r)
        try:
            return sla.solve_continuous_are(a, b, q, r)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise no_stabilising(a, b, f"SciPy: {exc}") from None
