"""Stage: mesh. :class:`~acld.model.config.BeamConfig` -> :class:`Mesh`: nodes, elements, DOFs.

Each node carries ``w, theta, u_b``; ``u_p`` exists only on nodes of treated elements
(docs/paper-notes.md: an untreated node with ``u_p`` would be a zero-mass, zero-stiffness DOF).
Elements are of three kinds: treated (a constrained patch, 8 DOFs), free (a free VEM
layer, the bare element's 6 DOFs; ``codegen.free``) and bare. Each
end's support removes the DOFs :data:`acld.model.supports.END_HOLDS` names (a clamped end
``w, theta, u_b``, a pinned end ``w``, a free end none). A node lies at the load position
(``config.load_x``), like the patch edges. Global DOFs are numbered node by node.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from acld.model.config import MAX_ELEMENTS, MIN_SEGMENT_FRACTION, BeamConfig
from acld.model.supports import END_HOLDS, end_kinds
from acld.errors import ConfigError

#: Names of the per-node DOF slots, in the column order of :attr:`Mesh.node_dofs`.
NODE_DOF_NAMES = ("w", "theta", "u_b", "u_p")
# Meshes beyond MAX_ELEMENTS (the configuration's one cap, acld.model.config) are refused
# before anything is allocated: the cuts at patch edges can add a few elements to
# mesh.elements, and the total obeys the same cap.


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
    load_node : int
        The node at the load position (``config.load_x``).
    free_elements : numpy.ndarray of int
        Elements under a free VEM layer (a patch with no constraining layer).
    free_dofs : numpy.ndarray of int, shape (n_free, 6)
        Their global DOFs, as the bare elements' (-1 where clamped).
    free_params : numpy.ndarray, shape (n_free, 9)
        Kernel parameters (``acld.generated.kernels.FREE_PARAMETERS`` order).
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
    load_node: int = -1
    free_elements: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    free_dofs: np.ndarray = field(default_factory=lambda: np.zeros((0, 6), dtype=np.int64))
    free_params: np.ndarray = field(default_factory=lambda: np.zeros((0, 9)))

    @property
    def n_elements(self) -> int:
        """Number of beam elements."""
        return self.element_patch.size

    @property
    def n_dofs(self) -> int:
        """Number of free physical DOFs."""
        return int(self.node_dofs.max()) + 1

    @property
    def tip_dof(self) -> int:
        """Global DOF of the transverse displacement at the load position (the free tip of
        a cantilever by default): where the disturbance force acts and the "tip" outputs
        are taken. The name stays for compatibility."""
        return int(self.node_dofs[self.load_node, 0])

    def dof_labels(self) -> list[str]:
        """Readable names of the free DOFs, e.g. ``w[8]`` for ``w`` at node 8."""
        labels = [""] * self.n_dofs
        for node, row in enumerate(self.node_dofs):
            for slot, dof in enumerate(row):
                if dof >= 0:
                    labels[dof] = f"{NODE_DOF_NAMES[slot]}[{node}]"
        return labels


def element_edges(config: BeamConfig) -> np.ndarray:
    """Node positions of the mesh that conforms to the patches (m from the root).

    The rule: the beam is cut at every patch edge; each piece between consecutive edges
    is divided into equal elements, the fewest whose length does not exceed
    ``h = beam.length / mesh.elements`` (and ``mesh.max_element_length`` if given) by
    more than ``MIN_SEGMENT_FRACTION``. So
    ``mesh.elements`` is the least number of elements, and a configuration whose edges
    already lie on the uniform grid (the paper's) gets exactly the uniform mesh.

    Edges closer than ``MIN_SEGMENT_FRACTION * h`` to each other (a gap between two
    patches, or a patch edge next to the root or the tip) are merged into one node; a
    patch shorter than that is an error. The load position (``config.load_x``) is a cut
    too, so a node lies on it (or within the merge distance of it).

    Parameters
    ----------
    config : BeamConfig

    Returns
    -------
    numpy.ndarray
        Increasing node positions, first 0, last ``beam.length``.

    Raises
    ------
    ConfigError
        For a patch shorter than ``MIN_SEGMENT_FRACTION`` of an element, or a mesh of
        more than ``MAX_ELEMENTS`` elements.
    """
    length = config.beam.length
    h = length / config.elements
    if config.max_element_length is not None:
        h = min(h, config.max_element_length)
    tiny = MIN_SEGMENT_FRACTION * h
    for i, patch in enumerate(config.patches):
        if patch.length < tiny:
            raise ConfigError(f"patches[{i}].length",
                              f"{patch.length:g} m is shorter than {MIN_SEGMENT_FRACTION:g} "
                              f"of an element ({h:g} m): refine the mesh or drop the patch")
    cuts = sorted({0.0, length, config.load_x, *(p.start for p in config.patches),
                   *(p.end for p in config.patches)})
    edges = [0.0]
    for cut in cuts[1:]:
        if cut - edges[-1] < tiny:  # merge a near-coincident edge into the previous node
            edges[-1] = length if cut == length else edges[-1]
            continue
        edges.append(cut)
    edges[-1] = length
    pieces = np.diff(edges)
    counts = np.maximum(1, np.ceil(pieces / h - MIN_SEGMENT_FRACTION)).astype(np.int64)
    total = int(counts.sum())
    if total > MAX_ELEMENTS:
        raise ConfigError("mesh", f"{total} elements exceed the limit of MAX_ELEMENTS = "
                                  f"{MAX_ELEMENTS} (element length {h:g} m on a {length:g} "
                                  f"m beam, cut at the patch edges)")
    nodes = [np.linspace(a, b, n + 1)[:-1] for a, b, n in zip(edges[:-1], edges[1:], counts)]
    return np.append(np.concatenate(nodes), length)


def _element_patches(config: BeamConfig, node_x: np.ndarray) -> np.ndarray:
    """Index of the patch covering each element (by its midpoint), -1 where bare."""
    mid = 0.5 * (node_x[:-1] + node_x[1:])
    owner = np.full(mid.size, -1, dtype=np.int64)
    for i, patch in enumerate(config.patches):
        owner[(mid > patch.start) & (mid < patch.end)] = i
    for i in range(len(config.patches)):
        if not np.any(owner == i):
            raise ConfigError(f"patches[{i}]", "covers no element of the mesh")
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
        See :func:`element_edges`.
    """
    node_x = element_edges(config)
    n = node_x.size - 1
    owner = _element_patches(config, node_x)
    is_free = np.array([p.free for p in config.patches] + [False], dtype=bool)
    # owner = -1 picks the appended False: a bare element is not free.
    free_el = (owner >= 0) & is_free[owner]
    treated = (owner >= 0) & ~free_el
    has_piezo = np.zeros(n + 1, dtype=bool)
    has_piezo[:-1] |= treated
    has_piezo[1:] |= treated
    present = np.ones((n + 1, 4), dtype=bool)
    present[:, 3] = has_piezo
    root, far = end_kinds(config.supports)
    present[0, list(END_HOLDS[root])] = False
    present[-1, list(END_HOLDS[far])] = False
    node_dofs = np.full((n + 1, 4), -1, dtype=np.int64)
    node_dofs[present] = np.arange(np.count_nonzero(present))

    elements = np.arange(n)
    t_el, b_el = elements[treated], elements[(owner < 0)]
    f_el = elements[free_el]
    treated_dofs = np.concatenate([node_dofs[t_el], node_dofs[t_el + 1]], axis=1)
    beam_dofs = np.concatenate([node_dofs[b_el, :3], node_dofs[b_el + 1, :3]], axis=1)
    free_dofs = np.concatenate([node_dofs[f_el, :3], node_dofs[f_el + 1, :3]], axis=1)

    beam = config.beam
    le = np.diff(node_x)
    props = np.array([beam.width, beam.thickness, beam.youngs_modulus, beam.density])
    base = np.column_stack([le, np.tile(props, (n, 1))])
    beam_params = base[b_el]
    # A passive constraining layer is the piezo's element with d31 = 0 (codegen.verify:
    # "passive element"); its zero force column is dropped in acld.model.assemble.
    layers = np.array([[p.viscoelastic.width, p.viscoelastic.thickness,
                        p.viscoelastic.density, p.constraining.width,
                        p.constraining.thickness, p.constraining.youngs_modulus,
                        p.constraining.density, p.piezo.d31 if p.active else 0.0]
                       if not p.free else [np.nan] * 8
                       for p in config.patches], dtype=float).reshape(-1, 8)
    treated_params = np.concatenate([base[t_el], layers[owner[t_el]]], axis=1)
    free_layers = np.array([[p.viscoelastic.width, p.viscoelastic.thickness,
                             p.viscoelastic.density, p.viscoelastic.poisson_ratio]
                            if p.free else [np.nan] * 4
                            for p in config.patches], dtype=float).reshape(-1, 4)
    free_params = np.concatenate([base[f_el], free_layers[owner[f_el]]], axis=1)
    return Mesh(config=config, node_x=node_x,
                element_patch=owner, node_dofs=node_dofs, treated_elements=t_el,
                beam_elements=b_el, treated_dofs=treated_dofs, beam_dofs=beam_dofs,
                treated_params=treated_params, beam_params=beam_params,
                load_node=_load_node(config, node_x), free_elements=f_el,
                free_dofs=free_dofs, free_params=free_params)


def _load_node(config: BeamConfig, node_x: np.ndarray) -> int:
    """The node at the load position (a cut of :func:`element_edges`, so within the merge
    distance of a node)."""
    node = int(np.argmin(np.abs(node_x - config.load_x)))
    h = np.diff(node_x).min()
    if abs(node_x[node] - config.load_x) > MIN_SEGMENT_FRACTION * h + 1e-12 * node_x[-1]:
        raise ConfigError("load.position", f"no node at {config.load_x:g} m (nearest "
                                           f"{node_x[node]:g} m)")
    return node
