"""Sweep and optimisation grids: dotted keys into a TOML document, ``--vary`` parsing.

Keys are dotted paths into the TOML document as read by ``tomllib``: table names, and list
indices as integers (``patches.0.start``, ``patches.0.viscoelastic.ghm.0.omega``,
``beam.thickness``, ``mesh.elements``). Several variations make a full grid in the order
they are given, the last one varying fastest (as nested loops, the first outermost).
"""

from __future__ import annotations

import copy
import itertools
import math
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from acld.checks import integer
from acld.errors import ConfigError, ModelError
from acld.model.config import parse_config

#: Most points a grid may have: far beyond a useful sweep, so that a typing slip
#: (``:1000000000``) is refused instead of exhausting memory.
MAX_POINTS = 1_000_000


# --------------------------------------------------------------------------- documents


def load_document(path: str | Path, materials=(), temperature: float | None = None) -> dict:
    """Read a TOML configuration as the raw dict the sweep varies, its materials and data
    resolved (:func:`acld.model.config.loads_document`).

    The file gets every check :func:`acld.model.config.load_config` makes (a readable, small,
    UTF-8 TOML file whose configuration is valid), so the base design of a sweep is a
    valid one.

    Parameters
    ----------
    path : str or pathlib.Path
    materials : sequence of str or pathlib.Path
        Materials files besides the shipped ones.
    temperature : float or None
        Replaces the top-level ``temperature`` (degC).

    Returns
    -------
    dict

    Raises
    ------
    ConfigError
        As :func:`acld.model.config.load_config`.
    """
    from acld.model.config import loads_document, read_config_text

    path = Path(path)
    return loads_document(read_config_text(path), str(path), materials, temperature,
                          path.parent)


def paper_document(name: str, temperature: float | None = None) -> dict:
    """The raw TOML dict of one of the shipped paper beams.

    Parameters
    ----------
    name : {"bare", "structure1", "structure2", "structure3"}
    temperature : float or None
        Sets the top-level ``temperature`` (degC).
    """
    from acld.model.config import loads_document, paper_config

    paper_config(name)  # the name's check, and the beam's
    text = resources.files("acld.data").joinpath(f"{name}.toml").read_text(encoding="utf-8")
    return loads_document(text, f"paper:{name}", temperature=temperature)


def config_key(key: str) -> str:
    """The spelling :mod:`acld.model.config` uses in its messages: ``patches.0.start`` ->
    ``patches[0].start``.

    Parameters
    ----------
    key : str
        A dotted key.
    """
    return re.sub(r"\.(\d+)(?=\.|$)", r"[\1]", key)


def _components(key: str) -> list:
    if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
        raise ConfigError(str(key), "must be a dotted key such as patches.0.start")
    return [int(part) if part.isdigit() else part for part in key.split(".")]


def _walk(doc: dict, key: str, create: bool):
    """The container holding the leaf of ``key`` and the leaf's name or index."""
    parts = _components(key)
    node, where = doc, []
    for part in parts[:-1]:
        here = ".".join(where) or "the document"
        if isinstance(part, int):
            if not isinstance(node, list):
                raise ConfigError(key, f"unknown key path: {here} is not a list")
            if part >= len(node):
                raise ConfigError(key, f"unknown key path: {here} has {len(node)} "
                                       f"entr{'y' if len(node) == 1 else 'ies'}")
            node = node[part]
        else:
            if not isinstance(node, dict):
                raise ConfigError(key, f"unknown key path: {here} is not a table")
            if part not in node:
                if not create:
                    raise ConfigError(key, f"unknown key path: no {part!r} in {here}")
                node[part] = {}
            node = node[part]
        where.append(str(part))
    leaf = parts[-1]
    if isinstance(leaf, int) or not isinstance(node, dict):
        raise ConfigError(key, f"unknown key path: {'.'.join(where) or 'the document'} "
                               f"is not a table of values")
    return node, leaf


def check_key(doc: dict, key: str, value) -> None:
    """Check that ``key`` names a value of the configuration, before any work.

    A key present in the document must hold a number (not a table or a list); an absent
    one (an optional key such as ``patches.0.piezo.max_voltage``) is accepted when the
    project's validation does not reject its name as unknown.

    Parameters
    ----------
    doc : dict
        The raw TOML document.
    key : str
        Dotted key.
    value : int or float
        A value it will take (used to probe an absent key).

    Raises
    ------
    ConfigError
        ``KEY: unknown key path ...`` naming the key.
    """
    node, leaf = _walk(copy.deepcopy(doc), key, create=True)
    if leaf in node:
        current = node[leaf]
        if isinstance(current, (dict, list)):
            raise ConfigError(key, f"unknown key path: it holds a "
                                   f"{'table' if isinstance(current, dict) else 'list'}, "
                                   f"not a number")
        return
    probe = copy.deepcopy(doc)
    node, leaf = _walk(probe, key, create=True)
    node[leaf] = value
    try:
        parse_config(probe)
    except ConfigError as exc:
        # The key itself, or a table made on the way to it, is not in the schema.
        ours = config_key(key)
        if exc.rule.startswith("unknown key") and (exc.key == ours
                                                   or ours.startswith(exc.key + ".")):
            raise ConfigError(key, f"unknown key path ({exc.key}: {exc.rule})") from None


def value_at(doc: dict, key: str):
    """The value ``key`` holds in ``doc`` (``None`` where absent).

    Parameters
    ----------
    doc : dict
        The raw TOML document.
    key : str
        Dotted key.
    """
    node, leaf = _walk(copy.deepcopy(doc), key, create=True)
    return node.get(leaf)


def apply_values(doc: dict, values: dict) -> dict:
    """A copy of ``doc`` with each dotted key set to its value.

    A value takes the type of the number it replaces: an integral value replacing an
    integer (``mesh.elements``) stays an integer, any value replacing a float is a float;
    anything else is left for :func:`acld.model.config.parse_config` to judge.

    Parameters
    ----------
    doc : dict
        The raw TOML document (not modified).
    values : dict
        ``{dotted key: number}``.

    Returns
    -------
    dict
    """
    out = copy.deepcopy(doc)
    for key, value in values.items():
        node, leaf = _walk(out, key, create=True)
        current = node.get(leaf)
        if isinstance(current, bool):
            pass
        elif isinstance(current, int) and isinstance(value, float) and value.is_integer():
            value = int(value)
        elif isinstance(current, float) and isinstance(value, int):
            value = float(value)
        node[leaf] = value
    return out


# --------------------------------------------------------------------------- variations


@dataclass(frozen=True)
class Variation:
    """One ``--vary``: a dotted key and the values it takes, in order.

    Attributes
    ----------
    key : str
    values : tuple of int or float
    """

    key: str
    values: tuple


def _parse_number(option: str, token: str):
    token = token.strip()
    try:
        value = int(token)
    except ValueError:
        try:
            value = float(token)
        except ValueError:
            raise ModelError(f"{option}: must be a number (got {token!r})") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise ModelError(f"{option}: must be finite (got {token!r})")
    return value


def _split_assignment(text: str, option: str) -> tuple[str, str]:
    if not isinstance(text, str) or "=" not in text:
        raise ModelError(f"{option}: must be KEY=VALUES (got {text!r})")
    key, spec = text.split("=", 1)
    key, spec = key.strip(), spec.strip()
    if not key or not spec:
        raise ModelError(f"{option}: must be KEY=VALUES (got {text!r})")
    _components(key)
    return key, spec


def parse_vary(text: str, option: str = "--vary") -> Variation:
    """Parse ``KEY=START:STOP:NUM`` (``NUM`` evenly spaced values, ends included) or
    ``KEY=v1,v2,...``.

    Parameters
    ----------
    text : str
    option : str
        Option name for messages.

    Returns
    -------
    Variation

    Raises
    ------
    ModelError
        Naming the option and the rule.
    """
    key, spec = _split_assignment(text, option)
    name = f"{option} {key}"
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise ModelError(f"{name}: must be START:STOP:NUM or v1,v2,... (got {spec!r})")
        start, stop = (float(_parse_number(name, p)) for p in parts[:2])
        count = _parse_number(f"{name} NUM", parts[2])
        if isinstance(count, float) and count.is_integer():
            count = int(count)  # "1e3" is a count; so is "1e9", refused by the cap below
        count = integer(f"{name} NUM", count, minimum=1, maximum=MAX_POINTS)
        values = tuple(float(v) for v in np.linspace(start, stop, count))
    else:
        values = tuple(_parse_number(name, v) for v in spec.split(","))
    return Variation(key, values)


def parse_bounds(text: str, option: str = "--vary") -> tuple[str, float, float]:
    """Parse ``KEY=LOW:HIGH`` (a box edge of :mod:`acld.study.optimise`).

    Parameters
    ----------
    text : str
    option : str
        Option name for messages.

    Returns
    -------
    tuple
        ``(key, low, high)`` with ``low < high``.
    """
    key, spec = _split_assignment(text, option)
    parts = spec.split(":")
    if len(parts) != 2:
        raise ModelError(f"{option} {key}: must be LOW:HIGH (got {spec!r})")
    low, high = (float(_parse_number(f"{option} {key}", p)) for p in parts)
    if not low < high:
        raise ModelError(f"{option} {key}: LOW must be below HIGH (got {spec!r})")
    return key, low, high


def grid(variations) -> list[dict]:
    """Every combination of the variations' values, the last varying fastest.

    Parameters
    ----------
    variations : sequence of Variation

    Returns
    -------
    list of dict
        ``{dotted key: value}`` per point, in grid order.
    """
    keys = [v.key for v in variations]
    size = math.prod(len(v.values) for v in variations)
    if size > MAX_POINTS:
        raise ModelError(f"--vary: the grid has {size} points, more than {MAX_POINTS}")
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise ModelError(f"--vary {dup}: given more than once")
    return [dict(zip(keys, combo)) for combo in itertools.product(*(v.values for v in variations))]
