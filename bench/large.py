"""Benchmarks of issue 7: any beam, large meshes, the sparse path.

Each mesh size runs in a fresh process, so that its peak memory (``VmHWM``) is its own. The beam is the issue's: fully treated, two GHM terms, Table 1 materials.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SIZES = (250, 500, 1000, 2000, 4000)
TERMS = "[ { alpha = 6.0, zeta = 4.0, omega = 1.0e4 }, { alpha = 2.0, zeta = 1.5, omega = 2.0e3 } ]"

_CHILD = r"""
import json, sys, time
import acld
from acld.pipeline import model_modes
cfg = acld.load_config(sys.argv[1])
start = time.perf_counter()
model = acld.build_model(cfg)
modes = model_modes(model, 4).first(4).as_result()
seconds = time.perf_counter() - start
# VmHWM: this image's peak resident memory (ru_maxrss survives exec from the parent).
peak_kb = next(int(line.split()[1]) for line in open("/proc/self/status")
               if line.startswith("VmHWM:"))
print(json.dumps({"seconds": seconds, "peak_mb": peak_kb / 1024,
                  "n_total": model.n_total, "frequencies_hz": modes.frequencies_hz.tolist(),
                  "damping_ratios": modes.damping_ratios.tolist()}))
"""


def treated_beam_toml(elements: int) -> str:
    """The issue's beam as TOML: structure 1's materials over the whole length."""
    from importlib import resources

    text = resources.files("acld.data").joinpath("structure1.toml").read_text()
    text = text.replace("elements = 8", f"elements = {elements}")
    text = text.replace("start = 0.0654          # m from the clamped root", "start = 0.0")
    text = text.replace("length = 0.0654          # m (two elements)", "length = 0.2616")
    text = text.replace("ghm = [ { alpha = 6.0, zeta = 4.0, omega = 1.0e4 } ]", f"ghm = {TERMS}")
    assert f"elements = {elements}" in text and "length = 0.2616" in text
    return text


def large_mesh_modes() -> dict:
    """Lowest 4 modes per mesh size: wall time, peak memory, convergence."""
    out, runs = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in SIZES:
            path = Path(tmp) / f"beam{n}.toml"
            path.write_text(treated_beam_toml(n))
            proc = subprocess.run([sys.executable, "-c", _CHILD, str(path)], check=True,
                                  capture_output=True, text=True)
            runs[n] = json.loads(proc.stdout)
            out[f"modes_{n}_elements_s"] = runs[n]["seconds"]
            out[f"modes_{n}_elements_peak_mb"] = runs[n]["peak_mb"]
    sizes = np.array(SIZES, dtype=float)
    times = np.array([runs[n]["seconds"] for n in SIZES])
    out["time_growth_exponent_250_4000"] = float(np.polyfit(np.log(sizes), np.log(times), 1)[0])
    # Converged values by Richardson extrapolation of 1000 and 2000 elements (h^4 for the
    # frequencies of Hermite elements); the 2000- and 4000-element errors against them
    # (at 4000 elements rounding is back at about 2e-7).
    f1k, f2k, f4k = (np.array(runs[n]["frequencies_hz"]) for n in (1000, 2000, 4000))
    z1k, z2k, z4k = (np.array(runs[n]["damping_ratios"]) for n in (1000, 2000, 4000))
    converged_f = f2k + (f2k - f1k) / 15
    converged_z = z2k + (z2k - z1k) / 15
    out["modes_2000_frequency_error"] = float(np.max(np.abs(f2k / converged_f - 1)))
    out["modes_2000_damping_error"] = float(np.max(np.abs(z2k / converged_z - 1)))
    out["modes_4000_frequency_error"] = float(np.max(np.abs(f4k / converged_f - 1)))
    out["modes_4000_damping_error"] = float(np.max(np.abs(z4k / converged_z - 1)))
    f1 = [runs[n]["frequencies_hz"][0] for n in SIZES]
    out["mode1_monotone_250_4000"] = float(all(b <= a for a, b in zip(f1, f1[1:])))
    return out


def cli_reduce_4000() -> dict:
    """``acld reduce`` on 4000 fully treated elements, the whole process."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "beam4000.toml"
        path.write_text(treated_beam_toml(4000))
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "acld", "reduce", str(path), "--output",
                        str(Path(tmp) / "m.npz")], check=True, capture_output=True)
        return {"cli_reduce_4000_elements_s": time.perf_counter() - start}
