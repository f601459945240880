"""LQG from any sensor, one or several (issue 14, item 3): ``acld control --law lqg
--sensor displacement@X,velocity@X,strain@X,charge``.

References: the first complex mode of the full GHM model from a dense eigen-solve written
in the test (the default noises' first-mode signal-to-noise rule); the loop closed by hand
from the GHM matrices (state ``[X; X']``, ``M^-1`` explicit, not through
``acld.reduce.statespace`` or ``acld.control.closedloop``) with the controller read back
from its file; a static solve ``K x = F`` written here for the sensors' rows.
"""

from __future__ import annotations

import json
import re
from importlib import resources

import numpy as np
import pytest
import scipy.linalg as sla

import acld
from acld.cli.main import main
from acld.control.laws import load_controller
from acld.control.lqg import DEFAULT_SENSOR_NOISE
from acld.control.lqg_sensors import default_noise
from acld.reduce.outputs import build_outputs
from tests.beams import TWO_PATCH_TOML

S1_TEXT = resources.files("acld.data").joinpath("structure1.toml").read_text()


def _first_mode(full):
    """The least-|lambda| oscillatory eigenpair of the full model, from the first-order
    form ``[[0, I], [-M^-1 K, -M^-1 D]]`` (dense, eigenvectors), displacement part."""
    m, d, k = (x.toarray() for x in (full.mass, full.damping, full.stiffness))
    n = m.shape[0]
    minv = np.linalg.inv(m)
    lam, vec = sla.eig(np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ d]]))
    # The first bending mode: the least |lambda| with an oscillation and a tip motion.
    tip = np.abs(vec[full.tip_dof]) / np.abs(vec[:n]).max(axis=0)
    ok = np.flatnonzero((lam.imag > 1e-6 * np.abs(lam)) & (tip > 1e-3))
    i = ok[np.argmin(np.abs(lam[ok]))]
    return lam[i], vec[:n, i]


def test_default_noise_keeps_the_tip_sensors_first_mode_signal_to_noise_ratio():
    """noise(s) = noise(tip of its kind) |phi_1(s)| / |phi_1(tip)|: on the first mode the
    response of every output is its row times the same modal coordinate, so the rule is the
    ratio of the rows applied to the mode shape (velocity rows: times i w_1 on both)."""
    config = acld.paper_config("structure1")
    spec = "displacement@0.13,velocity@0.1,strain@0.05,tip_displacement,tip_velocity"
    red = acld.reduce_model(config, 4, outputs=spec).reduced
    full = acld.build_model(config)
    _, phi = _first_mode(full)
    outputs = {o.key: o.row for o in build_outputs(spec, full.structure).outputs}
    tip = abs(outputs["tip_displacement"] @ phi[:full.n_physical])
    for key, ref in (("displacement@0.13", "tip_displacement"),
                     ("velocity@0.1", "tip_velocity"), ("strain@0.05", "tip_displacement")):
        ratio = abs(outputs[key] @ phi[:full.n_physical]) / tip
        # The rule evaluates the first pair's response at w_1, the pole lambda_1 and its
        # conjugate; the conjugate's share (about zeta_1 = 0.25%) times the complex mode's
        # phase spread between the two outputs (non-proportional damping) is 6e-6 here.
        assert default_noise(red, key) == pytest.approx(DEFAULT_SENSOR_NOISE[ref] * ratio,
                                                        rel=1e-4)
    # A displacement sensor at the tip is the tip sensor: the same noise.
    at_tip = acld.reduce_model(config, 4, outputs="displacement@0.2616,tip_displacement")
    assert default_noise(at_tip.reduced, "displacement@0.2616") == pytest.approx(
        DEFAULT_SENSOR_NOISE["tip_displacement"], rel=1e-12)


def _loop_by_hand(full, ctrl, sensors):
    """State ``[X; X'; xc]``; each sensor's row from ``build_outputs`` reads ``X`` or
    ``X'`` (its derivative order)."""
    m, d, k = (x.toarray() for x in (full.mass, full.damping, full.stiffness))
    n = m.shape[0]
    minv = np.linalg.inv(m)
    rows = build_outputs(",".join(sensors), full.structure).outputs
    sense = np.zeros((len(rows), 2 * n))
    for i, out in enumerate(rows):
        start = n * out.derivative
        sense[i, start:start + full.n_physical] = out.row
    drive = np.vstack([np.zeros((n, full.piezo_force.shape[1])), minv @ full.piezo_force])
    plant = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ d]])
    return np.block([[plant + drive @ ctrl.d @ sense, drive @ ctrl.c],
                     [ctrl.b @ sense, ctrl.a]])


BEAMS = {"one": lambda: acld.paper_config("structure1"),
         "two": lambda: acld.loads_config(TWO_PATCH_TOML)}


@pytest.mark.parametrize("beam, sensor, units", [
    ("one", "displacement@0.2", ["m"]), ("one", "velocity@0.1", ["m/s"]),
    ("one", "strain@0.05", ["m/m"]), ("one", "displacement@0.2,velocity@0.25", ["m", "m/s"]),
    ("two", "strain@0.15", ["m/m"]), ("two", "displacement@0.2,velocity@0.25", ["m", "m/s"])])
def test_cli_lqg_from_each_sensor_kind_closes_a_stable_loop(capsys, tmp_path, beam, sensor,
                                                            units):
    """Written, read back with the sensors' names and units, and stable when closed by
    hand on the full GHM model; the JSON's largest real part is that loop's."""
    config = BEAMS[beam]()
    path = tmp_path / "beam.toml"
    path.write_text(TWO_PATCH_TOML if beam == "two" else S1_TEXT)
    out = tmp_path / "c.npz"
    assert main(["control", str(path), "--law", "lqg", "--sensor", sensor, "--output",
                 str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["sensors"] == sensor.split(",") and result["stable"]
    ctrl = load_controller(out)
    assert ctrl.law == "lqg" and ctrl.sensors == tuple(sensor.split(","))
    assert ctrl.metadata["input_units"] == units
    assert len(ctrl.metadata["details"]["sensor_noise"]) == len(units)
    full = acld.build_model(config)
    lam = np.linalg.eigvals(_loop_by_hand(full, ctrl, ctrl.sensors))
    # Undamped axial modes of bare spans sit on the axis to rounding (1e-10 |lambda|).
    assert np.max(lam.real / np.abs(lam)) < 1e-10
    worst = np.max(np.where(np.abs(lam.real) <= 1e-10 * np.abs(lam), 0.0, lam.real))
    assert worst == pytest.approx(result["full_model_max_real_part"], rel=1e-5, abs=1e-9)


def test_cli_lqg_from_charge_is_refused_with_the_loops_own_figures(capsys, tmp_path):
    """Charge senses the piezo layer's own stretch at full strength far above the band: the
    LQG loop is unstable on the full model (charge is the ppf law's sensor). Exit 2, one
    line, no file; the largest real part in the line is that of the loop closed by hand on
    the controller --allow-unstable writes."""
    refused, kept = tmp_path / "no.npz", tmp_path / "yes.npz"
    base = ["control", "--paper", "structure1", "--law", "lqg", "--sensor", "charge"]
    assert main(base + ["--output", str(refused)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "is unstable" in err
    assert not refused.exists()
    figure = float(re.search(r"largest real part ([+-][0-9.e+-]+) 1/s", err).group(1))
    assert main(base + ["--output", str(kept), "--allow-unstable"]) == 0
    capsys.readouterr()
    ctrl = load_controller(kept)
    assert ctrl.sensors == ("charge_1",)
    lam = np.linalg.eigvals(_loop_by_hand(acld.build_model(acld.paper_config("structure1")),
                                          ctrl, ctrl.sensors))
    assert lam.real.max() == pytest.approx(figure, rel=1e-3)  # 4 digits in the line


def test_cli_lqg_text_output_with_two_sensors(capsys, tmp_path):
    out = tmp_path / "c.npz"
    assert main(["control", "--paper", "structure1", "--law", "lqg", "--sensor",
                 "displacement@0.20,velocity@0.25", "--output", str(out)]) == 0
    text = capsys.readouterr().out
    assert "sensor displacement@0.2, velocity@0.25" in text  # 0.20 named as the model does
    noise = re.search(r"sensor noise ([0-9.e+-]+), ([0-9.e+-]+), process", text)
    assert noise and float(noise.group(1)) < DEFAULT_SENSOR_NOISE["tip_displacement"]
    assert float(noise.group(2)) < DEFAULT_SENSOR_NOISE["tip_velocity"]
    assert "wrote" in text and out.exists()


def test_sensor_rows_read_the_static_deflection_solved_here():
    """The rows the loop reads, against K x = F_tip solved densely here: the displacement
    row at the tip equals the tip DOF; at X it lies between the root's 0 and the tip's
    value, growing along the beam (a cantilever under a tip load bends one way); the
    velocity row reads the same shape from X'."""
    full = acld.build_model(acld.paper_config("structure1"))
    x = np.linalg.solve(full.stiffness.toarray(), full.force_vector(full.tip_dof))
    xs = np.linspace(0.0, 0.2616, 9)
    rows = build_outputs(",".join(f"displacement@{v:.6g}" for v in xs), full.structure)
    w = np.array([o.row @ x[:full.n_physical] for o in rows.outputs])
    assert w[0] == pytest.approx(0.0, abs=1e-15) and w[-1] == pytest.approx(
        x[full.tip_dof], rel=1e-12)
    assert np.all(np.diff(w) > 0)
    vel = build_outputs("velocity@0.1", full.structure).outputs[0]
    disp = build_outputs("displacement@0.1", full.structure).outputs[0]
    assert vel.derivative == 1 and disp.derivative == 0
    assert np.array_equal(vel.row, disp.row)
