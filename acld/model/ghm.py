"""Stage: GHM. :class:`~acld.model.assemble.StructuralMatrices` -> :class:`GHMModel` (Eqs. 21-22).

The paper writes each patch's shear stiffness as ``K_v = R_v Lambda_v R_v^T`` (its
positive spectrum) and adds, per GHM term ``k``, the dissipation coordinates
``z_k = R_v^T z~_k`` with blocks ``alpha_k/omega_k^2 Lambda``, ``2 alpha_k zeta_k/omega_k
Lambda``, ``alpha_k Lambda`` and coupling ``-alpha_k R_v Lambda`` (``Lambda = G_inf
Lambda_v``). That needs a dense eigen-decomposition of ``K_v`` and gives a dense coupling.

We use the exact sparse factor of the same matrix instead: ``K_v = S^T G S`` with ``S``
the shear strain at the patch's nodes and element midpoints and ``G`` the (banded,
positive definite) Gram matrix of the quadratic strain basis (``codegen.verify``: "shear
factorisation"). Per term the dissipation coordinates are the filtered strain samples
``z_k = omega_k^2 / (s^2 + 2 zeta_k omega_k s + omega_k^2) S x`` and the blocks are::

    M_zz = alpha_k / omega_k^2 G_inf G      D_zz = 2 alpha_k zeta_k / omega_k G_inf G
    K_zz = alpha_k G_inf G                  K_xz = -alpha_k G_inf S^T G
    K_xx = K_e + G_inf (1 + sum alpha_k) K_v

Eliminating ``z`` gives ``s^2 M + K_e + G*(s) K_v`` exactly as Eq. (19) (tested), and the
span of the coordinates is that of ``R_v`` whenever ``S`` has full row rank (it has
``2 n_el + 1 = rank(K_v)`` rows), so every physical result equals the paper's
formulation; only the basis of the dissipation coordinates differs. The block factors
come from the generated ``ghm_term_coefficients`` kernel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sps

from acld.model.assemble import StructuralMatrices
from acld.model.kernels import get_kernels
from acld.model.supports import padded
from acld.model.viscoelastic import layer_model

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
        ``rank(K_v) = 2 n_el + 1`` of each patch (coordinates added per GHM term).
    tip_dof : int
        Global DOF of the transverse displacement at the load position (the outputs' and
        the default disturbance's DOF; the free tip of a cantilever by default).
    backend : str or None
        The element kernel backend it was built with (``None``: the default); every
        later use of the kernels on this model (the modes' refinement) uses the same.
    first_order : numpy.ndarray of int
        The internal coordinates that carry no mass (a first-order model's, e.g. ADF;
        :mod:`acld.model.viscoelastic`), ascending; empty for GHM.
    """

    structure: StructuralMatrices
    mass: sps.csr_matrix
    damping: sps.csr_matrix
    stiffness: sps.csr_matrix
    piezo_force: np.ndarray
    n_physical: int
    dissipation_ranks: tuple
    tip_dof: int
    backend: str | None = None
    first_order: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def n_total(self) -> int:
        return self.mass.shape[0]

    @property
    def n_dissipation(self) -> int:
        return self.n_total - self.n_physical

    @property
    def rigid_body_names(self) -> tuple:
        """The supports' rigid-body motions (:mod:`acld.model.supports`), listed apart
        from the modes."""
        return self.structure.rigid_body.names

    @property
    def rigid_vectors(self) -> np.ndarray:
        """Mass-orthonormal rigid-body vectors, ``(n_total, r)`` (zero on the
        dissipation coordinates)."""
        return padded(self.structure.rigid_body, self.n_total)

    def static_physical_stiffness(self) -> sps.csr_matrix:
        """``K_e + sum_p G_inf,p K_v,p``: the physical stiffness at the static modulus."""
        k = self.structure.stiffness
        for vem, k_v in zip(self.structure.viscoelastic, self.structure.shear_stiffness):
            k = k + vem.g_inf * k_v
        return sps.csr_matrix(k)

    def creep_shifts(self) -> tuple:
        """The slow internal pole rate of each overdamped GHM term (1/s): where the
        slowest creep modes lie, ``omega (zeta - sqrt(zeta^2 - 1))``."""
        rates = {t.omega * (t.zeta - np.sqrt(t.zeta ** 2 - 1)) for vem in
                 self.structure.viscoelastic for t in vem.ghm if t.zeta > 1}
        return tuple(sorted(rates))

    def force_vector(self, dof: int) -> np.ndarray:
        """Unit force on physical DOF ``dof``, padded with zeros on dissipation coordinates.

        Parameters
        ----------
        dof : int
            A physical DOF (``0 .. n_physical - 1``).
        """
        f = np.zeros(self.n_total)
        f[dof] = 1.0
        return f


def build_ghm(structure: StructuralMatrices, backend: str | None = None) -> GHMModel:
    """Augment the structural model with each layer's internal coordinates (all sparse).

    Every viscoelastic model (:mod:`acld.model.viscoelastic`) gives per term the factors
    ``(c_m, c_d, c_k)`` of the blocks in the module docstring (GHM: ``alpha/omega^2,
    2 alpha zeta/omega, alpha``; ADF: ``0, Delta/Omega, Delta``).

    Parameters
    ----------
    structure : StructuralMatrices
    backend : {"numpy", "c"}, optional
        Backend of the generated coefficient kernels.

    Returns
    -------
    GHMModel
    """
    kern = get_kernels(backend)
    n = structure.n_dofs
    stiffness = structure.stiffness.tocsr(copy=True)
    m_blocks, d_blocks, k_blocks, couplings, ranks, first_order = [], [], [], [], [], []
    offset = n
    for vem, k_v, strain, gram in zip(structure.viscoelastic, structure.shear_stiffness,
                                      structure.shear_strain, structure.shear_gram):
        model = layer_model(vem)
        coefficients = model.coefficients(model.terms(vem), kern)  # c_m, c_d, c_k per term
        stiffness = stiffness + vem.g_inf * (1.0 + coefficients[:, 2].sum()) * k_v
        g = vem.g_inf * gram
        coupling = (strain.T @ g).tocsr()  # S^T G_inf G, n x (2 n_el + 1)
        r = gram.shape[0]
        ranks.append(r)
        for c_m, c_d, c_k in coefficients:
            m_blocks.append(c_m * g)
            d_blocks.append(c_d * g)
            k_blocks.append(c_k * g)
            couplings.append(-c_k * coupling)
            if model.first_order:
                first_order.append(np.arange(offset, offset + r))
            offset += r
    if m_blocks:
        n_z = sum(b.shape[0] for b in m_blocks)
        mass = sps.block_diag([structure.mass, *m_blocks], format="csr")
        damping = sps.block_diag([sps.csr_matrix((n, n)), *d_blocks], format="csr")
        coupling = sps.hstack(couplings, format="csr")
        full_k = sps.bmat([[stiffness, coupling],
                           [coupling.T, sps.block_diag(k_blocks)]], format="csr")
        assert full_k.shape == (n + n_z, n + n_z)
    else:
        mass, damping, full_k = structure.mass, sps.csr_matrix((n, n)), stiffness
    n_total = mass.shape[0]
    force = np.zeros((n_total, structure.piezo_force.shape[1]))
    force[:n] = structure.piezo_force
    mass = sps.csr_matrix(mass)
    mass.eliminate_zeros()  # a first-order model's blocks are zero
    return GHMModel(structure=structure, mass=mass,
                    damping=sps.csr_matrix(damping), stiffness=sps.csr_matrix(full_k),
                    piezo_force=force, n_physical=n, dissipation_ranks=tuple(ranks),
                    tip_dof=structure.tip_dof, backend=backend,
                    first_order=(np.concatenate(first_order) if first_order
                                 else np.zeros(0, dtype=int)))
