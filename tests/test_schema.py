"""``acld.model.config.SCHEMA`` (what the reference documentation lists) against the
validator itself: the same keys per table, the same ranges, the same required keys.

The reference is the validator's behaviour, provoked from outside: an unknown key makes it
list the keys it allows; a value out of range makes it state the range it enforces; a
missing required key makes it say so.
"""

from __future__ import annotations

import copy
import re
import tomllib
from importlib import resources

import pytest

from acld.errors import ConfigError
from acld.model.config import SCHEMA, parse_config


def _base() -> dict:
    """Structure 1 with every optional key present, so each table is reachable."""
    text = resources.files("acld.data").joinpath("structure1.toml").read_text()
    doc = tomllib.loads(text)
    doc["mesh"]["max_element_length"] = 0.05
    doc["patches"][0]["viscoelastic"]["width"] = 0.0127
    doc["patches"][0]["piezo"]["width"] = 0.0127
    doc["patches"][0]["piezo"]["max_voltage"] = 300.0
    doc["beam"]["supports"] = "clamped-free"
    doc["load"] = {"position": 0.2}
    # A second, passive patch, so that [patches.constraint] is reachable too.
    passive = {"start": 0.17, "length": 0.0654,
               "viscoelastic": dict(doc["patches"][0]["viscoelastic"]),
               "constraint": {"thickness": 0.0005, "youngs_modulus": 7.0e10,
                              "density": 2700.0, "width": 0.0127}}
    doc["patches"].append(passive)
    # A third, ADF patch (model = "adf"), so that its terms' table is reachable too.
    adf = copy.deepcopy(passive)
    adf.update(start=0.0, length=0.05)
    del adf["viscoelastic"]["ghm"]
    adf["viscoelastic"].update(model="adf", adf=[{"delta": 5.0, "omega": 2.0e3}])
    doc["patches"].append(adf)
    return doc


#: Keys that only an ADF layer has (the ADF patch, index 2, holds them).
_ADF_KEYS = {"adf"}


def _patch_index(table: str, name: str = "") -> int:
    """The passive patch (index 1) holds [patches.constraint], the ADF patch (2) the ADF
    keys; the active one the rest."""
    if table.startswith("patches.viscoelastic.adf") or (table == "patches.viscoelastic"
                                                        and name in _ADF_KEYS):
        return 2
    return 1 if table.startswith("patches.constraint") else 0


def _table(doc: dict, table: str, name: str = "") -> dict:
    node = doc
    for part in filter(None, table.split(".")):
        node = node[part]
        if isinstance(node, list):
            node = node[_patch_index(table, name) if part == "patches" else 0]
    return node


def _full_key(table: str, name: str) -> str:
    """The key as the validator's messages spell it: patches[0].viscoelastic.ghm[0].alpha."""
    parts = table.split(".") if table else []
    index = {"patches": _patch_index(table, name), "ghm": 0, "adf": 0}
    spelled = ".".join(f"{p}[{index[p]}]" if p in index else p for p in parts)
    return f"{spelled}.{name}" if spelled else name


TABLES = sorted({k.table for k in SCHEMA if k.table})
#: Keys the validator sees (the others are resolved when a file is read).
VALIDATED = [k for k in SCHEMA if not k.on_load]


def test_base_document_is_valid():
    parse_config(_base())


@pytest.mark.parametrize("table", TABLES)
def test_schema_lists_exactly_the_keys_the_validator_allows(table):
    doc = _base()
    _table(doc, table)["zz_unknown"] = 1.0
    with pytest.raises(ConfigError) as err:
        parse_config(doc)
    allowed = re.search(r"allowed: ([^)]*)\)", str(err.value)).group(1).split(", ")
    tables = {t for t in TABLES if t.startswith(table + ".")}
    children = {t[len(table) + 1:].split(".")[0] for t in tables}
    listed = {k.name for k in VALIDATED if k.table == table}
    # A sub-table ([patches.piezo]) is a key of its parent; "ghm" is listed as a key.
    assert set(allowed) == listed | children


def test_schema_tables_are_the_top_level_ones():
    doc = _base()
    doc["zz_unknown"] = {}
    with pytest.raises(ConfigError, match="allowed: ") as err:
        parse_config(doc)
    allowed = set(re.search(r"allowed: ([^)]*)\)", str(err.value)).group(1).split(", "))
    assert allowed == {t.split(".")[0] for t in TABLES} | {k.name for k in SCHEMA
                                                          if k.table == ""}


BOUNDED = [k for k in SCHEMA if k.bounds is not None]


@pytest.mark.parametrize("key", BOUNDED, ids=lambda k: f"{k.table}.{k.name}")
def test_schema_range_is_the_enforced_range(key):
    low, high = key.bounds
    if key.name == "elements":
        # Integers, with their own wording: the ends are accepted, one beyond refused.
        for value, ok in ((low, True), (high, True), (low - 1, False), (high + 1, False)):
            doc = _base()
            del doc["mesh"]["max_element_length"]
            doc["mesh"]["elements"] = value
            if ok:
                parse_config(doc)
            else:
                with pytest.raises(ConfigError, match=re.escape("mesh.elements")):
                    parse_config(doc)
        return
    for value in (high * 10, low / 10):
        doc = _base()
        _table(doc, key.table, key.name)[key.name] = value
        with pytest.raises(ConfigError) as err:
            parse_config(doc)
        message = str(err.value)
        assert _full_key(key.table, key.name) in message
        assert f"{low:g}..{high:g}" in message


def test_keys_resolved_on_load_are_refused_by_the_validator():
    # parse_config never expands them: it names each as resolved when a file is read.
    for key in (k for k in SCHEMA if k.on_load):
        doc = _base()
        _table(doc, key.table, key.name)[key.name] = "x"
        with pytest.raises(ConfigError, match="resolved when a configuration file is read"):
            parse_config(doc)


@pytest.mark.parametrize("key", VALIDATED, ids=lambda k: f"{k.table}.{k.name}")
def test_schema_required_keys_are_the_validator_required_keys(key):
    doc = _base()
    table = _table(doc, key.table, key.name)
    # The base has every required key; an optional one it lacks is trivially optional.
    assert key.name in table or key.default is not None
    table.pop(key.name, None)
    if key.default is None:
        with pytest.raises(ConfigError, match="is required"):
            parse_config(doc)
    else:
        parse_config(doc)
