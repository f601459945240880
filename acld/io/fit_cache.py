"""GHM fits of modulus tables made on load (``[patches.viscoelastic] data``), and their
cache.

Fits are cached as small JSON files in the user's cache folder (:func:`cache_dir`):
``$ACLD_CACHE_DIR``, else ``$XDG_CACHE_HOME/acld/ghm-fits``, else
``~/.cache/acld/ghm-fits``. Not next to the data: measured data often lives in read-only or
version-controlled folders, which a cache would clutter, and the key (the data's SHA-256,
the fit's options and the fitting code's own hash) does not depend on where the file is. A
cache entry is read with the shared checks (:mod:`acld.io.reading`); one that cannot be
read or written is skipped: the fit is made again, never an error.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path

from acld.errors import ConfigError, InputFileError
from acld.io.modulus_data import ModulusTable, read_modulus_table
from acld.io.reading import read_text

#: Largest cache entry read (bytes): an entry is a few hundred bytes.
MAX_CACHE_BYTES = 1 << 16
CACHE_FORMAT = 1
#: Fits computed in this process (a cache hit does not count): evidence for the tests.
fits_computed = 0


def cache_dir() -> Path:
    """The folder of cached fits (module docstring)."""
    if os.environ.get("ACLD_CACHE_DIR"):
        return Path(os.environ["ACLD_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "acld" / "ghm-fits"


def _fitter_hash() -> str:
    # A change of the fitting code (a better optimiser) makes earlier entries stale.
    from acld.study import ghm_fit, ghm_problem, ghm_starts, ghm_terms, master_curve

    digest = hashlib.sha256()
    for module in (ghm_fit, ghm_problem, ghm_terms, ghm_starts, master_curve):
        digest.update(Path(module.__file__).read_bytes())
    return digest.hexdigest()


def cache_key(table: ModulusTable, options: dict) -> str:
    """The cache key of a fit: the data's hash, the fit's options, the fitting code.

    Parameters
    ----------
    table : ModulusTable
    options : dict
        The fit's options (terms, Poisson's ratio, ...), JSON-serialisable.
    """
    text = json.dumps({"format": CACHE_FORMAT, "data": table.sha256, "options": options,
                       "fitter": _fitter_hash()}, sort_keys=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _cache_read(path: Path) -> dict | None:
    try:  # absent, not a regular file, too large, not UTF-8 or not JSON: a miss
        entry = json.loads(read_text(path, MAX_CACHE_BYTES, InputFileError, "a cache entry"))
    except (InputFileError, ValueError):
        return None
    if not (isinstance(entry, dict) and entry.get("format") == CACHE_FORMAT):
        return None
    layer = entry.get("layer")
    # A damaged entry is refitted rather than reported as a value the user never wrote;
    # the values are checked again by the configuration's schema.
    ok = (isinstance(layer, dict) and _positive(layer.get("g_inf"))
          and isinstance(layer.get("ghm"), list) and layer["ghm"]
          and all(isinstance(t, dict) and set(t) == {"alpha", "zeta", "omega"}
                  and all(map(_positive, t.values())) for t in layer["ghm"])
          and isinstance(layer.get("fit"), dict))
    return layer if ok else None


def _positive(value) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value) and value > 0)


def _cache_write(path: Path, layer: dict) -> None:
    from acld.errors import OutputError
    from acld.io.files import write_text_atomic

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, json.dumps({"format": CACHE_FORMAT, "layer": layer},
                                           sort_keys=True), "cache")
    except (OSError, OutputError):
        pass  # an unwritable cache only costs the fit again next time


# --------------------------------------------------------------------------- fit on load


def fitted_layer_keys(path: str | Path, terms, poisson_ratio: float | None,
                      reference_temperature: float | None = None,
                      memo: dict | None = None, shift_model: str = "wlf") -> dict:
    """The ``g_inf``, ``ghm`` and ``fit`` keys of a viscoelastic layer fitted to a data
    file (and ``temperature_shift`` where the data has several temperatures), from the
    cache where it holds this fit.

    Parameters
    ----------
    path : str or pathlib.Path
        The modulus table.
    terms : int or "auto"
        GHM terms (:func:`acld.study.ghm_fit.fit_ghm`).
    poisson_ratio : float or None
        For extension data.
    reference_temperature : float or None
        Of a master curve (degC; default: the middle measured temperature).
    shift_model : {"wlf", "arrhenius"}
        Of a master curve.
    memo : dict or None
        Fits already made for this load (two patches of one data file fit once, also
        where the cache cannot be written).

    Returns
    -------
    dict
        Plain TOML-like values.
    """
    global fits_computed
    table = read_modulus_table(path, poisson_ratio)
    if len(table.temperatures) == 1 and reference_temperature not in (None,
                                                                      table.temperatures[0]):
        # The terms describe the data's temperature: that is the shift's reference.
        raise ConfigError("reference_temperature", f"must be the temperature the data was "
                                                   f"measured at ({table.temperatures[0]:g} "
                                                   f"degC; got {reference_temperature:g})")
    options = {"terms": terms, "poisson_ratio": poisson_ratio,
               "reference_temperature": reference_temperature, "shift_model": shift_model}
    key = cache_key(table, options)
    memo = {} if memo is None else memo
    if key in memo:
        return memo[key]
    entry = cache_dir() / f"{key}.json"
    layer = _cache_read(entry)
    if layer is None:
        layer = _fit_table(table, terms, reference_temperature, shift_model)
        fits_computed += 1
        _cache_write(entry, layer)
    memo[key] = layer
    return layer


def _fit_table(table: ModulusTable, terms, reference_temperature, shift_model) -> dict:
    from acld.study.ghm_fit import fit_ghm
    from acld.study.master_curve import fit_master_curve

    layer = {}
    if len(table.temperatures) > 1:
        master = fit_master_curve(table, terms=terms,
                                  reference_temperature=reference_temperature,
                                  model=shift_model)
        fit = master.fit
        layer["temperature_shift"] = master.shift_table()
    else:
        fit = fit_ghm(*table.isotherm(), terms=terms)
    layer["g_inf"] = fit.g_inf
    layer["ghm"] = fit.ghm_table()
    layer["fit"] = {"data": table.path, "sha256": table.sha256, "n_terms": fit.n_terms,
                    "n_points": int(table.frequency_hz.size),
                    "max_modulus_error": fit.max_modulus_error,
                    "rms_modulus_error": fit.rms_modulus_error,
                    "max_loss_factor_error": fit.max_loss_factor_error,
                    "rms_loss_factor_error": fit.rms_loss_factor_error}
    return layer
