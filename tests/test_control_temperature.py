"""``acld control --temperature A:B`` (issue 14 item 4): the loops at the range's
temperatures against models built here from TOML whose GHM omegas the test divides by
a_T (WLF's closed form written here), each loop closed here on the GHM matrices."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import acld
from acld.cli.main import main
from acld.control.laws import load_controller
from tests.test_control_laws import loop_from_ghm
from tests.test_temperature import WLF_TABLE, shifted_text

HEAD = "[mesh]\nelements = 24\n"
# WLF_TABLE's constants: c1 = 9, c2 = 110 K, T_ref = 20 degC.
C1, C2, T_REF = 9.0, 110.0, 20.0


def log10_a(t: float) -> float:
    """WLF, Williams, Landel and Ferry (1955) Eq. 5: log10 a_T = -c1 dT / (c2 + dT)."""
    return -C1 * (t - T_REF) / (C2 + t - T_REF)


def beam(tmp_path, patches: int = 2):
    """The two-patch WLF beam of tests/test_temperature.py (or its first patch only)."""
    text = shifted_text(shift=WLF_TABLE, head=HEAD)
    if patches == 1:
        text = text[:text.index("[[patches]]", text.index("[[patches]]") + 1)]
    path = tmp_path / f"beam{patches}.toml"
    path.write_text(text)
    return path


def loop_at(t: float, ctrl, patches: int = 2) -> np.ndarray:
    """Closed-loop eigenvalues on the model at ``t`` degC, built from the TOML with every
    omega divided by a_T here (no temperature table: nothing of acld's shift is used)."""
    text = shifted_text(log10_a(t), head=HEAD)
    if patches == 1:
        text = text[:text.index("[[patches]]", text.index("[[patches]]") + 1)]
    return np.linalg.eigvals(loop_from_ghm(acld.build_model(acld.loads_config(text)), ctrl))


LQG = ["--law", "lqg", "--sensor", "tip_displacement", "--vem-scale", "none"]


@pytest.mark.parametrize("patches", [1, 2])
def test_temperature_range_against_models_shifted_in_the_test(tmp_path, capsys, patches):
    out = tmp_path / "c.npz"
    argv = ["control", str(beam(tmp_path, patches))] + LQG + ["--temperature", "10:30",
                                                              "--output", str(out)]
    assert main(argv + ["--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    temps = [c["temperature_c"] for c in result["robust"]]
    # The five evenly spaced samples, A and B included, plus midpoints of neighbours.
    assert set(np.linspace(10, 30, 5)) <= set(temps) and temps == sorted(temps)
    extra = sorted(set(temps) - set(np.linspace(10, 30, 5)))
    assert 1 <= len(extra) <= 2 and all(t % 5 == 2.5 for t in extra)
    ctrl = load_controller(out)
    for case in result["robust"]:
        if case["temperature_c"] not in (10.0, 30.0):
            continue
        lam = loop_at(case["temperature_c"], ctrl, patches)
        assert case["stable"] == bool(lam.real.max() <= 1e-10 * np.abs(lam).max())
        # Poles within 1e-10 |lambda| of the axis count as 0 (the eigenvalues' accuracy,
        # acld.control.closedloop's documented rule).
        real = np.where(np.abs(lam.real) <= 1e-10 * np.abs(lam), 0.0, lam.real)
        assert case["max_real_part"] == pytest.approx(real.max(), rel=1e-6, abs=1e-9)
        assert case["stable"]
    # Text: one line per temperature.
    assert main(argv) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if " degC: " in ln]
    assert [float(re.match(r"  at ([-0-9.]+) degC: stable", ln).group(1))
            for ln in lines] == temps


def test_unstable_temperature_is_refused_naming_it(tmp_path, capsys):
    # Measured: this LQG is stable at 20 degC (the reference) and unstable at -10 degC
    # (the VEM glassy, a_T = 10^3.9): a mode near 1.4 kHz.
    out = tmp_path / "c.npz"
    argv = ["lqg", str(beam(tmp_path)), "--sensor", "tip_displacement", "--vem-scale",
            "none", "--temperature=-10:20", "--output", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and not out.exists()
    found = re.search(r"at (-?[0-9.]+) degC is unstable: largest real part ([-+0-9.e]+) "
                      r"1/s, pole at ([0-9.e+]+) Hz", err[0])
    assert found, err
    assert main(argv + ["--allow-unstable"]) == 0
    capsys.readouterr()
    lam = loop_at(float(found.group(1)), load_controller(out))
    worst = lam[np.argmax(lam.real)]
    assert worst.real > 0
    assert float(found.group(2)) == pytest.approx(worst.real, rel=1e-3)  # 4 digits printed
    assert float(found.group(3)) == pytest.approx(abs(worst) / (2 * np.pi), rel=1e-4)


@pytest.mark.parametrize("where, argv, message", [
    ("paper", ["--temperature", "0:10"],
     "--temperature: patches[0].viscoelastic.temperature_shift missing"),
    ("file", ["--temperature", "30:10"], "--temperature: must be T or A:B (degC, A < B)"),
    ("file", ["--temperature", "a:b"], "--temperature: must be T or A:B"),
    ("file", ["--temperature", "0:10:20"], "--temperature: must be T or A:B"),
    ("file", ["--temperature=-95:10"], "--temperature: -95 degC is at or below the WLF"),
])
def test_bad_temperature_ranges(tmp_path, capsys, where, argv, message):
    out = tmp_path / "c.npz"
    source = ["--paper", "structure1"] if where == "paper" else [str(beam(tmp_path))]
    code = main(["control"] + source + LQG + argv + ["--output", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()
