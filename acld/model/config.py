"""Stage: config. A TOML file (SI units) -> a validated, frozen :class:`BeamConfig`.

Schema, with the plausibility range of every value (inclusive; the constants below)::

    [beam]      length, width, thickness     LENGTH_RANGE_M       1e-6 .. 100 m
                youngs_modulus               MODULUS_RANGE_PA     1e3 .. 1e13 Pa
                density                      DENSITY_RANGE_KG_M3  1 .. 1e5 kg/m^3
                supports                     optional, one of SUPPORTS (default
                                             "clamped-free"): the root (x = 0) end, then
                                             the far end (acld.model.supports)
    [load]      position                     optional, m: 0 .. beam.length, where the
                                             disturbance force acts and the "tip" outputs
                                             are taken (default: the free tip of a
                                             cantilever, mid-span otherwise); not at an
                                             end whose support holds w = 0
    [mesh]      elements                     1 .. MAX_ELEMENTS (100000); the least number
                                             of elements (nodes are added at patch edges)
                max_element_length           optional, m: beam.length / MAX_ELEMENTS ..
                                             beam.length
    [[patches]] start                        0 .. beam.length - length (m from the root)
                length                       LENGTH_RANGE_M; at most MAX_PATCHES (100)
      [patches.viscoelastic]
                thickness, width             LENGTH_RANGE_M (width optional, default:
                                             the beam width)
                density                      DENSITY_RANGE_KG_M3
                g_inf                        G_INF_RANGE_PA       1 .. 1e12 Pa (the
                                             static modulus G*(0); ADF: G_R)
                model                        optional, "ghm" (default) or "adf"
                                             (acld.model.viscoelastic)
                ghm = [{alpha, zeta, omega}, ...]  model "ghm": 1 .. MAX_GHM_TERMS (50)
                  alpha, zeta                GHM_COEFFICIENT_RANGE  1e-6 .. 1e6 (-)
                  omega                      GHM_OMEGA_RANGE_RAD_S  1e-3 .. 1e9 rad/s
                adf = [{delta, omega}, ...]  model "adf": 1 .. 50 anelastic fields
                  delta                      GHM_COEFFICIENT_RANGE (-)
                  omega                      GHM_OMEGA_RANGE_RAD_S (rad/s)
      [patches.piezo]                        or [patches.constraint] (at most one; with
                                             neither the VEM is a free layer)
                thickness, width             LENGTH_RANGE_M (width optional, default:
                                             the beam width)
                youngs_modulus               MODULUS_RANGE_PA
                density                      DENSITY_RANGE_KG_M3
                d31                          non-zero, |d31| in D31_RANGE_M_PER_V
                                             1e-14 .. 1e-7 m/V
                max_voltage                  optional, MAX_VOLTAGE_RANGE_V 1e-3 .. 1e6 V;
                                             default: DEFAULT_MAX_FIELD_V_PER_M times the
                                             thickness
      [patches.constraint]                   a passive constraining layer: thickness,
                                             width, youngs_modulus, density as the
                                             piezo's; no d31, no voltage
    temperature                              optional, degC (-273.15 .. 1000]: every
                                             viscoelastic layer at it (each needs a
                                             temperature_shift); default: each layer at
                                             its reference temperature
      [patches.viscoelastic] (optional keys)
                temperature_shift            {model = "wlf", c1 (-), c2 (K),
                                             reference_temperature (degC)} or {model =
                                             "arrhenius", activation_energy (J/mol),
                                             reference_temperature}; acld.model.temperature
                poisson_ratio                POISSON_RANGE (0, 0.5]: converts extension
                                             data to shear; required for a free layer
                                             (E = 2 (1 + nu) G)
                fit                          the record of a fit on load (written by acld)

Resolved when a file is read (:func:`load_config`, :func:`loads_config`;
:mod:`acld.io.materials`), before this validation: ``material = "NAME"`` in ``[beam]``,
``[patches.viscoelastic]`` and ``[patches.piezo]`` (a named material; keys beside it
override it), and ``data = "FILE.csv"`` with ``terms = N | "auto"`` in
``[patches.viscoelastic]`` (GHM terms fitted on load, cached).

The ranges span every real beam, from MEMS cantilevers to civil-scale members, and the
softest foams to diamond; they refuse typing slips (``1e300``, ``1e-300``) whose arithmetic
underflows or overflows in the model and gives finite but meaningless results.

A configuration file must be a regular file of at most :data:`MAX_CONFIG_BYTES` (1 MiB).
Every rule broken raises :class:`acld.errors.ConfigError` naming the dotted key (or the
file) and the rule, in one line.
"""

from __future__ import annotations

import math
import os
import re
import reprlib
import stat
import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

from acld.errors import ConfigError
from acld.model.temperature import (
    TemperatureShift,
    parse_shift,
    shifted_terms,
    temperature as _temperature,
)
from acld.model.viscoelastic import (  # noqa: F401 (GHMTerm and the ranges: public here)
    DEFAULT_MODEL,
    GHM_COEFFICIENT_RANGE,
    GHM_OMEGA_RANGE_RAD_S,
    MAX_GHM_TERMS,
    MODELS,
    ADFTerm,
    GHMTerm,
)

PAPER_CONFIGS = ("bare", "structure1", "structure2", "structure3")
#: Boundary conditions, the root end (x = 0) first (acld.model.supports says what each
#: end holds).
SUPPORTS = ("clamped-free", "pinned-pinned", "clamped-clamped", "clamped-pinned",
            "free-free")
#: Patch edges closer than this fraction of an element are one node (acld.model.mesh); a patch
#: shorter than it is an error.
MIN_SEGMENT_FRACTION = 1e-3
#: Default actuator rating as an electric field (V/m) across the piezo thickness: 0.5 kV/mm,
#: about half the coercive field of soft PZT (~1 kV/mm), a common bipolar drive limit. An
#: assumption of ours, not a figure of the paper; set ``max_voltage`` for a real actuator.
DEFAULT_MAX_FIELD_V_PER_M = 5.0e5
#: The tip deflection (m) released at t = 0 wherever a design's voltage is judged against
#: its rating (tune's objectives, lqr's default tip load, sweep's and optimise's peak
#: voltage): 1 mm, NOTES.md's reference amplitude, L/260 of the paper's beam (the choice
#: and its source: :mod:`acld.control.objectives`). An assumption of ours, like the rating.
RELEASE_DISPLACEMENT_M = 1e-3

# Plausibility ranges (inclusive, SI units); see the schema above.
LENGTH_RANGE_M = (1e-6, 100.0)
MODULUS_RANGE_PA = (1e3, 1e13)
DENSITY_RANGE_KG_M3 = (1.0, 1e5)
#: Of ``|d31|``: PZT is about 1.7e-10 m/V, the strongest single crystals about 3e-9.
D31_RANGE_M_PER_V = (1e-14, 1e-7)
G_INF_RANGE_PA = (1.0, 1e12)
MAX_VOLTAGE_RANGE_V = (1e-3, 1e6)
#: Of an isotropic VEM's Poisson ratio, ``0 < nu <= 0.5`` (0.5: incompressible, E = 3 G).
POISSON_RANGE = (0.0, 0.5)
#: Most elements a mesh may ask for (about 4e5 DOFs): far finer than any beam needs (the
#: paper converges with 8), and about where the solves exhaust memory.
MAX_ELEMENTS = 100_000
#: Most ACLD patches (each adds one voltage input).
MAX_PATCHES = 100
#: Largest configuration file read (bytes): real ones are about 1 kB.
MAX_CONFIG_BYTES = 1 << 20

# Values shown in messages are abbreviated, so that every message stays one short line.
_SHOW = reprlib.Repr()
_SHOW.maxstring = _SHOW.maxother = 40
_SHOW.maxlevel = 3
_PLAIN_KEY = re.compile(r"[A-Za-z0-9_-]{1,40}")


@dataclass(frozen=True)
class DataFit:
    """The record of GHM terms fitted to a measured modulus table on load
    (``[patches.viscoelastic] data``, :mod:`acld.io.modulus_data`).

    Attributes
    ----------
    data : str
        The data file, as resolved.
    sha256 : str
        Hash of its bytes (the fit cache's key, with the fit's options).
    n_terms : int
        GHM terms fitted.
    n_points : int
        Data points.
    max_modulus_error, rms_modulus_error : float
        Largest and root-mean-square relative ``|G*|`` error at the data (-).
    max_loss_factor_error, rms_loss_factor_error : float
        The same of the loss factor (-).
    """

    data: str
    sha256: str
    n_terms: int
    n_points: int
    max_modulus_error: float
    rms_modulus_error: float
    max_loss_factor_error: float
    rms_loss_factor_error: float


@dataclass(frozen=True)
class ViscoelasticLayer:
    """The viscoelastic (VEM) layer of a patch.

    Attributes
    ----------
    thickness : float
        ``t_v`` (m).
    density : float
        kg/m^3.
    width : float
        m.
    g_inf : float
        GHM static shear modulus ``G_inf`` (Pa).
    ghm : tuple of GHMTerm
        The mini-oscillators of Eq. (18) at the layer's temperature (the reference
        terms with every ``omega`` divided by ``a_T``, :mod:`acld.model.temperature`).
    temperature_shift : TemperatureShift or None
        How the material changes with temperature; ``None``: not known.
    temperature : float or None
        The temperature ``ghm`` describes (degC); ``None``: the reference temperature.
    reference_ghm : tuple of GHMTerm
        The terms at the reference temperature (as given; ``ghm`` where unshifted).
    fit : DataFit or None
        Where ``g_inf`` and ``ghm`` were fitted from measured data, and how well.
    poisson_ratio : float or None
        ``nu``: a free layer's Young's modulus is ``E(s) = 2 (1 + nu) G(s)``.
    model : str
        The viscoelastic model (:mod:`acld.model.viscoelastic`): ``"ghm"`` or ``"adf"``.
    adf : tuple of ADFTerm
        The anelastic fields of an ``"adf"`` layer (``g_inf`` is then the relaxed modulus
        ``G_R``); empty otherwise, as ``ghm`` is for an ``"adf"`` layer.
    """

    thickness: float
    density: float
    width: float
    g_inf: float
    ghm: tuple[GHMTerm, ...]
    temperature_shift: TemperatureShift | None = None
    temperature: float | None = None
    reference_ghm: tuple[GHMTerm, ...] = ()
    fit: DataFit | None = None
    poisson_ratio: float | None = None
    model: str = DEFAULT_MODEL
    adf: tuple[ADFTerm, ...] = ()

    def __post_init__(self):
        if not self.reference_ghm:  # built at its reference temperature
            object.__setattr__(self, "reference_ghm", tuple(self.ghm))


@dataclass(frozen=True)
class PiezoLayer:
    """The piezoelectric constraining layer (the actuator) of a patch.

    Attributes
    ----------
    thickness : float
        ``t_p`` (m).
    youngs_modulus : float
        Pa.
    density : float
        kg/m^3.
    width : float
        m.
    d31 : float
        Piezoelectric strain coefficient (m/V).
    max_voltage : float or None
        The actuator's voltage rating (V); ``None``: the default field times the
        thickness (:attr:`voltage_rating_v`).
    """

    thickness: float
    youngs_modulus: float
    density: float
    width: float
    d31: float
    max_voltage: float | None = None

    @property
    def voltage_rating_v(self) -> float:
        """The largest voltage the actuator may be driven with (V)."""
        if self.max_voltage is not None:
            return self.max_voltage
        return DEFAULT_MAX_FIELD_V_PER_M * self.thickness


@dataclass(frozen=True)
class PassiveLayer:
    """A passive constraining layer (an elastic sheet, no electrodes, no voltage).

    Its element is the piezo layer's without the electrical part: the treated kernels
    with ``d31 = 0`` and no voltage column (``codegen.verify``: "passive element").

    Attributes
    ----------
    thickness : float
        m.
    youngs_modulus : float
        Pa.
    density : float
        kg/m^3.
    width : float
        m.
    """

    thickness: float
    youngs_modulus: float
    density: float
    width: float


@dataclass(frozen=True)
class Patch:
    """A damping treatment from ``start`` to ``start + length``: active (ACLD, a piezo
    constraining layer and a voltage input), passive (a constraining layer) or a free
    layer (the VEM alone, in extension and bending; ``codegen.free``).

    Attributes
    ----------
    start : float
        Distance of its first edge from the root (m).
    length : float
        m.
    viscoelastic : ViscoelasticLayer
    piezo : PiezoLayer or None
        The actuator of an active patch; ``None`` for a passive one.
    constraint : PassiveLayer or None
        The constraining layer of a passive patch; ``None`` for an active or free one.
    """

    start: float
    length: float
    viscoelastic: ViscoelasticLayer
    piezo: PiezoLayer | None
    constraint: PassiveLayer | None = None

    @property
    def end(self) -> float:
        """``start + length`` (m)."""
        return self.start + self.length

    @property
    def active(self) -> bool:
        """Whether the patch has a piezo (and so a voltage input)."""
        return self.piezo is not None

    @property
    def constraining(self) -> PiezoLayer | PassiveLayer | None:
        """The layer bonded on the VEM, whichever kind; ``None`` for a free layer."""
        return self.piezo if self.piezo is not None else self.constraint

    @property
    def free(self) -> bool:
        """Whether the VEM is a free (unconstrained) layer."""
        return self.piezo is None and self.constraint is None


@dataclass(frozen=True)
class BaseBeam:
    """The cantilever.

    Attributes
    ----------
    length, width, thickness : float
        m.
    youngs_modulus : float
        Pa.
    density : float
        kg/m^3.
    """

    length: float
    width: float
    thickness: float
    youngs_modulus: float
    density: float


@dataclass(frozen=True)
class BeamConfig:
    """A whole validated model configuration.

    Attributes
    ----------
    beam : BaseBeam
    elements : int
        The least number of elements (:func:`acld.model.mesh.element_edges`).
    patches : tuple of Patch
    source : str
        Where it came from, for messages.
    max_element_length : float or None
        Cap on the element length (m).
    temperature : float or None
        The top-level ``temperature`` (degC); ``None``: every layer at its reference.
    supports : str
        One of :data:`SUPPORTS`, the root end first.
    load_position : float or None
        Where the disturbance force acts and the "tip" outputs are taken (m from the
        root); ``None``: the default (:attr:`load_x`).
    """

    beam: BaseBeam
    elements: int
    patches: tuple[Patch, ...]
    source: str = "<dict>"
    max_element_length: float | None = None
    temperature: float | None = None
    supports: str = "clamped-free"
    load_position: float | None = None

    @property
    def voltage_patches(self) -> tuple:
        """Indices of the active (piezo) patches: the voltage inputs, in this order."""
        return tuple(i for i, p in enumerate(self.patches) if p.active)

    @property
    def load_x(self) -> float:
        """The load position (m): as given, else the tip of a cantilever and mid-span
        for every other support."""
        if self.load_position is not None:
            return self.load_position
        return self.beam.length if self.supports == "clamped-free" else 0.5 * self.beam.length


def _table(data: Any, key: str) -> dict:
    if not isinstance(data, dict):
        raise ConfigError(key, f"must be a table, got {type(data).__name__}")
    return data


def _known(data: dict, key: str, allowed: set[str]) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        prefix = f"{key}." if key else ""
        raise ConfigError(f"{prefix}{_key(unknown[0])}",
                          f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _shown(value: Any) -> str:
    try:
        return _SHOW.repr(value)
    except RecursionError:
        return f"<deeply nested {type(value).__name__}>"


def _key(name: str) -> str:
    return name if _PLAIN_KEY.fullmatch(name) else _shown(name)


def _number(data: dict, key: str, name: str, *, positive: bool = True,
            default: float | None = None, within: tuple[float, float] | None = None,
            unit: str = "") -> float:
    full = f"{key}.{name}" if key else name
    if name not in data:
        if default is not None:
            return default
        raise ConfigError(full, "is required")
    value = data[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(full, f"must be a number, got {type(value).__name__} {_shown(value)}")
    try:
        value = float(value)
    except OverflowError:  # an integer beyond the float range
        raise ConfigError(full, f"must be a finite number (got an integer of "
                                f"{len(str(abs(value)))} digits)") from None
    if not math.isfinite(value):
        raise ConfigError(full, f"must be finite (got {value})")
    if positive and value <= 0:
        raise ConfigError(full, f"must be positive (got {value:g})")
    if within is not None:
        _within(full, value, within, unit)
    return value


def _within(full: str, value: float, bounds: tuple[float, float], unit: str,
            label: str = "") -> None:
    low, high = bounds
    if not low <= abs(value) <= high:
        unit = f" {unit}" if unit else ""
        raise ConfigError(full, f"{label}must be within {low:g}..{high:g}{unit} "
                                f"(got {value:g})")


def _terms(data: dict, key: str) -> tuple[str, tuple]:
    """The layer's model name and its terms (acld.model.viscoelastic)."""
    name = data.get("model", DEFAULT_MODEL)
    if name not in MODELS:
        raise ConfigError(f"{key}.model", f"must be one of {', '.join(map(repr, MODELS))} "
                                          f"(got {_shown(name)})")
    for other in MODELS:
        if other != name and other in data:
            raise ConfigError(f"{key}.{other}", f"is not used by model {name!r} (give "
                                                f"{name} = [...] instead)")
    if name != "ghm" and "temperature_shift" in data:
        raise ConfigError(f"{key}.temperature_shift", f"is supported for model 'ghm' only "
                                                      f"(not yet for {name!r})")
    return name, MODELS[name].parse(data, key, _table, _known, _number)


def _unresolved(data: dict, key: str) -> None:
    # `material` and `data` are expanded when a file is read (acld.io.materials).
    for name in ("material", "data", "terms"):
        if name in data:
            raise ConfigError(f"{key}.{name}", "is resolved when a configuration file is "
                                               "read (load_config or loads_config), not by "
                                               "parse_config")


_FIT_TEXT = ("data", "sha256")
_FIT_COUNTS = ("n_terms", "n_points")
_FIT_ERRORS = ("max_modulus_error", "rms_modulus_error", "max_loss_factor_error",
               "rms_loss_factor_error")


def _fit(data: Any, key: str) -> DataFit:
    data = _table(data, key)
    _known(data, key, set(_FIT_TEXT + _FIT_COUNTS + _FIT_ERRORS))
    values = {}
    for name in _FIT_TEXT:
        if not isinstance(data.get(name), str):
            raise ConfigError(f"{key}.{name}", "must be a string")
        values[name] = data[name]
    for name in _FIT_COUNTS:
        if isinstance(data.get(name), bool) or not isinstance(data.get(name), int) \
                or data[name] < 1:
            raise ConfigError(f"{key}.{name}", "must be an integer >= 1")
        values[name] = data[name]
    for name in _FIT_ERRORS:
        values[name] = _number(data, key, name, positive=False)
    return DataFit(**values)


def _at_temperature(patches: tuple, temperature: float | None) -> tuple:
    """Every viscoelastic layer at the top-level ``temperature`` (module temperature)."""
    if temperature is None:
        return patches
    out = []
    for i, patch in enumerate(patches):
        vem = patch.viscoelastic
        if vem.temperature_shift is None:
            raise ConfigError("temperature", f"patches[{i}].viscoelastic has no "
                                             f"temperature_shift, so its modulus at "
                                             f"{temperature:g} degC is unknown")
        terms = shifted_terms(vem.reference_ghm, vem.temperature_shift, temperature,
                              "temperature", GHM_OMEGA_RANGE_RAD_S)
        out.append(replace(patch, viscoelastic=replace(vem, ghm=terms,
                                                       temperature=temperature)))
    return tuple(out)


def _patch(data: Any, index: int, beam: BaseBeam, touching: float) -> Patch:
    key = f"patches[{index}]"
    data = _table(data, key)
    start = _number(data, key, "start", positive=False)
    if start < 0:
        raise ConfigError(f"{key}.start", f"must be >= 0 (got {start:g})")
    length = _number(data, key, "length", within=LENGTH_RANGE_M, unit="m")
    _known(data, key, {"start", "length", "viscoelastic", "piezo", "constraint"})
    if "viscoelastic" not in data:
        raise ConfigError(f"{key}.viscoelastic", "is required")
    if "piezo" in data and "constraint" in data:
        raise ConfigError(key, "has both [patches.piezo] and [patches.constraint]: at most "
                               "one constraining layer (neither: a free VEM layer)")
    vk = f"{key}.viscoelastic"
    v = _table(data["viscoelastic"], vk)
    _unresolved(v, vk)
    _known(v, vk, {"thickness", "density", "width", "g_inf", "temperature_shift",
                   "poisson_ratio", "fit", "model", *MODELS})
    free = "piezo" not in data and "constraint" not in data
    if free and "poisson_ratio" not in v:
        raise ConfigError(f"{vk}.poisson_ratio", "is required for a free layer (a patch "
                                                 "without [patches.piezo] or "
                                                 "[patches.constraint]): E = 2 (1 + nu) G")
    nu = _poisson(v, vk)
    model, terms = _terms(v, vk)
    ghm = terms if model == "ghm" else ()
    vem = ViscoelasticLayer(
        thickness=_number(v, vk, "thickness", within=LENGTH_RANGE_M, unit="m"),
        density=_number(v, vk, "density", within=DENSITY_RANGE_KG_M3, unit="kg/m^3"),
        width=_number(v, vk, "width", default=beam.width, within=LENGTH_RANGE_M, unit="m"),
        g_inf=_number(v, vk, "g_inf", within=G_INF_RANGE_PA, unit="Pa"),
        temperature_shift=(parse_shift(v["temperature_shift"], f"{vk}.temperature_shift",
                                       _number) if "temperature_shift" in v else None),
        reference_ghm=ghm, fit=_fit(v["fit"], f"{vk}.fit") if "fit" in v else None,
        poisson_ratio=nu, model=model,
        **{name: terms if name == model else () for name in MODELS})  # ghm = ..., adf = ...
    if free:
        return _inside(Patch(start=start, length=length, viscoelastic=vem, piezo=None), key,
                       beam, touching)
    if "constraint" in data:
        patch = Patch(start=start, length=length, viscoelastic=vem, piezo=None,
                      constraint=_constraint(data["constraint"], f"{key}.constraint", beam))
        return _inside(patch, key, beam, touching)
    pk = f"{key}.piezo"
    p = _table(data["piezo"], pk)
    _unresolved(p, pk)
    _known(p, pk, {"thickness", "youngs_modulus", "density", "width", "d31", "max_voltage"})
    d31 = _number(p, pk, "d31", positive=False)
    if d31 == 0:
        raise ConfigError(f"{pk}.d31", "must be non-zero (m/V)")
    _within(f"{pk}.d31", d31, D31_RANGE_M_PER_V, "m/V", label="|d31| ")
    piezo = PiezoLayer(
        thickness=_number(p, pk, "thickness", within=LENGTH_RANGE_M, unit="m"),
        youngs_modulus=_number(p, pk, "youngs_modulus", within=MODULUS_RANGE_PA, unit="Pa"),
        density=_number(p, pk, "density", within=DENSITY_RANGE_KG_M3, unit="kg/m^3"),
        width=_number(p, pk, "width", default=beam.width, within=LENGTH_RANGE_M, unit="m"),
        d31=d31,
        max_voltage=(_number(p, pk, "max_voltage", within=MAX_VOLTAGE_RANGE_V, unit="V")
                     if "max_voltage" in p else None))
    return _inside(Patch(start=start, length=length, viscoelastic=vem, piezo=piezo), key, beam,
                   touching)


def _poisson(v: dict, key: str) -> float | None:
    """``poisson_ratio`` in ``(0, 0.5]`` (:data:`POISSON_RANGE`; 0.5: incompressible,
    ``E = 3 G``), or ``None`` when absent."""
    if "poisson_ratio" not in v:
        return None
    nu = _number(v, key, "poisson_ratio")
    if nu > POISSON_RANGE[1]:
        raise ConfigError(f"{key}.poisson_ratio", f"must be within (0, "
                                                  f"{POISSON_RANGE[1]:g}] (got {nu:g})")
    return nu


def _inside(patch: "Patch", key: str, beam: BaseBeam, touching: float) -> "Patch":
    """The patch, if it lies inside the beam: one ending past the tip by no more than the
    mesh's merge rule (``touching``) ends at the tip; beyond, an error with enough
    digits to see the overhang."""
    overhang = patch.end - beam.length
    if overhang > touching:
        raise ConfigError(key, f"must lie inside the beam: start + length = {patch.end:.10g} m"
                               f" ends {overhang:.3g} m past the tip (beam.length = "
                               f"{beam.length:.10g} m; up to {touching:.3g} m, "
                               f"{MIN_SEGMENT_FRACTION:g} of an element, is merged into it)")
    if overhang > 0:
        patch = replace(patch, length=beam.length - patch.start)
    return patch


def _constraint(data: Any, key: str, beam: BaseBeam) -> "PassiveLayer":
    c = _table(data, key)
    _unresolved(c, key)
    _known(c, key, {"thickness", "youngs_modulus", "density", "width"})
    return PassiveLayer(
        thickness=_number(c, key, "thickness", within=LENGTH_RANGE_M, unit="m"),
        youngs_modulus=_number(c, key, "youngs_modulus", within=MODULUS_RANGE_PA, unit="Pa"),
        density=_number(c, key, "density", within=DENSITY_RANGE_KG_M3, unit="kg/m^3"),
        width=_number(c, key, "width", default=beam.width, within=LENGTH_RANGE_M, unit="m"))


def parse_config(data: Any, source: str = "<dict>") -> BeamConfig:
    """Validate a parsed TOML document.

    Parameters
    ----------
    data : dict
        The document, as ``tomllib.loads`` returns it.
    source : str
        Where it came from, for messages.

    Returns
    -------
    BeamConfig

    Raises
    ------
    ConfigError
        Naming the first key that breaks a rule.
    """
    data = _table(data, "<document>")
    _known(data, "", {"beam", "mesh", "patches", "load", "temperature"})
    if "beam" not in data:
        raise ConfigError("beam", "is required")
    b = _table(data["beam"], "beam")
    _unresolved(b, "beam")
    _known(b, "beam", {"length", "width", "thickness", "youngs_modulus", "density",
                       "supports"})
    beam = BaseBeam(
        length=_number(b, "beam", "length", within=LENGTH_RANGE_M, unit="m"),
        width=_number(b, "beam", "width", within=LENGTH_RANGE_M, unit="m"),
        thickness=_number(b, "beam", "thickness", within=LENGTH_RANGE_M, unit="m"),
        youngs_modulus=_number(b, "beam", "youngs_modulus", within=MODULUS_RANGE_PA,
                               unit="Pa"),
        density=_number(b, "beam", "density", within=DENSITY_RANGE_KG_M3, unit="kg/m^3"))
    mesh = _table(data.get("mesh", {"elements": 8}), "mesh")
    _known(mesh, "mesh", {"elements", "max_element_length"})
    elements = mesh.get("elements", 8)
    if isinstance(elements, bool) or not isinstance(elements, int):
        raise ConfigError("mesh.elements", f"must be an integer, got {_shown(elements)}")
    if elements < 1:
        raise ConfigError("mesh.elements", f"must be >= 1 (got {_shown(elements)})")
    if elements > MAX_ELEMENTS:
        raise ConfigError("mesh.elements", f"must be <= MAX_ELEMENTS = {MAX_ELEMENTS} "
                                           f"(got {_shown(elements)})")
    max_length = None
    if "max_element_length" in mesh:
        # Within the beam, and coarse enough that the mesh stays within MAX_ELEMENTS.
        max_length = _number(mesh, "mesh", "max_element_length",
                             within=(beam.length / MAX_ELEMENTS, beam.length), unit="m")
    raw = data.get("patches", [])
    if not isinstance(raw, list):
        raise ConfigError("patches", "must be an array of tables ([[patches]])")
    if len(raw) > MAX_PATCHES:
        raise ConfigError("patches", f"at most {MAX_PATCHES} patches (got {len(raw)})")
    # The mesh merges edges closer than this (acld.model.mesh.element_edges): an overlap that
    # small is two patches touching, as a gap that small is, and a patch ending that little
    # past the tip ends at the tip.
    h = beam.length / elements if max_length is None else min(beam.length / elements,
                                                               max_length)
    touching = MIN_SEGMENT_FRACTION * h
    patches = tuple(_patch(p, i, beam, touching) for i, p in enumerate(raw))
    order = sorted(range(len(patches)), key=lambda i: patches[i].start)
    for a, b_ in zip(order, order[1:]):
        if patches[b_].start < patches[a].end - touching:
            raise ConfigError(f"patches[{b_}]",
                              f"overlaps patches[{a}] ({patches[a].start:g}-{patches[a].end:g}"
                              f" m and {patches[b_].start:g}-{patches[b_].end:g} m)")
    supports = _supports(b)
    temperature = (_temperature(data, "", "temperature", _number)
                   if "temperature" in data else None)
    return BeamConfig(beam=beam, elements=elements,
                      patches=_at_temperature(patches, temperature), source=source,
                      max_element_length=max_length, supports=supports,
                      load_position=_load_position(data, beam, supports),
                      temperature=temperature)


def _supports(beam: dict) -> str:
    value = beam.get("supports", "clamped-free")
    if not isinstance(value, str) or value not in SUPPORTS:
        raise ConfigError("beam.supports", f"must be one of {', '.join(SUPPORTS)} "
                                           f"(got {_shown(value)})")
    return value


def _load_position(data: dict, beam: BaseBeam, supports: str) -> float | None:
    """``[load] position`` (m), inside the beam and not on an end held at ``w = 0``."""
    if "load" not in data:
        return None
    load = _table(data["load"], "load")
    _known(load, "load", {"position"})
    if "position" not in load:
        return None
    x = _number(load, "load", "position", positive=False)
    if not 0.0 <= x <= beam.length:
        raise ConfigError("load.position", f"must be within 0..beam.length = "
                                           f"{beam.length:g} m (got {x:g})")
    root, far = supports.split("-")
    for end, at in ((root, 0.0), (far, beam.length)):
        if end != "free" and abs(x - at) <= 1e-9 * beam.length:
            raise ConfigError("load.position", f"{x:g} m is the {end} end, where the "
                                               f"support holds w = 0 (a force there does "
                                               f"nothing)")
    return x


def load_config(path: str | Path, materials=(), temperature: float | None = None
                ) -> BeamConfig:
    """Read and validate a TOML configuration file.

    The file is checked before it is read: it must be a regular file (a FIFO or a device
    such as ``/dev/zero`` is refused, never opened for a blocking read) of at most
    :data:`MAX_CONFIG_BYTES`, and a binary file (e.g. a ``.npz`` model) is named as such.

    Parameters
    ----------
    path : str or pathlib.Path
    materials : sequence of str or pathlib.Path
        Materials files besides the shipped ones (:mod:`acld.io.materials`).
    temperature : float or None
        Replaces the file's top-level ``temperature`` (degC).

    Returns
    -------
    BeamConfig

    Raises
    ------
    ConfigError
        If the file is missing, not a regular file, too large, not TOML, or breaks a rule.
    """
    path = Path(path)
    return loads_config(read_config_text(path), source=str(path), materials=materials,
                        temperature=temperature, folder=path.parent)


def read_config_text(path: str | Path) -> str:
    """A configuration file's text, after the checks of :func:`load_config`.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    str
    """
    path = Path(path)
    key = str(path)
    try:
        # O_NONBLOCK: opening a FIFO with no writer returns at once instead of waiting.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise ConfigError(key, "file not found") from None
    except OSError as exc:
        raise ConfigError(key, f"cannot be read ({exc.strerror})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise ConfigError(key, "is a folder, not a TOML configuration file")
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(key, "is not a regular file (a device, FIFO or socket); "
                                   "a configuration is a TOML file")
        if info.st_size > MAX_CONFIG_BYTES:
            raise ConfigError(key, f"is {info.st_size} bytes, more than the "
                                   f"{MAX_CONFIG_BYTES} bytes (1 MiB) a configuration may have")
        with os.fdopen(fd, "rb", closefd=False) as f:
            raw = f.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ConfigError(key, f"cannot be read ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if len(raw) > MAX_CONFIG_BYTES:  # it grew after the check
        raise ConfigError(key, f"is more than the {MAX_CONFIG_BYTES} bytes (1 MiB) a "
                               f"configuration may have")
    if raw.startswith((b"PK\x03\x04", b"\x93NUMPY")):
        raise ConfigError(key, "is a NumPy .npz/.npy file (a model written by `acld reduce`?),"
                               " not a TOML configuration")
    try:
        # utf-8-sig: a byte order mark, as some Windows editors write, is not content
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ConfigError(key, "is a binary file, not a TOML configuration "
                               "(TOML is UTF-8 text)") from None
    return text


def loads_config(text: str, source: str = "<string>", materials=(),
                 temperature: float | None = None, folder: str | Path = ".") -> BeamConfig:
    """Parse and validate configuration text (TOML).

    ``material = "NAME"`` references and ``data`` files are resolved first
    (:func:`acld.io.materials.resolve_document`), then the document is validated
    (:func:`parse_config`).

    Parameters
    ----------
    text : str
        The TOML document.
    source : str
        Where it came from, for messages.
    materials : sequence of str or pathlib.Path
        Materials files besides the shipped ones.
    temperature : float or None
        Replaces the document's top-level ``temperature`` (degC).
    folder : str or pathlib.Path
        Where ``data`` paths are relative to (the configuration file's folder).

    Returns
    -------
    BeamConfig

    Raises
    ------
    ConfigError
        If the text is not TOML, nests deeper than the parser can follow, or breaks a rule.
    """
    return _loads(text, source, materials, temperature, folder)[1]


def loads_document(text: str, source: str = "<string>", materials=(),
                   temperature: float | None = None, folder: str | Path = ".") -> dict:
    """The resolved, validated TOML document of configuration text (what ``acld sweep``
    and ``acld optimise`` vary): no ``material``, ``data`` or ``terms`` left.

    Parameters
    ----------
    text : str
        The TOML document.
    source : str
        Where it came from, for messages.
    materials : sequence of str or pathlib.Path
        Materials files besides the shipped ones.
    temperature : float or None
        Replaces the document's top-level ``temperature`` (degC).
    folder : str or pathlib.Path
        Where ``data`` paths are relative to.

    Returns
    -------
    dict
    """
    return _loads(text, source, materials, temperature, folder)[0]


def _loads(text, source, materials, temperature, folder) -> tuple[dict, BeamConfig]:
    if not isinstance(text, str):
        raise ConfigError(source, f"must be TOML text, got {type(text).__name__}")
    hint = "" if not source.endswith((".npz", ".npy", ".json", ".mat")) else \
        f"; {Path(source).suffix} is not a configuration, which is a .toml file"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, f"is not valid TOML ({exc}){hint}") from None
    except RecursionError:
        raise ConfigError(source, "is nested too deeply to be a configuration") from None
    except ValueError as exc:  # e.g. an integer literal beyond Python's digit limit
        raise ConfigError(source, f"is not valid TOML ({str(exc).split(';')[0]})") from None
    try:
        from acld.io.materials import resolve_configuration

        resolution = resolve_configuration(_table(data, "<document>"), materials,
                                           temperature, folder)
        try:
            return resolution.document, parse_config(resolution.document, source=source)
        except ConfigError as exc:
            raise resolution.rename(exc) from None
    except RecursionError:
        raise ConfigError(source, "is nested too deeply to be a configuration") from None


def paper_config(name: str) -> BeamConfig:
    """One of the paper's configurations shipped as package data.

    Parameters
    ----------
    name : {"bare", "structure1", "structure2", "structure3"}
    """
    if name not in PAPER_CONFIGS:
        raise ConfigError("--paper", f"unknown configuration {name!r} "
                                     f"(choose from {', '.join(PAPER_CONFIGS)})")
    text = resources.files("acld.data").joinpath(f"{name}.toml").read_text(encoding="utf-8")
    return loads_config(text, source=f"paper:{name}")


# --- the schema as data (for the reference documentation) ------------------------------

@dataclass(frozen=True)
class SchemaKey:
    """One key of the configuration file, as the documentation lists it.

    The validation above is the authority; ``tests/test_config.py`` checks that this
    table names exactly the keys it accepts and that each range here is the one it
    enforces.

    Attributes
    ----------
    table : str
        TOML table: ``""`` (the top level), ``"beam"``, ``"mesh"``, ``"load"``,
        ``"patches"`` (``[[patches]]``),
        ``"patches.viscoelastic"``, ``"patches.viscoelastic.ghm"`` and
        ``"patches.viscoelastic.adf"`` (each term of the list), ``"patches.piezo"``,
        ``"patches.constraint"``.
    name : str
        The key in that table.
    unit : str
        SI unit (``"-"``: dimensionless).
    description : str
        What it is.
    default : str or None
        The default where the key may be left out (``None``: required).
    bounds : tuple of float or None
        Inclusive plausibility range of the value (of ``|value|`` for ``d31``).
    rule : str
        Any further rule, in words.
    on_load : bool
        Resolved when a file is read (:func:`load_config`; ``acld.io.materials``), before
        the validation: the validator itself never sees it.
    """

    table: str
    name: str
    unit: str
    description: str
    default: str | None = None
    bounds: tuple | None = None
    rule: str = ""
    on_load: bool = False


#: Every key of a configuration file, in the order of the file.
SCHEMA = (
    SchemaKey("", "temperature", "degC", "every viscoelastic layer at this temperature "
              "(each needs a temperature_shift)", default="each layer at its reference "
              "temperature", rule="-273.15 (excluded) .. 1000 degC"),
    SchemaKey("beam", "material", "-", "a named material of the materials library; keys "
              "beside it override it", default="none", rule="a name", on_load=True),
    SchemaKey("beam", "length", "m", "length of the cantilever", bounds=LENGTH_RANGE_M),
    SchemaKey("beam", "width", "m", "width", bounds=LENGTH_RANGE_M),
    SchemaKey("beam", "thickness", "m", "thickness t_b", bounds=LENGTH_RANGE_M),
    SchemaKey("beam", "youngs_modulus", "Pa", "Young's modulus", bounds=MODULUS_RANGE_PA),
    SchemaKey("beam", "density", "kg/m^3", "density", bounds=DENSITY_RANGE_KG_M3),
    SchemaKey("beam", "supports", "-", "boundary conditions, the root (x = 0) end first "
              "(acld.model.supports)", default='"clamped-free"',
              rule="one of " + ", ".join(SUPPORTS)),
    SchemaKey("mesh", "elements", "-", "least number of elements (the mesh adds nodes at "
              "patch edges)", default="8", bounds=(1, MAX_ELEMENTS), rule="an integer"),
    SchemaKey("mesh", "max_element_length", "m", "cap on the element length",
              default="none", rule=f"within beam.length / {MAX_ELEMENTS} .. beam.length"),
    SchemaKey("load", "position", "m", "where the disturbance force acts and the \"tip\" "
              "outputs are taken", default="the free tip of a cantilever, mid-span otherwise",
              rule="0 .. beam.length, not at an end held at w = 0"),
    SchemaKey("patches", "start", "m", "distance of the patch's first edge from the "
              "clamped root", rule="0 .. beam.length - length; patches must not overlap"),
    SchemaKey("patches", "length", "m", "patch length", bounds=LENGTH_RANGE_M,
              rule=f"at most {MAX_PATCHES} patches; each has [patches.viscoelastic] and "
                   f"exactly one of [patches.piezo] (active) and [patches.constraint] "
                   f"(passive)"),
    SchemaKey("patches.viscoelastic", "thickness", "m", "core thickness t_v",
              bounds=LENGTH_RANGE_M),
    SchemaKey("patches.viscoelastic", "density", "kg/m^3", "core density",
              bounds=DENSITY_RANGE_KG_M3),
    SchemaKey("patches.viscoelastic", "width", "m", "core width", default="beam.width",
              bounds=LENGTH_RANGE_M),
    SchemaKey("patches.viscoelastic", "g_inf", "Pa", "static shear modulus G*(0): GHM's "
              "G_inf (Eq. 18), ADF's relaxed modulus G_R", bounds=G_INF_RANGE_PA),
    SchemaKey("patches.viscoelastic", "model", "-", "the viscoelastic model "
              "(acld.model.viscoelastic): Golla-Hughes-McTavish or Lesieutre's anelastic "
              "displacement fields", default=f'"{DEFAULT_MODEL}"',
              rule="one of " + ", ".join(f'"{m}"' for m in MODELS)),
    SchemaKey("patches.viscoelastic", "ghm", "-", "GHM terms, a list of "
              "{alpha, zeta, omega} tables", rule=f"1 .. {MAX_GHM_TERMS} terms; with "
                                                  f"model = \"ghm\" only"),
    SchemaKey("patches.viscoelastic", "adf", "-", "ADF fields, a list of {delta, omega} "
              "tables: G*(s) = G_R (1 + sum delta s / (s + omega))",
              rule=f"1 .. {MAX_GHM_TERMS} fields; with model = \"adf\" only (required "
                   f"there)"),
    SchemaKey("patches.viscoelastic", "temperature_shift", "-", "how the material changes "
              "with temperature: {model = \"wlf\", c1 (-), c2 (K), reference_temperature "
              "(degC)} or {model = \"arrhenius\", activation_energy (J/mol), "
              "reference_temperature} (acld.model.temperature)", default="none",
              rule="needed for a top-level temperature; model = \"ghm\" only"),
    SchemaKey("patches.viscoelastic", "poisson_ratio", "-", "converts extension data to "
              "shear, G* = E* / (2 (1 + nu))", default="none", rule="0 (excluded) .. 0.5"),
    SchemaKey("patches.viscoelastic", "fit", "-", "the record of GHM terms fitted on load "
              "(written by acld, not by hand)", default="none"),
    SchemaKey("patches.viscoelastic", "material", "-", "a named material (g_inf, ghm, ...); "
              "keys beside it override it", default="none", rule="a name", on_load=True),
    SchemaKey("patches.viscoelastic", "data", "-", "a measured modulus table (.csv) whose "
              "GHM terms are fitted on load (cached), instead of g_inf and ghm",
              default="none", rule="a file name", on_load=True),
    SchemaKey("patches.viscoelastic", "terms", "-", "GHM terms of that fit",
              default='"auto"', rule="1 .. 6 or \"auto\"; with data", on_load=True),
    SchemaKey("patches.viscoelastic.ghm", "alpha", "-", "strength alpha_k of a GHM term",
              bounds=GHM_COEFFICIENT_RANGE),
    SchemaKey("patches.viscoelastic.ghm", "zeta", "-", "damping ratio zeta_k of a GHM term",
              bounds=GHM_COEFFICIENT_RANGE),
    SchemaKey("patches.viscoelastic.ghm", "omega", "rad/s", "natural frequency omega_k of "
              "a GHM term", bounds=GHM_OMEGA_RANGE_RAD_S),
    SchemaKey("patches.viscoelastic.adf", "delta", "-", "relaxation strength Delta_k of an "
              "ADF field", bounds=GHM_COEFFICIENT_RANGE),
    SchemaKey("patches.viscoelastic.adf", "omega", "rad/s", "relaxation rate Omega_k of an "
              "ADF field", bounds=GHM_OMEGA_RANGE_RAD_S),
    SchemaKey("patches.piezo", "thickness", "m", "piezo thickness t_p",
              bounds=LENGTH_RANGE_M),
    SchemaKey("patches.piezo", "youngs_modulus", "Pa", "piezo Young's modulus",
              bounds=MODULUS_RANGE_PA),
    SchemaKey("patches.piezo", "density", "kg/m^3", "piezo density",
              bounds=DENSITY_RANGE_KG_M3),
    SchemaKey("patches.piezo", "width", "m", "piezo width", default="beam.width",
              bounds=LENGTH_RANGE_M),
    SchemaKey("patches.piezo", "d31", "m/V", "piezoelectric strain coefficient",
              bounds=D31_RANGE_M_PER_V, rule="non-zero, either sign; the range is of |d31|"),
    SchemaKey("patches.piezo", "max_voltage", "V", "the actuator's voltage rating",
              default=f"{DEFAULT_MAX_FIELD_V_PER_M:g} V/m x thickness",
              bounds=MAX_VOLTAGE_RANGE_V),
    SchemaKey("patches.piezo", "material", "-", "a named material; keys beside it override "
              "it", default="none", rule="a name", on_load=True),
    SchemaKey("patches.constraint", "thickness", "m", "passive constraining layer thickness",
              bounds=LENGTH_RANGE_M),
    SchemaKey("patches.constraint", "youngs_modulus", "Pa", "its Young's modulus",
              bounds=MODULUS_RANGE_PA),
    SchemaKey("patches.constraint", "density", "kg/m^3", "its density",
              bounds=DENSITY_RANGE_KG_M3),
    SchemaKey("patches.constraint", "width", "m", "its width", default="beam.width",
              bounds=LENGTH_RANGE_M),
)
