"""The bare cantilever against Euler-Bernoulli theory, and h-convergence of the element."""

from __future__ import annotations

import dataclasses

import numpy as np

import acld

# Roots of 1 + cos(bL) cosh(bL) = 0 (clamped-free Euler-Bernoulli beam).
BETA_L = np.array([1.87510407, 4.69409113, 7.85475744, 10.99554073])


def bare(elements: int):
    """The paper's bare beam (Table 1) on ``elements`` equal elements."""
    return dataclasses.replace(acld.paper_config("bare"), elements=elements)


def closed_form_hz(cfg) -> np.ndarray:
    b = cfg.beam
    ei = b.youngs_modulus * b.width * b.thickness**3 / 12
    rho_a = b.density * b.width * b.thickness
    return BETA_L**2 / (2 * np.pi * b.length**2) * np.sqrt(ei / rho_a)


def bending_hz(elements: int) -> np.ndarray:
    cfg = bare(elements)
    return acld.full_modes(acld.build_model(cfg)).first(4).frequencies_hz


def test_forty_elements_within_0p01_percent_of_closed_form():
    ours = bending_hz(40)
    exact = closed_form_hz(bare(40))
    np.testing.assert_allclose(ours, exact, rtol=1e-4)


def test_h_convergence_rate_is_four():
    # Hermite cubics: eigenvalue error O(h^4). The fitted log-log slope of the 4th mode's
    # frequency error must lie in a band around 4.
    counts = np.array([8, 12, 16, 24, 32])  # asymptotic range for mode 4
    exact = closed_form_hz(bare(4))[3]
    errors = np.array([bending_hz(n)[3] / exact - 1 for n in counts])
    assert np.all(errors > 0), "consistent-mass Hermite elements overestimate"
    slope = -np.polyfit(np.log(counts), np.log(errors), 1)[0]
    assert 3.6 < slope < 4.4, slope


def test_bare_beam_has_no_damping_and_no_dissipation_coordinates():
    model = acld.build_model(bare(8))
    assert model.n_dissipation == 0
    modes = acld.full_modes(model).first(4)
    assert np.all(modes.damping_ratios == 0.0)
