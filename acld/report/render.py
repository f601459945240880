"""The report's output: ``report.md`` from the results alone, and the figures.

:func:`render_markdown` reads nothing but ``results`` (the content of ``results.json``),
so the Markdown can be rebuilt from a saved ``results.json``. Every number in its prose
comes from the results. :func:`draw_figures` draws the PNG files, each named in
:data:`FIGURE_FILES`, from the results and the curves the experiments returned.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from acld.report.experiments import FULL_LOOP_CONTROLLERS, STRUCTURES

#: Fig. 10 and 11 are the responses of structures 1 and 2.
RESPONSE_FIGURE = {"structure1": 10, "structure2": 11}
FREE_VIBRATION_FIGURES = ("fig07_effect_of_q.png", "fig08_effect_of_r.png",
                          "fig09_displacement.png",
                          *(f"fig{n}_response_{s}.png" for s, n in RESPONSE_FIGURE.items()),
                          "fig12_voltage.png", "fig13_voltage_fft.png")
EXCITATION_FIGURES = ("fig14_impulse.png", "fig15_aperiodic.png", "fig16_white_noise.png")
FIGURE_FILES = (tuple(f"bode_{s}.png" for s in STRUCTURES)
                + tuple(f"tuning_{s}.png" for s in STRUCTURES)
                + FREE_VIBRATION_FIGURES + EXCITATION_FIGURES)
#: Every file a report folder holds.
REPORT_FILES = ("report.md", "results.json") + FIGURE_FILES


def _fmt(x, digits=4) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "not settled"
    return f"{x:.{digits}g}"


def _seconds(x, window_s: float) -> str:
    """A settling time, or that it did not settle within the simulated window."""
    return f"not settled within the {window_s:g} s window" if x is None else f"{x:.3f} s"


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:+.2f}%"


def _images(*names: str) -> list[str]:
    return [f"![]({name})" for name in names]


def _table2(res: dict) -> list[str]:
    lines = ["## Table 2: natural frequencies (Hz)", "",
             "| structure | mode | paper before | ours full | diff | paper after | ours "
             "condensed | diff | damping (full) |", "|---|---|---|---|---|---|---|---|---|"]
    for s, t in res["table2"].items():
        for i in range(len(t["full_hz"])):
            lines.append(f"| {s} | {i + 1} | {t['paper_full_hz'][i]:.2f} | {t['full_hz'][i]:.3f} "
                         f"| {_pct(t['full_rel'][i])} | {t['paper_condensed_hz'][i]:.2f} | "
                         f"{t['condensed_hz'][i]:.3f} | {_pct(t['condensed_rel'][i])} | "
                         f"{100 * t['full_damping'][i]:.4f}% |")
    shi = res["shi_reference"]
    return lines + ["", f"Shi [10] column {tuple(shi['shi_hz'])}, 'Present' "
                    f"{tuple(shi['present_hz'])}: {shi['note']}", ""]


def _validation(res: dict) -> list[str]:
    """Benchmarks against published and closed-form solutions (``acld validate``)."""
    rows = res.get("validation")
    if not rows:  # a results.json written before the benchmarks existed
        return []
    failed = sum(not r["pass"] for r in rows)
    lines = ["## Validation against published and closed-form solutions", "",
             f"{len(rows) - failed} of {len(rows)} within tolerance (64 elements; sources "
             "and derivations in `acld/study/validation.py`; `acld validate` prints the same "
             "table).", "", "| benchmark | source | quantity | reference | ours | diff | "
             "tolerance | pass |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['benchmark']} | {r['source']} | {r['quantity']} | "
                     f"{r['reference']:.7g} | {r['ours']:.7g} | "
                     f"{r['relative_difference']:+.2e} | {r['tolerance']:.0e} | "
                     f"{'yes' if r['pass'] else '**no**'} |")
    return lines + [""]


def _condensation(res: dict) -> list[str]:
    n_modes = len(next(iter(res["table2"].values()))["full_hz"])
    lines = ["## Condensation (Eqs. 24-28) and truncation (section 3.2)", "",
             f"Condensation is judged on the {n_modes} retained modes against the full GHM "
             "model.", "", "| structure | DOFs + dissipation | iterations | freq. error | "
             "damping error | Guyan freq. error | Guyan damping error |",
             "|---|---|---|---|---|---|---|"]
    for s, c in res["condensation"].items():
        lines.append(f"| {s} | {c['n_physical']} + {c['n_dissipation']} | {c['iterations']} | "
                     f"{c['frequency_error']:.2e} | {c['damping_error']:.2e} | "
                     f"{c['guyan_frequency_error']:.2e} | {c['guyan_damping_error']:.2e} |")
    return lines + [""]


def _creep_sentence(res: dict) -> str:
    rows, creep = res["truncation"], res["creep_mode"]
    static_low = [r["static"]["low_band_max_error"] for r in rows.values()]
    creep_low = [r["creep"]["low_band_max_error"] for r in rows.values()]
    worse = sum(s > n for r in rows.values()
                for s, n in zip(r["static"]["resonance_errors"], r["none"]["resonance_errors"]))
    total = sum(len(r["none"]["resonance_errors"]) for r in rows.values())
    creep_res = max(max(r["creep"]["resonance_errors"]) for r in rows.values())
    modes = "; ".join(f"{c['frequency_hz']:.0f} Hz for {s} ({100 * c['dc_share']:+.0f}%)"
                      for s, c in creep.items())
    opposes = (" (a negative share opposes the net static deflection)"
               if any(c["dc_share"] < 0 for c in creep.values()) else "")
    verdict = ("A constant D cannot follow it across the band" if min(static_low)
               > max(creep_low) else "A constant D does about as well as the creep states")
    return (f"In the full model, the creep mode with the largest share of the static "
            f"voltage-to-tip gain (its residue over its eigenvalue, divided by the DC gain) "
            f"lies at {modes}{opposes}. {verdict}: with D alone the low-band error is "
            f"{100 * min(static_low):.2f}-{100 * max(static_low):.2f}% and {worse} of {total} "
            "resonance errors grow; keeping the creep modes brings the low band to at most "
            f"{100 * max(creep_low):.2f}% and every resonance to at most "
            f"{100 * creep_res:.2f}%.")


def _truncation(res: dict) -> list[str]:
    n_res = len(next(iter(res["truncation"].values()))["none"]["resonance_errors"])
    lines = ["Voltage-to-tip-displacement FRF of the reduced model against the full GHM "
             f"model: relative error at the {n_res} resonances and the largest error from 0 Hz "
             "to f1/2. `none` is the paper's pure truncation; `static` matches the full DC gain "
             "with D; `creep` also keeps the slow GHM creep modes.", "",
             "| structure | correction | states | error at resonances | max error 0..f1/2 |",
             "|---|---|---|---|---|"]
    for s, rows in res["truncation"].items():
        for label, r in rows.items():
            errs = ", ".join(f"{100 * e:.2f}%" for e in r["resonance_errors"])
            lines.append(f"| {s} | {label} | {r['states']} | {errs} | "
                         f"{100 * r['low_band_max_error']:.2f}% |")
    return lines + ["", _creep_sentence(res), "",
                    *_images(*(f"bode_{s}.png" for s in res["truncation"])), ""]


def _paper_objective_sentence(res: dict) -> str:
    po = res["paper_objective"]
    ranges = "; ".join(f"{s}: Q {p['q_min']:.3g} to {p['q_max']:.3g}, R {p['r']:.3g}"
                       for s, p in po.items())
    below = all(p["value_at_lower_bound"] <= p["value"] for p in po.values())
    bound = next(iter(po.values()))["lower_bound"]
    return (f"The paper's literal fitness (the optimal LQR index) is also run (PSO: {ranges}). "
            f"With every weight at its lower bound {bound:g} it is "
            + ", ".join(f"{p['value_at_lower_bound']:.4g} ({s})" for s, p in po.items())
            + (", below the tuned values: the optimal cost falls with the weights, so a "
               "minimiser heads for the lower bound." if below else
               ", not below every tuned value."))


def _tuning(res: dict) -> list[str]:
    st = res["settings"]
    d_mm = 1e3 * st["reference_displacement_m"]
    lines = ["## Weight tuning (sections 4.2-4.3) and Table 3", "",
             f"States are modal tip displacements and velocities scaled by d_ref = {d_mm:g} mm "
             f"and |lambda| d_ref, the voltage by V_ref = {st['reference_voltage_v']:g} V. The "
             f"default objective is the closed-loop cost of releasing a "
             f"{1e3 * st['release_displacement_m']:g} mm tip deflection, int (y/d_ref)^2 + {st['voltage_weight']:g} (V/V_ref)^2 dt, with a "
             f"bound on the voltage over the whole release of a "
             f"{1e3 * st['release_displacement_m']:g} mm deflection limited to the piezo's "
             f"rating, {st['voltage_limit_v']:g} V (0.5 kV/mm across its thickness, our "
             f"assumption). " + _paper_objective_sentence(res), "",
             "| structure | objective | tuner | objective value | evaluations | seconds | "
             "release voltage |", "|---|---|---|---|---|---|---|"]
    for s, objectives in res["tuning"].items():
        for objective, runs in objectives.items():
            for tuner in ("pso", "casadi", "casadi_from_pso"):
                r = runs[tuner]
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
    return lines + ["", *_images("tuning_structure1.png"), ""]


def _table3(res: dict) -> list[str]:
    n_q = len(next(iter(res["table3"].values()))["paper"]) - 1
    names = [f"Q{i}" for i in range(1, n_q + 1)] + ["R"]
    lines = [f"Table 3 (PSO): Q1..Q{n_q} and R.", "", "| structure | source | "
             + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for s, t in res["table3"].items():
        for label, key in (("paper", "paper"), ("ours, closed-loop objective", "closed_loop"),
                           ("ours, paper's objective", "paper_objective")):
            lines.append(f"| {s} | {label} | " + " | ".join(_fmt(v, 4) for v in t[key]) + " |")
        lines.append(f"| {s} | diff (closed-loop) | "
                     + " | ".join(_pct(v) for v in t["closed_loop_rel"]) + " |")
    return lines + ["", "The weights cannot match number for number: the paper does not state "
                    "its modal normalisation (the scale of each modal state, which Q "
                    "multiplies), nor a well-posed fitness, and K depends on Q and R only "
                    "through their ratio, so the optimum is a ray, not a point.", ""]


def _table4(res: dict) -> list[str]:
    lines = ["## Table 4: first-mode closed-loop damping ratio", "",
             "| structure | weights | paper | ours | diff |", "|---|---|---|---|---|"]
    for s, rows in res["table4"].items():
        for label, r in rows.items():
            lines.append(f"| {s} | {label} | {100 * r['paper']:.2f}% | {100 * r['ours']:.2f}% | "
                         f"{_pct(r['rel'])} |")
    return lines + ["", f"Q = 10 I uses R = {res['settings']['q10_r']:g} (the paper does not "
                    "state it).", ""]


def _free_vibration(res: dict) -> list[str]:
    st = res["settings"]
    window = st["free_duration_s"]
    lines = ["## Figs. 7-13: free vibration after a static tip load", "",
             f"Tip load {st['tip_load_n']:g} N released at t = 0 (the paper does not state its "
             "load; settling times do not depend on it, voltages scale with it). Settling: "
             f"the last time |y| leaves {100 * st['settling_band']:g}% of its peak.", "",
             "| structure | open-loop settling | closed-loop settling | paper | diff | peak V | "
             "FFT peaks (mode 1, 2) | paper | diff |", "|---|---|---|---|---|---|---|---|---|"]
    for s, r in res["free_vibration"].items():
        lines.append(f"| {s} | {_seconds(r['open']['settling_s'], window)} | "
                     f"{_seconds(r['closed']['settling_s'], window)} | "
                     f"{r['paper_settling_s']} s | "
                     f"{_pct(r['settling_rel'])} | {r['closed']['peak_voltage_v']:.1f} | "
                     f"{r['fft_peak_v'][0]:.2f}, {r['fft_peak_v'][1]:.2f} V | "
                     f"{r['paper_fft_peak_v'][0]}, {r['paper_fft_peak_v'][1]} V | "
                     f"{_pct(r['fft_rel'][0])}, {_pct(r['fft_rel'][1])} |")
    lines += ["", "Effect of Q (R fixed) and R (Q fixed) on structure 1:", "",
              "| case | settling | peak displacement | peak voltage |", "|---|---|---|---|"]
    for label, r in {**res["effect_of_q"], **res["effect_of_r"]}.items():
        lines.append(f"| {label} | {_seconds(r['settling_s'], window)} | "
                     f"{1e3 * r['peak_displacement_m']:.3f} mm | {r['peak_voltage_v']:.1f} V |")
    return lines + ["", *_images(*FREE_VIBRATION_FIGURES), ""]


def _excitations(res: dict) -> list[str]:
    window = res["settings"]["excitation_duration_s"]
    lines = ["## Figs. 14-16: structure 3 under the paper's excitations", "",
             "| excitation | RMS velocity open | closed | ratio | settling open | closed | "
             "peak V |", "|---|---|---|---|---|---|---|"]
    for name, r in res["excitations"].items():
        lines.append(f"| {name} | {1e3 * r['rms_velocity_open']:.3f} mm/s | "
                     f"{1e3 * r['rms_velocity_closed']:.3f} mm/s | {r['rms_ratio']:.3f} | "
                     f"{_seconds(r['settling_open_s'], window)} | "
                     f"{_seconds(r['settling_closed_s'], window)} | "
                     f"{r['peak_voltage_v']:.1f} |")
    imp = res["excitations"]["impulse"]
    settles = ("which does not settle within the " f"{window:g} s window"
               if imp["settling_open_s"] is None else
               f"which settles in {imp['settling_open_s']:.3f} s")
    return lines + ["", f"Paper, impulse: settling {imp['paper_settling_s'][0]} s open loop, "
                    f"{imp['paper_settling_s'][1]} s closed loop. Our open loop keeps the "
                    "damping of the GHM model alone (first mode of structure 3: "
                    f"{100 * res['table2']['structure3']['full_damping'][0]:.4f}%), {settles}.",
                    "", *_images(*EXCITATION_FIGURES), ""]


def _spillover_lines(res: dict) -> list[str]:
    """One loud line per full loop that is unstable, from the numbers."""
    lines = []
    for s, sets in res["full_loop"].items():
        for label, rows in sets.items():
            for key, r in rows.items():
                if "refused" in r or r["stable"]:
                    continue
                what = f"{FULL_LOOP_CONTROLLERS[key]} on {s} ({label})"
                cause = ("Spillover" if r["spillover_unstable"] else
                         "Unstable, on the reduced model too")
                lines.append(f"**{cause}: {what} destabilises the full model (growth "
                             f"{r['max_real_part']:.4g} 1/s at {r['worst_pole_hz']:.5g} Hz)**")
    return lines + [""] if lines else []


def _full_loop(res: dict) -> list[str]:
    lines = ["## Reduced vs full closed loop", "", *_spillover_lines(res),
             "Each design on the 4-mode model reduced from the full GHM model's own modes, "
             "closed around the full GHM model: the LQR through the reduced model's modal "
             "filter; the old LQG (Kalman filter + the same LQR gain, no roll-off: the "
             "cautionary example, what `acld lqg` wrote before it checked); the default LQG "
             "(a second-order roll-off on the sensor at 1.5 times the fourth mode, and four "
             "residual modes in the estimator), each through a tip sensor at the default "
             "noises; the H-infinity law (tip velocity), robust to the truncation error "
             "measured on the full model; and PPF from each patch's charge (collocated, "
             "negative-imaginary). `acld control` refuses to write any of them whose "
             "full loop is unstable. The claim below is judged on the default designs. First "
             "mode: the reduced loop's first oscillatory pole and the full loop's pole "
             "nearest it. Each loop is also closed on the full models with every g_inf "
             "times 0.5 and 2 (what `acld control` checks by default; the LQR through the "
             "modal filter built from the nominal model): the last column.", "",
             *_scaled_summary(res),
             "| structure | weights | controller | first mode, reduced loop | full loop | "
             "full loop stable | largest real part | g_inf x 0.5 / x 2 |",
             "|---|---|---|---|---|---|---|---|"]
    for s, sets in res["full_loop"].items():
        for label, rows in sets.items():
            for key, r in rows.items():
                if "refused" in r:
                    lines.append(f"| {s} | {label} | {FULL_LOOP_CONTROLLERS[key]} | refused: "
                                 f"{r['refused']} | | | | |")
                    continue
                verdict = ("yes" if r["stable"] else
                           "**NO (spillover)**" if r["spillover_unstable"] else "**NO**")
                lines.append(f"| {s} | {label} | {FULL_LOOP_CONTROLLERS[key]} | "
                             f"{100 * r['reduced_damping_ratio']:.2f}% at "
                             f"{r['reduced_frequency_hz']:.3f} Hz | "
                             f"{100 * r['full_damping_ratio']:.2f}% at "
                             f"{r['full_frequency_hz']:.3f} Hz | {verdict} | "
                             f"{r['max_real_part']:.4g} 1/s at {r['worst_pole_hz']:.5g} Hz | "
                             f"{_scaled_cell(r)} |")
    return lines + [""]


def _scaled_cell(row: dict) -> str:
    """``yes`` or ``**NO** (+growth 1/s at f Hz)`` per VEM scale, separated by `` / ``."""
    return " / ".join("yes" if c["stable"] else
                      f"**NO** ({c['max_real_part']:+.3g} 1/s at {c['worst_pole_hz']:.4g} Hz)"
                      for c in row.get("vem_scales", [])) or "not checked"


def _scaled_summary(res: dict) -> list[str]:
    """One line: how many loops of each controller stay stable at both VEM scales."""
    counts: dict = {}
    for sets in res["full_loop"].values():
        for rows in sets.values():
            for key, r in rows.items():
                if "refused" in r or not r.get("vem_scales"):
                    continue
                both = r["stable"] and all(c["stable"] for c in r["vem_scales"])
                got = counts.setdefault(FULL_LOOP_CONTROLLERS[key], [0, 0])
                got[0], got[1] = got[0] + both, got[1] + 1
    if not counts:
        return []
    return ["Stable at nominal, 0.5x and 2x g_inf alike: " + "; ".join(
        f"{name} {n} of {m}" for name, (n, m) in counts.items()) + ".", ""]


def _claims(res: dict) -> list[str]:
    lines = ["## The paper's qualitative claims, checked on our numbers", "",
             "| claim | holds | evidence | why not |", "|---|---|---|---|"]
    for c in res["claims"]:
        lines.append(f"| {c['claim']} | {'yes' if c['holds'] else 'no'} | {c['evidence']} | "
                     f"{c.get('why', '')} |")
    return lines + [""]


def _differences(res: dict) -> list[str]:
    worst = {key: max(abs(d) for t in res["table2"].values() for d in t[key])
             for key in ("full_rel", "condensed_rel")}
    count = sum(len(t["full_rel"]) for t in res["table2"].values())
    po = res["paper_objective"]
    bounds = next(iter(po.values()))
    lowest = min(p["weight_min"] for p in po.values())
    highest = max(p["weight_max"] for p in po.values())
    return ["## Why numbers differ from the paper", "",
            f"- Table 2 matches to {100 * worst['full_rel']:.3f}% (full model) and "
            f"{100 * worst['condensed_rel']:.3f}% (condensed) at most, the largest of {count} "
            "differences each: the model is the paper's.",
            "- The paper's Q and R act on modal states whose normalisation it does not state; "
            "ours is documented (`acld.reduce.truncate`). Weights, damping ratios under given "
            "weights and voltages therefore differ by a factor the paper leaves open.",
            "- The paper's fitness (the optimal LQR index) is ill-posed: the optimal cost falls "
            f"with the weights, and our PSO on it ends with weights from {lowest:.3g} to "
            f"{highest:.3g} (bounds {bounds['lower_bound']:g} to {bounds['upper_bound']:g}; "
            "Table 3 above). Our default objective fixes the evaluation weights and limits "
            "the voltage.",
            "- Load amplitudes and the excitation signals' parameters are not stated; ours are "
            "in the settings of `results.json`.",
            f"- Run time: {res['seconds']:.1f} s{_machine(res.get('machine'))}; the tuning "
            "times above are from the same run.", ""]


def _machine(m: dict | None) -> str:
    """Where the times were measured: a time says little without the machine."""
    if not m:
        return " (machine not recorded)"
    load = m.get("load_average_1min")
    blas = m.get("openblas_threads") or "unset"
    return (f" on {m['cores']} usable cores of {m['cpu_count']} ({m['processor']}, "
            f"{m['platform']}, Python {m['python']}; load average "
            f"{'unknown' if load is None else f'{load:g}'} at the start, "
            f"OPENBLAS_NUM_THREADS {blas})")


#: The report's sections in order; a new experiment adds one block here.
SECTIONS = (_table2, _validation, _condensation, _truncation, _tuning, _table3, _table4, _free_vibration,
            _excitations, _full_loop, _claims, _differences)


def render_markdown(results: dict) -> str:
    """The report as Markdown, from ``results.json`` alone.

    Parameters
    ----------
    results : dict
        The content of ``results.json`` (what :func:`acld.report.reproduce` returns).
    """
    lines = ["# acld: reproduction of the paper's section 5", "",
             "Every number here is in `results.json`. Paper numbers stand next to ours with the "
             "relative difference (ours / paper - 1); they are compared, never fitted.", ""]
    for section in SECTIONS:
        lines += section(results)
    return "\n".join(lines)


# -- Figures -----------------------------------------------------------------------------

def _draw_bode(figures, curves: dict, folder: Path) -> None:
    for s, c in curves.items():
        figures.plot_bode(c["frequencies_hz"], c["curves"], f"{s}: voltage to tip displacement",
                          folder / f"bode_{s}.png", c["resonances_hz"])


def _draw_tuning(figures, res: dict, folder: Path) -> None:
    particles = res["settings"]["pso"]["particles"]
    for s, runs in res["tuning"].items():
        p, c = runs["closed_loop"]["pso"]["history"], runs["closed_loop"]["casadi"]["history"]
        figures.plot_histories(
            {"PSO (best per iteration)": (np.arange(1, len(p) + 1) * particles, np.array(p)),
             "CasADi + L-BFGS-B": (np.arange(1, len(c) + 1), np.array(c))},
            f"{s}: tuning the closed-loop objective", folder / f"tuning_{s}.png")


def _draw_effects(figures, curves: dict, folder: Path) -> None:
    figures.plot_time(curves["effect_of_q"]["curves"], "tip displacement (mm)",
                      f"Fig. 7: effect of Q on structure 1 (R = {curves['effect_of_q']['r']:.3g})",
                      folder / "fig07_effect_of_q.png")
    figures.plot_time(curves["effect_of_r"]["curves"], "tip displacement (mm)",
                      "Fig. 8: effect of R on structure 1 (Q = Q_opt)",
                      folder / "fig08_effect_of_r.png")


def _draw_free_vibration(figures, res: dict, curves: dict, folder: Path) -> None:
    for s, c in curves.items():
        n = RESPONSE_FIGURE[s]
        figures.plot_time({"open loop": c["open"], "LQR (own tuned weights)": c["closed"]},
                          "tip displacement (mm)", f"Fig. {n}: response of {s}",
                          folder / f"fig{n}_response_{s}.png")
    figures.plot_time({s: c["open"] for s, c in curves.items()}, "tip displacement (mm)",
                      f"Fig. 9: open-loop free vibration after a "
                      f"{res['settings']['tip_load_n']:g} N tip load",
                      folder / "fig09_displacement.png")
    figures.plot_time({s: c["voltage"] for s, c in curves.items()}, "voltage (V)",
                      "Fig. 12: control voltage", folder / "fig12_voltage.png")
    figures.plot_spectrum({s: c["spectrum"] for s, c in curves.items()},
                          "Fig. 13: control voltage spectrum", folder / "fig13_voltage_fft.png",
                          300.0)


def _draw_excitations(figures, curves: dict, folder: Path) -> None:
    for name, c in curves.items():
        figures.plot_time({"open loop": c["open"], "LQR": c["closed"]}, "tip velocity (mm/s)",
                          f"Fig. {c['figure']}: structure 3, {name}",
                          folder / f"fig{c['figure']}_{name}.png")


def draw_figures(results: dict, curves: dict, folder: str | Path) -> None:
    """Write every figure of :data:`FIGURE_FILES` into ``folder``.

    Parameters
    ----------
    results : dict
        The report's results (the tuning histories are drawn from them).
    curves : dict
        Experiment name to the curves it returned (``bode``, ``effect_of_q``,
        ``effect_of_r``, ``free_vibration``, ``excitations``).
    folder : str or pathlib.Path
        An existing folder.
    """
    from acld.io import figures

    folder = Path(folder)
    _draw_bode(figures, curves["bode"], folder)
    _draw_tuning(figures, results, folder)
    _draw_effects(figures, curves, folder)
    _draw_free_vibration(figures, results, curves["free_vibration"], folder)
    _draw_excitations(figures, curves["excitations"], folder)
