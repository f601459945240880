"""Dynamic condensation and complex modal truncation against the full GHM model."""

from __future__ import annotations

import dataclasses
import re
import time

import numpy as np
import pytest
import scipy.linalg as sla

import acld
from acld.reduce.condense import condense_dissipation_coordinates
from acld.reduce.controllability import check_controllability, require_controllable
from acld.reduce.models import StateSpaceModel
from acld.reduce.statespace import (condensed_state_space, frequency_response,
                             full_state_space)
from acld.model.config import GHMTerm
from acld.reduce.truncate import REFERENCE_DISPLACEMENT_M, modal_truncation

STRUCTURES = ("structure1", "structure2", "structure3")


def _with_patch(start=0.0654, length=0.0654, terms=None, elements=8, cfg=None):
    cfg = cfg or acld.paper_config("structure1")
    patch = cfg.patches[0]
    vem = patch.viscoelastic if terms is None else dataclasses.replace(
        patch.viscoelastic, ghm=tuple(GHMTerm(*t) for t in terms))
    return dataclasses.replace(cfg, elements=elements, patches=(
        dataclasses.replace(patch, start=start, length=length, viscoelastic=vem),))


def two_term_root_beam():
    """A beam the paper never printed: a root patch with a two-term GHM layer."""
    return _with_patch(start=0.0, terms=[(6.0, 4.0, 1e4), (2.0, 1.5, 2e3)])


def two_patch_three_term_beam():
    """Two patches, one off the uniform grid, with a three-term and a one-term layer."""
    cfg = _with_patch(start=0.03, length=0.06, terms=[(6.0, 4.0, 1e4), (2.0, 1.5, 2e3),
                                                     (0.5, 2.5, 5e4)], elements=10)
    second = dataclasses.replace(acld.paper_config("structure3").patches[0], start=0.17,
                                 length=0.05)
    return dataclasses.replace(cfg, patches=cfg.patches + (second,))


@pytest.fixture(scope="module")
def reductions():
    """The paper's route (condensation, then truncation) on the paper's beams."""
    return {name: acld.reduce_model(acld.paper_config(name), method="condensation")
            for name in STRUCTURES}


def pencil_modes(model, n):
    """Independent reference: QZ on the linearised pencil of the assembled matrices,
    ``[[0, I], [-K, -D]] v = l [[I, 0], [0, M]] v``, lowest ``n`` with Im > 0. The DOFs
    are first scaled to a unit stiffness diagonal: unscaled (K ~ 1e9, M ~ 1e-4), QZ's
    normwise backward error moves the first mode of a root patch by 5e-8."""
    m, d, k = (a.toarray() for a in (model.mass, model.damping, model.stiffness))
    s = 1.0 / np.sqrt(np.diag(k))
    m, d, k = (s[:, None] * a * s[None, :] for a in (m, d, k))
    size = m.shape[0]
    eye, zero = np.eye(size), np.zeros((size, size))
    lam = sla.eigvals(np.block([[zero, eye], [-k, -d]]), np.block([[eye, zero], [zero, m]]))
    osc = lam[lam.imag > 1e-9 * np.abs(lam)]
    return osc[np.argsort(np.abs(osc))][:n]


@pytest.mark.parametrize("name", STRUCTURES)
def test_condensed_modes_within_1e4_of_full_model(reductions, name):
    # The condensed matrices' modes by an independent dense solve in the test, against
    # the full model's pencil (QZ): the reported error must be what these give.
    red = reductions[name]
    c = red.condensed
    ref = pencil_modes(red.full, 4)
    lam = sla.eigvals(np.block([[np.zeros_like(c.mass), np.eye(len(c.mass))],
                                [-c.stiffness, -c.damping]]),
                      np.block([[np.eye(len(c.mass)), np.zeros_like(c.mass)],
                                [np.zeros_like(c.mass), c.mass]]))
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(np.abs(lam))][:4]
    f_err = np.max(np.abs(np.abs(lam) / np.abs(ref) - 1))
    z_err = np.max(np.abs((lam.real / np.abs(lam)) / (ref.real / np.abs(ref)) - 1))
    # Measured: frequencies within 4e-7 and damping ratios within 3.3e-4 by QZ, while the
    # code's own solve reports 5e-5: the condensed pencil fixes its eigenvalues only to
    # about 1e-6 of |lambda|, which is 4e-4 of a 0.25% damping ratio.
    assert f_err < 2e-6 and z_err < 1e-3
    assert c.frequency_error < 2e-6 and c.damping_error <= 5e-5  # what it reports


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


@pytest.mark.parametrize("beam", ["two_terms", "root_patch"])
def test_condensation_stagnation_is_detected_early_and_names_the_modal_route(beam):
    # The cases: 16 of 17 multi-term beams and the root patch ran 300 dense
    # iterations (50-127 s) before failing. Now: a few tens of iterations.
    cfg = two_term_root_beam() if beam == "two_terms" else _with_patch(start=0.0)
    start = time.perf_counter()
    with pytest.raises(acld.NumericalError, match=r"stagnates after (\d+) iterations.*like "
                                                  r"1/iteration.*--method modal") as info:
        acld.reduce_model(cfg, method="condensation")
    iterations = int(re.search(r"after (\d+) iterations", str(info.value)).group(1))
    assert iterations < 100 and time.perf_counter() - start < 10.0


def test_condensation_rejects_bad_tolerance(paper_models):
    with pytest.raises(acld.ModelError, match="tol: must be positive"):
        condense_dissipation_coordinates(paper_models["structure1"], tol=-1.0)


def _frf(model, f):
    return frequency_response(model.a, model.b, model.c, model.d, f)[:, 0, 0]


def _frf_all(model, f):
    return frequency_response(model.a, model.b, model.c, model.d, f)


@pytest.mark.parametrize("method", ["modal", "condensation"])
@pytest.mark.parametrize("name", STRUCTURES)
def test_truncated_frf_at_resonances_within_3_percent(name, method):
    # Measured: at most 2.0% (structure 2, mode 2) on either route; the rest is the
    # truncated modes' share at each resonance.
    red = acld.reduce_model(acld.paper_config(name), method=method)
    full = full_state_space(red.full)
    f_res = red.full_modes.first(4).frequencies_hz
    err = np.abs(_frf(red.reduced, f_res) / _frf(full, f_res) - 1)
    assert np.all(err < 0.03), err


@pytest.mark.parametrize("method", ["modal", "condensation"])
@pytest.mark.parametrize("name", STRUCTURES)
def test_static_correction_matches_the_full_frf_near_dc(name, method):
    # Reference: the full GHM model's frequency response at 1e-4 Hz, solved densely in
    # the test (not the code's sparse K^-1 F).
    red = acld.reduce_model(acld.paper_config(name), correction="static", method=method)
    model = red.full
    m, d, k = (a.toarray() for a in (model.mass, model.damping, model.stiffness))
    f = np.zeros((model.n_total, red.reduced.b.shape[1]))
    f[:, :-1] = model.piezo_force
    f[model.tip_dof, -1] = 1.0
    w = 2 * np.pi * 1e-4
    tip = np.linalg.solve(-w * w * m + 1j * w * d + k, f)[model.tip_dof]
    # The static part (real) is matched; the quadrature part, 1e-6 of it at 1e-4 Hz, is
    # the slow creep dynamics a constant D cannot carry.
    got = _frf_all(red.reduced, [1e-4])[0, 0]
    np.testing.assert_allclose(got.real, tip.real, rtol=1e-8)
    np.testing.assert_allclose(got, tip, rtol=5e-6)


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


# -- The default route: truncation of the full model's own modes ------------------------

@pytest.mark.parametrize("beam", ["two_terms", "two_patches"])
def test_modal_route_keeps_the_full_models_modes(beam):
    # Reference: QZ on the linearised pencil of the assembled matrices (in the test).
    cfg = two_term_root_beam() if beam == "two_terms" else two_patch_three_term_beam()
    red = acld.reduce_model(cfg, n_modes=4)
    ref = pencil_modes(red.full, 4)
    np.testing.assert_allclose(red.reduced.eigenvalues, ref, rtol=1e-8)
    lam = np.linalg.eigvals(red.reduced.a)
    lam = np.sort_complex(lam[lam.imag > 0])
    np.testing.assert_allclose(lam[np.argsort(np.abs(lam))], ref, rtol=1e-8)
    assert red.reduced.n_voltages == len(cfg.patches)


def test_modal_filter_maps_the_full_state_to_the_reduced_one():
    # T A = A_r T and T B = B_r: the reduced states are exact functionals of the full one.
    red = acld.reduce_model(two_patch_three_term_beam(), n_modes=4)
    full = full_state_space(red.full)
    t = red.reduced.modal_filter
    np.testing.assert_allclose(t @ full.a, red.reduced.a @ t, rtol=0,
                               atol=1e-7 * np.abs(red.reduced.a @ t).max())
    np.testing.assert_allclose(t @ full.b, red.reduced.b, rtol=0,
                               atol=1e-9 * np.abs(red.reduced.b).max())


def test_dense_and_sparse_routes_agree():
    from acld.pipeline import model_modes

    model = acld.build_model(_with_patch(start=0.0, length=0.2616, elements=60,
                                         terms=[(6.0, 4.0, 1e4), (2.0, 1.5, 2e3)]))
    dense = model_modes(model, 6, method="dense").first(6)
    sparse = model_modes(model, 6, method="sparse").first(6)
    assert dense.solver == "dense" and sparse.solver == "sparse"
    np.testing.assert_allclose(sparse.eigenvalues, dense.eigenvalues, rtol=1e-9)
    # Eigenvectors agree up to sign (both normalised phi^T (2 l M + D) phi = 1).
    for j in range(6):
        a, b = dense.vectors[:, j], sparse.vectors[:, j]
        sign = np.sign((np.conj(a) @ b).real)
        np.testing.assert_allclose(sign * b, a, rtol=0, atol=1e-6 * np.abs(a).max())


def internal_mode_beam(zeta=0.05):
    """A lightly damped extra GHM term at 300 Hz: an internal oscillation of the
    dissipation coordinates between the second and third structural modes."""
    return _with_patch(terms=[(6.0, 4.0, 1e4), (0.5, zeta, 2 * np.pi * 300.0)])


def test_ghm_internal_modes_are_skipped_listed_and_kept_on_request():
    cfg = internal_mode_beam()
    red = acld.reduce_model(cfg, n_modes=4)
    skipped = red.reduced.metadata["full_model"]["skipped_internal_modes"]
    assert skipped and all(s["physical_share"] < 0.2 for s in skipped)
    # Reference: the pencil (QZ) has the skipped eigenvalue among its lowest ones.
    ref = pencil_modes(red.full, 8)
    internal = [s["frequency_hz"] for s in skipped if s["frequency_hz"] < 440]
    assert internal and any(abs(abs(z) / 2 / np.pi / f - 1) < 1e-8 for f in internal
                            for z in ref)
    assert np.all(np.diff(red.reduced.frequencies_hz) > 0)
    assert not np.any(np.isclose(red.reduced.frequencies_hz[:, None], internal, rtol=1e-8))
    kept = acld.reduce_model(cfg, n_modes=4, keep_internal=True)
    assert np.any(np.isclose(kept.reduced.frequencies_hz[:, None], internal, rtol=1e-8))


def test_memory_estimate_refuses_before_allocating(monkeypatch, capsys):
    from acld.modes import spectrum
    from acld.cli.main import main

    monkeypatch.setattr(spectrum, "MEMORY_LIMIT_BYTES", 10**5)
    with pytest.raises(acld.ModelError, match=r"would need about .* \(limit 0.1 MiB\)"):
        acld.reduce_model(acld.paper_config("structure1"))
    assert main(["modes", "--paper", "structure1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "would need about" in err


def test_negative_damping_is_a_numerical_failure():
    from acld.modes.spectrum import lowest_modes

    model = acld.build_model(acld.paper_config("structure1"))
    with pytest.raises(acld.NumericalError, match="impossible for a passive structure"):
        lowest_modes(model.mass, -model.damping, model.stiffness, model.n_physical, 4)


@pytest.mark.slow
def test_fine_meshes_converge_monotonically_to_1e6():
    # The 2000-element case: fully treated, two GHM terms. Before the
    # cancellation-free refinement, mode 1 was off by 1.6e-3 at 2000 elements.
    from acld.pipeline import model_modes

    def first(n):
        cfg = _with_patch(start=0.0, length=0.2616, elements=n,
                          terms=[(6.0, 4.0, 1e4), (2.0, 1.5, 2e3)])
        return model_modes(acld.build_model(cfg), 4).first(4).as_result()

    runs = {n: first(n) for n in (250, 500, 1000, 2000)}
    f1 = [runs[n].frequencies_hz[0] for n in (250, 500, 1000, 2000)]
    assert all(b < a for a, b in zip(f1, f1[1:])), f1  # conforming: from above
    # Richardson: the h^4 error of 2000 elements is (f(1000) - f(2000)) / 15.
    converged = f1[-1] - (f1[-2] - f1[-1]) / 15
    assert abs(f1[-1] / converged - 1) < 1e-6
    np.testing.assert_allclose(runs[2000].frequencies_hz, runs[1000].frequencies_hz, rtol=1e-5)
    np.testing.assert_allclose(runs[2000].damping_ratios, runs[1000].damping_ratios, rtol=1e-3)


@pytest.mark.slow
def test_sparse_route_through_a_cluster_of_internal_modes():
    # A lightly damped GHM term (zeta = 0.05 at 159 Hz) puts 201 internal modes next to
    # structural mode 2: Arnoldi converges slowly there. The sparse route must still give
    # the dense route's structural modes (reference: the dense solve of the same model).
    from acld.pipeline import model_modes

    model = acld.build_model(_with_patch(start=0.0, length=0.2616, elements=100,
                                         terms=[(6.0, 4.0, 1e4), (0.5, 0.05, 1000.0)]))
    dense = model_modes(model, 4, method="dense").first(4)
    sparse = model_modes(model, 4, method="sparse").first(4)
    np.testing.assert_allclose(sparse.eigenvalues, dense.eigenvalues, rtol=1e-9)
    assert dense.internal_eigenvalues.size > 100 and sparse.internal_eigenvalues.size > 0


def test_a_structural_mode_hybridised_with_an_internal_one_is_kept_on_both_routes():
    # Review finding: a zeta = 0.1 term at 480 Hz splits the third bending mode into two
    # modes with physical energy shares of about 0.48 and 0.50; a 50% rule dropped both.
    cfg = _with_patch(terms=[(6.0, 0.1, 3020.0)])
    modal = acld.reduce_model(cfg)
    ref = pencil_modes(modal.full, 12)
    hybrids = ref[(np.abs(ref) / 2 / np.pi > 400) & (np.abs(ref) / 2 / np.pi < 480)]
    kept = modal.reduced.eigenvalues
    # Both halves of the pair are retained (they are the 3rd and 4th modes here).
    near = [np.min(np.abs(kept - z) / abs(z)) for z in hybrids]
    assert sum(d < 1e-8 for d in near) == 2, (hybrids, kept)
    # The paper's route now matches modes by eigenvalue and agrees.
    cond = acld.reduce_model(cfg, method="condensation")
    np.testing.assert_allclose(cond.reduced.frequencies_hz, modal.reduced.frequencies_hz,
                               rtol=1e-5)


def test_condensation_stop_message_says_a_growing_error_grows():
    # The issue: an error growing by 1.1856 per iteration was said to "fall by a factor
    # 1.1856", to need "about inf more iterations", and the advice named an option
    # `modes` does not have. A history growing by 1.2 per iteration (errors written here):
    from acld.reduce.condense import CondensationStep, _check_progress

    history = [CondensationStep(i, 1e-3 * 1.2 ** i, 1e-3 * 1.2 ** i, 0.1) for i in range(10)]
    with pytest.raises(acld.NumericalError) as info:
        _check_progress(history, 1e-6, 300)
    text = str(info.value)
    assert "does not fall (it grows by a factor 1.2000 per iteration)" in text
    assert "cannot be reached" in text and "inf" not in text
    assert "modes --model full" in text and "multi-term" not in text


def test_condensed_modes_are_the_structures_with_the_internal_ones_skipped():
    # A one-term layer with zeta = 0.132 (structure 1 otherwise): its GHM-internal mode
    # near 591 Hz stays oscillatory (34% damping) and lies below the structural mode 4
    # (867 Hz). The issue: `modes --model condensed` listed it as mode 4, with an empty
    # skipped list. Reference: the full GHM model's own structural modes and its skipped
    # internal modes (acld.full_modes, an independent eigen-solve of the uncondensed
    # model).
    cfg = _with_patch(terms=[(6.0, 0.132, 1e4)])
    model = acld.build_model(cfg)
    full = acld.full_modes(model, 4)
    condensed = condense_dissipation_coordinates(model, n_modes=4, reference=full)
    assert np.any(np.abs(condensed.modes.eigenvalues[:4] - full.eigenvalues[:4])
                  > 0.01 * np.abs(full.eigenvalues[:4]))  # by position: an internal mode
    modes = condensed.structural_modes
    # (the condensation's own tolerance, 5e-5, bounds these errors)
    np.testing.assert_allclose(modes.frequencies_hz, full.frequencies_hz[:4], rtol=5e-5)
    np.testing.assert_allclose(modes.damping_ratios, full.damping_ratios[:4], rtol=5e-5)
    # What was skipped is what the full model skips below mode 4 (one internal mode).
    below = full.internal_eigenvalues[np.abs(full.internal_eigenvalues)
                                      <= np.abs(full.eigenvalues[3])]
    assert modes.internal_eigenvalues.size == below.size == 1
    np.testing.assert_allclose(modes.internal_eigenvalues, below, rtol=1e-3)
