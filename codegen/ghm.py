"""Stage 1 (derive): the Golla-Hughes-McTavish (GHM) model, paper Eqs. (18)-(22).

Input: the number of GHM terms. Output: the complex shear modulus ``G*(s)`` and the
per-term coefficients that scale the dissipation blocks of Eq. (22):

- mass block      ``alpha_k / omega_k**2 * Lambda``
- damping block   ``2 alpha_k zeta_k / omega_k * Lambda``
- stiffness block ``alpha_k * Lambda`` and coupling ``-alpha_k * R``

with ``Lambda = G_inf Lambda_v`` and ``R = R_v Lambda`` (the positive spectrum of the
assembled shear stiffness ``K_v = R_v Lambda_v R_v^T``).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

s = sp.Symbol("s")
g_inf = sp.Symbol("g_inf", positive=True)
alpha, zeta, omega = sp.symbols("alpha zeta omega", positive=True)

#: Argument order of the generated per-term kernel: one row per GHM term.
GHM_TERM_PARAMETERS: tuple[sp.Symbol, ...] = (alpha, zeta, omega)


def term_symbols(n_terms: int) -> list[tuple[sp.Symbol, sp.Symbol, sp.Symbol]]:
    """Return ``(alpha_k, zeta_k, omega_k)`` for ``k = 1..n_terms``."""
    return [sp.symbols(f"alpha_{k} zeta_{k} omega_{k}", positive=True)
            for k in range(1, n_terms + 1)]


def modulus_term(a, z, w) -> sp.Expr:
    """One mini-oscillator of Eq. (18), without the factor ``G_inf``."""
    return a * (s**2 + 2 * z * w * s) / (s**2 + 2 * z * w * s + w**2)


def shear_modulus(n_terms: int) -> sp.Expr:
    """``G*(s)`` of Eq. (18) with ``n_terms`` mini-oscillators."""
    return g_inf * (1 + sum(modulus_term(*t) for t in term_symbols(n_terms)))


@dataclass(frozen=True)
class GHMTermCoefficients:
    """Scalar factors of one term's blocks in Eq. (22).

    Attributes
    ----------
    mass, damping, stiffness : sympy.Expr
        Factors multiplying ``Lambda`` in the term's mass, damping and stiffness blocks;
        ``stiffness`` also multiplies ``-R`` in the coupling blocks.
    """

    mass: sp.Expr
    damping: sp.Expr
    stiffness: sp.Expr

    def as_matrix(self) -> sp.Matrix:
        """The three factors as a 3x1 matrix, in the order mass, damping, stiffness."""
        return sp.Matrix([self.mass, self.damping, self.stiffness])


def derive_term_coefficients(a=alpha, z=zeta, w=omega) -> GHMTermCoefficients:
    """Read the block factors off the dissipation coordinate's equation, Eq. (20).

    ``z_k = omega_k**2 / (s**2 + 2 zeta_k omega_k s + omega_k**2) x`` is rewritten as
    ``(s**2/omega_k**2 + 2 zeta_k/omega_k s + 1) z_k = x`` and scaled by ``alpha_k``
    so that the augmented stiffness matrix stays symmetric.
    """
    denominator = sp.Poly(sp.expand(a * (s**2 + 2 * z * w * s + w**2) / w**2), s)
    m, c, k = (denominator.coeff_monomial(s**p) for p in (2, 1, 0))
    return GHMTermCoefficients(mass=sp.simplify(m), damping=sp.simplify(c),
                               stiffness=sp.simplify(k))


def ghm_matrices(n_terms: int, mass: sp.Matrix, stiffness: sp.Matrix,
                 r_v: sp.Matrix, lambda_v: sp.Matrix):
    """Assemble the augmented ``M, D, K`` of Eq. (22) from symbolic blocks.

    Parameters
    ----------
    n_terms : int
        Number of GHM terms.
    mass, stiffness : sympy.Matrix
        ``n x n`` structural mass and elastic stiffness.
    r_v : sympy.Matrix
        ``n x r`` orthonormal eigenvectors of ``K_v`` with positive eigenvalues.
    lambda_v : sympy.Matrix
        ``r x r`` diagonal matrix of those eigenvalues.

    Returns
    -------
    tuple of sympy.Matrix
        ``(M, D, K)``, each of size ``n + n_terms * r``.
    """
    n, r = r_v.shape
    lam = g_inf * lambda_v
    big_r = r_v * lam
    size = n + n_terms * r
    m_aug, d_aug, k_aug = (sp.zeros(size, size) for _ in range(3))
    k_v = r_v * lambda_v * r_v.T
    m_aug[:n, :n] = mass
    terms = term_symbols(n_terms)
    k_aug[:n, :n] = stiffness + g_inf * (1 + sum(t[0] for t in terms)) * k_v
    for index, (a, z, w) in enumerate(terms):
        c = derive_term_coefficients(a, z, w)
        lo, hi = n + index * r, n + (index + 1) * r
        m_aug[lo:hi, lo:hi] = c.mass * lam
        d_aug[lo:hi, lo:hi] = c.damping * lam
        k_aug[lo:hi, lo:hi] = c.stiffness * lam
        k_aug[:n, lo:hi] = -c.stiffness * big_r
        k_aug[lo:hi, :n] = -c.stiffness * big_r.T
    return m_aug, d_aug, k_aug
