"""Stage: modes of the full GHM model, with eigenvectors, dense or sparse.

Input: the second-order model ``M X'' + D X' + K X = 0`` of a :class:`~acld.model.ghm.GHMModel`.
Output: :class:`ModeSet`, the lowest oscillatory eigenpairs of ``(l^2 M + l D + K) phi = 0``
classified as structural or GHM-internal, and the slow real ("creep") ones.

Routes (``method``):

``"dense"``
    ``eig`` of the first-order matrix; every mode. Used up to :data:`DENSE_STATE_LIMIT`
    first-order states (``"auto"``).
``"sparse"``
    Shift-invert Arnoldi (``scipy.sparse.linalg.eigs``) with one sparse LU of
    ``P(sigma) = sigma^2 M + sigma D + K`` per shift. A shift at 0 would first return the
    GHM creep modes, about half of the dissipation coordinates, clustered below the
    structural modes of interest (TOOLCHAIN.md); so the shifts are ``sigma = i omega_g``
    at guesses ``omega_g`` from the two undamped physical pencils that bracket the
    viscoelastic modulus (its static value ``G_inf`` and its high-frequency limit
    ``G_inf (1 + sum alpha)``), and the creep modes come from real shifts at each term's
    slow internal pole. No dense ``n x n`` array is formed.

Conditioning: the DOFs are scaled by ``diag(K)^-1/2`` before solving (the stiffness
diagonal spans about 1e9 between axial, rotational and dissipation coordinates), which
keeps the accuracy from degrading as the mesh is refined.

Normalisation of the eigenvectors: ``phi^T (2 l M + D) phi = 1`` (transpose, not
conjugate). The matrices are symmetric, so the left eigenvector of the first-order form
``Y = [X'; X]`` follows from the right one: ``psi = [phi^T M, -phi^T K / l]`` with
``psi [l phi; phi] = 1``; no second eigen-solve is needed for the truncation.

Structural or internal: a mode is structural when the share of its kinetic energy in the
physical coordinates, ``phi_x^H M_xx phi_x / phi^H M phi``, is at least
:data:`PHYSICAL_SHARE_THRESHOLD` (20%); GHM-internal modes (oscillations of the
dissipation coordinates themselves, possible when a term has ``zeta < 1``) have almost
none, and where one hybridises with a structural mode both halves of the pair are kept.

Accuracy on fine meshes: the assembled stiffness cannot resolve the lowest modes of a
fine mesh (``eps n^4`` relative, :mod:`acld.model.energy`), so the sparse route takes
ARPACK's pairs only as starting values (loose tolerance, a fixed start vector so that
runs repeat) and refines each by residual inverse iteration: ``phi <- phi - P(sigma)^-1
P(l) phi`` with the LU of its own shift and the residual ``P(l) phi`` formed element by
element, ``l`` from the Rayleigh functional of the element-wise stiffness form. Its fixed
point is the eigenpair of the accurate operator whatever the LU's rounding; it
converges while that rounding is a contraction, which :func:`conditioning_estimate`
predicts before the work (:data:`MAX_ROUNDING`).

After solving, every mode is verified by :mod:`acld.modes.verify`, independently of how
it was found: its element-wise residual, its damping sign after every refinement, and
a Sturm count of the undamped pencils that no mode below the highest checked one is
missing or spurious; a failure raises :class:`~acld.errors.NumericalError` with the
figures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps

from acld.checks import integer, one_of
from acld.errors import ModelError, NumericalError
from acld.model.supports import constrained_pencil
from acld.modes.modal import (ModalResult, first_order_route, oscillatory_indices,
                              real_indices, state_matrix)
from acld.modes.shiftinvert import (UNIQUE_TOLERANCE, refine_eigenvalues,  # noqa: F401
                                    sparse_pairs)
from acld.modes.verify import (check_count, check_damping, check_residuals, count_below,
                               mode_residuals)

METHODS = ("auto", "dense", "sparse")
#: ``"auto"`` solves densely up to this many first-order states (2 x coordinates).
DENSE_STATE_LIMIT = 1600
#: A mode is structural when at least this share of its kinetic energy is physical.
#: Internal modes measured: below 0.04; a structural mode hybridised with an internal one
#: splits into two modes of about 0.48 and 0.50, both of which must stay (a rule at 0.5
#: dropped the third bending mode of a beam with a zeta = 0.1 term at 480 Hz).
PHYSICAL_SHARE_THRESHOLD = 0.2
#: Memory (bytes) a solve may plan to use; more is refused before allocating.
MEMORY_LIMIT_BYTES = 8 * 2**30
#: Modes checked by the Sturm count when the number wanted is not given (dense route).
DEFAULT_CHECKED = 8


@dataclass(frozen=True)
class ModeSet:
    """Eigenpairs of ``(l^2 M + l D + K) phi = 0``, normalised ``phi^T (2 l M + D) phi = 1``.

    Attributes
    ----------
    eigenvalues : numpy.ndarray of complex, shape (k,)
        Retained oscillatory modes, ``Im > 0``, ascending ``|l|`` (rad/s): the structural
        ones, and the internal ones too when they were asked for.
    vectors : numpy.ndarray of complex, shape (n, k)
    physical_shares : numpy.ndarray, shape (k,)
        Kinetic-energy share of the physical coordinates of each retained mode.
    internal_eigenvalues, internal_shares : numpy.ndarray
        GHM-internal oscillatory modes found and skipped (empty when kept).
    creep_eigenvalues : numpy.ndarray of float
        Real eigenvalues found, slowest first (1/s, negative).
    creep_vectors : numpy.ndarray, shape (n, c)
    solver : str
        ``"dense"`` or ``"sparse"``.
    complete : bool
        Whether every mode of the model was computed (dense route).
    """

    eigenvalues: np.ndarray
    vectors: np.ndarray
    physical_shares: np.ndarray
    internal_eigenvalues: np.ndarray
    internal_shares: np.ndarray
    creep_eigenvalues: np.ndarray
    creep_vectors: np.ndarray
    solver: str
    complete: bool

    @property
    def n_modes(self) -> int:
        return self.eigenvalues.size

    def first(self, n_modes: int) -> "ModeSet":
        """The ``n_modes`` lowest retained oscillatory modes (creep and internal kept).

        Parameters
        ----------
        n_modes : int

        Raises
        ------
        ModelError
            If fewer were found.
        """
        n_modes = integer("modes", n_modes, minimum=1)
        if n_modes > self.n_modes:
            raise ModelError(f"modes: {n_modes} requested but the model has only "
                             f"{self.n_modes} {'' if self.complete else 'computed '}"
                             f"structural oscillatory modes")
        return ModeSet(self.eigenvalues[:n_modes], self.vectors[:, :n_modes],
                       self.physical_shares[:n_modes], self.internal_eigenvalues,
                       self.internal_shares, self.creep_eigenvalues, self.creep_vectors,
                       self.solver, self.complete)

    def as_result(self) -> ModalResult:
        """Frequencies, damping ratios and creep rates as a :class:`ModalResult`."""
        mag = np.abs(self.eigenvalues)
        return ModalResult(eigenvalues=self.eigenvalues, frequencies_hz=mag / (2 * np.pi),
                           # (+ 0.0: an undamped mode's -0.0 is a zero damping)
                           damping_ratios=-self.eigenvalues.real / mag + 0.0,
                           creep_rates=-self.creep_eigenvalues.real,
                           internal_eigenvalues=self.internal_eigenvalues)


def estimate_memory_bytes(mass, damping, stiffness, method: str) -> int:
    """Memory a solve would need, from sizes alone (nothing is allocated).

    Dense: the first-order matrix, its eigenvectors (complex) and LAPACK workspace,
    about ``48 (2n)^2`` bytes. Sparse: a complex LU whose fill is taken as 40 times the
    non-zeros of ``K`` (measured fill on beam meshes is 5-15), plus the Krylov basis.

    Parameters
    ----------
    mass, damping, stiffness : scipy.sparse matrix
    method : {"dense", "sparse"}
    """
    n = stiffness.shape[0]
    if method == "dense":
        return int(48 * (2 * n) ** 2)
    nnz = stiffness.nnz + mass.nnz + damping.nnz
    return int(16 * 40 * nnz + 16 * 2 * n * 40)


def _size(n_bytes: float) -> str:
    return f"{n_bytes / 2**30:.1f} GiB" if n_bytes >= 2**30 else f"{n_bytes / 2**20:.1f} MiB"


def _check_memory(estimate: int, what: str) -> None:
    if estimate > MEMORY_LIMIT_BYTES:
        raise ModelError(f"model: {what} would need about {_size(estimate)} (limit "
                         f"{_size(MEMORY_LIMIT_BYTES)}); use fewer elements or the sparse "
                         f"route")


def _jacobi_scale(stiffness) -> np.ndarray:
    diag = np.asarray(stiffness.diagonal(), dtype=float)
    scale = np.ones_like(diag)
    good = diag > 0
    scale[good] = 1.0 / np.sqrt(diag[good])
    return scale


def lowest_modes(mass, damping, stiffness, n_physical: int, n_modes: int | None = None,
                 method: str = "auto", keep_internal: bool = False,
                 static_stiffness=None, creep_shifts=(), element_stiffness=None,
                 estimates=None, rounding: float = 0.0, rigid=None,
                 first_order=None) -> ModeSet:
    """The lowest modes of a GHM model, verified (see the module docstring).

    Parameters
    ----------
    mass, damping, stiffness : scipy.sparse matrix
        Symmetric; ``M`` positive definite.
    n_physical : int
        The first ``n_physical`` coordinates are physical, the rest dissipation
        coordinates.
    n_modes : int, optional
        Structural oscillatory modes wanted (required for the sparse route).
    method : {"auto", "dense", "sparse"}
    keep_internal : bool
        Keep GHM-internal oscillatory modes among the retained ones.
    static_stiffness : callable, optional
        Returns the physical stiffness with the viscoelastic modulus at its static value
        ``G_inf``: its undamped modes bound the damped frequencies from below, place the
        sparse route's shifts and give the lower Sturm count (default: the
        high-frequency limit only).
    creep_shifts : sequence of float
        Decay rates (1/s) near which the sparse route also looks for creep modes.
    element_stiffness : object, optional
        With ``apply(phi) -> K phi`` and ``form(phi) -> phi^T K phi`` per column,
        evaluated without cancellation (:class:`acld.model.energy.ElementStiffness`):
        the refinement and the verification use it. Default: the assembled ``K``.
    estimates : callable, optional
        ``count -> (lower, upper)``: the lowest undamped frequencies (rad/s) at the
        static and high-frequency modulus, where the sparse route places its shifts
        (default: from these matrices).
    rounding : float
        The assembled stiffness's relative rounding on the lowest mode
        (:func:`acld.model.energy.rounding_estimate`); it places the sparse route's
        shifts farther from the imaginary axis (:mod:`acld.modes.shiftinvert`).
    rigid : numpy.ndarray, shape (n, r), optional
        Mass-orthonormal rigid-body vectors (``K r = D r = 0``), kept out of the modes
        (:mod:`acld.model.supports`).
    first_order : array_like of int, optional
        Coordinates without mass (a first-order viscoelastic model's,
        ``GHMModel.first_order``): the dense route solves the state of
        :func:`acld.modes.modal.state_matrix`, which has no infinite eigenvalues; the
        sparse route refuses them.

    Returns
    -------
    ModeSet

    Raises
    ------
    ModelError
        For a bad argument or a problem too large for the memory limit.
    NumericalError
        If a mode cannot be verified: not finite, a large residual, negative damping,
        or a Sturm count that disagrees with the modes found.
    """
    one_of("method", method, METHODS)
    n = stiffness.shape[0]
    if method == "auto":
        method = "dense" if 2 * n <= DENSE_STATE_LIMIT else "sparse"
    if n_modes is not None:
        n_modes = integer("modes", n_modes, minimum=1)
    if method == "sparse" and n_modes is None:
        raise ModelError("modes: the sparse route needs the number of modes")
    m, d, k = (sps.csr_matrix(a, dtype=float) for a in (mass, damping, stiffness))
    first_order = first_order_route(first_order, method, rigid, DENSE_STATE_LIMIT)
    _check_memory(estimate_memory_bytes(m, d, k, method), f"a {method} modal analysis of "
                                                           f"{2 * n} states")
    scale = _jacobi_scale(k)
    ops = _Operators(m, d, k, scale, element_stiffness)
    static = sps.csr_matrix(k[:n_physical, :n_physical] if static_stiffness is None
                            else static_stiffness())
    rigid = np.zeros((n, 0)) if rigid is None else np.asarray(rigid, dtype=float)
    # In the scaled coordinates y = x / scale, R^T M x = (scale R^T M) (scale y).
    constraint = scale[:, None] * np.asarray(m @ rigid)
    if method == "dense":  # small: dense arrays are faster than sparse bookkeeping
        ms, ds, ks = (scale[:, None] * a.toarray() * scale[None, :] for a in (m, d, k))
        basis, (ms, ds, ks) = constrained_pencil(constraint, ms, ds, ks)
        lam, phi = _dense_pairs(ms, ds, ks, first_order)
        phi = (phi if basis is None else basis @ phi) * scale[:, None]
        lam = refine_eigenvalues(lam, phi, m, d, ops.form)
        return verify_pairs(lam, phi, m, d, k, n_physical, n_modes, keep_internal, static,
                            element_stiffness, (), method, rigid.shape[1])
    for wide in (False, True):  # a missing mode: once more with more pairs a shift
        lam, phi, guesses = sparse_pairs(ops, n_physical, n_modes, static, creep_shifts,
                                         estimates, rounding, wide, constraint)
        try:
            return verify_pairs(lam, phi, m, d, k, n_physical, n_modes, keep_internal,
                                static, element_stiffness, guesses, method, rigid.shape[1])
        except NumericalError as exc:
            if wide or "is missing" not in str(exc):
                raise


def verify_pairs(lam, phi, mass, damping, stiffness, n_physical: int, n_modes=None,
                 keep_internal: bool = False, static_stiffness=None, element_stiffness=None,
                 guesses=(), solver: str = "dense", n_rigid: int = 0) -> ModeSet:
    """Verify eigenpairs from any source and classify them (:mod:`acld.modes.verify`).

    Parameters
    ----------
    lam : numpy.ndarray of complex, shape (k,)
        Eigenvalues, one of each conjugate pair (``Im >= 0``) and the real ones.
    phi : numpy.ndarray, shape (n, k)
        Their eigenvectors, any normalisation.
    mass, damping, stiffness : scipy.sparse matrix
    n_physical : int
    n_modes : int, optional
        Structural modes the Sturm count covers (default :data:`DEFAULT_CHECKED`).
    keep_internal : bool
        As :func:`lowest_modes`.
    static_stiffness : scipy.sparse matrix or callable, optional
        The physical stiffness at the static modulus (default: the high-frequency one).
    element_stiffness : object, optional
        As :func:`lowest_modes`.
    guesses : sequence of float
        Undamped frequencies (rad/s) that may lie above the modes found, where the count
        places its frequency below the next one.
    solver : str
        Recorded in the result.
    n_rigid : int
        Rigid-body motions of the supports: zero eigenvalues of the undamped pencils,
        which the Sturm count includes and the modes do not.

    Returns
    -------
    ModeSet

    Raises
    ------
    NumericalError
        Naming the pair or the count that fails.
    """
    m, d, k = (sps.csr_matrix(a, dtype=float) for a in (mass, damping, stiffness))
    static = static_stiffness() if callable(static_stiffness) else static_stiffness
    static = sps.csr_matrix(k[:n_physical, :n_physical] if static is None else static)
    lam, phi = np.asarray(lam, dtype=complex), np.asarray(phi)
    apply = (lambda v: k @ v) if element_stiffness is None else element_stiffness.apply
    check_residuals(lam, *mode_residuals(lam, phi, m, d, apply, _jacobi_scale(k), abs(k)))
    check_damping(lam)
    modes = _classify(lam, phi, m, d, n_physical, keep_internal, solver)
    _verify_count(modes, n_modes, m[:n_physical, :n_physical], k[:n_physical, :n_physical],
                  static, np.asarray(guesses, dtype=float), n_rigid)
    return modes


class _Operators:
    """The model's matrices, their Jacobi scaling and the accurate stiffness products."""

    def __init__(self, m, d, k, scale, element_stiffness):
        self.m, self.d, self.k, self.scale = m, d, k, scale
        s = sps.diags(scale)
        self.ms, self.ds, self.ks = (sps.csr_matrix(s @ a @ s) for a in (m, d, k))
        self.abs_k = abs(k)
        if element_stiffness is None:
            self.apply = lambda phi: k @ phi
            self.form = lambda phi: np.einsum("ik,ik->k", phi, k @ phi)
        else:
            self.apply, self.form = element_stiffness.apply, element_stiffness.form


def _verify_count(modes: ModeSet, n_modes, mass, high, static, guesses, n_rigid) -> None:
    """The Sturm count of :mod:`acld.modes.verify` over the lowest structural modes."""
    lam = np.concatenate([modes.eigenvalues, modes.internal_eigenvalues])
    shares = np.concatenate([modes.physical_shares, modes.internal_shares])
    order = np.argsort(np.abs(lam))
    lam, shares = lam[order], shares[order]
    structural = shares >= PHYSICAL_SHARE_THRESHOLD
    found_hz = np.abs(lam[structural]) / (2 * np.pi)
    wanted = DEFAULT_CHECKED if n_modes is None else n_modes
    n_checked = min(wanted, found_hz.size)
    if n_checked == 0:
        if n_modes is not None:
            raise NumericalError("modes: no structural mode could be verified")
        return
    top = found_hz[n_checked - 1]
    later = np.concatenate([found_hz[n_checked:], guesses / (2 * np.pi)])
    later = later[later > top * (1 + UNIQUE_TOLERANCE)]
    if later.size == 0:  # the dense route found every mode: the top of the spectrum
        later = np.array([np.inf])
    check_count(found_hz, shares[structural], n_checked, float(later.min()),
                lambda omega: (count_below(high, mass, omega) - n_rigid,
                               count_below(static, mass, omega) - n_rigid))


def _dense_pairs(m, d, k, first_order) -> tuple[np.ndarray, np.ndarray]:
    n_s = m.shape[0] - first_order.size
    a = state_matrix(m, d, k, first_order=first_order)
    if not np.all(np.isfinite(a)):
        raise NumericalError("model: the state matrix is not finite (overflow: check the "
                             "configuration's magnitudes)")
    lam, vectors = sla.eig(a, overwrite_a=True, check_finite=False)
    return lam, vectors[n_s:]  # Y = [X_s'; X]: the displacement part is phi


def _normalise(lam, phi, m, d) -> np.ndarray:
    """Scale each column so that ``phi^T (2 l M + D) phi = 1``."""
    norm = np.einsum("ik,ik->k", phi, 2 * lam * (m @ phi) + d @ phi)
    bad = ~np.isfinite(norm) | (norm == 0)
    if np.any(bad):
        j = int(np.flatnonzero(bad)[0])
        raise NumericalError(f"modes: eigenvalue {lam[j]:.4g} has a defective "
                             f"eigenvector (phi^T (2 l M + D) phi = {norm[j]:.3g})")
    return phi / np.sqrt(norm)


def _classify(lam, phi, m, d, n_physical, keep_internal, solver) -> ModeSet:
    osc = oscillatory_indices(lam)
    creep = real_indices(lam)
    phi_osc = _normalise(lam[osc], phi[:, osc], m, d)
    mx = m[:n_physical, :n_physical]
    total = np.real(np.einsum("ij,ij->j", phi_osc.conj(), m @ phi_osc))
    phys = np.real(np.einsum("ij,ij->j", phi_osc[:n_physical].conj(),
                             mx @ phi_osc[:n_physical]))
    share = phys / np.maximum(total, 1e-300)
    structural = np.ones(osc.size, bool) if keep_internal else share >= PHYSICAL_SHARE_THRESHOLD
    phi_creep = _normalise(lam[creep], phi[:, creep].astype(complex), m, d)
    # A real mode's normalised vector may be purely imaginary (phi^T (2 l M + D) phi < 0):
    # only products of two such vectors matter, and they are real (acld.reduce.truncate).
    return ModeSet(eigenvalues=lam[osc][structural], vectors=phi_osc[:, structural],
                   physical_shares=share[structural],
                   internal_eigenvalues=lam[osc][~structural],
                   internal_shares=share[~structural],
                   creep_eigenvalues=lam[creep].real, creep_vectors=phi_creep,
                   solver=solver, complete=solver == "dense")
