"""Stage: assemble. :class:`~acld.mesh.Mesh` -> :class:`StructuralMatrices` (Eq. 17).

All element matrices come from one vectorised kernel call per kind (treated, bare); the
scatter into ``scipy.sparse`` is one COO -> CSR conversion, with clamped DOFs dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps

from .generated.kernels import BEAM_DOFS_IN_TREATED
from .kernels import get_kernels
from .mesh import Mesh


@dataclass(frozen=True)
class StructuralMatrices:
    """Global matrices of Eq. (17), clamped DOFs removed.

    Attributes
    ----------
    mesh : Mesh
    mass : scipy.sparse.csr_matrix
        ``M-bar`` (kg, kg m, ...).
    stiffness : scipy.sparse.csr_matrix
        Elastic ``K-bar_e`` (N/m, ...).
    shear_stiffness : tuple of scipy.sparse.csr_matrix
        ``K-bar_v`` of each patch, per unit shear modulus (m); its own GHM material
        multiplies it.
    piezo_force : numpy.ndarray, shape (n_dofs, n_patches)
        ``F-bar_c`` per volt of each patch's piezo (N/V).
    shear_strain : tuple of scipy.sparse.csr_matrix
        ``S`` of each patch, ``(2 n_el + 1) x n_dofs``: the shear strain at the patch's
        nodes and element midpoints (continuous, so shared nodes appear once).
    shear_gram : tuple of scipy.sparse.csr_matrix
        ``G`` of each patch (positive definite, banded): ``K_v = S^T G S``.
    viscoelastic : tuple of ViscoelasticLayer
        Each patch's VEM material, in patch order.
    tip_dof : int
        Global DOF of the tip's transverse displacement.
    """

    mesh: Mesh
    mass: sps.csr_matrix
    stiffness: sps.csr_matrix
    shear_stiffness: tuple
    piezo_force: np.ndarray
    shear_strain: tuple
    shear_gram: tuple
    viscoelastic: tuple
    tip_dof: int

    @property
    def n_dofs(self) -> int:
        return self.mass.shape[0]


class _Scatter:
    """Scatter of stacked ``(n_el, k, k)`` blocks into an ``n x n`` CSR matrix.

    The COO indices (clamped DOFs dropped) are built once and shared by every matrix with
    the same DOF layout; SciPy's COO -> CSR conversion sums the duplicates.
    """

    def __init__(self, dofs: np.ndarray, n: int):
        k = dofs.shape[1]
        rows = np.broadcast_to(dofs[:, :, None], (dofs.shape[0], k, k)).ravel()
        cols = np.broadcast_to(dofs[:, None, :], (dofs.shape[0], k, k)).ravel()
        self.keep = np.flatnonzero((rows >= 0) & (cols >= 0))
        self.rows, self.cols = rows[self.keep], cols[self.keep]
        self.n = n

    def __call__(self, blocks: np.ndarray) -> sps.csr_matrix:
        data = blocks.ravel()[self.keep]
        matrix = sps.coo_matrix((data, (self.rows, self.cols)), shape=(self.n, self.n)).tocsr()
        matrix.eliminate_zeros()
        return matrix


def assemble(mesh: Mesh, backend: str | None = None) -> StructuralMatrices:
    """Assemble the global mass, elastic stiffness, shear stiffness and piezo force.

    Parameters
    ----------
    mesh : Mesh
    backend : {"numpy", "c"}, optional
        Kernel backend; default C when built, else NumPy.

    Returns
    -------
    StructuralMatrices
    """
    kern = get_kernels(backend)
    n = mesh.n_dofs
    tp, bp = mesh.treated_params, mesh.beam_params
    dofs = np.concatenate([mesh.treated_dofs, _pad_beam(mesh.beam_dofs)])
    # Bare elements are embedded in 8x8 blocks (zero u_p rows) so that one scatter does both.
    k_all = np.concatenate([kern.treated_stiffness(tp), _embed(kern.beam_stiffness(bp))])
    m_all = np.concatenate([kern.treated_mass(tp), _embed(kern.beam_mass(bp))])
    scatter = _Scatter(dofs, n)
    mass, stiffness = scatter(m_all), scatter(k_all)

    shear = kern.treated_shear_stiffness(tp)
    force = kern.treated_piezo_force(tp)
    owner = mesh.element_patch[mesh.treated_elements]
    n_patches = len(mesh.config.patches)
    shear_all = np.zeros_like(m_all)
    shear_all[:shear.shape[0]] = shear
    is_treated = np.arange(dofs.shape[0]) < shear.shape[0]
    owner_all = np.full(dofs.shape[0], -1)
    owner_all[is_treated] = owner
    # Each patch carries its own material, so its shear stiffness stays separate.
    shear_by_patch = tuple(scatter(np.where((owner_all == p)[:, None, None], shear_all, 0.0))
                           for p in range(n_patches))
    piezo = np.zeros((n, n_patches))
    rows = mesh.treated_dofs.ravel()
    cols = np.repeat(owner, 8)
    keep = rows >= 0
    np.add.at(piezo, (rows[keep], cols[keep]), force.ravel()[keep])
    strain, gram = _shear_factors(mesh, kern, owner, n)
    return StructuralMatrices(mesh=mesh, mass=mass, stiffness=stiffness,
                              shear_stiffness=shear_by_patch, piezo_force=piezo,
                              shear_strain=strain, shear_gram=gram,
                              viscoelastic=tuple(p.viscoelastic for p in mesh.config.patches),
                              tip_dof=mesh.tip_dof)


def _shear_factors(mesh: Mesh, kern, owner: np.ndarray, n: int) -> tuple[tuple, tuple]:
    """Per patch, ``S`` and ``G`` with ``K_v = S^T G S`` (generated 3x8 and 3x3 blocks).

    The strain samples of a patch are numbered along it: element ``k`` (in order) has its
    left node at ``2k``, its midpoint at ``2k + 1`` and its right node at ``2k + 2``. The
    strain is continuous inside a patch, so a shared node's row is taken from one element
    (the left one) and its Gram entries are summed.
    """
    s_all = kern.treated_shear_strain(mesh.treated_params)
    g_all = kern.treated_shear_gram(mesh.treated_params)
    strains, grams = [], []
    for p in range(len(mesh.config.patches)):
        local = np.flatnonzero(owner == p)
        local = local[np.argsort(mesh.treated_elements[local])]
        n_el = local.size
        dofs = mesh.treated_dofs[local]
        samples = 2 * np.arange(n_el)[:, None] + np.arange(3)[None, :]
        take = np.ones((n_el, 3), dtype=bool)
        take[:-1, 2] = False  # right node = next element's left node
        rows = np.broadcast_to(samples[:, :, None], (n_el, 3, 8))[take]
        cols = np.broadcast_to(dofs[:, None, :], (n_el, 3, 8))[take]
        vals = s_all[local][take]
        keep = cols >= 0
        strain = sps.csr_matrix((vals[keep], (rows[keep], cols[keep])),
                                shape=(2 * n_el + 1, n))
        gram = _Scatter(samples, 2 * n_el + 1)(g_all[local])
        strains.append(strain)
        grams.append(gram)
    return tuple(strains), tuple(grams)


def _pad_beam(beam_dofs: np.ndarray) -> np.ndarray:
    """6-DOF bare element DOFs -> 8 slots with -1 on the absent ``u_p``."""
    out = np.full((beam_dofs.shape[0], 8), -1, dtype=np.int64)
    out[:, list(BEAM_DOFS_IN_TREATED)] = beam_dofs
    return out


def _embed(blocks: np.ndarray) -> np.ndarray:
    out = np.zeros((blocks.shape[0], 8, 8))
    idx = np.array(BEAM_DOFS_IN_TREATED)
    out[:, idx[:, None], idx[None, :]] = blocks
    return out
