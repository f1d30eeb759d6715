"""Tuning controllers by simulation: one optimiser, one budget, one objective for every
controller, so that a comparison of tuned controllers is fair (docs/cgmc.md).

* :func:`tune` tunes ``pi_tuned`` or ``cgmc_ase`` on a set of scenarios: Nelder-Mead on the
  logarithms of the tuned constants, from the controller's design point and from three
  seeded random points about it (a quarter of the budget each), at most ``max_evals``
  simulations of the set in all.  The objective counts the paper's two criteria, each
  relative to the paper's PI on the same scenario (scale-free: the scenarios' ISEs differ by
  orders of magnitude)::

      J = sum_s ISE_s / ISE_s(paper PI) + TV_WEIGHT * sum_s TV_s / TV_s(paper PI)

  with TV the reflux's total variation (the paper's "smoother reflux").  Without it the
  ISE-optimal controller of this plant is a relay (a PI with |K_c| ~ 7e6 and tau_i ~ 0.002
  min), whose results are not converged in the sample time.
* :func:`tune_pi` is the paper's own procedure (section 4.2): ISE-optimal PI on one scenario.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace

import numpy as np

from .scenarios.base import Scenario
from .validation import is_integer

#: The scenarios ``tune`` uses by default: the benchmark beyond the paper.
TUNING_SCENARIOS = ("servo", "heat-step", "efficiency-step", "noisy-servo")
#: Weight of the reflux total variation in the objective (see the module docstring).
TV_WEIGHT = 0.2
#: Nelder-Mead starts (the design point and seeded random points about it).
STARTS = 4


@dataclass(frozen=True)
class Tunable:
    """A controller that :func:`tune` can tune: which ``[controller]`` keys, from where."""

    run: str
    keys: tuple[str, ...]
    start: tuple[float, ...]
    doc: str


def _tunables() -> dict[str, Tunable]:
    from .control.cascade import CASCADE_DESIGN
    from .scenarios.base import ControlSettings

    paper = ControlSettings()
    cg = ("K1", "K2", "K3", "alpha_drum", "alpha_tray", "K1_up", "filter_time", "noise_ref", "noise_ref_tray")
    return {
        "pi_tuned": Tunable("pi_tuned", ("pi_tuned_gain", "pi_tuned_integral_time"),
                            (paper.pi_gain, paper.pi_integral_time),
                            "composition PI |K_c| and tau_i, from the paper's values"),
        "cgmc_ase": Tunable("cgmc_ase", tuple(f"cgmc.{k}" for k in cg),
                            tuple(getattr(CASCADE_DESIGN, k) for k in cg),
                            "cascade GMC gains, observer gains, filter and noise reference, from the design "
                            "point of docs/cgmc.md"),
    }


def tunable_controllers() -> tuple[str, ...]:
    """Names :func:`tune` accepts."""
    return tuple(_tunables())


def with_constants(control, keys, values):
    """``control`` (ControlSettings) with ``keys`` (``name`` or ``cgmc.name``) set to ``values``."""
    top, cg = {}, {}
    for k, v in zip(keys, values):
        if k.startswith("cgmc."):
            cg[k.split(".", 1)[1]] = float(v)
        else:
            top[k] = float(v)
    if cg:
        top["cgmc"] = replace(control.cgmc, **cg)
    return replace(control, **top)


#: Startups kept for the evaluations (a controller's constants leave the startup unchanged: a
#: tuning's evaluations of one scenario share one; the newest few are kept).
_STARTUPS: dict = {}
_STARTUPS_KEPT = 8


def run_metrics(scenario: Scenario, run: str, control=None, seeds: int = 1) -> tuple[float, float]:
    """(ISE, reflux total variation) of the run ``run`` of ``scenario`` (with ``control`` if
    given); (inf, inf) if it fails.  A scenario with noise runs its first ``seeds`` noise seeds
    and gives the medians over them (it fails if any seed does).  The startup is computed once
    per scenario and reused (the same numbers: ``run_scenario``'s ``startup_cache``)."""
    from .scenarios.runner import run_scenario

    # the training set's seeds, not the ones a scenario is judged over
    scn = replace(scenario, controllers=(run,), control=control or scenario.control, noise_seeds=seeds)
    r = run_scenario(scn, figures=False, series=False, startup_cache=_STARTUPS).metrics["runs"][run]
    for key in list(_STARTUPS)[:-_STARTUPS_KEPT]:
        _STARTUPS.pop(key, None)
    over = r.get("over_seeds")
    failed = over is not None and over["completed"] < len(over["seeds"])
    if failed or not (r["completed"] and math.isfinite(r["ise"])):
        return math.inf, math.inf
    if over is not None:
        return over["median"]["ise"], over["median"]["reflux_total_variation"]
    return r["ise"], r["reflux_total_variation"]


def run_ise(scenario: Scenario, run: str, control=None) -> float:
    """ISE of the run ``run`` of ``scenario`` (with ``control`` if given); inf if it fails."""
    return run_metrics(scenario, run, control)[0]


@dataclass
class TuneResult:
    """What :func:`tune` found.

    Attributes
    ----------
    controller : str
        What was tuned.
    scenarios, keys : tuple of str
        The scenarios of the objective; the tuned constants' names.
    start, best : dict
        The constants at the start and at the best point.
    objective_start, objective_best : float
        The objective there.
    ise_start, ise_best, reference_ise : dict
        ISE per scenario at the start, at the best point, and of the reference PI [min].
    evaluations : int
        Evaluations made.
    history : list of dict
        Every evaluation.
    seeds : int
        Noise seeds each noisy scenario of the training set ran.
    """

    controller: str
    scenarios: tuple[str, ...]
    keys: tuple[str, ...]
    start: dict
    best: dict
    objective_start: float
    objective_best: float
    ise_start: dict
    ise_best: dict
    reference_ise: dict
    evaluations: int
    history: list = field(repr=False, default_factory=list)
    seeds: int = 1

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("controller", "scenarios", "keys", "start", "best", "objective_start",
                                            "objective_best", "ise_start", "ise_best", "reference_ise",
                                            "evaluations", "seeds")}
        d["scenarios"], d["keys"] = list(self.scenarios), list(self.keys)
        return d

    def toml(self) -> str:
        """The tuned constants as a ``[controller]`` TOML block."""
        top = [(k, v) for k, v in self.best.items() if "." not in k]
        cg = [(k.split(".", 1)[1], v) for k, v in self.best.items() if k.startswith("cgmc.")]
        lines = ["[controller]"] + [f"{k} = {v!r}" for k, v in top]
        if cg:
            lines += ["", "[controller.cgmc]"] + [f"{k} = {v!r}" for k, v in cg]
        return "\n".join(lines) + "\n"


def _resolve(item) -> Scenario:
    """A scenario from a built-in id, a TOML file path, or a Scenario."""
    from .scenarios import SCENARIOS, get_scenario

    if isinstance(item, Scenario):
        return item
    if isinstance(item, str) and item in SCENARIOS:
        return get_scenario(item)
    if isinstance(item, str) and item.endswith(".toml"):
        from .configfile import load_scenario

        return load_scenario(item)
    return get_scenario(item)  # raises with the list of known ids


def check_tune_request(controller: str, scenarios=TUNING_SCENARIOS, max_evals: int = 400,
                       seeds: int = 1) -> list[Scenario]:
    """The scenarios of a :func:`tune` request, or ``ValueError`` naming what is wrong with it
    (before any simulation: the command line's bad input)."""
    table = _tunables()
    if controller not in table:
        raise ValueError(f"controller = {controller!r} cannot be tuned; choose one of {', '.join(table)}")
    if not (is_integer(max_evals) and 3 <= max_evals <= 10_000):
        raise ValueError(f"max_evals = {max_evals!r} is outside the allowed range [3, 10000]")
    if not (is_integer(seeds) and 1 <= seeds <= 1000):
        raise ValueError(f"seeds = {seeds!r} is outside the allowed range [1, 1000]")
    scns = [_resolve(s) for s in scenarios]
    if not scns:
        raise ValueError("scenarios: give at least one scenario")
    for s in scns:
        if s.kind != "control":
            raise ValueError(f"scenario {s.id!r} is of kind {s.kind!r}; tuning needs control scenarios")
    ids = [s.id for s in scns]
    if len(set(ids)) != len(ids):
        raise ValueError(f"scenarios: each scenario id may appear once (got {', '.join(ids)})")
    return scns


#: The scenarios and the tuned run that forked workers evaluate (set before they are forked;
#: a task is a scenario's index and its controller settings).
_TUNING: dict = {}


def _evaluate_in_worker(i: int, control) -> tuple[float, float]:
    return run_metrics(_TUNING["scenarios"][i], _TUNING["run"], control, _TUNING["seeds"])


def tune(controller: str, *, scenarios=TUNING_SCENARIOS, max_evals: int = 400,
         progress=None, workers: int | None = None, seeds: int = 1) -> TuneResult:
    """Tune ``controller`` (``pi_tuned`` or ``cgmc_ase``) on ``scenarios`` (built-in ids,
    TOML files or :class:`~batchstill.scenarios.Scenario` objects).

    Nelder-Mead on the logarithms of the tuned constants (initial simplex: each constant x
    e^0.5) from the design point and :data:`STARTS` - 1 seeded points about it, at most
    ``max_evals`` evaluations of the whole set in all; the objective is the module's ``J``.
    ``progress(done, total)`` is told after each evaluation.  Deterministic: the same call
    gives the same result, whatever ``workers``.

    ``workers``: local processes that simulate an evaluation's scenarios side by side (default:
    every core, at most one a scenario; 1: all in this process).  They are forked from this
    process (the sweep's pool); where that is not possible (not Linux, another thread in this
    process) the scenarios run here.

    ``seeds``: the noise seeds of the training set: each scenario with noise runs its first
    ``seeds`` seeds, and the objective takes the medians of ISE and reflux variation over them
    (default 1: the scenario's own seed).  With scenario files the training set can hold
    thermometer offsets and faults too; the report's section "Trust" holds cases that the
    default set does not.

    Parameters
    ----------
    controller : {"pi_tuned", "cgmc_ase"}
        What to tune.
    scenarios : sequence
        Built-in ids, TOML files or scenarios.
    max_evals : int
        Evaluations of the whole set at most, in [3, 10000].
    progress : callable, optional
        ``progress(done, total)``.
    workers : int, optional
        Local processes (default: every core).
    seeds : int
        Noise seeds per noisy scenario, in [1, 1000].

    Returns
    -------
    TuneResult
        The start, the best constants and the search's history.
    """
    from .parallel import can_fork, check_worker_count, forked_pool

    check_worker_count(workers)
    scns = check_tune_request(controller, scenarios, max_evals, seeds)
    max_evals, seeds = int(max_evals), int(seeds)
    tn = _tunables()[controller]
    n_workers = min(int(workers) if workers is not None else (os.cpu_count() or 1), len(scns))
    if n_workers == 1 or not can_fork():
        return _tune(scns, controller, tn, max_evals, progress, None, seeds)
    _TUNING.update(scenarios=scns, run=tn.run, seeds=seeds)
    try:
        with forked_pool(n_workers, "the tuning stops") as pool:
            return _tune(scns, controller, tn, max_evals, progress, pool, seeds)
    finally:
        _TUNING.clear()


def _tune(scns, controller, tn, max_evals, progress, pool, seeds: int = 1) -> TuneResult:
    """:func:`tune`'s search, each evaluation's scenarios simulated on ``pool`` (or here)."""
    from scipy.optimize import minimize

    refs = {s.id: run_metrics(s, "pi", seeds=seeds) for s in scns}
    ref = {k: v[0] for k, v in refs.items()}
    ref_tv = {k: max(v[1], 1e-9) for k, v in refs.items()}
    for sid, v in ref.items():
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"scenario {sid!r}: the paper's PI gives ISE {v!r}, which cannot scale the objective")
    history: list[dict] = []

    def evaluate(z):
        values = tuple(float(v) for v in np.exp(z))
        parts, tvs = {}, {}
        try:
            controls = [with_constants(s.control, tn.keys, values) for s in scns]
        except ValueError:  # outside the constants' ranges
            parts = {s.id: math.inf for s in scns}
            tvs = dict(parts)
        else:
            if pool is None:
                results = [run_metrics(s, tn.run, c, seeds) for s, c in zip(scns, controls)]
            else:
                results = [f.result() for f in [pool.submit(_evaluate_in_worker, i, c)
                                                for i, c in enumerate(controls)]]
            for s, (ise, tv) in zip(scns, results):
                parts[s.id], tvs[s.id] = ise, tv
        obj = sum(parts[s.id] / ref[s.id] + TV_WEIGHT * tvs[s.id] / ref_tv[s.id] for s in scns)
        history.append({"constants": dict(zip(tn.keys, values)), "objective": obj, "ise": parts, "tv": tvs})
        if progress is not None:
            progress(len(history), max_evals)
        return obj if math.isfinite(obj) else 1e300

    z0 = np.log(np.asarray(tn.start, dtype=float))
    n = len(z0)
    rng = np.random.default_rng(2007)
    starts = max(1, min(STARTS, max_evals // (4 * (n + 1))))  # each start needs a few simplex moves
    points = [z0] + [z0 + rng.uniform(-1.0, 1.0, n) for _ in range(STARTS - 1)]
    points = points[:starts]
    per = max_evals // starts
    for k, zs in enumerate(points):
        budget = per if k < starts - 1 else max_evals - len(history)
        simplex = np.vstack([zs] + [zs + 0.5 * np.eye(n)[i] for i in range(n)])
        before = len(history)
        minimize(evaluate, zs, method="Nelder-Mead",
                 options={"maxfev": budget, "initial_simplex": simplex, "xatol": 1e-3, "fatol": 1e-9})
        del history[before + budget:]
    history = history[:max_evals]
    best = min(history, key=lambda h: h["objective"])
    first = history[0]
    return TuneResult(controller, tuple(s.id for s in scns), tn.keys, first["constants"], best["constants"],
                      first["objective"], best["objective"], first["ise"], best["ise"], ref, len(history),
                      history, seeds)


def pi_ise(scenario: Scenario, gain: float, integral_time: float) -> float:
    """ISE of the PI run of ``scenario`` with |K_c| = ``gain`` and tau_i = ``integral_time``."""
    return run_ise(scenario, "pi", replace(scenario.control, pi_gain=gain, pi_integral_time=integral_time))


def check_tune_pi_request(scenario: Scenario, max_evals: int = 60) -> None:
    """``ValueError`` naming what is wrong with a :func:`tune_pi` request (before any
    simulation: the command line's bad input)."""
    if scenario.kind != "control":
        raise ValueError(f"scenario {scenario.id!r} is of kind {scenario.kind!r}; tune-pi needs a control "
                         "scenario (fig8, fig9, fig10 or fig11)")
    if not (is_integer(max_evals) and 3 <= max_evals <= 10_000):
        raise ValueError(f"max_evals = {max_evals!r} is outside the allowed range [3, 10000]")


def tune_pi(scenario: Scenario, *, max_evals: int = 60, progress=None) -> dict:
    """Minimise the PI's ISE over (log ``|K_c|``, log tau_i) by Nelder-Mead from the paper's values.

    Returns the paper's and the optimal settings with their ISE, and the evaluations made.

    Parameters
    ----------
    scenario : Scenario
        A control scenario with a PI run.
    max_evals : int
        Simulations at most.
    progress : callable, optional
        ``progress(done, total)``.

    Returns
    -------
    dict
        ``scenario``, ``paper`` and ``optimal`` constants with their ISE, ``evaluations``,
        ``converged`` and the ``history``.
    """
    from scipy.optimize import minimize

    check_tune_pi_request(scenario, max_evals)
    max_evals = int(max_evals)
    c = scenario.control
    history = []

    def f(z):
        k, ti = float(np.exp(z[0])), float(np.exp(z[1]))
        v = pi_ise(scenario, k, ti)
        history.append({"gain": k, "integral_time_min": ti, "ise": v})
        if progress is not None:
            progress(len(history), max_evals)
        return v

    z0 = np.log([c.pi_gain, c.pi_integral_time])
    res = minimize(f, z0, method="Nelder-Mead",
                   options={"maxfev": max_evals, "xatol": 1e-3, "fatol": 1e-9,
                            "initial_simplex": np.array([z0, z0 + [0.5, 0.0], z0 + [0.0, 0.5]])})
    best = min(history, key=lambda h: h["ise"])
    return {"scenario": scenario.id,
            "paper": {"gain": c.pi_gain, "integral_time_min": c.pi_integral_time, "ise": history[0]["ise"]},
            "optimal": best, "evaluations": len(history), "converged": bool(res.success),
            "history": history}
