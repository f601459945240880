"""Stage 1b (verify): symbolic proofs that the derivation is what the paper states.

Every check is exact (rational arithmetic on symbols); none evaluates at sample points.
``run_all()`` returns the checks by name with a pass flag and a short reason, and
``python -m codegen verify`` prints them and exits non-zero on any failure.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

from . import element as el
from . import adf, ghm


@dataclass(frozen=True)
class Check:
    """Outcome of one symbolic check."""

    name: str
    passed: bool
    detail: str


def _is_zero_matrix(m: sp.Matrix) -> bool:
    return all(sp.simplify(v) == 0 for v in m)


def check_symmetry(d: el.ElementDerivation) -> Check:
    """Every element matrix and every layer term is symmetric."""
    bad = [name for name, m in {**d.layer_terms, "K": d.stiffness, "Kv": d.shear_stiffness,
                                "M": d.mass, "K_beam": d.beam_stiffness,
                                "M_beam": d.beam_mass}.items()
           if not _is_zero_matrix(m - m.T)]
    return Check("symmetry", not bad, f"asymmetric: {bad}" if bad else "all symmetric")


def check_shape_functions() -> Check:
    """Nodal interpolation, ``N_theta = dN_w/dx``, and Eqs. (1)-(2) from the geometry."""
    n = el.shape_functions()
    x, le = el.x, el.le
    problems = []
    if not _is_zero_matrix(n["N_theta"] - n["N_w"].diff(x)):
        problems.append("N_theta != dN_w/dx")
    eye = sp.eye(8)
    expected = {("N_w", 0): eye[0, :], ("N_theta", 0): eye[1, :], ("N_b", 0): eye[2, :],
                ("N_p", 0): eye[3, :], ("N_w", le): eye[4, :], ("N_theta", le): eye[5, :],
                ("N_b", le): eye[6, :], ("N_p", le): eye[7, :]}
    for (name, at), row in expected.items():
        if not _is_zero_matrix(n[name].subs(x, at) - row):
            problems.append(f"{name}({at}) is not nodal")
    # Interfaces: top of the base beam and bottom of the piezo layer (Fig. 2).
    u_1 = n["N_b"] - el.t_b / 2 * n["N_theta"]
    u_2 = n["N_p"] + el.t_p / 2 * n["N_theta"]
    if not _is_zero_matrix(n["N_v"] - (u_1 + u_2) / 2):
        problems.append("N_v is not the VEM mid-plane displacement (Eq. 1)")
    if not _is_zero_matrix(n["N_beta"] - ((u_2 - u_1) / el.t_v + n["N_theta"])):
        problems.append("N_beta is not the VEM shear strain (Eq. 2)")
    return Check("shape functions", not problems, "; ".join(problems) or
                 "nodal; N_theta = N_w'; N_v and N_beta follow from the interfaces")


def _gauss_3(f: Callable[[sp.Expr], sp.Matrix]) -> sp.Matrix:
    """Three-point Gauss-Legendre on [0, le]: exact for polynomials of degree <= 5."""
    le = el.le
    points = [(-sp.sqrt(sp.Rational(3, 5)), sp.Rational(5, 9)), (0, sp.Rational(8, 9)),
              (sp.sqrt(sp.Rational(3, 5)), sp.Rational(5, 9))]
    return sum((w * le / 2 * f(le / 2 * (1 + xi)) for xi, w in points), sp.zeros(8, 8))


def check_stiffness_null_space(d: el.ElementDerivation) -> Check:
    """``K + G K_v`` is PSD with exactly the three rigid-body modes as null space.

    PSD: the derived matrix equals a Gauss sum ``sum_g w_g B_g^T D B_g`` with positive
    weights and a positive diagonal ``D`` (a sum of Gram matrices). Null space: it is the
    null space of the polynomial coefficients of ``B``, which must be spanned by the
    transverse translation, the rigid rotation (``u_p - u_b = -d theta``) and the common
    axial translation.
    """
    n = el.shape_functions()
    x = el.x
    g = sp.Symbol("G", positive=True)
    strain = sp.Matrix.vstack(n["N_b"].diff(x), n["N_w"].diff(x, 2), n["N_p"].diff(x),
                              n["N_beta"])
    modulus = sp.diag(el.E_b * el.b_b * el.t_b,
                      el.E_b * el.b_b * el.t_b**3 / 12 + el.E_p * el.b_p * el.t_p**3 / 12,
                      el.E_p * el.b_p * el.t_p, g * el.b_v * el.t_v)
    total = d.stiffness + g * d.shear_stiffness
    gram = _gauss_3(lambda at: (strain.T * modulus * strain).subs(x, at))
    problems = []
    if not _is_zero_matrix(total - gram):
        problems.append("K + G Kv is not the Gram sum (not shown PSD)")
    coefficients = sp.Matrix.vstack(*[
        sp.Matrix([[sp.Poly(strain[r, c], x).coeff_monomial(x**k) for c in range(8)]])
        for r in range(strain.rows) for k in range(3)])
    depth = (el.t_p + el.t_b) / 2 + el.t_v
    rigid = {
        "transverse translation": sp.Matrix([1, 0, 0, 0, 1, 0, 0, 0]),
        "rigid rotation": sp.Matrix([0, 1, 0, -depth, el.le, 1, 0, -depth]),
        "axial translation": sp.Matrix([0, 0, 1, 1, 0, 0, 1, 1]),
    }
    for name, r in rigid.items():
        if not _is_zero_matrix(total * r):
            problems.append(f"{name} is not in the null space")
    rank = coefficients.rank(simplify=True)
    if rank != 5:
        problems.append(f"rank {rank}, expected 5 (8 DOFs - 3 rigid modes)")
    return Check("stiffness null space", not problems, "; ".join(problems) or
                 "PSD (Gram sum), rank 5, null space = 3 rigid-body modes")


def check_textbook_blocks(d: el.ElementDerivation) -> Check:
    """Bending, axial and transverse-mass blocks equal the textbook beam matrices."""
    le = el.le
    l2 = le**2
    bending = sp.Matrix([[12, 6 * le, -12, 6 * le], [6 * le, 4 * l2, -6 * le, 2 * l2],
                         [-12, -6 * le, 12, -6 * le], [6 * le, 2 * l2, -6 * le, 4 * l2]]) / le**3
    consistent = sp.Matrix([[156, 22 * le, 54, -13 * le], [22 * le, 4 * l2, 13 * le, -3 * l2],
                            [54, 13 * le, 156, -22 * le], [-13 * le, -3 * l2, -22 * le, 4 * l2]]
                           ) * le / 420
    bar_k = sp.Matrix([[1, -1], [-1, 1]]) / le
    bar_m = sp.Matrix([[2, 1], [1, 2]]) * le / 6
    w, u_b = [0, 1, 4, 5], [2, 6]
    ei = el.E_b * el.b_b * el.t_b**3 / 12
    ea = el.E_b * el.b_b * el.t_b
    rho_a = el.rho_b * el.b_b * el.t_b
    t = d.layer_terms
    pairs = {
        "K_bb": (t["K_bb"].extract(w, w), ei * bending),
        "K_eb": (t["K_eb"].extract(u_b, u_b), ea * bar_k),
        "M_bb": (t["M_bb"].extract(w, w), rho_a * consistent),
        "M_eb": (t["M_eb"].extract(u_b, u_b), rho_a * bar_m),
        "beam K": (d.beam_stiffness.extract([0, 1, 3, 4], [0, 1, 3, 4]), ei * bending),
        "beam M": (d.beam_mass.extract([0, 1, 3, 4], [0, 1, 3, 4]), rho_a * consistent),
    }
    bad = [k for k, (got, want) in pairs.items() if not _is_zero_matrix(got - want)]
    return Check("textbook blocks", not bad, f"differ: {bad}" if bad else
                 "EI/l^3[12 6l ...], EA/l[1 -1], rhoAl/420[156 ...], rhoAl/6[2 1]")


def check_total_mass(d: el.ElementDerivation) -> Check:
    """Rigid transverse and axial translations carry the element's total mass."""
    total = (el.rho_b * el.b_b * el.t_b + el.rho_v * el.b_v * el.t_v
             + el.rho_p * el.b_p * el.t_p) * el.le
    transverse = sp.Matrix([1, 0, 0, 0, 1, 0, 0, 0])
    axial = sp.Matrix([0, 0, 1, 1, 0, 0, 1, 1])
    beam_total = el.rho_b * el.b_b * el.t_b * el.le
    beam_w = sp.Matrix([1, 0, 0, 1, 0, 0])
    beam_u = sp.Matrix([0, 0, 1, 0, 0, 1])
    problems = [name for name, value, want in [
        ("transverse", (transverse.T * d.mass * transverse)[0], total),
        ("axial", (axial.T * d.mass * axial)[0], total),
        ("beam transverse", (beam_w.T * d.beam_mass * beam_w)[0], beam_total),
        ("beam axial", (beam_u.T * d.beam_mass * beam_u)[0], beam_total),
    ] if sp.simplify(value - want) != 0]
    return Check("total mass", not problems, f"wrong: {problems}" if problems else
                 "q^T M q = (rho_b A_b + rho_v A_v + rho_p A_p) le for rigid translations")


def check_piezo_force(d: el.ElementDerivation) -> Check:
    """Force per volt = virtual work of the free strain ``d31 V / t_p`` on the piezo."""
    n = el.shape_functions()
    strain_per_volt = el.d31 / el.t_p
    work = (el.E_p * el.b_p * el.t_p * strain_per_volt
            * n["N_p"].diff(el.x).T).applyfunc(lambda e: sp.integrate(e, (el.x, 0, el.le)))
    ok = _is_zero_matrix(work - d.piezo_force)
    return Check("piezo force", ok, "f_c = int E_p A_p (d31/t_p) N_p' dx on u_pi, u_pj"
                 if ok else "f_c differs from the virtual work of the free strain")


def check_charge_reciprocity(d: el.ElementDerivation) -> Check:
    """The charge row is the transpose of the force per volt (Maxwell-Betti reciprocity).

    Both come from one electric enthalpy of the layer, ``H = int b_p t_p (c S^2 / 2 -
    e S E - eps E^2 / 2) dx`` with ``c = E_p``, ``e = E_p d31``, ``S = N_p' q`` and
    ``E = V / t_p`` (the sign of ``T = dH/dS = c (S - d31 E)``, free strain ``d31 V / t_p``,
    is the force's). The force per volt is ``f = -d2H/(dq dV)`` (N/V) and the charge
    ``Q = -dH/dV = (dQ/dq) q + C_p V`` (``D = -dH/dE``); so ``dQ/dq = f^T`` (C/m = N/V),
    and the part removed by the charge amplifier is exactly ``C_p = eps b_p le / t_p``.
    The derived row must equal both, and give ``E_p d31 b_p (u_p(le) - u_p(0))``.
    """
    n = el.shape_functions()
    x, le = el.x, el.le
    q = sp.Matrix(sp.symbols("q0:8", real=True))
    v, eps = sp.Symbol("V", real=True), sp.Symbol("epsilon_33", positive=True)
    strain = (n["N_p"].diff(x) * q)[0]
    field = v / el.t_p
    density = (el.E_p * strain**2 / 2 - el.E_p * el.d31 * strain * field
               - eps * field**2 / 2)
    enthalpy = sp.integrate(sp.expand(el.b_p * el.t_p * density), (x, 0, le))
    force = sp.Matrix([-sp.diff(enthalpy, v, qi) for qi in q])
    charge = -sp.diff(enthalpy, v)
    row = sp.Matrix([[sp.diff(charge, qi) for qi in q]])
    problems = []
    if not _is_zero_matrix(force - d.piezo_force):
        problems.append("f != -d2H/dq dV")
    if not _is_zero_matrix(row - d.piezo_charge):
        problems.append("dQ/dq from the enthalpy != the derived charge row")
    if not _is_zero_matrix(d.piezo_charge - d.piezo_force.T):
        problems.append("charge row != force per volt transposed")
    if sp.simplify(charge - (row * q)[0] - eps * el.b_p * le / el.t_p * v) != 0:
        problems.append("the removed part is not C_p V")
    ends = (n["N_p"].subs(x, le) - n["N_p"].subs(x, 0)) * q
    if sp.simplify((d.piezo_charge * q)[0] - el.E_p * el.d31 * el.b_p * ends[0]) != 0:
        problems.append("Q != E_p d31 b_p (u_p(le) - u_p(0))")
    return Check("charge reciprocity", not problems, "; ".join(problems) or
                 "dQ/dq = f^T from one enthalpy (C/m = N/V), Q = E_p d31 b_p "
                 "(u_p(le) - u_p(0)) + C_p V, C_p = eps b_p le / t_p removed")


def check_passive_element(d: el.ElementDerivation) -> Check:
    """The passive constrained-layer element (:mod:`codegen.passive`, derived on its own
    symbols) equals the piezo element's mechanical part with the piezo's properties
    renamed; that part does not involve ``d31``, and the force per volt vanishes at
    ``d31 = 0``. So the treated kernels with ``d31 = 0`` are the passive element."""
    from . import passive

    p = passive.derive_passive_element()
    rename = {el.E_p: passive.E_c, el.t_p: passive.t_c, el.b_p: passive.b_c,
              el.rho_p: passive.rho_c}
    problems = []
    for name, ours in (("K", d.stiffness), ("Kv", d.shear_stiffness), ("M", d.mass)):
        if el.d31 in ours.free_symbols:
            problems.append(f"{name} depends on d31")
        if not _is_zero_matrix((ours.subs(rename) - p[name]).applyfunc(sp.expand)):
            problems.append(f"{name} differs from the passive element's")
    if not _is_zero_matrix(d.piezo_force.subs(el.d31, 0)):
        problems.append("the force per volt is not zero at d31 = 0")
    return Check("passive element", not problems, "; ".join(problems) or
                 "K, Kv, M = the passive layer's energies; no d31; f_c(d31 = 0) = 0")


def check_shear_factorisation(d: el.ElementDerivation) -> Check:
    """``K_v^e = S^T G S`` exactly, with ``S`` the shear strain at three points and ``G``
    the quadratic Lagrange Gram matrix (positive definite): the sparse GHM coupling."""
    problems = []
    s, g = d.shear_strain, d.shear_gram
    if not _is_zero_matrix(s.T * g * s - d.shear_stiffness):
        problems.append("S^T G S != K_v")
    basis = el.quadratic_lagrange_basis()
    for i, p in enumerate(el.SHEAR_STRAIN_POINTS):
        if not _is_zero_matrix(basis.subs(el.x, p * el.le) - sp.eye(3)[i, :]):
            problems.append(f"Lagrange basis is not nodal at {p} le")
    minors = [sp.factor(g[:k, :k].det()) for k in (1, 2, 3)]
    if not all(m.is_positive for m in minors):
        problems.append(f"G is not positive definite (leading minors {minors})")
    return Check("shear factorisation", not problems, "; ".join(problems) or
                 "K_v = S^T G S with G positive definite (leading minors > 0)")


def check_ghm_limits(max_terms: int = 3) -> Check:
    """``G*(0) = G_inf`` and ``G*(inf) = G_inf (1 + sum a_k)``, for 1..max_terms terms."""
    problems = []
    for n in range(1, max_terms + 1):
        g = ghm.shear_modulus(n)
        alphas = sum(t[0] for t in ghm.term_symbols(n))
        if sp.simplify(g.subs(ghm.s, 0) - ghm.g_inf) != 0:
            problems.append(f"G*(0) != G_inf for N={n}")
        if sp.simplify(sp.limit(g, ghm.s, sp.oo) - ghm.g_inf * (1 + alphas)) != 0:
            problems.append(f"G*(inf) wrong for N={n}")
    return Check("GHM limits", not problems, "; ".join(problems) or
                 f"G*(0) = G_inf, G*(oo) = G_inf(1 + sum a_k) for N = 1..{max_terms}")


def check_ghm_elimination(max_terms: int = 3) -> Check:
    """Eliminating the dissipation coordinates of Eq. (22) gives back Eq. (19).

    On a generic 3-DOF structure (symbolic symmetric ``M``, ``K_e``) with a rank-2 ``K_v``
    (rational orthonormal ``R_v``, symbolic positive eigenvalues), the Schur complement of
    ``s^2 M + s D + K`` on the physical block must equal ``s^2 M + K_e + G*(s) K_v``.
    """
    s = ghm.s
    m = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"m{min(i, j)}{max(i, j)}"))
    k = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"k{min(i, j)}{max(i, j)}"))
    r_v = sp.Matrix([[1, 2], [2, 1], [2, -2]]) / 3
    lambda_v = sp.diag(*sp.symbols("lambda1 lambda2", positive=True))
    k_v = r_v * lambda_v * r_v.T
    problems = []
    for n in range(1, max_terms + 1):
        m_aug, d_aug, k_aug = ghm.ghm_matrices(n, m, k, r_v, lambda_v)
        dyn = s**2 * m_aug + s * d_aug + k_aug
        a, b, c = dyn[:3, :3], dyn[:3, 3:], dyn[3:, 3:]
        # c is diagonal: its inverse is exact and cheap.
        c_inv = sp.diag(*[1 / c[i, i] for i in range(c.rows)])
        schur = a - b * c_inv * b.T
        expected = s**2 * m + k + ghm.shear_modulus(n) * k_v
        if not _is_zero_matrix((schur - expected).applyfunc(sp.cancel)):
            problems.append(f"N={n}")
    return Check("GHM elimination", not problems,
                 f"Schur complement differs for {problems}" if problems else
                 f"Schur complement = s^2 M + K_e + G*(s) K_v for N = 1..{max_terms}")


def check_adf_elimination(max_terms: int = 3) -> Check:
    """Eliminating the anelastic coordinates gives ``s^2 M + K_e + G*(s) K_v``, and the
    modulus has its limits ``G*(0) = G_R``, ``G*(oo) = G_R (1 + sum Delta_k)``.

    On a generic 3-DOF structure with a symbolic rank-2 strain factor (``S`` 2 x 3, ``G``
    symmetric 2 x 2), the Schur complement of ``s^2 M + s D + K`` on the physical block;
    the anelastic mass is zero (first-order coordinates).
    """
    s = ghm.s
    m = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"m{min(i, j)}{max(i, j)}"))
    k = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"k{min(i, j)}{max(i, j)}"))
    strain = sp.Matrix(2, 3, lambda i, j: sp.Symbol(f"s{i}{j}"))
    gram = sp.Matrix(2, 2, lambda i, j: sp.Symbol(f"g{min(i, j)}{max(i, j)}"))
    k_v = strain.T * gram * strain
    problems = []
    for n in range(1, max_terms + 1):
        g = adf.shear_modulus(n)
        if sp.simplify(g.subs(s, 0) - adf.g_r) != 0:
            problems.append(f"G*(0) != G_R for N={n}")
        deltas = sum(t[0] for t in adf.term_symbols(n))
        if sp.simplify(sp.limit(g, s, sp.oo) - adf.g_r * (1 + deltas)) != 0:
            problems.append(f"G*(oo) wrong for N={n}")
        m_aug, d_aug, k_aug = adf.adf_matrices(n, m, k, strain, gram)
        if not _is_zero_matrix(m_aug[3:, :]):
            problems.append(f"anelastic mass not zero for N={n}")
        dyn = s**2 * m_aug + s * d_aug + k_aug
        a, b, c = dyn[:3, :3], dyn[:3, 3:], dyn[3:, 3:]
        # c is block diagonal, one 2 x 2 block per field: invert block by block.
        c_inv = sp.diag(*[c[2 * i:2 * i + 2, 2 * i:2 * i + 2].inv() for i in range(n)])
        schur = a - b * c_inv * b.T
        expected = s**2 * m + k + g * k_v
        if not _is_zero_matrix((schur - expected).applyfunc(sp.cancel)):
            problems.append(f"Schur complement differs for N={n}")
    return Check("ADF elimination", not problems, "; ".join(problems) or
                 f"M_zz = 0; Schur complement = s^2 M + K_e + G*(s) K_v; G*(0) = G_R, "
                 f"G*(oo) = G_R(1 + sum Delta_k) for N = 1..{max_terms}")


def run_all() -> list[Check]:
    """Run every check; derive each element once."""
    from . import verify_free

    d = el.derive_element()
    f = verify_free.free.derive_free_element()
    return [check_symmetry(d), check_shape_functions(), check_stiffness_null_space(d),
            check_textbook_blocks(d), check_total_mass(d), check_piezo_force(d),
            check_charge_reciprocity(d), check_passive_element(d),
            check_shear_factorisation(d), *verify_free.free_checks(d, f), check_ghm_limits(),
            check_ghm_elimination(), check_adf_elimination()]
