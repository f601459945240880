"""The stages chained: configuration -> full GHM model -> its modes -> reduced modal model.

Two reduction routes (``method``):

``"modal"`` (default)
    Truncate the full GHM model's own complex modes (:mod:`acld.modes.spectrum`, dense or
    sparse): the retained modes are the full model's, on any beam.
``"condensation"``
    The paper's route: iterative dynamic condensation of the dissipation coordinates
    (Eqs. 24-28), then truncation of the condensed model. It converges slowly or not at
    all on multi-term GHM layers and on patches at the root (:mod:`acld.reduce.condense`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass
from functools import cached_property

import numpy as np

from acld.model.assemble import assemble
from acld.checks import one_of
from acld.reduce.condense import (DEFAULT_MAX_ITERATIONS, DEFAULT_TOLERANCE, CondensedModel,
                       condense_dissipation_coordinates)
from acld.model.config import BeamConfig
from acld.errors import NumericalError
from acld.model.energy import ElementStiffness, rounding_estimate
from acld.model.ghm import GHMModel, build_ghm
from acld.model.mesh import build_mesh
from acld.modes.modal import ModalResult
from acld.reduce.models import ReducedModel, StateSpaceModel
from acld.modes.shiftinvert import undamped_guesses
from acld.modes.spectrum import ModeSet, lowest_modes
from acld.reduce.statespace import condensed_state_space, full_state_space
from acld.reduce.truncate import (REFERENCE_DISPLACEMENT_M, REFERENCE_VOLTAGE_V, modal_truncation,
                       static_output_gain, full_model_inputs, truncate_modes)
from acld.reduce.outputs import build_outputs, select, split_spec

CORRECTIONS = ("none", "static", "creep")
#: Largest :func:`acld.model.energy.rounding_estimate` accepted before a modal solve.
#: Measured: fully treated two-term beam 0.64 at 8000 elements and 2.7 at 11500 (both
#: right, h^2-consistent with the coarser meshes); bare beam 2.9 at 8600 (right to 2e-15
#: against Euler-Bernoulli), 11 at 12000 and 35 at 16000 (mode 1 not recovered: refused
#: by the Sturm count after the work); treated 25 at 20000.
MAX_ROUNDING = 3.0
#: The shifts of a finer mesh are placed from the same beam on this many elements.
ESTIMATE_ELEMENTS = 256
REDUCTIONS = ("modal", "condensation")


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


def model_modes(model: GHMModel, n_modes: int | None = None, method: str = "auto",
                keep_internal: bool = False, creep: bool = False) -> ModeSet:
    """The full model's lowest modes with eigenvectors (:func:`acld.modes.spectrum.lowest_modes`).

    Parameters
    ----------
    model : GHMModel
    n_modes : int, optional
        Structural modes wanted (required above the dense size limit).
    method : {"auto", "dense", "sparse"}
    keep_internal : bool
        Count GHM-internal oscillatory modes among the retained ones.
    creep : bool
        Look for the slow creep modes too (the sparse route shifts near each term's slow
        internal pole).

    Returns
    -------
    ModeSet
    """
    rounding = _check_rounding(model)
    return lowest_modes(model.mass, model.damping, model.stiffness, model.n_physical,
                        n_modes=n_modes, method=method, keep_internal=keep_internal,
                        static_stiffness=model.static_physical_stiffness,
                        creep_shifts=model.creep_shifts() if creep else (),
                        element_stiffness=ElementStiffness(model, model.backend),
                        estimates=lambda count: undamped_estimates(model, count),
                        rounding=rounding, rigid=model.rigid_vectors,
                        first_order=model.first_order)


def _check_rounding(model: GHMModel) -> float:
    """Refuse, before any solve, a mesh too fine for double precision
    (:func:`acld.model.energy.rounding_estimate` above :data:`MAX_ROUNDING`); return the
    estimate."""
    estimate = rounding_estimate(model)
    if estimate > MAX_ROUNDING:
        n = model.structure.mesh.n_elements
        most = int(n * (MAX_ROUNDING / estimate) ** 0.25)
        raise NumericalError(
            f"modes: {n} elements are too fine for double precision: the assembled "
            f"stiffness's rounding on the lowest mode is bounded by {estimate:.3g} of its "
            f"stiffness (limit {MAX_ROUNDING:g}, growing as elements^4), beyond what the "
            f"refinement corrects; use at most about {most} elements")
    return estimate


def undamped_estimates(model: GHMModel, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` lowest undamped frequencies (rad/s) at the static and at the
    high-frequency modulus, from the same beam on at most :data:`ESTIMATE_ELEMENTS`
    elements: a fine mesh's own assembled pencil is off by ``eps n^4`` on its lowest
    modes (tens of percent at 10,000 elements), a coarse one by its discretisation only
    (about 1e-5 at 256 elements).

    Parameters
    ----------
    model : GHMModel
    count : int

    Returns
    -------
    tuple of numpy.ndarray
        ``(lower, upper)``, ascending.
    """
    config = model.structure.mesh.config
    if model.structure.mesh.n_elements > ESTIMATE_ELEMENTS:
        config = dataclasses.replace(config, elements=min(config.elements, ESTIMATE_ELEMENTS),
                                     max_element_length=None)
        model = build_model(config, backend=model.backend)
    n, m = model.n_physical, model.structure.mass
    high = model.stiffness[:n, :n]
    constraint = np.asarray(m @ model.rigid_vectors[:n])
    return (undamped_guesses(m, model.static_physical_stiffness(), n, count, constraint),
            undamped_guesses(m, high, n, count, constraint))


def full_modes(model: GHMModel, n_modes: int | None = None, method: str = "auto",
               keep_internal: bool = False) -> ModalResult:
    """Frequencies and damping ratios of the full GHM model (physical and dissipation
    coordinates).

    Parameters
    ----------
    model : GHMModel
    n_modes : int, optional
        Structural modes wanted; default all (dense route only).
    method : {"auto", "dense", "sparse"}
    keep_internal : bool
        Count GHM-internal oscillatory modes as modes.

    Returns
    -------
    ModalResult
    """
    return model_modes(model, n_modes, method, keep_internal).as_result()


@dataclass(frozen=True)
class Reduction:
    """Everything one reduction produced, stage by stage.

    Attributes
    ----------
    full : GHMModel
    modes : ModeSet
        The full model's modes that the reduction was judged against (and, on the modal
        route, built from).
    condensed : CondensedModel or None
        The condensed model (``method="condensation"`` only).
    reduced : ReducedModel
    method : str
        ``"modal"`` or ``"condensation"``.
    """

    full: GHMModel
    modes: ModeSet
    condensed: CondensedModel | None
    reduced: ReducedModel
    method: str

    @property
    def full_modes(self) -> ModalResult:
        """The full model's modes as frequencies and damping ratios."""
        return self.modes.as_result()

    @cached_property
    def state_space(self) -> StateSpaceModel:
        """The first-order model the reduction was truncated from (``reduced.modal_filter``
        maps its state to the reduced states): the full GHM model on the modal route, the
        condensed model on the paper's. Dense: formed on first use."""
        if self.condensed is not None:
            return condensed_state_space(self.condensed)
        return full_state_space(self.full)


def reduce_model(config: BeamConfig, n_modes: int = 4, normalisation: str = "reference",
                 correction: str = "none", method: str = "modal",
                 tol: float = DEFAULT_TOLERANCE, max_iterations: int = DEFAULT_MAX_ITERATIONS,
                 keep_internal: bool = False, backend: str | None = None,
                 outputs=None) -> Reduction:
    """Full GHM model -> its modes -> complex modal truncation (or the paper's route).

    Parameters
    ----------
    config : BeamConfig
    n_modes : int
        Oscillatory modes to retain.
    normalisation : {"reference", "unit"}
        Modal state normalisation (``acld.reduce.truncate``).
    correction : {"none", "static", "creep"}
        ``"none"``: pure truncation (the paper's method); ``"static"``: ``D`` matches the
        full model's DC gain; ``"creep"``: also retain the slow creep modes.
    method : {"modal", "condensation"}
        Reduction route (module docstring).
    tol, max_iterations : float, int
        Condensation tolerance on the retained modes and its iteration limit
        (``"condensation"`` only).
    keep_internal : bool
        Retain GHM-internal oscillatory modes too (``"modal"`` only); by default they are
        skipped and listed in the metadata.
    backend : {"numpy", "c"}, optional
    outputs : str or sequence of str, optional
        The reduced model's outputs, e.g. ``"charge,tip_velocity"``
        (:mod:`acld.reduce.outputs`); default the tip displacement and velocity.

    Returns
    -------
    Reduction
    """
    one_of("correction", correction, CORRECTIONS)
    one_of("method", method, REDUCTIONS)
    split_spec(outputs)  # a bad spec fails before any work
    full = build_model(config, backend=backend)
    user = build_outputs(outputs, full.structure)
    modes = model_modes(full, n_modes, keep_internal=keep_internal,
                        creep=correction == "creep")
    retained = modes.first(n_modes)
    condensed = None
    if method == "modal":
        reduced = truncate_modes(full, modes, n_modes, normalisation=normalisation,
                                 static_correction=correction != "none",
                                 creep_modes=correction == "creep", outputs=user)
    else:
        condensed = condense_dissipation_coordinates(full, n_modes=n_modes, tol=tol,
                                                     max_iterations=max_iterations,
                                                     reference=modes.as_result())
        chosen = user.with_tip()
        dc = (static_output_gain(full, full_model_inputs(full), chosen)
              if correction != "none" else None)
        reduced = modal_truncation(condensed_state_space(condensed, outputs=chosen), n_modes,
                                   normalisation=normalisation,
                                   static_correction=correction != "none",
                                   creep_modes=correction == "creep", dc_gain=dc,
                                   targets=retained.eigenvalues,
                                   static_rows=chosen.displacement_like)
        reduced = select(reduced, range(2, len(chosen.outputs)), user)
    meta = _metadata(config, full, retained, condensed, method, n_modes, normalisation,
                     correction, tol, reduced)
    reduced = dataclasses.replace(
        reduced, metadata=meta,
        voltage_ratings_v=tuple(p.piezo.voltage_rating_v for p in config.patches
                                if p.active))
    return Reduction(full, modes, condensed, reduced, method)


def _metadata(config, full, retained: ModeSet, condensed, method, n_modes, normalisation,
              correction, tol, reduced) -> dict:
    ref = retained.as_result()
    meta = {
        "config_source": config.source,
        "config": _plain(asdict(config)),
        "n_modes": int(n_modes),
        "method": method,
        "normalisation": normalisation,
        "correction": correction,
        "reference_displacement_m": REFERENCE_DISPLACEMENT_M,
        "reference_voltage_v": REFERENCE_VOLTAGE_V,
        "outputs": list(reduced.output_names),
        "output_units": list(reduced.output_units),
        # Where the disturbance force acts and the "tip" outputs are taken (m).
        "load_position_m": config.load_x,
        "rigid_body_modes": list(full.rigid_body_names),
        "full_model": {"n_physical": full.n_physical, "n_dissipation": full.n_dissipation,
                       "solver": retained.solver,
                       "frequencies_hz": ref.frequencies_hz.tolist(),
                       "damping_ratios": ref.damping_ratios.tolist(),
                       "skipped_internal_modes": [
                           {"frequency_hz": float(abs(l) / 2 / np.pi),
                            "damping_ratio": float(-l.real / abs(l)),
                            "physical_share": float(s)}
                           for l, s in zip(retained.internal_eigenvalues,
                                           retained.internal_shares)]},
        "errors_against_full_model": {
            "frequency": _relative_error(reduced.frequencies_hz, ref.frequencies_hz),
            "damping": _relative_error(reduced.damping_ratios, ref.damping_ratios)},
    }
    if condensed is not None:
        meta["condensation"] = {
            "iterations": condensed.iterations, "tol": tol,
            "frequency_error": condensed.frequency_error,
            "damping_error": condensed.damping_error,
            "guyan_frequency_error": condensed.guyan.frequency_error,
            "guyan_damping_error": condensed.guyan.damping_error,
        }
    return meta


def _relative_error(ours: np.ndarray, reference: np.ndarray) -> float:
    scale = np.where(np.abs(reference) > 0, np.abs(reference), 1.0)
    return float(np.max(np.abs(ours - reference) / scale))


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
