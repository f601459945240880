"""Stage: control. The verification figures of one candidate CARE solution in a real
Schur basis of its closed loop (:mod:`acld.control.riccati` tells the method and uses
them): the backward error, the Newton correction, ``||Omega^-1||``, the
Newton-Kantorovich proof, and the bookkeeping of a borrowed basis (Banach's lemma)."""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
from scipy.linalg.blas import ddot, dnrm2
from scipy.linalg.lapack import dgees, dgeqrf, dorgqr, dtrsyl

from acld.control.care_solvers import is_diagonal
from acld.errors import NumericalError

#: Largest accepted backward error (a backward-stable solver reaches about 1e-15).
BACKWARD_TOLERANCE = 1e-10


def _fro(m: np.ndarray) -> float:
    flat = m.ravel(order="K")  # (no copy for either memory order)
    if not flat.size:
        return 0.0
    squares = ddot(flat, flat)
    # (Entries below 1e-154 square to nothing: a sum that small may have lost them all,
    # and a zero norm proves anything. BLAS's scaled nrm2 then; NaN and inf pass.)
    return math.sqrt(squares) if not squares < 1e-290 else float(dnrm2(flat))


def _no_select(*_):  # dgees needs a selection callback even when it does not sort
    return 0


#: Largest order solved by one ``trsyl``; above, :func:`_lyapunov_schur` splits in two.
LYAPUNOV_LEAF = 48


def _sylvester(t1, t2, c, adjoint: bool) -> np.ndarray:
    """``Y`` with ``T1^T Y + Y T2 = C`` (``T1 Y + Y T2^T = C`` if ``adjoint``), both
    quasi-triangular (LAPACK ``trsyl``, which scales the right side to avoid overflow)."""
    y, scale, info = dtrsyl(t1, t2, c, trana="N" if adjoint else "T",
                            tranb="T" if adjoint else "N")
    if info < 0 or not scale > 0:
        raise NumericalError(f"Riccati: Lyapunov solve failed (trsyl info {info}, "
                             f"scale {scale:.3g})")
    return y if scale == 1.0 else y / scale


def _lyapunov_schur(t: np.ndarray, c: np.ndarray, adjoint: bool = False) -> np.ndarray:
    """``Y`` with ``T^T Y + Y T = C`` (``T Y + Y T^T = C`` if ``adjoint``), ``T``
    quasi-triangular, ``C`` symmetric (so is ``Y``: only its upper blocks are read).

    Bartels-Stewart by halves: split ``T`` between two diagonal blocks, solve the
    leading (trailing, for the adjoint) half, the off-diagonal block as a Sylvester
    equation, then the other half with the coupling moved to its right side. Symmetry
    saves a quarter of the work at each level, and the coupling is matrix products:
    at 200 states 0.6 of one ``trsyl`` (LAPACK's is unblocked), the same result to
    rounding."""
    n = t.shape[0]
    if n <= LYAPUNOV_LEAF:
        return _sylvester(t, t, c, adjoint)
    k = n // 2 + (t[n // 2, n // 2 - 1] != 0)  # (not through a 2x2 block)
    t11, t12, t22 = t[:k, :k], t[:k, k:], t[k:, k:]
    if adjoint:  # T11 Y11 + T12 Y21 + Y11 T11^T + Y12 T12^T = C11, ...
        y22 = _lyapunov_schur(t22, c[k:, k:], True)
        y12 = _sylvester(t11, t22, c[:k, k:] - t12 @ y22, True)
        w = t12 @ y12.T
        y11 = _lyapunov_schur(t11, c[:k, :k] - w - w.T, True)
    else:  # T11^T Y11 + Y11 T11 = C11, T11^T Y12 + Y12 T22 = C12 - Y11 T12, ...
        y11 = _lyapunov_schur(t11, c[:k, :k])
        y12 = _sylvester(t11, t22, c[:k, k:] - y11 @ t12, False)
        w = t12.T @ y12
        y22 = _lyapunov_schur(t22, c[k:, k:] - w - w.T)
    y = np.empty_like(c, dtype=float)
    y[:k, :k], y[:k, k:], y[k:, :k], y[k:, k:] = y11, y12, y12.T, y22
    return y


class _Norms:
    """The norms of the data the figures are relative to."""

    def __init__(self, a, b, q, r):
        diagonal = is_diagonal(r)
        # (K = R^-1 B^T X by a division, R's diagonal as a column.)
        self.r_diagonal = (r if r.shape[0] == 1 else r.diagonal().reshape(-1, 1)) \
            if diagonal else None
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


def _block_upper(m: np.ndarray, like: np.ndarray) -> np.ndarray:
    """``M`` above the diagonal blocks of the quasi-triangular ``like`` (its 1x1 and 2x2
    blocks included), zero below."""
    t = np.triu(m)
    blocks = np.flatnonzero(np.diagonal(like, -1))  # (a 2x2 block in rows i, i + 1)
    t[blocks + 1, blocks] = m[blocks + 1, blocks]
    return t


class _Basis:
    """An orthogonal ``Z`` and a quasi-triangular ``T`` with ``A_cl(X0) = Z T Z^T + E``,
    ``||E||_F <= mismatch``: the real Schur basis every Lyapunov solve happens in."""

    def __init__(self, x0, a_cl0, z, t, poles, mismatch: float, own: bool):
        self.x0, self.a_cl0, self.z, self.t, self.poles = x0, a_cl0, z, t, poles
        self.mismatch = mismatch
        self.own = own  # poles: A_cl(X0)'s own (dgees), else the Hamiltonian's
        self.largest = float(poles.real.max())  # (the largest real part)
        self.stable = self.largest < 0 and math.isfinite(mismatch)
        self.inv_norm = None  # ||Omega_T^-1||, estimated by the first check in this basis
        self._pole_bound = None

    @property
    def pole_bound(self) -> float:
        """``1 / min |lambda_i + lambda_j|`` over ``T``'s eigenvalues (Omega_T's): a lower
        bound of ``||Omega_T^-1||``."""
        if self._pole_bound is None:
            poles, largest = self.poles, self.largest
            # With every Re < 0, |l_i + l_j| >= |Re l_i| + |Re l_j|, and a real matrix's
            # poles come in conjugate pairs (l + conj(l) = 2 Re l): the minimum is twice
            # the smallest |Re|, found in O(n) instead of O(n^2).
            smallest = -2.0 * largest if largest < 0 else \
                float(np.abs(np.add.outer(poles, poles)).min())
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
        """The closed loop's Schur basis from SLICOT's ordered Schur form ``S`` of the
        Hamiltonian with vectors ``U``: ``A U11 - G U21 = U11 S11`` gives
        ``A_cl = U11 S11 U11^-1 = Z (R S11 R^-1) Z^T`` with ``U11 = Z R`` (QR), so
        ``M = Z^T A_cl Z`` is quasi-triangular with ``S11``'s blocks, up to rounding:
        ``T`` is ``M`` above its blocks, the part below is the ``mismatch``, measured, not
        assumed. A QR factorisation and two products instead of a Schur decomposition.
        (``T = R S11 R^-1`` itself would carry ``U11``'s condition number into all of
        ``T``: at 200 states, refinement steps in its basis gain a factor 250 each, in
        this one 5e4.)"""
        s, u, _ = hint  # (slycot rounds its eigenvalues w to single precision)
        n = x.shape[0]
        # (LAPACK directly: at 40 states NumPy's and SciPy's wrappers cost as much as
        # the work.)
        packed, tau, _, info = dgeqrf(u[:n, :n])
        z, _, info_q = dorgqr(packed, tau)
        m = z.T @ (a_cl @ z)
        t = _block_upper(m, s[:n, :n])
        # ||A_cl - Z T Z^T|| = ||M - T|| (Z orthogonal), plus the products' rounding.
        # (A singular U11 makes it inf or NaN.)
        mismatch = _fro(m - t) + 2 * n * np.finfo(float).eps * _fro(a_cl)
        usable = math.isfinite(mismatch) and not (info or info_q)
        return cls(x, a_cl, z, t, _block_eigenvalues(t), mismatch if usable else math.inf,
                   False)


def _residual(a, b, q, r, norms, x) -> tuple[np.ndarray, np.ndarray]:
    """``(K, Res(X))``: the gain and the left-hand side of the CARE."""
    btx = b.T @ x
    k = btx / norms.r_diagonal if norms.r_diagonal is not None else np.linalg.solve(r, btx)
    xa = x @ a
    res = xa + xa.T
    res -= btx.T @ k  # (in place: at 8 states each temporary costs a tenth of a trsyl)
    res += q
    return k, res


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
        # (Omega^-* is linear: ||Omega^-*(S / ||S||)|| = ||Omega^-*(S)|| / ||S||.)
        return max(d_norm / self.residual_norm if d_norm > 0 else 0.0,
                   _fro(_lyapunov_schur(t, start, adjoint=True))
                   / (d_norm if d_norm > 0 else _fro(start)),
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
        Schur form's, or the blocks of ``T`` from SLICOT's Schur vectors: within 3e-14 of
        ``eig(A - B K)``, relative to the largest, on the 40-200-state beams of the
        benchmark, 1e-11 on random 24-300-state systems, as close as ``eig`` itself is to a
        30-digit reference), else computed."""
        if self.x is self.basis.x0:
            return self.basis.poles
        return np.linalg.eigvals(self.a_cl)
