"""Stage: control, checked. Frequency responses of the full GHM model and of a controller.

The full model's voltage-to-sensor response ``G(i w)`` is solved from the second-order
pencil ``(K - w^2 M + i w D) X = F_c`` at each frequency (no first-order matrix, no
eigenvectors). The beam's coupling is local (each element's degrees of freedom and its
GHM coordinates touch only its neighbours'), so in reverse Cuthill-McKee order the pencil
is banded: 12 sub- and super-diagonals at 100 elements for any patch layout. One banded
LU (LAPACK ``zgbsv``, partial pivoting, backward stable as a dense LU) per frequency then
costs ``O(n b^2)``; on structure 1 at 100 elements 370 frequencies took 0.10 s against
0.39 s by sparse LU (SuperLU), and the two agree to the pencil's conditioning (8.6e-8
relative, at frequencies within 1e-9 of an undamped axial mode). A pencil whose band
would hold over :data:`MAX_BAND_ENTRIES` entries (a layout that is not a beam's) takes
the sparse LU instead.
"""

from __future__ import annotations

import numpy as np

#: Largest band storage ``(2 kl + ku + 1) n`` of the banded route (complex entries).
MAX_BAND_ENTRIES = 20_000_000


class PencilSolver:
    """Solves ``(K - w^2 M + i w D) X = F`` at many frequencies ``w`` (rad/s).

    Parameters
    ----------
    stiffness, mass, damping : scipy.sparse matrix
        Square, of one size.
    """

    def __init__(self, stiffness, mass, damping):
        import scipy.sparse as sps
        from scipy.sparse.csgraph import reverse_cuthill_mckee

        mats = [sps.csr_matrix(x, dtype=float) for x in (stiffness, mass, damping)]
        pattern = (abs(mats[0]) + abs(mats[1]) + abs(mats[2])).tocsr()
        n = pattern.shape[0]
        self.n = n
        self.perm = np.asarray(reverse_cuthill_mckee(pattern, symmetric_mode=True))
        ordered = pattern[self.perm][:, self.perm].tocoo()
        lower = int(np.max(ordered.row - ordered.col, initial=0))
        upper = int(np.max(ordered.col - ordered.row, initial=0))
        self.bands = (lower, upper)
        self._sparse = mats if (2 * lower + upper + 1) * n > MAX_BAND_ENTRIES else None
        if self._sparse is not None:
            return
        self._band = []
        for x in mats:
            x = x[self.perm][:, self.perm].tocoo()
            # zgbsv's layout: kl rows of fill above the ku + 1 + kl rows of the band.
            ab = np.zeros((2 * lower + upper + 1, n))
            ab[lower + upper + x.row - x.col, x.col] = x.data
            self._band.append(ab)

    def solve(self, omega: float, rhs) -> np.ndarray:
        """``X`` for one frequency; ``inf`` where the pencil is exactly singular there (a
        pole on the grid).

        Parameters
        ----------
        omega : float
            rad/s.
        rhs : numpy.ndarray, shape (n,) or (n, k)

        Returns
        -------
        numpy.ndarray of complex
        """
        w = float(omega)
        rhs = np.asarray(rhs, dtype=complex)
        if self._sparse is not None:
            import scipy.sparse.linalg as spla

            k, m, d = self._sparse
            try:
                return spla.splu((k - w * w * m + 1j * w * d).tocsc()).solve(rhs)
            except RuntimeError:  # SuperLU: "Factor is exactly singular"
                return np.full(rhs.shape, np.inf, dtype=complex)
        from scipy.linalg.lapack import zgbsv

        k, m, d = self._band
        lower, upper = self.bands
        _, _, x, info = zgbsv(lower, upper, k - (w * w) * m + (1j * w) * d, rhs[self.perm])
        if info > 0:
            return np.full(rhs.shape, np.inf, dtype=complex)
        out = np.empty_like(x)
        out[self.perm] = x
        return out


def plant_frequency_response(full, plant, rows, omega, solver=None) -> np.ndarray:
    """Voltage-to-sensor response of the full GHM model (module docstring).

    ``y = C_v X' + C_x X`` with ``C = [C_v, C_x]`` the rows of the first-order model's
    output matrix (state ``[X'; X]``) and ``(K - w^2 M + i w D) X = F_c v``.

    Parameters
    ----------
    full : acld.model.ghm.GHMModel
    plant : acld.reduce.models.StateSpaceModel
        Its first-order model (gives the output rows); one in flexible coordinates (a
        model with rigid-body modes) is evaluated densely instead.
    rows : sequence of int
        Output rows (sensors).
    omega : array_like
        Frequencies (rad/s).
    solver : PencilSolver, optional
        Of ``full``'s pencil, reused across calls (built here when not given).

    Returns
    -------
    numpy.ndarray of complex, shape (n_w, len(rows), n_voltages)
    """
    n = full.n_total
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    if plant.n_states != 2 * n:  # flexible coordinates (rigid-body modes): dense route
        from acld.reduce.statespace import frequency_response

        vc = plant.voltage_columns
        return frequency_response(plant.a, plant.b[:, vc], np.asarray(plant.c)[list(rows)],
                                  np.asarray(plant.d)[list(rows)][:, vc], omega / (2 * np.pi))
    c = np.asarray(plant.c)[list(rows)]
    c_v, c_x = c[:, :n], c[:, n:]
    d = np.asarray(plant.d)[list(rows)][:, plant.voltage_columns]
    f = np.asarray(full.piezo_force, dtype=complex)
    solver = solver or PencilSolver(full.stiffness, full.mass, full.damping)
    out = np.empty((omega.size, len(rows), f.shape[1]), dtype=complex)
    for i, w in enumerate(omega):
        out[i] = (1j * w * c_v + c_x) @ solver.solve(w, f) + d
    return out


def controller_response(controller, omega) -> np.ndarray:
    """``K(i w) = C (i w I - A)^-1 B + D`` of a controller, shape ``(n_w, m, p)``.

    Parameters
    ----------
    controller : object with ``a, b, c, d``
    omega : array_like
        rad/s.

    Returns
    -------
    numpy.ndarray of complex
    """
    from acld.reduce.statespace import frequency_response

    return frequency_response(controller.a, controller.b, controller.c, controller.d,
                              np.asarray(omega, dtype=float) / (2 * np.pi))
