"""The loop closed on the model the design did not see (issue 8, item 4).

A controller is designed on the truncated :class:`~acld.reduce.models.ReducedModel`; here it is
closed around the model the reduction started from, so that spillover into the
truncated modes shows:

state feedback (:func:`check_state_feedback`)
    ``v = -K x_r`` with ``x_r = modal_filter @ Y``: the reduced model's modal filter
    (its left eigenvectors, ``ReducedModel.modal_filter``) applied to the first-order state
    ``Y = [X'; X]`` of ``Reduction.state_space``, the model it was truncated from. A modal
    filter built from the plant's own left eigenvectors observes no truncated mode, so the
    loop is block triangular in modal coordinates: its poles are the reduced loop's plus
    the truncated modes unchanged (control spillover excites them but cannot move them).
    The check confirms this and shows which model the filter belongs to.
output feedback (:func:`check_output_feedback`)
    An :class:`~acld.control.lqg.LQGController` driven by the full GHM model's tip output (the
    sensor), its voltages driving the full model: both observation and control spillover.

Every loop is the same positive interconnection (:func:`feedback_matrix`): plant
``x' = A x + B u``, ``y = C x + D u``; controller ``xc' = Ac xc + Bc y``,
``u = Cc xc + Dc y``. Poles are reported as ``[re, im]`` pairs in rad/s with ``im >= 0``
(one of each conjugate pair), ascending ``|lambda|``, covering every pole with
``|lambda|`` below ``cutoff_factor`` times the highest retained mode's ``|lambda|`` and
every pole with ``re >= 0`` wherever it lies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acld.errors import ModelError, NumericalError
from acld.model.viscoelastic import full_model_name
from acld.modes.modal import MAX_DENSE_STATES, oscillatory_indices

#: Poles reported up to this multiple of the highest retained ``|lambda|``.
CUTOFF_FACTOR = 2.0
#: A pole whose real part lies within this fraction of ``|lambda|`` of the imaginary axis
#: is marginal: an undamped mode (e.g. an axial mode of an untreated span, which no
#: damping reaches), its sign below the eigenvalue accuracy. Structure 1's least damped
#: mode has ``-Re/|lambda|`` = 8.6e-9; undamped modes of a 32-element beam show 1e-17 to
#: 1e-13 of either sign.
MARGINAL_TOLERANCE = 1e-10


def feedback_matrix(plant_a, plant_b, plant_c, plant_d, ctrl_a, ctrl_b, ctrl_c,
                    ctrl_d) -> np.ndarray:
    """State matrix of a plant and a controller in positive feedback.

    Plant ``x' = A x + B u``, ``y = C x + D u``; controller ``xc' = Ac xc + Bc y``,
    ``u = Cc xc + Dc y``. With ``E = (I - Dc D)^-1`` the closed loop on ``[x; xc]`` is
    ``[[A + B E Dc C, B E Cc], [Bc (C + D E Dc C), Ac + Bc D E Cc]]``.

    Parameters
    ----------
    plant_a, plant_b, plant_c, plant_d : array_like
        ``(n, n)``, ``(n, m)``, ``(p, n)``, ``(p, m)``.
    ctrl_a, ctrl_b, ctrl_c, ctrl_d : array_like
        ``(nc, nc)``, ``(nc, p)``, ``(m, nc)``, ``(m, p)``; ``nc = 0`` for a static gain.

    Returns
    -------
    numpy.ndarray, shape (n + nc, n + nc)

    Raises
    ------
    ModelError
        If the shapes do not chain.
    NumericalError
        If the loop is algebraic (``I - Dc D`` singular).
    """
    a, b, c, d = (np.atleast_2d(np.asarray(x, dtype=float))
                  for x in (plant_a, plant_b, plant_c, plant_d))
    n, m, p = a.shape[0], b.shape[1], c.shape[0]
    nc = np.asarray(ctrl_a).shape[0] if np.asarray(ctrl_a).size else 0
    ac = np.asarray(ctrl_a, dtype=float).reshape(nc, nc)
    bc = np.asarray(ctrl_b, dtype=float).reshape(nc, p)
    cc = np.asarray(ctrl_c, dtype=float).reshape(m, nc)
    dc = np.asarray(ctrl_d, dtype=float)
    expected = {"plant B": ((n, m), b.shape), "plant C": ((p, n), c.shape),
                "plant D": ((p, m), d.shape), "controller D": ((m, p), dc.shape)}
    for name, (want, got) in expected.items():
        if want != got:
            raise ModelError(f"{name}: must have shape {want} to close the loop, got {got}")
    loop = np.eye(m) - dc @ d
    if np.linalg.cond(loop) > 1e12:
        raise NumericalError(f"feedback: algebraic loop, I - Dc D is singular "
                             f"(condition number {np.linalg.cond(loop):.2e})")
    e = np.linalg.inv(loop)
    return np.block([[a + b @ e @ dc @ c, b @ e @ cc],
                     [bc @ (c + d @ e @ dc @ c), ac + bc @ d @ e @ cc]])


def pole_pairs(eigenvalues, cutoff_rad_s: float) -> np.ndarray:
    """Poles as ``[re, im]`` rows (rad/s, ``im >= 0``), ascending ``|lambda|``.

    Parameters
    ----------
    eigenvalues : array_like of complex
        Eigenvalues of a real matrix (conjugate pairs).
    cutoff_rad_s : float
        Keep every pole with ``|lambda| <= cutoff_rad_s``, and every pole with
        ``re >= 0`` whatever its size.

    Returns
    -------
    numpy.ndarray, shape (k, 2)
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    lam = lam[lam.imag >= 0]  # one of each conjugate pair; real poles once
    keep = (np.abs(lam) <= cutoff_rad_s) | (lam.real >= 0)
    lam = lam[keep]
    lam = lam[np.argsort(np.abs(lam), kind="stable")]
    return np.column_stack([lam.real, lam.imag])


def _stability(eigenvalues) -> tuple[bool, float, int, complex]:
    """(no pole right of the marginal band, largest real part outside the band, poles in
    the band, the pole with that largest real part). Poles in the band count as undamped
    (real part 0), so the flag and the figure always agree."""
    lam = np.asarray(eigenvalues, dtype=complex)
    if not np.all(np.isfinite(lam)):
        raise NumericalError("closed loop: eigenvalues are not finite")
    band = MARGINAL_TOLERANCE * np.abs(lam)
    inside = np.abs(lam.real) <= band
    unstable = np.count_nonzero(lam.real > band)
    outside = lam[~inside]
    if outside.size:
        worst = outside[np.argmax(outside.real)]
        largest = float(worst.real)
    else:
        worst, largest = lam[0], 0.0
    if inside.any() and largest < 0:
        largest = 0.0  # an undamped pole is the slowest
        worst = lam[inside][0]
    return bool(unstable == 0), largest, int(np.count_nonzero(inside)), worst


@dataclass(frozen=True)
class FullLoopCheck:
    """A controller closed around the model it was not designed on.

    Attributes
    ----------
    plant : str
        Which model the loop was closed around.
    n_states : int
        States of that closed loop (plant plus controller).
    stable : bool
        No closed-loop pole lies right of the imaginary axis by more than
        ``MARGINAL_TOLERANCE |lambda|``.
    max_real_part : float
        Largest real part of the closed-loop poles (1/s), poles within the marginal band
        counting as 0 (undamped): ``stable`` exactly when it is not positive.
    worst_pole : tuple of float
        ``(re, im)`` of that pole (rad/s, ``im >= 0``).
    poles : numpy.ndarray, shape (k, 2)
        ``[re, im]`` (rad/s, ``im >= 0``); see :func:`pole_pairs`.
    cutoff_rad_s : float
        ``poles`` covers every pole with ``|lambda|`` up to this.
    n_marginal : int
        Poles within ``MARGINAL_TOLERANCE |lambda|`` of the imaginary axis (undamped
        modes whose sign the eigenvalues cannot resolve; usually untouched by the loop).
    reduced_stable : bool
        The same controller on the reduced (design) model is stable.
    reduced_max_real_part : float
        Largest real part of the reduced loop's poles (1/s).
    reduced_poles : numpy.ndarray, shape (k, 2)
        The reduced loop's poles, every one of them.
    spillover_unstable : bool
        Stable on the reduced model, unstable on this one: spillover into the truncated
        modes destabilises the loop.
    """

    plant: str
    n_states: int
    stable: bool
    max_real_part: float
    worst_pole: tuple
    poles: np.ndarray
    cutoff_rad_s: float
    n_marginal: int
    reduced_stable: bool
    reduced_max_real_part: float
    reduced_poles: np.ndarray
    spillover_unstable: bool

    @property
    def summary(self) -> str:
        """One line: stable or not, the largest real part, and which pole it is."""
        re, im = self.worst_pole
        where = f" (pole {re:.4g} + {im:.4g}i rad/s, {np.hypot(re, im) / (2 * np.pi):.5g} Hz)"
        if self.spillover_unstable:
            verdict = "UNSTABLE by spillover (stable on the reduced model)"
        elif self.stable:
            verdict = "stable"
        else:
            verdict = "UNSTABLE (also on the reduced model)" if not self.reduced_stable \
                else "UNSTABLE"
        marginal = (f"; {self.n_marginal} undamped pole(s) on the imaginary axis within "
                    f"the eigenvalue accuracy" if self.n_marginal else "")
        return (f"loop closed on the {self.plant} ({self.n_states} states): {verdict}, "
                f"largest real part {self.max_real_part:.4g} 1/s{where}{marginal}")

    def reduced_vs_full(self) -> dict:
        """Each oscillatory pole of the reduced loop beside the nearest full-loop pole.

        Returns
        -------
        dict
            ``reduced_frequency_hz``, ``reduced_damping_ratio``, ``full_frequency_hz``,
            ``full_damping_ratio`` (arrays, ascending reduced frequency; ``|lambda| / 2 pi``
            and ``-re / |lambda|``).
        """
        reduced = self.reduced_poles[:, 0] + 1j * self.reduced_poles[:, 1]
        reduced = reduced[oscillatory_indices(reduced)]
        full = self.poles[:, 0] + 1j * self.poles[:, 1]
        nearest = full[[int(np.argmin(np.abs(full - z))) for z in reduced]] if full.size \
            else np.full(reduced.shape, np.nan)
        return {"reduced_frequency_hz": np.abs(reduced) / (2 * np.pi),
                "reduced_damping_ratio": -reduced.real / np.abs(reduced),
                "full_frequency_hz": np.abs(nearest) / (2 * np.pi),
                "full_damping_ratio": -nearest.real / np.abs(nearest)}

    def as_dict(self) -> dict:
        """Plain values for JSON (poles as lists of ``[re, im]``)."""
        return {"plant": self.plant, "n_states": self.n_states, "stable": self.stable,
                "max_real_part": self.max_real_part,
                "worst_pole": list(self.worst_pole), "poles": self.poles.tolist(),
                "cutoff_rad_s": self.cutoff_rad_s, "n_marginal": self.n_marginal,
                "reduced_stable": self.reduced_stable,
                "reduced_max_real_part": self.reduced_max_real_part,
                "reduced_poles": self.reduced_poles.tolist(),
                "spillover_unstable": self.spillover_unstable, "summary": self.summary}


def _check(plant: str, full_loop: np.ndarray, reduced_loop: np.ndarray, reduced,
           cutoff_factor: float) -> FullLoopCheck:
    if not cutoff_factor >= 1:
        raise ModelError(f"cutoff_factor: must be >= 1 (got {cutoff_factor!r})")
    if full_loop.shape[0] > MAX_DENSE_STATES:
        raise ModelError(f"closed loop: {full_loop.shape[0]} states exceed the dense "
                         f"eigenvalue limit of {MAX_DENSE_STATES} (acld.modes.modal)")
    cutoff = cutoff_factor * float(np.abs(reduced.eigenvalues).max())
    lam = np.linalg.eigvals(full_loop)
    lam_r = np.linalg.eigvals(reduced_loop)
    stable, largest, marginal, worst = _stability(lam)
    reduced_stable, reduced_largest, _, _ = _stability(lam_r)
    return FullLoopCheck(plant=plant, n_states=full_loop.shape[0], stable=stable,
                         max_real_part=largest,
                         worst_pole=(float(worst.real), float(abs(worst.imag))),
                         poles=pole_pairs(lam, cutoff),
                         cutoff_rad_s=cutoff, n_marginal=marginal, reduced_stable=reduced_stable,
                         reduced_max_real_part=reduced_largest,
                         reduced_poles=pole_pairs(lam_r, np.inf),
                         spillover_unstable=bool(reduced_stable and not stable))


def _gain(gain, n_voltages: int, n_states: int) -> np.ndarray:
    k = np.atleast_2d(np.asarray(gain, dtype=float))
    if k.shape != (n_voltages, n_states):
        raise ModelError(f"gain: must have shape ({n_voltages}, {n_states}) (voltages x "
                         f"reduced states), got {k.shape}")
    if not np.all(np.isfinite(k)):
        raise ModelError("gain: must be finite")
    return k


def _source_name(reduction) -> str:
    n = reduction.state_space.n_states + 2 * len(reduction.full.rigid_body_names)
    if n == 2 * reduction.full.n_total - reduction.full.first_order.size:
        return full_model_name(reduction.full.structure.viscoelastic)
    if n == 2 * reduction.full.n_physical:
        return "condensed model"
    return f"{n}-state source model"


def check_state_feedback(reduction, gain_v, cutoff_factor: float = CUTOFF_FACTOR
                         ) -> FullLoopCheck:
    """Close ``v = -K modal_filter Y`` around ``reduction.state_space``.

    Parameters
    ----------
    reduction : acld.pipeline.Reduction
        Its ``state_space`` is the plant and ``reduced.modal_filter`` maps that plant's
        state to the reduced states.
    gain_v : array_like, shape (n_voltages, n_reduced_states)
        ``K`` in volts per reduced state unit (as :func:`acld.control.lqr.design_lqr` gives).
    cutoff_factor : float
        Report poles up to this multiple of the highest retained ``|lambda|``.

    Returns
    -------
    FullLoopCheck

    Raises
    ------
    ModelError
        If the reduced model has no modal filter or the shapes do not match.
    """
    plant, reduced = reduction.state_space, reduction.reduced
    mf = reduced.modal_filter
    if mf is not None and plant.basis is not None and mf.shape[1] != plant.n_states:
        mf = plant.full_coordinates(mf)  # a beam with rigid-body modes (acld.model.supports)
    if mf is None or mf.shape != (reduced.n_states, plant.n_states):
        got = None if mf is None else mf.shape
        raise ModelError(f"modal_filter: must map the {plant.n_states} states of "
                         f"Reduction.state_space to the {reduced.n_states} reduced states "
                         f"(got {got})")
    k = _gain(gain_v, reduced.n_voltages, reduced.n_states)
    m = reduced.n_voltages
    none = np.zeros((0, 0))
    full = feedback_matrix(plant.a, plant.b[:, plant.voltage_columns], mf,
                           np.zeros((mf.shape[0], m)), none, np.zeros((0, mf.shape[0])),
                           np.zeros((m, 0)), -k)
    red = reduced.a - reduced.b[:, reduced.voltage_columns] @ k
    what = f"{_source_name(reduction)}, through the modal filter"
    return _check(what, full, red, reduced, cutoff_factor)


def check_output_feedback(reduction, controller, plant=None,
                          cutoff_factor: float = CUTOFF_FACTOR,
                          name: str | None = None) -> FullLoopCheck:
    """Close an output-feedback controller around the full GHM model through its sensors.

    Parameters
    ----------
    reduction : acld.pipeline.Reduction
        The full model is ``reduction.full``; the reduced loop uses ``reduction.reduced``.
    controller : acld.control.lqg.LQGController, acld.control.ppf.PPFController or another
        With ``a, b, c, d`` and ``sensors`` (or ``input_names``): the measured outputs, an
        output name or spec item of both models (:mod:`acld.reduce.outputs`), in SI
        units, in input order; output: the patch voltages (V).
    plant : acld.reduce.models.StateSpaceModel, optional
        Close around this model instead (same inputs and outputs); default
        :func:`acld.reduce.statespace.full_state_space` of ``reduction.full``.
    cutoff_factor : float
        Report poles up to this multiple of the highest retained ``|lambda|``.
    name : str, optional
        What the plant is called in the summary (default: "full GHM model", "full ADF
        model", ... by the layers' models, or "given plant" for a given one).

    Returns
    -------
    FullLoopCheck
    """
    from acld.reduce.outputs import output_key
    from acld.reduce.statespace import full_state_space

    reduced = reduction.reduced
    given = plant is not None
    # The sensors are the controller's inputs, found by name in each model's outputs
    # (one tip output for an LQG, every patch's charge for a PPF law).
    sensors = list(getattr(controller, "sensors", None) or
                   [output_key(n) for n in controller.input_names])
    plant = full_state_space(reduction.full, outputs=sensors) if plant is None else plant
    if plant.n_voltages != controller.c.shape[0]:
        raise ModelError(f"controller: drives {controller.c.shape[0]} voltages but the plant "
                         f"has {plant.n_voltages}")
    row = [plant.output_row(n) for n in sensors]
    red_row = [reduced.output_row(n) for n in sensors]
    ctrl = (controller.a, controller.b, controller.c, controller.d)
    full = feedback_matrix(plant.a, plant.b[:, plant.voltage_columns], plant.c[row],
                           plant.d[row][:, plant.voltage_columns], *ctrl)
    red = feedback_matrix(reduced.a, reduced.b[:, reduced.voltage_columns],
                          reduced.c[red_row], reduced.d[red_row][:, reduced.voltage_columns],
                          *ctrl)
    name = name or ("given plant" if given
                    else full_model_name(reduction.full.structure.viscoelastic))
    what = f"{name}, sensor {', '.join(sensors)}"
    return _check(what, full, red, reduced, cutoff_factor)
