"""Stage: control laws, one registry (``acld control --law NAME``).

Each law is one entry of :data:`LAWS`: a design function ``design(reduction, sensors,
options) -> controller`` and the defaults the command line shows. Every controller is
output feedback in SI units::

    xc' = A xc + B y,   v = C xc + D y

``y`` the sensors (m, m/s, C, ...), ``v`` the patch voltages (V), with ``sensors`` (the
outputs it reads, found by name in a model, in input order), names and units.
Adding a law is one entry here (its design function may live in its own module).

lqg
    :func:`acld.control.lqg.design_lqg`: Kalman filter plus LQR with the robust default
    (roll-off filter, residual modes in the estimator).
hinf
    :func:`acld.control.hinf.design_hinf`: H-infinity, robust to the truncation error
    measured on the full model (small gain).
ppf
    ``acld.control.ppf.design_ppf`` (positive position feedback from each patch's charge),
    when that module is installed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from acld.errors import ModelError

#: Format tag of a controller file of a law other than ``lqg`` (whose files keep
#: ``acld.control.lqg.FORMAT``).
FORMAT = "acld-controller"
FORMAT_VERSION = 1
#: Residual modes the lqg law estimates above the regulated ones by default.
DEFAULT_RESIDUAL_MODES = 4


@dataclass(frozen=True)
class Law:
    """One control law of the registry.

    Attributes
    ----------
    name : str
    summary : str
        One line for ``--help``.
    design : callable
        ``design(reduction, sensors, options) -> controller``; ``options`` a dict of the
        law's settings (those not given are the law's defaults).
    default_sensors : tuple of str
    extra_modes_option : str or None
        The option that counts the modes the design model carries beyond ``--modes``
        (the lqg law's ``residual_modes``); ``None``: none.
    """

    name: str
    summary: str
    design: Callable
    default_sensors: tuple
    extra_modes_option: str | None = None

    def extra_modes(self, options: dict) -> int:
        """Modes the design model carries beyond ``--modes``.

        Parameters
        ----------
        options : dict
            The law's settings.

        Returns
        -------
        int
        """
        if self.extra_modes_option is None:
            return 0
        return int(options.get(self.extra_modes_option, 0))


def _lqg(reduction, sensors, options):
    from acld.control.lqg import DEFAULT_PROCESS_NOISE, ROLLOFF_FACTOR, design_lqg

    regulated = reduction.reduced.n_modes - options.get("residual_modes", 0)
    return design_lqg(reduction.reduced, options["q"], options["r"], sensor=sensors,
                      sensor_noise=options.get("sensor_noise"),
                      process_noise=options.get("process_noise", DEFAULT_PROCESS_NOISE),
                      method=options.get("method", "auto"),
                      rolloff=options.get("rolloff", ROLLOFF_FACTOR),
                      regulated_modes=regulated)


def _hinf(reduction, sensors, options):
    from acld.control.hinf import design_hinf

    return design_hinf(reduction, sensors)


def _ppf(reduction, sensors, options):
    try:
        from acld.control.ppf import design_ppf
    except ImportError:
        raise ModelError("--law ppf: not available in this build (acld.control.ppf is "
                         "missing)") from None
    return design_ppf(reduction, target_modes=options.get("target_modes", (1,)),
                      sensors=sensors)


#: The control laws: name -> :class:`Law`.
LAWS = {
    "lqg": Law("lqg", "Kalman filter + LQR, roll-off and residual modes (robust default)",
               _lqg, ("tip_velocity",),
               extra_modes_option="residual_modes"),
    "hinf": Law("hinf", "H-infinity, robust to the measured truncation error (small gain)",
                _hinf, ("tip_velocity",)),
    "ppf": Law("ppf", "positive position feedback from each patch's charge",
               _ppf, ("charge",)),
}


def design(law: str, reduction, sensors, options: dict):
    """Design a controller with the law named ``law``.

    Parameters
    ----------
    law : str
        A key of :data:`LAWS`.
    reduction : acld.pipeline.Reduction
        The design model is ``reduction.reduced``.
    sensors : sequence of str
        The measured outputs.
    options : dict
        The law's settings.

    Returns
    -------
    object
        The controller (``a, b, c, d``, ``sensors``, ``law``).
    """
    from acld.checks import one_of

    return LAWS[one_of("law", law, LAWS)].design(reduction, tuple(sensors), options)


def _units(controller) -> tuple:
    if hasattr(controller, "input_units"):
        return tuple(controller.input_units)
    from acld.control.lqg import UNITS

    return tuple(UNITS.get(s, "SI") for s in controller.sensors)


def save_controller(controller, path):
    """Write any law's controller to ``path`` (``.npz``) atomically.

    An LQG controller of one tip sensor keeps its own format
    (:func:`acld.io.controller.save_controller`, what ``acld lqg`` reads back); the
    others, an LQG of any other sensors included, are :data:`FORMAT`: arrays ``A, B, C, D`` and ``metadata`` (JSON: the
    law, the equations, sensors, input and output names and units, state names, the
    law's figures and the reduced model's metadata).

    Parameters
    ----------
    controller : object
    path : str or pathlib.Path

    Returns
    -------
    pathlib.Path
    """
    from acld.io.files import check_output_path, dumps_json, write_atomic

    from acld.control.lqg import SENSORS

    if controller.law == "lqg" and controller.sensor in SENSORS:
        from acld.io.controller import save_controller as save_lqg

        return save_lqg(controller, path)
    path = check_output_path(path, "output", (".npz",))
    meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "law": controller.law,
            "equations": "xc' = A xc + B y, v = C xc + D y",
            "sensors": list(controller.sensors),
            "input_names": list(controller.input_names), "input_units": list(_units(controller)),
            "output_names": list(controller.output_names),
            "output_units": list(getattr(controller, "output_units",
                                         ("V",) * controller.c.shape[0])),
            "state_names": list(controller.state_names),
            "details": controller.details() if hasattr(controller, "details") else {},
            "model": getattr(controller, "metadata", {})}
    arrays = dict(A=controller.a, B=controller.b, C=controller.c, D=controller.d,
                  metadata=np.array(dumps_json(meta)))
    return write_atomic(path, lambda f: np.savez(f, **arrays))


@dataclass(frozen=True)
class ControllerFile:
    """A controller read back from a file of any law.

    Attributes
    ----------
    a, b, c, d : numpy.ndarray
    law : str
    sensors : tuple of str
    metadata : dict
        The file's metadata.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    law: str
    sensors: tuple
    metadata: dict


def load_controller(path) -> ControllerFile:
    """Read a controller file of any law (``acld control --output``).

    The one reader is :func:`acld.io.controller.load_any_controller` (its checks).

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    ControllerFile

    Raises
    ------
    acld.errors.ControllerFileError
        If the file is missing, unreadable or not a controller of consistent shapes.
    """
    from acld.io.controller import load_any_controller

    return load_any_controller(path)
