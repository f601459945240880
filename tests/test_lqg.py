"""LQG: the Kalman filter's closed form, separation, margins, the controller file, the CLI."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig

import acld
from acld.cli.main import main
from acld.control.lqr import design_lqr, lqr
from acld.io.model import save_model
from acld.control.lqg import (design_lqg, kalman_gain, lqg_margins, stability_margins,
                              state_feedback_margins)
from acld.io.controller import load_controller, save_controller


@pytest.fixture(scope="module")
def s1():
    return acld.reduce_model(acld.paper_config("structure1")).reduced


def two_patch_config():
    """Structure 1's materials with a second patch on elements 7-8 (not in the paper)."""
    s1 = acld.paper_config("structure1")
    second = dataclasses.replace(s1.patches[0], start=0.1962)
    return dataclasses.replace(s1, patches=(s1.patches[0], second))


@pytest.mark.parametrize("method", ["scipy", "casadi"])
@pytest.mark.parametrize("a", [-2.0, 0.0, 0.5])
def test_scalar_kalman_filter_closed_form(method, a):
    # x' = a x + g w, y = c x + n, E[w w] = W delta, E[n n] = V delta. The scalar filter
    # Riccati equation 2 a P - P^2 c^2 / V + g^2 W = 0 has the stabilising root
    # P = V (a + sqrt(a^2 + c^2 g^2 W / V)) / c^2, L = P c / V, a - L c = -sqrt(...).
    c, g, w_sqrt, v_sqrt = 2.0, 1.5, 0.3, 0.05
    w, v = w_sqrt**2, v_sqrt**2
    gain, p, e = kalman_gain([[a]], [[c]], [g], w_sqrt, v_sqrt, method=method)
    root = np.sqrt(a**2 + c**2 * g**2 * w / v)
    p_exact = v * (a + root) / c**2
    # measured: 2e-16 (SciPy), 1e-12 (CasADi Newton)
    assert p[0, 0] == pytest.approx(p_exact, rel=1e-11)
    assert gain[0, 0] == pytest.approx(p_exact * c / v, rel=1e-11)
    assert e[0].real == pytest.approx(-root, rel=1e-11)


def test_kalman_filter_rejects_bad_noise():
    with pytest.raises(acld.ModelError, match="sensor_noise: must be positive"):
        kalman_gain([[-1.0]], [[1.0]], [1.0], 1.0, 0.0)
    with pytest.raises(acld.ModelError, match="process_noise: must be a number"):
        kalman_gain([[-1.0]], [[1.0]], [1.0], "big", 1.0)


def test_two_patch_lqg_gains_and_separation():
    # Independent references: SciPy's CARE on the dual problem written out here, the LQR
    # on B's voltage columns times V_ref, and the separation principle (the closed loop's
    # poles are the regulator's and the estimator's).
    model = acld.reduce_model(two_patch_config()).reduced
    assert model.n_voltages == 2
    n = model.n_states
    noise, force = 1e-5, 1e-2
    ctrl = design_lqg(model, np.ones(n), 0.01, sensor="tip_displacement",
                      sensor_noise=noise, process_noise=force, rolloff=None)
    c = model.c[:1]
    g = model.disturbance_input()[:, None]
    p = sla.solve_continuous_are(model.a.T, c.T, g @ g.T * force**2, np.array([[noise**2]]))
    l_ref = p @ c.T / noise**2
    assert np.max(np.abs(ctrl.kalman_gain - l_ref)) <= 1e-9 * np.max(np.abs(l_ref))  # 1.4e-10
    s = sla.solve_continuous_are(model.a, model.b[:, :2] * 100.0, np.eye(n), 0.01 * np.eye(2))
    k_ref = (model.b[:, :2] * 100.0).T @ s / 0.01 * 100.0  # V per state unit
    assert ctrl.c.shape == (2, n)
    assert np.max(np.abs(-ctrl.c - k_ref)) <= 1e-12 * np.max(np.abs(k_ref))
    expected = np.concatenate([np.linalg.eigvals(model.a - model.b[:, :2] @ k_ref),
                               np.linalg.eigvals(model.a - l_ref @ c)])
    got = ctrl.closed_loop_eigenvalues
    for z in expected:
        assert np.min(np.abs(got - z)) <= 1e-10 * abs(z)  # measured 1.3e-11
    with pytest.raises(acld.ModelError, match="margins at the plant input need one voltage"):
        lqg_margins(model, ctrl)


def test_separation_with_feedthrough():
    # A static correction puts the truncated modes' DC gain in D (voltage -> tip), which
    # the estimator must subtract; the closed loop's poles are still the regulator's and
    # the estimator's (separation principle), the latter from SciPy's CARE written here.
    s1 = acld.paper_config("structure1")
    cfg = dataclasses.replace(s1, elements=16,
                              patches=(dataclasses.replace(s1.patches[0], start=0.0),))
    model = acld.reduce_model(cfg, n_modes=3, correction="static", tol=1e-3).reduced
    assert model.d[0, 0] != 0
    ctrl = design_lqg(model, np.ones(6), 0.1, sensor_noise=1e-5, process_noise=1e-2, rolloff=None)
    _, _, e_reg = design_lqr(model, np.ones(6), 0.1)
    c, g = model.c[:1], model.disturbance_input()[:, None]
    p = sla.solve_continuous_are(model.a.T, c.T, g @ g.T * 1e-4, np.array([[1e-10]]))
    expected = np.concatenate([e_reg, np.linalg.eigvals(model.a - p @ c.T @ c / 1e-10)])
    # Measured 1.7e-10: mode 3 is barely moved by either gain, so a regulator and an
    # estimator pole nearly coincide and are sensitive to rounding.
    for z in expected:
        assert np.min(np.abs(ctrl.closed_loop_eigenvalues - z)) <= 2e-9 * abs(z)


def test_hand_built_loop_margins():
    # L(s) = 2 / (s + 1)^3: phase -180 deg at w = sqrt(3) where |L| = 2/8, so the gain
    # margin is 4; |L| = 1 at w_c = sqrt(2^(2/3) - 1), phase margin 180 - 3 atan(w_c) deg.
    num, den = [2.0], np.polymul(np.polymul([1, 1], [1, 1]), [1, 1])
    a, b, c, d = sig.tf2ss(num, den)
    m = stability_margins(a, b, c, d)
    w_c = np.sqrt(2 ** (2 / 3) - 1)
    assert m.gain_margin_up == pytest.approx(4.0, rel=1e-12)
    assert m.gain_margin_down == 0.0
    assert m.phase_crossover_rad_s == pytest.approx((np.sqrt(3),), rel=1e-12)
    assert m.gain_crossover_rad_s == pytest.approx((w_c,), rel=1e-12)
    assert m.phase_margin_deg == pytest.approx(180 - 3 * np.degrees(np.arctan(w_c)), rel=1e-12)


def test_lqr_loop_margins_kalman_inequality_and_the_stability_boundary():
    # Kalman's inequality |1 + L(iw)| >= 1 for LQR (scalar R): phase margin >= 60 deg,
    # infinite upward gain margin, and any downward gain margin <= 1/2. The unstable
    # open loop (poles +-2) makes the downward margin finite; the gain factor at which
    # A - k B K loses stability, found from its eigenvalues, is the reference.
    a = np.array([[0.0, 1.0], [4.0, 0.0]])
    b = np.array([[0.0], [1.0]])
    k, _, _ = lqr(a, b, np.eye(2), [[1.0]])
    m = stability_margins(a, b, k, [[0.0]])
    assert m.phase_margin_deg >= 60.0
    assert m.gain_margin_up == np.inf
    assert 0 < m.gain_margin_down <= 0.5
    def max_re(factor):
        return np.linalg.eigvals(a - factor * b @ k).real.max()
    assert max_re(m.gain_margin_down * (1 + 1e-6)) < 0 < max_re(m.gain_margin_down * (1 - 1e-6))


def test_state_feedback_margins_on_a_root_patch_beam():
    # Same inequality on a 4-mode model of a beam treated at the root (not in the paper).
    s1 = acld.paper_config("structure1")
    cfg = dataclasses.replace(s1, patches=(dataclasses.replace(s1.patches[0], start=0.0),))
    model = acld.reduce_model(cfg, tol=1e-3).reduced  # root patch: condenses slowly
    k, _, _ = design_lqr(model, np.ones(8), 0.01)
    m = state_feedback_margins(model, k)
    assert m.phase_margin_deg >= 60.0 and m.gain_margin_up == np.inf
    b = model.b[:, :1]
    for factor in (1.0, 10.0, 1e3):  # the upward margin really is unbounded
        assert np.linalg.eigvals(model.a - factor * b @ k).real.max() < 0


def test_lqg_gain_margin_is_where_the_loop_loses_stability(s1):
    # Reference: eigenvalues of the reduced loop with the controller's output scaled by
    # the factor, assembled here from the plant and controller matrices.
    ctrl = design_lqg(s1, np.ones(8), 0.01, sensor="tip_displacement", rolloff=None)
    m = lqg_margins(s1, ctrl)
    assert np.isfinite(m.gain_margin_up) and m.gain_margin_up > 1

    def max_re(factor):
        top = np.hstack([s1.a, factor * s1.b[:, :1] @ ctrl.c])
        bottom = np.hstack([ctrl.b @ s1.c[:1], ctrl.a])
        return np.linalg.eigvals(np.vstack([top, bottom])).real.max()

    assert max_re(1.0) < 0
    assert max_re(m.gain_margin_up * (1 - 1e-6)) < 0 < max_re(m.gain_margin_up * (1 + 1e-6))


def test_controller_file_round_trip_and_validation(s1, tmp_path):
    ctrl = design_lqg(s1, np.ones(8), 0.01, sensor="tip_velocity", sensor_noise=1e-2, rolloff=None)
    path = save_controller(ctrl, tmp_path / "ctrl.npz")
    back = load_controller(path)
    for name in ("a", "b", "c", "d", "regulator_gain", "kalman_gain", "q", "r",
                 "closed_loop_eigenvalues"):
        assert np.array_equal(getattr(back, name), getattr(ctrl, name)), name
    assert (back.sensor, back.sensor_noise, back.process_noise) == \
        ("tip_velocity", 1e-2, ctrl.process_noise)
    assert back.input_names == ("tip velocity (m/s)",)
    assert back.output_names == ("voltage patch 0 (V)",)

    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    bad = dict(arrays, B=arrays["B"][:-1])
    np.savez(tmp_path / "shape.npz", **bad)
    with pytest.raises(acld.ModelError, match=r"B must have shape \(8, 1\)"):
        load_controller(tmp_path / "shape.npz")
    a = arrays["A"].copy()
    a[0, 0] = np.nan
    np.savez(tmp_path / "nan.npz", **dict(arrays, A=a))
    with pytest.raises(acld.ModelError, match="A has non-finite entries"):
        load_controller(tmp_path / "nan.npz")
    model_file = save_model(s1, tmp_path / "model.npz")
    with pytest.raises(acld.ModelError, match="not an acld LQG controller"):
        load_controller(model_file)
    with pytest.raises(acld.AcldError, match="file not found"):
        load_controller(tmp_path / "missing.npz")
    with pytest.raises(acld.OutputError, match="must end in .npz"):
        save_controller(ctrl, tmp_path / "ctrl.txt")
    assert sorted(p.name for p in tmp_path.iterdir()) == \
        ["ctrl.npz", "model.npz", "nan.npz", "shape.npz"]  # nothing half-written


def test_both_riccati_solutions_report_their_figures(s1, tmp_path, capsys):
    # The regulator's and the estimator's Riccati solutions, each with its solver and
    # verification figures. Reference: SciPy's CARE solved here for the regulator (the
    # controller's gain in volts per state unit; 1e-6 covers SciPy's own unverified
    # answer on this 8-state model, the reported bound is far inside).
    ctrl = design_lqg(s1, np.ones(8), 0.01, sensor="tip_displacement", sensor_noise=1e-3,
                      rolloff=None)
    assert set(ctrl.riccati) == {"regulator", "estimator"}
    for figures in ctrl.riccati.values():
        assert figures["solver"] in ("slycot", "scipy")
        assert 0 <= figures["forward_error"] <= 1e-8 and figures["condition"] >= 1
    b = s1.control_input_matrix()
    x = sla.solve_continuous_are(s1.a, b, np.eye(8), 0.01 * np.eye(1))
    k = np.linalg.solve(0.01 * np.eye(1), b.T @ x) * s1.voltage_scale
    assert np.linalg.norm(ctrl.regulator_gain - k) <= 1e-6 * np.linalg.norm(k)
    # Saved and read back: the gains are kept, not how they were solved.
    assert load_controller(save_controller(ctrl, tmp_path / "c.npz")).riccati == {}
    command = ["control", "--paper", "structure1", "--law", "lqg", "--sensor",
               "displacement@0.2", "--out", str(tmp_path / "l.npz")]
    assert main(command) == 0
    text = capsys.readouterr().out
    assert "Riccati solutions verified: regulator " in text and "; estimator " in text
    assert main(command + ["--json"]) == 0
    solved = json.loads(capsys.readouterr().out)["riccati"]
    assert set(solved) == {"regulator", "estimator"}
    assert all(f["forward_error"] <= 1e-8 for f in solved.values())


def test_design_lqg_rejects_bad_arguments(s1):
    with pytest.raises(acld.ModelError, match="sensor: 'strain' is not an output"):
        design_lqg(s1, np.ones(8), 0.01, sensor="strain", rolloff=None)
    with pytest.raises(acld.ModelError, match="process_noise: must be positive"):
        design_lqg(s1, np.ones(8), 0.01, process_noise=0.0, rolloff=None)
    with pytest.raises(acld.ModelError, match="Q: needs 8 diagonal entries"):
        design_lqg(s1, np.ones(6), 0.01, rolloff=None)


def test_cli_lqg_json_and_file(capsys, tmp_path):
    out = tmp_path / "ctrl.npz"
    assert main(["lqg", "--paper", "structure1", "--sensor", "tip_displacement",
                 "--output", str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    poles = np.array(result["full_model_closed_loop_poles"])
    assert poles.shape[1] == 2 and np.all(poles[:, 1] >= 0)
    # Covers every pole below twice the highest retained mode (874 Hz).
    assert result["full_model_pole_cutoff_rad_s"] >= 2 * 2 * np.pi * 874.0
    assert result["stable"] is True and result["full_model_stable"] is True
    assert result["margins"]["phase_margin_deg"] > 0
    assert result["margins"]["gain_margin_down_db"] is None  # -inf dB: open loop is stable
    # NOTES.md: about 3.4% first-mode damping for Q = I, R = 0.01 (the roll-off and the
    # residual modes leave the first mode alone).
    assert result["closed_loop_damping_ratios"][0] == pytest.approx(0.034, abs=0.001)
    ctrl = load_controller(out)
    # 4 regulated + 4 residual modes and the 2-state roll-off filter, in front and estimated.
    assert ctrl.sensor == "tip_displacement" and ctrl.n_states == 16 + 2 * 2
    assert ctrl.filter_states == 2 and ctrl.regulated_modes == 4


def test_cli_lqg_refuses_spillover_and_warns_when_allowed(capsys, tmp_path):
    # Measured: the old design (no roll-off, no residual modes) with a velocity sensor of
    # the default grade destabilises structure 1's truncated mode near 1.5 kHz while the
    # 4-mode loop is stable.
    out = tmp_path / "c.npz"
    argv = ["lqg", "--paper", "structure1", "--sensor", "tip_velocity", "--rolloff", "none",
            "--residual-modes", "0", "--vem-scale", "none", "--output", str(out), "--json"]
    assert main(argv) == 2 and not out.exists()
    assert "is unstable: largest real part" in capsys.readouterr().err
    assert main(argv + ["--allow-unstable"]) == 0 and out.exists()
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert result["spillover_unstable"] is True and result["stable"] is False
    assert "acld: warning:" in captured.err and "written anyway" in captured.err


@pytest.mark.parametrize("argv, message", [
    (["--sensor-noise", "-1"], "--sensor-noise: must be positive"),
    (["--process-noise", "0"], "--process-noise: must be positive"),
    (["--r", "0"], "--r: must be positive"),
    (["--q", "1,2"], "--q: needs 1 or 8 values"),
    (["--modes", "0"], "--modes: must be >= 1"),
])
def test_cli_lqg_bad_arguments(capsys, tmp_path, argv, message):
    out = tmp_path / "c.npz"
    code = main(["lqg", "--paper", "structure1", "--sensor", "tip_displacement",
                 "--output", str(out)] + argv)
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_cli_lqg_checks_the_output_path_first(capsys, tmp_path):
    code = main(["lqg", "--paper", "structure1", "--sensor", "tip_displacement",
                 "--output", str(tmp_path / "missing" / "c.npz"), "--sensor-noise", "-1"])
    err = capsys.readouterr().err
    assert code == 2 and "--output: folder" in err and "does not exist" in err


def test_cli_lqr_json_has_the_full_model_poles(capsys):
    assert main(["lqr", "--paper", "structure1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    poles = np.array(result["full_model_closed_loop_poles"])
    assert poles.shape[1] == 2 and np.all(poles[:, 1] >= 0)
    assert result["full_model_stable"] is True
    # The reduced loop's first mode (closed_loop_frequencies_hz) is among the full poles.
    f1 = result["closed_loop_frequencies_hz"][0]
    assert np.min(np.abs(np.hypot(poles[:, 0], poles[:, 1]) / (2 * np.pi) - f1)) <= 1e-6 * f1


def test_cli_lqg_two_patches_has_no_margins_but_checks_the_loop(capsys, tmp_path):
    from importlib import resources

    text = resources.files("acld.data").joinpath("structure1.toml").read_text()
    second = text[text.index("[[patches]]"):].replace("start = 0.0654", "start = 0.1962")
    config = tmp_path / "two.toml"
    config.write_text(text + "\n" + second)
    out = tmp_path / "c.npz"
    assert main(["lqg", str(config), "--sensor", "tip_displacement", "--output", str(out),
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["margins"] is None and "one voltage" in result["margins_note"]
    assert len(result["full_model_closed_loop_poles"]) > 0
    assert load_controller(out).c.shape == (2, 20)  # two voltages out


def test_lqr_and_lqg_report_their_riccati_solver(tmp_path, capsys, monkeypatch):
    # One default for every Riccati solve, "auto": SLICOT where installed, SciPy where
    # SLICOT's answer fails (its SB02MD finds no stabilising solution of the roll-off
    # filter's Kalman equation on structure 1); each CLI says which. Without the
    # filter, SLICOT and SciPy give the same controller to solver accuracy.
    import acld.control.lqg as lqg_module
    from acld.control.lqr import default_method, slycot_available

    solutions = []
    def watched(*args, **kwargs):  # (records what the Kalman filter's lqr returned)
        result = lqr(*args, **kwargs)
        solutions.append(result.riccati)
        return result

    monkeypatch.setattr(lqg_module, "lqr", watched)

    outputs = []
    for command in (["lqr", "--duration", "0.05"],
                    ["lqg", "--sensor", "tip_displacement", "--output", tmp_path / "c.npz"]):
        assert main([str(a) for a in command] + ["--paper", "structure1", "--json"]) == 0
        outputs.append(json.loads(capsys.readouterr().out))
    assert outputs[0]["method"] == outputs[1]["method"] == default_method() == "auto"
    used = "slycot" if slycot_available() else "scipy"
    assert outputs[0]["riccati"]["solver"] == used
    if not slycot_available():
        return
    # The Kalman equation with the filter: SLICOT refused, SciPy's answer was verified.
    assert [s.solver for s in solutions] == ["scipy"]
    assert "SLICOT SB02MD" in solutions[0].fallback
    assert solutions[0].forward_error <= 1e-8
    s1 = acld.reduce_model(acld.paper_config("structure1")).reduced
    fast = design_lqg(s1, np.ones(8), 0.01, method="slycot", rolloff=None)
    scipy_ = design_lqg(s1, np.ones(8), 0.01, method="scipy", rolloff=None)
    # Two CARE solvers on an 8-state modal model agree to about 1e-9 (2e-10 measured on
    # the Kalman gain; the residual checks of acld.control.riccati accept 1e-8).
    np.testing.assert_allclose(fast.kalman_gain, scipy_.kalman_gain, rtol=1e-6)
    np.testing.assert_allclose(fast.regulator_gain, scipy_.regulator_gain, rtol=1e-6)
