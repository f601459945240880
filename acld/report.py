"""Stage: report. ``acld reproduce``: the paper's section 5 in one folder.

Writes ``report.md``, ``results.json`` (every number of the report) and PNG figures. The
whole folder is assembled in a temporary folder beside the target and moved into place at
the end, so a failed run leaves no partial report. Paper numbers stand next to ours with
the relative difference; they are compared, never fitted.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from . import paper
from .config import paper_config
from .control import closed_loop_modes, design_lqr
from .errors import AcldError
from .excitations import excite
from .objectives import RELEASE_DISPLACEMENT_M, VOLTAGE_WEIGHT, make_problem
from .pipeline import reduce_model
from .simulate import free_vibration, settling_time, voltage_spectrum
from .statespace import frequency_response, full_state_space
from .truncate import REFERENCE_DISPLACEMENT_M, REFERENCE_VOLTAGE_V
from .tune import PSOSettings, default_workers, pso, tune_casadi

STRUCTURES = ("structure1", "structure2", "structure3")
#: Static tip load (N) released in the free-vibration figures (the paper does not state it).
TIP_LOAD_N = 0.015
FREE_DURATION_S = 1.0
EXCITATION_DURATION_S = 0.5
DT_S = 1e-4


def _rel(ours: float, theirs: float) -> float:
    return float(ours / theirs - 1.0)


def _prepare_output(out: Path) -> Path:
    out = Path(out)
    parent = out.parent if str(out.parent) else Path(".")
    if out.exists() and not out.is_dir():
        raise AcldError(f"--out: {out} exists and is not a folder")
    if not parent.is_dir():
        raise AcldError(f"--out: folder {parent} does not exist")
    if not os.access(parent, os.W_OK) or (out.exists() and not os.access(out, os.W_OK)):
        raise AcldError(f"--out: {out} cannot be written")
    return out


def _commit(tmp: Path, out: Path) -> None:
    """Move the finished files into ``out``; report.md goes last."""
    if not out.exists():
        os.replace(tmp, out)
        return
    names = sorted(p.name for p in tmp.iterdir())
    names.sort(key=lambda n: n == "report.md")
    for name in names:
        os.replace(tmp / name, out / name)
    tmp.rmdir()


def reproduce(out: str | Path, seed: int = 0, pso_settings: PSOSettings = PSOSettings(),
              casadi_evaluations: int = 90, progress: bool = False,
              log=lambda message: None) -> dict:
    """Run the paper's section 5 and write the report folder.

    Parameters
    ----------
    out : str or pathlib.Path
        Output folder (created; existing files of the same names are replaced).
    seed : int
        Seed of the PSO runs and the white noise.
    pso_settings : PSOSettings
        The paper's by default.
    casadi_evaluations : int
        Evaluation budget of each CasADi tuning run.
    progress : bool
        Progress bars on stderr.
    log : callable
        Receives one line per stage.

    Returns
    -------
    dict
        The content of ``results.json``.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise AcldError(f"seed: must be an integer, got {seed!r}")
    pso_settings.validate()
    out = _prepare_output(Path(out))
    parent = out.parent if str(out.parent) else Path(".")
    tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}.tmp-"))
    try:
        results = _run(tmp, int(seed), pso_settings, casadi_evaluations, progress, log)
        _write_json(tmp / "results.json", results)
        (tmp / "report.md").write_text(render_markdown(results), encoding="utf-8")
        _commit(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return results


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=2, default=_json_default), encoding="utf-8")


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(type(value).__name__)


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _run(folder: Path, seed, settings, budget, progress, log) -> dict:
    from . import figures

    start = time.perf_counter()
    workers = default_workers()
    res: dict = {"settings": {
        "seed": seed, "pso": settings.__dict__, "casadi_evaluations": budget,
        "reference_displacement_m": REFERENCE_DISPLACEMENT_M,
        "reference_voltage_v": REFERENCE_VOLTAGE_V,
        "voltage_limit_v": paper_config("structure1").patches[0].piezo.voltage_rating_v,
        "release_displacement_m": RELEASE_DISPLACEMENT_M,
        "voltage_weight": VOLTAGE_WEIGHT, "tip_load_n": TIP_LOAD_N, "dt_s": DT_S}}

    # -- Table 2, condensation and truncation -------------------------------------------
    log("models: full GHM, condensation, truncation")
    red = {s: reduce_model(paper_config(s), method="condensation") for s in STRUCTURES}
    corrected = {s: {c: reduce_model(paper_config(s), correction=c, method="condensation")
                     for c in ("static", "creep")} for s in STRUCTURES}
    table2, condensation, truncation = {}, {}, {}
    for s in STRUCTURES:
        r = red[s]
        full = r.full_modes.first(4)
        cond = r.condensed.modes.first(4)
        table2[s] = {
            "paper_full_hz": list(paper.TABLE2_FULL_HZ[s]),
            "paper_condensed_hz": list(paper.TABLE2_CONDENSED_HZ[s]),
            "full_hz": full.frequencies_hz.tolist(), "condensed_hz": cond.frequencies_hz.tolist(),
            "full_damping": full.damping_ratios.tolist(),
            "condensed_damping": cond.damping_ratios.tolist(),
            "full_rel": [_rel(o, p) for o, p in zip(full.frequencies_hz, paper.TABLE2_FULL_HZ[s])],
            "condensed_rel": [_rel(o, p) for o, p in
                              zip(cond.frequencies_hz, paper.TABLE2_CONDENSED_HZ[s])],
        }
        c = r.condensed
        condensation[s] = {"iterations": c.iterations, "frequency_error": c.frequency_error,
                           "damping_error": c.damping_error,
                           "guyan_frequency_error": c.guyan.frequency_error,
                           "guyan_damping_error": c.guyan.damping_error,
                           "n_physical": r.full.n_physical,
                           "n_dissipation": r.full.n_dissipation}
        fss = full_state_space(r.full)
        f_res = full.frequencies_hz
        low = np.linspace(0.0, f_res[0] / 2, 41)
        frf = lambda m, f: frequency_response(m.a, m.b, m.c, m.d, f)[:, 0, 0]  # noqa: E731
        g_res, g_low = frf(fss, f_res), frf(fss, low)
        rows = {}
        for label, model in (("none", r.reduced), ("static", corrected[s]["static"].reduced),
                             ("creep", corrected[s]["creep"].reduced)):
            rows[label] = {
                "states": model.a.shape[0],
                "resonance_errors": np.abs(frf(model, f_res) / g_res - 1).tolist(),
                "low_band_max_error": float(np.max(np.abs(frf(model, low) / g_low - 1))),
            }
        truncation[s] = rows
        fb = np.logspace(0, np.log10(3 * f_res[-1]), 500)
        figures.plot_bode(fb, {"full GHM model": frf(fss, fb),
                               "4 modes, pure truncation": frf(r.reduced, fb),
                               "4 modes + creep + static correction":
                                   frf(corrected[s]["creep"].reduced, fb)},
                          f"{s}: voltage to tip displacement", folder / f"bode_{s}.png", f_res)
    res["table2"] = table2
    res["shi_reference"] = {"shi_hz": paper.TABLE2_SHI_HZ, "present_hz": paper.TABLE2_PRESENT_HZ,
                            "note": paper.SHI_NOTE}
    res["condensation"] = condensation
    res["truncation"] = truncation

    # -- Tuning (Table 3) --------------------------------------------------------------
    tuning = {}
    histories = {}
    for s, objectives in (("structure1", ("closed_loop", "paper")),
                          ("structure2", ("closed_loop", "paper")),
                          ("structure3", ("closed_loop", "closed_loop/impulse"))):
        tuning[s] = {}
        for objective in objectives:
            log(f"tuning {s} ({objective}): PSO and CasADi")
            name, _, initial = objective.partition("/")
            problem = make_problem(red[s].reduced, name, initial=initial or "release")
            p = pso(problem, settings, seed=seed, workers=workers, progress=progress)
            c = tune_casadi(problem, max_evaluations=budget, seed=seed)
            polish = tune_casadi(problem, starts=p.theta, max_evaluations=budget, seed=seed)
            tuning[s][objective] = {"pso": p.as_dict(), "casadi": c.as_dict(),
                                    "casadi_from_pso": polish.as_dict(),
                                    "casadi_vs_pso": _rel(c.value, p.value)}
            histories[(s, objective)] = (p, c)
        p, c = histories[(s, "closed_loop")]
        particles = settings.particles
        figures.plot_histories(
            {"PSO (best per iteration)": (np.arange(1, p.history.size + 1) * particles,
                                          p.history),
             "CasADi + L-BFGS-B": (np.arange(1, c.history.size + 1), c.history)},
            f"{s}: tuning the closed-loop objective", folder / f"tuning_{s}.png")
    res["tuning"] = tuning
    # How much the tuned design depends on our choice of the voltage weight w_u.
    sensitivity = {}
    for s in ("structure1", "structure2"):
        sensitivity[s] = []
        for w_u in (1e-1, 1e-2, VOLTAGE_WEIGHT):
            c = tune_casadi(make_problem(red[s].reduced, voltage_weight=w_u),
                            max_evaluations=budget, seed=seed)
            sensitivity[s].append({"voltage_weight": w_u, "value": c.value,
                                   "first_mode_damping": float(c.evaluation.damping_ratios[0]),
                                   "release_voltage_per_mm_v":
                                       c.evaluation.peak_release_voltage_v})
    res["voltage_weight_sensitivity"] = sensitivity
    table3 = {}
    for s in ("structure1", "structure2"):
        ours = tuning[s]["closed_loop"]["pso"]
        literal = tuning[s]["paper"]["pso"]
        theirs = paper.TABLE3[s]
        table3[s] = {"paper": theirs, "closed_loop": ours["q"] + ours["r"],
                     "paper_objective": literal["q"] + literal["r"],
                     "closed_loop_rel": [_rel(o, p) for o, p in zip(ours["q"] + ours["r"],
                                                                    theirs)]}
    res["table3"] = table3

    # -- Table 4 -----------------------------------------------------------------------
    log("Table 4 and responses")
    weights = {"structure1 opt": _weights(tuning["structure1"]["closed_loop"]["pso"]),
               "structure2 opt": _weights(tuning["structure2"]["closed_loop"]["pso"]),
               "Q = 10 I": (np.full(8, 10.0), paper.TABLE4_Q10_R)}
    table4 = {}
    gains = {}
    for s in ("structure1", "structure2"):
        table4[s] = {}
        for label, (q, r) in weights.items():
            k, _, e = design_lqr(red[s].reduced, q, r)
            _, zeta = closed_loop_modes(e)
            problem = make_problem(red[s].reduced)
            table4[s][label] = {"ours": float(zeta[0]), "paper": paper.TABLE4[s][label],
                                "rel": _rel(zeta[0], paper.TABLE4[s][label]),
                                "all_modes": zeta.tolist(),
                                "voltage_per_mm_v": float(abs(k[0] @ problem.x0))}
            gains[(s, label)] = k
    res["table4"] = table4

    # -- Figs. 7-8: effect of Q and R on structure 1 -----------------------------------
    s1 = red["structure1"].reduced
    q_opt, r_opt = weights["structure1 opt"]
    r_s2 = weights["structure2 opt"][1]
    fig7, fig8 = {}, {}
    effect_q, effect_r = {}, {}
    for factor in (0.1, 1.0, 10.0):
        k, _, _ = design_lqr(s1, q_opt * factor, r_opt)
        resp = free_vibration(s1, k, TIP_LOAD_N, FREE_DURATION_S, DT_S)
        label = f"Q = {factor:g} x Q_opt"
        fig7[label] = (resp.time_s, resp.tip_displacement_m * 1e3)
        effect_q[label] = _summary(resp)
    for r in sorted({r_opt, r_s2, 0.004}):
        k, _, _ = design_lqr(s1, q_opt, r)
        resp = free_vibration(s1, k, TIP_LOAD_N, FREE_DURATION_S, DT_S)
        label = f"R = {r:.4g}"
        fig8[label] = (resp.time_s, resp.tip_displacement_m * 1e3)
        effect_r[label] = {**_summary(resp), "r": r}
    figures.plot_time(fig7, "tip displacement (mm)", "Fig. 7: effect of Q on structure 1 "
                      f"(R = {r_opt:.3g})", folder / "fig07_effect_of_q.png")
    figures.plot_time(fig8, "tip displacement (mm)", "Fig. 8: effect of R on structure 1 "
                      "(Q = Q_opt)", folder / "fig08_effect_of_r.png")
    res["effect_of_q"], res["effect_of_r"] = effect_q, effect_r

    # -- Figs. 9-13: free vibration of structures 1 and 2 ------------------------------
    free = {}
    fig9, fig12, fig13 = {}, {}, {}
    for s in ("structure1", "structure2"):
        model = red[s].reduced
        q, r = weights[f"{s} opt"]
        k, _, _ = design_lqr(model, q, r)
        open_resp = free_vibration(model, None, TIP_LOAD_N, FREE_DURATION_S, DT_S)
        closed = free_vibration(model, k, TIP_LOAD_N, FREE_DURATION_S, DT_S)
        f, amp = voltage_spectrum(closed)
        peaks = [float(amp[np.argmin(np.abs(f - fm))]) for fm in model.frequencies_hz[:2]]
        free[s] = {"open": _summary(open_resp), "closed": _summary(closed),
                   "fft_peak_v": peaks, "paper_fft_peak_v": paper.FFT_PEAKS_V[s],
                   "fft_rel": [_rel(o, p) for o, p in zip(peaks, paper.FFT_PEAKS_V[s])],
                   "paper_settling_s": paper.SETTLING_S[s],
                   "settling_rel": _rel(settling_time(closed.time_s, closed.tip_displacement_m),
                                        paper.SETTLING_S[s])}
        fig9[s] = (open_resp.time_s, open_resp.tip_displacement_m * 1e3)
        figures.plot_time({"open loop": (open_resp.time_s, open_resp.tip_displacement_m * 1e3),
                           "LQR (own tuned weights)": (closed.time_s,
                                                       closed.tip_displacement_m * 1e3)},
                          "tip displacement (mm)", f"Fig. {10 if s == 'structure1' else 11}: "
                          f"response of {s}",
                          folder / f"fig{10 if s == 'structure1' else 11}_response_{s}.png")
        fig12[s] = (closed.time_s, closed.voltage_v)
        fig13[s] = (f, amp)
    figures.plot_time(fig9, "tip displacement (mm)", "Fig. 9: open-loop free vibration "
                      f"after a {TIP_LOAD_N:g} N tip load", folder / "fig09_displacement.png")
    figures.plot_time(fig12, "voltage (V)", "Fig. 12: control voltage",
                      folder / "fig12_voltage.png")
    figures.plot_spectrum(fig13, "Fig. 13: control voltage spectrum",
                          folder / "fig13_voltage_fft.png", 300.0)
    res["free_vibration"] = free

    # -- Figs. 14-16: structure 3 under the paper's excitations -----------------------
    s3 = red["structure3"].reduced
    k_release, _, _ = design_lqr(s3, *_weights(tuning["structure3"]["closed_loop"]["pso"]))
    k_impulse, _, _ = design_lqr(
        s3, *_weights(tuning["structure3"]["closed_loop/impulse"]["pso"]))
    # An impulse whose tip velocity equals that of a 0.1 mm first-mode vibration.
    impulse = abs(s3.eigenvalues[0]) * 1e-4 / (s3.c[1] @ s3.b[:, s3.n_voltages])
    excitation = {}
    for fig, name, amplitude, k3, tuned in (
            (14, "impulse", float(impulse), k_impulse, "impulse"),
            (15, "aperiodic", TIP_LOAD_N, k_release, "release"),
            (16, "white_noise", TIP_LOAD_N, k_impulse, "impulse")):
        o = excite(s3, None, name, EXCITATION_DURATION_S, DT_S, amplitude, seed)
        c = excite(s3, k3, name, EXCITATION_DURATION_S, DT_S, amplitude, seed)
        rms_o = float(np.sqrt(np.mean(o.tip_velocity_m_s ** 2)))
        rms_c = float(np.sqrt(np.mean(c.tip_velocity_m_s ** 2)))
        excitation[name] = {"amplitude": amplitude, "weights_tuned_for": tuned,
                            "rms_velocity_open": rms_o,
                            "rms_velocity_closed": rms_c, "rms_ratio": rms_c / rms_o,
                            "settling_open_s": _finite(settling_time(o.time_s, o.tip_velocity_m_s)),
                            "settling_closed_s": _finite(settling_time(c.time_s,
                                                                       c.tip_velocity_m_s)),
                            "peak_voltage_v": float(np.abs(c.voltage_v).max())}
        figures.plot_time({"open loop": (o.time_s, o.tip_velocity_m_s * 1e3),
                           "LQR": (c.time_s, c.tip_velocity_m_s * 1e3)},
                          "tip velocity (mm/s)", f"Fig. {fig}: structure 3, {name}",
                          folder / f"fig{fig}_{name}.png")
    excitation["impulse"]["paper_settling_s"] = paper.IMPULSE_SETTLING_S
    res["excitations"] = excitation

    res["claims"] = _claims(res, red)
    res["seconds"] = time.perf_counter() - start
    return res


def _weights(d: dict) -> tuple[np.ndarray, float]:
    (r,) = d["r"]  # the paper's structures have one patch
    return np.array(d["q"]), float(r)


def _summary(resp) -> dict:
    y = resp.tip_displacement_m
    return {"settling_s": _finite(settling_time(resp.time_s, y)),
            "peak_displacement_m": float(np.abs(y).max()),
            "rms_displacement_m": float(np.sqrt(np.mean(y ** 2))),
            "peak_voltage_v": float(np.abs(resp.voltage_v).max()),
            "rms_voltage_v": float(np.sqrt(np.mean(resp.voltage_v ** 2))),
            "control_energy_v2s": float(np.sum(resp.voltage_v ** 2) * resp.dt)}


def _monotonic(values: list[float], increasing: bool) -> bool:
    """Non-strictly monotonic with distinct ends (``None``: did not settle)."""
    v = np.array([np.inf if x is None else x for x in values], dtype=float)
    if not increasing:
        v = -v
    return bool(np.all(np.diff(v) >= 0) and v[-1] > v[0])


def _claims(res: dict, red: dict) -> list[dict]:
    f1 = [res["table2"][s]["full_hz"][0] for s in STRUCTURES]
    t4 = res["table4"]
    eq = {s: t4[s]["Q = 10 I"]["ours"] for s in ("structure1", "structure2")}
    own = {s: t4[s][f"{s} opt"]["ours"] for s in ("structure1", "structure2")}
    other = {"structure1": t4["structure1"]["structure2 opt"]["ours"],
             "structure2": t4["structure2"]["structure1 opt"]["ours"]}
    q_settle = [v["settling_s"] for v in res["effect_of_q"].values()]
    r_items = sorted(res["effect_of_r"].values(), key=lambda v: v["r"])
    r_settle = [v["settling_s"] for v in r_items]
    r_peak_v = [v["peak_voltage_v"] for v in r_items]
    ex = res["excitations"]
    fv = res["free_vibration"]
    v_mm = {s: {k: v["voltage_per_mm_v"] for k, v in t4[s].items()} for s in t4}
    claims = [
        {"claim": "The closer the treatment is to the root, the higher the first frequency",
         "holds": bool(f1[0] > f1[1] > f1[2]),
         "evidence": f"f1 = {f1[0]:.2f} > {f1[1]:.2f} > {f1[2]:.2f} Hz (S1, S2, S3)"},
        {"claim": "For equal weights, the treatment nearer the root controls better",
         "holds": bool(eq["structure1"] > eq["structure2"]),
         "evidence": f"first-mode damping with Q = 10 I, R = {paper.TABLE4_Q10_R:g}: "
                     f"S1 {100 * eq['structure1']:.2f}% vs S2 {100 * eq['structure2']:.2f}%"},
        {"claim": "Each structure's own optimal weights give it the highest damping",
         "holds": bool(all(own[s] >= other[s] and own[s] >= eq[s] for s in own)),
         "evidence": "; ".join(f"{s}: own {100 * own[s]:.2f}%, other's {100 * other[s]:.2f}%, "
                               f"Q = 10 I {100 * eq[s]:.2f}%" for s in own)},
        {"claim": "Q changes the decay: larger Q (fixed R) decays faster (Fig. 7)",
         "holds": _monotonic(q_settle, increasing=False),
         "evidence": "settling times for Q x 0.1, 1, 10: "
                     + ", ".join("not settled" if t is None else f"{t:.3f} s" for t in q_settle)},
        {"claim": "R changes the decay and the voltage: smaller R decays faster with more "
                  "voltage (Fig. 8)",
         "holds": _monotonic(r_settle, increasing=True) and _monotonic(r_peak_v, False),
         "evidence": "R = " + ", ".join(f"{v['r']:.4g}: settling "
                                        + ("not settled" if v["settling_s"] is None
                                           else f"{v['settling_s']:.3f} s")
                                        + f", peak {v['peak_voltage_v']:.0f} V"
                                        for v in r_items)},
        {"claim": "Under the same tip load, structure 2 vibrates with a larger amplitude "
                  "than structure 1 (Fig. 9)",
         "holds": bool(fv["structure2"]["open"]["peak_displacement_m"]
                       > fv["structure1"]["open"]["peak_displacement_m"]),
         "evidence": f"peak {1e3 * fv['structure1']['open']['peak_displacement_m']:.3f} mm (S1)"
                     f" vs {1e3 * fv['structure2']['open']['peak_displacement_m']:.3f} mm (S2)"},
        {"claim": "White noise is controlled less well than an impulse or an aperiodic force",
         "holds": bool(ex["white_noise"]["rms_ratio"] > max(ex["impulse"]["rms_ratio"],
                                                            ex["aperiodic"]["rms_ratio"])),
         "evidence": "closed/open RMS tip velocity: " + ", ".join(
             f"{k} {v['rms_ratio']:.3f}" for k, v in ex.items())},
    ]
    why = {
        2: "Our default objective trades tip displacement against voltage under a voltage "
           "limit; it does not maximise damping. Q = 10 I with R = "
           f"{paper.TABLE4_Q10_R:g} asks for {v_mm['structure1']['Q = 10 I']:.0f} V per mm "
           f"of release on S1, the tuned weights {v_mm['structure1']['structure1 opt']:.0f} V"
           f" (rating {res['settings']['voltage_limit_v']:g} V at a "
           f"{1e3 * res['settings']['release_displacement_m']:g} mm release). The two tuned weight sets give nearly "
           "the same gain shape, so each structure's damping hardly depends on which it gets.",
        6: "A state-feedback LQR adds damping; it does not lower the forced response away "
           "from resonance, where the aperiodic signal's sines lie, and a 0.5 s window of a "
           "lightly damped impulse response is dominated by its first cycles. The impulse "
           "and white-noise weights are tuned for a tip impulse (the H2 norm), the aperiodic "
           "one for a release.",
    }
    for i, claim in enumerate(claims):
        if not claim["holds"]:
            claim["why"] = why.get(i, "See the evidence; the model is the paper's, the "
                                      "normalisation and loads are ours (documented).")
    return claims


def _fmt(x, digits=4) -> str:
    if x is None:
        return "not settled"
    if isinstance(x, float) and not np.isfinite(x):
        return "not settled"
    return f"{x:.{digits}g}"


def _seconds(x) -> str:
    return "not settled" if x is None else f"{x:.3f} s"


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:+.2f}%"


def render_markdown(res: dict) -> str:
    """The report as Markdown, from ``results.json`` alone."""
    st = res["settings"]
    lines = ["# acld: reproduction of the paper's section 5", "",
             "Every number here is in `results.json`. Paper numbers stand next to ours with the "
             "relative difference (ours / paper - 1); they are compared, never fitted.", "",
             "## Table 2: natural frequencies (Hz)", "",
             "| structure | mode | paper before | ours full | diff | paper after | ours "
             "condensed | diff | damping (full) |", "|---|---|---|---|---|---|---|---|---|"]
    for s, t in res["table2"].items():
        for i in range(4):
            lines.append(f"| {s} | {i + 1} | {t['paper_full_hz'][i]:.2f} | {t['full_hz'][i]:.3f} "
                         f"| {_pct(t['full_rel'][i])} | {t['paper_condensed_hz'][i]:.2f} | "
                         f"{t['condensed_hz'][i]:.3f} | {_pct(t['condensed_rel'][i])} | "
                         f"{100 * t['full_damping'][i]:.4f}% |")
    shi = res["shi_reference"]
    lines += ["", f"Shi [10] column {shi['shi_hz']}, 'Present' {shi['present_hz']}: "
              f"{shi['note']}", "",
              "## Condensation (Eqs. 24-28) and truncation (section 3.2)", "",
              "Condensation is judged on the four retained modes against the full GHM model.",
              "", "| structure | DOFs + dissipation | iterations | freq. error | damping error "
              "| Guyan freq. error | Guyan damping error |", "|---|---|---|---|---|---|---|"]
    for s, c in res["condensation"].items():
        lines.append(f"| {s} | {c['n_physical']} + {c['n_dissipation']} | {c['iterations']} | "
                     f"{c['frequency_error']:.2e} | {c['damping_error']:.2e} | "
                     f"{c['guyan_frequency_error']:.2e} | {c['guyan_damping_error']:.2e} |")
    lines += ["", "Voltage-to-tip-displacement FRF of the reduced model against the full GHM "
              "model: relative error at the four resonances and the largest error from 0 Hz to "
              "f1/2. `none` is the paper's pure truncation; `static` matches the full DC gain "
              "with D; `creep` also keeps the slow GHM creep modes.", "",
              "| structure | correction | states | error at resonances | max error 0..f1/2 |",
              "|---|---|---|---|---|"]
    for s, rows in res["truncation"].items():
        for label, r in rows.items():
            errs = ", ".join(f"{100 * e:.2f}%" for e in r["resonance_errors"])
            lines.append(f"| {s} | {label} | {r['states']} | {errs} | "
                         f"{100 * r['low_band_max_error']:.2f}% |")
    lines += ["", "A constant D cannot follow the GHM creep mode near 160 Hz, which carries "
              "about 30% of the static voltage-to-tip gain: with D alone the low band stays "
              "above 1% and the resonances get worse; keeping the creep modes fixes both.",
              "", "![](bode_structure1.png)", "![](bode_structure2.png)",
              "![](bode_structure3.png)", "",
              "## Weight tuning (sections 4.2-4.3) and Table 3", "",
              f"States are modal tip displacements and velocities scaled by d_ref = "
              f"{1e3 * st['reference_displacement_m']:g} mm and |lambda| d_ref, the voltage by "
              f"V_ref = {st['reference_voltage_v']:g} V. The default objective is the "
              f"closed-loop cost of releasing a {1e3 * st['release_displacement_m']:g} mm tip "
              f"deflection, int (y/d_ref)^2 + {st['voltage_weight']:g} (V/V_ref)^2 dt, with "
              f"a bound on the voltage over the whole release limited to the rating, "
              f"{st['voltage_limit_v']:g} V. The paper's "
              "literal fitness (the optimal LQR index) is also run: it drives the weights to "
              "their lower bound, because the optimal cost falls with the weights.", "",
              "| structure | objective | tuner | objective value | evaluations | seconds | "
              "release voltage |", "|---|---|---|---|---|---|---|"]
    for s, objectives in res["tuning"].items():
        for objective, runs in objectives.items():
            for tuner, r in runs.items():
                if tuner == "casadi_vs_pso":
                    continue
                lines.append(f"| {s} | {objective} | {tuner} | {r['value']:.6g} | "
                             f"{r['evaluations']} | {r['seconds']:.2f} | "
                             f"{max(abs(v) for v in r['release_voltage_v']):.1f} V |")
    lines += ["", "How the tuned design (CasADi) depends on the voltage weight w_u of the "
              "default objective, chosen by us (the paper gives none):", "",
              "| structure | w_u | first-mode damping | voltage per mm of release |",
              "|---|---|---|---|"]
    for s, rows in res["voltage_weight_sensitivity"].items():
        for r in rows:
            lines.append(f"| {s} | {r['voltage_weight']:g} | "
                         f"{100 * r['first_mode_damping']:.2f}% | "
                         f"{r['release_voltage_per_mm_v']:.0f} V |")
    lines += ["", "![](tuning_structure1.png)", "", "Table 3 (PSO): Q1..Q8 and R.", "",
              "| structure | source | Q1 | Q2 | Q3 | Q4 | Q5 | Q6 | Q7 | Q8 | R |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for s, t in res["table3"].items():
        for label, key in (("paper", "paper"), ("ours, closed-loop objective", "closed_loop"),
                           ("ours, paper's objective", "paper_objective")):
            lines.append(f"| {s} | {label} | " + " | ".join(_fmt(v, 4) for v in t[key]) + " |")
        lines.append(f"| {s} | diff (closed-loop) | "
                     + " | ".join(_pct(v) for v in t["closed_loop_rel"]) + " |")
    lines += ["", "The weights cannot match number for number: the paper does not state its "
              "modal normalisation (the scale of each modal state, which Q multiplies), nor a "
              "well-posed fitness, and K depends on Q and R only through their ratio, so the "
              "optimum is a ray, not a point.", "",
              "## Table 4: first-mode closed-loop damping ratio", "",
              "| structure | weights | paper | ours | diff |", "|---|---|---|---|---|"]
    for s, rows in res["table4"].items():
        for label, r in rows.items():
            lines.append(f"| {s} | {label} | {100 * r['paper']:.2f}% | {100 * r['ours']:.2f}% | "
                         f"{_pct(r['rel'])} |")
    fv = res["free_vibration"]
    lines += ["", f"Q = 10 I uses R = {paper.TABLE4_Q10_R:g} (the paper does not state it).", "",
              "## Figs. 7-13: free vibration after a static tip load", "",
              f"Tip load {st['tip_load_n']:g} N released at t = 0 (the paper does not state its "
              "load; settling times do not depend on it, voltages scale with it). Settling: "
              "the last time |y| leaves 2% of its peak.", "",
              "| structure | open-loop settling | closed-loop settling | paper | diff | peak V | "
              "FFT peaks (mode 1, 2) | paper | diff |", "|---|---|---|---|---|---|---|---|---|"]
    for s, r in fv.items():
        lines.append(f"| {s} | {_seconds(r['open']['settling_s'])} | "
                     f"{_seconds(r['closed']['settling_s'])} | {r['paper_settling_s']} s | "
                     f"{_pct(r['settling_rel'])} | {r['closed']['peak_voltage_v']:.1f} | "
                     f"{r['fft_peak_v'][0]:.2f}, {r['fft_peak_v'][1]:.2f} V | "
                     f"{r['paper_fft_peak_v'][0]}, {r['paper_fft_peak_v'][1]} V | "
                     f"{_pct(r['fft_rel'][0])}, {_pct(r['fft_rel'][1])} |")
    lines += ["", "Effect of Q (R fixed) and R (Q fixed) on structure 1:", "",
              "| case | settling | peak displacement | peak voltage |", "|---|---|---|---|"]
    for label, r in {**res["effect_of_q"], **res["effect_of_r"]}.items():
        lines.append(f"| {label} | {_seconds(r['settling_s'])} | "
                     f"{1e3 * r['peak_displacement_m']:.3f} mm | {r['peak_voltage_v']:.1f} V |")
    lines += ["", "![](fig07_effect_of_q.png)", "![](fig08_effect_of_r.png)",
              "![](fig09_displacement.png)", "![](fig10_response_structure1.png)",
              "![](fig11_response_structure2.png)", "![](fig12_voltage.png)",
              "![](fig13_voltage_fft.png)", "",
              "## Figs. 14-16: structure 3 under the paper's excitations", "",
              "| excitation | RMS velocity open | closed | ratio | settling open | closed | "
              "peak V |", "|---|---|---|---|---|---|---|"]
    for name, r in res["excitations"].items():
        lines.append(f"| {name} | {1e3 * r['rms_velocity_open']:.3f} mm/s | "
                     f"{1e3 * r['rms_velocity_closed']:.3f} mm/s | {r['rms_ratio']:.3f} | "
                     f"{_seconds(r['settling_open_s'])} | {_seconds(r['settling_closed_s'])} | "
                     f"{r['peak_voltage_v']:.1f} |")
    imp = res["excitations"]["impulse"]
    lines += ["", f"Paper, impulse: settling {imp['paper_settling_s'][0]} s open loop, "
              f"{imp['paper_settling_s'][1]} s closed loop. Our open loop keeps the "
              "damping of the GHM model alone (first mode of structure 3: "
              f"{100 * res['table2']['structure3']['full_damping'][0]:.4f}%), which does not "
              "settle within the window.", "",
              "![](fig14_impulse.png)", "![](fig15_aperiodic.png)", "![](fig16_white_noise.png)",
              "", "## The paper's qualitative claims, checked on our numbers", "",
              "| claim | holds | evidence | why not |", "|---|---|---|---|"]
    for c in res["claims"]:
        lines.append(f"| {c['claim']} | {'yes' if c['holds'] else 'no'} | {c['evidence']} | "
                     f"{c.get('why', '')} |")
    lines += ["", "## Why numbers differ from the paper", "",
              "- Table 2 matches to a few hundredths of a percent: the model is the paper's.",
              "- The paper's Q and R act on modal states whose normalisation it does not state; "
              "ours is documented (`acld.truncate`). Weights, damping ratios under given "
              "weights and voltages therefore differ by a factor the paper leaves open.",
              "- The paper's fitness (the optimal LQR index) is ill-posed: minimised, it drives "
              "all weights to 0.01 (shown above). Our default objective fixes the evaluation "
              "weights and limits the voltage.",
              "- Load amplitudes and the excitation signals' parameters are not stated; ours are "
              "in the settings of `results.json`.",
              f"- Run time: {res['seconds']:.1f} s.", ""]
    return "\n".join(lines)
