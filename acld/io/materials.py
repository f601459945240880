"""Named materials, and the layers of a configuration that refer to them or to data.

A materials file is TOML with one table per material::

    [paper-vem]
    source = "the paper's Table 1"     # where the numbers come from (a citable reference)
    density = 1250.0
    g_inf = 5.0e5
    ghm = [ { alpha = 6.0, zeta = 4.0, omega = 1.0e4 } ]

A layer (``[beam]``, ``[patches.viscoelastic]``, ``[patches.piezo]``,
``[patches.constraint]``) names one with
``material = "NAME"``; the material's keys are copied into the layer, and **keys given in
the layer beside ``material`` override the material's** (a table such as
``temperature_shift`` is replaced whole). The modulus of a viscoelastic layer is one
unit: a layer that gives ``g_inf``/``ghm`` takes neither ``data`` nor ``terms`` from its
material, and one that gives ``data`` takes neither ``g_inf`` nor ``ghm``.

The materials are those shipped in ``acld/data/materials.toml`` (each with its source)
and those of the files given (``--materials FILE``), which may redefine a shipped name;
one name defined in two given files is an error.

``data = "FILE.csv"`` (relative to the file that names it) and ``terms = N | "auto"``
in a viscoelastic layer or material fit the GHM terms on load
(:func:`acld.io.fit_cache.fitted_layer_keys`, cached), and the layer records the fit
(``fit``: the file, its hash, the errors).

A material's numbers are checked by the layer's own schema where it is used
(:mod:`acld.model.config`), and an error then names the materials file, the material
and the key.
"""

from __future__ import annotations

import copy
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from acld.errors import ConfigError, ModelError, NumericalError

#: Largest materials file read (bytes).
MAX_MATERIALS_BYTES = 1 << 20
#: Material keys each layer kind takes.
LAYER_KEYS = {
    "beam": frozenset({"youngs_modulus", "density"}),
    "piezo": frozenset({"youngs_modulus", "density", "d31"}),
    "constraint": frozenset({"youngs_modulus", "density"}),
    "viscoelastic": frozenset({"density", "g_inf", "ghm", "temperature_shift",
                               "poisson_ratio", "data", "terms"}),
}
#: Keys that describe a material rather than set a layer's value.
INFO_KEYS = frozenset({"source", "description"})
MATERIAL_KEYS = INFO_KEYS.union(*LAYER_KEYS.values())
#: Geometry belongs to a layer, never to a material.
GEOMETRY_KEYS = frozenset({"thickness", "width", "length", "start"})
#: The modulus of a viscoelastic layer: given as terms, or as data to fit.
_MODULUS_GROUPS = (frozenset({"g_inf", "ghm"}), frozenset({"data", "terms"}))
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


@dataclass(frozen=True)
class Material:
    """One named material.

    Attributes
    ----------
    name : str
    file : str
        The materials file it was read from.
    values : dict
        Its keys (``source`` and ``description`` included).
    """

    name: str
    file: str
    values: dict = field(compare=False)

    @property
    def folder(self) -> Path:
        """Where its ``data`` path is relative to."""
        return Path(self.file).parent


def _decode(raw: bytes, name: str) -> dict:
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(name, "is a binary file, not a TOML materials file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(name, f"is not valid TOML ({exc})") from None
    except (RecursionError, ValueError) as exc:
        raise ConfigError(name, f"is not valid TOML ({str(exc).split(';')[0]})") from None


def parse_materials(data: dict, file: str) -> dict[str, Material]:
    """Check a parsed materials document.

    Parameters
    ----------
    data : dict
        As ``tomllib`` returns it.
    file : str
        Its file, for messages and for relative ``data`` paths.

    Returns
    -------
    dict
        ``{name: Material}``.
    """
    out = {}
    for name, block in data.items():
        where = f"{file}: [{name}]"
        if not _NAME.fullmatch(name):
            raise ConfigError(where, "a material's name is 1-64 letters, digits, '_', '-' "
                                     "or '.', starting with a letter or digit")
        if not isinstance(block, dict):
            raise ConfigError(where, f"must be a table of the material's values, got "
                                     f"{type(block).__name__}")
        for key, value in block.items():
            if key in GEOMETRY_KEYS:
                raise ConfigError(f"{where}.{key}", "is geometry, not a material property: "
                                                    "give it in the layer")
            if key not in MATERIAL_KEYS:
                raise ConfigError(f"{where}.{key}", f"unknown key (allowed: "
                                                    f"{', '.join(sorted(MATERIAL_KEYS))})")
            if key in INFO_KEYS and not (isinstance(value, str) and value.strip()):
                raise ConfigError(f"{where}.{key}", "must be a non-empty string")
            if key in {"youngs_modulus", "density", "g_inf", "d31", "poisson_ratio"} and (
                    isinstance(value, bool) or not isinstance(value, (int, float))):
                raise ConfigError(f"{where}.{key}", f"must be a number, got "
                                                    f"{type(value).__name__}")
        if not any(key not in INFO_KEYS for key in block):
            raise ConfigError(where, "has no values")
        out[name] = Material(name, file, block)
    return out


def read_materials(path: str | Path) -> dict[str, Material]:
    """Read a materials file: a regular UTF-8 TOML file of at most
    :data:`MAX_MATERIALS_BYTES` (module docstring for its form).

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    dict
        ``{name: Material}``.

    Raises
    ------
    ConfigError
        One line naming the file (and the material and key) and the rule broken.
    """
    from acld.io.reading import read_bytes

    # An empty file is a valid TOML document without materials.
    raw = read_bytes(Path(path), MAX_MATERIALS_BYTES, ConfigError, "a materials file",
                     allow_empty=True)
    return parse_materials(_decode(raw, str(path)), str(path))


def shipped_materials() -> dict[str, Material]:
    """The materials shipped with acld (``acld/data/materials.toml``), each with its
    ``source``."""
    raw = resources.files("acld.data").joinpath("materials.toml").read_bytes()
    return parse_materials(_decode(raw, "acld/data/materials.toml"),
                           "acld/data/materials.toml")


def material_library(files=()) -> dict[str, Material]:
    """The shipped materials and those of ``files`` (which may redefine shipped names).

    Parameters
    ----------
    files : sequence of str or pathlib.Path
        Materials files (``--materials``).

    Returns
    -------
    dict
        ``{name: Material}``.
    """
    library = shipped_materials()
    given = {}
    for path in files:
        for name, material in read_materials(path).items():
            if name in given:
                raise ConfigError(f"{path}: [{name}]", f"is also defined in "
                                                       f"{given[name].file}")
            given[name] = material
    library.update(given)
    return library


# --------------------------------------------------------------------------- resolution


@dataclass
class Resolution:
    """A document with its references expanded, and where each copied key came from.

    Attributes
    ----------
    document : dict
        The configuration with no ``material``, ``data`` or ``terms`` left.
    origins : dict
        ``{dotted key in the document: (material file, material name)}``.
    """

    document: dict
    origins: dict = field(default_factory=dict)

    def rename(self, exc: ConfigError) -> ConfigError:
        """``exc`` naming the material's file, name and key where the key came from a
        material (its own error otherwise).

        Parameters
        ----------
        exc : ConfigError
        """
        for key, (file, name) in self.origins.items():
            if exc.key == key or exc.key.startswith((key + ".", key + "[")):
                layer, own = key.rsplit(".", 1)
                return ConfigError(f"{file}: [{name}].{own}{exc.key[len(key):]}",
                                   f"{exc.rule} (material {name!r}, used in {layer})")
        return exc


def _layers(doc: dict):
    """``(dotted key, kind, table)`` of every layer that may name a material."""
    if isinstance(doc.get("beam"), dict):
        yield "beam", "beam", doc["beam"]
    patches = doc.get("patches")
    if isinstance(patches, list):
        for i, patch in enumerate(patches):
            if isinstance(patch, dict):
                for kind in ("viscoelastic", "piezo", "constraint"):
                    if isinstance(patch.get(kind), dict):
                        yield f"patches[{i}].{kind}", kind, patch[kind]


def _apply_material(table: dict, key: str, kind: str, library: dict, origins: dict,
                    ) -> Path | None:
    """Copy the named material's keys under the layer's own; the folder its ``data``
    is relative to where it gave ``data``."""
    name = table.pop("material")
    if not isinstance(name, str):
        raise ConfigError(f"{key}.material", f"must be a material's name (a string), got "
                                             f"{type(name).__name__}")
    if name not in library:
        names = sorted(library)
        known = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8
                                        else "") if names else "none"
        raise ConfigError(f"{key}.material", f"unknown material {name!r} (known: {known}; "
                                             f"--materials FILE adds more)")
    material = library[name]
    extra = sorted(set(material.values) - INFO_KEYS - LAYER_KEYS[kind])
    if extra:
        raise ConfigError(f"{key}.material", f"{name!r} ({material.file}) has {extra[0]}, "
                                             f"which a {kind} layer does not take (a "
                                             f"material of another kind?)")
    given = set(table)
    for group in _MODULUS_GROUPS:  # the layer's own modulus replaces the material's
        if given & group:
            given |= set().union(*_MODULUS_GROUPS)
    folder = None
    for k, value in material.values.items():
        if k in INFO_KEYS or k in given:
            continue
        table[k] = copy.deepcopy(value)
        origins[f"{key}.{k}"] = (material.file, name)
        if k == "data":
            folder = material.folder
    return folder


def _fit_data(table: dict, key: str, folder: Path, memo: dict) -> None:
    from acld.io.fit_cache import fitted_layer_keys
    from acld.study.ghm_fit import MAX_TERMS

    for k in ("g_inf", "ghm"):
        if k in table:
            raise ConfigError(f"{key}.{k}", "give the modulus as data or as g_inf and ghm, "
                                            "not both")
    data = table.pop("data")
    terms = table.pop("terms", "auto")
    if not isinstance(data, str) or not data:
        raise ConfigError(f"{key}.data", "must be the path of a CSV modulus table")
    if terms != "auto" and (isinstance(terms, bool) or not isinstance(terms, int)
                            or not 1 <= terms <= MAX_TERMS):
        raise ConfigError(f"{key}.terms", f"must be an integer from 1 to {MAX_TERMS} or "
                                          f"\"auto\" (got {terms!r})")
    nu = table.get("poisson_ratio")
    if nu is not None and (isinstance(nu, bool) or not isinstance(nu, (int, float))
                           or not 0 < nu <= 0.5):
        raise ConfigError(f"{key}.poisson_ratio", f"must be a number in (0, 0.5] (got "
                                                  f"{nu!r})")
    path = Path(data) if Path(data).is_absolute() else folder / data
    # A master curve is referred to the layer's own shift where it gives one.
    shift = table.get("temperature_shift")
    shift = shift if isinstance(shift, dict) else {}
    reference = shift.get("reference_temperature")
    if not (isinstance(reference, (int, float)) and not isinstance(reference, bool)):
        reference = None
    model = shift.get("model") if shift.get("model") in ("wlf", "arrhenius") else "wlf"
    try:
        fitted = fitted_layer_keys(path, terms, nu, reference, memo, model)
    except (ModelError, NumericalError) as exc:  # the fit's own message, with the layer
        raise type(exc)(f"{key}.data ({path}): {exc}") from None
    except ConfigError as exc:
        if exc.key == "reference_temperature":
            raise ConfigError(f"{key}.temperature_shift.reference_temperature",
                              f"{exc.rule} in {path}") from None
        raise
    for k, value in fitted.items():
        if k == "temperature_shift" and k in table:
            continue  # the layer's own shift wins (module docstring)
        table[k] = copy.deepcopy(value)


def resolve_document(doc: dict, folder: str | Path = ".", library: dict | None = None
                     ) -> Resolution:
    """Expand ``material`` references and fit ``data`` files (module docstring).

    Parameters
    ----------
    doc : dict
        A configuration as ``tomllib`` reads it (not modified).
    folder : str or pathlib.Path
        The configuration file's folder (its ``data`` paths are relative to it).
    library : dict or None
        ``{name: Material}``; default: the shipped materials.

    Returns
    -------
    Resolution
    """
    doc = copy.deepcopy(doc)
    library = shipped_materials() if library is None else library
    resolution = Resolution(doc)
    memo = {}  # one fit per data file and options in a document
    for key, kind, table in _layers(doc):
        data_folder = Path(folder)
        if "material" in table:
            data_folder = _apply_material(table, key, kind, library,
                                          resolution.origins) or data_folder
        if kind == "viscoelastic" and ("data" in table or "terms" in table):
            if "data" not in table:
                raise ConfigError(f"{key}.terms", "goes with data = \"FILE.csv\"")
            try:
                _fit_data(table, key, data_folder, memo)
            except ConfigError as exc:
                raise resolution.rename(exc) from None
    return resolution


def resolve_configuration(doc: dict, materials=(), temperature: float | None = None,
                          folder: str | Path = ".") -> Resolution:
    """:func:`resolve_document` with the shipped materials and those of ``materials``,
    and the top-level ``temperature`` set where given.

    Parameters
    ----------
    doc : dict
        As ``tomllib`` reads it (not modified).
    materials : sequence of str or pathlib.Path
        Materials files (``--materials``).
    temperature : float or None
        Replaces the top-level ``temperature`` (degC; ``--temperature``).
    folder : str or pathlib.Path
        Where ``data`` paths are relative to.

    Returns
    -------
    Resolution
    """
    named = materials or any("material" in table for _, _, table in _layers(doc))
    # Without a name to look up or a file to check, the library is not read at all.
    resolution = resolve_document(doc, folder, material_library(materials) if named else {})
    if temperature is not None:
        resolution.document["temperature"] = temperature
    return resolution
