"""Stage 2 (represent): a kernel as named parameters, an output shape and CSE'd code.

Input: SymPy matrices from the derivation. Output: :class:`KernelCode`, the common
subexpressions and the non-zero output slots, independent of any target language.
Both printers (``print_numpy``, ``print_c``) take a ``KernelCode`` and nothing else,
so the two backends cannot disagree on order, CSE or which entries are zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp


@dataclass(frozen=True)
class KernelSpec:
    """What to generate.

    Attributes
    ----------
    name : str
        Function name in every backend.
    summary : str
        One-line docstring.
    parameters : tuple of sympy.Symbol
        Column order of the ``(n, len(parameters))`` input array.
    expression : sympy.Matrix
        Per-row output; a column vector is emitted as ``(n, rows)``, any other shape as
        ``(n, rows, cols)``.
    symmetric : bool
        Compute the upper triangle only and mirror it.
    """

    name: str
    summary: str
    parameters: tuple
    expression: sp.Matrix
    symmetric: bool = False

    @property
    def output_shape(self) -> tuple[int, ...]:
        rows, cols = self.expression.shape
        return (rows,) if cols == 1 else (rows, cols)


@dataclass(frozen=True)
class KernelCode:
    """A kernel after common-subexpression elimination.

    Attributes
    ----------
    spec : KernelSpec
    temporaries : tuple of (sympy.Symbol, sympy.Expr)
        Assignments in evaluation order.
    slots : tuple of (tuple of int, sympy.Expr)
        Output index (without the element axis) and its value; entries not listed are 0.
    mirrors : tuple of (tuple of int, tuple of int)
        ``(target, source)`` pairs copied after the slots (symmetric kernels).
    """

    spec: KernelSpec
    temporaries: tuple
    slots: tuple
    mirrors: tuple

    @property
    def used(self) -> frozenset:
        """Parameters that the kernel actually reads."""
        exprs = [e for _, e in self.temporaries] + [e for _, e in self.slots]
        return frozenset().union(*(sp.sympify(e).free_symbols for e in exprs))


def lower(spec: KernelSpec) -> KernelCode:
    """Apply CSE to the non-zero entries of ``spec.expression`` in a fixed order."""
    rows, cols = spec.expression.shape
    vector = cols == 1
    keys, values, mirrors = [], [], []
    for i in range(rows):
        for j in range(cols):
            value = spec.expression[i, j]
            if spec.symmetric and j < i:
                if value != 0:
                    mirrors.append(((i, j), (j, i)))
                continue
            if value != 0:
                keys.append((i,) if vector else (i, j))
                values.append(value)
    if spec.symmetric:
        asymmetric = [(i, j) for i in range(rows) for j in range(i)
                      if sp.simplify(spec.expression[i, j] - spec.expression[j, i]) != 0]
        if asymmetric:
            raise ValueError(f"{spec.name}: declared symmetric but differs at {asymmetric}")
    temporaries, reduced = sp.cse(values, symbols=sp.numbered_symbols("t"))
    return KernelCode(spec=spec, temporaries=tuple(temporaries),
                      slots=tuple(zip(keys, reduced)), mirrors=tuple(mirrors))
