"""Benchmarks of the Riccati path and the tuning objectives (one BLAS thread).

Side by side in one run, interleaved: SciPy's CARE, SLICOT's (``slycot``, where
installed), python-control's ``lqr`` (where installed) and ``acld.lqr`` (which verifies
and, where needed, refines its answer) at 8, 40, 80 and 200 states; the
CasADi objective's value and gradient at 40 states; a CasADi tuning run on a 20-mode
model; one two-voltage objective evaluation. Every ratio divides two timings of this run;
``acld.lqr`` over python-control's also as the median of back-to-back pairs
(``..._paired_N``, the steadiest on a shared machine), with ``Q`` and ``10 Q``.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import time

import numpy as np
import scipy.linalg as sla

import acld
from acld.control.lqr import lqr, slycot_available
from acld.control.objectives import evaluate, make_problem
from acld.control.tune import CasadiObjective, tune_casadi

from .timing import interleaved_minimum, median_seconds, paired_cpu_ratio

#: Element count of the finer structure-1 mesh the 20- and 40-mode models come from.
FINE_ELEMENTS = 80


def large_model(n_modes: int, elements: int = FINE_ELEMENTS):
    """Structure 1 on ``elements`` elements, ``n_modes`` retained modes (``2 n_modes``
    states).

    Reduced from the full model's own modes (``reduce_model``'s default route).
    """
    cfg = dataclasses.replace(acld.paper_config("structure1"), elements=elements)
    return acld.reduce_model(cfg, n_modes=n_modes).reduced


def _bare_cares(a, b, q, r) -> dict:
    out = {"scipy": lambda: sla.solve_continuous_are(a, b, q, r)}
    if slycot_available():
        from slycot import sb02md, sb02mt

        n, m = b.shape

        def slicot():
            g = sb02mt(n, m, np.array(b, order="F"), np.array(r, order="F"))[-1]
            return sb02md(n, np.array(a, order="F"), g, np.array(q, order="F"), "C")

        out["slycot"] = slicot
    if importlib.util.find_spec("control") is not None:
        import control

        out["python_control_lqr"] = lambda: control.lqr(a, b, q, r)
    return out


#: ``(retained modes, elements)`` of the side-by-side Riccati sizes: 8, 40, 80 and 200
#: states.
CARE_SIZES = ((4, 8), (20, FINE_ELEMENTS), (40, FINE_ELEMENTS), (100, 200))


def interleaved_cpu_minimum(fns: dict, repeat: int, min_time: float = 0.05) -> dict:
    """Like :func:`bench.timing.interleaved_minimum`, in this process's CPU time: on a
    shared machine the other sessions' load stretches wall time but not CPU time (one
    BLAS thread), so the ratio of two entries is steadier."""
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(repeat):
        for name, fn in fns.items():
            count, start = 0, time.process_time()
            while True:
                fn()
                count += 1
                elapsed = time.process_time() - start
                if elapsed >= min_time:
                    break
            best[name] = min(best[name], elapsed / count)
    return best


def care_side_by_side(sizes=CARE_SIZES) -> dict:
    """CARE and LQR wall times at ``2 * n_modes`` states, interleaved, and ``acld.lqr``
    over python-control's ``lqr`` and over the fastest bare CARE; with the relative error
    of python-control's ``S`` (taken against acld's verified one) and the Newton steps
    acld needed, so a ratio above 1 shows what it bought. The ratio over python-control
    also in CPU time (``..._cpu_N``), steadier on a shared machine."""
    results = {}
    for n_modes, elements in sizes:
        model = large_model(n_modes, elements)
        a, b = model.a, model.control_input_matrix()
        n = a.shape[0]
        q, r = np.eye(n), 0.01 * np.eye(b.shape[1])
        verified = lqr(a, b, q, r)
        results[f"acld_lqr_newton_steps_{n}"] = verified.riccati.newton_steps
        results[f"acld_lqr_forward_error_{n}"] = verified.riccati.forward_error
        fns = _bare_cares(a, b, q, r)
        fns["acld_lqr"] = lambda: lqr(a, b, q, r)
        times = interleaved_minimum(fns, repeat=7 if n < 100 else 3)
        for name, t in times.items():
            results[f"{name}_s_{n}" if name == "acld_lqr" else f"{name}_care_s_{n}"] = t
        fastest = min(t for k, t in times.items() if k not in ("python_control_lqr",
                                                                "acld_lqr"))
        results[f"acld_lqr_over_fastest_care_{n}"] = times["acld_lqr"] / fastest
        if "python_control_lqr" in times:
            import control

            s_pc = control.lqr(a, b, q, r)[1]
            results[f"python_control_lqr_s_relative_error_{n}"] = float(
                np.linalg.norm(s_pc - verified[1]) / np.linalg.norm(verified[1]))
            results[f"acld_lqr_over_python_control_lqr_{n}"] = times["acld_lqr"] / times[
                "python_control_lqr"]
            cpu = interleaved_cpu_minimum({k: fns[k] for k in ("python_control_lqr",
                                                               "acld_lqr")},
                                          repeat=15 if n < 100 else 5,
                                          min_time=0.05 if n < 100 else 0.2)
            results[f"acld_lqr_over_python_control_lqr_cpu_{n}"] = cpu["acld_lqr"] / cpu[
                "python_control_lqr"]
            results.update(_paired_lqr_ratios(a, b, q, r, n))
        if n == 40:
            results.update(_casadi_figures(model, fastest, times["scipy"]))
    return results


def _paired_lqr_ratios(a, b, q, r, n: int) -> dict:
    """``acld.lqr`` over python-control's ``lqr``, the median of back-to-back pairs in CPU
    time (:func:`bench.timing.paired_cpu_ratio`), with the weights of the benchmark and
    with ``Q`` ten times larger, where SLICOT's answer needs more refinement (the ratio
    depends on how many steps it needs: ``..._newton_steps_q10_N``)."""
    import control

    out = {}
    for label, weight in (("", q), ("_q10", 10.0 * q)):
        out[f"acld_lqr_newton_steps{label}_{n}"] = lqr(a, b, weight, r).riccati.newton_steps
        out[f"acld_lqr_over_python_control_lqr_paired{label}_{n}"] = paired_cpu_ratio(
            lambda: lqr(a, b, weight, r), lambda: control.lqr(a, b, weight, r),
            pairs=60 if n < 100 else 9)
    return out


def _casadi_figures(model, fastest: float, scipy_care: float) -> dict:
    results = {}
    problem = make_problem(model)
    cas = CasadiObjective(problem)
    z = np.zeros(problem.dimension)
    start = time.perf_counter()
    cas(z)
    results["casadi_objective_first_call_s_40"] = time.perf_counter() - start
    t = median_seconds(lambda: cas(z), 5)
    results["casadi_value_and_gradient_s_40"] = t
    results["casadi_value_and_gradient_over_fastest_care_40"] = t / fastest
    results["casadi_value_and_gradient_over_scipy_care_40"] = t / scipy_care
    start = time.perf_counter()
    run = tune_casadi(problem)
    results["tune_casadi_20_modes_s"] = time.perf_counter() - start
    results["tune_casadi_20_modes_evaluations"] = run.evaluations
    return results


def cli_tune_20_modes(elements: int = 40) -> dict:
    """Wall time of the whole process ``acld tune CONFIG --modes 20 --method casadi`` on
    structure 1 meshed with ``elements`` elements (model building included)."""
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    text = (Path(acld.__file__).parent / "data" / "structure1.toml").read_text()
    text = text.replace("elements = 8", f"elements = {elements}")
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "fine.toml"
        config.write_text(text)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "acld.cli", "tune", str(config), "--modes", "20",
                        "--method", "casadi", "--json"], check=True, capture_output=True)
        return {"cli_tune_casadi_20_modes_s": time.perf_counter() - start}


def mimo_objective() -> dict:
    """One closed-loop objective evaluation on a two-patch beam (2 voltages, 8 states)
    against one bare CARE of the same size."""
    s1 = acld.paper_config("structure1")
    element = s1.beam.length / 12
    patches = tuple(dataclasses.replace(s1.patches[0], start=start * element,
                                        length=2 * element) for start in (1, 5))
    model = acld.reduce_model(dataclasses.replace(s1, elements=12, patches=patches)).reduced
    problem = make_problem(model)
    theta = np.r_[np.full(8, 3.0), 0.05, 0.2]
    q, r = np.diag(theta[:8]), np.diag(theta[8:])
    bare = {name: median_seconds(fn, 7) for name, fn in
            _bare_cares(problem.a, problem.b, q, r).items() if name != "python_control_lqr"}
    t = median_seconds(lambda: evaluate(problem, theta), 7)
    out = {f"mimo_bare_{k}_care_s": v for k, v in bare.items()}
    out["mimo_objective_eval_s"] = t
    out["mimo_objective_eval_over_scipy_care"] = t / bare["scipy"]
    out["mimo_objective_eval_over_fastest_care"] = t / min(bare.values())
    return out
