"""Benchmark of ``acld sweep``: a 100-point placement sweep with LQR per point on 1 and on
2 local workers, in one run (one BLAS thread per worker: see bench/__main__.py)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from acld.sweep import Variation, make_settings, paper_document, run_sweep

#: Structure 1's beam and patch on a 16-element mesh (element 16.35 mm), so the
#: two-element-long patch can sit at 10 positions; times 10 piezo thicknesses.
ELEMENTS = 16
STARTS = 10
THICKNESSES = 10


def placement_sweep_grid() -> tuple[dict, list]:
    """The base document and the 100-point grid of the benchmark."""
    doc = paper_document("structure1")
    doc["mesh"]["elements"] = ELEMENTS
    element = doc["beam"]["length"] / ELEMENTS
    starts = tuple(k * element for k in range(1, STARTS + 1))
    thicknesses = tuple(4e-4 + 6e-4 * i / (THICKNESSES - 1) for i in range(THICKNESSES))
    return doc, [Variation("patches.0.start", starts),
                 Variation("patches.0.piezo.thickness", thicknesses)]


def sweep_throughput(repeats: int = 2) -> dict:
    """Points per second of the 100-point sweep on 1 and on 2 workers: the best of
    ``repeats`` runs each, alternated so that a burst of load on this shared machine
    falls on both."""
    doc, variations = placement_sweep_grid()
    settings = make_settings(4, 1.0, 0.01)
    best = {1: float("inf"), 2: float("inf")}
    tables = {}
    with tempfile.TemporaryDirectory() as tmp:
        for run in range(repeats):
            for workers in (1, 2):
                path = Path(tmp) / f"sweep{workers}-{run}.csv"
                start = time.perf_counter()
                summary = run_sweep(doc, variations, settings, path, workers=workers,
                                    progress=False)
                best[workers] = min(best[workers], time.perf_counter() - start)
                tables[workers] = path.read_bytes()
    out = {"sweep_points": summary.points, "sweep_failed_points": summary.failed}
    for workers, seconds in best.items():
        out[f"sweep_{workers}_worker_points_per_s"] = summary.points / seconds
    out["sweep_2_over_1_workers"] = best[1] / best[2]
    out["sweep_tables_identical"] = float(tables[1] == tables[2])
    return out

if __name__ == "__main__":
    for key, value in sweep_throughput().items():
        print(f"{key:<40} {value:.6g}")
