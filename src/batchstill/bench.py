"""Speed benchmarks (figures and ratios, printed by ``batchstill bench``; never asserted)."""

from __future__ import annotations

import time

import numpy as np

from .column.config import Charge, Column, Operation
from .simulation.engine import simulate_startup


def _best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bubble_point_us_per_stage(n_stages: int = 16, calls: int = 20000) -> float:
    """Compiled bubble point [us per stage], over a spread of compositions (after warm-up)."""
    from .thermo.kernels import bubble_points

    p = Column().mixture.packed()
    x = np.linspace(0.0, 0.894, n_stages)
    T, y, K = np.empty(n_stages), np.empty(n_stages), np.empty(n_stages)
    bubble_points(x, 101325.0, p, T, y, K)
    t0 = time.perf_counter()
    for _ in range(calls):
        bubble_points(x, 101325.0, p, T, y, K)
    return (time.perf_counter() - t0) / calls / n_stages * 1e6


def run_benchmarks(repeat: int = 5) -> dict:
    """``startup_ms`` (fast path, 0 -> t_p, best of ``repeat`` after warm-up),
    ``startup_reference_ms`` (numpy + solve_ivp, same run), their ratio, and
    ``bubble_point_us_per_stage``."""
    col, ch, op = Column(), Charge(), Operation()

    def fast():
        simulate_startup(col, ch, op, integrator="cvode")

    def ref():
        simulate_startup(col, ch, op, integrator="scipy")

    fast()  # warm-up (compilation / cache load)
    startup = _best_of(fast, repeat) * 1e3
    reference = _best_of(ref, max(1, repeat // 2)) * 1e3
    return {
        "startup_ms": round(startup, 3),
        "startup_reference_ms": round(reference, 3),
        "reference_over_fast": round(reference / startup, 2),
        "bubble_point_us_per_stage": round(bubble_point_us_per_stage(), 4),
        "repeat": repeat,
    }
