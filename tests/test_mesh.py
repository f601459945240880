"""Mesh and DOF map: u_p only where a piezo layer is; the clamped root; assembly."""

from __future__ import annotations

import dataclasses

import numpy as np

import acld


def test_structure1_dofs():
    mesh = acld.build_mesh(acld.paper_config("structure1"))
    # 9 nodes x (w, theta, u_b) minus the clamped root, plus u_p on nodes 2, 3, 4.
    assert mesh.n_dofs == 8 * 3 + 3
    assert np.flatnonzero(mesh.node_dofs[:, 3] >= 0).tolist() == [2, 3, 4]
    assert mesh.treated_elements.tolist() == [2, 3]
    assert np.all(mesh.node_dofs[0, :3] == -1)
    assert mesh.dof_labels()[mesh.tip_dof] == "w[8]"


def test_patch_at_the_root_keeps_its_u_p_free():
    cfg = acld.paper_config("structure1")
    at_root = dataclasses.replace(cfg, patches=(dataclasses.replace(cfg.patches[0], start=0.0),))
    mesh = acld.build_mesh(at_root)
    assert mesh.node_dofs[0, 3] == 0  # u_p of node 0 is free, w/theta/u_b clamped
    assert cfg.elements == mesh.n_elements


def test_sparse_assembly_equals_element_by_element_sum():
    # A second assembly method: a Python loop of dense additions over elements.
    cfg = acld.paper_config("structure3")
    st = acld.assemble(acld.build_mesh(cfg), backend="numpy")
    mesh = st.mesh
    from acld.kernels import get_kernels

    kern = get_kernels("numpy")
    n = mesh.n_dofs
    k = np.zeros((n, n))
    for i in range(mesh.treated_elements.size):
        d = mesh.treated_dofs[i]
        keep = d >= 0
        block = kern.treated_stiffness(mesh.treated_params[i:i + 1])[0]
        k[np.ix_(d[keep], d[keep])] += block[np.ix_(keep, keep)]
    for i in range(mesh.beam_elements.size):
        d = mesh.beam_dofs[i]
        keep = d >= 0
        block = kern.beam_stiffness(mesh.beam_params[i:i + 1])[0]
        k[np.ix_(d[keep], d[keep])] += block[np.ix_(keep, keep)]
    np.testing.assert_allclose(st.stiffness.toarray(), k, rtol=0, atol=1e-9 * np.abs(k).max())
