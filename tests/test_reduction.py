"""Dynamic condensation and complex modal truncation against the full GHM model."""

from __future__ import annotations

import numpy as np
import pytest

import acld
from acld.condense import condense_dissipation_coordinates
from acld.controllability import check_controllability, require_controllable
from acld.models import StateSpaceModel
from acld.statespace import (condensed_state_space, frequency_response,
                             full_state_space)
from acld.truncate import REFERENCE_DISPLACEMENT_M, modal_truncation

STRUCTURES = ("structure1", "structure2", "structure3")


@pytest.fixture(scope="module")
def reductions():
    return {name: acld.reduce_model(acld.paper_config(name)) for name in STRUCTURES}


@pytest.mark.parametrize("name", STRUCTURES)
def test_condensed_modes_within_1e4_of_full_model(reductions, name):
    # Second method: eigenvalues of the full (uncondensed) GHM model.
    red = reductions[name]
    full = red.full_modes.first(4)
    cond = red.condensed.modes.first(4)
    np.testing.assert_allclose(cond.frequencies_hz, full.frequencies_hz, rtol=1e-4)
    np.testing.assert_allclose(cond.damping_ratios, full.damping_ratios, rtol=1e-4)
    assert red.condensed.iterations >= 1


@pytest.mark.parametrize("name", STRUCTURES)
def test_static_start_is_measurably_worse(reductions, name):
    c = reductions[name].condensed
    assert c.guyan.frequency_error > 1e-3  # Guyan misplaces the modes by > 0.1%
    assert c.guyan.damping_error > 1.0     # and its damping ratios are off by > 2x
    assert c.guyan.frequency_error > 100 * c.frequency_error


def test_condensation_that_does_not_converge_is_reported(paper_models):
    with pytest.raises(acld.NumericalError, match=r"not reached in 2 iterations.*static start"):
        condense_dissipation_coordinates(paper_models["structure1"], tol=1e-12,
                                         max_iterations=2)


def test_condensation_rejects_bad_tolerance(paper_models):
    with pytest.raises(acld.ModelError, match="tol: must be positive"):
        condense_dissipation_coordinates(paper_models["structure1"], tol=-1.0)


def _frf(model, f):
    return frequency_response(model.a, model.b, model.c, model.d, f)[:, 0, 0]


@pytest.mark.parametrize("name", STRUCTURES)
def test_truncated_frf_at_resonances_within_12_percent(reductions, name):
    red = reductions[name]
    full = full_state_space(red.full)
    f_res = red.full_modes.first(4).frequencies_hz
    err = np.abs(_frf(red.reduced, f_res) / _frf(full, f_res) - 1)
    assert np.all(err < 0.12), err


@pytest.mark.parametrize("name", STRUCTURES)
def test_static_correction_matches_the_full_dc_gain(name):
    red = acld.reduce_model(acld.paper_config(name), correction="static")
    full = full_state_space(red.full)
    dc_full = full.dc_gain()[0]
    dc_red = red.reduced.d[0] - red.reduced.c[0] @ np.linalg.solve(red.reduced.a,
                                                                    red.reduced.b)
    np.testing.assert_allclose(dc_red, dc_full, rtol=1e-9)


@pytest.mark.parametrize("name", STRUCTURES)
def test_creep_correction_within_1_percent_below_half_f1_and_no_worse_at_resonances(
        reductions, name):
    pure = reductions[name]
    corrected = acld.reduce_model(acld.paper_config(name), correction="creep")
    full = full_state_space(pure.full)
    f_res = pure.full_modes.first(4).frequencies_hz
    low = np.linspace(0.0, f_res[0] / 2, 40)
    err_low = np.abs(_frf(corrected.reduced, low) / _frf(full, low) - 1)
    assert err_low.max() < 0.01, err_low.max()
    err_pure = np.abs(_frf(pure.reduced, f_res) / _frf(full, f_res) - 1)
    err_corr = np.abs(_frf(corrected.reduced, f_res) / _frf(full, f_res) - 1)
    assert np.all(err_corr <= err_pure), (err_corr, err_pure)
    # Pure truncation misses the quasi-static part below the first resonance.
    assert (np.abs(_frf(pure.reduced, low) / _frf(full, low) - 1)).max() > 0.1


def test_reference_normalisation_gives_tip_displacement_and_velocity(reductions):
    model = reductions["structure1"].reduced
    d_ref = REFERENCE_DISPLACEMENT_M
    expected = np.zeros((2, 8))
    expected[0, 0::2] = d_ref
    expected[1, 1::2] = np.abs(model.eigenvalues) * d_ref
    np.testing.assert_allclose(model.c, expected, rtol=0, atol=1e-9 * expected.max())
    lam = model.eigenvalues
    for j in range(4):  # each block is [[0, |l|], [-|l|, 2 sigma]] in scaled states
        block = model.a[2 * j:2 * j + 2, 2 * j:2 * j + 2]
        np.testing.assert_allclose(block, [[0, abs(lam[j])], [-abs(lam[j]), 2 * lam[j].real]],
                                   rtol=1e-12, atol=1e-12 * abs(lam[j]))


def test_normalisation_is_independent_of_the_eigenvector_basis(reductions):
    # A similarity transform changes LAPACK's eigenvectors (scale and phase) but not the
    # system: the documented normalisation must give the same reduced model. A scaled
    # permutation keeps the badly scaled A (entries up to 1e10) exact in floating point.
    ss = reductions["structure2"].state_space
    rng = np.random.default_rng(7)
    perm = rng.permutation(ss.n_states)
    t = np.eye(ss.n_states)[:, perm] * rng.choice([-1.0, 1.0], ss.n_states) \
        * 2.0 ** rng.integers(-3, 4, ss.n_states)
    t_inv = np.linalg.inv(t)
    moved = StateSpaceModel(t_inv @ ss.a @ t, t_inv @ ss.b, ss.c @ t, ss.d, ss.input_names)
    a, b = modal_truncation(ss, 4), modal_truncation(moved, 4)
    for x, y in ((a.a, b.a), (a.b, b.b), (a.c, b.c)):
        np.testing.assert_allclose(y, x, rtol=1e-6, atol=1e-8 * np.abs(x).max())


def test_unit_normalisation_has_the_same_transfer_function(reductions):
    red = reductions["structure1"]
    ref = red.reduced
    unit = modal_truncation(red.state_space, 4, normalisation="unit")
    f = np.array([5.0, 27.0, 100.0, 444.0])
    np.testing.assert_allclose(_frf(unit, f), _frf(ref, f), rtol=1e-9)
    assert unit.voltage_scale == 1.0 and np.all(unit.state_scale == 1.0)


def test_more_modes_than_available_is_an_error(reductions):
    with pytest.raises(acld.ModelError, match="only"):
        modal_truncation(reductions["structure1"].state_space, 500)


def test_unknown_normalisation_and_correction():
    with pytest.raises(acld.ModelError, match="normalisation: unknown 'mass'"):
        modal_truncation(acld.reduce_model(acld.paper_config("structure3")).state_space, 4,
                         normalisation="mass")
    with pytest.raises(acld.ModelError, match="correction: unknown"):
        acld.reduce_model(acld.paper_config("structure3"), correction="dynamic")


def test_paper_structures_are_controllable_and_observable(reductions):
    for red in reductions.values():
        report = check_controllability(red.reduced)
        assert report.ok and np.all(report.gramian > 0)


def test_uncontrollable_mode_is_reported_by_number(reductions):
    model = reductions["structure1"].reduced
    b = model.b.copy()
    b[4:6, 0] = 0.0  # the piezo no longer reaches mode 3
    broken = type(model)(**{**model.__dict__, "b": b})
    assert check_controllability(broken).uncontrollable == (3,)
    with pytest.raises(acld.NumericalError, match=r"mode 3 \(444\.\d+ Hz\) is uncontrollable"):
        require_controllable(broken)


def test_condensed_state_space_has_the_condensed_eigenvalues(reductions):
    red = reductions["structure3"]
    lam = np.linalg.eigvals(condensed_state_space(red.condensed).a)
    osc = np.sort_complex(lam[lam.imag > 0])
    want = red.condensed.modes.eigenvalues
    got = osc[np.argsort(np.abs(osc))][:4]
    np.testing.assert_allclose(got, want[:4], rtol=1e-9)
