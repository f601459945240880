"""Exports a MATLAB or python-control user relies on: the zero-order-hold model against
``scipy.signal.cont2discrete``, the LQG controller's ``to_control()`` closing the full
model's loop in python-control, and the SI voltage adapter against acld's own design."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import scipy.io
import scipy.signal

import acld
from acld.control.closedloop import check_output_feedback
from acld.control.lqg import design_lqg
from acld.control.lqr import design_lqr
from acld.io.model import load_model
from acld.reduce.statespace import full_state_space
from tests.beams import two_patch_model

control = pytest.importorskip("control")


@pytest.fixture(scope="module")
def reduction():
    return acld.reduce_model(acld.paper_config("structure1"))


@pytest.mark.parametrize("rate", [1000.0, 5000.0, 20000.0])
def test_zoh_model_matches_scipy_cont2discrete(reduction, rate):
    for model in (reduction.reduced, two_patch_model()):
        d = model.to_discrete(rate)
        ad, bd, cd, dd, dt = scipy.signal.cont2discrete((model.a, model.b, model.c, model.d),
                                                        1 / rate, method="zoh")
        assert d.dt == dt
        # Both exponentiate the same block matrix; they differ by rounding (|Ad| ~ 1).
        np.testing.assert_allclose(d.a, ad, rtol=0, atol=1e-12)
        np.testing.assert_allclose(d.b, bd, rtol=1e-9, atol=1e-12 * np.abs(bd).max())
        assert np.array_equal(d.c, cd) and np.array_equal(d.d, dd)


def test_reduce_sample_rate_writes_the_sampled_model(tmp_path):
    for suffix in (".npz", ".mat"):
        out = tmp_path / f"beam{suffix}"
        run = subprocess.run([sys.executable, "-m", "acld", "reduce", "--paper", "structure1",
                              "--output", str(out), "--sample-rate", "4000"],
                             capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        assert "zero-order hold at 4000 Hz" in run.stdout
        data = (dict(np.load(out)) if suffix == ".npz" else scipy.io.loadmat(out))
        a, b = data["A"], data["B"]
        ad, bd, *_ = scipy.signal.cont2discrete((a, b, data["C"], data["D"]), 1 / 4000,
                                                method="zoh")
        np.testing.assert_allclose(data["Ad"], ad, rtol=0, atol=1e-12)
        np.testing.assert_allclose(data["Bd"], bd, rtol=1e-9, atol=1e-12 * np.abs(bd).max())
        assert float(np.squeeze(data["dt"])) == 1 / 4000
        assert "zero-order hold" in str(np.squeeze(data["discretisation"]))
    load_model(tmp_path / "beam.npz")  # the continuous model still loads


def test_reduce_sample_rate_needs_an_output():
    run = subprocess.run([sys.executable, "-m", "acld", "reduce", "--paper", "structure1",
                          "--sample-rate", "4000"], capture_output=True, text=True)
    assert run.returncode == 2
    assert run.stderr.startswith("acld: error: --sample-rate: give --output")


def test_lqg_to_control_reproduces_the_full_model_loop(reduction):
    ctrl = design_lqg(reduction.reduced, np.ones(8), 0.01, sensor="tip_displacement")
    check = check_output_feedback(reduction, ctrl)
    plant = full_state_space(reduction.full)
    row = ctrl.sensor_row
    g = control.ss(plant.a, plant.b[:, plant.voltage_columns], plant.c[row:row + 1],
                   plant.d[row:row + 1, plant.voltage_columns])
    k = ctrl.to_control()
    assert k.input_labels == ["tip displacement (m)"]
    assert k.output_labels == ["voltage patch 0 (V)"]
    loop = control.feedback(g, k, sign=1)  # the controller holds the minus sign
    poles = control.poles(loop)
    assert poles.size == check.n_states
    # Every pole acld reports is a pole of python-control's interconnection.
    for re, im in check.poles:
        z = re + 1j * im
        assert np.min(np.abs(poles - z)) <= 1e-7 * max(abs(z), 1.0)
    assert (np.max(poles.real) <= 0) == check.stable


def test_si_adapter_gives_acld_gain_in_volts(reduction):
    model = reduction.reduced
    k_ref, _, _ = design_lqr(model, np.ones(8), 0.01)
    k_si, _, _ = control.lqr(model.a, model.voltage_input_matrix(), np.eye(8),
                             model.si_voltage_weight(0.01))
    np.testing.assert_allclose(k_si, k_ref, rtol=1e-7)
    # The scaled B and R of the project's convention give the gain in units of V_ref.
    k_scaled, _, _ = control.lqr(model.a, model.control_input_matrix(), np.eye(8), 0.01)
    np.testing.assert_allclose(k_scaled * model.voltage_scale, k_ref, rtol=1e-7)
    two = two_patch_model()
    r = two.si_voltage_weight([0.01, 0.02])
    np.testing.assert_allclose(np.diag(r), np.array([0.01, 0.02]) / two.voltage_scale ** 2)


@pytest.mark.parametrize("rate, rule", [("1e-300", ">= 0.001"), ("1e300", "<= 1e+09"),
                                        ("0", ">= 0.001"), ("inf", "finite")])
def test_reduce_sample_rate_out_of_range_refused_before_any_work(tmp_path, rate, rule):
    # 1e-300 Hz made expm overflow (a traceback, exit 1); 1e300 Hz wrote Ad == I exactly
    # (the float64 rounding of expm(A dt) at dt = 1e-300 s) with exit 0.
    out = tmp_path / "beam.npz"
    run = subprocess.run([sys.executable, "-m", "acld", "reduce", "--paper", "structure1",
                          "--output", str(out), f"--sample-rate={rate}"],
                         capture_output=True, text=True)
    assert run.returncode == 2, run.stderr
    assert run.stderr.strip().splitlines() == [run.stderr.strip()]
    assert run.stderr.startswith("acld: error: --sample-rate: must be ") and rule in run.stderr
    assert not out.exists()
