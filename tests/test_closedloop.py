"""The loop closed on the model the design did not see: poles, spillover, second routes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import acld
from acld.control.closedloop import (MARGINAL_TOLERANCE, check_output_feedback,
                                     check_state_feedback, feedback_matrix, pole_pairs)
from acld.control.lqr import design_lqr
from acld.control.lqg import design_lqg
from acld.io.controller import load_controller, save_controller


@pytest.fixture(scope="module")
def s1_reduction():
    return acld.reduce_model(acld.paper_config("structure1"))


def root_patch_beam(elements: int = 32):
    """Structure 1's materials, treated at the root, on a finer mesh (not in the paper)."""
    s1 = acld.paper_config("structure1")
    return dataclasses.replace(s1, elements=elements,
                               patches=(dataclasses.replace(s1.patches[0], start=0.0),))


def two_patch_config():
    """Structure 1's patch plus a second one on elements 7-8 (not in the paper)."""
    s1 = acld.paper_config("structure1")
    return dataclasses.replace(s1, patches=(s1.patches[0],
                                            dataclasses.replace(s1.patches[0], start=0.1962)))


def complex_poles(pairs: np.ndarray) -> np.ndarray:
    return pairs[:, 0] + 1j * pairs[:, 1]


def assert_same_poles(got: np.ndarray, expected: np.ndarray, rel: float) -> None:
    """Every pole of each set has a partner in the other within ``rel * |pole|``."""
    assert got.size == expected.size
    for z in expected:
        assert np.min(np.abs(got - z)) <= rel * max(abs(z), 1.0), z
    for z in got:
        assert np.min(np.abs(expected - z)) <= rel * max(abs(z), 1.0), z


def ghm_output_feedback_matrix(full: acld.GHMModel, ctrl) -> np.ndarray:
    """Second route: the closed loop written from the GHM matrices (state [X; X'; xc]),
    not through acld.reduce.statespace or acld.control.closedloop."""
    m, d, k = (x.toarray() for x in (full.mass, full.damping, full.stiffness))
    n = m.shape[0]
    minv = np.linalg.inv(m)
    tip = full.tip_dof
    sense = np.zeros((1, 2 * n))  # y from [X; X']
    sense[0, tip if ctrl.sensor == "tip_displacement" else n + tip] = 1.0
    drive = np.vstack([np.zeros((n, full.piezo_force.shape[1])), minv @ full.piezo_force])
    plant = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ d]])
    return np.block([[plant + drive @ ctrl.d @ sense, drive @ ctrl.c],
                     [ctrl.b @ sense, ctrl.a]])


@pytest.mark.parametrize("config", ["structure1", "two_patch"])
def test_state_feedback_poles_are_the_reduced_loop_plus_the_untouched_modes(config):
    # A modal filter made of the source model's left eigenvectors sees no truncated
    # mode, so the loop is block triangular in modal coordinates: its poles are those of
    # A_r - B_r K plus the source model's open-loop poles that were not retained.
    cfg = acld.paper_config("structure1") if config == "structure1" else two_patch_config()
    red = acld.reduce_model(cfg)
    model = red.reduced
    k, _, e = design_lqr(model, np.ones(model.n_states), 0.01)
    check = check_state_feedback(red, k)
    open_loop = list(np.linalg.eigvals(red.state_space.a))
    for z in np.concatenate([model.eigenvalues, model.eigenvalues.conj()]):
        open_loop.pop(int(np.argmin(np.abs(np.array(open_loop) - z))))
    predicted = np.concatenate([e, open_loop])
    predicted = predicted[predicted.imag >= 0]
    predicted = predicted[np.abs(predicted) <= check.cutoff_rad_s]
    assert_same_poles(complex_poles(check.poles), predicted, rel=1e-7)  # measured 2e-8
    # Direct construction of the loop on the source state: A - B_v K modal_filter.
    ss = red.state_space
    direct = np.linalg.eigvals(ss.a - ss.b[:, :model.n_voltages] @ k @ model.modal_filter)
    assert check.max_real_part == pytest.approx(direct.real.max(), rel=1e-6)
    assert check.stable and not check.spillover_unstable
    assert check.cutoff_rad_s == pytest.approx(2 * np.abs(model.eigenvalues).max())


def test_reduced_and_full_loop_poles_agree_for_structure1(s1_reduction):
    # Measured: Q = I, R = 0.01 on structure 1 moves the reduced loop's poles by at most
    # 2e-8 (relative) through the modal filter, and by 2.4% through a displacement
    # sensor (default noises), closed on the full GHM model.
    model = s1_reduction.reduced
    k, _, _ = design_lqr(model, np.ones(8), 0.01)
    for check, rel in ((check_state_feedback(s1_reduction, k), 1e-7),
                       (check_output_feedback(
                           s1_reduction, design_lqg(model, np.ones(8), 0.01, rolloff=None)),
                        0.05)):
        full = complex_poles(check.poles)
        for z in complex_poles(check.reduced_poles):
            assert np.min(np.abs(full - z)) <= rel * abs(z)
        assert check.stable
        # docs/paper-notes.md: about 3.4% first-mode damping for Q = I, R = 0.01 (open loop 0.25%).
        table = check.reduced_vs_full()
        assert table["full_damping_ratio"][0] == pytest.approx(0.034, abs=0.001)
        assert table["full_frequency_hz"][0] == pytest.approx(
            table["reduced_frequency_hz"][0], rel=rel)


def test_exported_controller_on_the_full_model_reproduces_the_poles(s1_reduction, tmp_path):
    ctrl = design_lqg(s1_reduction.reduced, np.ones(8), 0.01, sensor="tip_displacement",
                      rolloff=None)
    check = check_output_feedback(s1_reduction, ctrl)
    loaded = load_controller(save_controller(ctrl, tmp_path / "c.npz"))
    lam = np.linalg.eigvals(ghm_output_feedback_matrix(s1_reduction.full, loaded))
    lam = lam[(lam.imag >= 0) & ((np.abs(lam) <= check.cutoff_rad_s) | (lam.real >= 0))]
    assert_same_poles(complex_poles(check.poles), lam, rel=5e-10)  # measured 5e-11
    assert check.n_states == 2 * s1_reduction.full.n_total + 8


def test_spillover_destabilising_design_is_reported(tmp_path):
    # Two retained modes (28 and 172 Hz) of a 32-element root-patch beam and a fast
    # estimator (R = 1e-4, default noises): stable on the 2-mode model, while the
    # truncated third mode (about 870 Hz) grows at about 10 1/s on the full model.
    red = acld.reduce_model(root_patch_beam(), n_modes=2)
    ctrl = design_lqg(red.reduced, np.ones(4), 1e-4, sensor="tip_displacement", rolloff=None)
    check = check_output_feedback(red, ctrl)
    assert check.reduced_stable and not check.stable and check.spillover_unstable
    assert "UNSTABLE by spillover" in check.summary
    # Second route: the GHM matrices and the exported controller.
    loaded = load_controller(save_controller(ctrl, tmp_path / "c.npz"))
    lam = np.linalg.eigvals(ghm_output_feedback_matrix(red.full, loaded))
    assert lam.real.max() > 1.0
    assert check.max_real_part == pytest.approx(lam.real.max(), rel=1e-8)  # measured <= 2e-9
    worst = lam[np.argmax(lam.real)]
    assert abs(worst.imag) == pytest.approx(check.worst_pole[1], rel=1e-9)
    assert abs(worst) > 2 * np.abs(red.reduced.eigenvalues).max()  # a truncated mode
    unstable = complex_poles(check.poles)
    assert np.min(np.abs(unstable - (worst.real + 1j * abs(worst.imag)))) <= 1e-6 * abs(worst)

    # The same beam with a slow estimator (a noisy sensor) stays stable.
    calm = design_lqg(red.reduced, np.ones(4), 1e-4, sensor_noise=1e-2, rolloff=None)
    assert check_output_feedback(red, calm).stable
    # And so does the default design (roll-off filter at 1.5 x the second mode), with the
    # fast estimator: its eigenvalues, taken here from the GHM matrices directly.
    robust = design_lqg(red.reduced, np.ones(4), 1e-4, sensor="tip_displacement")
    lam = np.linalg.eigvals(ghm_output_feedback_matrix(red.full, robust))
    # (Its highest truncated mode, 3.0e6 rad/s, is undamped to rounding: real part
    # -1.2e-10 or 0.0 by the BLAS threads and the Riccati solver, against eps ||M|| = 0.3
    # 1/s; as in check_output_feedback, a pole within the marginal band is undamped.)
    assert np.all(lam.real <= MARGINAL_TOLERANCE * np.abs(lam))
    assert check_output_feedback(red, robust).stable


def test_pole_pairs():
    lam = np.array([-1 + 5j, -1 - 5j, -3.0, -0.5 + 1j, -0.5 - 1j, 0.2 + 900j, 0.2 - 900j,
                    -2 + 800j, -2 - 800j])
    pairs = pole_pairs(lam, cutoff_rad_s=10.0)
    assert pairs.tolist() == [[-0.5, 1.0], [-3.0, 0.0], [-1.0, 5.0], [0.2, 900.0]]


def test_bad_shapes_are_reported(s1_reduction):
    with pytest.raises(acld.ModelError, match=r"gain: must have shape \(1, 8\)"):
        check_state_feedback(s1_reduction, np.ones((1, 6)))
    with pytest.raises(acld.ModelError, match="plant C: must have shape"):
        feedback_matrix(np.eye(2), np.ones((2, 1)), np.ones((1, 3)), np.zeros((1, 1)),
                        np.eye(1), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)))
    two = acld.reduce_model(two_patch_config())
    ctrl = design_lqg(s1_reduction.reduced, np.ones(8), 0.01, rolloff=None)
    with pytest.raises(acld.ModelError, match="drives 1 voltages but the plant has 2"):
        check_output_feedback(two, ctrl)


def test_algebraic_loop_is_a_numerical_error():
    with pytest.raises(acld.NumericalError, match="algebraic loop"):
        feedback_matrix(-np.eye(1), np.ones((1, 1)), np.ones((1, 1)), np.ones((1, 1)),
                        np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)))
