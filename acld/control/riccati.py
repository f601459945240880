"""Stage: control. The continuous-time algebraic Riccati equation (CARE), solved and then
verified, whatever solver found the solution.

``A^T X + X A - X G X + Q = 0`` with ``G = B R^-1 B^T``; the stabilising solution makes
``A_cl = A - B K``, ``K = R^-1 B^T X``, stable.

Solvers (:func:`solve_care`)
    ``"scipy"``: ``scipy.linalg.solve_continuous_are`` (QZ on the extended pencil,
    balanced); ``"slycot"``: SLICOT's ``SB02MD`` (Schur vectors of the Hamiltonian); and
    ``"schur"``: our own Laub method (:func:`solve_care_schur`, the value behind the
    CasADi route).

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
      of ``X`` (within the rounding of ``Res``, which this estimate includes). Where it
      exceeds the tolerance, ``X + D`` is tried and verified again (refinement), as long
      as each step gains at least a factor 2.
    - the condition estimate ``kappa = ||Omega^-1|| (||Q||_F + 2 ||A||_F ||X||_F +
      ||G||_F ||X||_F^2) / ||X||_F``, ``Omega(Z) = A_cl^T Z + Z A_cl`` (Byers,
      "Numerical condition of the algebraic Riccati equation", Contemp. Math. 47, 1985;
      Kenney and Hewer, SIAM J. Control Optim. 28, 1990): the relative error of ``X`` is at
      most about ``kappa * eta``. ``||Omega^-1||`` is estimated from below by one power
      step of ``Omega^-* Omega^-1`` and by ``1 / min |lambda_i + lambda_j|`` over the
      closed-loop poles (exact for a normal closed loop), the larger of the two.

Everything after the solve happens in the real Schur basis of ``A_cl`` (one ``dgees``,
which also gives the closed-loop eigenvalues): the Lyapunov solves are ``trsyl`` on the
quasi-triangular factor, and Frobenius norms need no transformation back.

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
from scipy.linalg.lapack import dgees, dtrsyl

from acld.control.care_solvers import (SOLVERS, auto_order, gain, is_diagonal,  # noqa: F401
                                       no_stabilising, slycot_available, solve_care,
                                       solve_care_schur, solve_care_slycot)
from acld.errors import NumericalError

#: Largest accepted estimate of the relative (Frobenius) error of ``X``.
FORWARD_TOLERANCE = 1e-8
#: Largest accepted backward error (a backward-stable solver reaches about 1e-15).
BACKWARD_TOLERANCE = 1e-10
#: Most Newton refinement steps.
MAX_NEWTON_STEPS = 4
#: From this many states on, the verification reuses a Schur form it has (SLICOT's
#: Hamiltonian's, an earlier candidate's) where that shows the figures; below, where a
#: Schur form costs less than the bookkeeping, every candidate gets its own.
CHORD_STATES = 24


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
        Eigenvalues of ``A - B K`` (all with negative real part); on SLICOT's route the
        Hamiltonian's stable eigenvalues, which they equal to within the rounding of the
        verified solution (python-control's ``E``).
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


def _fro(m: np.ndarray) -> float:
    flat = m.ravel()
    return math.sqrt(flat @ flat)


def _no_select(*_):  # dgees needs a selection callback even when it does not sort
    return 0


def _lyapunov_schur(t: np.ndarray, c: np.ndarray, adjoint: bool = False) -> np.ndarray:
    """``Y`` with ``T^T Y + Y T = C`` (``T Y + Y T^T = C`` if ``adjoint``), ``T``
    quasi-triangular (LAPACK ``trsyl``, which scales the right side to avoid overflow)."""
    y, scale, info = dtrsyl(t, t, c, trana="N" if adjoint else "T",
                            tranb="T" if adjoint else "N")
    if info < 0 or not scale > 0:
        raise NumericalError(f"Riccati: Lyapunov solve failed (trsyl info {info}, "
                             f"scale {scale:.3g})")
    return y if scale == 1.0 else y / scale


class _Norms:
    """The norms of the data the figures are relative to."""

    def __init__(self, a, b, q, r):
        diagonal = is_diagonal(r)
        self.r_diagonal = np.diagonal(r)[:, None] if diagonal else None
        self.a, self.q = _fro(a), _fro(q)
        if b.shape[1] == 1:  # G = b b^T / r: both norms are b^T b / r
            self.g = self.g_two = float(b[:, 0] @ b[:, 0]) / float(r[0, 0])
            return
        w = b / np.sqrt(np.diagonal(r)) if diagonal else \
            sla.solve_triangular(np.linalg.cholesky(r), b.T, lower=True).T
        # G = B R^-1 B^T = W W^T: its norms are those of the m x m W^T W.
        wtw = w.T @ w
        self.g = _fro(wtw)
        self.g_two = float(np.linalg.eigvalsh(wtw)[-1]) if wtw.size else 0.0


class _Basis:
    """An orthogonal ``Z`` and a quasi-triangular ``T`` with ``A_cl(X0) = Z T Z^T + E``,
    ``||E||_F <= mismatch``: the real Schur basis every Lyapunov solve happens in."""

    def __init__(self, x0, a_cl0, z, t, poles, mismatch: float, own: bool):
        self.x0, self.a_cl0, self.z, self.t, self.poles = x0, a_cl0, z, t, poles
        self.mismatch = mismatch
        self.own = own  # poles: A_cl(X0)'s own (dgees), else the Hamiltonian's
        self.stable = bool(poles.real.max() < 0) and math.isfinite(mismatch)
        self.inv_norm = None  # ||Omega_T^-1||, estimated by the first check in this basis
        self._pole_bound = None

    @property
    def pole_bound(self) -> float:
        """``1 / min |lambda_i + lambda_j|`` over ``T``'s eigenvalues (Omega_T's): a lower
        bound of ``||Omega_T^-1||``."""
        if self._pole_bound is None:
            re, im = self.poles.real, self.poles.imag
            smallest = ((re[:, None] + re[None, :])**2 + (im[:, None] + im[None, :])**2).min()
            self._pole_bound = 1.0 / math.sqrt(smallest) if smallest > 0 else math.inf
        return self._pole_bound

    @classmethod
    def schur(cls, a_cl, x) -> _Basis:
        """The closed loop's own real Schur form (one ``dgees``)."""
        t, _, wr, wi, z, _, info = dgees(_no_select, a_cl)
        if info != 0:
            raise NumericalError(f"Riccati: Schur form of the closed loop failed "
                                 f"(dgees info {info})")
        return cls(x, a_cl, z, t, wr + 1j * wi, 0.0, True)

    @classmethod
    def hamiltonian(cls, a_cl, x, hint) -> _Basis:
        """The closed loop's Schur form from SLICOT's ordered Schur form ``S`` of the
        Hamiltonian with vectors ``U``: ``A U11 - G U21 = U11 S11`` gives
        ``A_cl = U11 S11 U11^-1 = Z (R S11 R^-1) Z^T`` with ``U11 = Z R`` (QR), and
        ``R S11 R^-1`` is quasi-triangular with ``S11``'s blocks: a QR factorisation and
        two triangular products instead of a Schur decomposition. ``mismatch`` is
        measured, not assumed."""
        s, u, w = hint
        n = x.shape[0]
        s11 = s[:n, :n]
        z, rr = np.linalg.qr(u[:n, :n])
        t = np.triu(sla.solve_triangular(rr, (rr @ s11).T, trans="T",
                                         check_finite=False).T, -1)
        diagonal = np.arange(n - 1)
        single = np.diagonal(s11, -1) == 0
        t[diagonal[single] + 1, diagonal[single]] = 0.0
        mismatch = _fro(a_cl - z @ t @ z.T)
        return cls(x, a_cl, z, t, w[:n], mismatch if math.isfinite(mismatch) else math.inf,
                   False)


class _Check:
    """The verification figures of one candidate ``X`` (module docstring) in a Schur
    basis (its own closed loop's where ``basis`` is None): the backward error and the
    Newton correction; :meth:`prove` adds the condition estimate and the proven forward
    error. In another candidate's basis (or the Hamiltonian's) the correction is a chord
    step, and the difference of the two closed loops enters every bound (Banach's
    lemma: ``||Omega_X^-1|| <= ||Omega_T^-1|| / (1 - delta)``)."""

    def __init__(self, a, b, q, r, norms: _Norms, x, basis: _Basis | None = None,
                 hint=None):
        self.x, self.norms = x, norms
        btx = b.T @ x
        self.gain = k = btx / norms.r_diagonal if norms.r_diagonal is not None else \
            np.linalg.solve(r, btx)
        self.a_cl = a_cl = a - b @ k
        if not np.isfinite(a_cl).all():
            raise NumericalError("Riccati: the solution is not finite")
        if basis is None:
            basis = _Basis.schur(a_cl, x) if hint is None else \
                _Basis.hamiltonian(a_cl, x, hint)
        self.basis = basis
        xa = x @ a
        self.residual = res = xa + xa.T - btx.T @ k + q
        self.x_norm = x_norm = _fro(x)
        self.scale = norms.q + 2 * norms.a * x_norm + norms.g * x_norm**2
        self.residual_norm = _fro(res)
        self.backward_error = self.residual_norm / self.scale if self.scale > 0 else 0.0
        self.forward_error = self.condition = self.kantorovich = self.step = math.inf
        # ||Omega_X - Omega_T|| <= 2 ||A_cl(X) - Z T Z^T||_2 <= perturbation.
        drift = 0.0 if x is basis.x0 else _fro(a_cl - basis.a_cl0)
        self.perturbation = 2 * (basis.mismatch + drift)
        # delta < 1: Omega is invertible all the way from T to this closed loop, so no
        # eigenvalue crossed the imaginary axis (lambda + conj(lambda) = 0 would make
        # it singular): the closed loop is as stable as T. (Checked first with the
        # cheap lower bound of ||Omega_T^-1||: a basis too far away costs no solve.)
        self.delta = 0.0 if self.perturbation == 0 else \
            (basis.inv_norm or basis.pole_bound) * self.perturbation
        self.stable = basis.stable and self.delta < 1
        if not self.stable:
            return
        # Newton correction in the Schur basis: T^T D~ + D~ T = -Z^T Res Z.
        z = basis.z
        self.correction = d = _lyapunov_schur(basis.t, -(z.T @ res @ z))
        self.d_norm = d_norm = _fro(d)
        self.step = d_norm / x_norm if x_norm > 0 else (0.0 if d_norm == 0 else math.inf)
        if basis.inv_norm is None:
            basis.inv_norm = self._inverse_norm()
        if self.perturbation:
            self.delta = basis.inv_norm * self.perturbation
            self.stable = self.delta < 1

    def _inverse_norm(self) -> float:
        """``||Omega_T^-1||`` estimated from below, the larger of: the correction over
        the residual; one power step of ``Omega^-* Omega^-1`` from the correction (or
        from ``Omega^-1(I)`` where the residual is exactly zero), usually within a few;
        ``1 / min |lambda_i + lambda_j|`` (Omega's eigenvalues), exact for a normal
        closed loop, e.g. lightly damped modal coordinates, where the power step can be
        3x low, far low for a non-normal one, where the power step is not."""
        d, d_norm, t = self.correction, self.d_norm, self.basis.t
        start = d if d_norm > 0 else _lyapunov_schur(t, np.eye(t.shape[0]))
        return max(d_norm / self.residual_norm if d_norm > 0 else 0.0,
                   _fro(_lyapunov_schur(t, start / _fro(start), adjoint=True)),
                   self.basis.pole_bound)

    def prove(self) -> _Check:
        """Bound the error by Newton-Kantorovich and estimate the condition number."""
        if not self.stable or math.isfinite(self.condition):
            return self
        inv_norm, g_two = self.basis.inv_norm, self.norms.g_two
        # beta >= ||Omega_X^-1||, eta >= the exact Newton correction's norm.
        beta = inv_norm / (1 - self.delta)
        eta = self.d_norm / (1 - self.delta)
        # Newton-Kantorovich: with gamma = 2 ||G||_2 (the Lipschitz constant of the
        # derivative), h = beta gamma eta <= 1/2 proves an exact solution within
        # eta (1 - sqrt(1 - 2 h)) / h <= 2 eta of X.
        self.kantorovich = h = 2 * beta * g_two * eta
        if self.x_norm > 0:
            self.condition = beta * self.scale / self.x_norm
            if h <= 0.5:
                radius = 2 / (1 + math.sqrt(1 - 2 * h)) * eta
                # ... and the stabilising one: Omega stays invertible out to it.
                if inv_norm * (self.perturbation + 2 * g_two * radius) < 1:
                    self.forward_error = radius / self.x_norm
        elif self.d_norm == 0:
            self.forward_error = 0.0
        return self

    def accepted(self, tolerance: float) -> bool:
        return (self.stable and self.step <= tolerance
                and self.backward_error <= BACKWARD_TOLERANCE
                and self.prove().forward_error <= tolerance)

    def refined(self) -> np.ndarray:
        z = self.basis.z
        x = self.x + z @ self.correction @ z.T
        return 0.5 * (x + x.T)

    def poles(self) -> np.ndarray:
        """The closed-loop eigenvalues: the basis' where they are this closed loop's (or
        the Hamiltonian's), else computed."""
        basis = self.basis
        if not basis.own or self.x is basis.x0:
            return basis.poles
        return np.linalg.eigvals(self.a_cl)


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
    with np.errstate(all="ignore"):  # overflow shows as a non-finite figure, refused
        try:
            return _verify(a, b, q, r, x, solver, tolerance, hint)
        except NumericalError:
            scale = _balancing(a, b, r, x)
            if scale is None:
                raise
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
    if hint is not None and not check.stable:  # the Hamiltonian's basis shows too little
        check = _Check(a, b, q, r, norms, x)
    for step in range(MAX_NEWTON_STEPS + 1):
        if not check.stable:
            raise no_stabilising(a, b, f"{solver}: closed loop not stable, max Re(E) = "
                                       f"{check.poles().real.max():.4g}")
        if check.accepted(tolerance):
            return RiccatiSolution(check.x, check.gain, check.poles(), check.backward_error,
                                   check.forward_error, check.condition, step, solver)
        if step == MAX_NEWTON_STEPS:
            break
        candidate = _refine(a, b, q, r, norms, check)
        if candidate is None:
            break
        check = candidate
    raise NumericalError(
        f"Riccati ({solver}): the solution cannot be verified to relative error "
        f"{tolerance:.0e}: {_figures(check.prove())}, after {step} Newton "
        f"step{'s' if step != 1 else ''}")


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
