"""Stage: config. A TOML file (SI units) -> a validated, frozen :class:`BeamConfig`.

The schema, with the plausibility range of every value, is :mod:`acld.model.schema` (its
keys as data: :data:`SCHEMA`); the types are :mod:`acld.model.layers`; the patches' and
layers' checks :mod:`acld.model.patches`. This module reads a file (:func:`load_config`,
:func:`loads_config`), resolves its materials and data (:mod:`acld.io.materials`) and
validates the document (:func:`parse_config`). Every public name of those modules is
importable from here.

A configuration file must be a regular file of at most :data:`MAX_CONFIG_BYTES` (1 MiB).
Every rule broken raises :class:`acld.errors.ConfigError` naming the dotted key (or the
file) and the rule, in one line.
"""

from __future__ import annotations

import os
import stat
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from acld.errors import ConfigError
# The public names of the schema, the types and the models, importable from here.
from acld.model.layers import (  # noqa: F401
    BaseBeam,
    BeamConfig,
    DataFit,
    PassiveLayer,
    Patch,
    PiezoLayer,
    ViscoelasticLayer,
)
from acld.model.patches import _at_temperature, _patch
from acld.model.rules import _known, _number, _shown, _table, _unresolved
from acld.model.schema import (  # noqa: F401
    D31_RANGE_M_PER_V,
    DEFAULT_MAX_FIELD_V_PER_M,
    DENSITY_RANGE_KG_M3,
    G_INF_RANGE_PA,
    LENGTH_RANGE_M,
    MAX_CONFIG_BYTES,
    MAX_ELEMENTS,
    MAX_PATCHES,
    MAX_VOLTAGE_RANGE_V,
    MIN_SEGMENT_FRACTION,
    MODULUS_RANGE_PA,
    PAPER_CONFIGS,
    POISSON_RANGE,
    RELEASE_DISPLACEMENT_M,
    SCHEMA,
    SUPPORTS,
    SchemaKey,
)
from acld.model.temperature import temperature as _temperature
from acld.model.viscoelastic import (  # noqa: F401
    DEFAULT_MODEL,
    GHM_COEFFICIENT_RANGE,
    GHM_OMEGA_RANGE_RAD_S,
    MAX_GHM_TERMS,
    MODELS,
    ADFTerm,
    GHMTerm,
)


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
    beam = _beam(b)
    elements, max_length = _mesh(data, beam)
    # The mesh merges edges closer than this (acld.model.mesh.element_edges): an overlap that
    # small is two patches touching, as a gap that small is, and a patch ending that little
    # past the tip ends at the tip.
    h = beam.length / elements if max_length is None else min(beam.length / elements,
                                                               max_length)
    patches = _patches(data, beam, MIN_SEGMENT_FRACTION * h)
    supports = _supports(b)
    temperature = (_temperature(data, "", "temperature", _number)
                   if "temperature" in data else None)
    return BeamConfig(beam=beam, elements=elements,
                      patches=_at_temperature(patches, temperature), source=source,
                      max_element_length=max_length, supports=supports,
                      load_position=_load_position(data, beam, supports),
                      temperature=temperature)


def _beam(b: dict) -> BaseBeam:
    """The ``[beam]`` table (its ``supports``: :func:`_supports`)."""
    _unresolved(b, "beam")
    _known(b, "beam", {"length", "width", "thickness", "youngs_modulus", "density",
                       "supports"})
    return BaseBeam(
        length=_number(b, "beam", "length", within=LENGTH_RANGE_M, unit="m"),
        width=_number(b, "beam", "width", within=LENGTH_RANGE_M, unit="m"),
        thickness=_number(b, "beam", "thickness", within=LENGTH_RANGE_M, unit="m"),
        youngs_modulus=_number(b, "beam", "youngs_modulus", within=MODULUS_RANGE_PA,
                               unit="Pa"),
        density=_number(b, "beam", "density", within=DENSITY_RANGE_KG_M3, unit="kg/m^3"))


def _mesh(data: dict, beam: BaseBeam) -> tuple[int, float | None]:
    """``[mesh]``: the least number of elements and the cap on their length (m)."""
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
    return elements, max_length


def _patches(data: dict, beam: BaseBeam, touching: float) -> tuple:
    """``[[patches]]``, each checked (:mod:`acld.model.patches`), none overlapping by more
    than ``touching`` (m)."""
    raw = data.get("patches", [])
    if not isinstance(raw, list):
        raise ConfigError("patches", "must be an array of tables ([[patches]])")
    if len(raw) > MAX_PATCHES:
        raise ConfigError("patches", f"at most {MAX_PATCHES} patches (got {len(raw)})")
    patches = tuple(_patch(p, i, beam, touching) for i, p in enumerate(raw))
    order = sorted(range(len(patches)), key=lambda i: patches[i].start)
    for a, b_ in zip(order, order[1:]):
        if patches[b_].start < patches[a].end - touching:
            raise ConfigError(f"patches[{b_}]",
                              f"overlaps patches[{a}] ({patches[a].start:g}-{patches[a].end:g}"
                              f" m and {patches[b_].start:g}-{patches[b_].end:g} m)")
    return patches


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
