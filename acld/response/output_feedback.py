"""Stage: simulate. Time responses of an output-feedback controller closed on a
first-order plant (``acld control --plot``: the full GHM model the law was verified on).

Plant ``x' = A x + B_v v + b_f f``, ``y = C x + D_v v + d_f f`` (``y`` the rows of the
sensors, ``f`` the tip force); controller ``xc' = Ac xc + Bc y``, ``v = Cc xc + Dc y``
(positive feedback, :mod:`acld.control.closedloop`). With ``E = (I - Dc D_v)^-1`` the
voltages are ``v = E (Dc C x + Cc xc + Dc d_f f)``, and the loop on ``[x; xc]`` is
:func:`acld.control.closedloop.feedback_matrix` driven by ``f`` through
``[b_f + B_v E Dc d_f; Bc (d_f + D_v E Dc d_f)]``. The responses are exact at the samples
(zero-order hold on ``f``, :func:`acld.response.simulate.zoh`, after balancing), as the
reduced model's are.

The release starts from the static deflection under the tip load with the controller off
and its state zero (as :func:`acld.response.simulate.free_vibration` does on the reduced
model); the tip load is a step applied at ``t = 0`` to the beam at rest.
"""

from __future__ import annotations

import numpy as np

from acld.errors import ModelError
from acld.response.simulate import Response, zoh

TIP = "tip_displacement"


def _loop_matrices(plant, controller, rows):
    """``(A, b_f, C_out, d_out)`` of the loop; the outputs are ``[tip; voltages]``."""
    from acld.control.closedloop import feedback_matrix

    vc, fc = plant.voltage_columns, plant.disturbance_column
    a, b_v, b_f = plant.a, plant.b[:, vc], plant.b[:, fc]
    c_s, d_sv, d_sf = plant.c[rows], plant.d[rows][:, vc], plant.d[rows][:, fc]
    ac, bc, cc, dc = (np.atleast_2d(np.asarray(x, dtype=float))
                      for x in (controller.a, controller.b, controller.c, controller.d))
    nc = controller.a.shape[0] if np.size(controller.a) else 0
    ac, bc, cc = ac.reshape(nc, nc), bc.reshape(nc, len(rows)), cc.reshape(-1, nc)
    a_cl = feedback_matrix(a, b_v, c_s, d_sv, ac, bc, cc, dc)
    e = np.linalg.inv(np.eye(dc.shape[0]) - dc @ d_sv)
    b_cl = np.concatenate([b_f + b_v @ e @ dc @ d_sf, bc @ (d_sf + d_sv @ e @ dc @ d_sf)])
    c_volt = np.hstack([e @ dc @ c_s, e @ cc])
    d_volt = e @ dc @ d_sf
    tip = plant.output_row(TIP)
    c_tip = np.concatenate([plant.c[tip], np.zeros(nc)]) + plant.d[tip, vc] @ c_volt
    d_tip = plant.d[tip, fc] + plant.d[tip, vc] @ d_volt
    return a_cl, b_cl, np.vstack([c_tip, c_volt]), np.concatenate([[d_tip], d_volt])


def _run(a, b, c, d, x0, force, dt, n_voltages) -> Response:
    # The state mixes m, m/s and GHM coordinates (condition number of A about 1e21 on
    # structure 1): a diagonal similarity (LAPACK's balancing) first makes the step's
    # exponential agree with one exponential over the whole span to 1e-13, against 1e-7
    # unbalanced.
    from scipy.linalg import matrix_balance

    _, (scale, _) = matrix_balance(a, permute=False, separate=True)
    a = a / scale[:, None] * scale[None, :]
    b, c, x0 = b / scale, c * scale[None, :], x0 / scale
    ad, bd = zoh(a, b[:, None], dt)
    x = x0.copy()
    out = np.empty((force.size, c.shape[0]))
    for k in range(force.size):
        out[k] = c @ x + d * force[k]
        x = ad @ x + bd[:, 0] * force[k]
    volts = out[:, 1:] if c.shape[0] > 1 else np.zeros((force.size, n_voltages))
    return Response(time_s=np.arange(force.size) * dt, states=np.empty((force.size, 0)),
                    tip_displacement_m=out[:, 0], tip_velocity_m_s=np.gradient(out[:, 0], dt),
                    voltages_v=volts, disturbance_n=force)


def tip_force_for_deflection(plant, displacement_m: float) -> float:
    """The static tip force (N) that deflects the plant's tip by ``displacement_m``.

    Parameters
    ----------
    plant : acld.reduce.models.StateSpaceModel
        With a ``tip_displacement`` output.
    displacement_m : float

    Returns
    -------
    float
    """
    x = -np.linalg.solve(plant.a, plant.b[:, plant.disturbance_column])
    row = plant.output_row(TIP)
    tip = plant.c[row] @ x + plant.d[row, plant.disturbance_column]
    if not (np.isfinite(tip) and abs(tip) > 1e-300):
        raise ModelError(f"release: the tip load does not deflect the tip (compliance "
                         f"{float(tip):g} m/N)")
    return float(displacement_m / tip)


def loop_responses(plant, controller, sensors, tip_force_n: float, duration: float,
                   dt: float = 1e-4) -> dict:
    """The release and the tip-load step, open and closed loop, on ``plant``.

    Parameters
    ----------
    plant : acld.reduce.models.StateSpaceModel
        First-order plant with the outputs ``tip_displacement`` and ``sensors``; inputs
        the patch voltages, then the tip force.
    controller : object with ``a, b, c, d``
        ``v = K y`` in SI units (the laws of :mod:`acld.control.laws`).
    sensors : sequence of str
        The controller's inputs in order: output keys of ``plant``.
    tip_force_n : float
        The static tip load (N), released or applied at ``t = 0``.
    duration, dt : float
        Length and sample period (s).

    Returns
    -------
    dict
        ``release_open``, ``release_closed``, ``load_open``, ``load_closed``:
        :class:`acld.response.simulate.Response` (states not kept: ``states`` has no
        columns; ``tip_velocity_m_s`` is the displacement's numerical derivative).
    """
    if not (dt > 0 and np.isfinite(dt)):
        raise ModelError(f"dt: must be positive, got {dt!r}")
    if not (duration > dt and np.isfinite(duration)):
        raise ModelError(f"duration: must exceed dt ({dt:g} s), got {duration!r}")
    n = int(round(duration / dt)) + 1
    rows = [plant.output_row(s) for s in sensors]
    m = plant.n_voltages
    a_cl, b_cl, c_cl, d_cl = _loop_matrices(plant, controller, rows)
    tip = plant.output_row(TIP)
    fc = plant.disturbance_column
    c_open, d_open = plant.c[tip][None, :], np.array([plant.d[tip, fc]])
    static = -np.linalg.solve(plant.a, plant.b[:, fc]) * tip_force_n
    at_rest, held = np.zeros(a_cl.shape[0]), np.zeros(a_cl.shape[0])
    held[:plant.n_states] = static
    released, loaded = np.zeros(n), np.full(n, float(tip_force_n))
    b_f = plant.b[:, fc]
    return {
        "release_open": _run(plant.a, b_f, c_open, d_open, static, released, dt, m),
        "release_closed": _run(a_cl, b_cl, c_cl, d_cl, held, released, dt, m),
        "load_open": _run(plant.a, b_f, c_open, d_open, np.zeros(plant.n_states), loaded,
                          dt, m),
        "load_closed": _run(a_cl, b_cl, c_cl, d_cl, at_rest, loaded, dt, m),
    }
