"""acld: active constrained layer damping (ACLD) cantilever beams.

The runtime pipeline, one module per stage::

    config   TOML -> BeamConfig            (acld.config)
    mesh     BeamConfig -> Mesh            (acld.mesh)
    assemble Mesh -> StructuralMatrices    (acld.assemble, generated kernels)
    ghm      StructuralMatrices -> GHMModel (acld.ghm)
    modal    GHMModel -> ModalResult       (acld.modal)

The element kernels are generated from a SymPy derivation (``codegen/``) into
``acld.generated``; importing acld never imports SymPy or CasADi.
"""

from __future__ import annotations

from .assemble import StructuralMatrices, assemble
from .config import BeamConfig, load_config, loads_config, paper_config, parse_config
from .errors import AcldError, ConfigError, ModelError, NumericalError
from .ghm import GHMModel, build_ghm
from .mesh import Mesh, build_mesh
from .modal import ModalResult, modal_analysis
from .pipeline import Reduction, build_model, full_modes, reduce_model

__version__ = "0.1.0"

__all__ = [
    "AcldError", "BeamConfig", "ConfigError", "GHMModel", "Mesh", "ModalResult", "ModelError",
    "NumericalError", "StructuralMatrices", "assemble", "build_ghm", "build_mesh",
    "build_model", "full_modes", "load_config", "loads_config", "modal_analysis",
    "paper_config", "parse_config",
]
