"""Stage: control. The verification figures of one candidate CARE solution in a real
Schur basis of its closed loop (:mod:`acld.control.riccati` tells the method and uses
them): the backward error, the Newton correction, ``||Omega^-1||``, the
Newton-Kantorovich proof, and the bookkeeping of a borrowed basis (Banach's lemma)."""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
from scipy.linalg.blas import dtrmm, dtrsm
from scipy.linalg.lapack import dgees, dgeqrf, dorgqr, dtrsyl

from acld.control.care_solvers import is_diagonal
from acld.errors import NumericalError

#: Largest accepted backward error (a backward-stable solver reaches about 1e-15).
BACKWARD_TOLERANCE = 1e-10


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
        self.r_diagonal = r.diagonal().reshape(-1, 1) if diagonal else None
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


def _block_eigenvalues(s: np.ndarray) -> np.ndarray:
    """The eigenvalues of a quasi-triangular matrix from its 1x1 and 2x2 diagonal blocks."""
    d = np.diagonal(s).astype(complex)
    i = np.flatnonzero(np.diagonal(s, -1))  # a 2x2 block in rows and columns i, i + 1
    mean = 0.5 * (d[i] + d[i + 1])
    root = np.sqrt(0.25 * (d[i] - d[i + 1]) ** 2 + s[i, i + 1] * s[i + 1, i])
    d[i], d[i + 1] = mean + root, mean - root
    return d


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
            smallest = float(np.abs(np.add.outer(self.poles, self.poles)).min())
            self._pole_bound = 1.0 / smallest if smallest > 0 else math.inf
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
        s, u, _ = hint  # (slycot rounds its eigenvalues w to single precision)
        n = x.shape[0]
        s11 = s[:n, :n]
        # (LAPACK and BLAS directly: at 40 states NumPy's and SciPy's wrappers cost as
        # much as the work.)
        packed, tau, _, info = dgeqrf(u[:n, :n])
        z, _, info_q = dorgqr(packed, tau)
        rr = np.triu(packed)
        t = np.triu(dtrsm(1.0, rr, dtrmm(1.0, rr, s11), side=1), -1)  # (R S11) R^-1
        diagonal = np.arange(n - 1)
        single = np.diagonal(s11, -1) == 0
        t[diagonal[single] + 1, diagonal[single]] = 0.0
        mismatch = _fro(a_cl - z @ t @ z.T)  # (a singular U11 makes it inf or NaN)
        usable = math.isfinite(mismatch) and not (info or info_q)
        return cls(x, a_cl, z, t, _block_eigenvalues(s11), mismatch if usable else math.inf,
                   False)


def _residual(a, b, q, r, norms, x) -> tuple[np.ndarray, np.ndarray]:
    """``(K, Res(X))``: the gain and the left-hand side of the CARE."""
    btx = b.T @ x
    k = btx / norms.r_diagonal if norms.r_diagonal is not None else np.linalg.solve(r, btx)
    xa = x @ a
    return k, xa + xa.T - btx.T @ k + q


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
        self.gain, self.residual = k, res = _residual(a, b, q, r, norms, x)
        self.a_cl = a_cl = a - b @ k
        if not np.isfinite(a_cl).all():
            raise NumericalError("Riccati: the solution is not finite")
        if basis is None:
            basis = _Basis.schur(a_cl, x) if hint is None else \
                _Basis.hamiltonian(a_cl, x, hint)
        self.basis = basis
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
        """The closed-loop eigenvalues: the basis' where it is this candidate's (its own
        Schur form's, or the blocks of SLICOT's ``S11``, in double precision: within
        3e-13 of ``eig(A - B K)`` at 40-200 states), else computed."""
        if self.x is self.basis.x0:
            return self.basis.poles
        return np.linalg.eigvals(self.a_cl)
