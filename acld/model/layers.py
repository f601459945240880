"""The validated configuration's frozen types: the beam (:class:`BeamConfig`,
:class:`BaseBeam`), its patches (:class:`Patch`) and their layers (viscoelastic, piezo,
passive). Built by :func:`acld.model.config.parse_config`, which checks every value.
"""

from __future__ import annotations

from dataclasses import dataclass

from acld.model.schema import DEFAULT_MAX_FIELD_V_PER_M
from acld.model.temperature import TemperatureShift
from acld.model.viscoelastic import DEFAULT_MODEL, ADFTerm, GHMTerm


@dataclass(frozen=True)
class DataFit:
    """The record of GHM terms fitted to a measured modulus table on load
    (``[patches.viscoelastic] data``, :mod:`acld.io.modulus_data`).

    Attributes
    ----------
    data : str
        The data file, as resolved.
    sha256 : str
        Hash of its bytes (the fit cache's key, with the fit's options).
    n_terms : int
        GHM terms fitted.
    n_points : int
        Data points.
    max_modulus_error, rms_modulus_error : float
        Largest and root-mean-square relative ``|G*|`` error at the data (-).
    max_loss_factor_error, rms_loss_factor_error : float
        The same of the loss factor (-).
    """

    data: str
    sha256: str
    n_terms: int
    n_points: int
    max_modulus_error: float
    rms_modulus_error: float
    max_loss_factor_error: float
    rms_loss_factor_error: float


@dataclass(frozen=True)
class ViscoelasticLayer:
    """The viscoelastic (VEM) layer of a patch.

    Attributes
    ----------
    thickness : float
        ``t_v`` (m).
    density : float
        kg/m^3.
    width : float
        m.
    g_inf : float
        GHM static shear modulus ``G_inf`` (Pa).
    ghm : tuple of GHMTerm
        The mini-oscillators of Eq. (18) at the layer's temperature (the reference
        terms with every ``omega`` divided by ``a_T``, :mod:`acld.model.temperature`).
    temperature_shift : TemperatureShift or None
        How the material changes with temperature; ``None``: not known.
    temperature : float or None
        The temperature ``ghm`` describes (degC); ``None``: the reference temperature.
    reference_ghm : tuple of GHMTerm
        The terms at the reference temperature (as given; ``ghm`` where unshifted).
    fit : DataFit or None
        Where ``g_inf`` and ``ghm`` were fitted from measured data, and how well.
    poisson_ratio : float or None
        ``nu``: a free layer's Young's modulus is ``E(s) = 2 (1 + nu) G(s)``.
    model : str
        The viscoelastic model (:mod:`acld.model.viscoelastic`): ``"ghm"`` or ``"adf"``.
    adf : tuple of ADFTerm
        The anelastic fields of an ``"adf"`` layer (``g_inf`` is then the relaxed modulus
        ``G_R``); empty otherwise, as ``ghm`` is for an ``"adf"`` layer.
    """

    thickness: float
    density: float
    width: float
    g_inf: float
    ghm: tuple[GHMTerm, ...]
    temperature_shift: TemperatureShift | None = None
    temperature: float | None = None
    reference_ghm: tuple[GHMTerm, ...] = ()
    fit: DataFit | None = None
    poisson_ratio: float | None = None
    model: str = DEFAULT_MODEL
    adf: tuple[ADFTerm, ...] = ()

    def __post_init__(self):
        if not self.reference_ghm:  # built at its reference temperature
            object.__setattr__(self, "reference_ghm", tuple(self.ghm))


@dataclass(frozen=True)
class PiezoLayer:
    """The piezoelectric constraining layer (the actuator) of a patch.

    Attributes
    ----------
    thickness : float
        ``t_p`` (m).
    youngs_modulus : float
        Pa.
    density : float
        kg/m^3.
    width : float
        m.
    d31 : float
        Piezoelectric strain coefficient (m/V).
    max_voltage : float or None
        The actuator's voltage rating (V); ``None``: the default field times the
        thickness (:attr:`voltage_rating_v`).
    """

    thickness: float
    youngs_modulus: float
    density: float
    width: float
    d31: float
    max_voltage: float | None = None

    @property
    def voltage_rating_v(self) -> float:
        """The largest voltage the actuator may be driven with (V)."""
        if self.max_voltage is not None:
            return self.max_voltage
        return DEFAULT_MAX_FIELD_V_PER_M * self.thickness


@dataclass(frozen=True)
class PassiveLayer:
    """A passive constraining layer (an elastic sheet, no electrodes, no voltage).

    Its element is the piezo layer's without the electrical part: the treated kernels
    with ``d31 = 0`` and no voltage column (``codegen.verify``: "passive element").

    Attributes
    ----------
    thickness : float
        m.
    youngs_modulus : float
        Pa.
    density : float
        kg/m^3.
    width : float
        m.
    """

    thickness: float
    youngs_modulus: float
    density: float
    width: float


@dataclass(frozen=True)
class Patch:
    """A damping treatment from ``start`` to ``start + length``: active (ACLD, a piezo
    constraining layer and a voltage input), passive (a constraining layer) or a free
    layer (the VEM alone, in extension and bending; ``codegen.free``).

    Attributes
    ----------
    start : float
        Distance of its first edge from the root (m).
    length : float
        m.
    viscoelastic : ViscoelasticLayer
    piezo : PiezoLayer or None
        The actuator of an active patch; ``None`` for a passive one.
    constraint : PassiveLayer or None
        The constraining layer of a passive patch; ``None`` for an active or free one.
    """

    start: float
    length: float
    viscoelastic: ViscoelasticLayer
    piezo: PiezoLayer | None
    constraint: PassiveLayer | None = None

    @property
    def end(self) -> float:
        """``start + length`` (m)."""
        return self.start + self.length

    @property
    def active(self) -> bool:
        """Whether the patch has a piezo (and so a voltage input)."""
        return self.piezo is not None

    @property
    def constraining(self) -> PiezoLayer | PassiveLayer | None:
        """The layer bonded on the VEM, whichever kind; ``None`` for a free layer."""
        return self.piezo if self.piezo is not None else self.constraint

    @property
    def free(self) -> bool:
        """Whether the VEM is a free (unconstrained) layer."""
        return self.piezo is None and self.constraint is None


@dataclass(frozen=True)
class BaseBeam:
    """The cantilever.

    Attributes
    ----------
    length, width, thickness : float
        m.
    youngs_modulus : float
        Pa.
    density : float
        kg/m^3.
    """

    length: float
    width: float
    thickness: float
    youngs_modulus: float
    density: float


@dataclass(frozen=True)
class BeamConfig:
    """A whole validated model configuration.

    Attributes
    ----------
    beam : BaseBeam
    elements : int
        The least number of elements (:func:`acld.model.mesh.element_edges`).
    patches : tuple of Patch
    source : str
        Where it came from, for messages.
    max_element_length : float or None
        Cap on the element length (m).
    temperature : float or None
        The top-level ``temperature`` (degC); ``None``: every layer at its reference.
    supports : str
        One of :data:`SUPPORTS`, the root end first.
    load_position : float or None
        Where the disturbance force acts and the "tip" outputs are taken (m from the
        root); ``None``: the default (:attr:`load_x`).
    """

    beam: BaseBeam
    elements: int
    patches: tuple[Patch, ...]
    source: str = "<dict>"
    max_element_length: float | None = None
    temperature: float | None = None
    supports: str = "clamped-free"
    load_position: float | None = None

    @property
    def voltage_patches(self) -> tuple:
        """Indices of the active (piezo) patches: the voltage inputs, in this order."""
        return tuple(i for i, p in enumerate(self.patches) if p.active)

    @property
    def load_x(self) -> float:
        """The load position (m): as given, else the tip of a cantilever and mid-span
        for every other support."""
        if self.load_position is not None:
            return self.load_position
        return self.beam.length if self.supports == "clamped-free" else 0.5 * self.beam.length
