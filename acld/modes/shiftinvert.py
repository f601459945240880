"""The sparse route of :mod:`acld.modes.spectrum`: shift-invert Arnoldi for starting
values, residual inverse iteration with the element-wise residual for the accuracy.

Each shift ``sigma`` gets one sparse LU of the Jacobi-scaled pencil ``P(sigma) = sigma^2
M + sigma D + K``. ARPACK (``scipy.sparse.linalg.eigs`` on the linearised pencil, loose
tolerance, a fixed start vector) gives the pairs nearest the shift; each is then refined
by ``phi <- phi - P(sigma)^-1 P(l) phi``, ``l`` from the Rayleigh functional with the
element-wise stiffness form and ``P(l) phi`` with the element-wise ``K phi``
(:class:`acld.model.energy.ElementStiffness`). The fixed point is the eigenpair of the
accurate operator whatever the rounding of the LU: on a fine mesh the assembled pencil
puts mode 1 tens of percent off (55% at 8000 elements), and the iteration still
converges while that rounding contracts.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from acld.errors import NumericalError
from acld.model.supports import bordered_inverse, mostly_rigid
from acld.modes.modal import REAL_TOLERANCE
from acld.modes.verify import residual_tolerance, residual_vectors

#: Eigenvalues requested around each shift of the sparse route (the second, wide try).
PER_SHIFT = 4
WIDE_PER_SHIFT = 16
#: ARPACK's relative tolerance: the pairs are only starting values for the inverse
#: iteration, which does the accuracy (at 1e-10 ARPACK took about 108 solves a shift).
ARNOLDI_TOLERANCE = 1e-5
#: Residual inverse iteration: at most this many steps per pair, stopping at
#: :data:`REFINE_TARGET` or when a step no longer gains a factor 0.7.
REFINE_ITERATIONS = 25
REFINE_TARGET = 1e-11
#: Pairs whose predicted contraction per step (:func:`_rates`) is above this are left
#: to a nearer shift.
REFINE_RATE = 0.5
#: Each shift lies off the imaginary axis, to the right where a passive model has no
#: eigenvalue, by this fraction of its frequency at least; on a fine mesh by twice the
#: rounding estimate on that mode, at most :data:`MAX_SHIFT_OFFSET`. With the shift on
#: an eigenvalue the LU's own rounding (its eigenvalue ``eps n^4`` away) steers the
#: iteration (measured: no convergence on a bare beam of 8000 elements).
SHIFT_OFFSET = 0.05
MAX_SHIFT_OFFSET = 0.5
#: A refined pair is kept when its last correction (relative) is below this.
CORRECTION_TOLERANCE = 1e-8
#: Modes found by two shifts are one when their refined eigenvalues agree to this.
UNIQUE_TOLERANCE = 1e-6
#: The sparse route's real eigenvalues carry rounding in Im of about this size: a
#: damping ratio above 1 - 1e-14 is overdamped (a creep mode).
SPARSE_REAL_TOLERANCE = 1e-7


def undamped_guesses(m, k, n_physical: int, count: int, constraint=None) -> np.ndarray:
    """Undamped frequencies (rad/s) of the physical block, ``count`` lowest, rigid-body
    modes (``constraint = M R``) left out (bordered solves, :mod:`acld.model.supports`).

    Parameters
    ----------
    m, k : scipy.sparse matrix
        Mass and stiffness; their leading ``n_physical`` block is used.
    n_physical : int
    count : int
    constraint : numpy.ndarray, shape (n, r), optional
        ``M R`` of the rigid-body vectors (in the coordinates of ``m`` and ``k``).

    Returns
    -------
    numpy.ndarray
        Ascending.
    """
    kp = k[:n_physical, :n_physical]
    mp = m[:n_physical, :n_physical]
    constraint = np.zeros((n_physical, 0)) if constraint is None else constraint
    n_rigid = constraint.shape[1]
    count = min(count, n_physical - 1 - n_rigid)
    if n_physical <= 2 * count + 2 + n_rigid:
        w2 = sla.eigh(kp.toarray(), mp.toarray(), eigvals_only=True)[n_rigid:n_rigid + count]
    else:
        w2 = spla.eigsh(kp.tocsc(), k=count, M=mp.tocsc(), sigma=0.0, which="LM",
                        OPinv=(bordered_inverse(kp, constraint[:n_physical]) if n_rigid
                               else None), return_eigenvectors=False)
    return np.sqrt(np.sort(np.clip(w2, 0.0, None)))


def _shift_invert(ops, sigma: complex, count: int):
    """``count`` eigenpairs nearest ``sigma`` of the linearised scaled pencil, as
    starting values, and the solve with ``P(sigma)`` for their refinement."""
    m, d, k = ops.ms, ops.ds, ops.ks
    n = m.shape[0]
    dtype = complex if np.iscomplex(sigma) else float
    pencil = (sigma * sigma * m + sigma * d + k).astype(dtype).tocsc()
    try:
        lu = spla.splu(pencil)
    except RuntimeError as exc:
        raise NumericalError(f"modes: the pencil is singular at the shift {sigma:.4g} "
                             f"({exc})") from None
    dm = (d + sigma * m).astype(dtype)

    def matvec(v):
        v1, v2 = v[:n], v[n:]
        rhs = np.asarray(-(m @ v2) - dm @ v1, dtype=dtype)
        x = lu.solve(rhs)
        return np.concatenate([x, v1 + sigma * x])

    def solve(rhs):
        if dtype is complex or not np.iscomplexobj(rhs):
            return lu.solve(np.asarray(rhs, dtype=dtype))
        return lu.solve(np.ascontiguousarray(rhs.real)) \
            + 1j * lu.solve(np.ascontiguousarray(rhs.imag))

    op = spla.LinearOperator((2 * n, 2 * n), matvec=matvec, dtype=dtype)
    count = min(count, 2 * n - 2)
    # A fixed start vector: ARPACK's default is random, and so were its results.
    v0 = np.random.default_rng(2 * n).standard_normal(2 * n).astype(dtype)
    # A cluster near the shift (GHM-internal modes of a term with zeta < 1) slows Arnoldi
    # down: retry once with a wider basis, then keep what converged.
    for ncv, maxiter in ((max(2 * count + 1, 20), 100), (max(4 * count + 1, 80), 150)):
        try:
            mu, vectors = spla.eigs(op, k=count, which="LM", tol=ARNOLDI_TOLERANCE,
                                    maxiter=maxiter, ncv=min(2 * n - 1, ncv), v0=v0)
            break
        except spla.ArpackNoConvergence as exc:
            mu, vectors = exc.eigenvalues, exc.eigenvectors
        except spla.ArpackError as exc:
            raise NumericalError(f"modes: the sparse eigen-solver failed near "
                                 f"{abs(sigma) / 2 / np.pi:.4g} Hz ({exc})") from None
    if mu.size == 0:
        raise NumericalError(f"modes: the sparse eigen-solver did not converge near "
                             f"{abs(sigma) / 2 / np.pi:.4g} Hz (an eigenvalue cluster, e.g. "
                             f"GHM-internal modes of a term with zeta < 1); use fewer elements "
                             f"so that the dense route applies")
    return sigma + 1.0 / mu, np.array(vectors[:n], dtype=complex), solve


def _inverse_iteration(ops, lam, phi_s, solve):
    """Residual inverse iteration of each pair with its shift's LU (module docstring).

    Convergence is judged by the correction ``x = P(sigma)^-1 P(l) phi`` less its part
    along ``phi``, relative to ``phi``: an estimate of the vector's error that the
    vector's own rounding noise does not mask (the residual does, on fine meshes:
    :func:`acld.modes.verify.residual_vectors`). Returns the refined ``(lam, phi,
    quality)``, ``phi`` unscaled; ``quality <= 1`` when the residual meets its tolerance
    and the correction is below :data:`CORRECTION_TOLERANCE`.
    """
    scale = ops.scale[:, None]
    if lam.size == 0:
        return lam, phi_s * scale, np.zeros(0)
    active = np.ones(lam.size, bool)
    previous = np.full(lam.size, np.inf)
    for step in range(REFINE_ITERATIONS + 1):
        phi = phi_s * scale
        lam = refine_eigenvalues(lam, phi, ops.m, ops.d, ops.form)
        r = residual_vectors(lam, phi, ops.m, ops.d, ops.apply, ops.scale)[0]
        x = solve(r)
        along = np.einsum("ik,ik->k", phi_s.conj(), x) / np.einsum("ik,ik->k", phi_s.conj(),
                                                                    phi_s)
        correction = np.linalg.norm(x - along * phi_s, axis=0) / np.linalg.norm(phi_s, axis=0)
        # A pair stops once converged or once a step gains less than a factor 0.7.
        active &= (correction > REFINE_TARGET) & (correction < 0.7 * previous)
        previous = correction
        if not active.any() or step == REFINE_ITERATIONS:
            break
        update = phi_s[:, active] - x[:, active]
        peak = update[np.argmax(np.abs(update), axis=0), np.arange(update.shape[1])]
        phi_s[:, active] = update / np.where(peak == 0, 1.0, peak)
    _, eta, floor = residual_vectors(lam, phi, ops.m, ops.d, ops.apply, ops.scale, ops.abs_k)
    return lam, phi, np.maximum(eta / residual_tolerance(floor),
                                correction / CORRECTION_TOLERANCE)


def _rates(lam, sigma) -> np.ndarray:
    """Each pair's predicted contraction per inverse-iteration step with the LU at
    ``sigma``: its distance from the shift over the nearest other eigenvalue's (one of
    the pairs found, conjugates included). A pair far from its shift converges slowly
    and is found, faster, by a nearer shift."""
    dist = np.abs(lam - sigma)
    other = np.array([np.min(np.delete(dist, i)) if lam.size > 1 else np.inf
                      for i in range(lam.size)])
    return dist / np.maximum(other, 1e-300)


def sparse_pairs(ops, n_physical, n_modes, static, creep_shifts, estimates=None,
                 rounding: float = 0.0, wide: bool = False, constraint=None):
    """Refined pairs of every shift, each mode once, and the static undamped estimates.

    Parameters
    ----------
    ops : acld.modes.spectrum._Operators
        The model's matrices, scaled and accurate products.
    n_physical, n_modes : int
    static : scipy.sparse matrix
        Physical stiffness at the static modulus.
    creep_shifts : sequence of float
        Decay rates (1/s) where creep modes are looked for too.
    estimates : callable, optional
        ``count -> (lower, upper)``: undamped frequencies (rad/s) at the static and the
        high-frequency modulus that place the shifts; by default from this model's own
        assembled pencils, which a fine mesh cannot resolve (its caller passes those of
        a coarser mesh of the same beam then).
    rounding : float
        The assembled stiffness's relative rounding on the lowest mode
        (:func:`acld.model.energy.rounding_estimate`); it falls as ``omega^-2`` on
        higher modes and sets the shifts' offsets (:data:`SHIFT_OFFSET`).
    wide : bool
        Ask ARPACK for :data:`WIDE_PER_SHIFT` pairs a shift and refine them all (the
        second try of :func:`acld.modes.spectrum.lowest_modes` when a mode was missing,
        e.g. behind a cluster of GHM-internal modes).
    constraint : numpy.ndarray, shape (n, r), optional
        ``M R`` of the rigid-body vectors, scaled: their zero eigenvalues are not modes.

    Returns
    -------
    tuple
        ``(lam, phi, lower)``: eigenvalues, unscaled eigenvectors, static estimates.
    """
    constraint = np.zeros((ops.ms.shape[0], 0)) if constraint is None else constraint
    if estimates is None:
        s = sps.diags(ops.scale[:n_physical])
        upper = undamped_guesses(ops.ms, ops.ks, n_physical, n_modes + 2, constraint)
        lower = undamped_guesses(ops.ms, sps.csr_matrix(s @ static @ s), n_physical,
                                 n_modes + 2, constraint)
    else:
        lower, upper = (np.asarray(v, dtype=float)[:n_modes + 2]
                        for v in estimates(n_modes + 2))
    middle = 0.5 * (lower + upper)
    offset = np.clip(2 * rounding * (middle[0] / np.maximum(middle, 1e-300)) ** 2,
                     SHIFT_OFFSET, MAX_SHIFT_OFFSET)
    shifts = [complex(w * f, w) for w, f in zip(middle, offset)]
    shifts += [-abs(float(rate)) for rate in creep_shifts]
    lams, vecs, etas = [], [], []
    for sigma in shifts:
        lam, phi_s, solve = _shift_invert(ops, sigma, WIDE_PER_SHIFT if wide else PER_SHIFT)
        # The pair nearest the shift is always refined: on a fine mesh the assembled
        # pencil's values are too far off (mode 1 by 50-100%) to predict its rate.
        near = np.zeros(lam.size, bool)
        near[np.argmin(np.abs(lam - sigma))] = lam.size > 0
        keep = (lam.imag >= -SPARSE_REAL_TOLERANCE * np.abs(lam)) & (
            near | wide | (_rates(lam, sigma) < REFINE_RATE))
        if constraint.shape[1]:  # a zero eigenvalue is not a mode
            keep &= ~mostly_rigid(constraint, ops.ms, phi_s)
        lam, phi, eta = _inverse_iteration(ops, lam[keep], phi_s[:, keep], solve)
        lams.append(lam)
        vecs.append(phi)
        etas.append(eta)
    lam, phi, eta = np.concatenate(lams), np.concatenate(vecs, axis=1), np.concatenate(etas)
    # Pairs the refinement could not verify are dropped here; the Sturm count afterwards
    # refuses the solve if a wanted mode was among them.
    good = eta <= 1.0
    lam, phi, eta = lam[good], phi[:, good], eta[good]
    real = np.abs(lam.imag) <= SPARSE_REAL_TOLERANCE * np.abs(lam)
    lam = np.where(real, lam.real + 0j, lam)
    if np.any(real):  # a real mode's vector is real up to one phase factor
        v = phi[:, real]
        peak = v[np.argmax(np.abs(v), axis=0), np.arange(v.shape[1])]
        phi[:, real] = (v / peak).real
    lam, phi = _unique(lam, phi, eta)
    return lam, phi, np.sort(lower)


def _unique(lam, phi, eta):
    """Each eigenvalue once. Shifts overlap, so a mode is found several times; after the
    refinement the copies agree to far better than :data:`UNIQUE_TOLERANCE`, and
    distinct modes of a beam are far more than that apart. The copy with the smallest
    residual is kept."""
    chosen: list[int] = []
    for i in np.argsort(eta, kind="stable"):
        if all(abs(lam[i] - lam[j]) > UNIQUE_TOLERANCE * abs(lam[i]) for j in chosen):
            chosen.append(i)
    chosen = np.array(sorted(chosen, key=lambda i: abs(lam[i])), dtype=int)
    return lam[chosen], phi[:, chosen]


def refine_eigenvalues(lam, phi, mass, damping, stiffness_form) -> np.ndarray:
    """Eigenvalues from the scalar quadratic ``l^2 m + l d + k = 0`` of each vector.

    ``m = phi^T M phi``, ``d = phi^T D phi`` and ``k = stiffness_form(phi)``: for
    symmetric matrices this two-sided Rayleigh quotient is stationary at an eigenvector,
    so its error is second order in the eigenvector's; with the cancellation-free
    stiffness form of :mod:`acld.model.energy` it removes the ``eps n^4`` loss of fine meshes.
    The root nearer the solver's eigenvalue is taken.

    Parameters
    ----------
    lam : numpy.ndarray of complex
        The solver's eigenvalues.
    phi : numpy.ndarray
        Their eigenvectors (columns).
    mass, damping : scipy.sparse matrix
    stiffness_form : callable
        ``phi -> phi^T K phi`` per column.
    """
    m = np.einsum("ik,ik->k", phi, mass @ phi)
    d = np.einsum("ik,ik->k", phi, damping @ phi)
    k = stiffness_form(phi)
    if not np.any(damping.data if sps.issparse(damping) else damping):
        # Undamped: l = +-i sqrt(k / m) exactly (real k/m for a real mode shape).
        return 1j * np.sign(lam.imag) * np.sqrt(np.abs((k / m).real))
    disc = np.sqrt(d * d - 4 * m * k + 0j)
    # Also each root as 2k / (-d -+ disc): finite where m -> 0 (a mode of first-order
    # coordinates, l = -k / d), and free of cancellation there.
    with np.errstate(divide="ignore", invalid="ignore"):
        roots = np.stack([(-d + disc) / (2 * m), (-d - disc) / (2 * m),
                          2 * k / (-d - disc), 2 * k / (-d + disc)])
    roots = np.where(np.isfinite(roots), roots, np.inf)
    pick = np.argmin(np.abs(roots - lam[None, :]), axis=0)
    refined = roots[pick, np.arange(lam.size)]
    real = np.abs(lam.imag) <= REAL_TOLERANCE * np.abs(lam)
    return np.where(real, refined.real + 0j, refined)  # a real mode stays real
