"""PPF from the patches' charge (issue 14, item 2): the NI condition and loops closed here.

References: the Routh-Hurwitz conditions of a one-DOF collocated system under PPF
(closed form), and the full GHM model's first-order form and charge rows written in the
test, closed with the controller's matrices by hand.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import acld
from acld.control.closedloop import check_output_feedback
from acld.control.ppf import (DEFAULT_MARGIN, design_ppf, filter_state_space, ni_lambda_max,
                              static_charge_gain)
from acld.errors import ModelError
from tests.beams import TWO_PATCH_TOML


def _routh_stable(coefficients) -> bool:
    """Routh-Hurwitz for a quartic a4 s^4 + a3 s^3 + a2 s^2 + a1 s + a0."""
    a4, a3, a2, a1, a0 = coefficients
    b1 = a3 * a2 - a4 * a1
    return bool(min(coefficients) > 0 and b1 > 0 and b1 * a1 - a3 * a3 * a0 > 0)


@pytest.mark.parametrize("factor", [0.5, 0.99, 1.01, 2.0])
def test_ni_condition_on_a_one_dof_collocated_system(factor):
    """m x'' + c x' + k x = f v, q = f x; v = g w^2 / (s^2 + 2 z w s + w^2) q.
    lambda_max(G(0) K(0)) = g f^2 / k, and the loop is stable exactly when it is < 1:
    the characteristic quartic (m s^2 + c s + k)(s^2 + 2 z w s + w^2) - g f^2 w^2 has
    a0 = w^2 (k - g f^2) and Routh's other conditions hold for any g here."""
    m, c, k, f = 0.3, 0.8, 4.0e4, 2.0e-3
    w, z = 1.1 * np.sqrt(k / m), 0.2
    g = factor * k / f**2
    assert ni_lambda_max([[f * f / k]], [[g]]) == pytest.approx(factor, rel=1e-12)
    quartic = np.polymul([m, c, k], [1.0, 2 * z * w, w * w])
    quartic[-1] -= g * f * f * w * w
    a, b, cc, d = filter_state_space([w], [z], np.array([[g]]))
    plant = np.array([[0.0, 1.0], [-k / m, -c / m]])
    loop = np.block([[plant, np.array([[0.0], [f / m]]) @ cc],
                     [b @ np.array([[f, 0.0]]), a]])
    poles_stable = bool(np.max(np.linalg.eigvals(loop).real) < 0)
    assert poles_stable == _routh_stable(quartic) == (factor < 1)
    # The filter realisation is the transfer function written above: K(0) = g.
    assert (d - cc @ np.linalg.solve(a, b))[0, 0] == pytest.approx(g, rel=1e-12)


def _scaled(config, factor):
    patches = tuple(dataclasses.replace(p, viscoelastic=dataclasses.replace(
        p.viscoelastic, g_inf=p.viscoelastic.g_inf * factor)) for p in config.patches)
    return dataclasses.replace(config, patches=patches)


def _closed_loop_by_hand(model, controller):
    """Y = [X'; X], A = [[-M^-1 D, -M^-1 K], [I, 0]], q = Q X, v = C xc (D = 0)."""
    m_inv = np.linalg.inv(model.mass.toarray())
    n = model.n_total
    a = np.block([[-m_inv @ model.damping.toarray(), -m_inv @ model.stiffness.toarray()],
                  [np.eye(n), np.zeros((n, n))]])
    b = np.vstack([m_inv @ model.piezo_force, np.zeros((n, model.piezo_force.shape[1]))])
    q = np.zeros((model.piezo_force.shape[1], 2 * n))
    q[:, n:n + model.n_physical] = model.structure.piezo_charge
    assert not np.any(controller.d)
    return np.block([[a, b @ controller.c], [controller.b @ q, controller.a]])


def _first_mode(poles, first):
    """Smallest damping ratio of the poles within 30% of the open loop's first |lambda|
    (the mode and the filter tuned to it)."""
    near = poles[(poles.imag > 0) & (np.abs(np.abs(poles) - abs(first)) <= 0.3 * abs(first))]
    return float(np.min(-near.real / np.abs(near)))


CASES = {"structure1": lambda: acld.paper_config("structure1"),
         "two_patches": lambda: acld.loads_config(TWO_PATCH_TOML)}


@pytest.mark.parametrize("name", sorted(CASES))
def test_ppf_loop_closed_here_is_stable_and_damps_the_first_mode(name):
    """The default design (tuned for the worst of 0.5x, 1x and 2x g_inf); closed by hand on
    the full GHM model at each: stable each time (the NI theorem: G(0) K(0) stays below
    1), and the first-mode damping at least 1.5x that model's own open loop's (issue 14's
    target, here at every modulus)."""
    config = CASES[name]()
    reduction = acld.reduce_model(config, 4, outputs="charge")
    ctrl = design_ppf(reduction)
    assert ctrl.input_units == ("C",) * len(config.patches)
    assert ctrl.output_units == ("V",) * len(config.patches)
    meta = ctrl.metadata
    assert meta["law"] == "ppf" and meta["target_modes"] == [1]
    # The stated margin holds on the worst of 0.5x, 1x and 2x g_inf, exactly there.
    assert min(meta["ni_margin_at_vem_scales"].values()) == pytest.approx(DEFAULT_MARGIN,
                                                                        abs=1e-9)
    assert meta["ni_margin"] >= DEFAULT_MARGIN - 1e-9
    for factor in (1.0, 0.5, 2.0):
        model = acld.build_model(_scaled(config, factor))
        g0 = static_charge_gain(model)
        assert 1 - ni_lambda_max(g0, ctrl.static_gain) == pytest.approx(
            meta["ni_margin_at_vem_scales"][f"{factor:g}"], rel=1e-9)
        open_poles = np.linalg.eigvals(_closed_loop_by_hand(model, ctrl)[
            :2 * model.n_total, :2 * model.n_total])
        first = open_poles[(open_poles.imag > 0)][np.argmin(np.abs(
            open_poles[open_poles.imag > 0]))]
        poles = np.linalg.eigvals(_closed_loop_by_hand(model, ctrl))
        # Undamped axial modes of bare spans sit on the axis to rounding (1e-10 |lambda|).
        assert np.max(poles.real / np.abs(poles)) < 1e-10, factor
        assert _first_mode(poles, first) >= 1.5 * (-first.real / abs(first)), factor


def test_ppf_agrees_with_the_library_check_and_targets_two_modes():
    """check_output_feedback (the loop acld writes from) sees the same stable loop; with
    two targets there is one filter per patch and mode, and mode 2 gains damping too."""
    config = acld.loads_config(TWO_PATCH_TOML)
    reduction = acld.reduce_model(config, 4, outputs="charge,tip_velocity")
    ctrl = design_ppf(reduction, target_modes=(1, 2), margin=0.3)
    assert ctrl.n_states == 2 * 2 * 2
    assert min(ctrl.metadata["ni_margin_at_vem_scales"].values()) == pytest.approx(0.3,
                                                                                 abs=1e-9)
    check = check_output_feedback(reduction, ctrl)
    assert check.stable
    poles = check.poles[:, 0] + 1j * check.poles[:, 1]
    open_mode2 = reduction.reduced.eigenvalues[1]
    assert _first_mode(poles, open_mode2) > reduction.reduced.damping_ratios[1]


def test_ppf_refuses_bad_requests():
    reduction = acld.reduce_model(acld.paper_config("structure1"), 4)
    with pytest.raises(ModelError, match="must carry every patch's charge"):
        design_ppf(reduction)
    charged = acld.reduce_model(acld.paper_config("structure1"), 4, outputs="charge")
    with pytest.raises(ModelError, match="target_modes"):
        design_ppf(charged, target_modes=(5,))
    with pytest.raises(ModelError, match="margin"):
        design_ppf(charged, margin=1.0)


def test_ppf_reads_only_the_patches_own_charge():
    charged = acld.reduce_model(acld.loads_config(TWO_PATCH_TOML), 4, outputs="charge")
    assert design_ppf(charged, sensors=("charge_0", "charge_1")).sensors == (
        "charge_0", "charge_1")
    with pytest.raises(ModelError, match="each patch's own charge"):
        design_ppf(charged, sensors=("tip_velocity",))


def test_nominal_tuning_is_sharper_and_detunes_at_2x():
    """robust=False tunes the filter to the nominal model alone: on structure 1 it damps
    the nominal first mode more than the default (tuned for the worst scale) and the 2x
    model's less, both closed by hand (the trade the default makes)."""
    config = acld.paper_config("structure1")
    reduction = acld.reduce_model(config, 2, outputs="charge")
    sharp, default = design_ppf(reduction, robust=False), design_ppf(reduction)
    assert sharp.metadata["tuned_over_vem_scales"] is False
    assert default.metadata["tuned_over_vem_scales"] is True
    ratios = {}
    for factor in (1.0, 2.0):
        model = acld.build_model(_scaled(config, factor))
        for name, ctrl in (("sharp", sharp), ("default", default)):
            loop = _closed_loop_by_hand(model, ctrl)
            open_poles = np.linalg.eigvals(loop[:2 * model.n_total, :2 * model.n_total])
            upper = open_poles[open_poles.imag > 0]
            first = upper[np.argmin(np.abs(upper))]
            poles = np.linalg.eigvals(loop)
            assert np.max(poles.real / np.abs(poles)) < 1e-10
            ratios[name, factor] = _first_mode(poles, first) / (-first.real / abs(first))
    assert ratios["sharp", 1.0] > ratios["default", 1.0]
    assert ratios["sharp", 2.0] < ratios["default", 2.0]


def test_a_passive_patch_has_no_charge_and_ppf_uses_the_active_one():
    """Patch 0 passive (steel constraining layer), patch 1 piezo: one charge, charge_1,
    and the PPF loop reads it and drives voltage patch 1; charge_0 is refused (patches
    are numbered from 0 in charges and voltages alike, README)."""
    first = TWO_PATCH_TOML.index("[patches.piezo]")
    end = TWO_PATCH_TOML.index("d31 = -1.75e-10", first) + len("d31 = -1.75e-10")
    passive = (TWO_PATCH_TOML[:first] + "[patches.constraint]\nthickness = 0.0005\n"
               "youngs_modulus = 2.0e11\ndensity = 7850.0" + TWO_PATCH_TOML[end:])
    config = acld.loads_config(passive)
    reduction = acld.reduce_model(config, 4, outputs="charge")
    assert reduction.reduced.output_names == ("charge_1 (C)",)
    with pytest.raises(ModelError, match="patch 0 is passive"):
        acld.reduce_model(config, 4, outputs="charge_0")
    ctrl = design_ppf(reduction)
    assert ctrl.sensors == ("charge_1",) and ctrl.output_names == ("voltage patch 1 (V)",)
    assert check_output_feedback(reduction, ctrl).stable


def test_ppf_disk_margin_is_python_controls_and_one_sided():
    """Structure 1's PPF loop: the disk margin against python-control's ``disk_margins`` on
    ``L = -K G`` built here from the GHM matrices (v = K y is positive feedback), and why
    it is small: the balanced disk is symmetric, the NI guarantee is not. A gain below
    1 / lambda_max(G(0) K(0)) or any phase lag keeps the loop stable, a phase lead of
    twice the disk's phase margin where the disk is smallest does not (eigenvalues of the
    loop assembled here)."""
    control = pytest.importorskip("control")
    from acld.control.laws import design
    from acld.control.verify import verify_controller

    config = acld.paper_config("structure1")
    red = acld.reduce_model(config, n_modes=4, outputs="charge")
    ctrl = design("ppf", red, ("charge",), {})
    dm = verify_controller(red, ctrl, config, vem_scales=()).disk_margins
    full = red.full
    m, d, k = (x.toarray() for x in (full.mass, full.damping, full.stiffness))
    n = m.shape[0]
    minv = np.linalg.inv(m)
    f = full.piezo_force[:, :1]
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ d]])
    b = np.vstack([np.zeros((n, 1)), minv @ f])
    c = np.hstack([f.T, np.zeros((1, n))])  # charge = f^T X (reciprocity, codegen)
    # Velocities in units of 1e4 rad/s x m: python-control evaluates L = -K G through the
    # series state space, where the raw realisation's rounding moved alpha by 0.5%.
    t = np.r_[np.ones(n), 1e4 * np.ones(n)]
    plant = control.ss(a * t[None, :] / t[:, None], b / t[:, None], c * t[None, :], 0)
    gain = control.ss(ctrl.a, ctrl.b, ctrl.c, ctrl.d)
    w0 = dm.frequency_rad_s
    w = np.concatenate([np.logspace(0, 5, 2000), w0 * (1 + np.linspace(-2e-3, 2e-3, 801))])
    w.sort()
    ref = control.disk_margins(-gain * plant, w, skew=0.0)
    # Ours is refined by Brent's method, the reference's grid is 5e-6 w0 apart near w0;
    # what is left is the realisation's rounding near -1 (measured 1.7e-4 relative).
    assert dm.disk_margin == pytest.approx(ref[0], rel=1e-3)
    assert dm.phase_margin_deg == pytest.approx(ref[2], rel=1e-3)
    # The other sign is another loop, with another margin: the convention matters.
    assert abs(control.disk_margins(gain * plant, w, skew=0.0)[0] / ref[0] - 1) > 0.1

    def stable(controller) -> bool:
        kc = control.ss(controller)
        loop = np.block([[a + b @ kc.D @ c, b @ kc.C], [kc.B @ c, kc.A]])
        lam = np.linalg.eigvals(loop)
        return bool(lam.real.max() <= 1e-10 * np.abs(lam).max())

    lam0 = (c @ np.linalg.solve(-a, b)).item() * np.asarray(gain.dcgain()).item()  # G(0) K(0)
    assert 0 < lam0 < 1 and dm.gain_margin_db < 20 * np.log10(1 / lam0) / 10
    assert stable(0.99 / lam0 * gain) and not stable(1.01 / lam0 * gain)

    def lead(degrees):  # unit DC gain, the largest phase lead `degrees` at w0
        r = (1 + np.sin(np.radians(degrees))) / (1 - np.sin(np.radians(degrees)))
        return control.tf([1 / (w0 / np.sqrt(r)), 1], [1 / (w0 * np.sqrt(r)), 1])

    assert not stable(control.series(gain, lead(2 * dm.phase_margin_deg)))
    assert stable(control.series(gain, 1 / lead(5.0)))  # a 5 degree lag
