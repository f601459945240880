"""acld: active constrained layer damping (ACLD) cantilever beams.

The runtime pipeline, one module per stage::

    config   TOML -> BeamConfig            (acld.config)
    mesh     BeamConfig -> Mesh            (acld.mesh)
    assemble Mesh -> StructuralMatrices    (acld.assemble, generated kernels)
    ghm      StructuralMatrices -> GHMModel (acld.ghm)
    modal    GHMModel -> ModalResult       (acld.modal)
    reduce   GHMModel -> CondensedModel -> ReducedModel (acld.condense, acld.truncate)
    control  ReducedModel -> (K, S, E)     (acld.control)
    tune     ReducedModel -> TuningResult  (acld.objectives, acld.tune)
    simulate ReducedModel, K -> Response   (acld.simulate, acld.excitations)
    report   everything -> report.md       (acld.report)

The element kernels are generated from a SymPy derivation (``codegen/``) into
``acld.generated``; importing acld never imports SymPy or CasADi.
"""

from __future__ import annotations

from .assemble import StructuralMatrices, assemble
from .config import BeamConfig, load_config, loads_config, paper_config, parse_config
from .errors import AcldError, ConfigError, ModelError, NumericalError, OutputError
from .ghm import GHMModel, build_ghm
from .mesh import Mesh, build_mesh
from .modal import ModalResult, modal_analysis
from .pipeline import Reduction, build_model, full_modes, reduce_model  # noqa: F401


def lqr(a, b, q, r, method: str = "scipy"):
    """Linear quadratic regulator; see :func:`acld.control.lqr`.

    Parameters
    ----------
    a, b, q, r : array_like
        State matrix, input matrix, state weight, input weight.
    method : {"scipy", "casadi"}

    Returns
    -------
    tuple
        ``(K, S, E)``: gain, Riccati solution, closed-loop eigenvalues.
    """
    from .control import lqr as _lqr

    return _lqr(a, b, q, r, method=method)


def load_model(path):
    """Read a reduced model written by ``acld reduce``; see :func:`acld.export.load_model`.

    Parameters
    ----------
    path : str or pathlib.Path
    """
    from .export import load_model as _load_model

    return _load_model(path)

__version__ = "0.1.0"

__all__ = [
    "AcldError", "BeamConfig", "ConfigError", "GHMModel", "Mesh", "ModalResult", "ModelError",
    "NumericalError", "OutputError", "StructuralMatrices", "assemble", "build_ghm", "build_mesh",
    "build_model", "full_modes", "load_config", "loads_config", "modal_analysis",
    "paper_config", "parse_config", "Reduction", "reduce_model", "lqr", "load_model",
]
