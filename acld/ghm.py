"""Stage: GHM. :class:`~acld.assemble.StructuralMatrices` -> :class:`GHMModel` (Eqs. 21-22).

Each patch's shear stiffness ``K_v = R_v Lambda_v R_v^T`` keeps only its positive
eigenvalues (NOTES.md: ``K_v`` is rank-deficient), so each GHM term of a patch adds
``rank(K_v)`` dissipation coordinates. With ``Lambda = G_inf Lambda_v`` and
``R = R_v Lambda`` the augmented matrices are, per patch and term ``k``::

    M = diag(M-bar, alpha_k/omega_k^2 Lambda, ...)
    D = diag(0, 2 alpha_k zeta_k/omega_k Lambda, ...)
    K = [[K_e + G_inf (1 + sum alpha_k) K_v, -alpha_k R], [-alpha_k R^T, alpha_k Lambda]]

The block factors come from the generated ``ghm_term_coefficients`` kernel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps

from .assemble import StructuralMatrices
from .kernels import get_kernels

#: Eigenvalues of K_v below this fraction of the largest are its null space.
RANK_TOLERANCE = 1e-10


@dataclass(frozen=True)
class GHMModel:
    """Second-order model ``M X'' + D X' + K X = F_c V + F_d f`` of Eq. (21).

    Attributes
    ----------
    structure : StructuralMatrices
    mass, damping, stiffness : scipy.sparse.csr_matrix
        Augmented matrices; the first ``n_physical`` coordinates are the physical DOFs,
        the rest the dissipation coordinates.
    piezo_force : numpy.ndarray, shape (n_total, n_patches)
        ``F_c`` per volt of each patch (zero on dissipation coordinates).
    n_physical : int
    dissipation_ranks : tuple of int
        ``rank(K_v)`` of each patch (coordinates added per GHM term).
    """

    structure: StructuralMatrices
    mass: sps.csr_matrix
    damping: sps.csr_matrix
    stiffness: sps.csr_matrix
    piezo_force: np.ndarray
    n_physical: int
    dissipation_ranks: tuple

    @property
    def n_total(self) -> int:
        return self.mass.shape[0]

    @property
    def n_dissipation(self) -> int:
        return self.n_total - self.n_physical

    def force_vector(self, dof: int) -> np.ndarray:
        """Unit force on physical DOF ``dof``, padded with zeros on dissipation coordinates."""
        f = np.zeros(self.n_total)
        f[dof] = 1.0
        return f


def positive_spectrum(k_v: sps.spmatrix) -> tuple[np.ndarray, np.ndarray]:
    """Positive eigenpairs of a PSD sparse matrix, from the rows it touches only.

    Parameters
    ----------
    k_v : scipy.sparse matrix
        A patch's assembled shear stiffness.

    Returns
    -------
    lambda_v : numpy.ndarray, shape (r,)
    r_v : numpy.ndarray, shape (n, r)
        Orthonormal columns.
    """
    k_v = sps.csr_matrix(k_v)
    touched = np.flatnonzero(np.diff(k_v.indptr) > 0)
    n = k_v.shape[0]
    if touched.size == 0:
        return np.zeros(0), np.zeros((n, 0))
    block = k_v[touched][:, touched].toarray()
    values, vectors = np.linalg.eigh(0.5 * (block + block.T))
    keep = values > RANK_TOLERANCE * values.max()
    r_v = np.zeros((n, int(keep.sum())))
    r_v[touched] = vectors[:, keep]
    return values[keep], r_v


def build_ghm(structure: StructuralMatrices, backend: str | None = None) -> GHMModel:
    """Augment the structural model with GHM dissipation coordinates.

    Parameters
    ----------
    structure : StructuralMatrices
    backend : {"numpy", "c"}, optional
        Backend of the generated GHM coefficient kernel.

    Returns
    -------
    GHMModel
    """
    kern = get_kernels(backend)
    n = structure.n_dofs
    stiffness = structure.stiffness.tocsr(copy=True)
    m_blocks, d_blocks, k_diag, couplings, ranks = [], [], [], [], []
    for patch, k_v in zip(structure.mesh.config.patches, structure.shear_stiffness):
        terms = np.array([[t.alpha, t.zeta, t.omega] for t in patch.viscoelastic.ghm])
        coefficients = kern.ghm_term_coefficients(terms)  # mass, damping, stiffness factors
        g_inf = patch.viscoelastic.g_inf
        stiffness = stiffness + g_inf * (1.0 + terms[:, 0].sum()) * k_v
        lambda_v, r_v = positive_spectrum(k_v)
        lam = g_inf * lambda_v
        ranks.append(lam.size)
        for c_m, c_d, c_k in coefficients:
            m_blocks.append(c_m * lam)
            d_blocks.append(c_d * lam)
            k_diag.append(c_k * lam)
            couplings.append(-c_k * r_v * lam)  # -alpha_k R, R = R_v Lambda
    if m_blocks:
        coupling = sps.csr_matrix(np.hstack(couplings))
        dissipation_k = sps.diags(np.concatenate(k_diag))
        mass = sps.block_diag([structure.mass, sps.diags(np.concatenate(m_blocks))])
        damping = sps.block_diag([sps.csr_matrix((n, n)), sps.diags(np.concatenate(d_blocks))])
        full_k = sps.bmat([[stiffness, coupling], [coupling.T, dissipation_k]])
    else:
        mass, damping, full_k = structure.mass, sps.csr_matrix((n, n)), stiffness
    n_total = mass.shape[0]
    force = np.zeros((n_total, structure.piezo_force.shape[1]))
    force[:n] = structure.piezo_force
    return GHMModel(structure=structure, mass=sps.csr_matrix(mass),
                    damping=sps.csr_matrix(damping), stiffness=sps.csr_matrix(full_k),
                    piezo_force=force, n_physical=n, dissipation_ranks=tuple(ranks))
