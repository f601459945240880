"""Sensors as model outputs (issue 14, item 1): charge, displacement, velocity, strain.

Each output is checked against a reference written here: a Gauss quadrature of the piezo
layer's strain, Hermite interpolation coded in the test, the closed-form surface strain
of a cantilever under a tip load, and the voltage's force column (reciprocity).
"""

from __future__ import annotations

import json
from importlib.resources import files

import numpy as np
import pytest

import acld
from acld.errors import ModelError
from acld.model.assemble import assemble
from acld.model.kernels import c_available
from acld.model.mesh import build_mesh
from acld.reduce.outputs import build_outputs, split_spec
from acld.reduce.statespace import full_state_space

#: Two patches whose edges are off the uniform 10-element grid (0.02616 m elements), with
#: different piezo widths, so every element kind and a non-uniform mesh appear.
OFF_GRID = """
[beam]
length = 0.2616
width = 0.0127
thickness = 0.002286
youngs_modulus = 7.1e10
density = 2700.0
[mesh]
elements = 10
""" + "".join(f"""
[[patches]]
start = {start}
length = {length}
[patches.viscoelastic]
thickness = 0.00025
density = 1250.0
g_inf = 5.0e5
ghm = [ {{ alpha = 6.0, zeta = 4.0, omega = 1.0e4 }} ]
[patches.piezo]
thickness = 0.000762
youngs_modulus = 7.4e10
density = 7600.0
d31 = -1.75e-10
width = {width}
""" for start, length, width in ((0.031, 0.05, 0.0127), (0.15, 0.037, 0.01)))


@pytest.fixture(scope="module")
def off_grid():
    return acld.build_model(acld.loads_config(OFF_GRID))


def _hermite_w(xi, le):
    """Cubic Hermite functions on (w_i, theta_i, w_j, theta_j), written here."""
    return np.array([1 - 3 * xi**2 + 2 * xi**3, le * xi * (1 - xi) ** 2,
                     3 * xi**2 - 2 * xi**3, le * xi**2 * (xi - 1)])


def test_charge_equals_gauss_quadrature_of_the_layer_strain(off_grid):
    """Q_p = int_patch b_p E_p d31 du_p/dx dx (3-point Gauss per element, linear u_p),
    from random nodal DOFs; the assembled row and the full model's C row both match."""
    mesh = off_grid.structure.mesh
    q = np.random.default_rng(3).standard_normal(off_grid.n_physical)
    gauss = (np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)]), np.array([5, 8, 5]) / 9)
    c = full_state_space(off_grid, outputs="charge").c
    for p, patch in enumerate(mesh.config.patches):
        total = 0.0
        for e in np.flatnonzero(mesh.element_patch == p):
            x0, x1 = mesh.node_x[e], mesh.node_x[e + 1]
            u = [q[mesh.node_dofs[e, 3]], q[mesh.node_dofs[e + 1, 3]]]
            for xi, w in zip(*gauss):
                s = 0.5 * (1 + xi)  # local coordinate in [0, 1]; dN/dx of 1-s, s
                strain = (u[1] - u[0]) / (x1 - x0) + 0 * s
                total += w * 0.5 * (x1 - x0) * (patch.piezo.youngs_modulus * patch.piezo.d31
                                                 * patch.piezo.width * strain)
        assert off_grid.structure.piezo_charge[p] @ q == pytest.approx(total, rel=1e-12)
        # Y = [X'; X]: the charge reads the displacement half.
        assert c[p, off_grid.n_total:off_grid.n_total + off_grid.n_physical] @ q \
            == pytest.approx(total, rel=1e-12)
        assert not np.any(c[p, :off_grid.n_total])


@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_charge_row_is_the_force_column_transposed(backend):
    """Reciprocity, numerically: the separately generated charge kernel, assembled, equals
    F_c^T to rounding (1e-15 relative: the same products in another order)."""
    if backend == "c" and not c_available():
        pytest.skip("C kernels not built")
    s = assemble(build_mesh(acld.loads_config(OFF_GRID)), backend=backend)
    scale = np.abs(s.piezo_force).max()
    assert np.abs(s.piezo_charge - s.piezo_force.T).max() <= 1e-15 * scale
    assert np.count_nonzero(s.piezo_charge) == np.count_nonzero(s.piezo_force)


def test_charge_k_and_voltage_patch_k_name_the_same_patch(off_grid):
    """One patch numbering (README: from 0 everywhere a patch is named): ``charge_K`` is
    the charge of the patch whose voltage is ``voltage patch K (V)``. Reference:
    reciprocity (the charge row of a patch is its voltage's force column transposed), and
    the patches' positions in OFF_GRID (patch 0 at 0.031 m, patch 1 at 0.15 m)."""
    from acld.reduce.outputs import build_outputs

    names = acld.reduce_model(acld.loads_config(OFF_GRID), 2,
                              outputs="charge").reduced.input_names
    for k in (0, 1):
        row = build_outputs(f"charge_{k}", off_grid.structure).outputs[0]
        assert row.name == f"charge_{k} (C)"
        column = off_grid.piezo_force[:off_grid.n_physical, names.index(f"voltage patch {k} (V)")]
        assert np.abs(row.row - column).max() <= 1e-15 * np.abs(column).max()


def test_reciprocity_is_proved_symbolically():
    """codegen.verify: the charge row and the force per volt come from one enthalpy."""
    from codegen import element, verify

    check = verify.check_charge_reciprocity(element.derive_element())
    assert check.passed, check.detail


def test_displacement_and_velocity_at_x_interpolate_with_hermite_functions(off_grid):
    mesh = off_grid.structure.mesh
    q = np.random.default_rng(5).standard_normal(off_grid.n_physical)
    points = [0.0, 0.01, mesh.node_x[3], 0.5 * (mesh.node_x[4] + mesh.node_x[5]), 0.2, 0.2616]
    spec = ",".join(f"displacement@{float(x)!r},velocity@{float(x)!r}" for x in points)
    outputs = build_outputs(spec, off_grid.structure)
    for i, x in enumerate(points):
        e = min(int(np.searchsorted(mesh.node_x, x, side="right")) - 1, mesh.n_elements - 1)
        le = mesh.node_x[e + 1] - mesh.node_x[e]
        dofs = [mesh.node_dofs[e, 0], mesh.node_dofs[e, 1], mesh.node_dofs[e + 1, 0],
                mesh.node_dofs[e + 1, 1]]
        nodal = np.array([q[d] if d >= 0 else 0.0 for d in dofs])
        want = _hermite_w((x - mesh.node_x[e]) / le, le) @ nodal
        disp, vel = outputs.outputs[2 * i], outputs.outputs[2 * i + 1]
        assert disp.row @ q == pytest.approx(want, rel=1e-12, abs=1e-15)
        assert (disp.derivative, vel.derivative) == (0, 1)
        assert np.array_equal(disp.row, vel.row)
    tip = build_outputs("tip_displacement,displacement@0.2616", off_grid.structure)
    assert np.array_equal(tip.outputs[0].row, tip.outputs[1].row)


def test_strain_at_x_is_the_cantilever_surface_strain_under_a_tip_load():
    """Bare cantilever, tip force P: eps(x) = P (L - x) (t/2) / (E I) at the outer
    surface (beam theory; cubic Hermite elements are exact for a tip load)."""
    model = acld.build_model(acld.paper_config("bare"))
    beam = model.structure.mesh.config.beam
    force = 1.0
    x = np.linalg.solve(model.stiffness.toarray(), model.force_vector(model.tip_dof) * force)
    ei = beam.youngs_modulus * beam.width * beam.thickness**3 / 12
    for where in (0.0, 0.05, 0.1308, 0.2):
        row = build_outputs(f"strain@{where}", model.structure).outputs[0].row
        want = force * (beam.length - where) * beam.thickness / 2 / ei
        assert row @ x[:model.n_physical] == pytest.approx(want, rel=1e-9)


@pytest.mark.parametrize("spec, rule", [
    ("strain@0.3", "X must lie on the beam"), ("displacement@-0.01", "X must lie on the beam"),
    ("charge_2", "there is no patch 2"), ("charge_x", "integer >= 0"),
    ("charge_-1", "integer >= 0"), ("charge_\u00b2", "integer >= 0"),
    ("velocity@abc", "finite number"), ("pressure", "is not an output"),
    ("charge,,tip_velocity", "empty item"), ("tip_velocity,tip_velocity", "listed twice"),
    ("charge,charge_0", "listed twice")])
def test_bad_output_specs_are_one_line_errors(off_grid, spec, rule):
    with pytest.raises(ModelError, match=rule) as info:
        build_outputs(spec, off_grid.structure)
    assert "\n" not in str(info.value) and str(info.value).startswith("outputs: ")


def test_a_bad_spec_fails_before_any_model_is_built():
    with pytest.raises(ModelError, match="is not an output"):
        split_spec("charge,gyro")
    with pytest.raises(ModelError, match="X must lie on the beam"):
        acld.reduce_model(acld.paper_config("structure1"), outputs="strain@1")


@pytest.mark.parametrize("method", ["modal", "condensation"])
def test_reduced_model_carries_the_outputs_and_their_dc_gain(method):
    """Both routes: names, units, the tip rows unchanged, and with the static correction
    the charge and strain DC gains equal the full model's (one sparse solve, written
    here: Q K^-1 F and the strain row applied to K^-1 F)."""
    import scipy.sparse.linalg as spla

    config = acld.paper_config("structure1")
    spec = "charge,tip_velocity,strain@0.1,displacement@0.2616"
    red = acld.reduce_model(config, 4, outputs=spec, method=method, correction="static")
    plain = acld.reduce_model(config, 4, method=method, correction="static").reduced
    r = red.reduced
    assert r.output_names == ("charge_0 (C)", "tip velocity (m/s)", "strain@0.1 (m/m)",
                              "displacement@0.2616 (m)")
    assert r.output_units == ("C", "m/s", "m/m", "m")
    assert np.allclose(r.c[1], plain.c[1], rtol=1e-12, atol=0)
    assert np.allclose(r.c[3], plain.c[0], rtol=1e-12, atol=0)
    full = red.full
    x = spla.spsolve(full.stiffness.tocsc(), full.piezo_force[:, 0])[:full.n_physical]
    strain_row = build_outputs("strain@0.1", full.structure).outputs[0].row
    dc = r.d - r.c @ np.linalg.solve(r.a, r.b)
    # The condensation's own static gain is corrected to the full model's: 1e-9 relative.
    assert dc[0, 0] == pytest.approx(full.structure.piezo_charge[0] @ x, rel=1e-9)
    assert dc[2, 0] == pytest.approx(strain_row @ x, rel=1e-9)
    assert r.to_statespace(input=0, output="charge_0").C.shape == (1, r.n_states)
    assert r.to_statespace(output="strain@0.1 (m/m)").C.shape == (1, r.n_states)


def test_files_and_python_control_carry_names_and_units(tmp_path):
    from scipy.io import loadmat

    from acld.io.model import load_model, save_matlab, save_model

    r = acld.reduce_model(acld.paper_config("structure2"), 3,
                          outputs="charge,velocity@0.2").reduced
    back = load_model(save_model(r, tmp_path / "m.npz"))
    assert back.output_names == r.output_names and back.output_units == ("C", "m/s")
    assert np.array_equal(back.c, r.c)
    mat = loadmat(save_matlab(r, tmp_path / "m.mat"))
    assert [str(u[0][0]) for u in mat["output_units"]] == ["C", "m/s"]
    assert [str(u[0][0]) for u in mat["output_names"]] == list(r.output_names)
    control = pytest.importorskip("control")
    sys = r.to_control()
    assert sys.output_labels == ["charge_0 (C)", "velocity@0p2 (m/s)"]  # no "." allowed
    assert isinstance(sys, control.StateSpace)


def test_cli_reduce_outputs_text_json_and_one_line_errors(capsys, tmp_path):
    """`acld reduce --outputs`, one and two patches: the file and --json name every output
    with its unit; a bad spec is one line naming --outputs and the rule, exit 2, no file."""
    from acld.cli.main import main
    from acld.io.model import load_model

    beam = tmp_path / "two.toml"
    beam.write_text(OFF_GRID)
    out = tmp_path / "m.npz"
    assert main(["reduce", str(beam), "--outputs", "charge,tip_velocity,strain@0.1",
                 "--output", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["outputs"] == ["charge_0 (C)", "charge_1 (C)", "tip velocity (m/s)",
                                  "strain@0.1 (m/m)"]
    assert summary["output_units"] == ["C", "C", "m/s", "m/m"]
    assert load_model(out).output_names == tuple(summary["outputs"])
    assert main(["reduce", "--paper", "structure1", "--outputs", "charge"]) == 0
    assert "outputs: charge_0 (C)" in capsys.readouterr().out
    bad = tmp_path / "bad.npz"
    for spec, rule in (("charge_2", "there is no patch 2"), ("strain@1", "X must lie"),
                       ("charge,gyro", "is not an output")):
        assert main(["reduce", str(beam), "--outputs", spec, "--output", str(bad)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("acld: error: --outputs: ") and rule in err
        assert "\n" not in err and not bad.exists()


def test_code_that_reads_the_tip_rows_refuses_other_outputs():
    """A model reduced to its charge has no tip rows: simulation says so, never reads
    row 0 as the tip."""
    from acld.response.simulate import free_vibration

    red = acld.reduce_model(acld.paper_config("structure1"), 2, outputs="charge").reduced
    with pytest.raises(ModelError, match="needs the outputs tip displacement"):
        free_vibration(red, None, duration=0.01, dt=1e-4)


def test_outputs_of_a_free_free_beam_read_the_flexible_motion():
    """Free-free beam (rigid-body modes): the state space's DC gain of each output from
    the voltage equals the output row applied to the inertia-relief static response,
    solved here by the bordered system [[K, M R], [R^T M, 0]] (R from the mesh)."""
    import scipy.linalg as sla

    text = (files("acld.data") / "structure1.toml").read_text()
    model = acld.build_model(acld.loads_config(text.replace(
        "[beam]", '[beam]\nsupports = "free-free"')))
    rigid = model.rigid_vectors
    r = rigid.shape[1]
    assert r == 3  # transverse, rotation, axial
    spec = "charge,displacement@0.2,strain@0.1"
    ss = full_state_space(model, outputs=spec)
    k, m = model.stiffness.toarray(), model.mass.toarray()
    mr = m @ rigid
    bordered = np.block([[k, mr], [mr.T, np.zeros((r, r))]])
    rhs = np.concatenate([model.piezo_force[:, 0], np.zeros(r)])
    x = sla.solve(bordered, rhs)[:model.n_total]
    rows = build_outputs(spec, model.structure)
    want = [o.row @ x[:model.n_physical] for o in rows.outputs]
    assert ss.dc_gain()[:, 0] == pytest.approx(want, rel=1e-7)


def test_lqg_reads_its_sensor_by_name_in_a_model_with_more_outputs():
    """The same tip-velocity LQG from the default model and from one whose first output is
    the charge: the gains agree (the sensor is found by name, not by row)."""
    from acld.control.lqg import design_lqg

    config = acld.paper_config("structure1")
    plain = acld.reduce_model(config, 4).reduced
    more = acld.reduce_model(config, 4, outputs="charge,tip_velocity").reduced
    q = np.ones(plain.n_states)
    a = design_lqg(plain, q, 0.01, sensor="tip_velocity")
    b = design_lqg(more, q, 0.01, sensor="tip_velocity")
    assert np.allclose(a.b, b.b, rtol=1e-9, atol=0) and b.input_names == a.input_names
