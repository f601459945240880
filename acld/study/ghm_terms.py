"""Fitting ``N`` GHM terms from several starts, and choosing ``N`` (``--terms auto``).

For ``N = 1, 2, ...`` in turn the best of ``count`` least-squares runs is kept; the
starts of ``N`` are deterministic (the poles of a rational fit, :mod:`acld.study.ghm_starts`;
log-spaced over the data band; the fit of ``N - 1`` terms plus one term where it misses
most) and then seeded random draws. ``auto`` stops at the least ``N`` within the
tolerance; a fixed ``N`` fits ``1 .. N`` the same way, so both give one fit.
"""

from __future__ import annotations

import math

import numpy as np

from acld.errors import NumericalError
from acld.study.ghm_problem import ZETA_BOUNDS, GHMProblem
from acld.study.ghm_starts import pole_starts


def _start_rows(problem: GHMProblem, n: int, previous: np.ndarray | None,
                rng: np.random.Generator, count: int) -> list[np.ndarray]:
    """``count`` starting ``(zeta_k, omega_k)`` arrays for ``n`` terms, the deterministic
    ones first; ``previous``: the log parameters of the best fit of ``n - 1`` terms."""
    lo, hi = np.log(problem.omega_band)
    # log-spaced omega_k over the band, once critically damped and once overdamped
    spread = np.exp(lo + (hi - lo) * (np.arange(n) + 0.5) / n)
    starts = [np.column_stack([np.full(n, z), spread]) for z in (1.0, 4.0)]
    # the poles of a rational (AAA) fit: exact for exact GHM data, whatever the seed
    poles = pole_starts(problem.s, problem.g_data, n, ZETA_BOUNDS[1],
                        float(np.exp(problem.term_upper[2])), score=problem.linear_cost)
    if poles is not None and poles.shape[0] == n:
        starts.insert(0, poles)
    if previous is not None:
        # the previous fit plus one term where it misses the data most
        _, terms = problem.unpack(previous)
        worst = np.argmax(np.abs(problem.model(previous) - problem.g_data) / problem.scale)
        new = np.array([[1.0, 2 * np.pi * problem.data.frequency_hz[worst]]])
        starts.insert(0, np.concatenate([terms[:, 1:], new]))
    while len(starts) < count:
        omega = np.sort(np.exp(rng.uniform(lo - 0.5, hi + 0.5, n)))
        zeta = np.exp(rng.uniform(np.log(0.3), np.log(10.0), n))
        starts.append(np.column_stack([zeta, omega]))
    return starts[:count]


def _fit_terms(problem: GHMProblem, n: int, previous: np.ndarray | None, seed: int,
               count: int, bar=None) -> np.ndarray:
    """The best log parameters of ``n`` terms over ``count`` starts (``NumericalError``
    where every start gives a non-finite residual); ``bar`` steps once per start."""
    rng = np.random.default_rng([seed, n])
    best_cost, best = math.inf, None
    for zeta_omega in _start_rows(problem, n, previous, rng, count):
        cost, x = problem.solve(problem.linear_start(zeta_omega))
        if cost < best_cost:
            best_cost, best = cost, x
        if bar is not None:
            bar.update(1, terms=n)
    if best is None:
        raise NumericalError(f"GHM fit of {n} term(s): every one of {count} starts gave a "
                             f"non-finite residual")
    return best


def select_terms(problem: GHMProblem, most: int, tolerance: float | None, seed: int,
                 count: int, bar=None) -> tuple[np.ndarray, tuple, list]:
    """Fit ``1, 2, ...`` terms, each from the last, up to ``most`` or, with a
    ``tolerance``, to the first within it.

    Parameters
    ----------
    problem : acld.study.ghm_problem.GHMProblem
    most : int
        The most terms fitted (all of them where ``tolerance`` is ``None``).
    tolerance : float or None
        Largest relative ``|G*|`` and loss factor error accepted (``--terms auto``).
    seed : int
        Seed of the random starts.
    count : int
        Starts per number of terms.
    bar : acld.io.progress.Progress, optional
        Advanced by one step per start.

    Returns
    -------
    tuple
        ``(x, errors, tried)``: the log parameters of the last fit, its
        :meth:`~acld.study.ghm_problem.GHMProblem.errors` and
        ``(n, max |G*| error, max loss factor error)`` of each number of terms.

    Raises
    ------
    NumericalError
        No fit of up to ``most`` terms reaches ``tolerance``; the message gives the
        errors of each.
    """
    tried, x = [], None
    for n in range(1, most + 1):
        x = _fit_terms(problem, n, x, seed, count, bar)
        errors = problem.errors(x)
        tried.append((n, errors[0], errors[1]))
        if tolerance is not None and max(errors[0], errors[1]) <= tolerance:
            return x, errors, tried
    if tolerance is not None:
        raise NumericalError(_unreached(tolerance, most, tried))
    return x, errors, tried


def _unreached(tolerance: float, most: int, tried: list) -> str:
    best = min(tried, key=lambda t: max(t[1], t[2]))
    listed = ", ".join(f"{n}: {100 * e:.2f}%/{100 * lf:.2f}%" for n, e, lf in tried)
    return (f"--tolerance: no GHM fit of up to {most} terms reaches {100 * tolerance:g}% in "
            f"|G*| and loss factor; best {best[0]} terms with |G*| {100 * best[1]:.2f}% and "
            f"loss factor {100 * best[2]:.2f}% (terms: |G*|/loss factor {listed})")
