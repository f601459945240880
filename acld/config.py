"""Stage: config. A TOML file (SI units) -> a validated, frozen :class:`BeamConfig`.

Schema::

    [beam]      length, width, thickness, youngs_modulus, density
    [mesh]      elements (least number of elements; nodes are added at patch edges),
                max_element_length (optional, m)
    [[patches]] start, length
      [patches.viscoelastic] thickness, density, g_inf, ghm = [{alpha, zeta, omega}, ...]
                             width (optional, default: beam width)
      [patches.piezo]        thickness, youngs_modulus, density, d31
                             width (optional, default: beam width)
                             max_voltage (optional, V; default: DEFAULT_MAX_FIELD_V_PER_M
                             times the thickness)

Every rule broken raises :class:`acld.errors.ConfigError` naming the dotted key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import ConfigError

PAPER_CONFIGS = ("bare", "structure1", "structure2", "structure3")
#: Default actuator rating as an electric field (V/m) across the piezo thickness: 0.5 kV/mm,
#: about half the coercive field of soft PZT (~1 kV/mm), a common bipolar drive limit. An
#: assumption of ours, not a figure of the paper; set ``max_voltage`` for a real actuator.
DEFAULT_MAX_FIELD_V_PER_M = 5.0e5


@dataclass(frozen=True)
class GHMTerm:
    """One GHM mini-oscillator of Eq. (18): ``alpha`` (-), ``zeta`` (-), ``omega`` (rad/s)."""

    alpha: float
    zeta: float
    omega: float


@dataclass(frozen=True)
class ViscoelasticLayer:
    """VEM layer: thickness (m), density (kg/m^3), width (m), GHM modulus (Pa, terms)."""

    thickness: float
    density: float
    width: float
    g_inf: float
    ghm: tuple[GHMTerm, ...]


@dataclass(frozen=True)
class PiezoLayer:
    """Piezo constraining layer: thickness (m), Young's modulus (Pa), density (kg/m^3),
    width (m), d31 (m/V), and the actuator's voltage rating ``max_voltage`` (V, ``None``:
    the default field times the thickness, see :attr:`voltage_rating_v`)."""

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
class Patch:
    """An ACLD treatment from ``start`` to ``start + length`` (m from the clamped root)."""

    start: float
    length: float
    viscoelastic: ViscoelasticLayer
    piezo: PiezoLayer

    @property
    def end(self) -> float:
        return self.start + self.length


@dataclass(frozen=True)
class BaseBeam:
    """The cantilever: length, width, thickness (m), Young's modulus (Pa), density."""

    length: float
    width: float
    thickness: float
    youngs_modulus: float
    density: float


@dataclass(frozen=True)
class BeamConfig:
    """A whole validated model configuration.

    ``elements`` is the least number of elements; ``max_element_length`` (m, optional)
    caps the element length (see :func:`acld.mesh.element_edges`).
    """

    beam: BaseBeam
    elements: int
    patches: tuple[Patch, ...]
    source: str = "<dict>"
    max_element_length: float | None = None


def _table(data: Any, key: str) -> dict:
    if not isinstance(data, dict):
        raise ConfigError(key, f"must be a table, got {type(data).__name__}")
    return data


def _known(data: dict, key: str, allowed: set[str]) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        prefix = f"{key}." if key else ""
        raise ConfigError(f"{prefix}{unknown[0]}",
                          f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _number(data: dict, key: str, name: str, *, positive: bool = True,
            default: float | None = None) -> float:
    full = f"{key}.{name}" if key else name
    if name not in data:
        if default is not None:
            return default
        raise ConfigError(full, "is required")
    value = data[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(full, f"must be a number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(full, f"must be finite (got {value})")
    if positive and value <= 0:
        raise ConfigError(full, f"must be positive (got {value:g})")
    return value


def _ghm(data: dict, key: str) -> tuple[GHMTerm, ...]:
    full = f"{key}.ghm"
    if "ghm" not in data:
        raise ConfigError(full, "is required (a list of {alpha, zeta, omega} tables)")
    terms = data["ghm"]
    if not isinstance(terms, list) or not terms:
        raise ConfigError(full, "must be a non-empty list of {alpha, zeta, omega} tables")
    out = []
    for i, term in enumerate(terms):
        k = f"{full}[{i}]"
        term = _table(term, k)
        _known(term, k, {"alpha", "zeta", "omega"})
        out.append(GHMTerm(*(_number(term, k, n) for n in ("alpha", "zeta", "omega"))))
    return tuple(out)


def _patch(data: Any, index: int, beam: BaseBeam) -> Patch:
    key = f"patches[{index}]"
    data = _table(data, key)
    _known(data, key, {"start", "length", "viscoelastic", "piezo"})
    start = _number(data, key, "start", positive=False)
    if start < 0:
        raise ConfigError(f"{key}.start", f"must be >= 0 (got {start:g})")
    length = _number(data, key, "length")
    for layer in ("viscoelastic", "piezo"):
        if layer not in data:
            raise ConfigError(f"{key}.{layer}", "is required")
    vk = f"{key}.viscoelastic"
    v = _table(data["viscoelastic"], vk)
    _known(v, vk, {"thickness", "density", "width", "g_inf", "ghm"})
    vem = ViscoelasticLayer(thickness=_number(v, vk, "thickness"),
                            density=_number(v, vk, "density"),
                            width=_number(v, vk, "width", default=beam.width),
                            g_inf=_number(v, vk, "g_inf"), ghm=_ghm(v, vk))
    pk = f"{key}.piezo"
    p = _table(data["piezo"], pk)
    _known(p, pk, {"thickness", "youngs_modulus", "density", "width", "d31", "max_voltage"})
    d31 = _number(p, pk, "d31", positive=False)
    if d31 == 0:
        raise ConfigError(f"{pk}.d31", "must be non-zero (m/V)")
    piezo = PiezoLayer(thickness=_number(p, pk, "thickness"),
                       youngs_modulus=_number(p, pk, "youngs_modulus"),
                       density=_number(p, pk, "density"),
                       width=_number(p, pk, "width", default=beam.width), d31=d31,
                       max_voltage=(_number(p, pk, "max_voltage") if "max_voltage" in p
                                    else None))
    patch = Patch(start=start, length=length, viscoelastic=vem, piezo=piezo)
    tol = 1e-9 * beam.length
    if patch.end > beam.length + tol:
        raise ConfigError(key, f"must lie inside the beam: start + length = {patch.end:g} m "
                               f"> beam.length = {beam.length:g} m")
    return patch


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
    _known(data, "", {"beam", "mesh", "patches"})
    if "beam" not in data:
        raise ConfigError("beam", "is required")
    b = _table(data["beam"], "beam")
    _known(b, "beam", {"length", "width", "thickness", "youngs_modulus", "density"})
    beam = BaseBeam(*(_number(b, "beam", n) for n in
                      ("length", "width", "thickness", "youngs_modulus", "density")))
    mesh = _table(data.get("mesh", {"elements": 8}), "mesh")
    _known(mesh, "mesh", {"elements", "max_element_length"})
    elements = mesh.get("elements", 8)
    if isinstance(elements, bool) or not isinstance(elements, int):
        raise ConfigError("mesh.elements", f"must be an integer, got {elements!r}")
    if elements < 1:
        raise ConfigError("mesh.elements", f"must be >= 1 (got {elements})")
    max_length = (_number(mesh, "mesh", "max_element_length")
                  if "max_element_length" in mesh else None)
    raw = data.get("patches", [])
    if not isinstance(raw, list):
        raise ConfigError("patches", "must be an array of tables ([[patches]])")
    patches = tuple(_patch(p, i, beam) for i, p in enumerate(raw))
    order = sorted(range(len(patches)), key=lambda i: patches[i].start)
    for a, b_ in zip(order, order[1:]):
        if patches[b_].start < patches[a].end - 1e-9 * beam.length:
            raise ConfigError(f"patches[{b_}]",
                              f"overlaps patches[{a}] ({patches[a].start:g}-{patches[a].end:g}"
                              f" m and {patches[b_].start:g}-{patches[b_].end:g} m)")
    return BeamConfig(beam=beam, elements=elements, patches=patches, source=source,
                      max_element_length=max_length)


def load_config(path: str | Path) -> BeamConfig:
    """Read and validate a TOML configuration file.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    BeamConfig

    Raises
    ------
    ConfigError
        If the file is missing, is not TOML, or breaks a rule.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(str(path), "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), f"cannot be read ({exc})") from None
    return loads_config(text, source=str(path))


def loads_config(text: str, source: str = "<string>") -> BeamConfig:
    """Parse and validate configuration text (TOML).

    Parameters
    ----------
    text : str
        The TOML document.
    source : str
        Where it came from, for messages.

    Returns
    -------
    BeamConfig
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, f"is not valid TOML ({exc})") from None
    return parse_config(data, source=source)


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
