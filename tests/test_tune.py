"""Weight tuning: objectives against independent computations, PSO, CasADi gradients."""

from __future__ import annotations

import numpy as np
import pytest

import acld
from acld.objectives import OBJECTIVES, evaluate, make_problem
from acld.simulate import free_vibration
from acld.tune import CasadiObjective, PSOSettings, pso, tune_casadi
from acld.truncate import REFERENCE_DISPLACEMENT_M, REFERENCE_VOLTAGE_V


@pytest.fixture(scope="module")
def s1():
    return acld.reduce_model(acld.paper_config("structure1")).reduced


@pytest.fixture(scope="module")
def pso_s1(s1):
    return pso(make_problem(s1), seed=3)


def test_closed_loop_objective_equals_the_time_integral(s1):
    # Second method: simulate the release from x0 and integrate the cost numerically.
    problem = make_problem(s1, voltage_limit=1e9)  # no penalty
    theta = np.r_[np.full(8, 2.0), 0.05]
    ev = evaluate(problem, theta)
    tip_load = REFERENCE_DISPLACEMENT_M / (s1.c[0] @ -np.linalg.solve(s1.a, s1.b[:, 1]))
    resp = free_vibration(s1, ev.gain_v[None, :], tip_load, duration=8.0, dt=2e-5)
    integrand = ((resp.tip_displacement_m / REFERENCE_DISPLACEMENT_M) ** 2
                 + problem.voltage_weight * (resp.voltage_v / REFERENCE_VOLTAGE_V) ** 2)
    assert resp.tip_displacement_m[0] == pytest.approx(REFERENCE_DISPLACEMENT_M, rel=1e-12)
    assert np.trapezoid(integrand, resp.time_s) == pytest.approx(ev.value, rel=2e-3)


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_casadi_value_and_gradient_match_scipy_finite_differences(s1, objective):
    problem = make_problem(s1, objective)
    z = np.log10(np.r_[np.linspace(0.5, 20.0, 8), 0.07])
    f, g = CasadiObjective(problem)(z)
    assert f == pytest.approx(evaluate(problem, 10 ** z).value, rel=1e-9)
    h = 1e-6
    fd = np.array([(evaluate(problem, 10 ** (z + h * e)).value
                    - evaluate(problem, 10 ** (z - h * e)).value) / (2 * h) for e in np.eye(9)])
    assert np.max(np.abs(g - fd)) <= 1e-5 * np.max(np.abs(fd))


def test_paper_objective_drives_the_weights_to_the_lower_bound(s1):
    # NOTES.md: the optimal LQR cost falls as the weights fall.
    problem = make_problem(s1, "paper")
    result = tune_casadi(problem, max_evaluations=60)
    np.testing.assert_allclose(result.theta, 0.01, rtol=1e-6)
    assert result.value == pytest.approx(evaluate(problem, np.full(9, 0.01)).value, rel=1e-9)


def test_pso_is_reproducible_and_monotone(s1, pso_s1):
    again = pso(make_problem(s1), seed=3)
    np.testing.assert_array_equal(again.theta, pso_s1.theta)
    assert pso_s1.evaluations == 900
    assert np.all(np.diff(pso_s1.history) <= 0)
    other = pso(make_problem(s1), PSOSettings(iterations=5), seed=4)
    assert not np.array_equal(other.theta, pso_s1.theta)


def test_pso_in_a_process_pool_gives_the_same_run(s1):
    settings = PSOSettings(particles=8, iterations=4)
    a = pso(make_problem(s1), settings, seed=5, workers=1)
    b = pso(make_problem(s1), settings, seed=5, workers=2)
    np.testing.assert_array_equal(a.theta, b.theta)


def test_casadi_reaches_the_pso_optimum_with_a_tenth_of_the_evaluations(s1, pso_s1):
    result = tune_casadi(make_problem(s1), max_evaluations=pso_s1.evaluations // 10)
    assert result.evaluations <= 90
    assert result.value <= pso_s1.value * 1.001


def test_tuned_design_respects_the_voltage_limit(s1, pso_s1):
    problem = make_problem(s1)
    assert abs(pso_s1.evaluation.release_voltage_v) <= problem.voltage_limit * 1.01
    assert np.all(np.asarray(pso_s1.q) >= 0.01) and np.all(np.asarray(pso_s1.q) <= 100)


def test_damping_objective_is_minus_the_lowest_damping(s1):
    problem = make_problem(s1, "damping", voltage_limit=1e9)
    ev = evaluate(problem, np.r_[np.ones(8), 0.01])
    assert ev.value == pytest.approx(-ev.damping_ratios.min())


@pytest.mark.parametrize("kwargs, match", [
    ({"objective": "fastest"}, "objective: unknown 'fastest'"),
    ({"bounds": (1.0, 0.5)}, "bounds: empty range"),
    ({"bounds": (0.0, 10.0)}, "bounds: must be positive"),
    ({"bounds": (-1.0, 10.0)}, "bounds: must be positive"),
    ({"initial": "step"}, "initial: unknown 'step'"),
])
def test_bad_problem_arguments(s1, kwargs, match):
    with pytest.raises(acld.ModelError, match=match):
        make_problem(s1, **kwargs)


def test_seed_must_be_an_integer(s1):
    with pytest.raises(acld.ModelError, match="seed: must be an integer"):
        pso(make_problem(s1), PSOSettings(particles=2, iterations=1), seed=1.5)
    with pytest.raises(acld.ModelError, match="seed: must be an integer"):
        tune_casadi(make_problem(s1), seed="x")


def test_cli_tune_json(capsys):
    from acld.cli import main
    import json

    assert main(["tune", "--paper", "structure1", "--method", "casadi", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"method", "objective", "evaluations", "seconds", "q", "r"} <= set(out)
    assert out["method"] == "casadi" and len(out["q"]) == 8 and out["evaluations"] <= 90
    assert main(["tune", "--paper", "structure1", "--objective", "nope"]) == 2
    assert main(["tune", "--paper", "structure1", "--bounds", "5", "1"]) == 2
    assert "bounds: empty range" in capsys.readouterr().err
