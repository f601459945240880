"""Viscoelastic material models behind one interface: GHM (the paper's Eq. 18) and
Lesieutre's anelastic displacement fields (ADF, Lesieutre and Bianchini 1995).

A layer names its model in ``[patches.viscoelastic] model = "ghm"`` (default) or
``"adf"``; its terms sit under the model's key (``ghm = [{alpha, zeta, omega}, ...]`` or
``adf = [{delta, omega}, ...]``) and ``g_inf`` is its static modulus (for ADF the relaxed
modulus ``G_R``; ``G*(0)`` for both). Each model provides:

- its terms' schema (:meth:`ViscoelasticModel.parse`);
- its complex modulus ``G*(s)`` (:meth:`ViscoelasticModel.modulus`, generated);
- its per-term block factors ``(c_m, c_d, c_k)`` on the sparse strain factor
  ``K_v = S^T G S`` (:meth:`ViscoelasticModel.coefficients`, generated): per term the
  internal coordinates carry ``M_zz = c_m G_inf G``, ``D_zz = c_d G_inf G``,
  ``K_zz = c_k G_inf G``, ``K_xz = -c_k G_inf S^T G``, and ``K_xx`` gains
  ``G_inf (1 + sum c_k) K_v`` (:func:`acld.model.ghm.build_ghm`; proved for each model in
  ``codegen.verify``);
- whether its internal coordinates are first order (no mass, ``first_order``): the
  eigen-routes then use a state of velocities of the second-order coordinates only
  (:func:`acld.modes.modal.state_matrix`), and routes that cannot are refused.

Adding a model touches: its derivation ``codegen/NAME.py``; ``codegen/generate.py`` (its
coefficient and modulus kernels, its parameter names, the signature sources);
``codegen/verify.py`` (its elimination proof); ``generated/`` (regenerated); here, its
term dataclass and its :data:`MODELS` entry; the configuration schema: a field holding
its terms on :class:`acld.model.layers.ViscoelasticLayer`, and its keys in
:mod:`acld.model.schema` (``SCHEMA`` and the docstring's table).
Its tests: ``tests/test_schema.py``'s base document needs a layer of it to reach its
terms' table. Nothing else: the assembly, the eigen-routes, the reductions and the
control laws see only the block factors and the ``first_order`` flag.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acld.errors import ConfigError, ModelError
from acld.generated import kernels as _generated

#: ``alpha`` and ``zeta`` of a GHM term, ``delta`` of an ADF field (dimensionless).
GHM_COEFFICIENT_RANGE = (1e-6, 1e6)
#: ``omega`` of a GHM term or an ADF field (rad/s).
GHM_OMEGA_RANGE_RAD_S = (1e-3, 1e9)
#: Most terms per layer (each adds one set of internal coordinates; fits use 1-4).
MAX_GHM_TERMS = 50


@dataclass(frozen=True)
class GHMTerm:
    """One GHM mini-oscillator of Eq. (18).

    Attributes
    ----------
    alpha : float
        Strength (-).
    zeta : float
        Damping ratio of the mini-oscillator (-).
    omega : float
        Its natural frequency (rad/s).
    """

    alpha: float
    zeta: float
    omega: float


@dataclass(frozen=True)
class ADFTerm:
    """One anelastic displacement field: ``G_R Delta s / (s + Omega)``.

    Attributes
    ----------
    delta : float
        Relaxation strength ``Delta`` (-).
    omega : float
        Relaxation rate ``Omega`` (rad/s).
    """

    delta: float
    omega: float


@dataclass(frozen=True)
class ViscoelasticModel:
    """One viscoelastic model (see the module docstring).

    Attributes
    ----------
    name : str
        ``model`` in the configuration; also the key of its terms.
    term : type
        The dataclass of one term; its fields are the term table's keys, in kernel order.
    ranges : dict
        ``{field: (low, high, unit)}``.
    first_order : bool
        The internal coordinates carry no mass.
    coefficient_kernel, modulus_kernel : str
        Names of the generated kernels.
    """

    name: str
    term: type
    ranges: dict
    first_order: bool
    coefficient_kernel: str
    modulus_kernel: str

    @property
    def fields(self) -> tuple:
        """The term table's keys, in kernel order."""
        return tuple(self.term.__dataclass_fields__)

    def terms(self, layer) -> tuple:
        """The layer's terms of this model (at the layer's temperature).

        Parameters
        ----------
        layer : acld.model.config.ViscoelasticLayer
        """
        return getattr(layer, self.name)

    def parameters(self, terms) -> np.ndarray:
        """``(N, P)`` kernel parameters of ``terms``.

        Parameters
        ----------
        terms : sequence of term
        """
        return np.array([[getattr(t, f) for f in self.fields] for t in terms], dtype=float)

    def coefficients(self, terms, kern) -> np.ndarray:
        """``(N, 3)`` block factors ``(c_m, c_d, c_k)`` of each term.

        Parameters
        ----------
        terms : sequence of term
        kern : types.SimpleNamespace
            A kernel backend (:func:`acld.model.kernels.get_kernels`).
        """
        return getattr(kern, self.coefficient_kernel)(self.parameters(terms))

    def modulus(self, s, g_inf: float, terms) -> np.ndarray:
        """``G*(s)`` (Pa).

        Parameters
        ----------
        s : complex or array_like
            Laplace variable (rad/s).
        g_inf : float
            The static modulus ``G*(0)`` (Pa).
        terms : sequence of term
        """
        return getattr(_generated, self.modulus_kernel)(s, g_inf, self.parameters(terms))

    def parse(self, data: dict, key: str, table, known, number) -> tuple:
        """Validate the terms list ``data[self.name]``.

        Parameters
        ----------
        data : dict
            The ``[patches.viscoelastic]`` table.
        key : str
            Its dotted key, for messages.
        table, known, number : callable
            The configuration's checks (:mod:`acld.model.config`).

        Returns
        -------
        tuple of term
        """
        full, shape = f"{key}.{self.name}", "{" + ", ".join(self.fields) + "}"
        if self.name not in data:
            raise ConfigError(full, f"is required (a list of {shape} tables)")
        terms = data[self.name]
        if not isinstance(terms, list) or not terms:
            raise ConfigError(full, f"must be a non-empty list of {shape} tables")
        if len(terms) > MAX_GHM_TERMS:
            raise ConfigError(full, f"at most {MAX_GHM_TERMS} terms (got {len(terms)})")
        out = []
        for i, term in enumerate(terms):
            k = f"{full}[{i}]"
            term = table(term, k)
            known(term, k, set(self.fields))
            out.append(self.term(**{f: number(term, k, f, within=self.ranges[f][:2],
                                               unit=self.ranges[f][2])
                                    for f in self.fields}))
        return tuple(out)


_COEFFICIENT = (*GHM_COEFFICIENT_RANGE, "")
_OMEGA = (*GHM_OMEGA_RANGE_RAD_S, "rad/s")

#: The registered models, by ``model`` name.
MODELS = {
    "ghm": ViscoelasticModel("ghm", GHMTerm, {"alpha": _COEFFICIENT, "zeta": _COEFFICIENT,
                                              "omega": _OMEGA}, False,
                             "ghm_term_coefficients", "ghm_modulus"),
    "adf": ViscoelasticModel("adf", ADFTerm, {"delta": _COEFFICIENT, "omega": _OMEGA}, True,
                             "adf_term_coefficients", "adf_modulus"),
}
DEFAULT_MODEL = "ghm"


def get_model(name: str) -> ViscoelasticModel:
    """The registered model ``name``.

    Parameters
    ----------
    name : str
        One of :data:`MODELS`.

    Raises
    ------
    ModelError
        For an unknown name.
    """
    if name not in MODELS:
        raise ModelError(f"viscoelastic model: unknown {name!r} (choose from "
                         f"{', '.join(MODELS)})")
    return MODELS[name]


def layer_model(layer) -> ViscoelasticModel:
    """The model of a viscoelastic layer.

    Parameters
    ----------
    layer : acld.model.config.ViscoelasticLayer
    """
    return get_model(getattr(layer, "model", DEFAULT_MODEL))


def layer_modulus(layer, s) -> np.ndarray:
    """``G*(s)`` of a layer at its temperature (Pa).

    Parameters
    ----------
    layer : acld.model.config.ViscoelasticLayer
    s : complex or array_like
        Laplace variable (rad/s).
    """
    model = layer_model(layer)
    return model.modulus(s, layer.g_inf, model.terms(layer))


def has_first_order(layers) -> bool:
    """Whether any layer's model has first-order (massless) internal coordinates.

    Parameters
    ----------
    layers : sequence of acld.model.config.ViscoelasticLayer
    """
    return any(layer_model(layer).first_order for layer in layers)


def refuse_first_order(layers, route: str, why: str) -> None:
    """Refuse a route that cannot handle first-order internal coordinates.

    Parameters
    ----------
    layers : sequence of acld.model.config.ViscoelasticLayer
    route : str
        The route, for the message.
    why : str
        Why it cannot.

    Raises
    ------
    ModelError
        If a layer's model has first-order internal coordinates.
    """
    for i, layer in enumerate(layers):
        model = layer_model(layer)
        if model.first_order:
            raise ModelError(f"{route}: patches[{i}] uses the {model.name!r} viscoelastic "
                             f"model, whose internal coordinates carry no mass; {why}")


def full_model_name(layers) -> str:
    """What the full model of a beam with these layers is called in summaries: "full GHM
    model", "full ADF model", "full GHM + ADF model" (GHM also for a bare beam).

    Parameters
    ----------
    layers : sequence of acld.model.config.ViscoelasticLayer
    """
    names = list(dict.fromkeys(layer_model(layer).name for layer in layers)) or ["ghm"]
    return f"full {' + '.join(n.upper() for n in names)} model"
