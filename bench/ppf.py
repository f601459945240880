"""PPF from the patches' charge (issue 14): the paper's beams, random beams, and speed.

Every loop is closed on the full GHM model (``check_output_feedback`` with the charge
outputs) at the nominal VEM modulus and with every ``g_inf`` scaled by 0.5 and 2; the
first-mode damping is the smallest damping ratio of the closed-loop poles within 30% of
the open loop's first ``|lambda|``, against the open loop's own first mode.
"""

from __future__ import annotations

from importlib.resources import files

import numpy as np

import acld
from acld.control.closedloop import check_output_feedback
from acld.control.ppf import design_ppf, scale_vem
from acld.reduce.statespace import full_state_space

SCALES = (1.0, 0.5, 2.0)


def random_config(rng) -> acld.BeamConfig:
    """The paper's base beam with 1-3 patches anywhere (no overlap) and 1-3 GHM terms each
    (alpha 1-10, zeta 1.5-6, omega 1e3-1e5 rad/s, g_inf 2e5-2e6 Pa)."""
    n_patches = int(rng.integers(1, 4))
    length = 0.2616
    cuts = np.sort(rng.uniform(0.0, length, 2 * n_patches))
    lines = ["[beam]", "length = 0.2616", "width = 0.0127", "thickness = 0.002286",
             "youngs_modulus = 7.1e10", "density = 2700.0", "[mesh]", "elements = 12"]
    for p in range(n_patches):
        start, end = cuts[2 * p], cuts[2 * p + 1]
        if end - start < 0.01:
            end = min(start + 0.01, length)
        terms = ", ".join(
            f"{{ alpha = {rng.uniform(1, 10):.4g}, zeta = {rng.uniform(1.5, 6):.4g}, "
            f"omega = {10 ** rng.uniform(3, 5):.4g} }}" for _ in range(int(rng.integers(1, 4))))
        lines += ["[[patches]]", f"start = {start:.6f}", f"length = {end - start:.6f}",
                  "[patches.viscoelastic]", "thickness = 0.00025", "density = 1250.0",
                  f"g_inf = {10 ** rng.uniform(np.log10(2e5), np.log10(2e6)):.4g}",
                  f"ghm = [ {terms} ]", "[patches.piezo]", "thickness = 0.000762",
                  "youngs_modulus = 7.4e10", "density = 7600.0", "d31 = -1.75e-10"]
    return acld.loads_config("\n".join(lines))


def first_mode_damping(poles: np.ndarray, first: complex) -> float:
    """Smallest damping ratio of the poles (``[re, im]`` rows) within 30% of ``|first|``."""
    lam = poles[:, 0] + 1j * poles[:, 1]
    near = lam[np.abs(np.abs(lam) - abs(first)) <= 0.3 * abs(first)]
    return float(np.min(-near.real / np.abs(near)))


def evaluate(config, n_modes: int = 4, **options) -> dict:
    """Design with ``design_ppf``'s defaults (or ``options``: ``robust=False`` tunes to
    the nominal model alone, ``margin``), close on the full model at each scale of
    ``SCALES``."""
    reduction = acld.reduce_model(config, n_modes, outputs="charge")
    controller = design_ppf(reduction, **options)
    out = {"ni_margin": controller.metadata["ni_margin"]}
    for factor in SCALES:
        model = acld.build_model(scale_vem(config, factor))
        plant = full_state_space(model, outputs="charge")
        first = acld.full_modes(model, n_modes=1)
        mu = -first.damping_ratios[0] * first.frequencies_hz[0] * 2 * np.pi + 1j * \
            first.frequencies_hz[0] * 2 * np.pi
        check = check_output_feedback(reduction, controller, plant=plant)
        out[factor] = {"stable": check.stable, "max_real_part": check.max_real_part,
                       "open": float(first.damping_ratios[0]),
                       "closed": first_mode_damping(check.poles, mu)}
    return out


def ppf_study(n_beams: int = 30, seed: int = 0, **options) -> dict:
    """The paper's three beams and ``n_beams`` random ones: how many are stable at every
    scale, how many reach 1.5x the open loop's first-mode damping at each scale (against that
    scale's own open loop) and at all three, and the worst ratios. ``options`` go to
    ``design_ppf``."""
    rng = np.random.default_rng(seed)
    configs = [acld.paper_config(f"structure{i}") for i in (1, 2, 3)]
    configs += [random_config(rng) for _ in range(n_beams)]
    stable = all_three = 0
    ratios = {f: [] for f in SCALES}
    for config in configs:
        result = evaluate(config, **options)
        stable += all(result[f]["stable"] for f in SCALES)
        for f in SCALES:
            ratios[f].append(result[f]["closed"] / result[f]["open"])
        all_three += min(ratios[f][-1] for f in SCALES) >= 1.5
    figures = {"ppf_beams": float(len(configs)), "ppf_stable_all_scales": float(stable),
               "ppf_damping_1p5x_at_all_scales": float(all_three)}
    for f in SCALES:
        r = np.array(ratios[f])
        figures[f"ppf_damping_1p5x_at_{f:g}"] = float(np.count_nonzero(r >= 1.5))
        figures[f"ppf_worst_damping_ratio_at_{f:g}"] = float(r.min())
    return figures


def ppf_times() -> dict:
    """Design plus the full-model pole check, 100-element structure 1, 4 and 8 modes, one
    target (the default) and two: the least of 3 runs each (:mod:`bench.timing`)."""
    from .timing import min_and_spread

    toml = (files("acld.data") / "structure1.toml").read_text()
    config = acld.loads_config(toml.replace("elements = 8", "elements = 100"))
    figures = {}
    for n in (4, 8):
        reduction = acld.reduce_model(config, n, outputs="charge")
        for targets in ((1,), (1, 2)):
            def design():
                return design_ppf(reduction, target_modes=targets)

            def both():
                return check_output_feedback(reduction, design())

            tag = f"{n}_modes_{len(targets)}_targets_100_elements_s"
            figures[f"ppf_design_{tag}"] = min_and_spread(design, repeat=3, min_time=0.0)[0]
            figures[f"ppf_design_and_full_check_{tag}"] = min_and_spread(
                both, repeat=3, min_time=0.0)[0]
    return figures
