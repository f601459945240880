"""Stage: mesh. :class:`~acld.config.BeamConfig` -> :class:`Mesh`: nodes, elements, DOFs.

Each node carries ``w, theta, u_b``; ``u_p`` exists only on nodes of treated elements
(NOTES.md: an untreated node with ``u_p`` would be a zero-mass, zero-stiffness DOF). The
clamped root removes ``w, theta, u_b`` of node 0. Global DOFs are numbered node by node.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import BeamConfig
from .errors import ConfigError

#: Names of the per-node DOF slots, in the column order of :attr:`Mesh.node_dofs`.
NODE_DOF_NAMES = ("w", "theta", "u_b", "u_p")
_EDGE_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Mesh:
    """Finite-element mesh of a cantilever with ACLD patches.

    Attributes
    ----------
    config : BeamConfig
    node_x : numpy.ndarray, shape (n_nodes,)
        Node positions from the root (m).
    element_patch : numpy.ndarray of int, shape (n_elements,)
        Index of the patch covering each element, -1 where bare.
    node_dofs : numpy.ndarray of int, shape (n_nodes, 4)
        Global DOF of ``w, theta, u_b, u_p`` at each node; -1 where absent or clamped.
    treated_elements, beam_elements : numpy.ndarray of int
        Element indices of each kind.
    treated_dofs : numpy.ndarray of int, shape (n_treated, 8)
        Global DOFs of the treated elements (-1 where clamped).
    beam_dofs : numpy.ndarray of int, shape (n_bare, 6)
        Global DOFs of the bare elements (-1 where clamped).
    treated_params : numpy.ndarray, shape (n_treated, 13)
        Kernel parameters (``acld.generated.kernels.TREATED_PARAMETERS`` order).
    beam_params : numpy.ndarray, shape (n_bare, 5)
        Kernel parameters (``BEAM_PARAMETERS`` order).
    """

    config: BeamConfig
    node_x: np.ndarray
    element_patch: np.ndarray
    node_dofs: np.ndarray
    treated_elements: np.ndarray
    beam_elements: np.ndarray
    treated_dofs: np.ndarray
    beam_dofs: np.ndarray
    treated_params: np.ndarray
    beam_params: np.ndarray

    @property
    def n_elements(self) -> int:
        return self.element_patch.size

    @property
    def n_dofs(self) -> int:
        """Number of free physical DOFs."""
        return int(self.node_dofs.max()) + 1

    @property
    def tip_dof(self) -> int:
        """Global DOF of the transverse displacement at the free tip."""
        return int(self.node_dofs[-1, 0])

    def dof_labels(self) -> list[str]:
        """Readable names of the free DOFs, e.g. ``w[8]`` for ``w`` at node 8."""
        labels = [""] * self.n_dofs
        for node, row in enumerate(self.node_dofs):
            for slot, dof in enumerate(row):
                if dof >= 0:
                    labels[dof] = f"{NODE_DOF_NAMES[slot]}[{node}]"
        return labels


def _fitting_counts(config: BeamConfig, patch_index: int, limit: int = 5) -> list[int]:
    """Element counts whose nodes fall on both edges of a patch."""
    patch, length = config.patches[patch_index], config.beam.length
    counts = np.arange(1, 100_001)
    edges = np.outer(counts, [patch.start, patch.end]) / length
    fits = np.all(np.abs(edges - np.round(edges)) < _EDGE_TOLERANCE * counts[:, None], axis=1)
    return counts[fits][:limit].tolist()


def _element_patches(config: BeamConfig) -> np.ndarray:
    n, length = config.elements, config.beam.length
    owner = np.full(n, -1, dtype=np.int64)
    for i, patch in enumerate(config.patches):
        first, last = patch.start * n / length, patch.end * n / length
        for name, edge in (("start", first), ("start + length", last)):
            if abs(edge - round(edge)) > _EDGE_TOLERANCE * max(1.0, edge):
                counts = _fitting_counts(config, i)
                hint = (f"element counts that fit: {', '.join(map(str, counts))}"
                        if counts else "no element count up to 100000 fits")
                raise ConfigError(
                    f"patches[{i}]",
                    f"{name} = {edge * length / n:g} m is not on an element boundary of the "
                    f"{n}-element mesh (element length {length / n:g} m); {hint}")
        owner[int(round(first)):int(round(last))] = i
    return owner


def build_mesh(config: BeamConfig) -> Mesh:
    """Build the mesh and DOF map of a configuration.

    Parameters
    ----------
    config : BeamConfig

    Returns
    -------
    Mesh

    Raises
    ------
    ConfigError
        If a patch edge is not on an element boundary; the message lists element counts
        that would fit.
    """
    n = config.elements
    owner = _element_patches(config)
    treated = owner >= 0
    has_piezo = np.zeros(n + 1, dtype=bool)
    has_piezo[:-1] |= treated
    has_piezo[1:] |= treated
    present = np.ones((n + 1, 4), dtype=bool)
    present[:, 3] = has_piezo
    present[0, :3] = False  # clamped root: w, theta, u_b of node 0
    node_dofs = np.full((n + 1, 4), -1, dtype=np.int64)
    node_dofs[present] = np.arange(np.count_nonzero(present))

    elements = np.arange(n)
    t_el, b_el = elements[treated], elements[~treated]
    treated_dofs = np.concatenate([node_dofs[t_el], node_dofs[t_el + 1]], axis=1)
    beam_dofs = np.concatenate([node_dofs[b_el, :3], node_dofs[b_el + 1, :3]], axis=1)

    beam = config.beam
    le = beam.length / n
    base = [le, beam.width, beam.thickness, beam.youngs_modulus, beam.density]
    beam_params = np.tile(np.array(base, dtype=float), (b_el.size, 1))
    layers = np.array([[p.viscoelastic.width, p.viscoelastic.thickness,
                        p.viscoelastic.density, p.piezo.width, p.piezo.thickness,
                        p.piezo.youngs_modulus, p.piezo.density, p.piezo.d31]
                       for p in config.patches], dtype=float).reshape(-1, 8)
    treated_params = np.concatenate(
        [np.tile(np.array(base, dtype=float), (t_el.size, 1)), layers[owner[t_el]]], axis=1)
    return Mesh(config=config, node_x=np.linspace(0.0, beam.length, n + 1),
                element_patch=owner, node_dofs=node_dofs, treated_elements=t_el,
                beam_elements=b_el, treated_dofs=treated_dofs, beam_dofs=beam_dofs,
                treated_params=treated_params, beam_params=beam_params)
