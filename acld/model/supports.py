"""Supports and rigid-body modes of a beam.

What each end holds (the DOFs of its node that are removed from the model):

``clamped``
    ``w``, ``theta`` and ``u_b``: the base beam is built in. The piezo (or constraining)
    layer's ``u_p`` stays free: the treatment is bonded to the base through the VEM, not
    to the wall (as for the paper's cantilever).
``pinned``
    ``w`` only. The rotation is free, and so is the axial sliding of every layer: ``u_b``
    and ``u_p`` are free, so the layers' end forces vanish (``N_b = N_p = 0``, natural
    conditions). These are the simply supported ends of the sandwich theory (Mead and
    Markus 1969; Rao 1978), whose modes are ``w = sin(n pi x / L)`` with axial
    displacements ``~ cos(n pi x / L)``, non-zero at the ends. A pin that held ``u_b``
    would carry an axial reaction and stiffen a treated beam's modes.
``free``
    nothing.

Rigid-body modes: a support that leaves the beam free to move without straining it
leaves a null space of the stiffness (zero frequency). We count each independent motion:

* ``axial translation`` (``u_b = u_p = 1`` everywhere): when no end is clamped
  (pinned-pinned and free-free);
* ``transverse translation`` (``w = 1``) and ``rotation`` (``w = x - L/2``,
  ``theta = 1``, ``u_b = 0``, ``u_p = -d`` with ``d = (t_b + t_p) / 2 + t_v`` the distance
  between the base's and the piezo's mid-planes, so that the VEM shear
  ``((u_p - u_b) + d theta) / t_v`` is zero): when neither end holds ``w`` (free-free).

So a free-free beam, bare or treated, has 3 (2 in bending, 1 axial); pinned-pinned 1
(axial); every support with a clamped end none. They are zero-strain motions of the
physical coordinates, with zero GHM dissipation coordinates (the VEM is not sheared),
so they are exact null vectors of the augmented stiffness and of the damping; every
other mode is mass-orthogonal to them (``l^2 r^T M phi = 0`` follows from
``r^T K = r^T D = 0``). They are listed apart and never counted among the modes: the
dense eigen-route solves the constrained pencil ``T^T (l^2 M + l D + K) T`` on a basis of
``{x : R^T M x = 0}`` (:func:`constrained_pencil`), whose stiffness is regular; the sparse
route shifts away from 0, inverts the bordered system ``[[K, M R], [R^T M, 0]]`` for its
undamped guesses (:func:`bordered_inverse`) and drops any zero eigenvalue it meets
(:func:`mostly_rigid`); static responses are the flexible (inertia-relief) ones
(:func:`flexible_solve`), and state spaces use the flexible coordinates
(:func:`flexible_coordinates`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from acld.errors import NumericalError

#: The node slots (``w, theta, u_b, u_p`` = 0..3) each kind of end removes.
END_HOLDS = {"clamped": (0, 1, 2), "pinned": (0,), "free": ()}
#: A rigid-body vector is accepted when ``|K r| <= RIGID_TOLERANCE |K| |r|``.
RIGID_TOLERANCE = 1e-9


def end_kinds(supports: str) -> tuple[str, str]:
    """The root's and the far end's kind, e.g. ``("clamped", "free")``.

    Parameters
    ----------
    supports : str
        One of :data:`acld.model.config.SUPPORTS`.
    """
    root, far = supports.split("-")
    return root, far


@dataclass(frozen=True)
class RigidBodyModes:
    """The rigid-body motions of a supported beam (physical coordinates).

    Attributes
    ----------
    names : tuple of str
        ``"axial translation"``, ``"transverse translation"``, ``"rotation"``.
    vectors : numpy.ndarray, shape (n_dofs, r)
        Mass-orthonormal (``R^T M R = I``) once :func:`mass_normalised` has run.
    """

    names: tuple
    vectors: np.ndarray

    @property
    def count(self) -> int:
        """Number of rigid-body modes."""
        return len(self.names)


def rigid_body_modes(mesh) -> RigidBodyModes:
    """The rigid-body motions the supports of ``mesh`` leave (module docstring).

    Parameters
    ----------
    mesh : acld.model.mesh.Mesh

    Returns
    -------
    RigidBodyModes
        Not yet mass-normalised.
    """
    root, far = end_kinds(mesh.config.supports)
    n = mesh.n_dofs
    dofs = mesh.node_dofs
    names, columns = [], []
    if "clamped" not in (root, far):
        r = np.zeros(n)
        for slot in (2, 3):
            present = dofs[:, slot] >= 0
            r[dofs[present, slot]] = 1.0
        names.append("axial translation")
        columns.append(r)
    if root == far == "free":
        r = np.zeros(n)
        r[dofs[:, 0]] = 1.0
        names.append("transverse translation")
        columns.append(r)
        r = np.zeros(n)
        r[dofs[:, 0]] = mesh.node_x - 0.5 * mesh.config.beam.length
        r[dofs[:, 1]] = 1.0
        offset = _piezo_offsets(mesh)
        has = dofs[:, 3] >= 0
        r[dofs[has, 3]] = -offset[has]
        names.append("rotation")
        columns.append(r)
    return RigidBodyModes(tuple(names), np.column_stack(columns) if columns
                          else np.zeros((n, 0)))


def _piezo_offsets(mesh) -> np.ndarray:
    """``d = (t_b + t_p) / 2 + t_v`` at each node (of the patch of an element at it)."""
    offset = np.zeros(mesh.node_x.size)
    t_b = mesh.config.beam.thickness
    for element in mesh.treated_elements[::-1]:  # the left element wins at a shared node
        patch = mesh.config.patches[mesh.element_patch[element]]
        d = 0.5 * (t_b + patch.constraining.thickness) + patch.viscoelastic.thickness
        offset[element:element + 2] = d
    return offset


def mass_normalised(rigid: RigidBodyModes, mass, stiffness) -> RigidBodyModes:
    """Check that each vector is a null vector of ``stiffness`` and make them
    mass-orthonormal.

    Parameters
    ----------
    rigid : RigidBodyModes
    mass, stiffness : scipy.sparse matrix
        Physical ``M`` and ``K`` (any viscoelastic modulus: the VEM is not sheared).

    Raises
    ------
    NumericalError
        If a vector strains the beam (e.g. two touching patches of different
        thickness sharing a node, so that no rigid rotation leaves both unsheared).
    """
    if rigid.count == 0:
        return rigid
    r = rigid.vectors
    scale = spla.norm(stiffness, 1) * np.abs(r).sum(axis=0)
    residual = np.abs(stiffness @ r).sum(axis=0)
    for name, res, size in zip(rigid.names, residual, scale):
        if res > RIGID_TOLERANCE * size:
            raise NumericalError(f"supports: the {name} of the beam strains it "
                                 f"(|K r| / |K| |r| = {res / size:.2e}); touching patches "
                                 f"of different thickness cannot rotate rigidly")
    gram = r.T @ (mass @ r)
    factor = sla.cholesky(gram, lower=True)
    return RigidBodyModes(rigid.names, sla.solve_triangular(factor, r.T, lower=True).T)


def padded(rigid: RigidBodyModes, n_total: int) -> np.ndarray:
    """The vectors with zeros on the GHM dissipation coordinates, ``(n_total, r)``.

    Parameters
    ----------
    rigid : RigidBodyModes
    n_total : int
    """
    out = np.zeros((n_total, rigid.count))
    out[:rigid.vectors.shape[0]] = rigid.vectors
    return out


def flexible_coordinates(mass, rigid: np.ndarray) -> np.ndarray:
    """A basis ``T`` of ``{x : R^T M x = 0}`` that keeps the coordinates physical: ``r``
    pivot DOFs (column-pivoted QR of ``(M R)^T``) are eliminated,
    ``x_p = -(C_p^T)^-1 C_o^T x_o`` with ``C = M R``, and the others are the new
    coordinates (``T[o] = I``). Unlike an orthonormal basis, it does not mix axial,
    rotational and dissipation coordinates, whose stiffnesses span about 1e9.

    Parameters
    ----------
    mass : array_like or scipy.sparse matrix
    rigid : numpy.ndarray, shape (n, r)

    Returns
    -------
    numpy.ndarray, shape (n, n - r)
    """
    c = np.asarray(mass @ rigid)
    n, r = c.shape
    _, _, order = sla.qr(c.T, mode="economic", pivoting=True)
    pivots, others = np.sort(order[:r]), np.sort(order[r:])
    basis = np.zeros((n, n - r))
    basis[others, np.arange(n - r)] = 1.0
    basis[pivots] = -np.linalg.solve(c[pivots].T, c[others].T)
    return basis


def flexible_solver(stiffness, mass, rigid: np.ndarray):
    """One sparse LU of the bordered system of :func:`flexible_solve`; returns its solve.

    Parameters
    ----------
    stiffness, mass : scipy.sparse matrix
    rigid : numpy.ndarray, shape (n, r)
        Rigid-body vectors (zero columns: a plain LU of ``K``).

    Returns
    -------
    callable
        ``F -> x`` with ``K x = F - M R l``, ``R^T M x = 0``.
    """
    n = stiffness.shape[0]
    if rigid.shape[1] == 0:
        lu = spla.splu(sps.csc_matrix(stiffness))
        return lu.solve
    mr = sps.csr_matrix(np.asarray(mass @ rigid))
    lu = spla.splu(sps.bmat([[stiffness, mr], [mr.T, None]], format="csc"))

    def solve(forces):
        forces = np.asarray(forces, dtype=float)
        pad = np.zeros((rigid.shape[1],) + forces.shape[1:])
        return lu.solve(np.concatenate([forces, pad]))[:n]

    return solve


def flexible_solve(stiffness, mass, rigid: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """The flexible (inertia-relief) static response: ``K x = P F`` with ``R^T M x = 0``.

    ``P F = F - M R R^T F`` takes away the part of the load that accelerates the beam as a
    rigid body (``R`` mass-orthonormal); the bordered system
    ``[[K, M R], [R^T M, 0]] [x; l] = [F; 0]`` is regular and sparse. With no rigid-body
    mode it is ``K^-1 F``.

    Parameters
    ----------
    stiffness, mass : scipy.sparse matrix
    rigid : numpy.ndarray, shape (n, r)
        Mass-orthonormal rigid-body vectors (zero columns: none).
    forces : numpy.ndarray, shape (n, k)

    Returns
    -------
    numpy.ndarray, shape (n, k)
    """
    return flexible_solver(stiffness, mass, rigid)(forces)


def constrained_pencil(constraint: np.ndarray, *matrices):
    """The matrices on an orthonormal basis ``T`` of ``{y : C^T y = 0}``, ``C = M R``
    (scaled as the matrices are): ``T^T A T`` each, whose stiffness is regular.

    Parameters
    ----------
    constraint : numpy.ndarray, shape (n, r)
        ``M R`` (no columns: the matrices are returned as they are).
    *matrices : numpy.ndarray
        Dense ``(n, n)``.

    Returns
    -------
    basis : numpy.ndarray or None
        ``T``, ``(n, n - r)``; ``None`` without rigid-body modes.
    projected : tuple of numpy.ndarray
    """
    if constraint.shape[1] == 0:
        return None, matrices
    basis = sla.null_space(constraint.T)
    return basis, tuple(basis.T @ a @ basis for a in matrices)


def bordered_inverse(stiffness, constraint: np.ndarray) -> spla.LinearOperator:
    """``K^-1`` on the complement of the rigid-body modes, as an operator: the bordered
    solve :func:`flexible_solver` with ``M R = constraint``; the rigid-body modes map to 0
    (an eigen-solver in shift-invert mode never returns them).

    Parameters
    ----------
    stiffness : scipy.sparse matrix
    constraint : numpy.ndarray, shape (n, r)
        ``M R`` (no columns: a plain ``K^-1``).
    """
    n = stiffness.shape[0]
    solve = flexible_solver(stiffness, sps.identity(n, format="csr"), constraint)
    return spla.LinearOperator(stiffness.shape, matvec=solve, dtype=float)


def mostly_rigid(constraint: np.ndarray, mass, vectors: np.ndarray) -> np.ndarray:
    """Which vectors have more than half their kinetic energy in the rigid-body motions
    (``constraint = M R``, ``R`` mass-orthonormal, so ``|C^T phi|^2`` is that energy).

    Parameters
    ----------
    constraint : numpy.ndarray, shape (n, r)
    mass : array_like or scipy.sparse matrix
    vectors : numpy.ndarray, shape (n, k)

    Returns
    -------
    numpy.ndarray of bool, shape (k,)
    """
    if constraint.shape[1] == 0:
        return np.zeros(vectors.shape[1], dtype=bool)
    rigid = np.sum(np.abs(constraint.T @ vectors) ** 2, axis=0)
    total = np.real(np.einsum("ij,ij->j", vectors.conj(), mass @ vectors))
    return rigid > 0.5 * np.maximum(total, 1e-300)
