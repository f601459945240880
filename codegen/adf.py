"""Stage 1 (derive): Lesieutre's anelastic displacement fields (ADF), Lesieutre and
Bianchini (1995), the second viscoelastic model beside GHM (:mod:`codegen.ghm`).

Input: the number of ADF fields. Output: the complex shear modulus
``G*(s) = G_R (1 + sum_k Delta_k s / (s + Omega_k))`` (``G_R`` the relaxed modulus, in
the configuration's ``g_inf``) and the per-field factors of the anelastic blocks on the
sparse strain factor ``K_v = S^T G S`` (``acld.model.ghm``):

- mass block      ``0`` (the anelastic coordinates are first order)
- damping block   ``Delta_k / Omega_k G_R G``
- stiffness block ``Delta_k G_R G`` and coupling ``-Delta_k G_R S^T G``
- physical block  ``K_e + G_R (1 + sum Delta_k) K_v``

Each field ``z_k = Omega_k / (s + Omega_k) S x`` obeys ``(s / Omega_k + 1) z_k = S x``,
scaled by ``Delta_k`` so that the augmented stiffness stays symmetric. The factors have
the GHM kernel's layout (mass, damping, stiffness), so one assembly serves both models.
"""

from __future__ import annotations

import sympy as sp

from .ghm import GHMTermCoefficients, s

g_r = sp.Symbol("g_r", positive=True)
delta, omega = sp.symbols("delta omega", positive=True)

#: Argument order of the generated per-field kernel: one row per ADF field.
ADF_TERM_PARAMETERS: tuple[sp.Symbol, ...] = (delta, omega)


def term_symbols(n_terms: int) -> list[tuple[sp.Symbol, sp.Symbol]]:
    """Return ``(Delta_k, Omega_k)`` for ``k = 1..n_terms``."""
    return [sp.symbols(f"delta_{k} omega_{k}", positive=True) for k in range(1, n_terms + 1)]


def modulus_term(dl, w) -> sp.Expr:
    """One anelastic field's share of ``G*(s)``, without the factor ``G_R``."""
    return dl * s / (s + w)


def shear_modulus(n_terms: int) -> sp.Expr:
    """``G*(s)`` with ``n_terms`` anelastic fields."""
    return g_r * (1 + sum(modulus_term(*t) for t in term_symbols(n_terms)))


def derive_term_coefficients(dl=delta, w=omega) -> GHMTermCoefficients:
    """Read the block factors off the field's equation ``Delta (s / Omega + 1) z = Delta S x``
    (mass: the ``s**2`` coefficient, zero)."""
    poly = sp.Poly(sp.expand(dl * (s + w) / w), s)
    m, c, k = (poly.coeff_monomial(s**p) for p in (2, 1, 0))
    return GHMTermCoefficients(mass=sp.simplify(m), damping=sp.simplify(c),
                               stiffness=sp.simplify(k))


def adf_matrices(n_terms: int, mass: sp.Matrix, stiffness: sp.Matrix,
                 strain: sp.Matrix, gram: sp.Matrix):
    """Assemble the augmented ``M, D, K`` on the strain factor ``K_v = S^T G S``.

    Parameters
    ----------
    n_terms : int
        Number of ADF fields.
    mass, stiffness : sympy.Matrix
        ``n x n`` structural mass and elastic stiffness.
    strain : sympy.Matrix
        ``S``, ``r x n``.
    gram : sympy.Matrix
        ``G``, ``r x r`` symmetric.

    Returns
    -------
    tuple of sympy.Matrix
        ``(M, D, K)``, each of size ``n + n_terms * r``.
    """
    r, n = strain.shape
    g = g_r * gram
    size = n + n_terms * r
    m_aug, d_aug, k_aug = (sp.zeros(size, size) for _ in range(3))
    m_aug[:n, :n] = mass
    terms = term_symbols(n_terms)
    k_aug[:n, :n] = stiffness + g_r * (1 + sum(t[0] for t in terms)) * strain.T * gram * strain
    for index, (dl, w) in enumerate(terms):
        c = derive_term_coefficients(dl, w)
        lo, hi = n + index * r, n + (index + 1) * r
        m_aug[lo:hi, lo:hi] = c.mass * g
        d_aug[lo:hi, lo:hi] = c.damping * g
        k_aug[lo:hi, lo:hi] = c.stiffness * g
        k_aug[:n, lo:hi] = -c.stiffness * strain.T * g
        k_aug[lo:hi, :n] = -c.stiffness * g * strain
    return m_aug, d_aug, k_aug
