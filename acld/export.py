"""Export of a reduced model to ``.npz`` and back, for use in other analyses.

Arrays: ``A``, ``B`` (columns: voltage of each patch in V, then the disturbance in N),
``C`` (rows: tip displacement in m, tip velocity in m/s), ``D``, ``frequencies_hz``,
``damping_ratios``, ``eigenvalues``, ``state_scale``, and ``metadata`` (a JSON string:
the configuration, normalisation, reference values, condensation figures, names).
Files are written atomically: a failed write leaves no file.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .errors import AcldError
from .files import write_atomic
from .models import ReducedModel

FORMAT_VERSION = 1


def save_model(model: ReducedModel, path: str | Path) -> Path:
    """Write ``model`` to ``path`` (``.npz``) atomically.

    Parameters
    ----------
    model : ReducedModel
    path : str or pathlib.Path

    Returns
    -------
    pathlib.Path
    """
    meta = {
        "format_version": FORMAT_VERSION,
        "normalisation": model.normalisation,
        "static_correction": model.static_correction,
        "voltage_scale": model.voltage_scale,
        "reference_displacement": model.reference_displacement,
        "input_names": list(model.input_names),
        "output_names": list(model.output_names),
        "state_names": list(model.state_names),
        **model.metadata,
    }
    arrays = dict(A=model.a, B=model.b, C=model.c, D=model.d,
                  frequencies_hz=model.frequencies_hz, damping_ratios=model.damping_ratios,
                  eigenvalues=model.eigenvalues, state_scale=model.state_scale,
                  metadata=np.array(json.dumps(meta)))
    return write_atomic(path, lambda f: np.savez(f, **arrays))


def load_model(path: str | Path) -> ReducedModel:
    """Read a model written by :func:`save_model` (or ``acld reduce``).

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    ReducedModel
        ``.to_statespace()`` gives a ``scipy.signal.StateSpace``.

    Raises
    ------
    AcldError
        If the file is missing or not an acld model.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise AcldError(f"{path}: file not found") from None
    except (OSError, ValueError) as exc:
        raise AcldError(f"{path}: not a readable .npz file ({exc})") from None
    required = {"A", "B", "C", "D", "frequencies_hz", "damping_ratios", "eigenvalues",
                "state_scale", "metadata"}
    missing = sorted(required - set(arrays))
    if missing:
        raise AcldError(f"{path}: not an acld model (missing {', '.join(missing)})")
    meta = json.loads(str(arrays["metadata"]))
    if meta.get("format_version") != FORMAT_VERSION:
        raise AcldError(f"{path}: unsupported format version {meta.get('format_version')}")
    keys = ("format_version", "normalisation", "static_correction", "voltage_scale",
            "reference_displacement", "input_names", "output_names", "state_names")
    rest = {k: v for k, v in meta.items() if k not in keys}
    return ReducedModel(
        a=arrays["A"], b=arrays["B"], c=arrays["C"], d=arrays["D"],
        eigenvalues=arrays["eigenvalues"], frequencies_hz=arrays["frequencies_hz"],
        damping_ratios=arrays["damping_ratios"], state_scale=arrays["state_scale"],
        voltage_scale=float(meta["voltage_scale"]),
        reference_displacement=float(meta.get("reference_displacement", 1.0)),
        normalisation=meta["normalisation"],
        static_correction=bool(meta["static_correction"]),
        input_names=tuple(meta["input_names"]), output_names=tuple(meta["output_names"]),
        state_names=tuple(meta["state_names"]), metadata=rest)
