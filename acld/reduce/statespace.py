"""First-order form of a second-order model, and its frequency response.

``Y = [X'; X]`` and ``A = [[-M^-1 D, -M^-1 K], [I, 0]]`` (Eq. 29-30 as corrected in
docs/paper-notes.md). Inputs: the piezo voltage of each patch (V), then a disturbance
force (N, by default transverse at the tip). Outputs: tip displacement (m), tip velocity
(m/s) by default, or any spec of :mod:`acld.reduce.outputs` (``outputs=``).
"""

from __future__ import annotations

import numpy as np

from acld.reduce.condense import CondensedModel
from acld.errors import ModelError
from acld.model.ghm import GHMModel
from acld.modes.modal import state_matrix
from acld.reduce.models import StateSpaceModel, input_names

#: Memory (bytes) a dense state space may take; larger models use the sparse routes.
DENSE_LIMIT_BYTES = 4 * 2**30

def check_dense_size(n_coordinates: int, purpose: str = "") -> None:
    """Refuse a dense state space of ``2 n_coordinates`` states over
    :data:`DENSE_LIMIT_BYTES`, before any work towards it.

    Parameters
    ----------
    n_coordinates : int
        Second-order coordinates (physical and dissipation).
    purpose : str
        What needs it, for the message (e.g. ``"lqg's check on the full model"``).

    Raises
    ------
    ModelError
        With the estimate and the limit.
    """
    need = 3 * 8 * (2 * n_coordinates) ** 2  # A, and two dense n x n solves on the way
    if need > DENSE_LIMIT_BYTES:
        what = f" for {purpose}" if purpose else ""
        raise ModelError(f"model: a dense state space of {2 * n_coordinates} states{what} "
                         f"would need about {need / 2**30:.1f} GiB (limit "
                         f"{DENSE_LIMIT_BYTES / 2**30:.0f} GiB); use a coarser mesh, or the "
                         f"sparse routes (modes, reduce, second_order_frequency_response)")


def second_order_state_space(mass, damping, stiffness, forces: np.ndarray, output_dof: int,
                             input_names: tuple, outputs=None,
                             first_order=None) -> StateSpaceModel:
    """State space of ``M X'' + D X' + K X = F u`` with tip outputs.

    Parameters
    ----------
    mass, damping, stiffness : array_like or sparse
    forces : numpy.ndarray, shape (n, n_inputs)
        Force per unit input on each coordinate.
    output_dof : int
        Coordinate whose displacement and velocity are the outputs.
    input_names : tuple of str
    outputs : acld.reduce.outputs.OutputSet, optional
        Outputs instead of the tip displacement and velocity at ``output_dof``.
    first_order : array_like of int, optional
        Coordinates without mass: the state is ``[X_s'; X]``
        (:func:`acld.modes.modal.state_matrix`); no output may read their velocity.

    Returns
    -------
    StateSpaceModel
    """
    check_dense_size(mass.shape[0])
    n = mass.shape[0]
    a, b = state_matrix(mass, damping, stiffness, forces, first_order=first_order)
    if outputs is not None:
        c = _without_first_order_velocities(outputs.state_matrix(n), n, first_order)
        return StateSpaceModel(a, b, c, np.zeros((len(outputs.outputs), forces.shape[1])),
                               input_names, outputs.names, outputs.units)
    c = np.zeros((2, 2 * n))
    c[0, n + output_dof] = 1.0
    c[1, output_dof] = 1.0
    c = _without_first_order_velocities(c, n, first_order)
    return StateSpaceModel(a, b, c, np.zeros((2, forces.shape[1])), input_names)


def _without_first_order_velocities(c: np.ndarray, n: int, first_order) -> np.ndarray:
    """Output rows on ``[X'; X]`` moved onto ``[X_s'; X]`` (first-order coordinates have
    no velocity state, :func:`acld.modes.modal.state_matrix`)."""
    if first_order is None or not len(first_order):
        return c
    if np.any(c[:, first_order]):
        raise ModelError("model: an output reads the velocity of a first-order coordinate")
    keep = np.setdiff1d(np.arange(n), first_order)
    return np.hstack([c[:, keep], c[:, n:]])


def _forces(piezo_force: np.ndarray, n: int, disturbance_dof: int) -> np.ndarray:
    if not 0 <= disturbance_dof < n:
        raise ModelError(f"disturbance_dof: must be a physical DOF in 0..{n - 1}, "
                         f"got {disturbance_dof}")
    f = np.zeros((piezo_force.shape[0], piezo_force.shape[1] + 1))
    f[:, :-1] = piezo_force
    f[disturbance_dof, -1] = 1.0
    return f


def condensed_state_space(model: CondensedModel, disturbance_dof: int | None = None,
                          outputs=None) -> StateSpaceModel:
    """State space of the condensed model (physical coordinates only).

    Parameters
    ----------
    model : CondensedModel
    disturbance_dof : int, optional
        Physical DOF of the disturbance force; default the tip's transverse DOF.
    outputs : str or sequence of str or OutputSet, optional
        Its outputs (:func:`acld.reduce.outputs.build_outputs`); default the tip
        displacement and velocity.

    Returns
    -------
    StateSpaceModel
    """
    return _tip_state_space(model, model.tip_dof, model.mass.shape[0], disturbance_dof,
                            model.ghm.structure, outputs)


def full_state_space(model: GHMModel, disturbance_dof: int | None = None,
                     outputs=None) -> StateSpaceModel:
    """State space of the full GHM model (physical and dissipation coordinates).

    Parameters
    ----------
    model : GHMModel
    disturbance_dof : int, optional
        Physical DOF of the disturbance force; default the tip's transverse DOF.
    outputs : str or sequence of str or OutputSet, optional
        Its outputs (:func:`acld.reduce.outputs.build_outputs`); default the tip
        displacement and velocity.

    Returns
    -------
    StateSpaceModel
    """
    return _tip_state_space(model, model.tip_dof, model.n_physical, disturbance_dof,
                            model.structure, outputs)


def _tip_state_space(model, tip_dof: int, n_physical: int, disturbance_dof, structure,
                     outputs) -> StateSpaceModel:
    from acld.reduce.outputs import build_outputs

    dof = tip_dof if disturbance_dof is None else disturbance_dof
    forces = _forces(model.piezo_force, n_physical, dof)
    source = getattr(model, "ghm", model)  # a CondensedModel keeps its GHM model
    names = input_names(model.piezo_force.shape[1],
                        source.structure.mesh.config.voltage_patches)
    chosen = None if outputs is None else build_outputs(outputs, structure)
    rigid = getattr(model, "rigid_vectors", None)
    if rigid is None or rigid.shape[1] == 0:
        return second_order_state_space(model.mass, model.damping, model.stiffness, forces,
                                        tip_dof, names, chosen,
                                        getattr(model, "first_order", None))
    if getattr(model, "first_order", np.zeros(0)).size:
        raise ModelError("model: a state space of first-order internal coordinates (e.g. "
                         "ADF) with rigid-body modes is not handled yet")
    # Rigid-body modes: the flexible coordinates X = T q (T^T M R = 0, so T^T projects
    # the equations exactly); the outputs are the flexible part of the motion. The piezo
    # forces are self-equilibrated (R^T F_c = 0): the rigid motion is out of their reach.
    from acld.model.supports import flexible_coordinates

    basis = flexible_coordinates(model.mass, rigid)
    m, d, k = (basis.T @ (a @ basis) for a in (model.mass, model.damping, model.stiffness))
    ss = second_order_state_space(m, d, k, basis.T @ forces, 0, names)
    n_f = basis.shape[1]
    if chosen is None:
        c = np.zeros((2, 2 * n_f))
        c[0, n_f:] = basis[tip_dof]
        c[1, :n_f] = basis[tip_dof]
        return StateSpaceModel(ss.a, ss.b, c, ss.d, names, basis=basis)
    ss_rows = chosen.state_matrix(basis.shape[0])
    n = basis.shape[0]
    c = np.hstack([ss_rows[:, :n] @ basis, ss_rows[:, n:] @ basis])
    return StateSpaceModel(ss.a, ss.b, c, np.zeros((c.shape[0], ss.b.shape[1])), names,
                           chosen.names, chosen.units, basis=basis)


def second_order_frequency_response(model: GHMModel, frequencies_hz,
                                    input_column: int = 0) -> np.ndarray:
    """Tip displacement per unit input of the full GHM model, sparse: one LU of
    ``K - w^2 M + i w D`` per frequency (no dense state matrix).

    Parameters
    ----------
    model : GHMModel
    frequencies_hz : array_like
    input_column : int
        Input: a patch's voltage (``0 .. n_patches - 1``) or the tip force (the last).

    Returns
    -------
    numpy.ndarray of complex, shape (n_frequencies,)
        m/V or m/N.
    """
    import scipy.sparse as sps
    import scipy.sparse.linalg as spla

    n_v = model.piezo_force.shape[1]
    if not 0 <= input_column <= n_v:
        raise ModelError(f"input_column: must be in 0..{n_v}, got {input_column}")
    force = (model.piezo_force[:, input_column] if input_column < n_v
             else model.force_vector(model.tip_dof))
    out = np.empty(len(frequencies_hz), dtype=complex)
    for i, f in enumerate(np.asarray(frequencies_hz, dtype=float)):
        w = 2 * np.pi * f
        pencil = sps.csc_matrix(model.stiffness - w * w * model.mass + 1j * w * model.damping)
        out[i] = spla.splu(pencil).solve(force.astype(complex))[model.tip_dof]
    return out


def frequency_response(a, b, c, d, frequencies_hz) -> np.ndarray:
    """``G(i w) = C (i w I - A)^-1 B + D`` at each frequency.

    Parameters
    ----------
    a, b, c, d : numpy.ndarray
        The state-space matrices.
    frequencies_hz : array_like

    Returns
    -------
    numpy.ndarray of complex, shape (n_frequencies, n_outputs, n_inputs)
    """
    a = np.asarray(a)
    eye = np.eye(a.shape[0])
    out = np.empty((len(frequencies_hz), c.shape[0], b.shape[1]), dtype=complex)
    for i, f in enumerate(np.asarray(frequencies_hz, dtype=float)):
        out[i] = c @ np.linalg.solve(2j * np.pi * f * eye - a, b) + d
    return out
