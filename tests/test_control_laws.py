"""acld control and acld lqg (issue 14): laws, refusal of unstable loops, VEM-scale
robustness, disk margins and the H-infinity law, each against a reference built here."""

from __future__ import annotations

import json
import re
from importlib import resources

import numpy as np
import pytest

import acld
from acld.cli.main import main
from acld.control.laws import load_controller
from acld.control.verify import disk_margin_from_alpha, disk_margins_from_response

S1_TEXT = resources.files("acld.data").joinpath("structure1.toml").read_text()


def beam_files(tmp_path):
    """Structure 1 (one patch) and structure 1 plus a patch on elements 7-8 (two)."""
    second = S1_TEXT[S1_TEXT.index("[[patches]]"):].replace("start = 0.0654", "start = 0.1962")
    one, two = tmp_path / "one.toml", tmp_path / "two.toml"
    one.write_text(S1_TEXT)
    two.write_text(S1_TEXT + "\n" + second)
    return {"one": one, "two": two}


def loop_from_ghm(full: acld.GHMModel, ctrl) -> np.ndarray:
    """The closed loop written from the GHM matrices (state [X; X'; xc]), not through
    acld.reduce.statespace or acld.control.closedloop: the sensors read the tip's
    displacement (X) or velocity (X'), or patch k's charge F_c[:, k]^T X (reciprocity,
    proved symbolically in codegen)."""
    m, d, k = (x.toarray() for x in (full.mass, full.damping, full.stiffness))
    n = m.shape[0]
    minv = np.linalg.inv(m)
    sense = np.zeros((len(ctrl.sensors), 2 * n))
    for i, s in enumerate(ctrl.sensors):
        if s.startswith("charge_"):
            sense[i, :n] = full.piezo_force[:, int(s.split("_")[1]) - 1]
            continue
        sense[i, full.tip_dof if s == "tip_displacement" else n + full.tip_dof] = 1.0
    drive = np.vstack([np.zeros((n, full.piezo_force.shape[1])), minv @ full.piezo_force])
    plant = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ d]])
    return np.block([[plant + drive @ ctrl.d @ sense, drive @ ctrl.c],
                     [ctrl.b @ sense, ctrl.a]])


def scaled_text(text: str, scale: float) -> str:
    """The TOML with every g_inf multiplied by ``scale``, edited as text."""
    return re.sub(r"g_inf = ([0-9.eE+-]+)",
                  lambda mt: f"g_inf = {float(mt.group(1)) * scale!r}", text)


# --- disk margins ------------------------------------------------------------------------

def test_disk_margin_of_a_siso_loop_against_its_closed_form():
    # L(s) = k / (s + 1)^2: S - 1/2 = ((s + 1)^2 - k) / (2 ((s + 1)^2 + k)), so
    # alpha(w) = 2 |(1 - w^2 + k) + 2iw| / |(1 - w^2 - k) + 2iw|, minimised by SciPy here.
    from scipy.optimize import minimize_scalar

    k = 4.0
    w = np.linspace(0.0, 10.0, 20001)
    loop = (k / (1j * w + 1) ** 2)[:, None, None]
    dm = disk_margins_from_response(loop, w)

    def alpha(x):
        s = (1 - x * x) + 2j * x
        return 2 * abs(s + k) / abs(s - k)

    best = minimize_scalar(alpha, bounds=(0.0, 10.0), method="bounded", options={"xatol": 1e-10})
    assert dm.disk_margin == pytest.approx(best.fun, rel=1e-6)  # grid step 5e-4 near the min
    assert dm.frequency_rad_s == pytest.approx(best.x, abs=1e-3)
    # Disk -> gain and phase: the real intercepts (2 -+ a) / (2 +- a) and 2 atan(a / 2).
    a = dm.disk_margin
    assert dm.gain_margin_db == pytest.approx(20 * np.log10((2 + a) / (2 - a)), rel=1e-12)
    assert dm.phase_margin_deg == pytest.approx(np.degrees(2 * np.arctan(a / 2)), rel=1e-12)


def test_disk_margins_match_python_control_on_a_mimo_loop():
    # Second implementation: python-control's disk_margins (SLICOT's mu bound) on the
    # 2 x 2 example of its documentation, against ours on the same frequencies.
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    plant = control.ss([[0, 10], [-10, 0]], np.eye(2), [[1, 10], [-10, 1]], 0)
    gain = control.ss([], [], [], [[1, -2], [0, 1]])
    loop = plant * gain
    w = np.logspace(-1, 3, 800)  # not on the plant's poles at 10 rad/s
    ref = control.disk_margins(loop, w, skew=0.0)
    mag, phase, _ = loop.frequency_response(w)
    response = (mag * np.exp(1j * phase)).transpose(2, 0, 1)
    ours = disk_margins_from_response(response, w)
    assert ours.disk_margin == pytest.approx(ref[0], rel=1e-9)
    assert ours.gain_margin_db == pytest.approx(ref[1], rel=1e-9)
    assert ours.phase_margin_deg == pytest.approx(ref[2], rel=1e-9)


def test_disk_margin_beyond_two_has_no_gain_limit():
    gm, pm = disk_margin_from_alpha(2.5)
    assert gm == np.inf and pm == pytest.approx(np.degrees(2 * np.arctan(1.25)))


# --- H-infinity ---------------------------------------------------------------------------

def test_hinf_loop_closed_here_on_the_full_model_and_the_truncation_bound():
    from acld.control.hinf import WEIGHT_SPAN, design_hinf

    config = acld.paper_config("structure1")
    red = acld.reduce_model(config)
    ctrl = design_hinf(red, ("tip_velocity",))
    # The full model built here from the configuration, its loop from the GHM matrices.
    full = acld.build_model(config)
    lam = np.linalg.eigvals(loop_from_ghm(full, ctrl))
    assert lam.real.max() < 0
    # Small gain: gamma < 1 and the certificate below 1.
    assert ctrl.gamma < 1 and ctrl.small_gain <= ctrl.small_gain_bound < 1
    # At every truncated resonance of the full model, |G_full - G_r| solved here densely
    # from (K - w^2 M + i w D) x = F_c (voltage -> tip velocity i w x_tip), times
    # |K / (1 - G_r K)| from the controller's matrices: below the certificate; and below
    # the weight where the weight is fitted.
    m, d, k = (x.toarray() for x in (full.mass, full.damping, full.stiffness))
    r = red.reduced
    top = float(np.abs(r.eigenvalues).max())
    checked = 0
    for z in red.modes.eigenvalues[r.n_modes:]:
        w = abs(z.imag)
        x = np.linalg.solve(k - w * w * m + 1j * w * d, full.piezo_force[:, 0])
        g_full = 1j * w * x[full.tip_dof]
        g_r = (r.c[1] @ np.linalg.solve(1j * w * np.eye(r.n_states) - r.a, r.b[:, 0]))
        k_w = (ctrl.c @ np.linalg.solve(1j * w * np.eye(ctrl.n_states) - ctrl.a, ctrl.b)
               + ctrl.d)[0, 0]
        # The grid holds each resonance's peak; the figures agree to the solves' rounding.
        assert abs(g_full - g_r) * abs(k_w / (1 - g_r * k_w)) <= ctrl.small_gain_bound * (
            1 + 1e-6)
        if w <= WEIGHT_SPAN * top:
            assert abs(g_full - g_r) <= ctrl.weight.magnitude([w])[0] * (1 + 1e-9)
        checked += 1
    assert checked > 10


# --- refusal, --allow-unstable, --vem-scale -----------------------------------------------

def test_unstable_loop_is_refused_with_its_pole_and_nothing_written(tmp_path, capsys):
    # The old LQG (no roll-off, no residual modes) with a velocity sensor on structure 1.
    files = beam_files(tmp_path)
    out = tmp_path / "c.npz"
    argv = ["control", str(files["one"]), "--law", "lqg", "--sensor", "tip_velocity",
            "--rolloff", "none", "--residual-modes", "0", "--vem-scale", "none",
            "--output", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("acld: error: ") and not out.exists()
    found = re.search(r"largest real part ([-+0-9.e]+) 1/s, pole at ([0-9.e+]+) Hz", err[0])
    assert found
    # --allow-unstable writes it; the pole named is the loop's, closed here on the GHM
    # matrices of the full model.
    assert main(argv + ["--allow-unstable"]) == 0
    assert out.exists() and "written anyway" in capsys.readouterr().err
    ctrl = load_controller(out)
    lam = np.linalg.eigvals(loop_from_ghm(acld.build_model(acld.loads_config(S1_TEXT)), ctrl))
    worst = lam[np.argmax(lam.real)]
    assert float(found.group(1)) == pytest.approx(worst.real, rel=1e-3)  # printed to 4 digits
    assert float(found.group(2)) == pytest.approx(abs(worst) / (2 * np.pi), rel=1e-4)


def test_vem_scale_results_against_models_built_with_scaled_g_inf(tmp_path, capsys):
    files = beam_files(tmp_path)
    out = tmp_path / "c.npz"
    assert main(["control", str(files["two"]), "--law", "lqg", "--sensor",
                 "tip_displacement", "--vem-scale", "0.5,2", "--output", str(out),
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    ctrl = load_controller(out)
    assert [c["vem_scale"] for c in result["robust"]] == [0.5, 2.0]
    for case in result["robust"]:
        text = scaled_text(files["two"].read_text(), case["vem_scale"])
        full = acld.build_model(acld.loads_config(text))
        lam = np.linalg.eigvals(loop_from_ghm(full, ctrl))
        assert case["stable"] == bool(lam.real.max() <= 1e-10 * np.abs(lam).max())
        worst = lam[np.argmax(lam.real)]
        # Marginal poles count as 0 (acld.control.closedloop); the rest agree closely.
        assert case["max_real_part"] == pytest.approx(min(worst.real, 0.0), abs=1e-6)


def test_vem_scale_refusal_names_the_scale(tmp_path, capsys):
    # Measured: the default LQG with a velocity sensor on structure 1 is stable at nominal
    # and 0.5x g_inf and unstable at 2x (a mode near 1.55 kHz).
    out = tmp_path / "c.npz"
    assert main(["control", "--paper", "structure1", "--sensor", "tip_velocity",
                 "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert "g_inf x 2 is unstable" in err and not out.exists()


@pytest.mark.parametrize("argv, message", [
    (["--vem-scale", "0.5"], "--vem-scale: must be LO,HI"),
    (["--vem-scale", "0,2"], "--vem-scale: must be positive"),
    (["--rolloff", "fast"], "--rolloff: must be a number"),
    (["--residual-modes", "-1"], "--residual-modes: must be >= 0"),
    (["--law", "lqg", "--sensor", "tip_velocity,tip_displacement", "--sensor-noise", "1e-6"],
     "--sensor-noise: one value is for one sensor"),
    (["--law", "lqg", "--sensor", "strain@0.3"],
     "--sensor: 'strain@0.3': X must lie on the beam, 0 <= X <= 0.2616 m"),
    (["--law", "lqg", "--sensor", "pressure@0.1"], "--sensor: 'pressure@0.1' is not an output"),
    (["--law", "lqg", "--sensor", "velocity@x"], "--sensor: 'velocity@x': the position"),
    (["--law", "lqg", "--sensor", "charge,charge_1"], "--sensor: 'charge_1' is listed twice"),
])
def test_control_bad_arguments(capsys, tmp_path, argv, message):
    out = tmp_path / "c.npz"
    code = main(["control", "--paper", "structure1", "--output", str(out)] + argv)
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("beam", ["one", "two"])
def test_ppf_through_acld_control_text_and_json(tmp_path, capsys, beam):
    # The ppf law (acld.control.ppf) through the registry: each patch's charge, its loop
    # closed here on the GHM matrices with the charge rows F_c^T.
    files = beam_files(tmp_path)
    out = tmp_path / "c.npz"
    base = ["control", str(files[beam]), "--law", "ppf", "--output", str(out)]
    assert main(base) == 0
    text = capsys.readouterr().out
    assert "sensor charge_1" in text and "every g_inf x 2: stable" in text
    assert main(base + ["--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    n_patches = 1 if beam == "one" else 2
    assert result["law"] == "ppf"
    assert result["sensors"] == [f"charge_{k}" for k in range(1, n_patches + 1)]
    assert result["stable"] is True and all(c["stable"] for c in result["robust"])
    ctrl = load_controller(out)
    full = acld.build_model(acld.load_config(files[beam]))
    lam = np.linalg.eigvals(loop_from_ghm(full, ctrl))
    # Undamped axial modes of bare spans sit on the axis within the eigenvalue accuracy
    # (acld.control.closedloop's marginal band, 1e-10 |lambda|); nothing lies beyond it.
    assert np.max(lam.real / np.abs(lam)) <= 1e-10


# --- text and JSON of acld lqg and acld control -------------------------------------------

@pytest.mark.parametrize("beam", ["one", "two"])
@pytest.mark.parametrize("command", [["lqg"], ["control", "--law", "lqg"],
                                     ["control", "--law", "hinf"]])
def test_text_and_json_output(tmp_path, capsys, beam, command):
    files = beam_files(tmp_path)
    out = tmp_path / "c.npz"
    base = command + [str(files[beam]), "--sensor", "tip_displacement", "--output", str(out)]
    assert main(base) == 0
    text = capsys.readouterr().out
    assert "loop closed on the full GHM model" in text and f"wrote {out}" in text
    assert "every g_inf x 0.5: stable" in text and "every g_inf x 2: stable" in text
    assert "disk margins at the plant input (full model" in text
    assert main(base + ["--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in ("full_model_stable", "full_model_closed_loop_poles",
                "closed_loop_damping_ratios", "open_loop_damping_ratios", "law", "sensors",
                "robust", "disk_margins"):
        assert key in result
    assert result["law"] == command[-1] and result["sensors"] == ["tip_displacement"]
    assert result["full_model_stable"] is True and result["stable"] is True
    n_voltages = 1 if beam == "one" else 2
    assert result["disk_margins"]["n_loops"] == n_voltages
    assert (result["margins"] is None) == (n_voltages == 2)
    ctrl = load_controller(out)
    assert ctrl.c.shape[0] == n_voltages and ctrl.law == command[-1]
    # The loop closed here from the GHM matrices is stable, as the command said.
    full = acld.build_model(acld.load_config(files[beam]))
    assert np.linalg.eigvals(loop_from_ghm(full, ctrl)).real.max() < 0
