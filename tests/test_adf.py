"""Lesieutre's anelastic displacement fields (ADF) behind the viscoelastic-model
interface: a single field is a standard linear solid (closed forms), an ADF beam's modes
solve the nonlinear eigenproblem, and the routes that cannot take first-order coordinates
refuse them."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg as sla
from acld.generated.kernels import adf_modulus

import acld
from acld.cli.main import main
from acld.errors import ConfigError, ModelError
from acld.model.config import loads_config
from acld.model.kernels import get_kernels
from acld.model.viscoelastic import ADFTerm, get_model, layer_modulus
from acld.modes.spectrum import lowest_modes

G_R, DELTA, OMEGA = 5.0e5, 5.0, 2.0e3  # Pa, -, rad/s: a soft layer relaxing near 320 Hz

_BEAM = """
[beam]
length = 0.2616
width = 0.0127
thickness = 0.002286
youngs_modulus = 7.1e10
density = 2700.0

[mesh]
elements = 8
"""
_PATCH = """
[[patches]]
start = {start}
length = 0.0654

[patches.viscoelastic]
thickness = 0.00025
density = 1250.0
g_inf = 5.0e5
{terms}

[patches.piezo]
thickness = 0.000762
youngs_modulus = 7.4e10
density = 7600.0
d31 = -1.75e-10
"""
ADF_TERMS = 'model = "adf"\nadf = [ { delta = 5.0, omega = 2.0e3 }, { delta = 1.0, omega = 3.0e4 } ]'
GHM_TERMS = "ghm = [ { alpha = 6.0, zeta = 4.0, omega = 1.0e4 } ]"


def beam_text(*patches) -> str:
    return _BEAM + "".join(_PATCH.format(start=s, terms=t) for s, t in patches)


ONE_PATCH = beam_text((0.0654, ADF_TERMS))
TWO_PATCH = beam_text((0.0, ADF_TERMS), (0.1308, GHM_TERMS))  # ADF beside GHM


def sls_modulus(s, g_r, delta, omega):
    """Standard linear solid (Zener, Lesieutre and Bianchini 1995):
    ``G_R (1 + s tau_e) / (1 + s tau_s)`` with ``tau_s = 1/Omega`` and ``tau_e = (1 +
    Delta)/Omega``, i.e. ``G_R ((1 + Delta) s + Omega) / (s + Omega)``."""
    tau_s, tau_e = 1.0 / omega, (1.0 + delta) / omega
    return g_r * (1 + s * tau_e) / (1 + s * tau_s)


def test_single_field_is_a_standard_linear_solid():
    s = np.array([0.0, 1j * 10.0, 1j * OMEGA, 1j * 1e6, -0.5 * OMEGA + 3j * OMEGA])
    expected = sls_modulus(s, G_R, DELTA, OMEGA)
    # Rational arithmetic on O(1) numbers: agreement to rounding (1e-13 relative).
    assert np.allclose(adf_modulus(s, G_R, [[DELTA, OMEGA]]), expected, rtol=1e-13)
    layer = loads_config(ONE_PATCH).patches[0].viscoelastic
    two = layer_modulus(layer, s)
    assert np.allclose(two, sls_modulus(s, G_R, 5.0, 2e3) + sls_modulus(s, G_R, 1.0, 3e4)
                       - G_R, rtol=1e-13)
    # Relaxed and unrelaxed limits of the SLS: G(0) = G_R, G(oo) = G_R (1 + Delta).
    assert adf_modulus(0.0, G_R, [[DELTA, OMEGA]]) == pytest.approx(G_R, rel=1e-15)
    assert adf_modulus(1e15j, G_R, [[DELTA, OMEGA]]).real == pytest.approx(
        G_R * (1 + DELTA), rel=1e-9)


@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_one_dof_eigenvalues_are_the_roots_of_the_sls_cubic(backend):
    """m x'' + k_e x + G*(s) g x = 0 with the field z = Omega/(s + Omega) x: the blocks
    from the interface, the eigenvalues against the cubic
    m s^3 + m Omega s^2 + (k_e + G_R g (1 + Delta)) s + Omega (k_e + G_R g) = 0."""
    if backend == "c" and not acld.model.kernels.c_available():
        pytest.skip("C kernels not built")
    m, k_e, g = 0.3, 2.0e4, 0.05  # kg, N/m, m (the strain factor S = 1, G = g)
    (c_m, c_d, c_k), = get_model("adf").coefficients([ADFTerm(DELTA, OMEGA)],
                                                     get_kernels(backend))
    gg = G_R * g
    mass = np.array([[m, 0.0], [0.0, c_m * gg]])
    damping = np.array([[0.0, 0.0], [0.0, c_d * gg]])
    stiffness = np.array([[k_e + gg * (1 + c_k), -c_k * gg], [-c_k * gg, c_k * gg]])
    modes = lowest_modes(mass, damping, stiffness, 1, method="dense", first_order=[1])
    cubic = np.roots([m, m * OMEGA, k_e + gg * (1 + DELTA), OMEGA * (k_e + gg)])
    osc = cubic[cubic.imag > 0]
    real = cubic[np.abs(cubic.imag) <= 1e-9 * np.abs(cubic)]
    assert modes.eigenvalues.size == 1 and modes.creep_eigenvalues.size == 1
    # np.roots (companion eigenvalues) and our state matrix: both backward stable, 1e-10.
    assert modes.eigenvalues[0] == pytest.approx(osc[0], rel=1e-10)
    assert modes.creep_eigenvalues[0] == pytest.approx(real[0].real, rel=1e-10)
    # The mass is singular: a state of [x', x, z] has 3 finite eigenvalues and no others.
    from acld.modes.modal import state_matrix

    assert state_matrix(mass, damping, stiffness, first_order=[1]).shape == (3, 3)


def modulus_and_slope(s, layer):
    """``G*(s)`` and ``dG*/ds`` of a layer, in closed form: the ADF sum of SLS fields
    ``G_R (1 + sum Delta s / (s + Omega))`` or GHM's Eq. (18)."""
    if layer.model == "adf":
        g = layer.g_inf * (1 + sum(t.delta * s / (s + t.omega) for t in layer.adf))
        dg = layer.g_inf * sum(t.delta * t.omega / (s + t.omega) ** 2 for t in layer.adf)
    else:
        num = [s * s + 2 * t.zeta * t.omega * s for t in layer.ghm]
        g = layer.g_inf * (1 + sum(t.alpha * n / (n + t.omega ** 2)
                                   for n, t in zip(num, layer.ghm)))
        dg = layer.g_inf * sum(t.alpha * (2 * s + 2 * t.zeta * t.omega) * t.omega ** 2
                               / (n + t.omega ** 2) ** 2 for n, t in zip(num, layer.ghm))
    return g, dg


def nonlinear_eigenvalue(structure, layers, guess, steps=60):
    """Newton on det T(s) = 0, T(s) = s^2 M + K_e + sum_p G*_p(s) K_v,p, from the physical
    matrices only: s <- s - 1 / tr(T^-1 T'). Each layer's G* is the closed-form SLS sum."""
    m, k_e = structure.mass.toarray(), structure.stiffness.toarray()
    k_v = [a.toarray() for a in structure.shear_stiffness]
    g_and_slope = modulus_and_slope
    s = guess
    for _ in range(steps):
        parts = [g_and_slope(s, layer) for layer in layers]
        t = s * s * m + k_e + sum(g * kv for (g, _), kv in zip(parts, k_v))
        dt = 2 * s * m + sum(dg * kv for (_, dg), kv in zip(parts, k_v))
        step = 1.0 / np.trace(np.linalg.solve(t, dt))
        s = s - step
        # Quadratic convergence: a step under 1e-11 leaves an error far below it, down to
        # the rounding floor of det T near its root (measured 1e-12 on the free layer).
        if abs(step) < 1e-11 * abs(s):
            return s
    raise AssertionError(f"Newton did not converge from {guess}")


@pytest.mark.parametrize("text", [ONE_PATCH, TWO_PATCH], ids=["one-patch", "two-patch"])
def test_adf_beam_modes_solve_the_nonlinear_eigenproblem(text):
    model = acld.build_model(loads_config(text))
    assert model.first_order.size == 2 * model.dissipation_ranks[0]  # two ADF fields, patch 0
    modes = acld.full_modes(model).first(4)
    st = model.structure
    layers = st.viscoelastic
    # Start Newton at each undamped mode of the relaxed beam (G = G_R), not at ours.
    w2 = sla.eigh(model.static_physical_stiffness().toarray(), st.mass.toarray(),
                  eigvals_only=True)[:4]
    exact = np.array([nonlinear_eigenvalue(st, layers, 1j * np.sqrt(w)) for w in w2])
    exact = exact[np.argsort(np.abs(exact))]
    # Refined Rayleigh quotients of a dense eig against Newton on the 27-30 DOF pencil:
    # measured 7e-13 (one patch) and 4e-13 (two); 1e-11 leaves room for BLAS order.
    assert np.allclose(modes.eigenvalues, exact, rtol=1e-11, atol=0)
    assert np.all(modes.eigenvalues.real < 0)


def test_adf_relaxed_beam_limits():
    """With Omega -> oo the field never relaxes: the beam is elastic at G_R (1 + Delta);
    with Omega -> 0 it is elastic at G_R. Both undamped limits bracket the ADF modes."""
    single = 'model = "adf"\nadf = [ { delta = 5.0, omega = 2.0e3 } ]'
    model = acld.build_model(loads_config(beam_text((0.0654, single))))
    st = model.structure
    f = np.abs(acld.full_modes(model).first(3).eigenvalues)
    low = np.sqrt(sla.eigh((st.stiffness + G_R * st.shear_stiffness[0]).toarray(),
                           st.mass.toarray(), eigvals_only=True)[:3])
    high = np.sqrt(sla.eigh((st.stiffness + G_R * 6.0 * st.shear_stiffness[0]).toarray(),
                            st.mass.toarray(), eigvals_only=True)[:3])
    assert np.all(low * (1 - 1e-9) <= f) and np.all(f <= high * (1 + 1e-9))


@pytest.mark.parametrize("text", [ONE_PATCH, TWO_PATCH], ids=["one-patch", "two-patch"])
def test_acld_modes_on_an_adf_beam_text_and_json(text, tmp_path, capsys):
    path = tmp_path / "adf.toml"
    path.write_text(text)
    model = acld.build_model(loads_config(text))
    expected = acld.full_modes(model).first(4)
    assert main(["modes", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.allclose(out["frequencies_hz"], expected.frequencies_hz, rtol=1e-12)
    assert out["n_states"] == 2 * model.n_total - model.first_order.size
    assert main(["modes", str(path)]) == 0
    text_out = capsys.readouterr().out
    assert "ADF" in text_out
    assert f"{expected.frequencies_hz[0]:.4f}" in text_out


@pytest.mark.parametrize("args, words", [
    (["modes", "{p}", "--model", "condensed"], "condensation route"),
    (["modes", "{p}", "--model", "condensed", "--json"], "condensation route"),
    (["reduce", "{p}", "--method", "condensation", "--output", "{p}.npz"],
     "condensation route"),
    (["lqr", "{p}", "--reduction", "condensation", "--json"], "condensation route"),
    (["control", "{p}", "--law", "lqg", "--reduction", "condensation", "--output",
      "{p}.npz"], "condensation route"),
])
def test_routes_without_first_order_support_refuse_in_one_line(args, words, tmp_path,
                                                               capsys):
    path = tmp_path / "adf.toml"
    path.write_text(ONE_PATCH)
    assert main([a.format(p=path) for a in args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("acld: error:") and "\n" not in err and words in err
    assert not (tmp_path / "adf.toml.npz").exists()  # nothing written


@pytest.mark.parametrize("terms, key", [
    ('model = "kelvin"\nghm = [ { alpha = 6.0, zeta = 4.0, omega = 1.0e4 } ]', ".model"),
    ('model = "adf"\nghm = [ { alpha = 6.0, zeta = 4.0, omega = 1.0e4 } ]', ".ghm"),
    ('model = "adf"', ".adf"),
    ('model = "adf"\nadf = [ { delta = 5.0 } ]', ".adf[0].omega"),
    ('model = "adf"\nadf = [ { delta = 5.0, omega = 1e12 } ]', ".adf[0].omega"),
    ('model = "adf"\nadf = [ { delta = -1.0, omega = 1e3 } ]', ".adf[0].delta"),
    ('model = "adf"\nadf = [ { delta = 1.0, omega = 1e3, zeta = 1 } ]', ".adf[0]"),
])
def test_bad_adf_configurations_name_the_key(terms, key):
    with pytest.raises(ConfigError) as info:
        loads_config(beam_text((0.0654, terms)))
    assert f"patches[0].viscoelastic{key}" in str(info.value)


@pytest.mark.parametrize("text", [ONE_PATCH, TWO_PATCH], ids=["one-patch", "two-patch"])
def test_truncation_of_an_adf_beam_is_exact_on_its_modes(text):
    """The full state space has 2 n - n_f states and no infinite eigenvalue; the modal
    filter T maps it onto the reduced model (T A = A_r T, T B = B_r); the reduced poles
    are the full model's modes; the reduced FRF at the resonances is within 3% of the
    full model's solved directly by the pencil K - w^2 M + i w D (no state space)."""
    from acld.reduce.statespace import frequency_response, full_state_space

    red = acld.reduce_model(loads_config(text), n_modes=4)
    full = full_state_space(red.full)
    assert full.n_states == 2 * red.full.n_total - red.full.first_order.size
    t = red.reduced.modal_filter
    # Rounding of products of entries up to |A| ~ 1e9: 1e-7 of the largest term.
    np.testing.assert_allclose(t @ full.a, red.reduced.a @ t, rtol=0,
                               atol=1e-7 * np.abs(red.reduced.a @ t).max())
    np.testing.assert_allclose(t @ full.b, red.reduced.b, rtol=0,
                               atol=1e-9 * np.abs(red.reduced.b).max())
    lam_r = np.linalg.eigvals(red.reduced.a)
    lam_f = red.full_modes.first(4).eigenvalues
    assert np.allclose(np.sort_complex(lam_r[lam_r.imag > 0]), np.sort_complex(lam_f),
                       rtol=1e-9)
    f_res = np.abs(lam_f) / (2 * np.pi)
    m, d, k = (a.toarray() for a in (red.full.mass, red.full.damping, red.full.stiffness))
    tip, force = red.full.tip_dof, np.zeros(m.shape[0])
    force[tip] = 1.0
    direct = np.array([np.linalg.solve(k - w * w * m + 1j * w * d, force)[tip]
                       for w in 2 * np.pi * f_res])
    reduced = frequency_response(red.reduced.a, red.reduced.b, red.reduced.c, red.reduced.d,
                                 f_res)[:, 0, -1]  # tip displacement per tip force
    # The truncated modes' share at each resonance: below 3% (as for GHM beams).
    assert np.all(np.abs(reduced / direct - 1) < 0.03)


def test_sparse_route_refuses_first_order_coordinates():
    model = acld.build_model(loads_config(ONE_PATCH))
    with pytest.raises(ModelError, match="sparse shift-invert route cannot handle"):
        acld.full_modes(model, n_modes=4, method="sparse")


def test_unknown_model_by_name_is_a_model_error():
    with pytest.raises(ModelError, match="unknown 'kelvin'"):
        get_model("kelvin")


def test_ghm_beam_tends_to_the_adf_beam_in_the_overdamped_limit():
    """A GHM term alpha (s^2 + 2 zeta w s) / (s^2 + 2 zeta w s + w^2) with alpha = Delta and
    w = 2 zeta Omega tends to the ADF field Delta s / (s + Omega) as zeta -> oo, with a
    relative modulus error of about s / (4 zeta^2 Omega): the same beam through the other
    model (second-order coordinates, the GHM route) converges to the ADF beam's modes,
    100 times closer for 10 times the zeta."""
    adf = acld.full_modes(acld.build_model(loads_config(ONE_PATCH))).first(4).eigenvalues
    errors = []
    for zeta in (30.0, 300.0):
        terms = ", ".join(f"{{ alpha = {d}, zeta = {zeta}, omega = {2 * zeta * w} }}"
                          for d, w in ((5.0, 2.0e3), (1.0, 3.0e4)))
        ghm = acld.full_modes(acld.build_model(loads_config(beam_text(
            (0.0654, f"ghm = [ {terms} ]"))))).first(4).eigenvalues
        errors.append(np.max(np.abs(ghm / adf - 1)))
    # The modulus error at mode 4 (|s| ~ 5.5e3 rad/s, Omega = 2e3) is 7.6e-4 at zeta = 30;
    # the modes move less (the VEM holds a part of the energy): measured 2.6e-6 and 2.6e-8.
    assert errors[0] < 1e-5 and errors[1] < 1e-7
    assert 50 < errors[0] / errors[1] < 200  # second order in 1/zeta: 100


def fractional_zener(s):
    """The "measured" modulus: a fractional standard linear solid (Bagley and Torvik 1983,
    ``G(s) = (G_0 + G_1 (s tau)^a) / (1 + (s tau)^a)``, a = 0.7), which neither GHM nor ADF
    represents exactly: both models can only approximate it."""
    x = (s / (2 * np.pi * 300.0)) ** 0.7
    return (5.0e5 + 5.0e6 * x) / (1 + x)


def fit_adf(frequency_hz, modulus):
    """ADF fields on fixed log-spaced relaxation rates (two per decade, 3 Hz .. 10 kHz):
    ``G_R`` and ``G_R Delta_k`` by non-negative least squares on the relative complex error
    (linear in them; fields with a zero strength are dropped)."""
    from scipy.optimize import nnls

    s, rates = 2j * np.pi * frequency_hz, 2 * np.pi * np.geomspace(3.0, 1e4, 8)
    columns = np.column_stack([np.ones_like(s), *(s / (s + w) for w in rates)])
    columns /= np.abs(modulus)[:, None]
    target = modulus / np.abs(modulus)
    x, _ = nnls(np.vstack([columns.real, columns.imag]),
                np.concatenate([target.real, target.imag]))
    fields = [(float(x[k + 1] / x[0]), float(w)) for k, w in enumerate(rates)
              if x[k + 1] > 1e-6 * x[0]]
    return float(x[0]), fields


def test_ghm_and_adf_fitted_to_the_same_data_give_the_same_beam_modes():
    """GHM (acld.study.ghm_fit) and ADF (fit_adf above) fitted to the same modulus table;
    each beam's modes against Newton on its own det T(s); the two beams' modes differ by
    what first-order perturbation of T(s) = s^2 M + K_e + G*(s) K_v predicts from the
    difference of the two fitted moduli at each mode: dlambda = -dG phi^T K_v phi /
    phi^T (2 lambda M + G*'(lambda) K_v) phi (phi: the null vector of T(lambda), T
    symmetric), to second order in dG / G."""
    from acld.study.ghm_fit import fit_ghm

    f = np.geomspace(10.0, 3e3, 30)  # Hz, the band of the beam's first four modes
    data = fractional_zener(2j * np.pi * f)
    ghm = fit_ghm(f, data.real, data.imag, terms="auto", tolerance=0.02, seed=0)
    g_r, fields = fit_adf(f, data)
    adf_model = np.array([adf_modulus(2j * np.pi * x, g_r, fields) for x in f])
    # Both fits meet the data to the 2% asked of the GHM fit (|G*| relative).
    assert ghm.max_modulus_error < 0.02
    assert np.max(np.abs(np.abs(adf_model) / np.abs(data) - 1)) < 0.02
    adf_terms = 'model = "adf"\nadf = [ ' + ", ".join(
        f"{{ delta = {d!r}, omega = {w!r} }}" for d, w in fields) + " ]"
    ghm_terms = "ghm = [ " + ", ".join(
        f"{{ alpha = {t.alpha!r}, zeta = {t.zeta!r}, omega = {t.omega!r} }}"
        for t in ghm.terms) + " ]"
    configs = [loads_config(beam_text((0.0654, terms)).replace("g_inf = 5.0e5",
                                                               f"g_inf = {g!r}"))
               for terms, g in ((adf_terms, g_r), (ghm_terms, ghm.g_inf))]
    models = [acld.build_model(c) for c in configs]
    lam_a, lam_g = (acld.full_modes(m).first(4).eigenvalues for m in models)
    st = models[0].structure
    for lam, model in zip((lam_a, lam_g), models):
        # As in test_adf_beam_modes_solve_the_nonlinear_eigenproblem: rounding, 1e-11.
        exact = [nonlinear_eigenvalue(st, model.structure.viscoelastic, x) for x in lam]
        assert np.allclose(lam, exact, rtol=1e-11, atol=0)
    layer_a, layer_g = (c.patches[0].viscoelastic for c in configs)
    m, k_e, k_v = (a.toarray() for a in (st.mass, st.stiffness, st.shear_stiffness[0]))
    for a, g in zip(lam_a, lam_g):
        g_a, slope = modulus_and_slope(a, layer_a)
        d_g = modulus_and_slope(a, layer_g)[0] - g_a
        phi = np.linalg.svd(a * a * m + k_e + g_a * k_v)[2][-1].conj()
        predicted = -d_g * (phi @ k_v @ phi) / (phi @ (2 * a * m + slope * k_v) @ phi)
        # The fits differ by 0.1-0.3% at the modes: the beams' modes by 1e-5 .. 5e-5
        # relative; the prediction's error is second order (measured 5e-4 of it).
        assert abs(d_g / g_a) < 0.01 and abs(g - a) > 0
        assert abs((g - a) - predicted) < 10 * abs(d_g / g_a) * abs(predicted)


FREE_ADF = """
[beam]
length = 0.2616
width = 0.0127
thickness = 0.002286
youngs_modulus = 7.1e10
density = 2700.0

[mesh]
elements = 8

[[patches]]
start = 0.0
length = 0.0654

[patches.viscoelastic]
thickness = 0.002
density = 1200.0
g_inf = 5.0e6
poisson_ratio = 0.45
model = "adf"
adf = [ { delta = 3.0, omega = 1.0e3 }, { delta = 2.0, omega = 2.0e4 } ]
"""
FREE_AND_ACLD = FREE_ADF + _PATCH.format(start=0.1308, terms=ADF_TERMS)


@pytest.mark.parametrize("text", [FREE_ADF, FREE_AND_ACLD], ids=["free", "free+acld"])
def test_free_adf_layer_modes_solve_the_nonlinear_eigenproblem(text):
    """A free layer goes through the same interface: its K_f per unit shear modulus takes
    G*(s) of its model, ADF here (E*(s) = 2 (1 + nu) G*(s)); Newton on det T(s) with the
    closed-form ADF modulus, as for a constrained layer."""
    model = acld.build_model(loads_config(text))
    assert model.structure.mesh.config.patches[0].free
    assert model.first_order.size == sum(2 * r for r in model.dissipation_ranks)
    modes = acld.full_modes(model).first(4)
    st = model.structure
    w2 = sla.eigh(model.static_physical_stiffness().toarray(), st.mass.toarray(),
                  eigvals_only=True)[:4]
    exact = np.array([nonlinear_eigenvalue(st, st.viscoelastic, 1j * np.sqrt(w)) for w in w2])
    exact = exact[np.argsort(np.abs(exact))]
    # As for the constrained layers: refined dense eigenvalues against Newton, 1e-11
    # (measured 6e-14 and 3e-14).
    assert np.allclose(modes.eigenvalues, exact, rtol=1e-11, atol=0)
    assert np.all(modes.damping_ratios > 0)


def test_stiffness_form_of_adf_layers_equals_the_assembled_one():
    """acld.model.energy (every eigenvalue's refinement) takes the ADF factors through the
    interface: phi^T K phi and K phi element by element equal the assembled products, on
    a beam with a free and a constrained ADF layer."""
    from acld.model.energy import ElementStiffness, stiffness_form

    model = acld.build_model(loads_config(FREE_AND_ACLD))
    phi = np.random.default_rng(3).normal(size=(model.n_total, 3))
    product = model.stiffness @ phi
    # Sums of O(1e6) terms reordered: 1e-9 relative.
    np.testing.assert_allclose(stiffness_form(model, phi), np.einsum("ik,ik->k", phi, product),
                               rtol=1e-9)
    np.testing.assert_allclose(ElementStiffness(model).apply(phi), product, rtol=1e-9,
                               atol=1e-9 * abs(product).max())


@pytest.mark.parametrize("text", [ONE_PATCH, TWO_PATCH], ids=["one-patch", "two-patch"])
def test_acld_lqr_on_an_adf_beam_text_and_json(text, tmp_path, capsys):
    """The gain closes the reduced loop where the JSON says (eig(A_r - B_r K) computed
    here from the reduced model) and the full-loop check runs on the 2 n - n_f states."""
    path = tmp_path / "adf.toml"
    path.write_text(text)
    assert main(["lqr", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    red = acld.reduce_model(loads_config(text), n_modes=4)
    gain = np.array(out["gain_v_per_state"])
    b = red.reduced.b[:, red.reduced.voltage_columns]
    lam = np.linalg.eigvals(red.reduced.a - b @ gain)
    lam = lam[lam.imag > 0]
    # Eigenvalues of the same 8 x 8 matrix by two LAPACK calls: 1e-9.
    assert np.allclose(np.sort(np.abs(lam)) / (2 * np.pi), sorted(out["closed_loop_frequencies_hz"]),
                       rtol=1e-9)
    assert out["full_model_stable"] and "full ADF" in out["full_model_summary"]
    n_states = 2 * red.full.n_total - red.full.first_order.size
    assert f"({n_states} states)" in out["full_model_summary"]
    assert out["closed_loop_damping_ratios"][0] > out["open_loop_damping_ratios"][0]
    assert main(["lqr", str(path)]) == 0
    assert "mode 1:" in capsys.readouterr().out


@pytest.mark.parametrize("text", [ONE_PATCH, TWO_PATCH], ids=["one-patch", "two-patch"])
def test_acld_control_lqg_on_an_adf_beam_text_and_json(text, tmp_path, capsys):
    path, out_path = tmp_path / "adf.toml", tmp_path / "c.npz"
    path.write_text(text)
    assert main(["control", str(path), "--law", "lqg", "--output", str(out_path),
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    model = acld.build_model(loads_config(text))
    # The loop is closed on the full state space: 2 n - n_f plant states, the controller's.
    n_states = 2 * model.n_total - model.first_order.size + out["n_controller_states"]
    assert out["stable"] and out["full_model_stable"] and out_path.exists()
    assert f"({n_states} states)" in out["full_model_summary"]
    assert "full ADF" in out["full_model_summary"]
    out_path.unlink()
    assert main(["control", str(path), "--law", "lqg", "--output", str(out_path)]) == 0
    assert "loop closed on the full ADF" in capsys.readouterr().out and out_path.exists()
