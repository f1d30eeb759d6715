"""The sweep file: its parameters, their distributions and key paths, read and checked
(:func:`load_sweep`) before any run starts."""

from __future__ import annotations

import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..validation import is_finite


DISTRIBUTIONS = ("uniform", "normal", "lognormal", "grid")


#: Metrics of each (run, controller) row, in order (see batchstill.metrics.run_metrics).
METRICS = ("ise", "iae", "max_abs_error", "reflux_total_variation", "time_at_reflux_bound_min",
           "time_at_total_reflux_min", "time_at_bound_min", "reflux_swings", "reflux_min", "reflux_max",
           "drum_holdup_range_pct", "drum_at_minimum_min", "distillate_mol", "distillate_purity",
           "distillate_on_spec_mol", "distillate_at_spec_mol", "energy_used_kJ", "x_D_end",
           "controller_fallbacks", "conservation_total_rel_error", "conservation_ethanol_rel_error")


_PATH = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\.[A-Za-z_][A-Za-z0-9_]*)*)((?:\[\d+\])*)$")


class SweepError(ValueError):
    """A sweep file that cannot run, with every problem (one per line).

    Parameters
    ----------
    problems : list of str
        One message a problem, each naming the file.
    """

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
                # a wide lognormal overflows to inf or underflows to 0, outside its support: redrawn
                with np.errstate(over="ignore", under="ignore"):
                    v = float(np.exp(rng.normal(math.log(a["median"]), a["sigma"])))
                if not 0.0 < v < math.inf:
                    continue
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
    """A sweep as read from its file (see the module docstring).

    Attributes
    ----------
    base : str
        The base scenario (an id or a file).
    base_toml : dict
        Its tables.
    controllers : tuple of str
        The runs compared.
    parameters : tuple of Parameter
        What varies, and how.
    runs, seed : int
        Number of runs; the seed of their draws.
    chunk : int or None
        Runs per task.
    source : str
        The sweep file.
    """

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


def load_sweep(path) -> Sweep:
    """Read and check a sweep file; raises :class:`SweepError` listing every problem.

    Parameters
    ----------
    path : str or path-like
        The sweep file (TOML; see the package's documentation).

    Returns
    -------
    Sweep
        The sweep as read, its base scenario's TOML resolved.
    """
    from ..configfile import scenario_to_toml

    p = Path(path)
    data = _read_toml(p)
    problems: list[str] = []
    allowed = {"base", "controllers", "runs", "seed", "chunk", "parameters"}
    for k in data:
        if k not in allowed:
            problems.append(f"{p}: {k}: unknown key (allowed: {', '.join(sorted(allowed))})")
    base = data.get("base")
    scn = _base_scenario(p, base, problems)
    startup_base = scn is not None and scn.kind == "startup"
    if startup_base:
        problems.append(f"{p}: base = {base!r} is a startup scenario; a sweep compares production runs")
        scn = None
    runs, seed, chunk = _counts(p, data, problems)
    controllers = _controllers(p, data, scn, startup_base, problems)
    base_toml = tomllib.loads(scenario_to_toml(scn)) if scn is not None else {}
    table = data.get("parameters", {})
    if not isinstance(table, dict):
        problems.append(f"{p}: parameters must be a table of [parameters.\"key.path\"] tables")
        table = {}
    params = [prm for path_, spec in table.items()
              if (prm := _parameter(f"{p}: parameters.\"{path_}\"", path_, spec, scn, base_toml, problems))]
    if scn is not None and not problems:
        _probe_extremes(p, params, base_toml, problems)
    if problems:
        raise SweepError(problems)
    return Sweep(base=base, base_toml=base_toml, controllers=tuple(controllers), parameters=tuple(params),
                 runs=runs, seed=seed, chunk=chunk, source=str(p))


def _read_toml(p: Path) -> dict:
    """The sweep file ``p`` as a table; :class:`SweepError` if it cannot be read as TOML."""
    if not p.is_file():
        raise SweepError([f"{p}: {'is a directory, not a file' if p.is_dir() else 'no such file'}"])
    try:
        return tomllib.loads(p.read_text(encoding="utf-8-sig"))  # a byte-order mark is not TOML's
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise SweepError([f"{p}: malformed TOML: {err}"]) from None
    except RecursionError:
        raise SweepError([f"{p}: nested too deeply"]) from None


def _base_scenario(p: Path, base, problems: list[str]):
    """The scenario that ``base`` names (a built-in id, or a TOML file relative to ``p``), or
    None with the problem noted."""
    from ..configfile import ConfigError, load_scenario
    from ..scenarios import SCENARIOS

    if not isinstance(base, str) or not base:
        problems.append(f"{p}: base = {base!r} must name a built-in scenario or a scenario TOML file")
        return None
    if base in SCENARIOS:
        return SCENARIOS[base]
    f = (p.parent / base) if not Path(base).is_absolute() else Path(base)
    if not f.is_file():
        problems.append(f"{p}: base = {base!r} is neither a built-in scenario ({', '.join(SCENARIOS)}) nor a file")
        return None
    try:
        return load_scenario(f)
    except ConfigError as err:
        problems += [f"{p}: base: {line}" for line in str(err).splitlines()]
        return None


def _counts(p: Path, data: dict, problems: list[str]) -> tuple:
    """``(runs, seed, chunk)`` of the file, each problem noted."""
    runs = data.get("runs", 100)
    if isinstance(runs, bool) or not isinstance(runs, int) or not 1 <= runs <= 1_000_000:
        problems.append(f"{p}: runs = {runs!r} must be an integer in [1, 1000000]")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        problems.append(f"{p}: seed = {seed!r} must be a non-negative integer")
    chunk = data.get("chunk")
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or not 1 <= chunk <= 10_000):
        problems.append(f"{p}: chunk = {chunk!r} must be an integer in [1, 10000]")
    return runs, seed, chunk


def _controllers(p: Path, data: dict, scn, startup_base: bool, problems: list[str]) -> list[str]:
    """The runs to compare (default: the base scenario's), each problem noted."""
    from ..scenarios import CONTROLLERS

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
    return controllers


def _base_value(where: str, path_: str, base_toml: dict, problems: list[str]):
    """``(ok, value)``: the number at ``path_`` in the base scenario's TOML, or the problem noted
    (an unknown path, a table, an array, something that is not a number)."""
    try:
        _, current = _get(base_toml, path_)
    except KeyError as err:
        problems.append(f"{where}: unknown parameter path: {err.args[0]}")
        return False, None
    if isinstance(current, dict):
        problems.append(f"{where}: {path_} is a table, not a number; name one of its keys "
                        f"({', '.join(f'{path_}.{k}' for k in current)})")
        return False, None
    if isinstance(current, list):
        problems.append(f"{where}: {path_} is an array, not a number; name an element "
                        f"(such as {path_}[0]{'[1]' if current and isinstance(current[0], list) else ''})"
                        if current else f"{where}: {path_} is an empty array in the base; nothing to vary")
        return False, None
    if not is_finite(current):
        problems.append(f"{where}: the base value {current!r} is not a number; only numbers can vary")
        return False, None
    return True, current


def _parameter(where: str, path_: str, spec, scn, base_toml: dict, problems: list[str]) -> Parameter | None:
    """The parameter ``path_`` of the file, or None with its problems noted."""
    if not isinstance(spec, dict):
        problems.append(f"{where} must be a table with a distribution")
        return None
    current = None
    if scn is not None:
        ok, current = _base_value(where, path_, base_toml, problems)
        if not ok:
            return None
    # an integer parameter (column.n_trays, measurement.noise.seed) takes a grid of integers
    integer = scn is not None and isinstance(current, int)
    dist = spec.get("distribution")
    need = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("median", "sigma"),
            "grid": ("values",)}.get(dist) if isinstance(dist, str) else None
    if need is None:
        problems.append(f"{where}: distribution = {dist!r} is not one of {DISTRIBUTIONS}")
        return None
    if integer and dist != "grid":
        problems.append(f"{where}: {path_} is an integer (the base has {current}); vary it with "
                        f"distribution = \"grid\" and integer values")
        return None
    if dist == "grid" and {"low", "high"} & set(spec):  # they bound a draw; a grid's values are as given
        problems.append(f"{where}: a grid takes its values only (low, high bound a drawn distribution)")
    extra = set(spec) - set(need) - {"distribution", "low", "high"}
    if extra:
        problems.append(f"{where}: unknown key(s) {', '.join(sorted(extra))} for a {dist} distribution")
    args = _distribution_args(where, path_, spec, need, integer, problems)
    if args is None:
        return None
    before = len(problems)
    _check_distribution(where, dist, args, problems)
    if scn is not None and dist in ("normal", "lognormal") and len(problems) == before:
        _check_within_declared(where, path_, dist, args, scn, problems)
    return Parameter(path_, dist, args)


#: The largest share of a normal or lognormal parameter's draws that may fall outside the range
#: the parameter's declaration allows.
MAX_OUTSIDE = 1e-9


def _check_within_declared(where: str, path_: str, dist: str, args: dict, scn, problems: list[str]) -> None:
    """Note a normal or lognormal distribution whose draws (within its own bounds) leave the
    range that the parameter's declaration allows with a share above :data:`MAX_OUTSIDE`."""
    from ..configfile import declared_bounds

    b = declared_bounds(scn, path_)
    if not b or (dist == "normal" and args["std"] == 0) or (dist == "lognormal" and args["sigma"] == 0):
        return  # an unbounded key, or a point: the probes check it
    low, high = b.get("gt", b.get("ge", -math.inf)), b.get("lt", b.get("le", math.inf))
    own = _mass_within(dist, args)
    inside = _mass_within(dist, {**args, "low": max(low, args.get("low", -math.inf)),
                                 "high": min(high, args.get("high", math.inf))})
    outside = 1.0 - inside / own if own > 0 else 0.0
    if outside > MAX_OUTSIDE:
        allowed = (("(" if "gt" in b else "[") + repr(low) + ", " + repr(high) + (")" if "lt" in b else "]"))
        problems.append(f"{where}: {outside:.2g} of the {dist} distribution's draws fall outside the range "
                        f"{allowed} that {path_} allows (at most {MAX_OUTSIDE:g}); bound it with low and high "
                        f"inside that range (draws outside [low, high] are redrawn)")


def _distribution_args(where: str, path_: str, spec: dict, need: tuple, integer: bool,
                       problems: list[str]) -> dict | None:
    """The distribution's arguments as numbers (``values`` a list), or None with the problems
    noted."""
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
    return args if ok else None


def _check_distribution(where: str, dist: str, args: dict, problems: list[str]) -> None:
    """Note what makes the distribution impossible to draw from: a negative spread, reversed
    bounds, or bounds that hold almost none of it (:data:`MIN_MASS`)."""
    ok = True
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


def _probe_extremes(p: Path, params: list[Parameter], base_toml: dict, problems: list[str]) -> None:
    """Note a parameter whose extreme values (a grid's values; a distribution's bounds and
    centre) make the base scenario invalid, with the scenario's first complaint."""
    from ..configfile import ConfigError, scenario_from_dict, scenario_with

    base = None
    for prm in params:
        a = prm.args
        probes = a["values"] if prm.distribution == "grid" else [v for v in (a.get("low"), a.get("high"),
                                                                              a.get("mean"), a.get("median")) if v is not None]
        for v in probes:
            try:
                base = base or scenario_from_dict(base_toml, source="the base scenario")
                scenario_with(base, {prm.path: v}, source=f"parameters.\"{prm.path}\" = {v}")
            except ConfigError as err:
                problems.append(f"{p}: {str(err).splitlines()[0]}")
                break


def sweep_from_dict(d: dict, base_toml: dict) -> Sweep:
    params = tuple(Parameter(path, spec["distribution"], {k: v for k, v in spec.items() if k != "distribution"})
                   for path, spec in d["parameters"].items())
    return Sweep(base=d["base"], base_toml=base_toml, controllers=tuple(d["controllers"]), parameters=params,
                 runs=d["runs"], seed=d["seed"])
