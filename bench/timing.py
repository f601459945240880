"""Small timing helpers shared by the benchmark sections.

Shared machines are noisy: a section records the minimum of its repeats (the least
disturbed run) and their spread (max / min), never a single sample.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def _samples(fn: Callable[[], object], repeat: int, min_time: float) -> list[float]:
    samples = []
    for _ in range(repeat):
        count, start = 0, time.perf_counter()
        while True:
            fn()
            count += 1
            elapsed = time.perf_counter() - start
            if elapsed >= min_time:
                break
        samples.append(elapsed / count)
    return samples


def min_and_spread(fn: Callable[[], object], repeat: int = 5,
                   min_time: float = 0.05) -> tuple[float, float]:
    """``(minimum seconds, max / min)`` of ``repeat`` samples of ``fn()``; each sample
    loops until ``min_time`` has passed."""
    samples = _samples(fn, repeat, min_time)
    return min(samples), max(samples) / min(samples)


def record(results: dict, key: str, fn: Callable[[], object], repeat: int = 5,
           min_time: float = 0.05) -> float:
    """Store ``KEY`` (the minimum, s) and ``KEY_spread`` in ``results``; return the minimum."""
    best, spread = min_and_spread(fn, repeat, min_time)
    results[key] = best
    results[f"{key}_spread"] = spread
    return best


def median_seconds(fn: Callable[[], object], repeat: int = 5, min_time: float = 0.05) -> float:
    """Median wall time of ``fn()`` (kept for sections that compare medians)."""
    return statistics.median(_samples(fn, repeat, min_time))


def interleaved_minimum(fns: dict[str, Callable[[], object]], repeat: int = 7,
                        min_time: float = 0.05) -> dict[str, float]:
    """Minimum wall time of each ``fn()`` over ``repeat`` rounds that take one sample of
    every function in turn: on a shared machine, load that comes and goes then falls on
    all of them alike, and a ratio of two entries compares like with like."""
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(repeat):
        for name, fn in fns.items():
            best[name] = min(best[name], _samples(fn, 1, min_time)[0])
    return best


def paired_cpu_ratio(numerator: Callable[[], object], denominator: Callable[[], object],
                     pairs: int = 60, min_time: float = 0.01) -> float:
    """Median, over ``pairs`` back-to-back pairs of runs, of the CPU time of
    ``numerator()`` over ``denominator()``'s (each run repeats its function until
    about ``min_time`` has passed, the same count for both). A pair shares the machine's
    state of the moment (another session's load, the caches both find), so on a shared
    machine the median ratio is steadier than a ratio of two minima: 8 states, three
    runs, 1.29-1.30 where the minima gave 1.24-1.39."""
    count = 1
    while True:
        start = time.process_time()
        for _ in range(count):
            denominator()
        if time.process_time() - start >= min_time:
            break
        count *= 2
    ratios = []
    for _ in range(pairs):
        start = time.process_time()
        for _ in range(count):
            denominator()
        middle = time.process_time()
        for _ in range(count):
            numerator()
        ratios.append((time.process_time() - middle) / (middle - start))
    return statistics.median(ratios)
