"""``acld control --plot DIR``: the controller closed on the full GHM model, drawn.

References: python-control (``control.interconnect`` builds the positive-feedback loop of
the full model and the controller itself, ``control.forced_response`` simulates it, and
``control.StateSpace`` evaluates the dense ``-K(s) G(s)``), against which the responses
and the loop of :mod:`acld.response.output_feedback` and :mod:`acld.io.loop_figures` are
checked; the files are read back as PNGs by matplotlib, the labels from the figures.
"""

from __future__ import annotations

import json

import matplotlib.image
import numpy as np
import pytest

import acld
from acld.cli.main import main
from acld.io.loop_figures import LQR_FIGURES, control_figures, output_loop_response
from acld.reduce.statespace import full_state_space
from acld.response.output_feedback import loop_responses, tip_force_for_deflection
from tests.beams import TWO_PATCH_TOML
from tests.test_plots import _texts

ct = pytest.importorskip("control")

PNG = b"\x89PNG\r\n\x1a\n"
#: The laws and sensors the README runs on structure 1 (each accepted there).
LAWS = {"lqg": ["--sensor", "tip_displacement"], "hinf": ["--sensor", "tip_velocity"],
        "ppf": []}


def _control(tmp_path, capsys, beam: list, law: str, extra: list, folder: str) -> dict:
    rc = main(["control", *beam, "--law", law, *extra, "--output",
               str(tmp_path / f"{folder}.npz"), "--plot", str(tmp_path / folder),
               "--duration", "0.3", "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    return json.loads(out)


def _loop_of(config, controller_file, duration=0.3):
    from acld.control.laws import load_controller
    from acld.control.verify import controller_sensors

    ctrl = load_controller(controller_file)
    sensors = list(controller_sensors(ctrl))
    red = acld.reduce_model(config, outputs=",".join(sensors))
    plant = full_state_space(red.full, outputs=["tip_displacement"]
                             + [s for s in sensors if s != "tip_displacement"])
    force = tip_force_for_deflection(plant, 1e-3)
    return red, ctrl, sensors, plant, loop_responses(plant, ctrl, sensors, force, duration)


def _written(out: dict, folder) -> None:
    assert sorted(out["figures"]) == sorted(str(folder / f) for f in LQR_FIGURES)
    for name in LQR_FIGURES:
        assert (folder / name).read_bytes()[:8] == PNG
        assert matplotlib.image.imread(folder / name).shape[0] >= 300


def test_lqg_plot_on_structure1_writes_labelled_figures(tmp_path, capsys):
    out = _control(tmp_path, capsys, ["--paper", "structure1"], "lqg", LAWS["lqg"], "lqg")
    _written(out, tmp_path / "lqg")
    red, ctrl, sensors, plant, responses = _loop_of(acld.paper_config("structure1"),
                                                    tmp_path / "lqg.npz")
    figs = control_figures(red, plant, ctrl, sensors, responses, "s1", "lqg")
    loop = _texts(figs["loop.png"])
    # The Bode names its input, its output and what G measures; Nyquist marks -1.
    assert "L = -K(s) G(s) from voltage patch 0 (V) back to voltage patch 0 (V)" in loop
    assert "G: voltages to tip displacement (m) (full GHM model)" in loop
    assert "phase of L (deg)" in loop and "frequency (Hz)" in loop and "Re L" in loop
    assert "lqg closed on the full GHM model" in loop
    assert "rating of voltage patch 0: +/-381 V" in _texts(figs["voltages.png"])
    assert "tip displacement (mm)" in _texts(figs["release.png"])
    assert "tip load applied at t = 0" in _texts(figs["tip_load.png"])
    phase = figs["loop.png"].axes[1].get_lines()[0].get_ydata()
    assert -270 < phase[0] <= 90  # the one phase rule of every Bode figure
    drawn = figs["voltages.png"].axes[0].get_lines()[0].get_ydata()
    assert out["release_peak_voltages_v"] == pytest.approx([np.abs(drawn).max()], rel=1e-12)


def test_responses_match_python_control_interconnect(tmp_path, capsys):
    _control(tmp_path, capsys, ["--paper", "structure1"], "lqg", LAWS["lqg"], "ref")
    red, ctrl, sensors, plant, got = _loop_of(acld.paper_config("structure1"),
                                              tmp_path / "ref.npz")
    m, tip = plant.n_voltages, plant.output_row("tip_displacement")
    volts = [f"v{i}" for i in range(m)]
    ys = [f"y{i}" for i in range(len(sensors))]
    rows = [tip] + [plant.output_row(s) for s in sensors]
    g = ct.ss(plant.a, plant.b, plant.c[rows], plant.d[rows], inputs=volts + ["f"],
              outputs=["tip"] + ys, name="G")
    k = ct.ss(ctrl.a, ctrl.b, ctrl.c, ctrl.d, inputs=ys, outputs=volts, name="K")
    loop = ct.interconnect([g, k], inplist=["f"], outlist=["tip"] + volts)  # v = K y
    t = got["load_closed"].time_s
    force = got["load_closed"].disturbance_n[0]
    load = ct.forced_response(loop, t, np.full(t.size, force))
    static = -np.linalg.solve(plant.a, plant.b[:, -1]) * force
    release = ct.forced_response(loop, t, np.zeros(t.size),
                                 X0=np.concatenate([static, np.zeros(ctrl.a.shape[0])]))
    for ours, ref in ((got["load_closed"], load), (got["release_closed"], release)):
        # python-control steps the unbalanced loop (condition number of A about 1e21: m,
        # m/s and GHM coordinates); its exponential is good to 1e-7..2.2e-6 of the peak
        # here, by the controller's last bits (SciPy's or SLICOT's Riccati solution, equal
        # to 4e-13): hence 1e-5; the balanced exponential below checks ours to 1e-10.
        peak = np.abs(ref.outputs[0]).max()
        assert np.abs(ours.tip_displacement_m - ref.outputs[0]).max() < 1e-5 * peak
        vpeak = np.abs(ref.outputs[1:]).max()
        assert np.abs(ours.voltages_v.T - ref.outputs[1:]).max() < 1e-5 * vpeak
    # Tighter: python-control's loop matrices, balanced, one exponential from 0 to T (no
    # stepping): the step response y(T) = C x(T) + D f, x(T) = int_0^T e^{A s} ds b f.
    from scipy.linalg import expm, matrix_balance

    a, (scale, _) = matrix_balance(loop.A, permute=False, separate=True)
    b, c = loop.B[:, 0] / scale, loop.C * scale
    n = a.shape[0]
    for i in (100, 1000, 3000):
        block = np.zeros((n + 1, n + 1))
        block[:n, :n], block[:n, n] = a, b
        x = expm(block * t[i])[:n, n] * force
        y = c @ x + loop.D[:, 0] * force
        assert abs(got["load_closed"].tip_displacement_m[i] - y[0]) < 1e-10 * peak
        assert np.abs(got["load_closed"].voltages_v[i] - y[1:]).max() < 1e-10 * vpeak
    assert abs(got["release_open"].tip_displacement_m[0] - 1e-3) < 1e-12  # the 1 mm held
    # The loop figure's -K G (sparse, on the GHM model) against python-control's dense one
    # (python-control evaluates the badly scaled dense G to a few 1e-7, hence 1e-6).
    f_hz = np.array([5.0, 27.0, 150.0, 900.0])
    ours = output_loop_response(red.full, plant, ctrl, sensors, f_hz)
    rows = [plant.output_row(s) for s in sensors]
    dense = ct.ss(plant.a, plant.b[:, :m], plant.c[rows], plant.d[rows][:, :m])
    s = 2j * np.pi * f_hz
    g_w = np.atleast_3d(dense(s)).reshape(len(rows), m, -1)
    k_w = np.atleast_3d(k(s)).reshape(m, len(rows), -1)
    ref = -np.einsum("ijw,jkw->wik", k_w, g_w)
    assert np.abs(ours - ref).max() < 1e-6 * np.abs(ref).max()


def test_a_refused_controller_writes_no_figure(tmp_path, capsys):
    # README: the default LQG with a velocity sensor is unstable at 2x g_inf on structure 1.
    rc = main(["control", "--paper", "structure1", "--law", "lqg", "--sensor",
               "tip_velocity", "--output", str(tmp_path / "c.npz"), "--plot",
               str(tmp_path / "figs")])
    err = capsys.readouterr().err
    assert rc == 2 and "unstable" in err and "nothing written" in err
    assert not (tmp_path / "c.npz").exists() and not (tmp_path / "figs").exists()


def test_plot_folder_refused_before_any_work(tmp_path, capsys):
    target = tmp_path / "a-file"
    target.write_text("x")
    rc = main(["control", "--paper", "structure1", "--output", str(tmp_path / "c.npz"),
               "--plot", str(target)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.strip().splitlines() == [f"acld: error: --plot: {target} is a file, not a folder"]
    assert not (tmp_path / "c.npz").exists()


def test_two_patch_plot_shows_singular_values_and_both_ratings(tmp_path, capsys):
    beam = tmp_path / "two.toml"
    beam.write_text(TWO_PATCH_TOML)
    out = _control(tmp_path, capsys, [str(beam)], "ppf", [], "two")
    _written(out, tmp_path / "two")
    red, ctrl, sensors, plant, responses = _loop_of(acld.loads_config(TWO_PATCH_TOML),
                                                    tmp_path / "two.npz")
    figs = control_figures(red, plant, ctrl, sensors, responses, "two", "ppf")
    loop = _texts(figs["loop.png"])
    assert "sigma_1(L)" in loop and "sigma_2(L)" in loop and "sigma_min(I + L)" in loop
    assert "from the voltages (voltage patch 0 (V), voltage patch 1 (V)) back to them" in loop
    assert "G: voltages to charge_1 (C), charge_2 (C)" in loop
    volts = _texts(figs["voltages.png"])
    assert "+/-381 V" in volts and "+/-200 V" in volts


@pytest.mark.slow
@pytest.mark.parametrize("law", ["hinf", "ppf"])
def test_every_law_plots_on_structure1(tmp_path, capsys, law):
    out = _control(tmp_path, capsys, ["--paper", "structure1"], law, LAWS[law], law)
    _written(out, tmp_path / law)


def test_a_rank_one_mimo_loop_names_its_zero_singular_value():
    from acld.io.loop_figures import loop_figure

    # L(i w) = u(w) v^T with two voltages and one sensor: rank 1 by construction, so
    # sigma_2 is rounding and is named as zero instead of drawn.
    f = np.logspace(0, 3, 50)
    u = (1.0 / (1.0 + 1j * f / 30.0))[:, None, None] * np.array([[1.0], [0.5]])[None]
    loop = u @ np.array([[[0.3, -0.2]]])
    fig = loop_figure(f, loop, ["voltage patch 0 (V)", "voltage patch 1 (V)"], "rank one")
    text = _texts(fig)
    assert "sigma_1(L)" in text and "sigma_2(L) = 0 (L has rank 1)" in text
    drawn = [line for line in fig.axes[0].get_lines() if line.get_xdata().size]
    assert len(drawn) == 2  # sigma_1 and sigma_min(I + L)
    # sigma_1 of u v^T is |u| |v| (the outer product's only singular value).
    expected = np.linalg.norm(u[:, :, 0], axis=1) * np.hypot(0.3, 0.2)
    assert np.allclose(drawn[0].get_ydata(), expected, rtol=1e-12)


@pytest.mark.skipif(not __import__("os").path.isdir("/proc/self"), reason="needs Linux /proc")
def test_plot_folder_that_cannot_be_created_refused_before_any_work(tmp_path, capsys):
    # /proc takes no new folder, even for root (for whom os.access always says writable):
    # before the fix the controller was written, then mkdir raised a traceback (exit 1).
    rc = main(["control", "--paper", "structure1", "--law", "ppf", "--output",
               str(tmp_path / "c.npz"), "--plot", "/proc/acld-no-such-folder"])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("acld: error: --plot: cannot create a folder in /proc")
    assert not (tmp_path / "c.npz").exists()
    rc = main(["lqr", "--paper", "structure1", "--plot", "/proc/acld-no-such-folder"])
    assert rc == 2 and "--plot: cannot create a folder in /proc" in capsys.readouterr().err


def test_plot_folder_name_too_long_refused_before_any_work(tmp_path, capsys):
    # 300 bytes, beyond every common file system's 255 (it was an OSError traceback after
    # the controller had been written); the probe leaves no folder behind.
    rc = main(["control", "--paper", "structure1", "--law", "ppf", "--output",
               str(tmp_path / "c.npz"), "--plot", str(tmp_path / ("x" * 300))])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert err.startswith("acld: error: --plot: cannot create a folder named ")
    assert "(File name too long)" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []
