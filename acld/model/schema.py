"""The configuration file's schema: its keys, their plausibility ranges and defaults, and
:data:`SCHEMA`, the same as data for the reference documentation (``docs/generate.py``).
The validation (:mod:`acld.model.config`, :mod:`acld.model.patches`) enforces them.

Schema, with the plausibility range of every value (inclusive; the constants below)::

    [beam]      length, width, thickness     LENGTH_RANGE_M       1e-6 .. 100 m
                youngs_modulus               MODULUS_RANGE_PA     1e3 .. 1e13 Pa
                density                      DENSITY_RANGE_KG_M3  1 .. 1e5 kg/m^3
                supports                     optional, one of SUPPORTS (default
                                             "clamped-free"): the root (x = 0) end, then
                                             the far end (acld.model.supports)
    [load]      position                     optional, m: 0 .. beam.length, where the
                                             disturbance force acts and the "tip" outputs
                                             are taken (default: the free tip of a
                                             cantilever, mid-span otherwise); not at an
                                             end whose support holds w = 0
    [mesh]      elements                     1 .. MAX_ELEMENTS (100000); the least number
                                             of elements (nodes are added at patch edges)
                max_element_length           optional, m: beam.length / MAX_ELEMENTS ..
                                             beam.length
    [[patches]] start                        0 .. beam.length - length (m from the root)
                length                       LENGTH_RANGE_M; at most MAX_PATCHES (100)
      [patches.viscoelastic]
                thickness, width             LENGTH_RANGE_M (width optional, default:
                                             the beam width)
                density                      DENSITY_RANGE_KG_M3
                g_inf                        G_INF_RANGE_PA       1 .. 1e12 Pa (the
                                             static modulus G*(0); ADF: G_R)
                model                        optional, "ghm" (default) or "adf"
                                             (acld.model.viscoelastic)
                ghm = [{alpha, zeta, omega}, ...]  model "ghm": 1 .. MAX_GHM_TERMS (50)
                  alpha, zeta                GHM_COEFFICIENT_RANGE  1e-6 .. 1e6 (-)
                  omega                      GHM_OMEGA_RANGE_RAD_S  1e-3 .. 1e9 rad/s
                adf = [{delta, omega}, ...]  model "adf": 1 .. 50 anelastic fields
                  delta                      GHM_COEFFICIENT_RANGE (-)
                  omega                      GHM_OMEGA_RANGE_RAD_S (rad/s)
      [patches.piezo]                        or [patches.constraint] (at most one; with
                                             neither the VEM is a free layer)
                thickness, width             LENGTH_RANGE_M (width optional, default:
                                             the beam width)
                youngs_modulus               MODULUS_RANGE_PA
                density                      DENSITY_RANGE_KG_M3
                d31                          non-zero, |d31| in D31_RANGE_M_PER_V
                                             1e-14 .. 1e-7 m/V
                max_voltage                  optional, MAX_VOLTAGE_RANGE_V 1e-3 .. 1e6 V;
                                             default: DEFAULT_MAX_FIELD_V_PER_M times the
                                             thickness
      [patches.constraint]                   a passive constraining layer: thickness,
                                             width, youngs_modulus, density as the
                                             piezo's; no d31, no voltage
    temperature                              optional, degC (-273.15 .. 1000]: every
                                             viscoelastic layer at it (each needs a
                                             temperature_shift); default: each layer at
                                             its reference temperature
      [patches.viscoelastic] (optional keys)
                temperature_shift            {model = "wlf", c1 (-), c2 (K),
                                             reference_temperature (degC)} or {model =
                                             "arrhenius", activation_energy (J/mol),
                                             reference_temperature}; acld.model.temperature
                poisson_ratio                POISSON_RANGE (0, 0.5]: converts extension
                                             data to shear; required for a free layer
                                             (E = 2 (1 + nu) G)
                fit                          the record of a fit on load (written by acld)

Resolved when a file is read (:func:`load_config`, :func:`loads_config`;
:mod:`acld.io.materials`), before this validation: ``material = "NAME"`` in ``[beam]``,
``[patches.viscoelastic]`` and ``[patches.piezo]`` (a named material; keys beside it
override it), and ``data = "FILE.csv"`` with ``terms = N | "auto"`` in
``[patches.viscoelastic]`` (GHM terms fitted on load, cached).

The ranges span every real beam, from MEMS cantilevers to civil-scale members, and the
softest foams to diamond; they refuse typing slips (``1e300``, ``1e-300``) whose arithmetic
underflows or overflows in the model and gives finite but meaningless results.

A configuration file must be a regular file of at most :data:`MAX_CONFIG_BYTES` (1 MiB).
Every rule broken raises :class:`acld.errors.ConfigError` naming the dotted key (or the
file) and the rule, in one line.
"""


from __future__ import annotations

from dataclasses import dataclass

from acld.model.viscoelastic import (
    DEFAULT_MODEL,
    GHM_COEFFICIENT_RANGE,
    GHM_OMEGA_RANGE_RAD_S,
    MAX_GHM_TERMS,
    MODELS,
)

PAPER_CONFIGS = ("bare", "structure1", "structure2", "structure3")
#: Boundary conditions, the root end (x = 0) first (acld.model.supports says what each
#: end holds).
SUPPORTS = ("clamped-free", "pinned-pinned", "clamped-clamped", "clamped-pinned",
            "free-free")
#: Patch edges closer than this fraction of an element are one node (acld.model.mesh); a patch
#: shorter than it is an error.
MIN_SEGMENT_FRACTION = 1e-3
#: Default actuator rating as an electric field (V/m) across the piezo thickness: 0.5 kV/mm,
#: about half the coercive field of soft PZT (~1 kV/mm), a common bipolar drive limit. An
#: assumption of ours, not a figure of the paper; set ``max_voltage`` for a real actuator.
DEFAULT_MAX_FIELD_V_PER_M = 5.0e5
#: The tip deflection (m) released at t = 0 wherever a design's voltage is judged against
#: its rating (tune's objectives, lqr's default tip load, sweep's and optimise's peak
#: voltage): 1 mm, NOTES.md's reference amplitude, L/260 of the paper's beam (the choice
#: and its source: :mod:`acld.control.objectives`). An assumption of ours, like the rating.
RELEASE_DISPLACEMENT_M = 1e-3

# Plausibility ranges (inclusive, SI units); see the schema above.
LENGTH_RANGE_M = (1e-6, 100.0)
MODULUS_RANGE_PA = (1e3, 1e13)
DENSITY_RANGE_KG_M3 = (1.0, 1e5)
#: Of ``|d31|``: PZT is about 1.7e-10 m/V, the strongest single crystals about 3e-9.
D31_RANGE_M_PER_V = (1e-14, 1e-7)
G_INF_RANGE_PA = (1.0, 1e12)
MAX_VOLTAGE_RANGE_V = (1e-3, 1e6)
#: Of an isotropic VEM's Poisson ratio, ``0 < nu <= 0.5`` (0.5: incompressible, E = 3 G).
POISSON_RANGE = (0.0, 0.5)
#: Most elements a mesh may ask for (about 4e5 DOFs): far finer than any beam needs (the
#: paper converges with 8), and about where the solves exhaust memory.
MAX_ELEMENTS = 100_000
#: Most ACLD patches (each adds one voltage input).
MAX_PATCHES = 100
#: Largest configuration file read (bytes): real ones are about 1 kB.
MAX_CONFIG_BYTES = 1 << 20

# --- the schema as data (for the reference documentation) ------------------------------

@dataclass(frozen=True)
class SchemaKey:
    """One key of the configuration file, as the documentation lists it.

    The validation (:mod:`acld.model.config`) is the authority; ``tests/test_config.py`` checks that this
    table names exactly the keys it accepts and that each range here is the one it
    enforces.

    Attributes
    ----------
    table : str
        TOML table: ``""`` (the top level), ``"beam"``, ``"mesh"``, ``"load"``,
        ``"patches"`` (``[[patches]]``),
        ``"patches.viscoelastic"``, ``"patches.viscoelastic.ghm"`` and
        ``"patches.viscoelastic.adf"`` (each term of the list), ``"patches.piezo"``,
        ``"patches.constraint"``.
    name : str
        The key in that table.
    unit : str
        SI unit (``"-"``: dimensionless).
    description : str
        What it is.
    default : str or None
        The default where the key may be left out (``None``: required).
    bounds : tuple of float or None
        Inclusive plausibility range of the value (of ``|value|`` for ``d31``).
    rule : str
        Any further rule, in words.
    on_load : bool
        Resolved when a file is read (:func:`load_config`; ``acld.io.materials``), before
        the validation: the validator itself never sees it.
    """

    table: str
    name: str
    unit: str
    description: str
    default: str | None = None
    bounds: tuple | None = None
    rule: str = ""
    on_load: bool = False


#: Every key of a configuration file, in the order of the file.
SCHEMA = (
    SchemaKey("", "temperature", "degC", "every viscoelastic layer at this temperature "
              "(each needs a temperature_shift)", default="each layer at its reference "
              "temperature", rule="-273.15 (excluded) .. 1000 degC"),
    SchemaKey("beam", "material", "-", "a named material of the materials library; keys "
              "beside it override it", default="none", rule="a name", on_load=True),
    SchemaKey("beam", "length", "m", "length of the cantilever", bounds=LENGTH_RANGE_M),
    SchemaKey("beam", "width", "m", "width", bounds=LENGTH_RANGE_M),
    SchemaKey("beam", "thickness", "m", "thickness t_b", bounds=LENGTH_RANGE_M),
    SchemaKey("beam", "youngs_modulus", "Pa", "Young's modulus", bounds=MODULUS_RANGE_PA),
    SchemaKey("beam", "density", "kg/m^3", "density", bounds=DENSITY_RANGE_KG_M3),
    SchemaKey("beam", "supports", "-", "boundary conditions, the root (x = 0) end first "
              "(acld.model.supports)", default='"clamped-free"',
              rule="one of " + ", ".join(SUPPORTS)),
    SchemaKey("mesh", "elements", "-", "least number of elements (the mesh adds nodes at "
              "patch edges)", default="8", bounds=(1, MAX_ELEMENTS), rule="an integer"),
    SchemaKey("mesh", "max_element_length", "m", "cap on the element length",
              default="none", rule=f"within beam.length / {MAX_ELEMENTS} .. beam.length"),
    SchemaKey("load", "position", "m", "where the disturbance force acts and the \"tip\" "
              "outputs are taken", default="the free tip of a cantilever, mid-span otherwise",
              rule="0 .. beam.length, not at an end held at w = 0"),
    SchemaKey("patches", "start", "m", "distance of the patch's first edge from the "
              "clamped root", rule="0 .. beam.length - length; patches must not overlap"),
    SchemaKey("patches", "length", "m", "patch length", bounds=LENGTH_RANGE_M,
              rule=f"at most {MAX_PATCHES} patches; each has [patches.viscoelastic] and "
                   f"exactly one of [patches.piezo] (active) and [patches.constraint] "
                   f"(passive)"),
    SchemaKey("patches.viscoelastic", "thickness", "m", "core thickness t_v",
              bounds=LENGTH_RANGE_M),
    SchemaKey("patches.viscoelastic", "density", "kg/m^3", "core density",
              bounds=DENSITY_RANGE_KG_M3),
    SchemaKey("patches.viscoelastic", "width", "m", "core width", default="beam.width",
              bounds=LENGTH_RANGE_M),
    SchemaKey("patches.viscoelastic", "g_inf", "Pa", "static shear modulus G*(0): GHM's "
              "G_inf (Eq. 18), ADF's relaxed modulus G_R", bounds=G_INF_RANGE_PA),
    SchemaKey("patches.viscoelastic", "model", "-", "the viscoelastic model "
              "(acld.model.viscoelastic): Golla-Hughes-McTavish or Lesieutre's anelastic "
              "displacement fields", default=f'"{DEFAULT_MODEL}"',
              rule="one of " + ", ".join(f'"{m}"' for m in MODELS)),
    SchemaKey("patches.viscoelastic", "ghm", "-", "GHM terms, a list of "
              "{alpha, zeta, omega} tables", rule=f"1 .. {MAX_GHM_TERMS} terms; with "
                                                  f"model = \"ghm\" only"),
    SchemaKey("patches.viscoelastic", "adf", "-", "ADF fields, a list of {delta, omega} "
              "tables: G*(s) = G_R (1 + sum delta s / (s + omega))",
              rule=f"1 .. {MAX_GHM_TERMS} fields; with model = \"adf\" only (required "
                   f"there)"),
    SchemaKey("patches.viscoelastic", "temperature_shift", "-", "how the material changes "
              "with temperature: {model = \"wlf\", c1 (-), c2 (K), reference_temperature "
              "(degC)} or {model = \"arrhenius\", activation_energy (J/mol), "
              "reference_temperature} (acld.model.temperature)", default="none",
              rule="needed for a top-level temperature; model = \"ghm\" only"),
    SchemaKey("patches.viscoelastic", "poisson_ratio", "-", "converts extension data to "
              "shear, G* = E* / (2 (1 + nu))", default="none", rule="0 (excluded) .. 0.5"),
    SchemaKey("patches.viscoelastic", "fit", "-", "the record of GHM terms fitted on load "
              "(written by acld, not by hand)", default="none"),
    SchemaKey("patches.viscoelastic", "material", "-", "a named material (g_inf, ghm, ...); "
              "keys beside it override it", default="none", rule="a name", on_load=True),
    SchemaKey("patches.viscoelastic", "data", "-", "a measured modulus table (.csv) whose "
              "GHM terms are fitted on load (cached), instead of g_inf and ghm",
              default="none", rule="a file name", on_load=True),
    SchemaKey("patches.viscoelastic", "terms", "-", "GHM terms of that fit",
              default='"auto"', rule="1 .. 6 or \"auto\"; with data", on_load=True),
    SchemaKey("patches.viscoelastic.ghm", "alpha", "-", "strength alpha_k of a GHM term",
              bounds=GHM_COEFFICIENT_RANGE),
    SchemaKey("patches.viscoelastic.ghm", "zeta", "-", "damping ratio zeta_k of a GHM term",
              bounds=GHM_COEFFICIENT_RANGE),
    SchemaKey("patches.viscoelastic.ghm", "omega", "rad/s", "natural frequency omega_k of "
              "a GHM term", bounds=GHM_OMEGA_RANGE_RAD_S),
    SchemaKey("patches.viscoelastic.adf", "delta", "-", "relaxation strength Delta_k of an "
              "ADF field", bounds=GHM_COEFFICIENT_RANGE),
    SchemaKey("patches.viscoelastic.adf", "omega", "rad/s", "relaxation rate Omega_k of an "
              "ADF field", bounds=GHM_OMEGA_RANGE_RAD_S),
    SchemaKey("patches.piezo", "thickness", "m", "piezo thickness t_p",
              bounds=LENGTH_RANGE_M),
    SchemaKey("patches.piezo", "youngs_modulus", "Pa", "piezo Young's modulus",
              bounds=MODULUS_RANGE_PA),
    SchemaKey("patches.piezo", "density", "kg/m^3", "piezo density",
              bounds=DENSITY_RANGE_KG_M3),
    SchemaKey("patches.piezo", "width", "m", "piezo width", default="beam.width",
              bounds=LENGTH_RANGE_M),
    SchemaKey("patches.piezo", "d31", "m/V", "piezoelectric strain coefficient",
              bounds=D31_RANGE_M_PER_V, rule="non-zero, either sign; the range is of |d31|"),
    SchemaKey("patches.piezo", "max_voltage", "V", "the actuator's voltage rating",
              default=f"{DEFAULT_MAX_FIELD_V_PER_M:g} V/m x thickness",
              bounds=MAX_VOLTAGE_RANGE_V),
    SchemaKey("patches.piezo", "material", "-", "a named material; keys beside it override "
              "it", default="none", rule="a name", on_load=True),
    SchemaKey("patches.constraint", "thickness", "m", "passive constraining layer thickness",
              bounds=LENGTH_RANGE_M),
    SchemaKey("patches.constraint", "youngs_modulus", "Pa", "its Young's modulus",
              bounds=MODULUS_RANGE_PA),
    SchemaKey("patches.constraint", "density", "kg/m^3", "its density",
              bounds=DENSITY_RANGE_KG_M3),
    SchemaKey("patches.constraint", "width", "m", "its width", default="beam.width",
              bounds=LENGTH_RANGE_M),
)
