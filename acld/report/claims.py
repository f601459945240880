"""The paper's qualitative claims, each judged on the report's results.

A claim is an id, the paper's statement and a judge: a function of ``results`` (the
content of ``results.json``) that returns whether the claim holds, the evidence, and,
when it does not hold, an explanation built from the same numbers. Adding a claim is
adding one :class:`Claim` to :data:`CLAIMS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: Said of a failed claim that has no explanation of its own.
DEFAULT_WHY = ("See the evidence; the model is the paper's, the normalisation and loads "
               "are ours (documented).")


@dataclass(frozen=True)
class Verdict:
    """One claim judged.

    Attributes
    ----------
    holds : bool
    evidence : str
        The numbers the verdict rests on.
    why : str
        Why it does not hold, from the numbers (empty when it holds or has none).
    """

    holds: bool
    evidence: str
    why: str = ""


@dataclass(frozen=True)
class Claim:
    """A claim of the paper and its test.

    Attributes
    ----------
    id : str
        Stable key (results.json, tests).
    statement : str
        The claim as the report prints it.
    judge : callable
        ``judge(results) -> Verdict``.
    """

    id: str
    statement: str
    judge: Callable[[dict], Verdict]

    def check(self, results: dict) -> dict:
        """The claim judged on ``results``, as a JSON-ready dict.

        Parameters
        ----------
        results : dict
            The report's results.
        """
        verdict = self.judge(results)
        out = {"id": self.id, "claim": self.statement, "holds": bool(verdict.holds),
               "evidence": verdict.evidence}
        if not verdict.holds:
            out["why"] = verdict.why or DEFAULT_WHY
        return out


def _pct(x: float) -> str:
    return f"{100 * x:.2f}%"


def _seconds(x, window_s: float) -> str:
    """A settling time, or that it did not settle within the simulated window."""
    return f"not settled within the {window_s:g} s window" if x is None else f"{x:.3f} s"


def _monotonic(values: list, increasing: bool) -> bool:
    """Non-strictly monotonic with distinct ends (``None``: did not settle)."""
    v = np.array([np.inf if x is None else x for x in values], dtype=float)
    if not increasing:
        v = -v
    # Pairwise, not np.diff: two responses that both did not settle (inf, inf) are a tie,
    # and inf - inf would be NaN.
    return bool(np.all(v[1:] >= v[:-1]) and v[-1] > v[0])


def _first_frequency(results: dict) -> Verdict:
    f1 = {s: t["full_hz"][0] for s, t in results["table2"].items()}
    values = list(f1.values())
    return Verdict(all(a > b for a, b in zip(values, values[1:])),
                   "f1 = " + " > ".join(f"{v:.2f}" for v in values) + " Hz ("
                   + ", ".join(f1) + ")")


def _equal_weights(results: dict) -> Verdict:
    eq = {s: rows["Q = 10 I"]["ours"] for s, rows in results["table4"].items()}
    return Verdict(eq["structure1"] > eq["structure2"],
                   f"first-mode damping with Q = 10 I, R = {results['settings']['q10_r']:g}: "
                   f"S1 {_pct(eq['structure1'])} vs S2 {_pct(eq['structure2'])}")


def _own_weights_why(results: dict, rows: dict) -> str:
    st = results["settings"]
    parts = [f"Our default objective trades tip displacement against voltage (at most "
             f"{st['voltage_limit_v']:g} V at the release of "
             f"{1e3 * st['release_displacement_m']:g} mm); it does not maximise damping."]
    spread = []
    for s, r in rows.items():
        own, eq = r[f"{s} opt"], r["Q = 10 I"]
        other = next(v for k, v in r.items() if k.endswith(" opt") and k != f"{s} opt")
        if eq["ours"] > own["ours"]:
            parts.append(f"{s}: Q = 10 I gives {_pct(eq['ours'])} with "
                         f"{eq['voltage_per_mm_v']:.0f} V per mm of release, its own tuned "
                         f"weights {_pct(own['ours'])} with {own['voltage_per_mm_v']:.0f} V.")
        spread.append(abs(other["ours"] / own["ours"] - 1))
    parts.append(f"The two tuned weight sets change a structure's first-mode damping by at "
                 f"most {100 * max(spread):.2g}% (relative).")
    return " ".join(parts)


def _own_weights(results: dict) -> Verdict:
    rows = results["table4"]
    own = {s: r[f"{s} opt"]["ours"] for s, r in rows.items()}
    rivals = {s: {k: v["ours"] for k, v in r.items() if k != f"{s} opt"} for s, r in rows.items()}
    holds = all(own[s] >= max(rivals[s].values()) for s in own)
    evidence = "; ".join(f"{s}: own {_pct(own[s])}, " + ", ".join(
        f"{k} {_pct(v)}" for k, v in rivals[s].items()) for s in own)
    return Verdict(holds, evidence, "" if holds else _own_weights_why(results, rows))


def _effect_of_q(results: dict) -> Verdict:
    settle = [v["settling_s"] for v in results["effect_of_q"].values()]
    return Verdict(_monotonic(settle, increasing=False),
                   "settling times for " + ", ".join(results["effect_of_q"]) + ": "
                   + ", ".join(_seconds(t, results["settings"]["free_duration_s"])
                               for t in settle))


def _effect_of_r(results: dict) -> Verdict:
    window = results["settings"]["free_duration_s"]
    items = sorted(results["effect_of_r"].values(), key=lambda v: v["r"])
    settle = [v["settling_s"] for v in items]
    peak = [v["peak_voltage_v"] for v in items]
    return Verdict(_monotonic(settle, increasing=True) and _monotonic(peak, increasing=False),
                   "; ".join(f"R = {v['r']:.4g}: settling {_seconds(v['settling_s'], window)}"
                             f", peak {v['peak_voltage_v']:.0f} V" for v in items))


def _amplitude(results: dict) -> Verdict:
    peak = {s: r["open"]["peak_displacement_m"] for s, r in results["free_vibration"].items()}
    return Verdict(peak["structure2"] > peak["structure1"],
                   f"peak {1e3 * peak['structure1']:.3f} mm (S1) vs "
                   f"{1e3 * peak['structure2']:.3f} mm (S2)")


def _white_noise_why(ex: dict, window_s: float) -> str:
    noise = ex["white_noise"]["rms_ratio"]
    parts = []
    for name, r in ex.items():
        if name == "white_noise" or r["rms_ratio"] < noise:
            continue
        text = f"{name}: closed/open RMS {r['rms_ratio']:.3f} >= white noise's {noise:.3f}"
        if "resonant_force_share" in r:
            text += (f"; only {100 * r['resonant_force_share']:.1f}% of its force lies within "
                     "10% of a retained resonance, and away from resonance a state-feedback "
                     "LQR adds damping without lowering the forced response")
        else:
            text += (f"; settling: closed loop "
                     f"{_seconds(r['settling_closed_s'], window_s)}, open loop "
                     f"{_seconds(r['settling_open_s'], window_s)}, so the RMS is dominated by the "
                     "first cycles, which feedback barely changes")
        parts.append(text + f" (weights tuned on the {r['weights_tuned_for']} objective).")
    return " ".join(parts)


def _white_noise(results: dict) -> Verdict:
    ex = results["excitations"]
    noise = ex["white_noise"]["rms_ratio"]
    holds = all(noise > r["rms_ratio"] for name, r in ex.items() if name != "white_noise")
    evidence = "closed/open RMS tip velocity: " + ", ".join(
        f"{k} {v['rms_ratio']:.3f}" for k, v in ex.items())
    why = "" if holds else _white_noise_why(ex, results["settings"]["excitation_duration_s"])
    return Verdict(holds, evidence, why)


def _full_loop_rows(results: dict) -> list[tuple[str, str, dict]]:
    """``(controller key, case, row)`` of every loop closed on the full model."""
    return [(key, f"{key} on {s} ({label})", r) for s, sets in results["full_loop"].items()
            for label, rows in sets.items() for key, r in rows.items() if "refused" not in r]


def _truncated_design(results: dict) -> Verdict:
    # Judged on the default designs; the old LQG is the report's cautionary example.
    rows = [row for row in _full_loop_rows(results) if not row[0].startswith("old_")]
    keys = list(dict.fromkeys(key for key, _, _ in rows))
    counts = "; ".join(f"{key}: {sum(r['stable'] for k, _, r in rows if k == key)} of "
                       f"{sum(k == key for k, _, _ in rows)} stable" for key in keys)
    state = [r for key, _, r in rows if key == "state_feedback"]
    shift = max(abs(r["full_damping_ratio"] - r["reduced_damping_ratio"]) for r in state)
    # The material's modulus is not the truncation the claim is about: the loops at 0.5x
    # and 2x g_inf are evidence, not the verdict.
    scaled = "; ".join(
        f"{key}: {sum(all(c['stable'] for c in r.get('vem_scales', [])) for k, _, r in rows if k == key)}"
        f" of {sum(k == key for k, _, _ in rows)}" for key in keys)
    evidence = (f"full GHM loops: {counts}; through the modal filter the first-mode damping "
                f"moves by at most {100 * shift:.2g} percentage points; stable also at 0.5x "
                f"and 2x g_inf: {scaled}")
    unstable = [(key, case, r) for key, case, r in rows if not r["stable"]]
    why = " ".join(
        f"{case}: growth {r['max_real_part']:.4g} 1/s at {r['worst_pole_hz']:.5g} Hz"
        + (" (stable on the reduced model: spillover)." if r["spillover_unstable"] else ".")
        for _, case, r in unstable)
    if unstable and all(r["stable"] for r in state):
        why = ("State feedback through a modal filter built from the full model's left "
               "eigenvectors observes no truncated mode and leaves every loop stable; a tip "
               "sensor sees the truncated modes and the LQG's voltage excites them. " + why)
    return Verdict(not unstable, evidence, why)


CLAIMS = (
    Claim("first_frequency_falls_towards_tip",
          "The closer the treatment is to the root, the higher the first frequency",
          _first_frequency),
    Claim("root_treatment_controls_better",
          "For equal weights, the treatment nearer the root controls better", _equal_weights),
    Claim("own_weights_damp_most",
          "Each structure's own optimal weights give it the highest damping", _own_weights),
    Claim("larger_q_decays_faster",
          "Q changes the decay: larger Q (fixed R) decays faster (Fig. 7)", _effect_of_q),
    Claim("smaller_r_decays_faster",
          "R changes the decay and the voltage: smaller R decays faster with more voltage "
          "(Fig. 8)", _effect_of_r),
    Claim("structure2_vibrates_more",
          "Under the same tip load, structure 2 vibrates with a larger amplitude than "
          "structure 1 (Fig. 9)", _amplitude),
    Claim("white_noise_controlled_least",
          "White noise is controlled less well than an impulse or an aperiodic force",
          _white_noise),
    Claim("truncated_design_controls_full_model",
          "A controller designed on the truncated modal model controls the full system "
          "(conclusion 2: the retained modes are controlled independently)",
          _truncated_design),
)


def judge_claims(results: dict) -> list[dict]:
    """Every claim of :data:`CLAIMS` judged on ``results``.

    Parameters
    ----------
    results : dict
        The report's results (all experiments run).
    """
    return [claim.check(results) for claim in CLAIMS]
