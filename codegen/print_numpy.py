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


def _bind_and_compute(code: KernelCode, printer, array: str) -> list[str]:
    """Lines naming each used parameter (a column of ``array``), then the temporaries."""
    lines = [f"    {p.name} = {array}[:, {k}]"
             for k, p in enumerate(code.spec.parameters) if p in code.used]
    return lines + [f"    {symbol.name} = {printer.doprint(expr)}"
                    for symbol, expr in code.temporaries]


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
    lines += _bind_and_compute(code, printer, "params")
    for key, expr in code.slots:
        lines.append(f"    out{_index(key)} = {printer.doprint(expr)}")
    for target, source in code.mirrors:
        lines.append(f"    out{_index(target)} = out{_index(source)}")
    lines.append("    return out")
    return "\n".join(lines) + "\n"


def print_series_function(code: KernelCode, variable, scale, doc: str) -> str:
    """Return the source of ``name(x, scale, terms) = scale * (1 + sum_k f(x, term_k))``.

    The form of a GHM (or Prony) series such as Eq. (18): ``code`` is the lowered
    per-term expression ``f``, its parameters the columns of ``terms`` (one row per term),
    ``variable`` broadcast over its own shape (complex), the sum taken over the terms.

    Parameters
    ----------
    code : KernelCode
        The lowered per-term expression (a 1 x 1 matrix).
    variable, scale : sympy.Symbol
        The free variable (complex, any shape) and the overall factor (scalar).
    doc : str
        The docstring after the summary line (sections, indented by four spaces).
    """
    spec = code.spec
    if spec.output_shape != (1,):
        raise ValueError(f"{spec.name}: a series term must be 1 x 1, got {spec.output_shape}")
    printer = _Printer({"fully_qualified_modules": True})
    x, g = variable.name, scale.name
    lines = [
        f"def {spec.name}({x}, {g}, terms):",
        f'    """{spec.summary}',
        "",
        doc.rstrip(),
        '    """',
        f"    terms = _check_params(terms, {len(spec.parameters)}, {spec.name!r})",
        f"    {x} = numpy.asarray({x}, dtype=numpy.complex128)[..., None]",
    ]
    lines += _bind_and_compute(code, printer, "terms")
    (_, term), = code.slots
    lines.append(f"    return {g} * (1.0 + numpy.sum({printer.doprint(term)}, axis=-1))")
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


def print_module(header: str, codes: list[KernelCode], constants: dict[str, str],
                 extra: tuple[str, ...] = ()) -> str:
    """Return a whole NumPy module: header, constants, helpers, kernels, then ``extra``.

    Parameters
    ----------
    header : str
        The signature header (comment lines).
    codes : list of KernelCode
        The kernels, in output order.
    constants : dict
        Module-level name -> source of its value.
    extra : tuple of str
        Further function sources (e.g. from :func:`print_series_function`).
    """
    parts = [header, '"""Generated element and GHM kernels (NumPy backend)."""', "",
             "import numpy", ""]
    for name, value in constants.items():
        parts.append(f"{name} = {value}")
    parts.append(_HELPERS)
    for code in codes:
        parts.append("")
        parts.append(print_function(code))
    for source in extra:
        parts.append("")
        parts.append(source)
    return "\n".join(parts).rstrip() + "\n"
