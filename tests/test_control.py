"""LQR: closed forms, SciPy against CasADi, and the failure paths."""

from __future__ import annotations

import numpy as np
import pytest

import acld
from acld.control import closed_loop_modes, design_lqr, lqr


@pytest.fixture(scope="module")
def s1():
    return acld.reduce_model(acld.paper_config("structure1")).reduced


@pytest.mark.parametrize("method", ["scipy", "casadi"])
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


def test_scipy_and_casadi_agree_on_the_8_state_model(s1):
    b = s1.control_input_matrix()
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = np.diag(10 ** rng.uniform(-2, 2, 8))
        r = np.array([[10 ** rng.uniform(-2, 2)]])
        k1, s_1, e1 = lqr(s1.a, b, q, r, method="scipy")
        k2, s_2, e2 = lqr(s1.a, b, q, r, method="casadi")
        assert np.max(np.abs(k2 - k1)) <= 1e-8 * np.max(np.abs(k1))
        assert np.all(e1.real < 0) and np.all(e2.real < 0)


def test_notes_reference_damping_with_unit_weights():
    # NOTES.md (checked independently): Q = I, R = 0.01 in the reference normalisation
    # give a first-mode closed-loop damping ratio of about 3.4% (S1) and 1.2% (S2).
    for name, expected in (("structure1", 0.034), ("structure2", 0.012)):
        model = acld.reduce_model(acld.paper_config(name)).reduced
        _, _, e = design_lqr(model, np.ones(8), 0.01)
        _, zeta = closed_loop_modes(e)
        assert zeta[0] == pytest.approx(expected, abs=0.001)
        assert zeta[0] > 5 * model.damping_ratios[0]


def test_no_stabilising_solution_is_reported():
    # An unstable mode the input cannot reach: no stabilising CARE solution exists.
    a = np.array([[1.0, 0.0], [0.0, -1.0]])
    b = np.array([[0.0], [1.0]])
    for method in ("scipy", "casadi"):
        with pytest.raises(acld.NumericalError, match="no stabilising solution.*1"):
            lqr(a, b, np.eye(2), [[1.0]], method=method)


@pytest.mark.parametrize("q, r, match", [
    (np.array([[1.0, 2.0], [0.0, 1.0]]), [[1.0]], "Q: must be symmetric"),
    (-np.eye(2), [[1.0]], "Q: must be positive semi-definite"),
    (np.eye(3), [[1.0]], r"Q: must have shape \(2, 2\)"),
    (np.eye(2), [[0.0]], "R: must be positive definite"),
    (np.eye(2), [[-1.0]], "R: must be positive definite"),
])
def test_invalid_weights(q, r, match):
    with pytest.raises(acld.ModelError, match=match):
        lqr(-np.eye(2), np.ones((2, 1)), q, r)


def test_unknown_method():
    with pytest.raises(acld.ModelError, match="method: unknown 'slycot'"):
        lqr(-np.eye(2), np.ones((2, 1)), np.eye(2), [[1.0]], method="slycot")


def test_design_lqr_rejects_wrong_diagonal_length(s1):
    with pytest.raises(acld.ModelError, match="needs 8 diagonal entries"):
        design_lqr(s1, np.ones(7), 0.01)
