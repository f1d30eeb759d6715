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
    """Compiled bubble point [us per stage] by Newton (the packed mixture has no table), over a
    spread of compositions (after warm-up)."""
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


def over_weir_holdup(column: Column | None = None, charge: Charge | None = None) -> float:
    """A tray holdup [mol] 20 % above the one that fills a tray of ``column`` to its weir lip
    with liquid of the charge's composition (41.4 mol for the defaults, where a tray is charged
    with 30 mol): trays charged with it flow over their weirs from the start, so the startup has
    no liquid front filling them one after the other."""
    from .thermo import vle

    column, charge = column or Column(), charge or Charge()
    v = float(vle.liquid_molar_volume(column.mixture, np.array([charge.composition]))[0])
    return 1.2 * column.trays.weir_height * column.trays.active_area / v


def _startup_case(n_trays: int, tray_holdup: float | None = None) -> tuple[Column, Charge]:
    """``replace(Column(), n_trays=N)`` and the charge whose total grows with the trays' holdup,
    so that the still keeps its 8 680 mol (``tray_holdup`` default: the charge's 30 mol)."""
    from dataclasses import replace

    base, col = Charge(), replace(Column(), n_trays=n_trays)
    hold = base.tray_holdup if tray_holdup is None else tray_holdup
    total = base.total + n_trays * hold - Column().n_trays * base.tray_holdup
    return col, replace(base, tray_holdup=hold, total=total)


def startup_ms_trays(n_trays: int, repeat: int = 3, tray_holdup: float | None = None) -> float:
    """The fig2 startup (0 -> t_p) of a column with ``n_trays`` trays [ms], best of ``repeat``
    after warm-up (:func:`_startup_case`: the still keeps its 8 680 mol; ``tray_holdup``: the
    trays' charge, default the charge's)."""
    col, ch = _startup_case(n_trays, tray_holdup)

    def once():
        simulate_startup(col, ch, Operation())

    once()
    return _best_of(once, repeat) * 1e3


def startup_stats(n_trays: int = Column().n_trays, tray_holdup: float | None = None) -> dict[str, int]:
    """CVODE's counters (:meth:`batchstill.simulation.sundials.Solver.stats`) over the startup
    that :func:`startup_ms_trays` times: steps, right-hand sides, Jacobians, factorisations,
    Newton iterations and failures."""
    from .simulation.engine import Plant, startup_inputs

    col, ch = _startup_case(n_trays, tray_holdup)
    op = Operation()
    plant = Plant(col, ch)
    plant.advance(op.production_start, startup_inputs(col, op), 1.0)
    return plant.integrator.solver.stats()


def per_sample_us(repeat: int = 3) -> float:
    """Production only (900 samples of fig8, PI) per sample [us]: the closed loop's cost per
    control sample, the startup left out."""
    from .scenarios import get_scenario
    from .scenarios.runner import RunContext, builtin_run
    from .simulation.simulator import Simulator, run_closed_loop

    scn = get_scenario("fig8")
    sim = Simulator(scn)
    sim.reset()

    def once():
        m = sim.reset()
        start = sim.true_state()
        ctx = RunContext(scn, m.V_NT - scn.operation.distillate_flow, start["Vy"], start["k_B"], start["Vy"],
                         start["k_B"])
        c, e = builtin_run("pi", ctx)
        run_closed_loop(sim, controller=c, estimator=e, open_loop_reflux=ctx.reflux_bias)

    once()
    return _best_of(once, repeat) / sim.n_samples * 1e6


def sweep_figures(runs: int = 200, workers: int | None = None, repeat: int = 3) -> dict:
    """A ``runs``-run sweep of fig8 (GMC-ASE and PI; efficiency and heat input varied) on
    local processes, end to end (workers' start, runs, tables, summary, figures): runs per second
    in parallel (a run is one startup and one production batch per controller), production
    batches per second (rows of ``runs.parquet``), and the serial time over the parallel one;
    each time the best of ``repeat`` sweeps, parallel and serial alternating (as the other
    figures are best-of: on a shared machine one sweep can meet a busy neighbour), after a
    warm-up sweep of a few runs in this process (as the other figures are timed after
    warm-up: in a new process the first parallel sweep's workers each loaded the compiled
    kernels and matplotlib, which the serial sweeps after it found loaded).

    ``sweep_parallel_ceiling``: the serial time over the CPU time per core of that parallel
    sweep (the command's process and its workers): the speed-up the sweep would reach were
    every core busy all the time.  The speed-up is the ceiling times the cores' use; a ceiling
    below ``workers`` means that the parallel sweep needed more CPU time than the serial one —
    the processes slowed each other down (shared caches and memory bandwidth, or a virtual
    machine's cores shared with its neighbours) or did extra work."""
    import os
    import tempfile
    from pathlib import Path

    from .sweep import load_sweep, run_sweep

    workers = workers or os.cpu_count() or 1
    text = (f'base = "fig8"\nruns = {runs}\nseed = 1\n'
            '[parameters."column.murphree_efficiency"]\ndistribution = "uniform"\nlow = 0.6\nhigh = 0.9\n'
            '[parameters."operation.heat_input"]\ndistribution = "normal"\nmean = 5000.0\nstd = 200.0\n')
    sweeps = {"parallel": [], "serial": []}  # (wall, CPU) [s] of each sweep
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "s.toml"
        f.write_text(text)
        sw = load_sweep(f)
        warm = Path(d) / "warm.toml"
        warm.write_text(text.replace(f"runs = {runs}", "runs = 4"))
        run_sweep(load_sweep(warm), Path(d) / "warm", workers=1)
        for i in range(max(1, repeat)):
            for label, w in (("parallel", workers), ("serial", 1)):
                t0, c0 = time.perf_counter(), _cpu_s()
                run_sweep(sw, Path(d) / f"{label}{i}", workers=w)
                sweeps[label].append((time.perf_counter() - t0, _cpu_s() - c0))
    (parallel, cpu), (serial, _) = min(sweeps["parallel"]), min(sweeps["serial"])
    return {"sweep_runs_per_s": round(runs / parallel, 2),
            "sweep_batches_per_s": round(runs * len(sw.controllers) / parallel, 2),
            "sweep_parallel_speedup": round(serial / parallel, 3),
            "sweep_parallel_ceiling": round(serial / (cpu / workers), 3),
            "sweep_workers": workers}


def _cpu_s() -> float:
    """CPU time [s] of this process and of its finished children (a pool's workers are
    collected when the pool closes)."""
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def first_run_s() -> float:
    """A new process with an empty kernel cache, to the first fig2 result [s] (what a user
    waits after installing)."""
    import os
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        code = ("from batchstill.simulation.engine import simulate_startup; "
                "r = simulate_startup(); assert r.stop_reason is None")
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True)
        return time.perf_counter() - t0


def reproduce_s(repeat: int = 1, workers: int | None = None) -> float:
    """``reproduce_all`` (every scenario and the sensitivity runs, figures, files, report) [s],
    warm, into a temporary directory, on ``workers`` processes (default: every core, as
    ``batchstill reproduce``)."""
    import tempfile

    from .report import reproduce_all

    def once():
        with tempfile.TemporaryDirectory() as d:
            reproduce_all(d, workers=workers)

    return _best_of(once, repeat)


def run_benchmarks(repeat: int = 5, *, full: bool = True) -> dict:
    """``startup_ms`` (fast path, 0 -> t_p, best of ``repeat`` after warm-up),
    ``startup_reference_ms`` (numpy + solve_ivp, same run), their ratio,
    ``bubble_point_us_per_stage``, ``startup_ms_112_trays`` (the same startup with 112 trays)
    and its ratio to ``startup_ms``, both startups' CVODE steps and right-hand sides
    (``startup_steps``, ``startup_rhs_evals``, with ``_112_trays``), their cost per step
    (``us_per_step``, ``us_per_step_112_trays``) and the ratio of their steps
    (``steps_112_over_14``), the same two startups from trays charged over their weirs
    (:func:`over_weir_holdup`: no liquid front; ``startup_ms_over_weir``,
    ``startup_ms_112_trays_over_weir``, their ratio ``trays_112_over_14_over_weir``, their steps
    ``startup_steps_over_weir``, ``startup_steps_112_trays_over_weir``) and the steps the front
    costs a tray at 112 trays (``front_steps_per_tray``); with ``full`` ``closed_loop_ms`` (fig8, GMC-ASE),
    ``closed_loop_pi_ms``, ``per_sample_us`` (production per control sample, PI),
    ``closed_loop_cgmc_ms`` (fig8, cgmc_ase) and its ratio to GMC-ASE, ``reproduce_s`` (every
    core), ``reproduce_serial_s`` (one process) and their ratio ``reproduce_speedup``,
    ``sweep_runs_per_s`` and ``sweep_parallel_speedup`` (a 200-batch fig8 sweep, local),
    ``sweep_parallel_ceiling`` (the serial time over the parallel sweep's CPU time per core) and
    ``first_run_s`` (a new process with an empty kernel cache to the first fig2 result)."""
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
    out.update(_column_height(startup, repeat))
    if full:
        out.update(_closed_loops(repeat))
        reproduce_s(1)  # warm-up: first figures and file writes
        out["reproduce_s"] = round(reproduce_s(1), 3)
        out["reproduce_serial_s"] = round(reproduce_s(1, workers=1), 3)
        out["reproduce_speedup"] = round(out["reproduce_serial_s"] / out["reproduce_s"], 3)
        out.update(sweep_figures())
        out["first_run_s"] = round(first_run_s(), 2)
    return out


def _column_height(startup: float, repeat: int) -> dict:
    """The startup's cost with the column's height (:func:`run_benchmarks`' 112-tray and
    over-weir figures); ``startup`` the 14-tray startup [ms]."""
    ms = {"": round(startup, 3), "_112_trays": round(startup_ms_trays(112, max(1, repeat // 2)), 3)}
    out = {"startup_ms_112_trays": ms["_112_trays"], "trays_112_over_14": round(ms["_112_trays"] / startup, 2)}
    # the ratio is (steps 112 / steps 14) x (cost of a step 112 / 14)
    for key, n in (("", Column().n_trays), ("_112_trays", 112)):
        stats = startup_stats(n)
        out[f"startup_steps{key}"] = stats["steps"]
        out[f"startup_rhs_evals{key}"] = stats["rhs_evals"]
        out[f"us_per_step{key}"] = round(ms[key] * 1e3 / stats["steps"], 2)
    out["steps_112_over_14"] = round(out["startup_steps_112_trays"] / out["startup_steps"], 2)
    # the same two startups from trays charged over their weirs: no liquid front (a diagnostic)
    hold = over_weir_holdup()
    for key, n in (("", Column().n_trays), ("_112_trays", 112)):
        out[f"startup_ms{key}_over_weir"] = round(startup_ms_trays(n, max(1, repeat // 2), hold), 3)
        out[f"startup_steps{key}_over_weir"] = startup_stats(n, hold)["steps"]
    out["trays_112_over_14_over_weir"] = round(out["startup_ms_112_trays_over_weir"]
                                               / out["startup_ms_over_weir"], 2)
    out["front_steps_per_tray"] = round((out["startup_steps_112_trays"] - out["startup_steps_112_trays_over_weir"])
                                        / 112, 1)
    return out


def _closed_loops(repeat: int) -> dict:
    """:func:`run_benchmarks`' closed-loop figures (fig8's batch with each controller)."""
    out = {"closed_loop_ms": round(closed_loop_ms(repeat), 3),
           "closed_loop_pi_ms": round(closed_loop_ms(repeat, "pi"), 3),
           "per_sample_us": round(per_sample_us(repeat), 2),
           "closed_loop_cgmc_ms": round(closed_loop_ms(repeat, "cgmc_ase"), 3)}
    out["cgmc_over_gmc"] = round(out["closed_loop_cgmc_ms"] / out["closed_loop_ms"], 3)
    return out
