"""The model's adapters and figures: MATLAB files, ``to_statespace``, ``to_control``, Bode
figures (split from ``test_export.py``, which keeps the ``.npz`` format's tests)."""

from __future__ import annotations

import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

import acld
from acld.cli.main import main
from acld.errors import ModelFileError
from acld.io.model import load_model, save_matlab, save_model
from tests.test_export import TWO_PATCHES


@pytest.fixture(scope="module")
def two_patch_model():
    # As in test_export.py: the export is under test, not the condensation (tol 1e-3).
    return acld.reduce_model(acld.loads_config(TWO_PATCHES), n_modes=3, tol=1e-3).reduced


def _frf(model, omega):
    """C (j w I - A)^-1 B + D by a direct solve, (n_freq, outputs, inputs)."""
    eye = np.eye(model.n_states)
    return np.stack([model.c @ np.linalg.solve(1j * w * eye - model.a, model.b) + model.d
                     for w in omega])


def test_save_matlab_round_trip(two_patch_model, tmp_path):
    scipy_io = pytest.importorskip("scipy.io")
    model = two_patch_model
    path = save_matlab(model, tmp_path / "m.mat")
    m = scipy_io.loadmat(path)
    for key, value in (("A", model.a), ("B", model.b), ("C", model.c), ("D", model.d)):
        np.testing.assert_array_equal(m[key], value)
    names = [str(x[0]) for x in m["input_names"][:, 0]]
    assert names == list(model.input_names)
    assert [str(x[0]) for x in m["state_names"][:, 0]] == list(model.state_names)
    assert [str(x[0]) for x in m["input_units"][:, 0]] == ["V", "V", "N"]
    assert [str(x[0]) for x in m["output_units"][:, 0]] == ["m", "m/s"]
    # 1-based columns, as MATLAB indexes: the last is the tip force.
    column = int(m["disturbance_column"][0, 0])
    assert column == 3 and names[column - 1] == "tip force (N)"
    np.testing.assert_array_equal(m["B"][:, column - 1], model.disturbance_input())
    assert m["voltage_columns"].ravel().tolist() == [1.0, 2.0]
    assert float(m["voltage_scale"][0, 0]) == 100.0
    assert float(m["d_ref"][0, 0]) == model.reference_displacement
    assert str(m["normalisation"][0]) == model.normalisation
    assert "V_ref = 100 V" in str(m["units_note"][0])


def test_cli_reduce_output_format_follows_the_ending(tmp_path, capsys):
    scipy_io = pytest.importorskip("scipy.io")
    mat = tmp_path / "m.mat"
    assert main(["reduce", "--paper", "structure3", "--output", str(mat)]) == 0
    assert scipy_io.loadmat(mat)["A"].shape == (8, 8)
    capsys.readouterr()
    # Another ending is refused before any work, and nothing is written.
    good = tmp_path / "ok.npz"
    assert main(["reduce", "--paper", "structure3", "--output", str(tmp_path / "m.txt")]) == 2
    assert "--output" in capsys.readouterr().err
    assert main(["reduce", "--paper", "structure3", "--output", str(good),
                 "--bode", str(tmp_path / "b.jpg")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--bode" in err and ".png or .pdf or .svg" in err
    assert not good.exists()


def test_to_statespace_selects_one_channel_for_scipy_bode(two_patch_model):
    signal = pytest.importorskip("scipy.signal")
    model = two_patch_model
    # What the README's route ran into: bode needs one input and one output.
    with pytest.raises(ValueError), warnings.catch_warnings():
        warnings.simplefilter("ignore", signal.BadCoefficients)
        signal.bode(model.to_statespace())
    omega = 2 * np.pi * np.array([5.0, 40.0, 300.0])
    reference = _frf(model, omega)
    for inp, out in ((0, "tip displacement (m)"), ("voltage patch 1 (V)", 0),
                     ("tip force (N)", 1)):
        siso = model.to_statespace(input=inp, output=out)
        with warnings.catch_warnings():
            # scipy converts to a transfer function and warns that the numerator's
            # leading coefficients are ~0 (D = 0); the values are checked below.
            warnings.simplefilter("ignore", signal.BadCoefficients)
            _, magnitude_db, _ = signal.bode(siso, w=omega)
        i = inp if isinstance(inp, int) else model.input_names.index(inp)
        o = out if isinstance(out, int) else model.output_names.index(out)
        # scipy goes through a transfer function: measured agreement 7e-8 relative.
        np.testing.assert_allclose(10 ** (magnitude_db / 20), np.abs(reference[:, o, i]),
                                   rtol=3e-7)
    with pytest.raises(acld.ModelError, match="input: unknown 'voltage'"):
        model.to_statespace(input="voltage")
    with pytest.raises(acld.ModelError, match="output: must be <= 1"):
        model.to_statespace(output=2)


def test_to_control_names_every_signal(two_patch_model):
    pytest.importorskip("control")
    model = two_patch_model
    sys = model.to_control()
    assert list(sys.input_labels) == list(model.input_names)
    assert list(sys.output_labels) == list(model.output_names)
    assert list(sys.state_labels) == list(model.state_names)
    omega = 2 * np.pi * np.array([5.0, 40.0, 300.0])
    response = np.moveaxis(sys.frequency_response(omega).complex, -1, 0)
    # python-control evaluates the same resolvent: measured identical to the last bit.
    np.testing.assert_allclose(response, _frf(model, omega), rtol=1e-12)
    # The design plant is the voltage inputs only, in units of V_ref (what R weighs).
    voltages = sys[:, list(range(model.n_voltages))]
    np.testing.assert_allclose(voltages.B * model.voltage_scale, model.control_input_matrix())


def test_to_control_without_python_control_is_a_clear_error(two_patch_model, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_control(name, *args, **kwargs):
        if name == "control":
            raise ImportError("No module named 'control'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_control)
    with pytest.raises(acld.ModelError, match=r"python-control is not installed"):
        two_patch_model.to_control()


# ---------------------------------------------------------------------------------------
# Figures: the format follows the ending; one rule for the Bode phase.

def test_figures_follow_the_extension(tmp_path):
    figures = pytest.importorskip("acld.io.figures")
    pytest.importorskip("matplotlib")
    f = np.logspace(0, 3, 50)
    g = 1.0 / (1j * 2 * np.pi * f / 100.0 + 1.0)
    magic = {"png": b"\x89PNG", "pdf": b"%PDF", "svg": b"<?xml"}
    for suffix, head in magic.items():
        path = figures.plot_bode(f, {"g": g}, "t", tmp_path / f"b.{suffix}")
        assert path.read_bytes().startswith(head), suffix
    with pytest.raises(acld.OutputError, match=r"b\.jpg must end in \.png or \.pdf or \.svg"):
        figures.plot_bode(f, {"g": g}, "t", tmp_path / "b.jpg")
    assert not (tmp_path / "b.jpg").exists()


def test_check_figure_path_needs_no_matplotlib(tmp_path):
    script = ("import sys; from acld.io.figures import check_figure_path; "
              f"check_figure_path({str(tmp_path / 'x.svg')!r}, '--bode'); "
              "print('matplotlib' in sys.modules)")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         check=True)
    assert run.stdout.strip() == "False"


def test_bode_phase_starts_in_the_same_turn_for_every_curve():
    figures = pytest.importorskip("acld.io.figures")
    w = np.logspace(-2, 3, 400)
    s = 1j * w
    # Closed forms: 1/(s+1) has phase -atan(w); -1/(s+1) has -180 - atan(w) (np.angle
    # starts it near +180); the undamped-ish 1/(s^2 + 0.02 s + 1) falls from 0 to -180.
    lag = figures.bode_phase_deg(1 / (s + 1))
    np.testing.assert_allclose(lag, -np.degrees(np.arctan(w)), atol=1e-9)
    negative = figures.bode_phase_deg(-1 / (s + 1))
    np.testing.assert_allclose(negative, -180 - np.degrees(np.arctan(w)), atol=1e-9)
    resonant = figures.bode_phase_deg(1 / (s**2 + 0.02 * s + 1))
    expected = -np.degrees(np.arctan2(0.02 * w, 1 - w**2))
    np.testing.assert_allclose(resonant, expected, atol=1e-9)
    for phase in (lag, negative, resonant):
        assert -270 < phase[0] <= 90
    # A lead of 65 deg (a loop with velocity feedback) stays +65, not -295.
    lead = figures.bode_phase_deg(np.exp(1j * np.radians(65.0)) * (1 + 0 * w))
    np.testing.assert_allclose(lead, 65.0, atol=1e-9)


@pytest.mark.parametrize("key, value, message", [
    ("frequencies_hz", -27.0, "frequencies_hz: must be positive (got -27)"),
    ("damping_ratios", 7.0, "damping_ratios: must lie in [0, 1)"),
    ("state_scale", 0.0, "state_scale: must be positive (got 0)"),
    ("A", 1e308, "A: entries must be at most 1e+150 in magnitude")])
def test_load_model_refuses_values_no_beam_has(tmp_path, key, value, message):
    # The issue: negative frequencies, damping 7, a zero state_scale and all-1e308
    # matrices were accepted. One entry changed in a file `acld reduce` wrote.
    good = tmp_path / "m.npz"
    save_model(acld.reduce_model(acld.paper_config("structure1")).reduced, good)
    arrays = dict(np.load(good, allow_pickle=False))
    changed = arrays[key].astype(float).copy()
    changed.flat[0] = value
    if key == "A":
        changed[:] = value
    arrays[key] = changed
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    with pytest.raises(ModelFileError, match=re.escape(message)):
        load_model(bad)
