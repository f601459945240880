"""Random beams the paper never printed (issue 14's campaign): 1-3 patches anywhere on
the paper's cantilever, 1-3 GHM terms, the paper's materials otherwise.

``python -m bench.random_beams [--beams N] [--seed S]`` designs the default ``acld
control --law lqg --sensor tip_velocity`` on each beam, closes it on the full GHM model
(and on the 0.5x and 2x VEM-modulus models) and counts the beams where the loop is stable,
and those refused; none may be written unstable.
"""

from __future__ import annotations

import numpy as np

from acld.model.config import (BaseBeam, BeamConfig, GHMTerm, Patch, PiezoLayer,
                               ViscoelasticLayer, paper_config)

#: Mesh of every random beam: 12 equal elements at least (edges added at patch ends).
ELEMENTS = 12


def random_config(rng: np.random.Generator, elements: int = ELEMENTS) -> BeamConfig:
    """One random beam: the paper's base beam and layers, 1-3 patches of 5-25% of the
    length placed without overlap anywhere, each with 1-3 GHM terms (alpha 0.5-10,
    zeta 0.5-5, omega 1e3-1e5 rad/s, log-uniform) and g_inf 0.2-2 MPa.

    Parameters
    ----------
    rng : numpy.random.Generator
    elements : int
        ``mesh.elements``.

    Returns
    -------
    BeamConfig
    """
    paper = paper_config("structure1")
    beam: BaseBeam = paper.beam
    template = paper.patches[0]
    n = int(rng.integers(1, 4))
    lengths = rng.uniform(0.05, 0.25, n) * beam.length
    free = beam.length - lengths.sum()
    gaps = rng.dirichlet(np.ones(n + 1)) * free
    patches, x = [], 0.0
    for i in range(n):
        x += gaps[i]
        terms = tuple(GHMTerm(alpha=float(np.exp(rng.uniform(np.log(0.5), np.log(10)))),
                              zeta=float(np.exp(rng.uniform(np.log(0.5), np.log(5)))),
                              omega=float(np.exp(rng.uniform(np.log(1e3), np.log(1e5)))))
                      for _ in range(int(rng.integers(1, 4))))
        vem = ViscoelasticLayer(thickness=template.viscoelastic.thickness,
                                density=template.viscoelastic.density,
                                width=template.viscoelastic.width,
                                g_inf=float(np.exp(rng.uniform(np.log(2e5), np.log(2e6)))),
                                ghm=terms)
        piezo: PiezoLayer = template.piezo
        patches.append(Patch(start=float(x), length=float(lengths[i]), viscoelastic=vem,
                             piezo=piezo))
        x += lengths[i]
    return BeamConfig(beam=beam, elements=elements, patches=tuple(patches),
                      source=f"random beam ({n} patches)")


def campaign(n_beams: int = 40, seed: int = 0, law: str = "lqg",
             sensor: str = "tip_velocity", old: bool = False) -> dict:
    """The default design of ``law`` on ``n_beams`` random beams, each loop closed on the
    full model at nominal, 0.5x and 2x ``g_inf`` (what ``acld control`` checks).

    Parameters
    ----------
    n_beams : int
    seed : int
    law : str
        A key of :data:`acld.control.laws.LAWS`.
    sensor : str
    old : bool
        The lqg law as it was before issue 14 (no roll-off, no residual modes).

    Returns
    -------
    dict
        ``beams``; ``nominal_stable`` (beams stable on the nominal full model),
        ``all_stable`` (also at both scales: what ``acld control`` writes), ``refused``
        (the rest), ``design_failed``, ``written_unstable`` (always 0: every written
        controller was checked), ``certified`` (the law's own robustness certificate, the
        hinf law's small gain), and the first-mode damping, open and closed (full loop),
        per beam.
    """
    import acld
    from acld.control.laws import DEFAULT_RESIDUAL_MODES, design
    from acld.control.verify import verify_controller
    from acld.errors import AcldError

    rng = np.random.default_rng(seed)
    counts = {"beams": n_beams, "nominal_stable": 0, "all_stable": 0, "refused": 0,
              "design_failed": 0, "written_unstable": 0, "certified": 0}
    damping = []
    for _ in range(n_beams):
        config = random_config(rng)
        residual = DEFAULT_RESIDUAL_MODES if law == "lqg" and not old else 0
        red = acld.reduce_model(config, n_modes=4 + residual)
        options = {"q": np.ones(8), "r": 0.01, "residual_modes": residual}
        if old:
            options["rolloff"] = None
        try:
            ctrl = design(law, red, (sensor,), options)
        except AcldError:
            counts["design_failed"] += 1
            counts["refused"] += 1
            continue
        check = verify_controller(red, ctrl, config, margins=False)
        # A law that certifies robustness itself (hinf: small gain on the grid).
        counts["certified"] += bool(getattr(ctrl, "details", dict)().get(
            "robust_stability_certified", False))
        counts["nominal_stable"] += check.nominal.stable
        counts["all_stable"] += check.stable
        counts["refused"] += not check.stable
        first = check.nominal.reduced_vs_full()
        damping.append([float(red.reduced.damping_ratios[0]),
                        float(first["full_damping_ratio"][0])])
    counts["first_mode_damping_open_closed"] = damping
    return counts


def design_and_check_time(elements: int = 100, n_modes: int = 8) -> dict:
    """Seconds of the default lqg design plus its full-model check (nominal and both VEM
    scales, disk margins) from a given reduction, structure 1's patch on a mesh of
    ``elements`` (one BLAS thread: the Makefile sets it)."""
    import dataclasses

    import acld
    from acld.control.laws import DEFAULT_RESIDUAL_MODES, design
    from acld.control.verify import verify_controller

    from .timing import min_and_spread

    config = dataclasses.replace(paper_config("structure1"), elements=elements)
    red = acld.reduce_model(config, n_modes=n_modes + DEFAULT_RESIDUAL_MODES)
    options = {"q": np.ones(2 * n_modes), "r": 0.01, "residual_modes": DEFAULT_RESIDUAL_MODES}

    def nominal():
        ctrl = design("lqg", red, ("tip_displacement",), options)
        return verify_controller(red, ctrl, config, vem_scales=(), margins=True)

    def everything():
        ctrl = design("lqg", red, ("tip_displacement",), options)
        return verify_controller(red, ctrl, config, margins=True)

    states = 2 * red.full.n_total
    t_nominal, _ = min_and_spread(nominal, repeat=3, min_time=0.0)
    t_all, _ = min_and_spread(everything, repeat=3, min_time=0.0)
    return {f"control_design_and_full_check_{elements}_elements_{n_modes}_modes_s": t_nominal,
            f"control_design_and_all_checks_{elements}_elements_{n_modes}_modes_s": t_all,
            f"full_model_states_{elements}_elements": float(states)}


def main(argv=None) -> int:
    """``python -m bench.random_beams``: print the campaign's counts as JSON."""
    import argparse
    import json

    parser = argparse.ArgumentParser(prog="python -m bench.random_beams")
    parser.add_argument("--beams", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--law", default="lqg")
    parser.add_argument("--sensor", default="tip_velocity")
    parser.add_argument("--old", action="store_true",
                        help="the lqg law before issue 14 (no roll-off, no residual modes)")
    parser.add_argument("--timing", action="store_true",
                        help="time the design plus check at 100 elements, 4 and 8 modes")
    args = parser.parse_args(argv)
    if args.timing:
        out = {}
        for n in (4, 8):
            out.update(design_and_check_time(100, n))
    else:
        out = campaign(args.beams, args.seed, args.law, args.sensor, args.old)
        out = {k: v for k, v in out.items() if k != "first_mode_damping_open_closed"} | {
            "median_first_mode_damping_gain": float(np.median(
                [c / o for o, c in out["first_mode_damping_open_closed"] if o > 0]))
            if out["first_mode_damping_open_closed"] else None}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
