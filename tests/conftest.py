"""Shared fixtures: the paper's beams and an independent element integrator."""

from __future__ import annotations

import numpy as np
import pytest

import acld


@pytest.fixture(scope="session")
def paper_models():
    """Full GHM models of the paper's three structures (Table 1 data)."""
    return {name: acld.build_model(acld.paper_config(name))
            for name in ("structure1", "structure2", "structure3")}


def random_treated_params(n: int, seed: int = 0) -> np.ndarray:
    """Element parameters spread over a decade around Table 1, in TREATED_PARAMETERS order."""
    rng = np.random.default_rng(seed)
    base = np.array([0.0327, 0.0127, 0.002286, 7.1e10, 2700.0, 0.0127, 0.00025, 1250.0,
                     0.0127, 0.000762, 7.4e10, 7600.0, -1.75e-10])
    return base * rng.uniform(0.3, 3.0, size=(n, base.size))
