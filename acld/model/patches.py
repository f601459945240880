"""The patches' checks: each ``[[patches]]`` table and its layers (viscoelastic through
its model's schema, :mod:`acld.model.viscoelastic`; piezo; passive constraint; a free
layer without either), inside the beam, and the layers at the top-level temperature.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from acld.errors import ConfigError
from acld.model.layers import (
    BaseBeam,
    DataFit,
    Patch,
    PassiveLayer,
    PiezoLayer,
    ViscoelasticLayer,
)
from acld.model.rules import _known, _number, _shown, _table, _unresolved, _within
from acld.model.schema import (
    D31_RANGE_M_PER_V,
    DENSITY_RANGE_KG_M3,
    G_INF_RANGE_PA,
    LENGTH_RANGE_M,
    MAX_VOLTAGE_RANGE_V,
    MIN_SEGMENT_FRACTION,
    MODULUS_RANGE_PA,
    POISSON_RANGE,
)
from acld.model.temperature import parse_shift, shifted_terms
from acld.model.viscoelastic import DEFAULT_MODEL, GHM_OMEGA_RANGE_RAD_S, MODELS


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
    """``patches[index]``: its extent, its viscoelastic layer and its constraining layer
    (a piezo, a passive sheet, or neither: a free layer), inside the beam."""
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
    free = "piezo" not in data and "constraint" not in data
    vem = _viscoelastic(data["viscoelastic"], f"{key}.viscoelastic", beam, free)
    if free:
        patch = Patch(start=start, length=length, viscoelastic=vem, piezo=None)
    elif "constraint" in data:
        patch = Patch(start=start, length=length, viscoelastic=vem, piezo=None,
                      constraint=_constraint(data["constraint"], f"{key}.constraint", beam))
    else:
        patch = Patch(start=start, length=length, viscoelastic=vem,
                      piezo=_piezo(data["piezo"], f"{key}.piezo", beam))
    return _inside(patch, key, beam, touching)


def _viscoelastic(data: Any, vk: str, beam: BaseBeam, free: bool) -> ViscoelasticLayer:
    """A ``[patches.viscoelastic]`` table, its terms through its model's schema."""
    v = _table(data, vk)
    _unresolved(v, vk)
    _known(v, vk, {"thickness", "density", "width", "g_inf", "temperature_shift",
                   "poisson_ratio", "fit", "model", *MODELS})
    if free and "poisson_ratio" not in v:
        raise ConfigError(f"{vk}.poisson_ratio", "is required for a free layer (a patch "
                                                 "without [patches.piezo] or "
                                                 "[patches.constraint]): E = 2 (1 + nu) G")
    nu = _poisson(v, vk)
    model, terms = _terms(v, vk)
    return ViscoelasticLayer(
        thickness=_number(v, vk, "thickness", within=LENGTH_RANGE_M, unit="m"),
        density=_number(v, vk, "density", within=DENSITY_RANGE_KG_M3, unit="kg/m^3"),
        width=_number(v, vk, "width", default=beam.width, within=LENGTH_RANGE_M, unit="m"),
        g_inf=_number(v, vk, "g_inf", within=G_INF_RANGE_PA, unit="Pa"),
        temperature_shift=(parse_shift(v["temperature_shift"], f"{vk}.temperature_shift",
                                       _number) if "temperature_shift" in v else None),
        reference_ghm=terms if model == "ghm" else (),
        fit=_fit(v["fit"], f"{vk}.fit") if "fit" in v else None,
        poisson_ratio=nu, model=model,
        **{name: terms if name == model else () for name in MODELS})  # ghm = ..., adf = ...


def _piezo(data: Any, pk: str, beam: BaseBeam) -> PiezoLayer:
    """A ``[patches.piezo]`` table: the actuator."""
    p = _table(data, pk)
    _unresolved(p, pk)
    _known(p, pk, {"thickness", "youngs_modulus", "density", "width", "d31", "max_voltage"})
    d31 = _number(p, pk, "d31", positive=False)
    if d31 == 0:
        raise ConfigError(f"{pk}.d31", "must be non-zero (m/V)")
    _within(f"{pk}.d31", d31, D31_RANGE_M_PER_V, "m/V", label="|d31| ")
    return PiezoLayer(
        thickness=_number(p, pk, "thickness", within=LENGTH_RANGE_M, unit="m"),
        youngs_modulus=_number(p, pk, "youngs_modulus", within=MODULUS_RANGE_PA, unit="Pa"),
        density=_number(p, pk, "density", within=DENSITY_RANGE_KG_M3, unit="kg/m^3"),
        width=_number(p, pk, "width", default=beam.width, within=LENGTH_RANGE_M, unit="m"),
        d31=d31,
        max_voltage=(_number(p, pk, "max_voltage", within=MAX_VOLTAGE_RANGE_V, unit="V")
                     if "max_voltage" in p else None))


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
