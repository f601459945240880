"""Stage: modal analysis of a second-order model ``M X'' + D X' + K X = 0``.

Natural frequency ``f = |lambda| / 2 pi`` and damping ratio ``zeta = -Re(lambda)/|lambda|``
of each oscillatory eigenvalue (one of each conjugate pair), sorted by frequency; real
eigenvalues (the GHM "creep" modes) are reported separately as decay rates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from acld.checks import integer
from acld.errors import ModelError

#: Dense eigen-analysis beyond this many states would take minutes (about 30 s at 4096).
MAX_DENSE_STATES = 6000
#: An eigenvalue whose ``|Im|`` is below this fraction of ``|lambda|`` is real (a creep mode).
REAL_TOLERANCE = 1e-9


@dataclass(frozen=True)
class ModalResult:
    """Modes of a damped model.

    Attributes
    ----------
    eigenvalues : numpy.ndarray of complex, shape (n_osc,)
        Oscillatory eigenvalues with ``Im > 0``, sorted by ``|lambda|`` (rad/s).
    frequencies_hz : numpy.ndarray
        ``|lambda| / 2 pi`` (Hz).
    damping_ratios : numpy.ndarray
        ``-Re(lambda) / |lambda|`` (fraction, not percent).
    creep_rates : numpy.ndarray
        ``-lambda`` of the real eigenvalues, ascending (1/s).
    internal_eigenvalues : numpy.ndarray of complex
        GHM-internal oscillatory modes, not counted among the structural ones
        (:mod:`acld.modes.spectrum`); empty where they were not classified.
    """

    eigenvalues: np.ndarray
    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    creep_rates: np.ndarray
    internal_eigenvalues: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))

    def first(self, n_modes: int) -> "ModalResult":
        """The ``n_modes`` lowest oscillatory modes.

        Parameters
        ----------
        n_modes : int

        Raises
        ------
        ModelError
            If fewer oscillatory modes exist.
        """
        n_modes = integer("modes", n_modes, minimum=1)
        if n_modes > self.eigenvalues.size:
            raise ModelError(f"modes: {n_modes} requested but the model has only "
                             f"{self.eigenvalues.size} oscillatory modes")
        return ModalResult(self.eigenvalues[:n_modes], self.frequencies_hz[:n_modes],
                           self.damping_ratios[:n_modes], self.creep_rates,
                           self.internal_eigenvalues)


def state_matrix(mass, damping, stiffness, forces=None, first_order=None):
    """``A = [[-M^-1 D, -M^-1 K], [I, 0]]`` for ``Y = [X'; X]`` (docs/paper-notes.md, Eq. 30),
    and, with ``forces``, ``B = [M^-1 F; 0]``. The one construction of the first-order form.

    With first-order coordinates ``f`` (no mass, e.g. ADF's anelastic fields;
    :mod:`acld.model.viscoelastic`) the state is ``Y = [X_s'; X]``, the velocities of the
    second-order coordinates ``s`` only (``2 n - n_f`` states): ``M_ss X_s'' + D_ss X_s' +
    K_s X = F_s`` and ``D_ff X_f' + D_fs X_s' + K_f X = 0``. A state of ``[X'; X]`` would
    carry ``n_f`` infinite eigenvalues; this one has none. Without ``f`` it is the form
    above.

    Parameters
    ----------
    mass, damping, stiffness : array_like or scipy.sparse matrix
    forces : numpy.ndarray, optional
        ``F`` (coordinates x inputs); zero on first-order coordinates.
    first_order : array_like of int, optional
        The first-order coordinates (their mass rows and the damping ``D_sf`` are zero).

    Returns
    -------
    numpy.ndarray or tuple of numpy.ndarray
        ``A``, or ``(A, B)`` when ``forces`` is given.

    Raises
    ------
    ModelError
        If ``M_ss`` (or ``D_ff``) is not positive definite, or the first-order
        coordinates carry mass, damping coupling or force.
    """
    m, d, k = _dense(mass), _dense(damping), _dense(stiffness)
    n = m.shape[0]
    f = np.zeros(0, dtype=int) if first_order is None else np.asarray(first_order, dtype=int)
    s = np.setdiff1d(np.arange(n), f)
    n_s = s.size
    if f.size and (np.any(m[f]) or np.any(d[np.ix_(s, f)])
                   or (forces is not None and np.any(forces[f]))):
        raise ModelError("model: first-order coordinates must carry no mass, no damping "
                         "coupling to the second-order ones and no force")
    factor = _cholesky(m[np.ix_(s, s)], "mass")
    a = np.zeros((n_s + n, n_s + n))
    a[:n_s, :n_s] = -sla.cho_solve(factor, d[np.ix_(s, s)])
    a[:n_s, n_s:] = -sla.cho_solve(factor, k[s])
    a[n_s + s, np.arange(n_s)] = 1.0
    if f.size:
        d_ff = _cholesky(d[np.ix_(f, f)], "first-order damping")
        a[n_s + f, :n_s] = -sla.cho_solve(d_ff, d[np.ix_(f, s)])
        a[n_s + f, n_s:] = -sla.cho_solve(d_ff, k[f])
    if forces is None:
        return a
    b = np.zeros((n_s + n, forces.shape[1]))
    b[:n_s] = sla.cho_solve(factor, forces[s])
    return a, b


def _cholesky(matrix: np.ndarray, what: str):
    try:
        return sla.cho_factor(matrix)
    except np.linalg.LinAlgError:
        raise ModelError(f"model: the {what} matrix is not positive definite") from None


def _dense(a) -> np.ndarray:
    return a.toarray() if hasattr(a, "toarray") else np.asarray(a, dtype=float)


def oscillatory_indices(eigenvalues) -> np.ndarray:
    """Indices of the oscillatory eigenvalues with ``Im > 0``, ascending ``|lambda|``.

    An eigenvalue is real (a creep mode) when ``|Im| <= REAL_TOLERANCE |lambda|``; this
    one rule is used by every stage that sorts modes.

    Parameters
    ----------
    eigenvalues : array_like of complex
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    osc = np.flatnonzero(lam.imag > REAL_TOLERANCE * np.maximum(np.abs(lam), 1e-300))
    return osc[np.argsort(np.abs(lam[osc]), kind="stable")]


def real_indices(eigenvalues) -> np.ndarray:
    """Indices of the real eigenvalues (see :func:`oscillatory_indices`), fastest decay last.

    Parameters
    ----------
    eigenvalues : array_like of complex
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    real = np.flatnonzero(np.abs(lam.imag) <= REAL_TOLERANCE * np.maximum(np.abs(lam), 1e-300))
    return real[np.argsort(-lam[real].real, kind="stable")]


def modes_from_eigenvalues(eigenvalues: np.ndarray) -> ModalResult:
    """Classify and sort eigenvalues of a real state matrix.

    Parameters
    ----------
    eigenvalues : array_like of complex
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    osc = lam[oscillatory_indices(lam)]
    creep = -lam[real_indices(lam)].real
    mag = np.abs(osc)
    return ModalResult(eigenvalues=osc, frequencies_hz=mag / (2 * np.pi),
                       # (+ 0.0: an undamped mode's -0.0 is a zero damping)
                       damping_ratios=-osc.real / mag + 0.0, creep_rates=creep)


def modal_analysis(mass, damping, stiffness) -> ModalResult:
    """Eigen-analysis of ``M X'' + D X' + K X = 0`` (dense).

    Parameters
    ----------
    mass, damping, stiffness : array_like or scipy.sparse matrix
        Square, ``M`` symmetric positive definite.

    Returns
    -------
    ModalResult

    Raises
    ------
    ModelError
        If the model is too large for a dense eigen-analysis or ``M`` is not positive
        definite.
    """
    n = mass.shape[0]
    if 2 * n > MAX_DENSE_STATES:
        raise ModelError(f"model: {2 * n} states exceed the dense eigen-analysis limit "
                         f"of {MAX_DENSE_STATES}; use fewer elements")
    try:
        if not np.any(_dense(damping)):
            # Undamped: the symmetric pencil gives lambda = +-i omega exactly, zeta = 0.
            omega2 = sla.eigh(_dense(stiffness), _dense(mass), eigvals_only=True)
            return modes_from_eigenvalues(1j * np.sqrt(np.clip(omega2, 0.0, None)))
    except np.linalg.LinAlgError:
        raise ModelError("model: the mass matrix is not positive definite") from None
    a = state_matrix(mass, damping, stiffness)
    return modes_from_eigenvalues(sla.eigvals(a, overwrite_a=True, check_finite=False))


def first_order_route(first_order, method: str, rigid, dense_limit: int) -> np.ndarray:
    """The first-order coordinates as an index array, or a refusal (ModelError) where the
    eigen-route cannot take them yet.

    Parameters
    ----------
    first_order : array_like of int or None
        Coordinates without mass.
    method : {"dense", "sparse"}
        The route chosen.
    rigid : numpy.ndarray or None
        Rigid-body vectors (columns).
    dense_limit : int
        The dense route's state limit, for the message.
    """
    f = np.zeros(0, dtype=int) if first_order is None else np.asarray(first_order, dtype=int)
    if f.size and method == "sparse":
        raise ModelError("modes: the sparse shift-invert route cannot handle first-order "
                         "internal coordinates (no mass, e.g. ADF) yet: use fewer elements "
                         f"so that the dense route applies (at most {dense_limit} "
                         "states)")
    if f.size and rigid is not None and np.asarray(rigid).shape[1]:
        raise ModelError("modes: first-order internal coordinates (e.g. ADF) with rigid-body "
                         "modes are not handled yet (the constrained pencil mixes them); "
                         "use a support without rigid-body modes")
    return f
