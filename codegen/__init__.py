"""acld's symbolic-to-numeric generator (a development tool; the runtime never imports it).

The pipeline, each stage with its input and output:

1. derive   (``element``, ``ghm``): symbols -> exact SymPy element matrices (Eqs. 3-15)
   and GHM blocks (Eqs. 18-22).
1b. verify  (``verify``): derivation -> symbolic proofs (symmetry, PSD with the
   rigid-body null space, textbook blocks, total mass, piezo work, GHM elimination).
2. lower    (``kernel``): matrices -> :class:`~codegen.kernel.KernelCode` (CSE, fixed
   argument order, non-zero slots).
3. print    (``print_numpy``, ``print_c``): KernelCode -> NumPy / C99 source.
4. generate (``generate``): sources + signature header -> ``generated/``.

Run ``python -m codegen generate``, ``python -m codegen verify`` or
``python -m codegen check``.
"""
