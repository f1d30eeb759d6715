"""Many batches: Monte Carlo and grid sweeps of a scenario, on local processes or a Dask cluster.

A sweep file (TOML) names a base scenario, the runs to compare, the parameters to vary and how::

    base = "fig8"                       # a built-in id, or a scenario TOML file (relative to this file)
    controllers = ["gmc_ase", "pi"]     # default: the base scenario's runs
    runs = 200                          # number of runs
    seed = 2026                         # run i draws from numpy's default_rng([seed, i])
    chunk = 10                          # runs per task (default: about 16 tasks per worker)

    [parameters."column.murphree_efficiency"]
    distribution = "uniform"            # uniform: low, high
    low = 0.5
    high = 0.9

    [parameters."operation.heat_input"]
    distribution = "normal"             # normal: mean, std, optional low/high (truncated: redrawn)
    mean = 5000.0
    std = 250.0
    low = 4000.0

    [parameters."column.drum_holdup"]
    distribution = "lognormal"          # lognormal: median, sigma (of the log), optional low/high
    median = 900.0
    sigma = 0.1

    [parameters."charge.composition"]
    distribution = "grid"               # grid: values; run i takes values[i mod len(values)]
    values = [0.25, 0.30, 0.35]

A parameter is named by its key path in the scenario's TOML (``batchstill config fig8``):
``table.key``, ``table.sub.key``, and for a schedule step ``schedule.heat_input[0][1]`` (the
value of the first step).  Every path and distribution is checked before any run starts.

Each run is independent: its parameters come from ``(seed, run index)`` alone, so a run can be
recomputed anywhere; its startup is shared with every other run whose varied parameters leave
the startup unchanged (only schedule, controller, estimator or measurement keys vary).

Results, in the output folder: ``runs.parquet`` (one row per run and controller, keyed by the
columns ``run`` and ``controller``: the parameters, every metric of the run, ``status``
``ok``/``stopped``/``failed``, ``error``, ``wall_s``), ``summary.json`` (per metric and
controller: mean, std, quantiles; the fraction of runs in which each controller beats each
other in ISE and in product on specification), ``sweep.json`` (the sweep as read), figures
(``distributions.png``: each metric's distribution per controller; ``vs_<parameter>.png``:
each metric against that parameter) and ``manifest.json``.  Finished chunks are
kept in ``chunks/`` (each file named by its first and last run): the same command after an
interruption computes only the missing runs, with any number of local workers or on a
cluster, and the final ``runs.parquet`` equals an uninterrupted sweep's (all columns but
``wall_s``).  The same file with a larger ``runs`` extends a finished sweep (only the new runs
are computed), with a smaller one keeps the first runs; any other change is another sweep,
refused in the same folder; so is a folder whose runs were made by other code
(:func:`code_identity`, recorded in ``sweep.json``).
A worker that dies loses only the chunks it had not finished: Dask retries them (three times
at most), the local pool is replaced and they are run again (:data:`LOCAL_RESTARTS`).

The package, by concern: :mod:`.spec` (the file), :mod:`.run` (a run and a chunk), :mod:`.store`
(the folder and resume), :mod:`.execute` (running the chunks), :mod:`.summary` (statistics and
figures); processes and clusters come from :mod:`batchstill.parallel`.
"""

from ..parallel import (MAX_WORKERS, SCHEDULER_HINT, NoWorkersYet, OtherCode, SchedulerRefused, ThreadedWorkers,
                        check_scheduler, check_scheduler_address, check_workers, code_identity)
from .execute import LOCAL_RESTARTS, WorkerLost, run_sweep
from .run import run_chunk, run_one
from .spec import DISTRIBUTIONS, METRICS, Parameter, Sweep, SweepError, load_sweep
from .store import folder_fingerprint, folder_problem, plan_chunks
from .summary import summarize, sweep_figure

__all__ = ["DISTRIBUTIONS", "LOCAL_RESTARTS", "MAX_WORKERS", "METRICS", "SCHEDULER_HINT", "NoWorkersYet", "OtherCode",
           "Parameter", "SchedulerRefused", "Sweep", "SweepError", "ThreadedWorkers", "WorkerLost", "check_scheduler",
           "check_scheduler_address", "check_workers", "code_identity", "folder_fingerprint", "folder_problem",
           "load_sweep", "plan_chunks", "run_chunk", "run_one", "run_sweep", "summarize", "sweep_figure"]
