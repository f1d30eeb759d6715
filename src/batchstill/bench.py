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


def closed_loop_ms(repeat: int = 5, run: str = "gmc_ase") -> float:
    """One fig8 batch of ``run`` (startup and production, metrics, no figure) [ms], best of
    ``repeat`` after warm-up (fig8's conditions, so that every run is timed on the same
    900 samples)."""
    from dataclasses import replace

    from .scenarios import get_scenario
    from .scenarios.runner import run_scenario

    scn = replace(get_scenario("fig8"), controllers=(run,))
    run_scenario(scn, figures=False)
    return _best_of(lambda: run_scenario(scn, figures=False), repeat) * 1e3


def reproduce_s(repeat: int = 1) -> float:
    """``reproduce_all`` (every scenario and the sensitivity runs, figures, files, report) [s],
    warm, into a temporary directory."""
    import tempfile

    from .report import reproduce_all

    def once():
        with tempfile.TemporaryDirectory() as d:
            reproduce_all(d)

    return _best_of(once, repeat)


def run_benchmarks(repeat: int = 5, *, full: bool = True) -> dict:
    """``startup_ms`` (fast path, 0 -> t_p, best of ``repeat`` after warm-up),
    ``startup_reference_ms`` (numpy + solve_ivp, same run), their ratio,
    ``bubble_point_us_per_stage``, and with ``full`` ``closed_loop_ms`` (fig8, GMC-ASE),
    ``closed_loop_cgmc_ms`` (fig8, cgmc_ase), their ratio and ``reproduce_s``."""
    col, ch, op = Column(), Charge(), Operation()

    def fast():
        simulate_startup(col, ch, op, integrator="cvode")

    def ref():
        simulate_startup(col, ch, op, integrator="scipy")

    fast()  # warm-up (compilation / cache load)
    startup = _best_of(fast, repeat) * 1e3
    reference = _best_of(ref, max(1, repeat // 2)) * 1e3
    out = {
        "startup_ms": round(startup, 3),
        "startup_reference_ms": round(reference, 3),
        "reference_over_fast": round(reference / startup, 2),
        "bubble_point_us_per_stage": round(bubble_point_us_per_stage(), 4),
        "repeat": repeat,
    }
    if full:
        out["closed_loop_ms"] = round(closed_loop_ms(repeat), 3)
        out["closed_loop_cgmc_ms"] = round(closed_loop_ms(repeat, "cgmc_ase"), 3)
        out["cgmc_over_gmc"] = round(out["closed_loop_cgmc_ms"] / out["closed_loop_ms"], 3)
        reproduce_s(1)  # warm-up: first figures and file writes
        out["reproduce_s"] = round(reproduce_s(1), 3)
    return out
