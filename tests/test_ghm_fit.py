"""GHM terms fitted to complex modulus data: known materials, noise, the fractional target,
the TOML and JSON outputs, and bad files."""

from __future__ import annotations

import json
import re
from importlib import resources

import numpy as np
import pytest

import acld
from acld.cli.main import main
from acld.errors import ModelError
from acld.generated.kernels import ghm_modulus
from acld.io.modulus_data import MAX_CSV_BYTES, ModulusData
from acld.study.ghm_fit import fit_ghm, read_modulus_csv
from acld.study.ghm_problem import GHMProblem

# Any warning (overflow, an optimiser's complaint) is a failure: the fit must be quiet.
pytestmark = pytest.mark.filterwarnings("error")

FREQUENCY_HZ = np.geomspace(1.0, 3000.0, 60)
# A three-term material the paper never printed: terms a decade or more apart, one
# underdamped, one overdamped (alpha, zeta, omega in rad/s).
THREE_TERMS = np.array([[2.0, 1.5, 2 * np.pi * 8.0],
                        [5.0, 0.8, 2 * np.pi * 150.0],
                        [3.0, 3.0, 2 * np.pi * 2000.0]])
TWO_TERMS = np.array([[4.0, 2.0, 2 * np.pi * 20.0], [10.0, 5.0, 2 * np.pi * 900.0]])
G_INF_PA = 4.0e5


def ghm_data(terms, frequency_hz=FREQUENCY_HZ, g_inf=G_INF_PA):
    return ghm_modulus(2j * np.pi * frequency_hz, g_inf, terms)


def fractional_zener(frequency_hz):
    """Fractional-derivative Zener solid G0 (1 + d (i w tau)^a) / (1 + (i w tau)^a): the
    closed-form reference material of the issue's target (loss factor 0.25-1.2 over
    1-3000 Hz with these parameters)."""
    x = (2j * np.pi * frequency_hz * 10 ** -3.6) ** 0.65
    return 5.0e5 * (1 + 100.0 * x) / (1 + x)


def midpoints(f):
    return np.sqrt(f[1:] * f[:-1])


def fit_of(g, **kwargs):
    return fit_ghm(FREQUENCY_HZ, g.real, g.imag, **kwargs)


def test_jacobian_matches_central_differences():
    # reference: central differences of the residual built on the generated modulus
    g = ghm_data(THREE_TERMS)
    problem = GHMProblem(ModulusData(FREQUENCY_HZ, g.real, g.imag))
    x = np.concatenate([[np.log(1.1 * G_INF_PA)], np.log(THREE_TERMS * 0.9).ravel()])
    step = 1e-6
    numeric = np.column_stack([(problem.residual(x + step * e) - problem.residual(x - step * e))
                               / (2 * step) for e in np.eye(x.size)])
    assert np.abs(problem.jacobian(x) - numeric).max() < 1e-7 * np.abs(numeric).max()


@pytest.mark.parametrize("terms", [TWO_TERMS, THREE_TERMS], ids=["two", "three"])
def test_recovers_a_known_ghm_modulus(terms):
    g = ghm_data(terms)
    fit = fit_of(g, terms=len(terms))
    # reference: the generating material, at the data and between the data points
    for f in (FREQUENCY_HZ, midpoints(FREQUENCY_HZ)):
        assert np.abs(fit.modulus(f) / ghm_data(terms, f) - 1).max() < 1e-6
    assert fit.max_modulus_error < 1e-6 and fit.max_loss_factor_error < 1e-6
    assert all(t.alpha > 0 and t.zeta > 0 and t.omega > 0 for t in fit.terms)
    assert [t.omega for t in fit.terms] == sorted(t.omega for t in fit.terms)


@pytest.mark.parametrize("seed", [0, 1])
def test_noisy_data_is_fitted_to_the_noise_level(seed):
    g = ghm_data(THREE_TERMS)
    rng = np.random.default_rng(seed)
    noisy = (g.real * (1 + 0.01 * rng.standard_normal(g.size))
             + 1j * g.imag * (1 + 0.01 * rng.standard_normal(g.size)))
    fit = fit_of(noisy, terms=3)
    # 1% noise on G' and G'' gives 0.7-1% on |G*|: the fit follows the data that closely
    # and no closer (measured rms 0.66-0.83%), and the noise-free material better still
    # (measured largest 0.3-0.6%).
    assert 0.004 < fit.rms_modulus_error < 0.012
    assert np.abs(fit.modulus(FREQUENCY_HZ) / g - 1).max() < 0.01


def test_auto_picks_the_least_number_of_terms():
    g = ghm_data(THREE_TERMS)
    tolerance = 1e-4
    auto = fit_of(g, terms="auto", tolerance=tolerance)
    # the three-term material is within reach of three terms (test above)
    assert 1 <= auto.n_terms <= 3 and auto.max_modulus_error <= tolerance
    fewer = fit_of(g, terms=auto.n_terms - 1) if auto.n_terms > 1 else None
    assert fewer is None or fewer.max_modulus_error > tolerance
    same = fit_of(g, terms=auto.n_terms)
    assert same.terms == auto.terms and same.g_inf == auto.g_inf
    assert [n for n, _, _ in auto.tried] == list(range(1, auto.n_terms + 1))


def test_auto_reports_an_unreachable_tolerance():
    # 10 points allow at most 3 terms (10 parameters)
    f = FREQUENCY_HZ[::6]
    g = fractional_zener(f)
    with pytest.raises(acld.NumericalError, match=r"--tolerance: no GHM fit of up to 3 terms"
                                                  r" reaches .* in \|G\*\| and loss factor; "
                                                  r"best 3 terms with \|G\*\| \d.*3: \d"):
        fit_ghm(f, g.real, g.imag, terms="auto", tolerance=1e-9)


def test_fractional_material_with_four_terms_meets_the_issue_target():
    g = fractional_zener(FREQUENCY_HZ)
    eta = g.imag / g.real
    assert 0.24 < eta.min() < 0.27 and 1.1 < eta.max() < 1.25  # the issue's 0.25-1.2
    fit = fit_of(g, terms=4)
    # reference: the closed-form material, at the data and between the points; the issue
    # asks for about 6% in |G*| and 20% in loss factor (measured 3.9% and 17.5%)
    for f in (FREQUENCY_HZ, midpoints(FREQUENCY_HZ)):
        exact, fitted = fractional_zener(f), fit.modulus(f)
        assert np.abs(np.abs(fitted) / np.abs(exact) - 1).max() < 0.06
        eta_exact = exact.imag / exact.real
        assert np.abs(fitted.imag / fitted.real / eta_exact - 1).max() < 0.20
    assert fit.max_modulus_error < 0.06 and fit.max_loss_factor_error < 0.20


BROAD_HZ = np.geomspace(1.0, 1e4, 60)
#: Exact materials over 1 Hz-10 kHz that stalled the fit before its rational starts
#: (alpha, zeta, omega in rad/s): the 3-term one at 0.04% in |G*| with omegas 249/797/
#: 38,066 rad/s against 600/6000/40,000 (the issue's case: terms a decade apart, two
#: overdamped), the 4-term one with two overdamped terms 1.5x apart in omega.
EXACT = {
    1: np.array([[7.0, 0.7, 2 * np.pi * 300.0]]),
    2: np.array([[3.0, 2.5, 900.0], [12.0, 0.9, 2.0e4]]),
    3: np.array([[20.074, 1.486, 600.0], [4.902, 6.296, 6000.0], [8.632, 4.056, 40000.0]]),
    4: np.array([[0.321, 0.346, 18.11], [16.01, 7.232, 5178.934], [27.511, 5.33, 32201.461],
                 [24.634, 4.155, 46761.09]]),
}


@pytest.mark.parametrize("seed", [0, 1, 7])
@pytest.mark.parametrize("n_terms", sorted(EXACT))
def test_exact_materials_are_recovered_from_any_seed(n_terms, seed):
    # reference: the generating material, at the data and between them
    terms = EXACT[n_terms]
    g = ghm_data(terms, BROAD_HZ)
    fit = fit_ghm(BROAD_HZ, g.real, g.imag, terms=n_terms, seed=seed)
    for f in (BROAD_HZ, midpoints(BROAD_HZ)):
        exact, fitted = ghm_data(terms, f), fit.modulus(f)
        assert np.abs(fitted / exact - 1).max() < 1e-6
        assert np.abs((fitted.imag / fitted.real) / (exact.imag / exact.real) - 1).max() < 1e-6
    assert fit.max_modulus_error < 1e-6 and fit.max_loss_factor_error < 1e-6


def fractional_issue_material(frequency_hz):
    """The issue's fractional material: G0 = 0.5 MPa, Ginf = 50 MPa, tau = 1e-4 s,
    alpha = 0.55, G* = (G0 + Ginf (i w tau)^a) / (1 + (i w tau)^a)."""
    x = (2j * np.pi * frequency_hz * 1e-4) ** 0.55
    return (0.5e6 + 50e6 * x) / (1 + x)


def test_auto_with_a_tolerance_meets_it_in_modulus_and_loss_factor():
    # The issue's target: 1 Hz-10 kHz, --tolerance 0.05 -> within 5% in loss factor (and
    # |G*|), with the fewest terms that get there (measured: 6 terms, 1.5% and 4.5%).
    g = fractional_issue_material(BROAD_HZ)
    fit = fit_ghm(BROAD_HZ, g.real, g.imag, terms="auto", tolerance=0.05)
    assert fit.max_modulus_error <= 0.05 and fit.max_loss_factor_error <= 0.05
    # reference: the closed form, at the data (the tolerance's points) and between them
    # (a little looser there: 7% measured 5.1%)
    for f, limit in ((BROAD_HZ, 0.05), (midpoints(BROAD_HZ), 0.07)):
        exact, fitted = fractional_issue_material(f), fit.modulus(f)
        assert np.abs(np.abs(fitted) / np.abs(exact) - 1).max() <= limit
        assert np.abs((fitted.imag / fitted.real) / (exact.imag / exact.real) - 1).max() \
            <= limit
    # fewest: one term less misses the tolerance in one of the two
    _, modulus, loss = fit.tried[-2]
    assert max(modulus, loss) > 0.05


def test_huge_finite_moduli_fit_like_ordinary_ones():
    # Scaling every modulus by 1e295 scales G_inf alike and changes no term: the fit is
    # relative (no overflow warning either: warnings are errors in this module).
    g = ghm_data(TWO_TERMS)
    small = fit_of(g, terms=2)
    huge = fit_of(g * 1e295, terms=2)
    assert huge.g_inf == pytest.approx(small.g_inf * 1e295, rel=1e-9)
    for a, b in zip(small.terms, huge.terms):
        assert (a.alpha, a.zeta, a.omega) == pytest.approx((b.alpha, b.zeta, b.omega),
                                                           rel=1e-9)


def test_a_seed_gives_one_result():
    g = ghm_data(TWO_TERMS) * (1 + 0.02 * np.cos(np.arange(FREQUENCY_HZ.size)))
    a, b = (fit_of(g, terms=3, seed=5).as_dict() for _ in range(2))
    a.pop("seconds"), b.pop("seconds")
    assert a == b


@pytest.mark.parametrize("kwargs, match", [
    ({"terms": 0}, "terms: must be >= 1"),
    ({"terms": 7}, "terms: must be <= 6"),
    ({"terms": "four"}, "terms: must be an integer"),
    ({"terms": 2, "seed": -1}, "seed: must be >= 0"),
    ({"terms": "auto", "tolerance": 0.0}, "tolerance: must be positive"),
])
def test_bad_arguments(kwargs, match):
    g = ghm_data(TWO_TERMS)
    with pytest.raises(ModelError, match=match):
        fit_of(g, **kwargs)


def test_fewer_points_than_parameters():
    f = FREQUENCY_HZ[:6]
    g = ghm_data(TWO_TERMS, f)
    with pytest.raises(ModelError, match="7 parameters, more than the 6 data points"):
        fit_ghm(f, g.real, g.imag, terms=2)
    with pytest.raises(ModelError, match="loss_pa: must be finite and positive"):
        fit_ghm(f, g.real, -g.imag, terms=1)


def write_csv(path, g, column="loss_modulus_pa", frequency_hz=FREQUENCY_HZ):
    loss = g.imag if column == "loss_modulus_pa" else g.imag / g.real
    rows = [f"{f!r},{s!r},{x!r}" for f, s, x in zip(frequency_hz.tolist(), g.real.tolist(),
                                                    loss.tolist())]
    path.write_text(f"# test material\nfrequency_hz,storage_modulus_pa,{column}\n"
                    + "\n".join(rows) + "\n")
    return path


def test_loss_factor_and_loss_modulus_columns_read_alike(tmp_path):
    g = ghm_data(TWO_TERMS)
    a = read_modulus_csv(write_csv(tmp_path / "a.csv", g))
    b = read_modulus_csv(write_csv(tmp_path / "b.csv", g, "loss_factor"))
    assert np.array_equal(a.frequency_hz, FREQUENCY_HZ) and np.array_equal(a.storage_pa, g.real)
    assert np.allclose(b.loss_pa, g.imag, rtol=1e-15)
    assert np.array_equal(a.loss_pa, g.imag)


def test_cli_toml_snippet_reads_back_into_a_full_configuration(tmp_path, capsys):
    g = ghm_data(THREE_TERMS)
    data = write_csv(tmp_path / "m.csv", g)
    assert main(["fit-ghm", str(data), "--terms", "3"]) == 0
    snippet = capsys.readouterr().out
    # the shipped structure 1 with its viscoelastic modulus replaced by the snippet
    document = resources.files("acld.data").joinpath("structure1.toml").read_text()
    document, count = re.subn(r"g_inf = .*\nghm = .*\n", lambda _: snippet, document)
    assert count == 1
    vem = acld.loads_config(document).patches[0].viscoelastic
    fit = fit_of(g, terms=3)
    assert vem.g_inf == fit.g_inf and vem.ghm == fit.terms


def test_cli_json_and_plot(tmp_path, capsys):
    g = ghm_data(TWO_TERMS)
    data = write_csv(tmp_path / "m.csv", g, "loss_factor")
    plot = tmp_path / "fit.png"
    assert main(["fit-ghm", str(data), "--terms", "auto", "--tolerance", "1e-3", "--json",
                 "--plot", str(plot)]) == 0
    out = json.loads(capsys.readouterr().out,
                     parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    assert set(out["ghm"][0]) == {"alpha", "zeta", "omega"} and len(out["ghm"]) <= 2
    assert out["max_modulus_error"] <= 1e-3 and out["n_points"] == FREQUENCY_HZ.size
    assert {"g_inf", "max_loss_factor_error", "rms_modulus_error", "seconds"} <= set(out)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_cli_checks_the_plot_path_before_reading_the_data(tmp_path, capsys):
    assert main(["fit-ghm", str(tmp_path / "missing.csv"), "--plot",
                 str(tmp_path / "no" / "fit.png")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("acld: error: --plot:") and err.count("\n") == 1


HEADER = "frequency_hz,storage_modulus_pa,loss_modulus_pa\n"
GOOD_ROWS = "".join(f"{f},1e6,{2e5 * (1 + 0.1 * i)}\n" for i, f in enumerate([1, 2, 5, 10, 20]))


@pytest.mark.parametrize("text, args, message", [
    ("", [], "is empty"),
    ("# only a comment\n", [], "is empty"),
    ("frequency_hz,loss_modulus_pa\n1,2\n", [], "missing column 'storage_modulus_pa'"),
    ("frequency_hz,storage_modulus_pa\n1,2\n", [], "one is required"),
    ("frequency_hz,storage_modulus_pa,loss_modulus_pa,loss_factor\n1,2,3,4\n", [],
     "not both"),
    (HEADER + GOOD_ROWS + "30,abc,1e5\n", [], "line 7: storage_modulus_pa must be a number"),
    (HEADER + GOOD_ROWS + "30,-1e6,1e5\n", [], "storage_modulus_pa must be positive"),
    (HEADER + GOOD_ROWS + "30,1e6,nan\n", [], "loss_modulus_pa must be finite"),
    (HEADER + GOOD_ROWS + "30,inf,1e5\n", [], "storage_modulus_pa must be finite"),
    (HEADER + GOOD_ROWS + "15,1e6,1e5\n", [], "frequency_hz must increase strictly "
                                              "(got 15 after 20)"),
    (HEADER + GOOD_ROWS + "20,1e6,1e5\n", [], "(got 20 after 20)"),
    (HEADER + GOOD_ROWS + "30,1e6\n", [], "line 7: 2 fields, the header has 3"),
    (HEADER + "1,1e6,1e5\n2,1e6,1e5\n3,1e6,1e5\n", [], "has 3 data lines; a fit needs at least 4"),
    (HEADER + GOOD_ROWS, ["--terms", "2"], "terms: 2 terms have 7 parameters, more than "
                                           "the 5 data points"),
    (HEADER + GOOD_ROWS, ["--terms", "x"], "--terms: must be an integer from 1 to 6 or auto"),
    (b"\xff\xfe" + HEADER.encode("utf-16-le"), [], "not UTF-8 text (byte 0)"),
])
def test_bad_files_give_one_line_errors(tmp_path, capsys, text, args, message):
    path = tmp_path / "bad.csv"
    (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
    assert main(["fit-ghm", str(path), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("acld: error: ") and err.count("\n") == 1 and message in err, err


def test_a_huge_file_is_refused_before_it_is_read(tmp_path, capsys):
    path = tmp_path / "huge.csv"
    with path.open("wb") as f:
        f.truncate(MAX_CSV_BYTES + 1)
    assert main(["fit-ghm", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"exceeds the {MAX_CSV_BYTES} byte limit" in err and err.count("\n") == 1
