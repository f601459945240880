"""Stage 3 (print, C backend): the same kernels as C99 functions.

Input: :class:`codegen.kernel.KernelCode`. Output: a ``.c`` source and a ``.h`` header.
Every kernel has one signature, ``void name(long n, const double *restrict params,
double *restrict out)``, with ``params`` row-major ``(n, P)`` and ``out`` row-major over
the element axis, exactly the arrays the NumPy backend takes and returns.
"""

from __future__ import annotations

import math

import sympy as sp
from sympy.printing.c import C99CodePrinter

from .kernel import KernelCode

CDEF_BEGIN = "/* cdef begin */"
CDEF_END = "/* cdef end */"


class _Printer(C99CodePrinter):
    # Small integer powers as products: pow() is a library call at -O2 without fast-math.
    def _print_Pow(self, expr):
        base, exp = expr.as_base_exp()
        if exp.is_Integer and 1 < abs(int(exp)) <= 4:
            product = "*".join([self.parenthesize(base, 1000)] * abs(int(exp)))
            return f"({product})" if exp > 0 else f"(1.0/({product}))"
        return super()._print_Pow(expr)


def _flat(key: tuple[int, ...], shape: tuple[int, ...]) -> int:
    return sum(k * math.prod(shape[i + 1:]) for i, k in enumerate(key))


def prototype(code: KernelCode, restrict: bool = True) -> str:
    """The C prototype; ``restrict`` is left out of the cffi declaration."""
    q = " restrict" if restrict else ""
    return f"void {code.spec.name}(long n, const double *{q} params, double *{q} out)"


def print_function(code: KernelCode) -> str:
    """Return the C definition of one kernel."""
    spec = code.spec
    printer = _Printer()
    shape = spec.output_shape
    size = math.prod(shape)
    npar = len(spec.parameters)
    assigned = {_flat(k, shape) for k, _ in code.slots}
    assigned |= {_flat(t, shape) for t, _ in code.mirrors}
    lines = [f"/* {spec.summary} */", prototype(code) + "\n{",
             "    for (long e = 0; e < n; ++e) {",
             f"        const double *p = params + e * {npar};",
             f"        double *o = out + e * {size};"]
    for k, par in enumerate(spec.parameters):
        if par in code.used:
            lines.append(f"        const double {par.name} = p[{k}];")
    for symbol, expr in code.temporaries:
        lines.append(f"        const double {symbol.name} = {printer.doprint(expr)};")
    for key, expr in code.slots:
        lines.append(f"        o[{_flat(key, shape)}] = {printer.doprint(sp.sympify(expr))};")
    for target, source in code.mirrors:
        lines.append(f"        o[{_flat(target, shape)}] = o[{_flat(source, shape)}];")
    for flat in range(size):
        if flat not in assigned:
            lines.append(f"        o[{flat}] = 0.0;")
    lines += ["    }", "}"]
    return "\n".join(lines) + "\n"


def print_header(header: str, codes: list[KernelCode], guard: str) -> str:
    """Return the ``.h`` file; the block between the cdef markers is what cffi reads."""
    lines = [header, f"#ifndef {guard}", f"#define {guard}", "", CDEF_BEGIN]
    lines += [prototype(c, restrict=False) + ";" for c in codes]
    lines += [CDEF_END, "", f"#endif /* {guard} */"]
    return "\n".join(lines) + "\n"


def print_source(header: str, codes: list[KernelCode], include: str) -> str:
    """Return the ``.c`` file."""
    parts = [header, "#include <math.h>", f'#include "{include}"', ""]
    parts += [print_function(c) for c in codes]
    return "\n".join(parts).rstrip() + "\n"
