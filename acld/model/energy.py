"""The stiffness form ``phi^T K phi`` and the product ``K phi`` of a GHM model, evaluated
element by element without cancellation.

Why: the assembled bending stiffness of a fine mesh cannot resolve its own lowest
modes in double precision. Each element matrix carries rounding of relative size
``eps``; a smooth mode's nodal values are dominated by rigid motion of every element,
which the exact matrix annihilates but the rounded one does not, so ``phi^T K phi`` is
perturbed by about ``eps n^4`` relative (measured: mode 1 of the bare 0.2616 m beam off by
1.1e-3 at 2000 elements, 1% at 4000, whatever the solver). Subtracting each element's
rigid motion from its DOFs before applying the element matrix (exact null vectors,
``codegen.verify``: "stiffness null space") makes the element energies well-conditioned;
the eigenvalues are then refined from these forms (:mod:`acld.modes.spectrum`), which is
second-order accurate in the eigenvector error, and the eigenvectors are refined and
verified with residuals ``P(l) phi`` whose ``K phi`` is formed the same way
(:class:`ElementStiffness`): its rounding is about ``eps n^2`` relative to the mode's own
forces instead of ``eps n^4``.

Rigid motion of an element from its left node ``i`` at local position ``x``:
``w = w_i + theta_i x``, ``theta = theta_i``, ``u_b = u_bi``, ``u_p = u_bi - d theta_i``
(``d = (t_p + t_b)/2 + t_v``), which strains neither layer nor the VEM. A free-layer
element (``codegen.free``) has the bare element's DOFs and the same rigid motion; its
layer's strain samples ``S_f`` are taken from its rigid-free DOFs.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps

from acld.model.ghm import GHMModel
from acld.model.kernels import get_kernels
from acld.model.viscoelastic import layer_model


def _element_values(vectors: np.ndarray, dofs: np.ndarray) -> np.ndarray:
    """``(n_el, n_dof_el, k)`` element DOF values; clamped DOFs are zero."""
    values = vectors[np.maximum(dofs, 0)]
    values[dofs < 0] = 0.0
    return values


def _rigid_free(q: np.ndarray, le: np.ndarray, d: np.ndarray | None) -> np.ndarray:
    """Element DOFs less the rigid motion of the element's left node (see module)."""
    w_i, theta_i, u_i = q[:, 0], q[:, 1], q[:, 2]
    out = q.copy()
    le = le[:, None]
    if d is None:  # bare: w, theta, u_b at both nodes
        out[:, 0] = 0.0
        out[:, 1] = 0.0
        out[:, 2] = 0.0
        out[:, 3] = q[:, 3] - w_i - theta_i * le
        out[:, 4] = q[:, 4] - theta_i
        out[:, 5] = q[:, 5] - u_i
        return out
    u_p = u_i - d[:, None] * theta_i
    out[:, 0] = 0.0
    out[:, 1] = 0.0
    out[:, 2] = 0.0
    out[:, 3] = q[:, 3] - u_p
    out[:, 4] = q[:, 4] - w_i - theta_i * le
    out[:, 5] = q[:, 5] - theta_i
    out[:, 6] = q[:, 6] - u_i
    out[:, 7] = q[:, 7] - u_p
    return out


class ElementStiffness:
    """``K phi`` and ``phi^T K phi`` of a GHM model from its element matrices (see module).

    The element matrices, DOF tables and per-patch GHM factors are computed once, so
    that repeated products (the inverse iteration of :mod:`acld.modes.spectrum`) cost a
    few vectorised contractions each.

    Parameters
    ----------
    model : GHMModel
    backend : {"numpy", "c"}, optional
        Element kernel backend (default: :func:`acld.model.kernels.default_backend`).
    """

    def __init__(self, model: GHMModel, backend: str | None = None):
        kern = get_kernels(backend)
        st = model.structure
        mesh = st.mesh
        self.n_physical, self.n_total = model.n_physical, model.n_total
        tp, bp = mesh.treated_params, mesh.beam_params
        self._tp_le, self._bp_le = tp[:, 0], bp[:, 0]
        # TREATED_PARAMETERS: le, b_b, t_b, E_b, rho_b, b_v, t_v, rho_v, b_p, t_p, ...
        self._d = (tp[:, 9] + tp[:, 2]) / 2 + tp[:, 6]
        fp = mesh.free_params
        self._fp_le = fp[:, 0]
        self._t_dofs, self._b_dofs = mesh.treated_dofs, mesh.beam_dofs
        self._f_dofs = mesh.free_dofs
        self._k_t, self._k_b = kern.treated_stiffness(tp), kern.beam_stiffness(bp)
        self._k_f = kern.beam_stiffness(fp[:, :5])  # a free element's elastic part
        self._scatter_t = _scatter_matrix(mesh.treated_dofs, self.n_physical)
        self._scatter_b = _scatter_matrix(mesh.beam_dofs, self.n_physical)
        self._scatter_f = _scatter_matrix(mesh.free_dofs, self.n_physical)
        strain_blocks = kern.treated_shear_strain(tp)
        free_blocks = kern.free_layer_strain(fp)
        owner = mesh.element_patch[mesh.treated_elements]
        free_owner = mesh.element_patch[mesh.free_elements]
        self._patches = []
        for p, (vem, gram, strain) in enumerate(zip(st.viscoelastic, st.shear_gram,
                                                    st.shear_strain)):
            free = mesh.config.patches[p].free
            elements = mesh.free_elements if free else mesh.treated_elements
            local = np.flatnonzero((free_owner if free else owner) == p)
            local = local[np.argsort(elements[local])]
            blocks = (free_blocks if free else strain_blocks)[local]
            # Stiffness factors of the terms, as in acld.model.ghm.build_ghm: the layer's
            # viscoelastic model gives them (acld.model.viscoelastic).
            material = layer_model(vem)
            c_k = material.coefficients(material.terms(vem), kern)[:, 2]
            self._patches.append(((local, free), blocks, sps.csr_matrix(vem.g_inf * gram),
                                  sps.csr_matrix(strain.T), 1.0 + c_k.sum(), c_k))

    def _rigid_free(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q_t = _rigid_free(_element_values(x, self._t_dofs), self._tp_le, self._d)
        q_b = _rigid_free(_element_values(x, self._b_dofs), self._bp_le, None)
        q_f = _rigid_free(_element_values(x, self._f_dofs), self._fp_le, None)
        return q_t, q_b, q_f

    def _strain(self, q, where, blocks) -> np.ndarray:
        """The strain samples of a patch from the rigid-free DOFs ``q = (q_t, q_b, q_f)``.
        A constrained patch: the shear at the left node and midpoint of every element,
        and the right node of the last. A free layer: ``u_b'``, ``w''(0)``, ``w''(le)`` of
        every element (none shared)."""
        local, free = where
        if free:
            samples = np.einsum("eij,ejk->eik", blocks, q[2][local])
            return samples.reshape(-1, q[2].shape[2])
        q_t = q[0]
        samples = np.einsum("eij,ejk->eik", blocks, q_t[local])
        return np.concatenate([samples[:, :2].reshape(2 * samples.shape[0], q_t.shape[2]),
                               samples[-1:, 2]])

    def form(self, vectors: np.ndarray) -> np.ndarray:
        """``phi_j^T K phi_j`` (transpose, not conjugate) for each column.

        Parameters
        ----------
        vectors : numpy.ndarray, shape (n_total, k) or (n_total,)

        Returns
        -------
        numpy.ndarray, shape (k,) (or a scalar for a 1-D input)
        """
        vectors = np.asarray(vectors)
        single = vectors.ndim == 1
        phi = vectors[:, None] if single else vectors
        x, z = phi[:self.n_physical], phi[self.n_physical:]
        q = self._rigid_free(x)
        q_t, q_b, q_f = q
        total = (np.einsum("eik,eij,ejk->k", q_t, self._k_t, q_t)
                 + np.einsum("eik,eij,ejk->k", q_b, self._k_b, q_b)
                 + np.einsum("eik,eij,ejk->k", q_f, self._k_f, q_f))
        offset = 0
        for local, blocks, g, _, high, c_ks in self._patches:
            beta = self._strain(q, local, blocks)
            g_beta = g @ beta
            total = total + high * np.einsum("ik,ik->k", beta, g_beta)
            r = g.shape[0]
            for c_k in c_ks:
                z_k = z[offset:offset + r]
                total = total - 2 * c_k * np.einsum("ik,ik->k", z_k, g_beta) \
                    + c_k * np.einsum("ik,ik->k", z_k, g @ z_k)
                offset += r
        return total[0] if single else total

    def apply(self, vectors: np.ndarray) -> np.ndarray:
        """``K phi`` for each column, from the rigid-free element DOFs.

        Parameters
        ----------
        vectors : numpy.ndarray, shape (n_total, k) or (n_total,)

        Returns
        -------
        numpy.ndarray, the shape of ``vectors``
        """
        vectors = np.asarray(vectors)
        single = vectors.ndim == 1
        phi = vectors[:, None] if single else vectors
        k = phi.shape[1]
        q = self._rigid_free(phi[:self.n_physical])
        q_t, q_b, q_f = q
        f_t = np.einsum("eij,ejk->eik", self._k_t, q_t).reshape(q_t.shape[0] * 8, k)
        f_b = np.einsum("eij,ejk->eik", self._k_b, q_b).reshape(q_b.shape[0] * 6, k)
        f_f = np.einsum("eij,ejk->eik", self._k_f, q_f).reshape(q_f.shape[0] * 6, k)
        out = np.zeros(phi.shape, dtype=np.result_type(phi, float))
        out[:self.n_physical] = (self._scatter_t @ f_t + self._scatter_b @ f_b
                                 + self._scatter_f @ f_f)
        offset = self.n_physical
        for local, blocks, g, strain_t, high, c_ks in self._patches:
            g_beta = g @ self._strain(q, local, blocks)
            y = high * g_beta
            r = g.shape[0]
            for c_k in c_ks:
                g_z = g @ phi[offset:offset + r]
                y = y - c_k * g_z  # K_xz = -c_k S^T G
                out[offset:offset + r] = c_k * (g_z - g_beta)
                offset += r
            out[:self.n_physical] += strain_t @ y
        return out[:, 0] if single else out

    def rounding(self, vectors: np.ndarray) -> np.ndarray:
        """A bound on the rounding of :meth:`apply`, per coordinate and column:
        ``eps`` times the element products in absolute values, scattered.

        The element forces of a smooth mode nearly cancel at every node (bending: as
        ``(h beta)^-3`` relative on the rotations), so the residual of an exact
        eigenvector computed in double precision is not zero but about this large.

        Parameters
        ----------
        vectors : numpy.ndarray, shape (n_total, k)

        Returns
        -------
        numpy.ndarray, shape (n_total, k), real
        """
        phi = np.abs(np.asarray(vectors))
        k = phi.shape[1]
        q = tuple(np.abs(v) for v in self._rigid_free(np.asarray(vectors)[:self.n_physical]))
        q_t, q_b, q_f = q
        out = np.zeros(phi.shape)
        out[:self.n_physical] = (
            self._scatter_t @ np.einsum("eij,ejk->eik", np.abs(self._k_t), q_t).reshape(-1, k)
            + self._scatter_b @ np.einsum("eij,ejk->eik", np.abs(self._k_b), q_b).reshape(-1, k)
            + self._scatter_f @ np.einsum("eij,ejk->eik", np.abs(self._k_f), q_f).reshape(-1, k))
        offset = self.n_physical
        for local, blocks, g, strain_t, high, c_ks in self._patches:
            beta = self._strain(q, local, np.abs(blocks))
            g_beta = abs(g) @ beta
            y = high * g_beta
            r = g.shape[0]
            for c_k in c_ks:
                g_z = abs(g) @ phi[offset:offset + r]
                y = y + abs(c_k) * g_z
                out[offset:offset + r] = abs(c_k) * (g_z + g_beta)
                offset += r
            out[:self.n_physical] += abs(strain_t) @ y
        return np.finfo(float).eps * out


def _scatter_matrix(dofs: np.ndarray, n: int) -> sps.csr_matrix:
    """``(n, n_el * n_dof_el)`` 0/1 matrix summing element vectors into global DOFs."""
    flat = dofs.ravel()
    keep = np.flatnonzero(flat >= 0)
    return sps.csr_matrix((np.ones(keep.size), (flat[keep], keep)), shape=(n, flat.size))


def stiffness_form(model: GHMModel, vectors: np.ndarray, backend: str | None = None) -> np.ndarray:
    """``phi_j^T K phi_j`` (transpose, not conjugate) for each column of ``vectors``.

    Equal in exact arithmetic to ``phi^T K phi`` with the assembled GHM stiffness ``K``
    (tested), but without the rigid-motion cancellation of the bending terms.

    Parameters
    ----------
    model : GHMModel
    vectors : numpy.ndarray, shape (n_total, k) or (n_total,)
        Real or complex.
    backend : {"numpy", "c"}, optional
        Element kernel backend.

    Returns
    -------
    numpy.ndarray, shape (k,) (or a scalar for a 1-D input)
    """
    return ElementStiffness(model, backend).form(vectors)


def rounding_estimate(model: GHMModel) -> float:
    """Bound on the relative rounding of the assembled stiffness on a smooth mode.

    ``eps |phi|^T |K| |phi| / phi^T K phi`` for the bending shape ``w = (x/L)^2`` of
    the whole section about the base beam's mid-plane (``theta = w'``, ``u_b = 0``,
    ``u_p = -d theta``, no shear in the VEM, dissipation coordinates 0), the form below
    from the element matrices: the assembled form's rounding cannot exceed about
    ``eps |phi|^T |K| |phi|``, and it grows as ``eps n^4`` (measured on this shape: the
    actual error is 5-60 times below this bound; on mode 1 of a bare beam at 2000
    elements the bound is 8.5e-3 and the error 1.1e-3). Costs one sparse product.

    Parameters
    ----------
    model : GHMModel

    Returns
    -------
    float
    """
    mesh = model.structure.mesh
    length = mesh.node_x[-1]
    x = mesh.node_x / length
    theta = 2 * x / length
    phi = np.zeros(model.n_total)
    for slot, values in ((0, x ** 2), (1, theta)):
        free = mesh.node_dofs[:, slot] >= 0
        phi[mesh.node_dofs[free, slot]] = values[free]
    tp = mesh.treated_params
    d = (tp[:, 9] + tp[:, 2]) / 2 + tp[:, 6]  # as ElementStiffness: (t_p + t_b)/2 + t_v
    for col, node in ((3, mesh.treated_elements), (7, mesh.treated_elements + 1)):
        dof = mesh.treated_dofs[:, col]
        free = dof >= 0
        phi[dof[free]] = -d[free] * theta[node[free]]
    accurate = ElementStiffness(model, model.backend).form(phi)
    bound = np.abs(phi) @ (abs(model.stiffness) @ np.abs(phi))
    return float(np.finfo(float).eps * bound / max(accurate, 1e-300))
