"""Riccati solutions that prove themselves: the CAREX benchmark (tests/carex.py) against
its exact solutions and an extended-precision Newton iteration written here, the
condition estimate against the exact one, refinement of perturbed solutions, refusals with
their figures, and a 100-state beam where every solver's raw answer is off."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

import acld
from acld.control import care_solvers, riccati, riccati_check
from acld.control.lqr import lqr
from acld.errors import NumericalError
from tests import carex

SOLVERS = ["scipy", "schur",
           pytest.param("slycot", marks=pytest.mark.skipif(not riccati.slycot_available(),
                                                           reason="slycot not installed"))]
#: The examples that take seconds (n = 421 by three solvers): slow suite.
SLOW = (20,)
TOL = riccati.FORWARD_TOLERANCE


def _case(number):
    built = carex.case(number)
    if built is None:
        pytest.skip(f"CAREX {number} needs SciPy's data file")
    return built


def _newton_mp(a, b, q, r, x0, digits=40, steps=8):
    """Kleinman's Newton iteration in ``digits``-digit arithmetic (mpmath), each
    Lyapunov equation solved through its Kronecker form: independent of acld's Schur-basis
    solves and of double rounding. For n <= 4 (16 unknowns) it takes a fraction of a
    second."""
    import mpmath as mp

    with mp.workdps(digits):
        n = a.shape[0]
        am, bm, qm, rm = (mp.matrix(m.tolist()) for m in (a, b, q, r))
        g = bm * mp.inverse(rm) * bm.T
        x = mp.matrix(x0.tolist())
        for _ in range(steps):
            a_cl = am - g * x
            res = am.T * x + x * am - x * g * x + qm
            kron = mp.zeros(n * n, n * n)
            for i, j, k in itertools.product(range(n), repeat=3):
                kron[i * n + j, k * n + j] += a_cl[k, i]  # (A_cl^T D)_ij
                kron[i * n + j, i * n + k] += a_cl[k, j]  # (D A_cl)_ij
            d = mp.lu_solve(kron, mp.matrix([-res[i, j] for i in range(n)
                                             for j in range(n)]))
            x = x + mp.matrix([[d[i * n + j] for j in range(n)] for i in range(n)])
        return np.array(x.tolist(), dtype=float)


def _reference(number):
    """The exact solution where CAREX gives one, else the extended-precision Newton
    solution for n <= 4 (started from SciPy's answer), else None."""
    a, b, q, r, x = _case(number)
    if x is not None or a.shape[0] > 4:
        return x
    return _newton_mp(a, b, q, r, riccati.solve_care(a, b, q, r, "scipy"))


def _relative(x, ref):
    return np.linalg.norm(x - ref) / np.linalg.norm(ref)


def _solve_or_refusal(number, solver):
    a, b, q, r, _ = _case(number)
    try:
        return riccati.care(a, b, q, r, solver)
    except NumericalError as exc:
        text = str(exc)
        # A refusal names what failed and the figures that show it.
        assert "no stabilising solution" in text or (
            "cannot be verified" in text and "backward error" in text
            and "condition estimate" in text), text
        return None


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("number", [pytest.param(k, marks=pytest.mark.slow) if k in SLOW
                                    else k for k in carex.NUMBERS])
def test_carex_returns_an_accurate_solution_or_refuses(number, solver):
    # No silent inaccurate answer: whatever is returned is within the tolerance of the
    # exact (or extended-precision) solution, and its error estimate is not optimistic
    # by more than a factor 10 (the estimate is first-order; rounding floor 1e-15).
    solution = _solve_or_refusal(number, solver)
    if solution is None:
        return
    a, b, q, r, _ = _case(number)
    assert solution.poles.real.max() < 0
    assert solution.backward_error <= riccati.BACKWARD_TOLERANCE
    reference = _reference(number)
    if reference is not None:
        error = _relative(solution.x, reference)
        assert error <= TOL, (error, solution)
        assert error <= 10 * max(solution.forward_error, 1e-15), (error, solution)
    if number == 17:
        # Laub's Ex. 6: the only known entry is X[0, n-1] = sqrt(Q0 R) = 1.
        assert solution.x[0, -1] == pytest.approx(1.0, rel=10 * TOL * np.sqrt(21))


@pytest.mark.parametrize("number", [pytest.param(k, marks=pytest.mark.slow) if k in SLOW
                                    else k for k in carex.NUMBERS])
def test_carex_solvers_that_answer_agree(number):
    # Three different algorithms (QZ on the extended pencil, SLICOT's Hamiltonian Schur,
    # our Schur): any two accepted answers, each claiming a relative error <= TOL, must
    # agree within 2 TOL; this covers the cases without a reference solution.
    solvers = ["scipy", "schur"] + (["slycot"] if riccati.slycot_available() else [])
    answers = {s: sol for s in solvers if (sol := _solve_or_refusal(number, s)) is not None}
    for (s1, x1), (s2, x2) in itertools.combinations(answers.items(), 2):
        assert _relative(x1.x, x2.x) <= 2 * TOL, (number, s1, s2)


@pytest.mark.parametrize("number, solvers", [(12, ("scipy", "schur")),
                                             (13, ("schur",))])
def test_inaccurate_raw_solutions_are_refined(number, solvers):
    # CAREX 12 (Petkov et al.: badly scaled Hamiltonian) and 13 (Chow/Kokotovic): the
    # solvers' own answers are off by about 1e-4 (the issue: the CasADi route's 13 at
    # 2.7e-4); Newton steps bring them to the exact (12) or extended-precision (13)
    # solution.
    a, b, q, r, _ = _case(number)
    reference = _reference(number)
    for solver in solvers:
        raw = riccati.solve_care(a, b, q, r, solver)
        assert _relative(raw, reference) > 1e-5
        solution = riccati.care(a, b, q, r, solver)
        assert solution.newton_steps >= 1
        error = _relative(solution.x, reference)
        # (12's floor: X's entries span 1e12 to 1e-2; measured 1.2e-12, as estimated.)
        assert error <= 1e-11
        assert error <= 2 * solution.forward_error + 1e-15


def test_refusal_of_carex_14_is_justified():
    # Laub 1992 (Hamiltonian eigenvalues +-1e-6 +- i): every solver's answer is off by
    # more than the tolerance (against the extended-precision solution), so a refusal is
    # the only right outcome.
    a, b, q, r, _ = _case(14)
    reference = _reference(14)
    for solver in ("scipy", "schur"):
        assert _relative(riccati.solve_care(a, b, q, r, solver), reference) > TOL
        with pytest.raises(NumericalError, match="cannot be verified.*condition estimate"):
            riccati.care(a, b, q, r, solver)


@pytest.mark.parametrize("number", [2, 3, 9, 13])
def test_condition_estimate_against_the_exact_one(number):
    # kappa = ||Omega^-1||_2 (||Q|| + 2 ||A|| ||X|| + ||G|| ||X||^2) / ||X|| with the exact
    # ||Omega^-1||_2 = 1 / sigma_min of the Kronecker matrix I x A_cl^T + A_cl^T x I
    # (Byers 1985). The estimate is a lower bound within a factor 10.
    a, b, q, r, _ = _case(number)
    solution = riccati.care(a, b, q, r, "scipy")
    x, n = solution.x, a.shape[0]
    a_cl = a - b @ solution.gain
    kron = np.kron(np.eye(n), a_cl.T) + np.kron(a_cl.T, np.eye(n))
    inverse_norm = 1 / np.linalg.svd(kron, compute_uv=False)[-1]
    g = b @ np.linalg.solve(r, b.T)
    f = np.linalg.norm
    kappa = inverse_norm * (f(q) + 2 * f(a) * f(x) + f(g) * f(x) ** 2) / f(x)
    assert kappa / 10 <= solution.condition <= kappa * (1 + 1e-6)


def test_a_perturbed_solution_is_refined_and_its_error_estimated():
    # CAREX 2 (exact X = (1 + sqrt 2) [[9, 6], [6, 4]]): X perturbed by a symmetric 1e-5
    # relative error. The first Newton correction must see that error (to first order),
    # and the refined answer is exact to rounding.
    a, b, q, r, exact = _case(2)
    rng = np.random.default_rng(1)
    e = rng.standard_normal((2, 2))
    e = (e + e.T) * 1e-5 * np.linalg.norm(exact) / np.linalg.norm(e + e.T)
    check = riccati._Check(a, b, q, r, riccati._Norms(a, b, q, r), exact + e)
    assert check.step == pytest.approx(1e-5, rel=0.01)
    solution = riccati.verify_care(a, b, q, r, exact + e)
    assert solution.newton_steps >= 1
    assert _relative(solution.x, exact) <= 1e-14


def test_impossible_tolerance_is_refused_with_the_figures():
    a, b, q, r, _ = _case(5)
    with pytest.raises(NumericalError, match=r"cannot be verified to relative error 1e-30: "
                                             r"estimated relative error .*backward error .*"
                                             r"condition estimate .*after \d Newton step"):
        riccati.care(a, b, q, r, "scipy", tolerance=1e-30)


def test_a_destabilising_candidate_is_refused():
    # X = 0 for an unstable A leaves the closed loop unstable.
    a, b, q, r, _ = _case(1)
    a = a + np.eye(2)
    with pytest.raises(NumericalError, match="closed loop not stable"):
        riccati.verify_care(a, b, q, r, np.zeros((2, 2)))


@pytest.fixture(scope="module")
def beam_100_states():
    cfg = dataclasses.replace(acld.paper_config("structure1"), elements=100)
    return acld.reduce_model(cfg, n_modes=50).reduced


def test_every_solver_is_refined_to_the_same_answer_on_a_100_state_beam(beam_100_states):
    # Structure 1, 100 elements, 50 modes (frequencies up to 5.9e5 rad/s): the three
    # solvers' raw answers differ from each other by more than 1e-8 (measured 3e-8 to
    # 1.3e-7 from the refined one), so at least two are off by that much; after
    # verification all three agree to 1e-13.
    model = beam_100_states
    a, b = model.a, model.control_input_matrix()
    q, r = np.eye(a.shape[0]), 0.01 * np.eye(1)
    solvers = ["scipy", "schur"] + (["slycot"] if riccati.slycot_available() else [])
    raw = [riccati.solve_care(a, b, q, r, s) for s in solvers]
    assert max(_relative(x1, x2) for x1, x2 in itertools.combinations(raw, 2)) > 1e-8
    refined = [lqr(a, b, q, r, method=s if s != "schur" else "casadi") for s in solvers]
    for k1, k2 in itertools.combinations(refined, 2):
        assert _relative(k1[1], k2[1]) <= 1e-13
        assert _relative(k1[0], k2[0]) <= 1e-12
    assert all(k.riccati.forward_error <= 1e-13 for k in refined)


@pytest.fixture(scope="module")
def beam_40_states():
    cfg = dataclasses.replace(acld.paper_config("structure1"), elements=80)
    model = acld.reduce_model(cfg, n_modes=20).reduced
    a, b = model.a, model.control_input_matrix()
    return a, b, np.eye(a.shape[0]), 0.01 * np.eye(1)


def _own_basis_correction(a, b, q, r, x):
    """The Newton correction of ``x`` by a Lyapunov solve written here: SciPy's
    ``solve_continuous_lyapunov`` (Bartels-Stewart on its own Schur form of A_cl)."""
    k = np.linalg.solve(r, b.T @ x)
    a_cl = a - b @ k
    res = a.T @ x + x @ a - x @ b @ k + q
    import scipy.linalg as sla

    return sla.solve_continuous_lyapunov(a_cl.T, -res)


@pytest.mark.skipif(not riccati.slycot_available(), reason="slycot not installed")
def test_slicots_hamiltonian_basis_gives_the_closed_loops_figures(beam_40_states):
    # SLICOT's Schur form of the Hamiltonian gives the closed loop's, A_cl ~ Z T Z^T,
    # without a Schur decomposition of A_cl. Banach's lemma then bounds the correction
    # computed in it against the exact Newton correction: within delta / (1 - delta) of
    # it (the reference: SciPy's own Lyapunov solve of the same equation). SLICOT's X
    # perturbed by 1e-8 (symmetric), so that the correction is not rounding alone.
    a, b, q, r = beam_40_states
    x, hint = riccati.solve_care_slycot(a, b, q, r, schur=True)
    e = np.random.default_rng(5).standard_normal(x.shape)
    x = 0.5 * (x + x.T) + (e + e.T) * 1e-8 * np.linalg.norm(x) / np.linalg.norm(e + e.T)
    check = riccati._Check(a, b, q, r, riccati._Norms(a, b, q, r), x, hint=hint)
    assert not check.basis.own and check.stable and check.delta < 0.1
    assert check.step == pytest.approx(1e-8, rel=0.1)
    z = check.basis.z
    borrowed = z @ check.correction @ z.T
    exact = _own_basis_correction(a, b, q, r, x)
    # (plus the two Lyapunov solves' rounding: kappa(Omega) eps relative, ~1e-9 here)
    bound = check.delta / (1 - check.delta) + 1e-6
    assert np.linalg.norm(borrowed - exact) <= bound * np.linalg.norm(exact)
    solution = riccati.verify_care(a, b, q, r, x, "slycot", hint=hint)
    reference = riccati.care(a, b, q, r, "scipy")  # another solver, its own Schur basis
    assert _relative(solution.x, reference.x) <= 2 * TOL
    assert solution.forward_error <= TOL


def test_a_chord_step_is_bounded_by_the_newton_step(beam_40_states):
    # A solution perturbed by 1e-6 (symmetric): the refinement's second candidate is
    # checked in the first one's Schur basis (no new decomposition); its correction is
    # within delta / (1 - delta) of the exact Newton correction computed here, and the
    # refined answer matches an independently refined one (SciPy's).
    a, b, q, r = beam_40_states
    reference = riccati.care(a, b, q, r, "scipy")
    rng = np.random.default_rng(3)
    e = rng.standard_normal(reference.x.shape)
    e = (e + e.T) * 1e-6 * np.linalg.norm(reference.x) / np.linalg.norm(e + e.T)
    norms = riccati._Norms(a, b, q, r)
    first = riccati._Check(a, b, q, r, norms, reference.x + e)
    assert first.basis.own and first.step == pytest.approx(1e-6, rel=0.05)
    chord = riccati._Check(a, b, q, r, norms, first.refined(), first.basis)
    assert not chord.x is chord.basis.x0 and chord.stable and chord.delta < 0.1
    z = chord.basis.z
    exact = _own_basis_correction(a, b, q, r, chord.x)
    assert np.linalg.norm(z @ chord.correction @ z.T - exact) <= (
        chord.delta / (1 - chord.delta) + 1e-6) * np.linalg.norm(exact)
    solution = riccati.verify_care(a, b, q, r, reference.x + e)
    assert solution.newton_steps >= 1
    assert _relative(solution.x, reference.x) <= 2 * TOL


def test_auto_names_every_solver_that_refused():
    # No stabilising solution (an unstable mode B cannot reach): SLICOT refuses, then
    # SciPy; the message says both.
    a, b = np.diag([1.0, -1.0]), np.array([[0.0], [1.0]])
    with pytest.raises(NumericalError) as info:
        riccati.care(a, b, np.eye(2), np.eye(1), "auto")
    text = str(info.value)
    assert "no stabilising solution" in text and "SciPy" in text
    if riccati.slycot_available():
        assert "first slycot" in text and "SLICOT SB02MD" in text


@pytest.mark.slow
@pytest.mark.skipif(not riccati.slycot_available(), reason="slycot not installed")
@pytest.mark.parametrize("q_scale", [1.0, 10.0])
def test_a_200_state_beam_is_refined_from_slicots_basis(q_scale):
    # Structure 1, 200 elements, 100 modes: SLICOT's raw answer is 3e-4..1e-3 off (what
    # python-control returns); its Hamiltonian basis cannot prove figures there (a
    # lightly damped mode makes ||Omega^-1|| ~ 1.4e3, times the basis' 3.6e-3 mismatch),
    # so it only guides the refinement and the proof is made in the closed loop's own
    # basis. With Q = 10 I the basis is 100 times further off (mismatch 0.3): its chord
    # steps leave the answer at 3e-8, Newton steps in the closed loop's basis finish it
    # (this used to end in a refusal and SciPy's 4x slower solve). Reference: SciPy's
    # answer refined in its own bases; the two proven error bounds must cover the
    # difference.
    cfg = dataclasses.replace(acld.paper_config("structure1"), elements=200)
    model = acld.reduce_model(cfg, n_modes=100).reduced
    a, b = model.a, model.control_input_matrix()
    q, r = q_scale * np.eye(200), 0.01 * np.eye(1)
    reference = riccati.care(a, b, q, r, "scipy")
    assert _relative(riccati.solve_care(a, b, q, r, "slycot"), reference.x) > 1e-5
    solution = riccati.care(a, b, q, r, "slycot")
    assert solution.newton_steps >= 2 and solution.forward_error <= 1e-11
    assert _relative(solution.x, reference.x) <= (solution.forward_error
                                                  + reference.forward_error)
    lam = np.sort_complex(np.linalg.eigvals(a - b @ solution.gain))
    np.testing.assert_allclose(np.sort_complex(solution.poles), lam, rtol=1e-9)


def _quasi_triangular(n, seed, pairs_at):
    """A stable real quasi-triangular ``T`` with 2x2 blocks (complex pairs) in rows
    ``(i, i + 1)`` for ``i`` in ``pairs_at`` and a full upper part."""
    rng = np.random.default_rng(seed)
    # (The upper part scaled so that Omega stays well conditioned: a full standard
    # normal one makes it 1e13 at n = 130, and any two solvers then differ by 1e-9.)
    t = np.triu(rng.standard_normal((n, n))) / np.sqrt(n)
    np.fill_diagonal(t, -rng.uniform(0.5, 3.0, n))
    for i in pairs_at:
        re, im = -rng.uniform(0.1, 2.0), rng.uniform(1.0, 50.0)
        t[i:i + 2, i:i + 2] = [[re, im * 2.0], [-im / 2.0, re]]
    return t


@pytest.mark.parametrize("n, leaf", [(61, riccati_check.LYAPUNOV_LEAF),
                                     (130, riccati_check.LYAPUNOV_LEAF), (37, 4)])
def test_the_lyapunov_solve_by_halves_matches_scipys(n, leaf, monkeypatch):
    # The split (n // 2) falls inside a 2x2 block, and with leaf 4 every level of the
    # recursion meets blocks. Reference: SciPy's solve_continuous_lyapunov (its own
    # Schur form and Bartels-Stewart on the whole matrix); both are backward stable, so
    # they agree to about kappa * eps (kappa ~ 1e2 here).
    monkeypatch.setattr(riccati_check, "LYAPUNOV_LEAF", leaf)
    import scipy.linalg as sla

    t = _quasi_triangular(n, n, [n // 2 - 1] + list(range(1, n // 2 - 3, 5))
                          + list(range(n // 2 + 2, n - 1, 7)))
    assert t[n // 2, n // 2 - 1] != 0  # (the block the split must not cut)
    c = np.random.default_rng(1).standard_normal((n, n))
    c = c + c.T
    for adjoint, reference in ((False, sla.solve_continuous_lyapunov(t.T, c)),
                               (True, sla.solve_continuous_lyapunov(t, c))):
        y = riccati_check._lyapunov_schur(t, c, adjoint)
        assert np.linalg.norm(y - reference) <= 1e-11 * np.linalg.norm(reference)
        assert np.linalg.norm(y - y.T) <= 1e-12 * np.linalg.norm(y)  # (symmetric)


@pytest.mark.parametrize("r", [np.diag([0.01, 4.0]), np.array([[2.0, 0.7], [0.7, 0.5]])])
def test_the_input_weight_is_b_r_inverse_b_transpose(r):
    # Reference: the definition, with R's inverse computed here.
    b = np.random.default_rng(2).standard_normal((6, 2))
    g = care_solvers.input_weight(b, r)
    np.testing.assert_allclose(g, b @ np.linalg.inv(r) @ b.T, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("seed", range(4))
def test_the_pole_bound_is_the_smallest_sum_of_two_poles(seed):
    # 1 / min |l_i + l_j| over every pair, the O(n^2) way, written here; the closed loops
    # mix real poles and complex pairs (a real matrix).
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((12, 12)) - 4.0 * np.eye(12)
    basis = riccati_check._Basis.schur(a, np.eye(12))
    lam = np.linalg.eigvals(a)
    assert lam.real.max() < 0 and np.abs(lam.imag).max() > 0
    smallest = min(abs(li + lj) for li in lam for lj in lam)
    assert basis.pole_bound == pytest.approx(1.0 / smallest, rel=1e-12)


@pytest.mark.skipif(not riccati.slycot_available(), reason="slycot not installed")
def test_the_hamiltonian_basis_measures_its_own_mismatch(beam_40_states):
    # T is quasi-triangular with S11's blocks, the mismatch bounds ||A_cl - Z T Z^T||
    # (computed here), and T's block eigenvalues are the closed loop's (numpy's eigvals).
    a, b, q, r = beam_40_states
    x, hint = riccati.solve_care_slycot(a, b, q, r, schur=True)
    x = 0.5 * (x + x.T)
    check = riccati._Check(a, b, q, r, riccati._Norms(a, b, q, r), x, hint=hint)
    z, t, n = check.basis.z, check.basis.t, x.shape[0]
    assert np.count_nonzero(np.tril(t, -2)) == 0
    assert np.array_equal(np.diagonal(t, -1) != 0, np.diagonal(hint[0][:n, :n], -1) != 0)
    assert np.linalg.norm(check.a_cl - z @ t @ z.T) <= check.basis.mismatch
    np.testing.assert_allclose(np.sort_complex(check.poles()),
                               np.sort_complex(np.linalg.eigvals(check.a_cl)),
                               rtol=0, atol=1e-12 * np.abs(check.poles()).max())


@pytest.mark.skipif(not riccati.slycot_available(), reason="slycot not installed")
@pytest.mark.parametrize("order", ["C", "F"])
def test_slicot_leaves_the_callers_matrices_alone(order):
    # SB02MD overwrites Q with X and works in A: the wrapper must give it copies (or
    # let f2py make them), whatever the memory order. Reference: the CARE's residual
    # written here.
    rng = np.random.default_rng(3)
    a, b = rng.standard_normal((6, 6)), rng.standard_normal((6, 2))
    q, r = np.eye(6), np.diag([1.0, 2.0])
    given = [np.array(m, order=order) for m in (a, b, q, r)]
    kept = [m.copy() for m in given]
    x = riccati.solve_care_slycot(*given)
    assert all(np.array_equal(m, k) for m, k in zip(given, kept))
    res = a.T @ x + x @ a - x @ b @ np.linalg.solve(r, b.T) @ x + q
    assert np.abs(res).max() <= 1e-12 * np.abs(x).max() * np.abs(a).max()


@pytest.mark.parametrize("solver", SOLVERS)
def test_tiny_weights_are_verified_not_underflowed(solver):
    # Q = 1e-200 I: every entry of X, Res(X) and the correction squares below the
    # smallest float, so an unscaled sum of squares reads every norm as 0 and "proved"
    # X = 0 with forward error 0. Reference: with A = -I, B = R = I the CARE is
    # -2 X - X^2 + Q = 0, X = (sqrt(1 + q) - 1) I = q/2 I to within q^2 (below 1e-400).
    a, b, q, r = -np.eye(2), np.eye(2), 1e-200 * np.eye(2), np.eye(2)
    exact = 0.5e-200 * np.eye(2)
    solution = riccati.care(a, b, q, r, solver)
    assert np.abs(solution.x - exact).max() <= 1e-8 * 0.5e-200
    # A wrong candidate is refined or refused, never certified as it is.
    try:
        checked = riccati.verify_care(a, b, q, r, np.zeros((2, 2)))
    except NumericalError:
        return
    assert np.abs(checked.x - exact).max() <= 1e-8 * 0.5e-200


def test_a_correction_whose_residual_underflows_is_no_division_by_zero():
    # A pole at -5e-11 makes ||Omega^-1|| ~ 1e10: with Q ~ 1e-170 the residual's
    # squares underflow while the correction's do not (the correction over the
    # residual was a ZeroDivisionError). Reference: the closed-form X of this diagonal
    # CARE, X_ii = q / (2 |a_ii|) to first order (X G X ~ 1e-340, below the floats).
    a, b = np.diag([-5e-11, -1.0]), np.array([[0.0], [1.0]])
    q, r = 1e-170 * np.eye(2), np.eye(1)
    exact = np.diag([1e-170 / 1e-10, 0.5e-170])
    try:
        checked = riccati.verify_care(a, b, q, r, 1.1 * exact)
    except NumericalError:
        return
    assert np.abs(checked.x - exact).max() <= 1e-8 * np.abs(exact).max()


@pytest.mark.skipif(not riccati.slycot_available(), reason="slycot not installed")
def test_a_zero_weight_on_a_stable_plant_gives_the_zero_solution():
    # Q = 0 on a stable, non-normal 30-state plant with a pole at -1e-9: SLICOT returns
    # X = 0, its Hamiltonian basis is too far off to prove it (the slow pole), and the
    # guided refinement divided by ||X|| = 0 (a ZeroDivisionError out of acld.lqr).
    # Reference: X = 0 solves A^T X + X A - X G X + 0 = 0 and leaves A - B K = A stable,
    # so it is the stabilising solution (closed form).
    rng = np.random.default_rng(0)
    n = 30
    t = np.triu(rng.standard_normal((n, n)), 1) + np.diag(-rng.uniform(0.5, 2, n))
    t[0, 0] = -1e-9
    u, _ = np.linalg.qr(rng.standard_normal((n, n)))
    a, b = u @ t @ u.T, rng.standard_normal((n, 2))
    result = lqr(a, b, np.zeros((n, n)), np.eye(2))
    assert np.abs(result[1]).max() <= 1e-8 * np.abs(a).max()
    assert result.riccati.forward_error <= TOL
    # The guided steps themselves: none from X = 0 (the proof starts in the own basis).
    _, hint = riccati.solve_care_slycot(a, b, np.zeros((n, n)), np.eye(2), schur=True)
    basis = riccati_check._Basis.hamiltonian(a, np.zeros((n, n)), hint)
    norms = riccati._Norms(a, b, np.zeros((n, n)), np.eye(2))
    assert riccati._guided(a, b, np.zeros((n, n)), np.eye(2), norms, np.zeros((n, n)),
                           basis, TOL) is None


def test_a_closed_loop_eigenvalue_contradicting_the_proof_is_refused(monkeypatch):
    # A planted inconsistency: the eigenvalues returned with the solution say unstable
    # although the proof says stable (they are computed separately after a chord step).
    # The solution is refused, not returned with them.
    a, b, q, r = -np.eye(3) + np.diag([1.0, 1.0], 1), np.ones((3, 1)), np.eye(3), np.eye(1)
    honest = riccati_check._Check.poles
    monkeypatch.setattr(riccati_check._Check, "poles",
                        lambda self: honest(self) + 2 * np.abs(honest(self)).max())
    with pytest.raises(NumericalError, match="despite the proof"):
        riccati.care(a, b, q, r, "scipy")
