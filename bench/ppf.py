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


# -- Two filters per patch (issue 14 follow-up): does a second filter raise the worst? ----

def study_beams(n_beams: int = 30, seed: int = 0) -> list:
    """The configurations of :func:`ppf_study`, in its order (study indices)."""
    rng = np.random.default_rng(seed)
    return ([acld.paper_config(f"structure{i}") for i in (1, 2, 3)]
            + [random_config(rng) for _ in range(n_beams)])


def _scaled_plants(config) -> list:
    """Per scale of ``SCALES``: the full model's charge plant, its first mode and G(0)."""
    from acld.control.ppf import static_charge_gain

    out = []
    for factor in SCALES:
        model = acld.build_model(scale_vem(config, factor))
        plant = full_state_space(model, outputs="charge")
        b = plant.b[:, plant.voltage_columns]
        rows = [plant.output_row(f"charge_{k + 1}") for k in range(b.shape[1])]
        first = acld.full_modes(model, n_modes=1)
        w, z = first.frequencies_hz[0] * 2 * np.pi, first.damping_ratios[0]
        out.append({"a": plant.a, "b": b, "c": plant.c[rows], "open": z,
                    "mu": complex(-z * w, w * np.sqrt(1 - z * z)),
                    "g0": np.atleast_2d(static_charge_gain(model))})
    return out


def _filters(x, n_patches: int, gain):
    """Every patch the same filters: ``x = [log w_j..., log zeta_j..., split logits]``, the
    static gains sharing patch p's ``gain[p]`` (so lambda_max(G(0) K(0)) is the same for
    any split)."""
    from scipy.linalg import block_diag

    nf = (len(x) + 1) // 3
    share = np.exp(np.r_[x[2 * nf:], 0.0])
    share /= share.sum()
    a, b, c = [], [], []
    for p in range(n_patches):
        for j in range(nf):
            w, z = np.exp(x[j]), np.exp(x[nf + j])
            a.append(np.array([[0.0, 1.0], [-w * w, -2 * z * w]]))
            b.append(np.zeros((2, n_patches)))
            b[-1][1, p] = w * w
            c.append(np.zeros((n_patches, 2)))
            c[-1][p, 0] = gain[p] * share[j]
    return block_diag(*a), np.vstack(b), np.hstack(c)


def _worst_ratio(x, plants, gain) -> float:
    """The least first-mode damping gain over ``SCALES`` (-1 if a loop is unstable)."""
    ac, bc, cc = _filters(x, plants[0]["b"].shape[1], gain)
    worst = np.inf
    for p in plants:
        lam = np.linalg.eigvals(np.block([[p["a"], p["b"] @ cc], [bc @ p["c"], ac]]))
        if lam.real.max() > 1e-9 * np.abs(lam).max():
            return -1.0
        poles = np.c_[lam.real, np.abs(lam.imag)]
        worst = min(worst, first_mode_damping(poles, p["mu"]) / p["open"])
    return worst


def two_filter_study(indices=(6, 16, 28, 29), margin: float = 0.2) -> dict:
    """One and two PPF filters per patch (patch p's static gain ``1 / G(0)_pp`` scaled
    for the NI margin ``margin`` on the worst scale, as ``design_ppf``), each optimised by Nelder-Mead on the worst first-mode
    damping gain over the full models at 0.5x, 1x, 2x ``g_inf``. Slow (minutes a beam):
    not part of ``make bench``."""
    from scipy.optimize import minimize

    configs, out = study_beams(), {}
    for i in indices:
        plants = _scaled_plants(configs[i])
        gain = 1 / np.diag(plants[0]["g0"])
        gain *= (1 - margin) / max(np.linalg.eigvals(p["g0"] * gain[None, :]).real.max()
                                   for p in plants)
        w1 = abs(plants[0]["mu"])

        def best(starts, iterations):
            x0 = max(starts, key=lambda x: _worst_ratio(x, plants, gain))
            res = minimize(lambda x: -_worst_ratio(x, plants, gain), x0, method="Nelder-Mead",
                           options={"xatol": 1e-4, "fatol": 1e-5, "maxiter": iterations})
            return -res.fun, res.x

        one, x1 = best([np.log([w, z]) for w in w1 * np.geomspace(0.7, 1.3, 9)
                        for z in (0.01, 0.03, 0.1, 0.3)], 200)
        two, x2 = best([np.r_[x1[0] + d1, x1[0] + d2, np.log(z), np.log(z), 0.0]
                        for d1 in (-0.3, 0.0) for d2 in (0.0, 0.3) for z in (0.01, 0.1)], 500)
        out[f"beam_{i}_one_filter_worst_ratio"] = float(one)
        out[f"beam_{i}_two_filters_worst_ratio"] = float(two)
        out[f"beam_{i}_two_filter_frequencies_rad_s"] = np.exp(x2[:2]).tolist()
    return out
