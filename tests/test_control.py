"""LQR: closed forms, the backends against each other, several voltages, the failure paths
of each backend, and the CasADi blocks' derivatives against finite differences."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import scipy.linalg as sla

import acld
from acld.control.lqr import (care_function, closed_loop_modes, design_lqr, lqr,
                          lyapunov_function, min_damping_function, slycot_available)
from tests.beams import TWO_PATCH_TOML, two_patch_model

BACKENDS = ["scipy", "casadi",
            pytest.param("slycot", marks=pytest.mark.skipif(not slycot_available(),
                                                            reason="slycot not installed"))]


@pytest.fixture(scope="module")
def s1():
    return acld.reduce_model(acld.paper_config("structure1")).reduced


@pytest.mark.parametrize("method", BACKENDS)
@pytest.mark.parametrize("a", [0.0, -2.0, 3.0])
def test_scalar_closed_form(method, a):
    # Scalar CARE 2 a S - S^2 b^2 / r + q = 0: S = r (a + sqrt(a^2 + b^2 q / r)) / b^2;
    # for the integrator (a = 0) S = sqrt(q r) / b and K = sqrt(q / r).
    b, q, r = 1.5, 4.0, 0.25
    k, s, e = lqr([[a]], [[b]], [[q]], [[r]], method=method)
    s_exact = r * (a + np.sqrt(a**2 + b**2 * q / r)) / b**2
    assert s[0, 0] == pytest.approx(s_exact, rel=1e-12)
    assert k[0, 0] == pytest.approx(b * s_exact / r, rel=1e-12)
    assert e[0].real == pytest.approx(-np.sqrt(a**2 + b**2 * q / r), rel=1e-12)


@pytest.mark.parametrize("method", BACKENDS)
def test_decoupled_two_input_system_is_two_scalar_closed_forms(method):
    # Two independent channels (A, B, Q, R all diagonal): the MIMO gain is diagonal and
    # each entry is the scalar closed form above; a mixed-up column would show off-diagonal.
    a, b, q, r = np.array([1.0, -3.0]), np.array([2.0, 0.5]), np.array([3.0, 7.0]), \
        np.array([0.2, 5.0])
    k, s, e = lqr(np.diag(a), np.diag(b), np.diag(q), np.diag(r), method=method)
    s_exact = r * (a + np.sqrt(a**2 + b**2 * q / r)) / b**2
    np.testing.assert_allclose(k, np.diag(b * s_exact / r), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(np.sort(e.real), np.sort(-np.sqrt(a**2 + b**2 * q / r)),
                               rtol=1e-12)


@pytest.mark.parametrize("method", ["casadi"] + BACKENDS[2:])
def test_backends_agree_with_scipy_on_the_8_state_model(s1, method):
    # Three independent solvers: SciPy's QZ, our Schur (CasADi), SLICOT's SB02MD.
    b = s1.control_input_matrix()
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = np.diag(10 ** rng.uniform(-2, 2, 8))
        r = np.array([[10 ** rng.uniform(-2, 2)]])
        k1, _, e1 = lqr(s1.a, b, q, r, method="scipy")
        k2, _, e2 = lqr(s1.a, b, q, r, method=method)
        assert np.max(np.abs(k2 - k1)) <= 1e-9 * np.max(np.abs(k1))
        np.testing.assert_allclose(np.sort_complex(e2), np.sort_complex(e1), rtol=1e-9)


def test_two_patch_gain_equals_an_independent_care_on_the_exported_model(tmp_path, capsys):
    # `acld lqr --q 1 --r 0.01` on a two-patch beam is the CARE of the exported model with
    # B's voltage columns times V_ref = 100 V (the documented units of R), solved here by
    # SciPy on the arrays read back with numpy alone.
    from acld.cli.main import main

    config = tmp_path / "two.toml"
    config.write_text(TWO_PATCH_TOML)
    assert main(["reduce", str(config), "--output", str(tmp_path / "m.npz"), "--json"]) == 0
    assert main(["lqr", str(config), "--q", "1", "--r", "0.01", "--json",
                 "--duration", "0.05"]) == 0
    out = json.loads(capsys.readouterr().out.splitlines()[-1])
    arrays = np.load(tmp_path / "m.npz")
    names = json.loads(str(arrays["metadata"]))["input_names"]
    voltages = [i for i, name in enumerate(names) if name.startswith("voltage")]
    assert len(voltages) == 2
    bv = arrays["B"][:, voltages] * 100.0
    a = arrays["A"]
    s = sla.solve_continuous_are(a, bv, np.eye(8), 0.01 * np.eye(2))
    k_expected = 100.0 * (bv.T @ s) / 0.01
    k = np.array(out["gain_v_per_state"])
    assert k.shape == (2, 8)
    np.testing.assert_allclose(k, k_expected, rtol=1e-9, atol=1e-9 * np.abs(k_expected).max())
    assert len(out["peak_voltages_v"]) == 2 and out["voltage_ratings_v"] == [381.0, 200.0]


def test_two_patch_r_needs_one_entry_per_voltage():
    model = two_patch_model()
    k, _, _ = design_lqr(model, 1.0, [0.01, 1.0])
    assert k.shape == (2, 8)
    # The expensive second voltage is used less (same Q).
    assert np.abs(k[1]).max() < np.abs(k[0]).max()
    with pytest.raises(acld.ModelError, match="R: needs 2 diagonal entries, got 3"):
        design_lqr(model, 1.0, [0.01, 0.01, 0.01])


def test_notes_reference_damping_with_unit_weights():
    # docs/paper-notes.md (checked independently): Q = I, R = 0.01 in the reference normalisation
    # give a first-mode closed-loop damping ratio of "about 3.4%" (S1) and "1.2%" (S2).
    # The tolerance is the rounding of those figures (+-0.05%): 3.361% and 1.211% are
    # computed, 0.039% and 0.011% from the printed values.
    for name, expected in (("structure1", 0.034), ("structure2", 0.012)):
        model = acld.reduce_model(acld.paper_config(name)).reduced
        _, _, e = design_lqr(model, np.ones(8), 0.01)
        _, zeta = closed_loop_modes(e)
        assert zeta[0] == pytest.approx(expected, abs=0.0005)
        assert zeta[0] > 5 * model.damping_ratios[0]


# An unstable mode the input cannot reach: no stabilising CARE solution exists. Each
# backend must find that out on its own (no fallback from one to another).
UNREACHABLE = (np.array([[1.0, 0.0], [0.0, -1.0]]), np.array([[0.0], [1.0]]))


@pytest.mark.parametrize("method, own_words", [
    ("scipy", "SciPy: Failed to find a finite solution"),
    ("casadi", "Schur: U11 singular"),
    pytest.param("slycot", "SLICOT SB02MD: The n-th order system",
                 marks=pytest.mark.skipif(not slycot_available(), reason="no slycot")),
])
def test_no_stabilising_solution_is_reported_by_each_backend(method, own_words):
    a, b = UNREACHABLE
    with pytest.raises(acld.NumericalError,
                       match=rf"no stabilising solution \({own_words}.*uncontrollable "
                             rf"eigenvalues with Re >= 0: 1"):
        lqr(a, b, np.eye(2), [[1.0]], method=method)


def test_casadi_reports_an_imaginary_axis_hamiltonian():
    # A marginally stable mode that Q does not see: the Hamiltonian has eigenvalues on
    # the imaginary axis, so the stable subspace is short (the Schur count says so).
    a = np.array([[0.0, 1.0], [-1.0, 0.0]])
    with pytest.raises(acld.NumericalError, match=r"Schur: 2 of 2|Schur: [01] of 2"):
        lqr(a, np.zeros((2, 1)), np.zeros((2, 2)), [[1.0]], method="casadi")


def test_slycot_missing_is_a_clear_error(monkeypatch):
    from acld.control.care_solvers import _slicot

    monkeypatch.setitem(sys.modules, "slycot", None)  # import slycot now fails
    _slicot.cache_clear()  # (imported once per process: as if for the first time)
    try:
        with pytest.raises(acld.ModelError, match="needs the optional package slycot"):
            lqr(-np.eye(2), np.ones((2, 1)), np.eye(2), [[1.0]], method="slycot")
    finally:
        _slicot.cache_clear()


@pytest.mark.parametrize("q, r, match", [
    (np.array([[1.0, 2.0], [0.0, 1.0]]), [[1.0]], "Q: must be symmetric"),
    (-np.eye(2), [[1.0]], "Q: must be positive semi-definite"),
    (np.array([[1.0, 2.0], [2.0, 1.0]]), [[1.0]], "Q: must be positive semi-definite"),
    (np.eye(3), [[1.0]], r"Q: must have shape \(2, 2\)"),
    (np.eye(2), [[0.0]], "R: must be positive definite"),
    (np.eye(2), [[-1.0]], "R: must be positive definite"),
])
def test_invalid_weights(q, r, match):
    with pytest.raises(acld.ModelError, match=match):
        lqr(-np.eye(2), np.ones((2, 1)), q, r)


@pytest.mark.parametrize("name", ["A", "B", "Q", "R"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_matrix_is_named(name, bad):
    args = {"A": -np.eye(2), "B": np.ones((2, 1)), "Q": np.eye(2), "R": np.eye(1)}
    args[name] = args[name].copy()
    args[name][-1, -1] = bad
    with pytest.raises(acld.ModelError, match=f"{name}: must be finite"):
        lqr(args["A"], args["B"], args["Q"], args["R"])


@pytest.mark.parametrize("m", [np.full((3, 3), 1e200), np.zeros((0, 0)), np.eye(4)[:, ::2],
                               np.array([[1.0, np.nan]]), np.array([[-np.inf]]),
                               np.asfortranarray(np.arange(6.0).reshape(2, 3))])
def test_the_finiteness_check_agrees_with_numpys(m):
    # Reference: numpy.isfinite entry by entry (the check's shortcut, a sum of squares,
    # overflows for 1e200 and must then look at the entries).
    from acld.control.lqr import _finite

    assert _finite(m) == bool(np.isfinite(m).all())


def test_an_empty_system_is_refused_by_name():
    with pytest.raises(acld.ModelError, match=r"A: needs at least one state"):
        lqr(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 0)), [[1.0]])


def test_unknown_method():
    with pytest.raises(acld.ModelError, match="method: unknown 'newton'"):
        lqr(-np.eye(2), np.ones((2, 1)), np.eye(2), [[1.0]], method="newton")


def test_design_lqr_rejects_wrong_diagonal_length(s1):
    with pytest.raises(acld.ModelError, match="needs 8 diagonal entries"):
        design_lqr(s1, np.ones(7), 0.01)


def _modal_system(n_modes: int, n_inputs: int, seed: int = 0):
    """A lightly damped modal system (2 x 2 blocks in a modal displacement and velocity
    scaled by the frequency, as in acld.reduce.truncate), time scaled by the highest frequency."""
    rng = np.random.default_rng(seed)
    w = np.sort(rng.uniform(1.0, 30.0, n_modes))
    z = rng.uniform(0.002, 0.02, n_modes)
    a = sla.block_diag(*[wk * np.array([[0.0, 1.0], [-1.0, -2 * zk]]) for wk, zk in zip(w, z)])
    a /= w.max()
    return a, rng.normal(size=(2 * n_modes, n_inputs))


def test_casadi_care_gradient_matches_finite_differences_at_42_states():
    # The reverse-mode derivative (one Lyapunov solve) of x0^T S x0 in the log weights,
    # against central differences of SciPy's CARE (an independent solver).
    import casadi as ca

    a, b = _modal_system(21, 2)
    n, m = b.shape
    x0 = np.random.default_rng(1).normal(size=n)
    z = ca.MX.sym("z", n + m)
    theta = 10 ** z
    s = care_function(n, m)(a, b, ca.diag(theta[:n]), ca.diag(theta[n:]))
    j = ca.bilin(s, x0, x0)
    f = ca.Function("f", [z], [j, ca.gradient(j, z)])
    z0 = np.random.default_rng(2).uniform(-1, 1, n + m)

    def care_cost(zz):
        th = 10 ** zz
        return x0 @ sla.solve_continuous_are(a, b, np.diag(th[:n]), np.diag(th[n:])) @ x0

    value, grad = f(z0)
    # Measured: 5e-14 (value); along random directions the derivative agrees to 4e-8
    # (the differences' own error).
    assert float(value) == pytest.approx(care_cost(z0), rel=1e-12)
    h = 1e-5
    for direction in np.random.default_rng(3).normal(size=(2, n + m)):
        fd = (care_cost(z0 + h * direction) - care_cost(z0 - h * direction)) / (2 * h)
        assert np.asarray(grad).ravel() @ direction == pytest.approx(fd, rel=2e-7)


def test_lyapunov_and_min_damping_gradients_match_finite_differences():
    # d/dA of x0^T P(A, W) x0 + min zeta(A) along a random direction, against central
    # differences of SciPy's Lyapunov solver and NumPy's eigenvalues.
    import casadi as ca

    a, _ = _modal_system(5, 1, seed=4)
    n = a.shape[0]
    rng = np.random.default_rng(5)
    w = rng.normal(size=(n, n))
    w = w @ w.T
    # A small direction: the lightly damped P varies fast, and central differences need
    # a step well inside that scale.
    x0, direction = rng.normal(size=n), 1e-2 * rng.normal(size=(n, n))
    t = ca.MX.sym("t")
    a_t = a + t * direction
    j = ca.bilin(lyapunov_function(n)(a_t, w), x0, x0) + min_damping_function(n)(a_t)
    f = ca.Function("f", [t], [j, ca.gradient(j, t)])

    def reference(tt):
        at = a + tt * direction
        p = sla.solve_continuous_lyapunov(at.T, -w)
        lam = np.linalg.eigvals(at)
        lam = lam[lam.imag > 0]
        return x0 @ p @ x0 + (-lam.real / np.abs(lam)).min()

    value, grad = f(0.0)
    # Measured: 7e-16 (value) and 3e-9 (derivative).
    assert float(value) == pytest.approx(reference(0.0), rel=1e-13)
    h = 1e-6
    fd = (reference(h) - reference(-h)) / (2 * h)
    assert float(grad) == pytest.approx(fd, rel=2e-8)


def test_cli_lqr_warns_above_the_rating_and_saturates_on_request(capsys):
    from acld.cli.main import main

    args = ["lqr", "--paper", "structure1", "--json", "--duration", "0.2"]
    assert main(args + ["--tip-load", "0.1"]) == 0
    captured = capsys.readouterr()
    linear = json.loads(captured.out)
    # Q = I, R = 0.01 asks well over the 381 V rating of the 0.762 mm piezo.
    assert linear["peak_voltage_v"] > 381.0
    assert "warning: patch 0 peak voltage" in captured.err
    # The loop is linear: twice the load, twice the voltage.
    assert main(args + ["--tip-load", "0.2"]) == 0
    double = json.loads(capsys.readouterr().out)
    assert double["peak_voltage_v"] == pytest.approx(2 * linear["peak_voltage_v"], rel=1e-9)
    assert main(args + ["--tip-load", "0.1", "--saturate"]) == 0
    captured = capsys.readouterr()
    clipped = json.loads(captured.out)
    assert clipped["peak_voltage_v"] <= 381.0 * (1 + 1e-12)
    assert clipped["saturation"]["saturated"] and clipped["saturation"]["first_s"][0] == 0.0
    assert "warning" not in captured.err
