"""Measured outputs (sensors) of a beam model: the one place that parses an output spec
and builds its rows of ``C``.

A spec is a comma list (``"charge,tip_velocity"``) or a sequence of such items:

``tip_displacement``, ``tip_velocity``
    The tip's transverse displacement (m) and velocity (m/s); the default, in this order.
``displacement@X``, ``velocity@X``
    Transverse displacement (m) and velocity (m/s) at ``X`` m from the clamped root,
    interpolated with the element's own cubic Hermite functions (Eq. 5's ``N_w``) from
    the ``w, theta`` DOFs of the element that holds ``X``.
``strain@X``
    Axial strain (m/m) of the base beam's outer surface, the face opposite the treatment
    (``z = -t_b/2``, where a strain gauge goes): ``u_b' + (t_b / 2) w''`` from the
    element's linear ``N_b`` and Hermite ``N_w``. ``w''`` jumps at nodes: at a node the
    element on the tip side is used (the last element at the tip).
``charge``, ``charge_k``
    The electrode charge of every piezo patch (``charge_0 .. charge_{P-1}``, patches
    numbered from 0 in configuration order as everywhere a patch is named; a passive patch
    has none) or of patch ``k`` (C): ``Q_p = E_p d31 b_p (u_p(x_end) -
    u_p(x_start))``, the capacitive part ``C_p V`` removed as a charge amplifier (or a
    bridge balancing ``C_p``) does; its row is the generated, assembled
    ``StructuralMatrices.piezo_charge`` (equal to the voltage's force column,
    reciprocity).

Each output is a row over the physical DOFs that multiplies either the displacements
``X`` (``derivative = 0``) or the velocities ``X'`` (``derivative = 1``); in the state
``Y = [X'; X]`` the row sits in the matching half, zero on dissipation coordinates.
Output names carry the unit, ``"charge_0 (C)"``; the tip outputs keep their names
``"tip displacement (m)"``, ``"tip velocity (m/s)"``. :func:`output_key` maps a name back.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from acld.errors import ModelError

DEFAULT_OUTPUTS = ("tip_displacement", "tip_velocity")
#: Kinds of ``KIND@X`` items: unit and derivative order of the DOFs it reads.
_AT_KINDS = {"displacement": ("m", 0), "velocity": ("m/s", 1), "strain": ("m/m", 0)}
_TIP = {"tip_displacement": ("tip displacement (m)", "m", 0),
        "tip_velocity": ("tip velocity (m/s)", "m/s", 1)}
RULE = ("one of tip_displacement, tip_velocity, charge, charge_K (K = 0..patches - 1), "
        "displacement@X, velocity@X, strain@X (X in m from the root)")


@dataclass(frozen=True)
class Output:
    """One measured output.

    Attributes
    ----------
    key : str
        Its spec item, e.g. ``"charge_0"``, ``"displacement@0.1"``.
    name : str
        With the unit: ``"charge_0 (C)"``.
    unit : str
    row : numpy.ndarray, shape (n_physical,)
        Output per unit physical DOF (of ``X`` or ``X'``).
    derivative : int
        0: the row reads the displacements ``X``; 1: the velocities ``X'``.
    """

    key: str
    name: str
    unit: str
    row: np.ndarray
    derivative: int


@dataclass(frozen=True)
class OutputSet:
    """Outputs in order; the rows of ``C`` of every model that carries them.

    Attributes
    ----------
    outputs : tuple of Output
    n_physical : int
        Physical DOFs of the beam (the length of every row).
    tip_dof : int
        The tip's transverse DOF (for :meth:`with_tip`).
    """

    outputs: tuple
    n_physical: int
    tip_dof: int

    @property
    def keys(self) -> tuple:
        """The outputs' spec items, in order."""
        return tuple(o.key for o in self.outputs)

    @property
    def names(self) -> tuple:
        """The outputs' names with their units, in order."""
        return tuple(o.name for o in self.outputs)

    @property
    def units(self) -> tuple:
        """The outputs' units, in order."""
        return tuple(o.unit for o in self.outputs)

    @property
    def displacement_like(self) -> np.ndarray:
        """Boolean mask of the outputs that read ``X`` (they have a static gain)."""
        return np.array([o.derivative == 0 for o in self.outputs], dtype=bool)

    def rows(self, derivative: int, n_coordinates: int) -> np.ndarray:
        """``(p, n_coordinates)``: each output's row on ``X`` (0) or ``X'`` (1), zero
        elsewhere and on the dissipation coordinates.

        Parameters
        ----------
        derivative : int
            0 or 1.
        n_coordinates : int
            Coordinates of the model (physical ones first).
        """
        out = np.zeros((len(self.outputs), n_coordinates))
        for i, o in enumerate(self.outputs):
            if o.derivative == derivative:
                out[i, :o.row.size] = o.row
        return out

    def state_matrix(self, n_coordinates: int) -> np.ndarray:
        """``C`` over the first-order state ``Y = [X'; X]``, shape ``(p, 2 n)``.

        Parameters
        ----------
        n_coordinates : int
        """
        return np.hstack([self.rows(1, n_coordinates), self.rows(0, n_coordinates)])

    def modal_columns(self, vectors: np.ndarray, eigenvalues: np.ndarray) -> np.ndarray:
        """``C`` times the right eigenvectors ``[l phi; phi]``: ``(p, k)`` complex.

        Parameters
        ----------
        vectors : numpy.ndarray, shape (n, k)
            ``phi`` of each mode (all coordinates).
        eigenvalues : numpy.ndarray, shape (k,)
        """
        n = vectors.shape[0]
        return self.rows(0, n) @ vectors + (self.rows(1, n) @ vectors) * eigenvalues[None, :]

    def with_tip(self) -> OutputSet:
        """The tip displacement and velocity first (the reference normalisation and the
        creep-mode share read them), then these outputs: select ``[2:]`` afterwards."""
        row = np.zeros(self.n_physical)
        row[self.tip_dof] = 1.0
        tip = tuple(Output(k, name, unit, row, deriv) for k, (name, unit, deriv)
                    in _TIP.items())
        return OutputSet(tip + self.outputs, self.n_physical, self.tip_dof)


def output_key(name: str) -> str:
    """The spec item of an output name: ``"tip displacement (m)"`` -> ``"tip_displacement"``.

    Parameters
    ----------
    name : str
    """
    base = name[:name.rfind(" (")] if name.endswith(")") and " (" in name else name
    return base.replace(" ", "_")


def output_unit(name: str) -> str:
    """The unit in an output name's parentheses (``""`` if none).

    Parameters
    ----------
    name : str
    """
    return name[name.rfind("(") + 1:-1] if name.endswith(")") and "(" in name else ""


def split_spec(spec) -> tuple:
    """The items of a spec, checked for form only (no model needed; the CLI checks a
    spec before any work).

    Parameters
    ----------
    spec : str or sequence of str or None
        ``"charge,tip_velocity"``, ``["charge", "strain@0.05"]``; ``None``: the default.

    Returns
    -------
    tuple of str

    Raises
    ------
    ModelError
        For an empty item, an unknown one, a bad position or an item listed twice.
    """
    if spec is None:
        return DEFAULT_OUTPUTS
    items = [spec] if isinstance(spec, str) else list(spec)
    tokens = []
    for item in items:
        if not isinstance(item, str):
            raise ModelError(f"outputs: {item!r} is not a string ({RULE})")
        tokens += [t.strip() for t in item.split(",")]
    if not tokens or any(not t for t in tokens):
        raise ModelError(f"outputs: {spec!r} has an empty item (a comma list of {RULE})")
    seen = set()
    for token in tokens:
        _parse_token(token)
        if token in seen:
            raise ModelError(f"outputs: {token!r} is listed twice")
        seen.add(token)
    return tuple(tokens)


def _parse_token(token: str):
    """``(kind, argument)``: ``("tip_displacement", None)``, ``("charge", None or k)``,
    ``("strain", X)``."""
    if token in _TIP:
        return token, None
    if token == "charge":
        return "charge", None
    if token.startswith("charge_"):
        digits = token[len("charge_"):]
        if digits.isascii() and digits.isdigit():
            return "charge", int(digits)
        raise ModelError(f"outputs: {token!r}: the patch number must be an integer >= 0 "
                         f"(charge_0 is the first patch)")
    kind, at, where = token.partition("@")
    if at and kind in _AT_KINDS:
        try:
            x = float(where)
        except ValueError:
            x = math.nan
        if not math.isfinite(x):
            raise ModelError(f"outputs: {token!r}: the position after '@' must be a finite "
                             f"number in m from the root (got {where!r})")
        return kind, x
    raise ModelError(f"outputs: {token!r} is not an output ({RULE})")


def build_outputs(spec, structure) -> OutputSet:
    """The rows of the outputs in ``spec`` on a beam.

    Parameters
    ----------
    spec : str or sequence of str or OutputSet or None
        See the module docstring; ``None``: :data:`DEFAULT_OUTPUTS`. An ``OutputSet`` is
        returned as it is.
    structure : acld.model.assemble.StructuralMatrices
        The beam (its mesh, DOF map and assembled charge rows).

    Returns
    -------
    OutputSet

    Raises
    ------
    ModelError
        For a bad spec, a position outside ``0..L``, or a charge of a patch that does
        not exist (or of a beam without patches).
    """
    if isinstance(spec, OutputSet):
        return spec
    mesh = structure.mesh
    n = structure.n_dofs
    n_patches = len(mesh.config.patches)
    length = float(mesh.node_x[-1])
    outputs = []
    for token in split_spec(spec):
        kind, arg = _parse_token(token)
        if kind in _TIP:
            name, unit, deriv = _TIP[kind]
            row = np.zeros(n)
            row[structure.tip_dof] = 1.0
            outputs.append(Output(kind, name, unit, row, deriv))
        elif kind == "charge":
            outputs += _charges(token, arg, structure, n_patches)
        else:
            if not 0.0 <= arg <= length:
                raise ModelError(f"outputs: {token!r}: X must lie on the beam, 0 <= X <= "
                                 f"{length:g} m (got {arg:g})")
            unit, deriv = _AT_KINDS[kind]
            key = f"{kind}@{arg:.12g}"
            row = (_strain_row(mesh, n, arg) if kind == "strain"
                   else _deflection_row(mesh, n, arg))
            outputs.append(Output(key, f"{key} ({unit})", unit, row, deriv))
    keys = [o.key for o in outputs]
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise ModelError(f"outputs: {', '.join(twice)} listed twice")
    return OutputSet(tuple(outputs), n, structure.tip_dof)


def _charges(token: str, number, structure, n_patches: int) -> list:
    """The charge outputs of ``charge`` (every active patch) or ``charge_K`` (patch K,
    numbered from 0 among all patches; a passive patch has no electrodes)."""
    active = list(structure.mesh.config.voltage_patches)
    if not active:
        raise ModelError(f"outputs: {token!r}: the beam has no piezo patch to sense with")
    if number is not None and number >= n_patches:
        raise ModelError(f"outputs: {token!r}: there is no patch {number} (the beam has "
                         f"{n_patches}, numbered from 0: charge_0..charge_{n_patches - 1})")
    if number is not None and number not in active:
        raise ModelError(f"outputs: {token!r}: patch {number} is passive (no electrodes)")
    chosen = [number] if number is not None else active
    return [Output(f"charge_{p}", f"charge_{p} (C)", "C",
                   structure.piezo_charge[active.index(p)].copy(), 0) for p in chosen]


def _element_at(mesh, x: float) -> tuple[int, float, float]:
    """``(element, local x, le)`` of the element holding ``x`` (the tip side at a node)."""
    e = int(np.clip(np.searchsorted(mesh.node_x, x, side="right") - 1, 0, mesh.n_elements - 1))
    return e, x - float(mesh.node_x[e]), float(mesh.node_x[e + 1] - mesh.node_x[e])


def _scatter(n: int, dofs, values) -> np.ndarray:
    row = np.zeros(n)
    for dof, value in zip(dofs, values):
        if dof >= 0:  # clamped DOFs carry nothing
            row[dof] += value
    return row


def _hermite(s: float, le: float, order: int) -> np.ndarray:
    """Eq. (5)'s ``N_w`` on ``(w_i, theta_i, w_j, theta_j)`` or its second derivative."""
    xi = s / le
    if order == 0:
        return np.array([2 * xi**3 - 3 * xi**2 + 1, le * (xi**3 - 2 * xi**2 + xi),
                         -2 * xi**3 + 3 * xi**2, le * (xi**3 - xi**2)])
    return np.array([12 * xi - 6, le * (6 * xi - 4), 6 - 12 * xi, le * (6 * xi - 2)]) / le**2


def _deflection_row(mesh, n: int, x: float) -> np.ndarray:
    e, s, le = _element_at(mesh, x)
    dofs = [mesh.node_dofs[e, 0], mesh.node_dofs[e, 1], mesh.node_dofs[e + 1, 0],
            mesh.node_dofs[e + 1, 1]]
    return _scatter(n, dofs, _hermite(s, le, 0))


def _strain_row(mesh, n: int, x: float) -> np.ndarray:
    e, s, le = _element_at(mesh, x)
    half = 0.5 * mesh.config.beam.thickness
    dofs = [mesh.node_dofs[e, 0], mesh.node_dofs[e, 1], mesh.node_dofs[e + 1, 0],
            mesh.node_dofs[e + 1, 1], mesh.node_dofs[e, 2], mesh.node_dofs[e + 1, 2]]
    values = np.concatenate([half * _hermite(s, le, 2), [-1.0 / le, 1.0 / le]])
    return _scatter(n, dofs, values)


def select(model, keep: Sequence[int], outputs: OutputSet):
    """``model`` (a ``ReducedModel`` or ``StateSpaceModel``) with the rows ``keep`` of
    ``C`` and ``D``, named and united by ``outputs``.

    Parameters
    ----------
    model : ReducedModel or StateSpaceModel
    keep : sequence of int
    outputs : OutputSet
        The outputs the kept rows are, in order.
    """
    import dataclasses

    keep = list(keep)
    return dataclasses.replace(model, c=model.c[keep], d=model.d[keep],
                               output_names=outputs.names, output_units=outputs.units)
