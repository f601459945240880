"""The stages chained: configuration -> full GHM model -> condensed -> reduced modal model."""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass

import numpy as np

from .assemble import assemble
from .condense import CondensedModel, condense_dissipation_coordinates
from .config import BeamConfig
from .errors import ModelError
from .ghm import GHMModel, build_ghm
from .mesh import build_mesh
from .modal import ModalResult, modal_analysis
from .models import ReducedModel, StateSpaceModel
from .statespace import condensed_state_space, full_state_space
from .truncate import REFERENCE_DISPLACEMENT_M, REFERENCE_VOLTAGE_V, modal_truncation

CORRECTIONS = ("none", "static", "creep")


def build_model(config: BeamConfig, backend: str | None = None) -> GHMModel:
    """Mesh, assemble and GHM-augment a configuration.

    Parameters
    ----------
    config : BeamConfig
    backend : {"numpy", "c"}, optional
        Element kernel backend; default C when built, else NumPy.

    Returns
    -------
    GHMModel
    """
    return build_ghm(assemble(build_mesh(config), backend=backend), backend=backend)


def full_modes(model: GHMModel) -> ModalResult:
    """Modes of the full GHM model (physical and dissipation coordinates)."""
    return modal_analysis(model.mass, model.damping, model.stiffness)


@dataclass(frozen=True)
class Reduction:
    """Everything one reduction produced, stage by stage.

    Attributes
    ----------
    full : GHMModel
    full_modes : ModalResult
    condensed : CondensedModel
    state_space : StateSpaceModel
        Of the condensed model.
    reduced : ReducedModel
    """

    full: GHMModel
    full_modes: ModalResult
    condensed: CondensedModel
    state_space: StateSpaceModel
    reduced: ReducedModel


def reduce_model(config: BeamConfig, n_modes: int = 4, normalisation: str = "reference",
                 correction: str = "none", tol: float = 5e-5, max_iterations: int = 300,
                 backend: str | None = None) -> Reduction:
    """Full GHM model -> dynamic condensation -> complex modal truncation.

    Parameters
    ----------
    config : BeamConfig
    n_modes : int
        Oscillatory modes to retain.
    normalisation : {"reference", "unit"}
        Modal state normalisation (``acld.truncate``).
    correction : {"none", "static", "creep"}
        ``"none"``: pure truncation (the paper's method); ``"static"``: ``D`` matches the
        full model's DC gain; ``"creep"``: also retain the slow creep modes.
    tol, max_iterations : float, int
        Condensation tolerance on the retained modes and its iteration limit.
    backend : {"numpy", "c"}, optional

    Returns
    -------
    Reduction
    """
    if correction not in CORRECTIONS:
        raise ModelError(f"correction: unknown {correction!r} "
                         f"(choose from {', '.join(CORRECTIONS)})")
    full = build_model(config, backend=backend)
    modes = full_modes(full)
    condensed = condense_dissipation_coordinates(full, n_modes=n_modes, tol=tol,
                                                 max_iterations=max_iterations,
                                                 reference=modes)
    ss = condensed_state_space(condensed)
    dc = full_state_space(full).dc_gain() if correction != "none" else None
    reduced = modal_truncation(ss, n_modes, normalisation=normalisation,
                               static_correction=correction != "none",
                               creep_modes=correction == "creep", dc_gain=dc)
    meta = {
        "config_source": config.source,
        "config": _plain(asdict(config)),
        "n_modes": int(n_modes),
        "normalisation": normalisation,
        "correction": correction,
        "reference_displacement_m": REFERENCE_DISPLACEMENT_M,
        "reference_voltage_v": REFERENCE_VOLTAGE_V,
        "condensation": {
            "iterations": condensed.iterations, "tol": tol,
            "frequency_error": condensed.frequency_error,
            "damping_error": condensed.damping_error,
            "guyan_frequency_error": condensed.guyan.frequency_error,
            "guyan_damping_error": condensed.guyan.damping_error,
        },
        "full_model": {"n_physical": full.n_physical, "n_dissipation": full.n_dissipation,
                       "frequencies_hz": modes.frequencies_hz[:n_modes].tolist(),
                       "damping_ratios": modes.damping_ratios[:n_modes].tolist()},
    }
    reduced = dataclasses.replace(
        reduced, metadata=meta,
        voltage_ratings_v=tuple(p.piezo.voltage_rating_v for p in config.patches))
    return Reduction(full, modes, condensed, ss, reduced)


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
