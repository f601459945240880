"""Element kernel backends: ``"numpy"`` (reference) and ``"c"`` (compiled accelerator).

Both take the same ``(n, P)`` parameter arrays and return the same stacked arrays; the C
backend is ``generated/kernels.c`` compiled by cffi at install time into
``acld._kernels_c``. Nothing is compiled at import time: if the extension is absent, the
default falls back to NumPy and ``"c"`` raises a clear error.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .errors import ModelError
from .generated import kernels as _numpy_kernels

BACKENDS = ("numpy", "c")
KERNELS = _numpy_kernels.KERNELS

try:  # the compiled extension exists only in an installed package
    from . import _kernels_c  # type: ignore[attr-defined]
except ImportError:  # pragma: no cover - depends on the install
    _kernels_c = None


def c_available() -> bool:
    """Whether the compiled C kernels are importable."""
    return _kernels_c is not None


def default_backend() -> str:
    """``"c"`` when the extension is built, else ``"numpy"``."""
    return "c" if c_available() else "numpy"


def _c_kernel(name: str):
    ffi, lib = _kernels_c.ffi, _kernels_c.lib
    function = getattr(lib, name)
    shape = tuple(_numpy_kernels.OUTPUT_SHAPES[name])
    n_columns = _numpy_kernels.PARAMETER_COUNTS[name]

    def kernel(params, out=None):
        params = np.ascontiguousarray(params, dtype=np.float64)
        if params.ndim != 2 or params.shape[1] != n_columns:
            raise ValueError(f"{name}: params must have shape (n, {n_columns}), "
                             f"got {params.shape}")
        full = (params.shape[0], *shape)
        if out is None:
            out = np.empty(full)
        elif out.shape != full or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError(f"{name}: out must be C-contiguous float64 {full}")
        if params.shape[0]:
            function(params.shape[0], ffi.from_buffer("double[]", params),
                     ffi.from_buffer("double[]", out))
        return out

    kernel.__name__ = name
    kernel.__doc__ = getattr(_numpy_kernels, name).__doc__
    return kernel


_C_NAMESPACE = None


def get_kernels(backend: str | None = None) -> SimpleNamespace:
    """Return the kernel functions of one backend.

    Parameters
    ----------
    backend : {"numpy", "c"}, optional
        Default: :func:`default_backend`.

    Returns
    -------
    types.SimpleNamespace
        One attribute per name in ``KERNELS``, each ``f(params, out=None) -> ndarray``.

    Raises
    ------
    ModelError
        For an unknown backend, or ``"c"`` when the extension is not built.
    """
    global _C_NAMESPACE
    backend = default_backend() if backend is None else backend
    if backend == "numpy":
        return SimpleNamespace(**{k: getattr(_numpy_kernels, k) for k in KERNELS})
    if backend == "c":
        if not c_available():
            raise ModelError("backend 'c': the compiled kernels are not built; "
                             "install the package with pip (`make install`)")
        if _C_NAMESPACE is None:
            _C_NAMESPACE = SimpleNamespace(**{k: _c_kernel(k) for k in KERNELS})
        return _C_NAMESPACE
    raise ModelError(f"backend: unknown {backend!r} (choose from {', '.join(BACKENDS)})")
