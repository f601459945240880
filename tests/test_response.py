"""The full model's frequency response by banded LU (acld.control.response).

Reference: the same pencil ``K - w^2 M + i w D`` densified and solved by ``numpy.linalg``
in the test, and the first-order state space's ``C (i w I - A)^-1 B + D`` (a different
formulation of the same model).
"""

from __future__ import annotations

import numpy as np
import pytest

import acld
from acld.control.response import PencilSolver, plant_frequency_response
from acld.reduce.statespace import frequency_response, full_state_space
from tests.beams import TWO_PATCH_TOML


@pytest.mark.parametrize("name", ["structure1", "two_patches"])
def test_banded_solve_equals_a_dense_solve(name):
    config = (acld.paper_config(name) if name != "two_patches"
              else acld.loads_config(TWO_PATCH_TOML))
    full = acld.build_model(config)
    solver = PencilSolver(full.stiffness, full.mass, full.damping)
    lower, upper = solver.bands
    assert max(lower, upper) < full.n_total // 2  # a band, not the whole matrix
    k, m, d = (x.toarray() for x in (full.stiffness, full.mass, full.damping))
    f = np.asarray(full.piezo_force, dtype=complex)
    for w in (0.0, 171.0, 3.0e3, 2.0e5):
        pencil = k - w * w * m + 1j * w * d
        dense = np.linalg.solve(pencil, f)
        banded = solver.solve(w, f)
        # Both are backward stable: they differ by the pencil's condition number times
        # rounding, and each leaves a residual of a few ulps of ||pencil|| ||x||.
        scale = np.linalg.norm(pencil, 1) * np.abs(banded).max()
        assert np.abs(pencil @ banded - f).max() <= 1e-12 * scale
        cond = np.linalg.cond(pencil, 1)
        assert np.abs(banded - dense).max() <= 1e-13 * cond * np.abs(dense).max()


def test_plant_response_equals_the_first_order_model():
    """Tip velocity per volt from the pencil against C (i w I - A)^-1 B + D of the
    first-order model (acld.reduce.statespace), which never forms the pencil."""
    full = acld.build_model(acld.loads_config(TWO_PATCH_TOML))
    plant = full_state_space(full, outputs="tip_velocity,charge")
    rows = [plant.output_row("tip_velocity"), plant.output_row("charge_1")]
    omega = np.array([50.0, 171.0, 900.0, 4.0e4])
    ours = plant_frequency_response(full, plant, rows, omega)
    vc = plant.voltage_columns
    ref = frequency_response(plant.a, plant.b[:, vc], plant.c[rows], plant.d[rows][:, vc],
                             omega / (2 * np.pi))
    # Relative to each output's size: the two routes round differently near resonances.
    for i in range(len(rows)):
        assert np.abs(ours[:, i] - ref[:, i]).max() <= 1e-7 * np.abs(ref[:, i]).max()
