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
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import re
import sys
import threading
import time
import tomllib
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .validation import is_finite, is_integer

DISTRIBUTIONS = ("uniform", "normal", "lognormal", "grid")
#: Metrics of each (run, controller) row, in order (see batchstill.metrics.run_metrics).
METRICS = ("ise", "iae", "max_abs_error", "reflux_total_variation", "time_at_reflux_bound_min",
           "time_at_total_reflux_min", "reflux_min", "reflux_max", "drum_holdup_range_pct", "drum_at_minimum_min",
           "distillate_mol", "distillate_purity", "distillate_on_spec_mol", "energy_used_kJ", "x_D_end",
           "controller_fallbacks", "conservation_total_rel_error", "conservation_ethanol_rel_error")
_PATH = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\.[A-Za-z_][A-Za-z0-9_]*)*)((?:\[\d+\])*)$")


class SweepError(ValueError):
    """A sweep file that cannot run, with every problem (one per line)."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("\n".join(problems))


@dataclass(frozen=True)
class Parameter:
    """One varied parameter: its key path and distribution."""

    path: str
    distribution: str
    args: dict = field(default_factory=dict, compare=False, hash=False)

    @property
    def integer(self) -> bool:
        """An integer parameter (a grid of integers, the only way load_sweep lets one vary)."""
        return self.distribution == "grid" and all(isinstance(v, int) for v in self.args["values"])

    def draw(self, rng: np.random.Generator, run: int) -> float | int:
        a = self.args
        if self.distribution == "grid":  # as read: integers for an integer parameter, else floats
            return a["values"][run % len(a["values"])]
        low, high = a.get("low", -math.inf), a.get("high", math.inf)
        # bounds truncate: redraw (reproducible: the stream is the run's).  load_sweep refuses
        # bounds holding less than MIN_MASS of the distribution, so that 100 000 tries fail
        # with a probability below e^-100.
        for _ in range(100_000):
            if self.distribution == "uniform":
                v = rng.uniform(a["low"], a["high"])
            elif self.distribution == "normal":
                v = rng.normal(a["mean"], a["std"])
            else:
                v = float(np.exp(rng.normal(math.log(a["median"]), a["sigma"])))
            if low <= v <= high:
                return float(v)
        raise ValueError(f"parameters.{self.path}: no draw within [{low}, {high}] in 100 000 tries")


#: The least share of a normal or lognormal distribution that its bounds may hold.
MIN_MASS = 1e-3


def _mass_within(distribution: str, args: dict) -> float:
    """The share of a normal or lognormal distribution inside its bounds ``low``, ``high``."""
    low, high = args.get("low", -math.inf), args.get("high", math.inf)
    if distribution == "lognormal":
        mu, sd = math.log(args["median"]), args["sigma"]
        low = math.log(low) if low > 0 else -math.inf
        high = math.log(high) if high > 0 else -math.inf
    else:
        mu, sd = args["mean"], args["std"]
    if sd == 0.0:
        return 1.0 if low <= mu <= high else 0.0

    def cdf(v: float) -> float:
        return 0.5 * math.erfc(-(v - mu) / (sd * math.sqrt(2.0)))

    return cdf(high) - cdf(low)


@dataclass(frozen=True)
class Sweep:
    """A sweep as read from its file (see the module docstring)."""

    base: str
    base_toml: dict = field(compare=False, hash=False, repr=False)
    controllers: tuple[str, ...]
    parameters: tuple[Parameter, ...]
    runs: int
    seed: int
    chunk: int | None = None
    source: str = ""

    def draw(self, run: int) -> dict[str, float | int]:
        """The parameters of run ``run`` (from ``(seed, run)`` alone)."""
        rng = np.random.default_rng([self.seed, run])
        return {p.path: p.draw(rng, run) for p in self.parameters}

    def as_dict(self) -> dict:
        return {"base": self.base, "controllers": list(self.controllers), "runs": self.runs, "seed": self.seed,
                "parameters": {p.path: {"distribution": p.distribution, **p.args} for p in self.parameters}}

    def matches(self, fingerprint) -> bool:
        """Whether a folder's ``sweep.json`` fingerprint is this sweep's (its runs reusable)."""
        return fingerprint in (self.fingerprint(), self.fingerprint(with_runs=True))

    def fingerprint(self, *, with_runs: bool = False) -> str:
        """What a finished run must match to be reused on resume: everything but the number
        of runs (run i depends on (seed, i) alone, so a sweep can be extended or cut);
        ``with_runs``: the fingerprint that also held it (folders of batchstill <= 0.1.x)."""
        doc = {**self.as_dict(), "base_toml": self.base_toml}
        if not with_runs:
            doc.pop("runs")
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------------------
# reading
# ------------------------------------------------------------------------------------------

def _get(doc, path: str):
    m = _PATH.match(path)
    if not m:
        raise KeyError(f"{path!r} is not a key path such as column.murphree_efficiency or schedule.heat_input[0][1]")
    keys = [m.group(1)] + [k for k in m.group(2).split(".") if k] + [int(i) for i in re.findall(r"\[(\d+)\]", m.group(3))]
    node = doc
    for k in keys:
        try:
            node = node[k]
        except (KeyError, IndexError, TypeError):
            raise KeyError(f"{path!r}: the base scenario has no key {k!r} there") from None
    return keys, node


def set_path(doc: dict, path: str, value) -> None:
    keys, _ = _get(doc, path)
    node = doc
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value


def load_sweep(path) -> Sweep:
    """Read and check a sweep file; raises :class:`SweepError` listing every problem."""
    from .configfile import ConfigError, load_scenario, scenario_from_dict, scenario_to_toml
    from .scenarios import CONTROLLERS, SCENARIOS

    p = Path(path)
    if not p.is_file():
        raise SweepError([f"{p}: {'is a directory, not a file' if p.is_dir() else 'no such file'}"])
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise SweepError([f"{p}: malformed TOML: {err}"]) from None
    except RecursionError:
        raise SweepError([f"{p}: nested too deeply"]) from None
    problems: list[str] = []
    allowed = {"base", "controllers", "runs", "seed", "chunk", "parameters"}
    for k in data:
        if k not in allowed:
            problems.append(f"{p}: {k}: unknown key (allowed: {', '.join(sorted(allowed))})")
    base = data.get("base")
    scn = None
    if not isinstance(base, str) or not base:
        problems.append(f"{p}: base = {base!r} must name a built-in scenario or a scenario TOML file")
    elif base in SCENARIOS:
        scn = SCENARIOS[base]
    else:
        f = (p.parent / base) if not Path(base).is_absolute() else Path(base)
        if not f.is_file():
            problems.append(f"{p}: base = {base!r} is neither a built-in scenario ({', '.join(SCENARIOS)}) nor a file")
        else:
            try:
                scn = load_scenario(f)
            except ConfigError as err:
                problems += [f"{p}: base: {line}" for line in str(err).splitlines()]
    startup_base = scn is not None and scn.kind == "startup"
    if startup_base:
        problems.append(f"{p}: base = {base!r} is a startup scenario; a sweep compares production runs")
        scn = None
    runs = data.get("runs", 100)
    if isinstance(runs, bool) or not isinstance(runs, int) or not 1 <= runs <= 1_000_000:
        problems.append(f"{p}: runs = {runs!r} must be an integer in [1, 1000000]")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        problems.append(f"{p}: seed = {seed!r} must be a non-negative integer")
    chunk = data.get("chunk")
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or not 1 <= chunk <= 10_000):
        problems.append(f"{p}: chunk = {chunk!r} must be an integer in [1, 10000]")
    controllers = data.get("controllers", list(scn.controllers) if scn is not None else [])
    allowed_runs = CONTROLLERS if scn is None or scn.kind == "control" else ("open_loop",)
    if startup_base and "controllers" not in data:
        controllers = []  # nothing to say: the base's problem is said
    elif not isinstance(controllers, list) or not controllers or not all(isinstance(c, str) for c in controllers):
        problems.append(f"{p}: controllers = {controllers!r} must be a non-empty array of names")
        controllers = []
    for c in controllers:
        if c not in allowed_runs:
            problems.append(f"{p}: controllers: unknown controller {c!r} (allowed: {', '.join(allowed_runs)})")
    if len(set(controllers)) != len(controllers):
        problems.append(f"{p}: controllers = {controllers!r} lists a controller twice")
    base_toml = tomllib.loads(scenario_to_toml(scn)) if scn is not None else {}
    params = []
    table = data.get("parameters", {})
    if not isinstance(table, dict):
        problems.append(f"{p}: parameters must be a table of [parameters.\"key.path\"] tables")
        table = {}
    for path_, spec in table.items():
        where = f"{p}: parameters.\"{path_}\""
        if not isinstance(spec, dict):
            problems.append(f"{where} must be a table with a distribution")
            continue
        if scn is not None:
            try:
                _, current = _get(base_toml, path_)
            except KeyError as err:
                problems.append(f"{where}: unknown parameter path: {err.args[0]}")
                continue
            if isinstance(current, dict):
                problems.append(f"{where}: {path_} is a table, not a number; name one of its keys "
                                f"({', '.join(f'{path_}.{k}' for k in current)})")
                continue
            if isinstance(current, list):
                problems.append(f"{where}: {path_} is an array, not a number; name an element "
                                f"(such as {path_}[0]{'[1]' if current and isinstance(current[0], list) else ''})"
                                if current else f"{where}: {path_} is an empty array in the base; nothing to vary")
                continue
            if not is_finite(current):
                problems.append(f"{where}: the base value {current!r} is not a number; only numbers can vary")
                continue
        # an integer parameter (column.n_trays, measurement.noise.seed) takes a grid of integers
        integer = scn is not None and isinstance(current, int)
        dist = spec.get("distribution")
        need = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("median", "sigma"),
                "grid": ("values",)}.get(dist) if isinstance(dist, str) else None
        if need is None:
            problems.append(f"{where}: distribution = {dist!r} is not one of {DISTRIBUTIONS}")
            continue
        if integer and dist != "grid":
            problems.append(f"{where}: {path_} is an integer (the base has {current}); vary it with "
                            f"distribution = \"grid\" and integer values")
            continue
        if dist == "grid" and {"low", "high"} & set(spec):  # they bound a draw; a grid's values are as given
            problems.append(f"{where}: a grid takes its values only (low, high bound a drawn distribution)")
        extra = set(spec) - set(need) - {"distribution", "low", "high"}
        if extra:
            problems.append(f"{where}: unknown key(s) {', '.join(sorted(extra))} for a {dist} distribution")
        args = {}
        ok = True
        for k in need + tuple(k for k in ("low", "high") if k in spec and k not in need):
            v = spec.get(k)
            if k == "values":
                if not (isinstance(v, list) and v and all(is_finite(x) for x in v)):
                    problems.append(f"{where}: values = {v!r} must be a non-empty array of numbers")
                    ok = False
                elif integer and not all(isinstance(x, int) for x in v):
                    problems.append(f"{where}: values = {v!r} must be integers: {path_} is an integer")
                    ok = False
                else:
                    args[k] = list(v) if integer else [float(x) for x in v]
                continue
            if not is_finite(v):
                problems.append(f"{where}: {k} = {v!r} must be a finite number")
                ok = False
                continue
            args[k] = float(v)
        if not ok:
            continue
        if dist == "normal" and args["std"] < 0:
            problems.append(f"{where}: std = {args['std']} must not be negative")
            ok = False
        if dist == "lognormal" and (args["sigma"] < 0 or args["median"] <= 0):
            problems.append(f"{where}: lognormal needs median > 0 and sigma >= 0 (got {args['median']}, {args['sigma']})")
            ok = False
        if "low" in args and "high" in args and not args["low"] <= args["high"]:
            problems.append(f"{where}: the bounds are reversed: low = {args['low']} > high = {args['high']}")
        elif ok and dist in ("normal", "lognormal") and ("low" in args or "high" in args):
            mass = _mass_within(dist, args)
            if not mass >= MIN_MASS:
                bounds = f"[{args.get('low', -math.inf)}, {args.get('high', math.inf)}]"
                centre = "mean" if dist == "normal" else "median"
                problems.append(f"{where}: the bounds {bounds} hold {mass:.2g} of the {dist} distribution (draws "
                                f"outside are redrawn; at least {MIN_MASS:g} is needed): widen them or move the "
                                f"{centre}")
        params.append(Parameter(path_, dist, args))
    # every parameter's extreme values must give a valid scenario (checked on the base)
    if scn is not None and not problems:
        for prm in params:
            a = prm.args
            probes = a["values"] if prm.distribution == "grid" else [v for v in (a.get("low"), a.get("high"),
                                                                                  a.get("mean"), a.get("median")) if v is not None]
            for v in probes:
                doc = json.loads(json.dumps(base_toml))
                set_path(doc, prm.path, v)
                try:
                    scenario_from_dict(doc, source=f"parameters.\"{prm.path}\" = {v}")
                except ConfigError as err:
                    problems.append(f"{p}: {str(err).splitlines()[0]}")
                    break
    if problems:
        raise SweepError(problems)
    return Sweep(base=base, base_toml=base_toml, controllers=tuple(controllers), parameters=tuple(params),
                 runs=runs, seed=seed, chunk=chunk, source=str(p))


# ------------------------------------------------------------------------------------------
# running one chunk (in any process)
# ------------------------------------------------------------------------------------------

_STARTUPS: dict = {}
_STARTUPS_LOCK = threading.Lock()


def _limit_threads() -> None:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, "1")


#: glibc's ``mallopt`` parameter for the mmap threshold, and the value it grows to by itself
#: on 64-bit Linux (``DEFAULT_MMAP_THRESHOLD_MAX``).
_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX = -3, 32 * 1024 * 1024


@functools.cache
def _restore_mmap_threshold() -> bool:
    """Let large arrays come from the heap again where the process's environment pinned
    glibc's mmap threshold: Dask's nanny starts its workers with ``MALLOC_TRIM_THRESHOLD_``
    set, and setting it turns off glibc's dynamic mmap threshold, so that every array above
    128 KiB is mapped and unmapped (page faults at each use): a fig8 run then took 33-36 ms
    instead of 27-28.  The mmap threshold is set to the value glibc's dynamic threshold
    reaches by itself (the trim threshold, which returns memory to the system, is kept).  Left
    alone: a process whose environment sets ``MALLOC_MMAP_THRESHOLD_`` itself (a deliberate
    choice), or sets neither, and other C libraries.  Once a process; True if it acted."""
    if not (sys.platform.startswith("linux") and "MALLOC_TRIM_THRESHOLD_" in os.environ
            and "MALLOC_MMAP_THRESHOLD_" not in os.environ):
        return False
    import ctypes
    import platform

    if platform.libc_ver()[0] != "glibc":
        return False
    try:
        return bool(ctypes.CDLL(None).mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX))
    except (OSError, AttributeError):
        return False


def run_one(sweep_dict: dict, base_toml: dict, run: int) -> list[dict]:
    """The rows of run ``run``: one per controller (a failed run gives rows with its error)."""
    from ._interrupts import interrupt_in
    from .configfile import scenario_from_dict
    from .scenarios.runner import run_scenario

    sweep = _sweep_from_dict(sweep_dict, base_toml)
    values = sweep.draw(run)
    rows = []
    t0 = time.perf_counter()
    try:
        doc = json.loads(json.dumps(base_toml))
        for k, v in values.items():
            set_path(doc, k, v)
        scn = scenario_from_dict(doc, source=f"run {run}")
        import dataclasses

        scn = dataclasses.replace(scn, controllers=sweep.controllers)
        outcome = run_scenario(scn, figures=False, startup_cache=_STARTUPS, series=False)
        with _STARTUPS_LOCK:  # a sweep over startup parameters: keep the 8 newest startups
            for key in list(_STARTUPS)[:-8]:  # (one copy: the threads of a Dask worker share the cache)
                _STARTUPS.pop(key, None)
        wall = time.perf_counter() - t0
        for name in sweep.controllers:
            r = outcome.metrics["runs"].get(name)
            row = {"run": run, "controller": name, **values}
            if r is None:  # the startup ended the batch
                row.update({k: math.nan for k in METRICS},
                           status="stopped" if outcome.message and _physical(outcome.message) else "failed",
                           error=outcome.message or "no result", wall_s=wall)
            else:
                row.update({k: _float(r.get(k)) for k in METRICS})
                msg = r.get("message")
                status = "ok" if msg is None else ("stopped" if _physical(msg) else "failed")
                row.update(status=status, error=msg or "", wall_s=wall / len(sweep.controllers))
            rows.append(row)
    except Exception as err:  # noqa: BLE001 - a run that fails is recorded and the sweep goes on
        if (stop := interrupt_in(err)) is not None:  # an interrupt is not a failed run
            raise stop from None
        wall = time.perf_counter() - t0
        for name in sweep.controllers:
            rows.append({"run": run, "controller": name, **values, **{k: math.nan for k in METRICS},
                         "status": "failed", "error": f"{type(err).__name__}: {err}", "wall_s": wall})
    return rows


def run_chunk(sweep_dict: dict, base_toml: dict, runs: list[int], code: dict | None = None) -> list[dict]:
    """Every row of the runs ``runs`` (the unit of work sent to a process or a Dask worker).
    ``code``: the command's :func:`code_identity`; a process whose own differs raises
    :class:`OtherCode` before any run."""
    if code is not None and (diff := identity_difference(code_identity(), code)):
        import socket

        raise OtherCode(f"the worker on {socket.gethostname()} (process {os.getpid()}) runs other code than the "
                        f"command (worker -> command: {diff}): install the same batchstill and libraries on "
                        "every worker")
    _limit_threads()
    _restore_mmap_threshold()
    out = []
    for i in runs:
        out += run_one(sweep_dict, base_toml, i)
    return out


def _float(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _physical(msg: str) -> bool:
    from .simulation.integrators import STOP_REASONS

    return any(r in msg for r in STOP_REASONS)


def _sweep_from_dict(d: dict, base_toml: dict) -> Sweep:
    params = tuple(Parameter(path, spec["distribution"], {k: v for k, v in spec.items() if k != "distribution"})
                   for path, spec in d["parameters"].items())
    return Sweep(base=d["base"], base_toml=base_toml, controllers=tuple(d["controllers"]), parameters=params,
                 runs=d["runs"], seed=d["seed"])


# ------------------------------------------------------------------------------------------
# the sweep: chunks, execution, resume, results
# ------------------------------------------------------------------------------------------

def _columns(sweep: Sweep) -> list[str]:
    return ["run", "controller", *[p.path for p in sweep.parameters], *METRICS, "status", "error", "wall_s"]


def _frame(rows: list[dict], sweep: Sweep):
    import pandas as pd

    cols = _columns(sweep)
    df = pd.DataFrame(rows, columns=cols)
    df["run"] = df["run"].astype("int64")
    integers = {p.path for p in sweep.parameters if p.integer}
    for c in cols:
        if c not in ("run", "controller", "status", "error"):
            df[c] = df[c].astype("int64" if c in integers else "float64")
    for c in ("controller", "status", "error"):
        df[c] = df[c].astype(str)
    order = {c: i for i, c in enumerate(sweep.controllers)}
    df["_o"] = df["controller"].map(order)
    return df.sort_values(["run", "_o"]).drop(columns="_o").reset_index(drop=True)


def _write_parquet(path: Path, df) -> None:
    import io as _io

    from .io import write_bytes

    buf = _io.BytesIO()
    df.to_parquet(buf, index=False, engine="pyarrow", compression="zstd")
    write_bytes(path, buf.getvalue())


def folder_fingerprint(folder) -> str | None:
    """The fingerprint in ``folder/sweep.json`` (None if it has none, or it is not a sweep's)."""
    try:
        doc = json.loads((Path(folder) / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    fp = doc.get("fingerprint") if isinstance(doc, dict) else None
    return fp if isinstance(fp, str) else None


#: Files of the package that only present results: an edit of them leaves every run's numbers
#: as they were, so :func:`code_identity` leaves them out.
_PRESENTATION = ("__main__.py", "bench.py", "cli.py", "plots.py", "report.py", "envs")


def code_identity() -> dict[str, str]:
    """What decides a run's numbers besides the sweep file: batchstill's version and a SHA-256 of
    its modules (``code``: every ``.py`` file of the package but the presentation ones), the
    versions of the numerical libraries (from :func:`~batchstill.scenarios.runner.software_versions`),
    Python's minor version and the machine's architecture.  ``sweep.json`` records it: a folder
    made by other code is refused on resume (its finished runs could differ from this code's),
    and every chunk checks it where it runs (a Dask worker with another install fails its chunk
    instead of mixing its numbers in)."""
    return dict(_code_identity())


@functools.cache
def _code_identity() -> tuple:
    import platform

    from .scenarios.runner import software_versions

    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root)
        if rel.parts[0] not in _PRESENTATION:
            h.update(rel.as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    v = software_versions()
    return (("batchstill", v["batchstill"]), ("code", h.hexdigest()[:16]),
            *((pkg, v[pkg]) for pkg in ("numpy", "scipy", "numba", "scikit-sundae")),
            ("python", ".".join(platform.python_version_tuple()[:2])), ("machine", platform.machine()))


def identity_difference(theirs, ours: dict | None = None) -> str:
    """``"key a -> b, ..."``: how the identity ``theirs`` differs from ``ours`` (this process's by
    default); empty if they are the same."""
    ours = code_identity() if ours is None else ours
    if not isinstance(theirs, dict):
        return f"an unreadable identity ({theirs!r:.60})"
    keys = list(ours) + [k for k in theirs if k not in ours]
    return ", ".join(f"{k} {theirs.get(k, 'none')} -> {ours.get(k, 'none')}" for k in keys
                     if theirs.get(k) != ours.get(k))


class OtherCode(RuntimeError):
    """A chunk sent to a process whose batchstill code or numerical libraries differ from the
    command's (:func:`code_identity`): its numbers would not be the sweep's."""


def folder_problem(sweep: Sweep, folder) -> str | None:
    """Why ``sweep`` cannot resume in ``folder`` (None if it can, or the folder is no sweep's
    yet): the folder holds another sweep, or runs made by other code."""
    out = Path(folder)
    if not (out / "sweep.json").exists():
        return None
    if not sweep.matches(folder_fingerprint(out)):
        return f"{out} holds the results of another sweep (its sweep.json differs); choose another folder or remove it"
    try:
        doc = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        doc = {}
    if "code" in doc and (diff := identity_difference(doc["code"])):
        return (f"{out} holds runs made by other code than this command's (the folder's -> this command's: "
                f"{diff}): their numbers may differ from this code's; choose another folder, or remove it "
                "to start again")
    return None


def plan_chunks(sweep: Sweep, workers: int, runs: list[int] | None = None) -> list[list[int]]:
    """The chunks (lists of consecutive runs) that compute ``runs`` (default: every run) on
    ``workers`` workers: ``sweep.chunk`` runs each, or about 16 chunks a worker (1 to 50 runs)."""
    runs = list(range(sweep.runs)) if runs is None else sorted(runs)
    size = sweep.chunk or max(1, min(50, math.ceil(len(runs) / max(1, 16 * workers))))
    plan: list[list[int]] = []
    for r in runs:
        if plan and len(plan[-1]) < size and plan[-1][-1] == r - 1:
            plan[-1].append(r)
        else:
            plan.append([r])
    return plan


#: A chunk file's name: its first and last run (``chunk-0000004-0000005.parquet``; the files of
#: batchstill <= 0.1.x also had the chunk's index first: ``chunk-00002-4-5.parquet``).
_CHUNK = re.compile(r"^chunk-(?:\d+-)?(\d+)-(\d+)\.parquet$")


def _chunk_name(runs: list[int]) -> str:
    return f"chunk-{runs[0]:07d}-{runs[-1]:07d}.parquet"


def _finished_runs(chunks_dir: Path, sweep: Sweep) -> dict[int, list[dict]]:
    """The rows of every run below ``sweep.runs`` that a chunk file holds, whatever chunks
    made them (another number of workers, a cluster, another ``runs``).  A file that cannot be
    read, or that does not hold its runs with one row per controller each, is removed (its
    runs are computed again)."""
    import pandas as pd

    done: dict[int, list[dict]] = {}
    for f in sorted(chunks_dir.glob("chunk-*.parquet")):
        m = _CHUNK.match(f.name)
        if not m:
            continue
        first, last = int(m.group(1)), int(m.group(2))
        try:
            rows = pd.read_parquet(f).to_dict("records")
        except Exception:  # noqa: BLE001 - a damaged chunk is recomputed
            f.unlink()
            continue
        by_run: dict[int, list[dict]] = {}
        for row in rows:
            by_run.setdefault(int(row["run"]), []).append(row)
        if (sorted(by_run) != list(range(first, last + 1))
                or any(sorted(r["controller"] for r in v) != sorted(sweep.controllers) for v in by_run.values())):
            f.unlink()
            continue
        for run, v in by_run.items():
            if run < sweep.runs:
                done.setdefault(run, v)
    return done


def run_sweep(sweep: Sweep, out_dir, *, scheduler: str | None = None, workers: int | None = None,
              progress=None) -> dict:
    """Run ``sweep`` into ``out_dir`` (resuming: finished chunks are kept); returns the summary.

    ``scheduler``: a Dask scheduler address (``tcp://host:8786``); otherwise a local process
    pool of ``workers`` processes (default: every core).  ``progress(done, total)`` is told
    how many runs are finished (when a chunk finishes, and at least every half second while
    local workers run).  Bad arguments raise ``ValueError`` naming the argument, and a
    scheduler that cannot run the sweep :class:`SchedulerRefused`, before anything is written.
    """
    _check_run_arguments(sweep, out_dir, scheduler, workers, progress)
    workers = None if workers is None else int(workers)  # numpy's integers too
    # the cluster is reached and its workers checked before anything is written
    client = _dask_client(scheduler) if scheduler is not None else None
    try:
        return _run_sweep(sweep, out_dir, client, scheduler, workers, progress)
    finally:
        if client is not None:
            client.close()


#: Most local worker processes (``--workers``).
MAX_WORKERS = 1024


def check_worker_count(workers) -> None:
    """``workers`` (of a sweep, a reproduction, a tuning) is None (every core) or a count of
    local processes in [1, :data:`MAX_WORKERS`]; else ``ValueError`` naming it."""
    if workers is not None and not (is_integer(workers) and 1 <= workers <= MAX_WORKERS):
        raise ValueError(f"workers = {workers!r:.60} must be an integer in [1, {MAX_WORKERS}] (None: every core)")


def _check_run_arguments(sweep, out_dir, scheduler, workers, progress) -> None:
    """:func:`run_sweep`'s arguments, checked before anything is written."""
    if not isinstance(sweep, Sweep):
        raise ValueError(f"sweep = {sweep!r:.60} must be a Sweep (from load_sweep)")
    if not isinstance(out_dir, (str, os.PathLike)) or str(out_dir) == "":
        raise ValueError(f"out_dir = {out_dir!r:.60} must name a folder (a non-empty str or path)")
    check_worker_count(workers)
    if scheduler is not None and not isinstance(scheduler, str):
        raise ValueError(f"scheduler = {scheduler!r:.60} must be {SCHEDULER_HINT} (a str), or None for local processes")
    if scheduler is not None and workers is not None:
        raise ValueError("workers sets the number of local processes; with a scheduler the cluster's workers run "
                         "the sweep: give one of the two")
    if progress is not None and not callable(progress):
        raise ValueError(f"progress = {progress!r:.60} must be a function progress(done, total), or None")


def _run_sweep(sweep, out_dir, client, scheduler, workers, progress) -> dict:
    from .io import folder_lock, write_json, write_manifest

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    chunks_dir = out / "chunks"
    code = code_identity()
    spec = {"fingerprint": sweep.fingerprint(), **sweep.as_dict(), "code": code}
    with folder_lock(out):
        marker = out / "sweep.json"
        if (problem := folder_problem(sweep, out)) is not None:
            raise ValueError(problem)
        write_json(marker, spec)
        chunks_dir.mkdir(exist_ok=True)
        workers = workers or os.cpu_count() or 1
        _remove_strays(chunks_dir)
        # the finished runs, whatever chunks made them; the missing ones are planned anew
        done = _finished_runs(chunks_dir, sweep)
        plan = plan_chunks(sweep, 1 if scheduler else workers, [r for r in range(sweep.runs) if r not in done])
        todo = list(range(len(plan)))
        finished = len(done)
        if progress:
            progress(finished, sweep.runs)
        sd, bt = sweep.as_dict(), sweep.base_toml

        def chunk_file(i):
            return chunks_dir / _chunk_name(plan[i])

        def save(i, rows, kept=False):  # a finished chunk: kept on disk at once, and counted
            nonlocal finished
            if not kept:
                _write_parquet(chunk_file(i), _frame(rows, sweep))
            for row in rows:
                done.setdefault(int(row["run"]), []).append(row)
            finished += len(plan[i])
            if progress:
                progress(finished, sweep.runs)

        if todo:
            try:
                if scheduler:
                    _run_dask(client, sd, bt, plan, todo, save, sweep.fingerprint(), code)
                else:
                    _run_local(workers, sd, bt, plan, todo, chunk_file, save, code,
                               tick=None if progress is None else (lambda: progress(finished, sweep.runs)))
            finally:  # the temporary files of workers that died, or that a broken pool ended while
                # they wrote (the pool is closed: none of this command's workers writes any more)
                _remove_strays(chunks_dir)
        if client is not None:  # done with the cluster (its threads would keep the figures from forking)
            client.close()
        df = _frame([row for r in range(sweep.runs) for row in done[r]], sweep)
        with _figures(df, sweep, out, workers):  # forked workers draw while this process writes
            _write_parquet(out / "runs.parquet", df)
            summary = summarize(df, sweep)
            write_json(out / "summary.json", summary)
        write_manifest(out, {"sweep": sweep.base})
    return summary


def _remove_strays(chunks_dir: Path) -> None:
    """Remove the temporary files of chunk files that a process was writing when it died (the
    folder's lock is held, and no worker of this command is running)."""
    for stray in chunks_dir.glob(".chunk-*.tmp"):
        stray.unlink(missing_ok=True)


def _pool_context():
    """How the local workers start: forked on Linux when this process runs no other thread (in
    milliseconds, with every module and compiled kernel this process already holds), else
    spawned (a new interpreter that imports and loads the kernels: about a second each)."""
    import multiprocessing as mp

    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return mp.get_context("fork")
    return mp.get_context("spawn")


#: A runs' worker's state for Ctrl-C: inside a chunk (``busy``), and an interrupt that came
#: while it was not (``pending``).
_WORKER = {"busy": False, "pending": False}


def _interrupt_in_chunk(signum, frame) -> None:
    """A runs' worker's SIGINT handler: ``KeyboardInterrupt`` inside a chunk (the chunk stops,
    and the pool hands the interrupt to the command); between two chunks the interrupt is kept
    for the next chunk, which then stops at its start.  Raised between two chunks, it came out
    of the pool's wait for work (``call_queue.get``, whose lock it releases) and the worker died
    printing a traceback (found by the random-signal test in CI on a slow machine, where a
    worker waits at the end while the other finishes its chunk); it could also have cut the
    send of a result in half.
    (Leaving quietly there instead, as an earlier fix did, kept the queue's lock for ever: the
    other worker then never got the pool's request to stop, and the sweep hung.)  The command,
    which Ctrl-C reaches too, cancels the chunks not yet started and closes the pool, which
    ends an idle worker."""
    if _WORKER["busy"]:
        raise KeyboardInterrupt
    _WORKER["pending"] = True


def _worker_start(parent: int, ignore_interrupts: bool = False) -> None:
    """A local worker's start: it dies with the command (process ``parent``), uses one thread
    for BLAS and numba, and has the signal handling of a new interpreter (a forked worker
    inherits the command's handlers), but for Ctrl-C, which stops a chunk only inside it (see
    :func:`_interrupt_in_chunk`).  ``ignore_interrupts``: Ctrl-C is ignored (the figures'
    workers: the command, which Ctrl-C reaches too, stops, and its pool lets a figure being
    drawn finish, a second or so; interrupted while waiting for the pool to close, each
    worker printed a traceback)."""
    import signal

    from ._interrupts import die_with_parent

    # a forked worker holds both ends of the pipes it reads: without this, the workers of a
    # command killed with SIGKILL would wait for work forever
    if not die_with_parent(parent):
        os._exit(1)
    _limit_threads()
    _WORKER.update(busy=False, pending=False)
    signal.signal(signal.SIGINT, signal.SIG_IGN if ignore_interrupts else _interrupt_in_chunk)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    sys.unraisablehook = sys.__unraisablehook__
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)  # a forked worker's BLAS was started with the parent's thread count


@contextmanager
def _local_pool(workers: int, *, ignore_interrupts: bool = False):
    """A process pool of ``workers`` local workers (see :func:`_pool_context` and, for
    ``ignore_interrupts``, :func:`_worker_start`).  While it
    lives, this process's objects are frozen out of the garbage collector, so that the
    collections in forked workers do not touch, and copy, the pages they inherited, and its
    own BLAS runs one thread (idle BLAS threads spin, taking the workers' cores)."""
    import gc
    from concurrent.futures import ProcessPoolExecutor

    from threadpoolctl import threadpool_limits

    ctx = _pool_context()
    frozen = ctx.get_start_method() == "fork"
    if frozen:
        gc.freeze()
    try:
        with threadpool_limits(1), ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                                       initializer=_worker_start, initargs=(os.getpid(), ignore_interrupts)) as pool:
            yield pool
    finally:
        if frozen:
            gc.unfreeze()


def can_fork() -> bool:
    """Whether local workers would be forked here (see :func:`_pool_context`)."""
    return _pool_context().get_start_method() == "fork"


@contextmanager
def forked_pool(workers: int, stops: str):
    """A pool of ``workers`` local workers that ignore Ctrl-C (see :func:`_local_pool`), for a
    command that waits on each result (``reproduce``, ``tune``): on an error or an interrupt in
    the ``with`` block the tasks under way finish and the others are not started; a worker that
    dies is ``RuntimeError("a worker process died (killed by SIGKILL); <stops>")``."""
    from concurrent.futures.process import BrokenProcessPool

    with _local_pool(workers, ignore_interrupts=True) as pool:
        try:
            yield pool
        except BrokenProcessPool:
            procs = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=True, cancel_futures=True)
            raise RuntimeError(f"a worker process died ({_how_workers_ended(procs)}); {stops}") from None
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def run_and_keep(sweep_dict: dict, base_toml: dict, runs: list[int], path: str, code: dict | None = None) -> list[dict]:
    """:func:`run_chunk`, its rows also written (atomically) to the chunk file ``path``: a local
    worker keeps its own results, so that the command's process, which shares the cores with
    the workers, only collects them.  In a local worker, Ctrl-C stops it only between its start
    and its return (see :func:`_interrupt_in_chunk`)."""
    _WORKER["busy"] = True
    try:
        if _WORKER["pending"]:  # Ctrl-C came while this worker waited for work
            _WORKER["pending"] = False
            raise KeyboardInterrupt
        rows = run_chunk(sweep_dict, base_toml, runs, code)
        _write_parquet(Path(path), _frame(rows, _sweep_from_dict(sweep_dict, base_toml)))
    finally:
        _WORKER["busy"] = False
    return rows


#: How many times the local pool may lose a worker before the sweep gives up (Dask's chunks
#: have the same number of retries).
LOCAL_RESTARTS = 3


class WorkerLost(UserWarning):
    """A local worker died (a signal, the kernel's out-of-memory killer): its chunks are rerun."""


def _run_local(workers, sd, bt, plan, todo, chunk_file, save, code, tick=None):
    """Run the chunks ``todo`` on ``workers`` local processes (in this process for one; never
    more processes than chunks left: a forked pool starts all its processes at once, and 512 of
    them took 31 s to start for a 4-run sweep that takes 5 s on two).  A worker that dies breaks
    the pool (``concurrent.futures`` cannot tell which chunk it held): the chunks not yet
    finished go to a new pool, at most :data:`LOCAL_RESTARTS` times."""
    import warnings
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    if workers == 1:
        for i in todo:
            save(i, run_and_keep(sd, bt, plan[i], str(chunk_file(i)), code), kept=True)
        return
    left, losses = list(todo), 0
    while True:
        with _local_pool(min(workers, len(left))) as pool:
            futures = {pool.submit(run_and_keep, sd, bt, plan[i], str(chunk_file(i)), code): i for i in left}
            pending, broken = set(futures), False
            try:
                while pending:  # waits of at most half a second: ``tick`` keeps a progress display alive
                    ready, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                    for fut in ready:
                        try:
                            rows = fut.result()
                        except BrokenProcessPool:
                            broken = True
                            continue
                        save(futures[fut], rows, kept=True)
                        left.remove(futures[fut])
                    if tick is not None:
                        tick()
                # the pool's processes, read after it has closed (a worker whose end the pool has
                # seen may not have been collected yet)
                procs = list((getattr(pool, "_processes", None) or {}).values()) if broken else []
            except BaseException:
                # the chunks not started are cancelled by the pool's own thread: cancelled here,
                # a chunk that the pool then found orphaned by a worker's death (SIGTERM reaches
                # the workers too) raised InvalidStateError in that thread, printed as a
                # traceback (Python 3.11's concurrent.futures; found by the random-signal test)
                pool.shutdown(wait=True, cancel_futures=True)
                raise
        if not left:
            return
        how = _how_workers_ended(procs)
        losses += 1
        if losses > LOCAL_RESTARTS:
            raise RuntimeError(f"a local worker died {losses} times ({how}); the sweep stops. The finished "
                               "chunks are kept: the same command resumes")
        warnings.warn(f"a local worker died ({how}); its unfinished chunks are run again "
                      f"({losses} of {LOCAL_RESTARTS} restarts)", WorkerLost, stacklevel=2)


def _how_workers_ended(procs) -> str:
    """How the workers of a broken (and closed) pool ended: "killed by SIGKILL", "exit status 1"."""
    import signal

    ends = []
    for proc in procs:
        proc.join(timeout=5)
        code = getattr(proc, "exitcode", None)
        if code is None:
            continue
        if code < 0:
            try:
                ends.append(f"killed by {signal.Signals(-code).name}")
            except ValueError:
                ends.append(f"killed by signal {-code}")
        elif code:
            ends.append(f"exit status {code}")
    ends = set(ends)
    if len(ends) > 1:  # the pool ends the other workers with SIGTERM when one has died
        ends.discard("killed by SIGTERM")
    return ", ".join(sorted(ends)) or "its process ended"


class SchedulerRefused(ValueError):
    """The Dask scheduler cannot be reached, or its workers cannot run this sweep (another
    code, batchstill missing): raised before anything is written (the command's exit 2)."""


def _dask_client(address: str, timeout: str = "5s"):
    """A client of the Dask scheduler at ``address`` whose workers were checked
    (:func:`check_workers`); :class:`SchedulerRefused` otherwise."""
    from distributed import Client

    try:
        check_scheduler_address(address)
        try:
            client = Client(address, timeout=timeout)
        except (OSError, TimeoutError) as err:
            raise ValueError(f"--scheduler {address}: cannot reach the Dask scheduler ({err})") from None
        try:
            check_workers(client, address)
        except BaseException:
            client.close()
            raise
    except SchedulerRefused:
        raise
    except ValueError as err:
        raise SchedulerRefused(str(err)) from None
    return client


def _run_dask(client, sd, bt, plan, todo, save, fingerprint, code):
    from distributed import as_completed

    futures = {client.submit(run_chunk, sd, bt, plan[i], code, pure=False, retries=3,
                             key=f"batchstill-chunk-{plan[i][0]}-{plan[i][-1]}-{fingerprint}"): i for i in todo}
    for fut in as_completed(futures):  # a chunk lost with a worker is rerun by the scheduler
        save(futures[fut], fut.result())


#: What ``--scheduler`` takes.
SCHEDULER_HINT = "a Dask scheduler's address, such as tcp://127.0.0.1:8786"


def check_scheduler_address(address: str) -> None:
    """Raise ``ValueError`` (naming ``--scheduler``) unless ``address`` has the form of a Dask
    scheduler's address that another process can reach: ``[scheme://]host:port``, the scheme
    one of Dask's network ones (``tcp`` when omitted), the port in [1, 65535]."""
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import get_backend

    if not address.strip():
        raise ValueError(f"--scheduler is empty: give {SCHEDULER_HINT}")
    try:
        scheme, loc = parse_address(address)
        if scheme == "inproc":
            raise ValueError("an in-process address cannot be reached from this command")
        get_backend(scheme)  # a scheme Dask knows
        host, port = parse_host_port(loc)
    except (ValueError, TypeError) as err:
        raise ValueError(f"--scheduler {address}: not {SCHEDULER_HINT} ({err})") from None
    if not host:
        raise ValueError(f"--scheduler {address}: names no host; give {SCHEDULER_HINT}")
    if not 1 <= port <= 65535:
        raise ValueError(f"--scheduler {address}: port {port} must be in [1, 65535]")


def check_scheduler(address: str) -> None:
    """Raise :class:`SchedulerRefused` (a ``ValueError``) unless a Dask scheduler answers at
    ``address`` and its workers run this command's code (:func:`check_workers`).
    :func:`run_sweep` makes the same check before it writes anything."""
    _dask_client(address).close()


class NoWorkersYet(UserWarning):
    """The Dask scheduler has no workers: the sweep waits for them."""


class ThreadedWorkers(UserWarning):
    """Dask workers with more than one thread: much of a batchstill run is Python code that holds
    the GIL (the compiled kernels release it, the scenario's set-up, tables and metrics do not),
    so a worker's threads mostly take turns: two threads were no faster than one."""


def check_workers(client, address: str) -> None:
    """Raise ``ValueError`` if a worker of the cluster runs other code than this command
    (:func:`code_identity`), naming the worker and the difference; warn if the scheduler has no
    worker yet (:class:`NoWorkersYet`) or a worker runs more than one thread
    (:class:`ThreadedWorkers`).  A worker that joins later is
    checked by each chunk it runs (:class:`OtherCode`)."""
    import warnings

    ours = code_identity()
    theirs = client.run(code_identity, on_error="return")
    broken = {w: i for w, i in sorted(theirs.items()) if isinstance(i, BaseException)}
    if broken:
        w, e = next(iter(broken.items()))
        why = " ".join(str(e).split())[:200]
        raise ValueError(f"--scheduler {address}: {len(broken)} of {len(theirs)} workers cannot run batchstill "
                         f"({w}: {type(e).__name__}: {why}); install batchstill on every worker")
    threads = {w: n for w, n in sorted(client.nthreads().items()) if n > 1}
    if threads:
        w, n = next(iter(threads.items()))
        warnings.warn(ThreadedWorkers(
            f"{len(threads)} of the Dask scheduler's workers run more than one thread ({w}: {n} threads); "
            "much of a batchstill run holds Python's GIL, so the threads of a worker take turns: start the workers "
            "with --nthreads 1 and one process per core (dask worker ADDRESS --nworkers -1 --nthreads 1)"),
            stacklevel=2)
    if not theirs:
        warnings.warn(NoWorkersYet(f"the Dask scheduler at {address} has no workers: the sweep waits for them "
                                   f"(start one with: dask worker {address})"), stacklevel=2)
    bad = {w: d for w, i in sorted(theirs.items()) if (d := identity_difference(i, ours))}
    if bad:
        shown = "; ".join(f"{w}: {d}" for w, d in list(bad.items())[:3]) + ("; ..." if len(bad) > 3 else "")
        raise ValueError(f"--scheduler {address}: {len(bad)} of {len(theirs)} workers run other code than this "
                         f"command (worker -> command: {shown}); install the same batchstill and libraries on "
                         "every worker")


# ------------------------------------------------------------------------------------------
# summary and figures
# ------------------------------------------------------------------------------------------

def summarize(df, sweep: Sweep) -> dict:
    """Statistics per metric and controller, and who beats whom (see the module docstring)."""
    ok = df[df.status == "ok"]
    out = {"runs": sweep.runs, "controllers": list(sweep.controllers),
           "status": {c: {s: int(n) for s, n in df[df.controller == c].status.value_counts().items()}
                      for c in sweep.controllers},
           "metrics": {}, "beats": {"ise": {}, "distillate_on_spec_mol": {}}}
    for m in METRICS:
        out["metrics"][m] = {}
        for c in sweep.controllers:
            v = ok.loc[ok.controller == c, m].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            if v.size == 0:
                out["metrics"][m][c] = {"n": 0}
                continue
            q = np.quantile(v, [0.05, 0.25, 0.5, 0.75, 0.95])
            out["metrics"][m][c] = {"n": int(v.size), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1
                                    else 0.0, "min": float(v.min()), "q05": float(q[0]), "q25": float(q[1]),
                                    "median": float(q[2]), "q75": float(q[3]), "q95": float(q[4]), "max": float(v.max())}
    wide = {m: ok.pivot(index="run", columns="controller", values=m) for m in ("ise", "distillate_on_spec_mol")}
    for m, better in (("ise", np.less), ("distillate_on_spec_mol", np.greater)):
        w = wide[m]
        for a in sweep.controllers:
            for b in sweep.controllers:
                if a == b or a not in w or b not in w:
                    continue
                both = w[[a, b]].dropna()
                out["beats"][m][f"{a} over {b}"] = (float(np.mean(better(both[a], both[b]))) if len(both) else None)
    return out


_GRID = dict(left=0.035, right=0.99, bottom=0.07, top=0.92, wspace=0.32, hspace=0.45)


@contextmanager
def _figures(df, sweep: Sweep, out: Path, workers: int = 1):
    """``distributions.png`` and ``vs_<parameter>.png`` (one figure per varied parameter), all
    drawn when the ``with`` block ends.  Where the local pool forks and ``workers`` > 1, forked
    processes draw them side by side, one per figure, up to twice ``workers`` (three figures on
    two cores take the time of one and a half, not of two), while the block runs in this
    process (the tables and the summary: 0.07 s of a 200-run sweep); otherwise this process
    draws them after the block."""
    jobs = [None] + [p.path for p in sweep.parameters]
    if not (workers > 1 and len(jobs) > 1 and _pool_context().get_start_method() == "fork"):
        yield
        for job in jobs:
            _figure(df, sweep, out, job)
        return
    _warm_matplotlib()  # once here rather than once in each forked worker
    with _local_pool(min(2 * workers, len(jobs)), ignore_interrupts=True) as pool:
        drawn = [pool.submit(_figure, df, sweep, out, job) for job in jobs]
        yield
        for fut in drawn:
            fut.result()  # a figure's error is raised here


def _warm_matplotlib() -> None:
    """Import matplotlib (0.4 s) and load its font (a text drawn once) in this process, so that
    the figures' forked workers inherit both: a command's process had neither, and three
    workers each imported it (a 200-run sweep's figures on two cores: 1.74-1.79 s before,
    1.60-1.65 s after).  Without pyplot, as :func:`sweep_figure`."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(1, 1))
    fig.text(0.5, 0.5, "0")
    FigureCanvasAgg(fig).draw()


def _figure(df, sweep: Sweep, out: Path, path: str | None) -> None:
    """Draw and save one figure of the sweep (see :func:`sweep_figure`)."""
    from .io import safe_name, save_figure

    save_figure(out / ("distributions.png" if path is None else f"vs_{safe_name(path)}.png"),
                sweep_figure(df, sweep, path))


#: Panels a row in a sweep figure (one panel per metric of :data:`METRICS`).
_PANEL_COLUMNS = 6


def sweep_figure(df, sweep: Sweep, path: str | None = None):
    """A figure of a sweep's results ``df`` (the rows of ``runs.parquet``), one panel per metric
    of :data:`METRICS`, titled by the metric's column name: with ``path`` None, each metric's
    distribution per controller (box plots of the runs whose status is ``ok``); otherwise each
    metric against the varied parameter ``path`` (a point per run and controller).  A panel
    whose metric has no finite value says so.  ISE and IAE are on a log scale when every value
    is positive.

    The figure is made without pyplot (a ``matplotlib.figure.Figure``, saved with
    ``savefig``): it leaves the caller's backend and pyplot's figures alone, and the sweep's
    forked workers never start a window system that their parent may hold."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import FormatStrFormatter, MaxNLocator

    plain = FormatStrFormatter("%g")  # each label whole: no offset or multiplier over the title

    ok = df[df.status == "ok"]
    rows = -(-len(METRICS) // _PANEL_COLUMNS)
    fig = Figure(figsize=(3 * _PANEL_COLUMNS, 2.87 * rows))
    axes = fig.subplots(rows, _PANEL_COLUMNS, squeeze=False)
    for ax in axes.flat[len(METRICS):]:
        ax.set_visible(False)
    for ax, m in zip(axes.flat, METRICS):
        ax.set_title(m, fontsize=8, y=1.0)  # a fixed position: no bounding-box search per title
        ax.tick_params(labelsize=7)
        v = ok[m].to_numpy(dtype=float) if m in ok else np.array([])
        if not np.isfinite(v).any():
            ax.text(0.5, 0.5, "no finite value", ha="center", va="center", fontsize=8, color="0.4",
                    transform=ax.transAxes)
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        if path is None:
            data = [ok.loc[ok.controller == c, m].to_numpy(dtype=float) for c in sweep.controllers]
            data = [d[np.isfinite(d)] for d in data]
            ax.boxplot([d if len(d) else [np.nan] for d in data], showfliers=True)
            ax.set_xticks(range(1, len(sweep.controllers) + 1), sweep.controllers, fontsize=7)
        else:
            for c in sweep.controllers:
                s = ok[ok.controller == c]
                ax.plot(s[path], s[m], ".", ms=3, label=c)
            ax.xaxis.set_major_locator(MaxNLocator(4))
            ax.xaxis.set_major_formatter(plain)
            ax.set_xlabel(path, fontsize=7, labelpad=1)
        if m in ("ise", "iae") and (v[np.isfinite(v)] > 0).all():
            ax.set_yscale("log")
        else:
            ax.yaxis.set_major_locator(MaxNLocator(5, integer=m == "controller_fallbacks"))
            ax.yaxis.set_major_formatter(plain)
            finite = v[np.isfinite(v)]
            if m == "controller_fallbacks" and finite.min() == finite.max():  # one count: ticks a count apart
                ax.set_ylim(finite.min() - 1, finite.max() + 1)
        ax.grid(alpha=0.3)
    if path is not None:  # one legend for every panel, beside the title: no panel's points hidden
        handles, labels = axes.flat[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="upper right", ncol=len(labels), fontsize=8, frameon=False,
                   markerscale=2)
    about = "each metric per controller" if path is None else f"each metric against {path}"
    fig.suptitle(f"batchstill sweep of {sweep.base}: {about}; {sweep.runs} runs, {len(ok)} results ok",
                 fontsize=10)
    fig.subplots_adjust(**_GRID)  # fixed margins: tight_layout takes a third of a second per figure
    return fig
