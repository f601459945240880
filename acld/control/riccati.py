"""Stage: control. The continuous-time algebraic Riccati equation (CARE), solved and then
verified, whatever solver found the solution.

``A^T X + X A - X G X + Q = 0`` with ``G = B R^-1 B^T``; the stabilising solution makes
``A_cl = A - B K``, ``K = R^-1 B^T X``, stable.

Solvers (:mod:`acld.control.care_solvers`)
    ``"scipy"``: ``scipy.linalg.solve_continuous_are`` (QZ on the extended pencil,
    balanced); ``"slycot"``: SLICOT's ``SB02MD`` (Schur vectors of the Hamiltonian);
    ``"schur"``: our own Laub method (:func:`solve_care_schur`, the value behind the
    CasADi route); and ``"auto"``, the default of :func:`care` and of every Riccati solve
    in acld: SLICOT where installed, SciPy where SLICOT's answer fails.

Verification (:func:`verify_care`), the same for every solver
    - the backward error ``eta = ||Res(X)||_F / (||Q||_F + 2 ||A||_F ||X||_F +
      ||G||_F ||X||_F^2)``, ``Res(X)`` the left-hand side: the relative perturbation of
      the data that ``X`` solves exactly, to first order (Ghavimi and Laub, "Backward
      error, sensitivity, and refinement of computed solutions of algebraic Riccati
      equations", Numer. Linear Algebra Appl. 2, 1995). A backward-stable solver gives
      ``eta`` near the rounding unit; it says nothing about the error of ``X`` itself.
    - the forward error, estimated by one Newton (Kleinman) step: the correction ``D``
      solving ``A_cl^T D + D A_cl = -Res(X)`` is, to first order, the error of ``X``
      (Newton converges quadratically), so ``||D||_F / ||X||_F`` is the relative error
      of ``X``, up to the rounding of the computed ``Res``, which no figure bounds: at
      the rounding floor the estimate can be a few times low (a review found 1.2e-14 for
      a true 4.2e-14, 30 badly scaled states), far inside the tolerance. Where it
      exceeds the tolerance, ``X + D`` is tried and verified again (refinement), as long
      as each step gains at least a factor 2.
    - the condition estimate ``kappa = ||Omega^-1|| (||Q||_F + 2 ||A||_F ||X||_F +
      ||G||_F ||X||_F^2) / ||X||_F``, ``Omega(Z) = A_cl^T Z + Z A_cl`` (Byers,
      "Numerical condition of the algebraic Riccati equation", Contemp. Math. 47, 1985;
      Kenney and Hewer, SIAM J. Control Optim. 28, 1990): the relative error of ``X`` is at
      most about ``kappa * eta``. ``||Omega^-1||`` is estimated from below by one power
      step of ``Omega^-* Omega^-1`` and by ``1 / min |lambda_i + lambda_j|`` over the
      closed-loop poles (exact for a normal closed loop), the larger of the two.

    - the proof, Newton-Kantorovich: with ``beta >= ||Omega^-1||``, ``gamma = 2 ||G||_2``
      and ``eta`` the Newton correction's norm, ``h = beta gamma eta <= 1/2`` proves an
      exact solution within ``2 eta / (1 + sqrt(1 - 2 h))`` of ``X``, and the stabilising
      one while ``Omega`` stays invertible out to it.

Everything after the solve happens in a real Schur basis ``A_cl ~ Z T Z^T``: the Lyapunov
solves are ``trsyl`` on the quasi-triangular ``T``, and Frobenius norms need no
transformation back. The basis is the closed loop's own (one ``dgees``, which also gives
the closed-loop eigenvalues), or, to save that decomposition (a quarter of SB02MD's time),
one already at hand: SLICOT's ordered Schur form of the Hamiltonian gives the closed
loop's (``A_cl = U11 S11 U11^-1``, so with ``U11 = Z R`` the product ``Z^T A_cl Z`` is
quasi-triangular up to rounding), and a
refinement step can stay in the previous candidate's basis (a chord step). The
difference ``E`` between the closed loop and ``Z T Z^T`` is measured and enters every
figure by Banach's lemma (``delta = ||Omega_T^-1|| 2 ||E||_2 < 1``: ``||Omega^-1|| <=
||Omega_T^-1|| / (1 - delta)``, the Newton correction at most ``1 / (1 - delta)`` times
the one computed, and no eigenvalue crossed the imaginary axis on the way from ``T``, so
the closed loop is stable). Where ``delta`` is not below 1, the borrowed basis still
guides up to :data:`GUIDED_STEPS` refinement steps, and the proof is made in the closed
loop's own basis (at 200 states SLICOT's answer is 6e-4 off: four such steps, then one
Schur form, instead of three).

A solution whose estimated forward error stays above :data:`FORWARD_TOLERANCE` after
refinement, or whose backward error is above :data:`BACKWARD_TOLERANCE`, is refused with
a :class:`~acld.errors.NumericalError` naming those figures.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from acld.control.care_solvers import (SOLVERS, auto_order, gain, is_diagonal,  # noqa: F401
                                       no_stabilising, slycot_available, solve_care,
                                       solve_care_schur, solve_care_slycot)
from acld.control.riccati_check import (BACKWARD_TOLERANCE, _Basis, _Check,  # noqa: F401
                                        _fro, _lyapunov_schur, _Norms, _residual)
from acld.errors import NumericalError

#: Largest accepted estimate of the relative (Frobenius) error of ``X``.
FORWARD_TOLERANCE = 1e-8
#: Most Newton refinement steps (after the guided ones, :data:`GUIDED_STEPS`).
MAX_NEWTON_STEPS = 4
#: From this many states on, the verification reuses a Schur form it has (SLICOT's
#: Hamiltonian's, an earlier candidate's) where that shows the figures; below, where a
#: Schur form costs less than the bookkeeping, every candidate gets its own.
CHORD_STATES = 24
#: Most refinement steps in a Schur basis that cannot prove the figures (:func:`_guided`).
GUIDED_STEPS = 4


@dataclass(frozen=True)
class RiccatiSolution:
    """A verified stabilising CARE solution and the figures that show it.

    Attributes
    ----------
    x : numpy.ndarray, shape (n, n)
        The solution (symmetric).
    gain : numpy.ndarray, shape (m, n)
        ``K = R^-1 B^T X``.
    poles : numpy.ndarray, shape (n,)
        Eigenvalues of ``A - B K`` (all with negative real part).
    backward_error : float
        ``eta`` (module docstring).
    forward_error : float
        Proven bound of the relative error ``||X - X_exact||_F / ||X||_F``.
    condition : float
        ``kappa``, the estimated relative condition number of the equation.
    newton_steps : int
        Refinement steps taken (0: the solver's answer met the tolerance as it was).
    solver : str
        The solver that gave the starting solution.
    fallback : str
        Why ``"auto"`` did not use its first solver (SLICOT's refusal); empty otherwise.
    """

    x: np.ndarray
    gain: np.ndarray
    poles: np.ndarray
    backward_error: float
    forward_error: float
    condition: float
    newton_steps: int
    solver: str
    fallback: str = ""

    def as_dict(self) -> dict:
        """The verification figures as plain numbers (what ``acld lqr`` and ``acld control
        --law lqg`` report): ``solver``, ``fallback``, ``backward_error``,
        ``forward_error``, ``condition``, ``newton_steps``."""
        return {"solver": self.solver, "fallback": self.fallback,
                "backward_error": float(self.backward_error),
                "forward_error": float(self.forward_error),
                "condition": float(self.condition), "newton_steps": int(self.newton_steps)}


def verify_care(a, b, q, r, x, solver: str = "scipy",
                tolerance: float = FORWARD_TOLERANCE, hint=None) -> RiccatiSolution:
    """Verify (and where needed refine) a candidate stabilising CARE solution.

    Parameters
    ----------
    a, b, q, r : numpy.ndarray
        The equation's matrices, ``(n, n), (n, m), (n, n), (m, m)``, finite.
    x : numpy.ndarray
        The candidate, e.g. from :func:`solve_care`.
    solver : str
        Its origin, for the messages and the result.
    tolerance : float
        Largest accepted estimated relative forward error.
    hint : tuple, optional
        SLICOT's ordered Schur form of the Hamiltonian (``solve_care_slycot(...,
        schur=True)``): the closed loop's Schur basis is derived from it instead of
        computed (used where it shows the figures; otherwise the closed loop's own).

    Returns
    -------
    RiccatiSolution

    Raises
    ------
    NumericalError
        If the closed loop is not stable, the backward error exceeds
        :data:`BACKWARD_TOLERANCE`, or the estimated forward error stays above
        ``tolerance`` after refinement; the message gives the figures.
    """
    x = np.asarray(x, dtype=float)
    try:
        if _moderate(a, b, q, r, x):  # (NumPy's errstate costs 5% of an 8-state LQR)
            return _verify(a, b, q, r, x, solver, tolerance, hint)
        with np.errstate(all="ignore"):  # overflow shows as a non-finite figure, refused
            return _verify(a, b, q, r, x, solver, tolerance, hint)
    except NumericalError:
        with np.errstate(all="ignore"):
            scale = _balancing(a, b, r, x)
        if scale is None:
            raise
    with np.errstate(all="ignore"):
        # Retried on the same equation in the balanced states x' = x / scale: A' = S^-1 A S,
        # B' = S^-1 B, Q' = S Q S, X' = S X S. A badly scaled closed loop (a roll-off
        # filter's states beside scaled modal ones) has eigenvalues its unbalanced Schur
        # form misplaces by hundreds of 1/s; powers of 2 make the change of variables exact,
        # so the figures are those of an equivalent equation.
        solution = _verify(a * (scale[None, :] / scale[:, None]), b / scale[:, None],
                           q * np.outer(scale, scale), r, x * np.outer(scale, scale),
                           solver, tolerance)
    inverse = 1.0 / scale
    return dataclasses.replace(solution, x=solution.x * np.outer(inverse, inverse),
                               gain=solution.gain * inverse[None, :])


def _moderate(a, b, q, r, x) -> bool:
    """Whether no step of :func:`_verify` can overflow or divide by zero: every norm
    below 1e30 and ``R`` diagonal with entries above 1e-30 bound each product of the
    verification far below the largest float (four factors: 1e120 times ``n^2``, and the
    Lyapunov solves scale their right sides themselves), so NumPy has nothing to warn of
    and its warnings need not be silenced. (NaN fails every comparison.)"""
    if max(_fro(a), _fro(b), _fro(q), _fro(x)) < 1e30 and is_diagonal(r):
        return bool(r.diagonal().min() > 1e-30)
    return False


def _balancing(a, b, r, x) -> np.ndarray | None:
    """The diagonal scaling (powers of 2) that balances the candidate's closed loop, or
    ``None`` where it is already balanced."""
    if not np.isfinite(x).all():
        return None
    a_cl = a - b @ gain(r, b, 0.5 * (x + x.T))
    if not np.isfinite(a_cl).all():
        return None
    _, (scale, _) = sla.matrix_balance(a_cl, permute=False, separate=True)
    return None if np.all(scale == 1.0) else scale


def _verify(a, b, q, r, x, solver, tolerance, hint=None) -> RiccatiSolution:
    if not np.isfinite(x).all():
        raise no_stabilising(a, b, f"{solver}: solution not finite")
    x = 0.5 * (x + x.T)
    norms = _Norms(a, b, q, r)
    check = _Check(a, b, q, r, norms, x, hint=hint if x.shape[0] >= CHORD_STATES else None)
    first = 0
    if not check.stable and not check.basis.own:  # the Hamiltonian's basis proves too little
        guided = _guided(a, b, q, r, norms, x, check.basis, tolerance) \
            if check.basis.stable else None
        if guided is not None:  # ... but it led the way: the proof starts there
            check = _Check(a, b, q, r, norms, guided[0])
            first = guided[1]
        if guided is None or not check.stable:
            check, first = _Check(a, b, q, r, norms, x), 0
    # (Steps after the guided ones have their own budget: a poor borrowed basis leaves
    # a start Newton steps in the closed loop's own basis finish.)
    for step in range(first, first + MAX_NEWTON_STEPS + 1):
        if not check.stable:
            raise no_stabilising(a, b, f"{solver}: closed loop not stable, max Re(E) = "
                                       f"{check.poles().real.max():.4g}")
        if check.accepted(tolerance):
            poles = check.poles()
            if not poles.real.max() < 0:  # (proven stable: its eigenvalues must agree)
                raise no_stabilising(a, b, f"{solver}: closed-loop eigenvalue with Re = "
                                           f"{poles.real.max():.4g} despite the proof")
            return RiccatiSolution(check.x, check.gain, poles, check.backward_error,
                                   check.forward_error, check.condition, step, solver)
        if step == first + MAX_NEWTON_STEPS:
            break
        candidate = _refine(a, b, q, r, norms, check)
        if candidate is None:
            break
        check = candidate
    raise NumericalError(
        f"Riccati ({solver}): the solution cannot be verified to relative error "
        f"{tolerance:.0e}: {_figures(check.prove())}, after {step} Newton "
        f"step{'s' if step != 1 else ''}")


def _guided(a, b, q, r, norms, x, basis: _Basis, tolerance: float):
    """``(X, steps)`` after up to :data:`GUIDED_STEPS` refinement steps in a Schur basis
    that cannot prove anything (SLICOT's Hamiltonian one where it is too far from the
    closed loop for Banach's lemma: a lightly damped mode makes ``||Omega^-1||`` large),
    each a Lyapunov solve without a new Schur form; ``None`` where they do not converge.
    Only a starting point: the proof is made in the closed loop's own basis."""
    z, t = basis.z, basis.t
    x_norm = _fro(x)
    if not x_norm > 0:  # (X = 0, e.g. Q = 0: no relative step to guide; the own basis)
        return None
    # Where the proof can succeed: a correction within the tolerance and within
    # Newton-Kantorovich's h <= 1/2 (with the lower bound of ||Omega^-1||), with margin.
    growth = basis.pole_bound * norms.g_two * x_norm  # (0 where G = 0, or underflowed)
    enough = 0.1 * (min(tolerance, 0.25 / growth) if growth > 0 else tolerance)
    previous, steps = math.inf, 0
    while steps < GUIDED_STEPS:
        # (The residual in the original coordinates: in Z's, A~ = Z^T A Z is a
        # perturbed equation, whose solution an ill-conditioned CARE moves by 1e-7.)
        _, res = _residual(a, b, q, r, norms, x)
        d = z @ _lyapunov_schur(t, -(z.T @ res @ z)) @ z.T
        size = _fro(d) / x_norm
        if not size < 0.5 * previous:  # (NaN included)
            return None
        x, steps = 0.5 * ((x + d) + (x + d).T), steps + 1
        if previous < math.inf and size * size / previous <= enough:  # the next, at this rate
            break
        previous = size
    return x, steps


def _refine(a, b, q, r, norms, check: _Check) -> _Check | None:
    """The next candidate ``X + D``, checked in the same Schur basis (a chord step: no
    new Schur form), else in its own (a Newton step); ``None`` where neither at least
    halves the correction. Refinement helps only while each step does: it stops at the
    rounding floor, or outside Newton's region of fast convergence."""
    x = check.refined()
    for basis in ((check.basis, None) if x.shape[0] >= CHORD_STATES else (None,)):
        try:
            candidate = _Check(a, b, q, r, norms, x, basis)
        except NumericalError:
            return None
        if candidate.stable and candidate.step < 0.5 * check.step:
            return candidate
    return None


def _figures(check: _Check) -> str:
    error = (f"estimated relative error {check.forward_error:.2e}"
             if math.isfinite(check.forward_error) else
             f"first-order error {check.step:.2e} not proven (Newton-Kantorovich "
             f"h = {check.kantorovich:.2e} > 0.5)")
    return (f"{error}, backward error {check.backward_error:.2e}, condition estimate "
            f"{check.condition:.2e}")


def care(a, b, q, r, solver: str = "auto",
         tolerance: float = FORWARD_TOLERANCE) -> RiccatiSolution:
    """Solve the CARE with ``solver`` and verify the solution (:func:`verify_care`).

    Parameters
    ----------
    a, b, q, r : numpy.ndarray
        ``(n, n), (n, m), (n, n), (m, m)`` finite float arrays, ``Q`` and ``R``
        symmetric, ``R`` positive definite.
    solver : {"auto", "scipy", "slycot", "schur"}
        See :mod:`acld.control.care_solvers`; ``"auto"``: SLICOT where installed, then
        SciPy where SLICOT finds no stabilising solution or its answer fails the
        verification (the result's ``solver`` and ``fallback`` say which and why).
    tolerance : float
        Largest accepted estimated relative forward error.

    Returns
    -------
    RiccatiSolution

    Raises
    ------
    NumericalError
        Where the solver finds no stabilising solution, or the solution fails its
        verification (for ``"auto"``, where every solver's does).
    """
    if solver != "auto":
        if solver == "slycot":
            x, hint = solve_care_slycot(a, b, q, r, schur=True)
            return verify_care(a, b, q, r, x, solver, tolerance, hint)
        return verify_care(a, b, q, r, solve_care(a, b, q, r, solver), solver, tolerance)
    *first, last = auto_order()
    refusals = []
    for name in first:
        try:
            return care(a, b, q, r, name, tolerance)
        except NumericalError as exc:
            refusals.append(f"{name}: {exc}")
    fallback = "; ".join(refusals)
    try:
        solution = care(a, b, q, r, last, tolerance)
    except NumericalError as exc:
        raise NumericalError(f"{exc} (first {fallback})" if fallback else str(exc)) from None
    return dataclasses.replace(solution, fallback=fallback)
