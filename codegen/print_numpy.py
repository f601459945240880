"""Stage 3 (print, NumPy backend): one vectorised function per kernel.

Input: :class:`codegen.kernel.KernelCode`. Output: Python source. Each parameter is a
column of the ``(n, P)`` input; every expression is evaluated once over the element axis.
"""

from __future__ import annotations

from sympy.printing.numpy import NumPyPrinter

from .kernel import KernelCode


class _Printer(NumPyPrinter):
    # Parameters are arrays named after their symbol; plain names keep the code readable.
    def _print_Symbol(self, expr):
        return expr.name


def _index(key: tuple[int, ...]) -> str:
    return "[:, " + ", ".join(str(k) for k in key) + "]"


def print_function(code: KernelCode) -> str:
    """Return the source of one NumPy kernel function."""
    spec = code.spec
    printer = _Printer({"fully_qualified_modules": True})
    n_par = len(spec.parameters)
    shape = ", ".join(str(s) for s in spec.output_shape)
    names = ", ".join(p.name for p in spec.parameters)
    lines = [
        f"def {spec.name}(params, out=None):",
        f'    """{spec.summary}',
        "",
        "    Parameters",
        "    ----------",
        f"    params : array_like, shape (n, {n_par})",
        f"        Columns: {names}.",
        f"    out : numpy.ndarray, shape (n, {shape}), optional",
        "        Written in place when given.",
        "",
        "    Returns",
        "    -------",
        f"    numpy.ndarray, shape (n, {shape})",
        '    """',
        f"    params = _check_params(params, {n_par}, {spec.name!r})",
        f"    out = _prepare_out(out, (params.shape[0], {shape}), {spec.name!r})",
    ]
    for k, p in enumerate(spec.parameters):
        if p in code.used:
            lines.append(f"    {p.name} = params[:, {k}]")
    for symbol, expr in code.temporaries:
        lines.append(f"    {symbol.name} = {printer.doprint(expr)}")
    for key, expr in code.slots:
        lines.append(f"    out{_index(key)} = {printer.doprint(expr)}")
    for target, source in code.mirrors:
        lines.append(f"    out{_index(target)} = out{_index(source)}")
    lines.append("    return out")
    return "\n".join(lines) + "\n"


_HELPERS = '''
def _check_params(params, n_columns, name):
    params = numpy.ascontiguousarray(params, dtype=numpy.float64)
    if params.ndim != 2 or params.shape[1] != n_columns:
        raise ValueError(f"{name}: params must have shape (n, {n_columns}), got {params.shape}")
    return params


def _prepare_out(out, shape, name):
    if out is None:
        return numpy.zeros(shape)
    if out.shape != shape or out.dtype != numpy.float64:
        raise ValueError(f"{name}: out must be float64 with shape {shape}, got {out.shape}")
    out[...] = 0.0
    return out
'''


def print_module(header: str, codes: list[KernelCode], constants: dict[str, str]) -> str:
    """Return a whole NumPy module: header, constants, helpers and kernels."""
    parts = [header, '"""Generated element and GHM kernels (NumPy backend)."""', "",
             "import numpy", ""]
    for name, value in constants.items():
        parts.append(f"{name} = {value}")
    parts.append(_HELPERS)
    for code in codes:
        parts.append("")
        parts.append(print_function(code))
    return "\n".join(parts).rstrip() + "\n"
