"""acld: active constrained layer damping (ACLD) cantilever beams.

The runtime pipeline, one folder per stage::

    config   TOML -> BeamConfig            (acld.model.config)
    mesh     BeamConfig -> Mesh            (acld.model.mesh)
    assemble Mesh -> StructuralMatrices    (acld.model.assemble, generated kernels)
    ghm      StructuralMatrices -> GHMModel (acld.model.ghm)
    modes    GHMModel -> ModeSet           (acld.modes.spectrum: dense or sparse, refined)
    reduce   GHMModel, ModeSet -> ReducedModel (acld.reduce.truncate; the paper's route through
             acld.reduce.condense on request)
    control  ReducedModel -> (K, S, E)     (acld.control.lqr)
    tune     ReducedModel -> TuningResult  (acld.control.objectives, acld.control.tune)
    simulate ReducedModel, K -> Response   (acld.response.simulate, acld.response.excitations)
    report   everything -> report.md       (acld.report)

The element kernels are generated from a SymPy derivation (``codegen/``) into
``acld.generated``; importing acld never imports SymPy or CasADi.
"""

from __future__ import annotations

import importlib
import sys
import types

# The stages are imported on first use (PEP 562), so that ``acld --help`` and
# ``acld --version`` cost no NumPy/SciPy import; ``from acld import build_model`` and
# ``acld.build_model`` work as before.
_LAZY = {
    "StructuralMatrices": "model.assemble", "assemble": "model.assemble",
    "BeamConfig": "model.config", "load_config": "model.config", "loads_config": "model.config",
    "paper_config": "model.config", "parse_config": "model.config",
    "AcldError": "errors", "ConfigError": "errors", "ModelError": "errors",
    "NumericalError": "errors", "OutputError": "errors",
    "GHMModel": "model.ghm", "build_ghm": "model.ghm",
    "Mesh": "model.mesh", "build_mesh": "model.mesh",
    "ModalResult": "modes.modal", "modal_analysis": "modes.modal",
    "Reduction": "pipeline", "build_model": "pipeline", "full_modes": "pipeline",
    "model_modes": "pipeline", "reduce_model": "pipeline",
    "ModeSet": "modes.spectrum", "ReducedModel": "reduce.models", "StateSpaceModel": "reduce.models",
    "ModelFileError": "errors", "InputFileError": "errors",
}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


class _Package(types.ModuleType):
    """The ``acld`` package object.

    Importing a submodule binds it on its package; where a public function has its
    module's name (``acld.model.assemble``), the function is kept, as an eager
    ``from .assemble import assemble`` would.
    """

    def __setattr__(self, name, value):
        if isinstance(value, types.ModuleType) and name in _LAZY and hasattr(value, name):
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def lqr(a, b, q, r, method: str | None = "auto"):
    """Linear quadratic regulator; see :func:`acld.control.lqr.lqr`.

    Parameters
    ----------
    a, b, q, r : array_like
        State matrix, input matrix, state weight, input weight.
    method : {"auto", None, "scipy", "slycot", "casadi"}
        Riccati solver; ``"auto"`` (or ``None``): SLICOT where installed, then SciPy
        where SLICOT's answer fails the verification.

    Returns
    -------
    tuple
        ``(K, S, E)``: gain, Riccati solution, closed-loop eigenvalues.
    """
    from acld.control.lqr import lqr as _lqr

    return _lqr(a, b, q, r, method=method)


def load_model(path):
    """Read a reduced model written by ``acld reduce``; see :func:`acld.io.model.load_model`.

    Parameters
    ----------
    path : str or pathlib.Path
    """
    from acld.io.model import load_model as _load_model

    return _load_model(path)


__version__ = "0.1.0"

__all__ = [
    "AcldError", "BeamConfig", "ConfigError", "GHMModel", "Mesh", "ModalResult", "ModelError",
    "NumericalError", "OutputError", "StructuralMatrices", "assemble", "build_ghm", "build_mesh",
    "build_model", "full_modes", "load_config", "loads_config", "modal_analysis",
    "paper_config", "parse_config", "Reduction", "reduce_model", "lqr", "load_model",
    "model_modes", "ModeSet", "ReducedModel", "StateSpaceModel", "ModelFileError",
    "InputFileError",
]
