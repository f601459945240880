"""Stage: assemble. :class:`~acld.model.mesh.Mesh` -> :class:`StructuralMatrices` (Eq. 17).

All element matrices come from one vectorised kernel call per kind (treated, free, bare);
the scatter into ``scipy.sparse`` is one COO -> CSR conversion, with clamped DOFs dropped.

A free VEM layer (``codegen.free``) enters where a constrained patch's shear layer does:
its extension and bending stiffness per unit shear modulus ``K_f`` (with ``E = 2 (1 +
nu) G``) is the patch's entry of ``shear_stiffness``, and its factor ``S_f``, ``G_f`` the
entries of ``shear_strain``, ``shear_gram``; so the GHM augmentation (``acld.model.ghm``)
gives it the complex modulus through the same dissipation coordinates, unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps

from acld.model.kernels import get_kernels
from acld.model.mesh import Mesh
from acld.model.supports import RigidBodyModes, mass_normalised, rigid_body_modes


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
        multiplies it. For a free layer: its ``K_f`` (module docstring).
    piezo_force : numpy.ndarray, shape (n_dofs, n_voltages)
        ``F-bar_c`` per volt of each active patch's piezo (N/V), in patch order
        (``config.voltage_patches``); passive patches have no column.
    piezo_charge : numpy.ndarray, shape (n_voltages, n_dofs)
        Each active patch's electrode charge per unit DOF (C/m), in the order of the
        voltages, its capacitive part ``C_p V`` removed (generated
        ``treated_piezo_charge``, summed over the patch's elements): ``Q_p = E_p d31 b_p
        (u_p(x_end) - u_p(x_start))``. Equal to ``piezo_force.T`` (reciprocity, proved in
        ``codegen.verify``) but derived and assembled on its own.
    shear_strain : tuple of scipy.sparse.csr_matrix
        ``S`` of each patch, ``(2 n_el + 1) x n_dofs``: the shear strain at the patch's
        nodes and element midpoints (continuous, so shared nodes appear once). For a free
        layer ``S_f``, ``3 n_el x n_dofs``: ``u_b'``, ``w''(0)``, ``w''(le)`` per element.
    shear_gram : tuple of scipy.sparse.csr_matrix
        ``G`` of each patch (positive definite, banded): ``K_v = S^T G S``.
    viscoelastic : tuple of ViscoelasticLayer
        Each patch's VEM material, in patch order.
    tip_dof : int
        Global DOF of the transverse displacement at the load position (the tip of a
        cantilever by default).
    rigid_body : RigidBodyModes
        The supports' rigid-body motions, mass-orthonormal (none for a clamped beam).
    """

    mesh: Mesh
    mass: sps.csr_matrix
    stiffness: sps.csr_matrix
    shear_stiffness: tuple
    piezo_force: np.ndarray
    piezo_charge: np.ndarray
    shear_strain: tuple
    shear_gram: tuple
    viscoelastic: tuple
    tip_dof: int
    rigid_body: RigidBodyModes = RigidBodyModes((), np.zeros((0, 0)))

    @property
    def n_dofs(self) -> int:
        """Number of free DOFs (the order of the assembled matrices)."""
        return self.mass.shape[0]


class _Scatter:
    """Scatter of stacked element blocks into an ``n x n`` CSR matrix.

    Takes one DOF table per element kind (``(n_el, k)`` each, -1 where clamped or
    absent). The COO indices are built once and shared by every matrix with the same
    layout; SciPy's COO -> CSR conversion sums the duplicates.
    """

    def __init__(self, n: int, *dof_tables: np.ndarray):
        rows, cols, keeps = [], [], []
        for dofs in dof_tables:
            k = dofs.shape[1]
            r = np.broadcast_to(dofs[:, :, None], (dofs.shape[0], k, k)).ravel()
            c = np.broadcast_to(dofs[:, None, :], (dofs.shape[0], k, k)).ravel()
            keep = np.flatnonzero((r >= 0) & (c >= 0))
            rows.append(r[keep])
            cols.append(c[keep])
            keeps.append(keep)
        self.rows, self.cols = np.concatenate(rows), np.concatenate(cols)
        self.keeps = keeps
        self.n = n

    def __call__(self, *blocks: np.ndarray) -> sps.csr_matrix:
        data = np.concatenate([b.reshape(-1)[keep] for b, keep in zip(blocks, self.keeps)])
        matrix = sps.coo_matrix((data, (self.rows, self.cols)), shape=(self.n, self.n)).tocsr()
        matrix.eliminate_zeros()
        return matrix


def assemble(mesh: Mesh, backend: str | None = None) -> StructuralMatrices:
    """Assemble the global mass, elastic stiffness, shear stiffness and piezo force.

    The kernels write straight into preallocated arrays (allocating per call cost 35-42%
    of the C kernels' time, TOOLCHAIN.md), and each kind of element is scattered with its
    own DOF table.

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
    tp, bp, fp = mesh.treated_params, mesh.beam_params, mesh.free_params
    n_t, n_b = tp.shape[0], bp.shape[0]
    treated = np.empty((n_t, 8, 8))
    bare = np.empty((n_b, 6, 6))
    scatter = _Scatter(n, mesh.treated_dofs, mesh.beam_dofs, mesh.free_dofs)
    # FREE_PARAMETERS begin with BEAM_PARAMETERS: a free element's elastic part is the
    # base beam's (codegen.verify: "free layer: mass and base").
    stiffness = scatter(kern.treated_stiffness(tp, out=treated),
                        kern.beam_stiffness(bp, out=bare), kern.beam_stiffness(fp[:, :5]))
    mass = scatter(kern.treated_mass(tp, out=treated), kern.beam_mass(bp, out=bare),
                   kern.free_mass(fp))
    shear = kern.treated_shear_stiffness(tp, out=treated)
    layer = kern.free_layer_stiffness(fp)
    owner = mesh.element_patch[mesh.treated_elements]
    free_owner = mesh.element_patch[mesh.free_elements]
    n_patches = len(mesh.config.patches)
    # Each patch carries its own material, so its shear stiffness stays separate.
    shear_by_patch = []
    for p in range(n_patches):
        if mesh.config.patches[p].free:
            mine = free_owner == p
            shear_by_patch.append(_Scatter(n, mesh.free_dofs[mine])(layer[mine]))
            continue
        mine = owner == p
        shear_by_patch.append(_Scatter(n, mesh.treated_dofs[mine])(shear[mine]))
    force = kern.treated_piezo_force(tp)
    piezo = np.zeros((n, n_patches))
    rows = mesh.treated_dofs.ravel()
    cols = np.repeat(owner, 8)
    keep = rows >= 0
    np.add.at(piezo, (rows[keep], cols[keep]), force.ravel()[keep])
    charge = np.zeros((n_patches, n))
    np.add.at(charge, (cols[keep], rows[keep]), kern.treated_piezo_charge(tp).ravel()[keep])
    # One voltage input (and one charge) per active patch, in patch order; a passive
    # patch has none.
    piezo = piezo[:, list(mesh.config.voltage_patches)]
    charge = charge[list(mesh.config.voltage_patches)]
    strain, gram = _shear_factors(mesh, kern, owner, n)
    # The VEM is not sheared by a rigid motion: check against K_e + sum K_v.
    rigid = mass_normalised(rigid_body_modes(mesh), mass,
                            stiffness + sum(shear_by_patch, sps.csr_matrix((n, n))))
    return StructuralMatrices(mesh=mesh, mass=mass, stiffness=stiffness,
                              shear_stiffness=tuple(shear_by_patch), piezo_force=piezo,
                              piezo_charge=charge,
                              shear_strain=strain, shear_gram=gram,
                              viscoelastic=tuple(p.viscoelastic for p in mesh.config.patches),
                              tip_dof=mesh.tip_dof, rigid_body=rigid)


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
        if mesh.config.patches[p].free:
            strain, gram = _free_factors(mesh, kern, p, n)
            strains.append(strain)
            grams.append(gram)
            continue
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
        gram = _Scatter(2 * n_el + 1, samples)(g_all[local])
        strains.append(strain)
        grams.append(gram)
    return tuple(strains), tuple(grams)


def _free_factors(mesh: Mesh, kern, patch: int, n: int) -> tuple:
    """``S_f`` and ``G_f`` of a free layer: 3 samples per element (``u_b'``, ``w''`` at
    both nodes), numbered along the patch, none shared (both jump at a node), so ``G_f``
    is block diagonal and ``K_f = S_f^T G_f S_f``."""
    local = np.flatnonzero(mesh.element_patch[mesh.free_elements] == patch)
    local = local[np.argsort(mesh.free_elements[local])]
    params = mesh.free_params[local]
    s_el = kern.free_layer_strain(params)
    n_el = local.size
    samples = 3 * np.arange(n_el)[:, None] + np.arange(3)[None, :]
    dofs = mesh.free_dofs[local]
    rows = np.broadcast_to(samples[:, :, None], (n_el, 3, 6))
    cols = np.broadcast_to(dofs[:, None, :], (n_el, 3, 6))
    keep = cols >= 0
    strain = sps.csr_matrix((s_el[keep], (rows[keep], cols[keep])), shape=(3 * n_el, n))
    gram = _Scatter(3 * n_el, samples)(kern.free_layer_gram(params))
    return strain, gram
