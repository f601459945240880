"""The model types passed between the reduce, control, simulate and export stages.

Both are linear time-invariant systems ``x' = A x + B u``, ``y = C x + D u`` whose inputs
have named roles: first one voltage per active patch (V), then one disturbance force (N,
transverse at the load position: ``[load] position``, by default the tip of a cantilever);
outputs are the "tip" displacement (m), then the "tip" velocity (m/s), both taken at the
load position (the names stay for compatibility). Code that needs a role asks for it by name (:attr:`voltage_columns`,
:attr:`disturbance_column`, :data:`TIP_DISPLACEMENT`) instead of a column number.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from acld.checks import integer, number, one_of
from acld.errors import ModelError

OUTPUT_NAMES = ("tip displacement (m)", "tip velocity (m/s)")
#: Units of :data:`OUTPUT_NAMES` (other outputs: :mod:`acld.reduce.outputs`).
OUTPUT_UNITS = ("m", "m/s")
#: Row of ``C`` (and ``D``) of each output.
TIP_DISPLACEMENT, TIP_VELOCITY = 0, 1


def require_tip_outputs(model, what: str) -> None:
    """Refuse a model whose first two outputs are not the tip displacement and velocity,
    for code that reads them by row (:data:`TIP_DISPLACEMENT`, :data:`TIP_VELOCITY`).

    Parameters
    ----------
    model : ReducedModel or StateSpaceModel
    what : str
        The caller, for the message.

    Raises
    ------
    ModelError
        Naming the model's outputs.
    """
    if tuple(model.output_names[:2]) != OUTPUT_NAMES:
        raise ModelError(f"{what}: needs the outputs {', '.join(OUTPUT_NAMES)} first (the "
                         f"default of reduce_model), the model has "
                         f"{', '.join(model.output_names)}")


def input_names(n_voltages: int, patches=None) -> tuple:
    """Names of the inputs of a model with ``n_voltages`` voltage inputs.

    Parameters
    ----------
    n_voltages : int
    patches : sequence of int, optional
        The patch index of each voltage (the active patches; default ``0 .. n - 1``).
    """
    patches = range(n_voltages) if patches is None else patches
    return tuple(f"voltage patch {p} (V)" for p in patches) + ("tip force (N)",)


def voltage_patch(name: str) -> int:
    """The patch index (from 0) of a voltage input name, ``"voltage patch 2 (V)"`` -> 2.

    Parameters
    ----------
    name : str

    Raises
    ------
    ModelError
        If ``name`` is not a voltage input's name.
    """
    words = name.split()
    if len(words) != 4 or words[:2] != ["voltage", "patch"] or not words[2].isdigit():
        raise ModelError(f"input: {name!r} is not a patch voltage")
    return int(words[2])


class _InputRoles:
    """Input roles shared by both model types: voltages first, the disturbance last;
    outputs looked up by name or spec item."""

    b: np.ndarray
    output_names: tuple

    @property
    def n_voltages(self) -> int:
        """Number of voltage inputs (one per patch)."""
        return self.b.shape[1] - 1

    @property
    def voltage_columns(self) -> slice:
        """Columns of ``B`` and ``D`` that are patch voltages (V)."""
        return slice(0, self.n_voltages)

    @property
    def disturbance_column(self) -> int:
        """Column of ``B`` and ``D`` that is the disturbance force (N)."""
        return self.b.shape[1] - 1

    def output_row(self, key) -> int:
        """Row of ``C`` of an output given by index, name or spec item.

        Parameters
        ----------
        key : int or str
            ``1``, ``"tip velocity (m/s)"`` or ``"tip_velocity"``.

        Returns
        -------
        int

        Raises
        ------
        ModelError
            If the model has no such output.
        """
        return _channels("output", key, self.output_names)[0]


@dataclass(frozen=True)
class StateSpaceModel(_InputRoles):
    """``Y' = A Y + B u``, ``z = C Y + D u`` in physical (or GHM) coordinates.

    Attributes
    ----------
    a, b, c, d : numpy.ndarray
    input_names, output_names : tuple of str
    output_units : tuple of str
        SI unit of each output (``acld.reduce.outputs``).
    basis : numpy.ndarray or None
        For a beam with rigid-body modes, the state is ``y = [q'; q]`` in the flexible
        coordinates ``X = basis q`` (:func:`acld.model.supports.flexible_coordinates`);
        ``None``: the state is ``Y = [X'; X]`` itself.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    input_names: tuple
    output_names: tuple = OUTPUT_NAMES
    output_units: tuple = OUTPUT_UNITS
    basis: np.ndarray | None = field(default=None, compare=False, repr=False)

    def full_coordinates(self, rows: np.ndarray) -> np.ndarray:
        """Rows that act on ``Y = [X'; X]`` (e.g. a modal filter) made to act on this
        model's state.

        Parameters
        ----------
        rows : numpy.ndarray, shape (k, 2 n)
        """
        if self.basis is None:
            return rows
        n = self.basis.shape[0]
        return np.hstack([rows[:, :n] @ self.basis, rows[:, n:] @ self.basis])

    @property
    def n_states(self) -> int:
        """Number of states (the order of ``a``)."""
        return self.a.shape[0]

    def dc_gain(self) -> np.ndarray:
        """``D - C A^-1 B`` (outputs x inputs)."""
        return self.d - self.c @ np.linalg.solve(self.a, self.b)


@dataclass(frozen=True)
class ReducedModel(_InputRoles):
    """A truncated modal model ``x' = A x + B u``, ``z = C x + D u``.

    Attributes
    ----------
    a, c, d : numpy.ndarray
        In the documented (scaled) modal states; outputs in SI units (``output_units``;
        by default the tip displacement in m and velocity in m/s).
    b : numpy.ndarray
        Per physical input: volt of each patch, then newton of the disturbance.
    eigenvalues : numpy.ndarray of complex
        Retained eigenvalues (``Im > 0``), ascending ``|lambda|``.
    frequencies_hz, damping_ratios : numpy.ndarray
    state_scale : numpy.ndarray
        Physical value of one unit of each state (m for ``z1``, m/s for ``z2``).
    voltage_scale : float
        Volts per unit of the voltage that ``R`` weighs (``V_ref``; 1 when unscaled).
    normalisation : str
    static_correction : bool
        Whether ``D`` carries the residual flexibility of the truncated modes.
    input_names, output_names, state_names : tuple of str
    reference_displacement : float
        ``d_ref`` (m) the states were scaled by (1 when unscaled).
    voltage_ratings_v : tuple of float
        Each patch's actuator rating (V), in voltage-input order; empty if unknown.
    output_units : tuple of str
        SI unit of each output (``acld.reduce.outputs``).
    modal_filter : numpy.ndarray or None
        ``(n_states, n_source)``: the reduced states from the state ``Y = [X'; X]`` of
        the model it was truncated from (``Reduction.state_space``); not exported.
    metadata : dict
        How the model was made (configuration, method, errors against the full model).
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    eigenvalues: np.ndarray
    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    state_scale: np.ndarray
    voltage_scale: float
    normalisation: str
    static_correction: bool
    input_names: tuple
    output_names: tuple
    state_names: tuple
    reference_displacement: float = 1.0
    voltage_ratings_v: tuple = ()
    output_units: tuple = OUTPUT_UNITS
    modal_filter: np.ndarray | None = field(default=None, compare=False, repr=False)
    metadata: dict = field(default_factory=dict, compare=False)

    @property
    def n_modes(self) -> int:
        """Number of retained modes."""
        return self.eigenvalues.size

    @property
    def n_states(self) -> int:
        """Number of states (the order of ``a``)."""
        return self.a.shape[0]

    def control_input_matrix(self) -> np.ndarray:
        """``B`` of the voltages in units of ``voltage_scale`` (what this project's ``R``
        weighs): ``voltage_input_matrix() * voltage_scale``. A gain designed on it is in
        units of ``voltage_scale`` per state unit (multiply by ``voltage_scale`` for V);
        for a design in SI units use :meth:`voltage_input_matrix` and
        :meth:`si_voltage_weight`."""
        return self.b[:, self.voltage_columns] * self.voltage_scale

    def voltage_input_matrix(self) -> np.ndarray:
        """``B`` of the patch voltages in SI units: state units per V per second.

        ``control.lqr(A, voltage_input_matrix(), Q, si_voltage_weight(R))`` gives the
        gain in V per state unit, the same gain as
        :func:`acld.control.lqr.design_lqr` with ``R`` in this project's units.
        """
        return self.b[:, self.voltage_columns].copy()

    def si_voltage_weight(self, r) -> np.ndarray:
        """An ``R`` on the voltage in units of ``voltage_scale`` (the paper's and this
        project's convention, 100 V by default) as an ``R`` on volts: ``R / V_ref^2``.

        Parameters
        ----------
        r : float or array_like
            One weight for every voltage, one per voltage, or the ``(m, m)`` matrix.

        Returns
        -------
        numpy.ndarray, shape (n_voltages, n_voltages)
        """
        m = self.n_voltages
        r = np.asarray(r, dtype=float)
        matrix = (np.eye(m) * float(r) if r.ndim == 0 else np.diag(r) if r.ndim == 1
                  else r.reshape(m, m))
        return matrix / float(self.voltage_scale) ** 2

    def disturbance_input(self) -> np.ndarray:
        """``B`` of the disturbance force (N), shape ``(n_states,)``."""
        return self.b[:, self.disturbance_column]

    def to_discrete(self, sample_rate_hz: float) -> "DiscreteModel":
        """This model sampled with a zero-order hold (inputs held over each period).

        ``x[k+1] = A_d x[k] + B_d u[k]``, ``z[k] = C x[k] + D u[k]`` with
        ``[[A_d, B_d], [0, I]] = expm([[A, B], [0, 0]] dt)`` (exact for inputs held over
        each sample), ``dt = 1 / sample_rate_hz``; ``C`` and ``D`` are unchanged.

        Parameters
        ----------
        sample_rate_hz : float
            Samples per second (> 0).

        Returns
        -------
        DiscreteModel

        Raises
        ------
        ModelError
            For a rate that is not a finite number within :data:`SAMPLE_RATE_RANGE_HZ`
            (a sample period ``dt`` from 1e-9 s to 1000 s).
        """
        import scipy.linalg as sla

        dt = sample_period(sample_rate_hz)
        n, m = self.b.shape
        block = np.zeros((n + m, n + m))
        block[:n, :n], block[:n, n:] = self.a, self.b
        e = sla.expm(block * dt)
        return DiscreteModel(a=e[:n, :n], b=e[:n, n:], c=self.c.copy(), d=self.d.copy(),
                             dt=dt)

    def to_statespace(self, input=None, output=None):
        """This model, or one input-output channel of it, as a ``scipy.signal.StateSpace``.

        ``B`` and ``D`` are in physical units: the patch voltages in V (columns
        :attr:`voltage_columns`), then the disturbance force in N (column
        :attr:`disturbance_column`, the last). An LQR weight ``R`` of this project weighs
        the voltage in units of ``V_ref = voltage_scale`` (100 V by default): design with
        :meth:`control_input_matrix`, not with ``B``, which includes the disturbance.
        ``scipy.signal.bode`` and ``freqresp`` need one input and one output: select them.

        Parameters
        ----------
        input : int or str, optional
            Input index or name (one of :attr:`input_names`); all inputs if omitted.
        output : int or str, optional
            Output index, name (one of :attr:`output_names`) or spec item
            (``"charge_0"``, ``"tip_velocity"``, ``"strain@0.05"``; see
            :mod:`acld.reduce.outputs`); all outputs if omitted.

        Returns
        -------
        scipy.signal.StateSpace

        Raises
        ------
        ModelError
            For an unknown name or an index out of range.
        """
        from scipy.signal import StateSpace

        columns = _channels("input", input, self.input_names)
        rows = _channels("output", output, self.output_names)
        return StateSpace(self.a, self.b[:, columns], self.c[rows], self.d[np.ix_(rows, columns)])

    def to_control(self):
        """This model as a python-control ``StateSpace`` with named inputs, outputs, states.

        Output names carry their unit (``"charge_0 (C)"``); python-control refuses
        ``"."`` in a signal name, so a position's decimal point is written ``"p"``
        (``"strain@0p1 (m/m)"``). Inputs are the patch voltages in V, then the
        disturbance force in N (the last input, :attr:`disturbance_column`): a gain designed with ``control.lqr`` on all of
        ``B`` would "control" with the disturbance. Use ``sys[:, :n_voltages]`` (or
        :meth:`control_input_matrix`, voltage in units of ``V_ref = voltage_scale``, what
        this project's ``R`` weighs) for the design. Needs the optional ``control``
        package (``pip install 'acld[control]'``).

        Returns
        -------
        control.StateSpace

        Raises
        ------
        ModelError
            If python-control is not installed.
        """
        # Names carry the units, "charge_0 (C)": python-control has no unit field.
        return named_statespace(self.a, self.b, self.c, self.d, self.input_names,
                                self.output_names, self.state_names)


#: Accepted sample rates (Hz), inclusive: ``dt`` from 1e-9 s to 1000 s. Beyond these the
#: sampled model is meaningless in float64: at 1e300 Hz ``A_d`` rounds to ``I`` exactly, at
#: 1e-300 Hz ``expm`` overflows; any real-time target lies between.
SAMPLE_RATE_RANGE_HZ = (1e-3, 1e9)


def named_statespace(a, b, c, d, inputs, outputs, states):
    """A python-control ``StateSpace`` with named signals and states.

    python-control refuses ``"."`` in a signal name, so a position's decimal point is
    written ``"p"`` in the inputs' and outputs' names (``"strain@0p1 (m/m)"``).

    Parameters
    ----------
    a, b, c, d : numpy.ndarray
        The state-space matrices.
    inputs, outputs, states : sequence of str
        The names.

    Returns
    -------
    control.StateSpace

    Raises
    ------
    ModelError
        If python-control is not installed.
    """
    try:
        import control
    except ImportError:
        raise ModelError("to_control: python-control is not installed "
                         "(pip install 'acld[control]')") from None
    return control.ss(a, b, c, d, inputs=[n.replace(".", "p") for n in inputs],
                      outputs=[n.replace(".", "p") for n in outputs], states=list(states))


def sample_period(sample_rate_hz) -> float:
    """The sample period ``dt = 1 / sample_rate_hz`` (s) of a rate checked to be in range.

    Parameters
    ----------
    sample_rate_hz : float
        Samples per second, within :data:`SAMPLE_RATE_RANGE_HZ`.

    Returns
    -------
    float

    Raises
    ------
    ModelError
        Naming ``sample_rate_hz``, ``dt`` and the rule.
    """
    rate = number("sample_rate_hz", sample_rate_hz, positive=True)
    low, high = SAMPLE_RATE_RANGE_HZ
    if not low <= rate <= high:
        raise ModelError(f"sample_rate_hz: must be within {low:g}..{high:g} Hz, i.e. "
                         f"dt = 1/sample_rate_hz within {1 / high:g}..{1 / low:g} s (got "
                         f"{rate:g} Hz, dt = {1 / rate:g} s)")
    return 1.0 / rate


@dataclass(frozen=True)
class DiscreteModel:
    """A reduced model sampled with a zero-order hold (:meth:`ReducedModel.to_discrete`).

    Attributes
    ----------
    a, b, c, d : numpy.ndarray
        ``x[k+1] = a x[k] + b u[k]``, ``z[k] = c x[k] + d u[k]``; inputs and outputs as
        the continuous model's (V, then N; m and m/s).
    dt : float
        Sample period (s).
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    dt: float

    #: How it was sampled, in words (written next to the arrays in a file).
    METHOD = ("zero-order hold: x[k+1] = Ad x[k] + Bd u[k], z[k] = C x[k] + D u[k], each "
              "input held constant over a sample period dt")

    @property
    def sample_rate_hz(self) -> float:
        """``1 / dt`` (Hz)."""
        return 1.0 / self.dt


def _channels(kind: str, key, names: tuple) -> list[int]:
    """Indices selected by ``key`` (an index or a name; ``None`` for all)."""
    if key is None:
        return list(range(len(names)))
    if isinstance(key, str):
        if key not in names and kind == "output":
            from acld.reduce.outputs import output_key

            keys = [output_key(n) for n in names]
            if key in keys:
                return [keys.index(key)]
        return [names.index(one_of(kind, key, names))]
    return [integer(kind, key, minimum=0, maximum=len(names) - 1)]
