"""Running a declared scenario and writing its files."""

from __future__ import annotations

import functools
import platform
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from .. import __version__
from ..column.config import describe
from ..estimation.calibration import Calibration
from ..io import output_folder, safe_name, save_figure, write_csv, write_json
from ..metrics import startup_metrics
from ..simulation.engine import BatchStopped, Plant, startup_inputs
from ..simulation.events import RunStatus
from ..simulation.integrators import IntegrationError, Tolerances
from .base import CONTROLLERS, Scenario


def software_versions() -> dict:
    """Versions of Python and of the libraries the results depend on."""
    return dict(_versions())


@functools.lru_cache(maxsize=1)
def _versions() -> tuple:
    import importlib.metadata as md

    out = {"batchstill": __version__, "python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("numpy", "scipy", "numba", "scikit-sundae", "pandas", "matplotlib"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    return tuple(out.items())


@dataclass
class ScenarioOutcome:
    """What a scenario produced: time series by file name, metrics, figures by file name.

    Attributes
    ----------
    scenario : Scenario
        What was run.
    timeseries : dict of str to pandas.DataFrame
        The time series by file name (``timeseries.csv``, ``timeseries_<run>.csv``).
    metrics : dict
        Everything ``metrics.json`` holds (``docs/output.md``).
    figures : dict
        Figures by file name.
    message : str or None
        Why a run ended early, if one did.
    status : RunStatus
        How the scenario ended: the worst of its runs' (or the startup's, if it stopped).
    run_status : dict of str to RunStatus
        How each production run ended.
    """

    scenario: Scenario
    timeseries: dict[str, pd.DataFrame]
    metrics: dict
    figures: dict = field(default_factory=dict)
    message: str | None = None
    status: RunStatus = RunStatus.OK
    run_status: dict = field(default_factory=dict)

    def write(self, out_dir, *, lock: bool = True, figure_format: str = "png") -> list[Path]:
        """Write every file into ``out_dir`` as one folder (built aside and swapped in with a
        ``manifest.json``; see :func:`batchstill.io.output_folder`); returns the final paths.

        File names come from the run names and the scenario id made safe
        (:func:`batchstill.io.safe_name`): they never leave ``out_dir``.  ``lock=False`` when
        the caller already holds the folder's lock.  ``figure_format``: ``"png"``, ``"svg"`` or
        ``"pdf"``.

        Parameters
        ----------
        out_dir : str or path-like
            The output folder.
        lock : bool
            Take the folder's lock.
        figure_format : {"png", "svg", "pdf"}
            The figures' format.

        Returns
        -------
        list of pathlib.Path
            The files written.
        """
        out = Path(out_dir)
        names = []
        with output_folder(out, lock=lock, extra={"scenario": self.scenario.id}) as staging:
            self.write_into(staging, names, figure_format=figure_format)
        return [out / n for n in names]

    def write_into(self, folder, names: list | None = None, *, figure_format: str = "png",
                   png_too: bool = False) -> list[Path]:
        """Write every file into ``folder`` directly (each file atomically); figures in
        ``figure_format`` (and also as PNG with ``png_too``, for a report to show)."""
        from ..io import FIGURE_FORMATS

        if figure_format not in FIGURE_FORMATS:
            raise ValueError(f"figure_format = {figure_format!r} is not one of {FIGURE_FORMATS}")
        folder = Path(folder)
        names = [] if names is None else names
        paths = []
        for name, df in self.timeseries.items():
            paths.append(write_csv(folder / safe_name(name), df))
        paths.append(write_json(folder / "metrics.json", self.metrics))
        for name, fig in list(self.figures.items()):
            stem = safe_name(Path(name).stem)
            extra = png_too and figure_format != "png"
            paths.append(save_figure(folder / f"{stem}.{figure_format}", fig, close=not extra))
            if extra:
                paths.append(save_figure(folder / f"{stem}.png", fig))
        self.figures = {}
        names += [p.name for p in paths]
        return paths


def run_scenario(scenario: Scenario, *, integrator: str = "cvode",
                 tolerances: Tolerances = Tolerances(), figures: bool = True,
                 controllers: dict | None = None, progress=None, startup_cache: dict | None = None,
                 series: bool = True) -> ScenarioOutcome:
    """Run ``scenario`` and return its outcome (nothing is written).

    ``controllers`` adds or replaces runs of a production scenario: a mapping from run name to
    a factory ``f(context) -> (controller or None, estimator or None)`` (see
    :class:`RunContext`), for plugging in a user's controller or estimator.  ``progress(text,
    fraction)``, if given, is told how far the production runs are.  ``startup_cache``: a dict
    in which finished startups are kept and reused by later calls whose startup is the same
    (column, charge, heat input, t_p, output interval, integrator, tolerances) -- a sweep's runs
    that vary only production parameters share one startup.  ``series=False``: a production
    scenario's outcome keeps no time series (its ``timeseries`` holds none, and ``figures`` is
    ignored); the metrics are the same numbers, computed from the runs' arrays without building
    the tables -- what a sweep or a tuner needs, at less cost.

    Parameters
    ----------
    scenario : Scenario
        What to run.
    integrator : {"cvode", "scipy"}
        The fast path (CVODE with the compiled model) or the reference (numpy and ``solve_ivp``).
    tolerances : Tolerances
        Integration accuracy.
    figures, series : bool
        Whether to draw the scenario's figure and keep the time series.
    controllers : dict, optional
        Run name -> factory ``f(context) -> (controller, estimator)``.
    progress : callable, optional
        ``progress(text, fraction)``.
    startup_cache : dict, optional
        Startups kept and reused between calls.

    Returns
    -------
    ScenarioOutcome
        The time series, the metrics, the figures and the message of an early end.
    """
    for name, flag in (("figures", figures), ("series", series)):
        if not isinstance(flag, (bool, np.bool_)):
            raise ValueError(f"{name} = {flag!r:.60} must be True or False")
    figures, series = bool(figures), bool(series)
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario = {scenario!r:.60} must be a Scenario (batchstill.scenarios.get_scenario"
                        f"({scenario!r:.20}) gives a built-in one)" if isinstance(scenario, str) else
                        f"scenario = {scenario!r:.60} must be a Scenario")
    if not isinstance(tolerances, Tolerances):
        raise TypeError(f"tolerances = {tolerances!r:.60} must be a Tolerances")
    _check_plugins(controllers)
    if scenario.kind == "startup":
        return _run_startup(scenario, integrator, tolerances, figures)
    return _run_production(scenario, integrator, tolerances, figures and series, controllers or {}, progress,
                           startup_cache, series)


_FACTORY = "a function f(context) -> (controller or None, estimator or None)"


def _check_plugins(controllers) -> None:
    """``run_scenario``'s ``controllers``: ``ValueError`` naming the entry unless it maps run
    names to factories (before anything is computed)."""
    if controllers is None:
        return
    if not isinstance(controllers, Mapping):
        raise ValueError(f"controllers = {controllers!r:.60} must be a mapping from run names to factories "
                         f"({_FACTORY})")
    for name, factory in controllers.items():
        if not (isinstance(name, str) and name):
            raise ValueError(f"controllers: the run name {name!r:.60} must be a non-empty string")
        if not callable(factory):
            raise ValueError(f"controllers[{name!r}] = {factory!r:.60} must be {_FACTORY}")


def _plugin_run(name: str, factory, ctx):
    """The (controller, estimator) a user's factory makes, checked: each None or an object with
    ``start`` and ``update`` methods (``ValueError`` naming the run otherwise)."""
    made = factory(ctx)
    if not (isinstance(made, (tuple, list)) and len(made) == 2):
        raise ValueError(f"controllers[{name!r}] returned {made!r:.60}; a factory returns "
                         "(controller or None, estimator or None)")
    for role, obj in zip(("controller", "estimator"), made):
        if isinstance(obj, type):
            raise ValueError(f"controllers[{name!r}]: the {role} {obj!r:.60} is a class; the factory returns "
                             "an instance of it")
        missing = [m for m in ("start", "update") if not callable(getattr(obj, m, None))]
        if obj is not None and missing:
            raise ValueError(f"controllers[{name!r}]: the {role} {obj!r:.60} has no method "
                             f"{' or '.join(missing)} (see batchstill.control.base.Controller and "
                             "batchstill.estimation.base.Estimator)")
    return made


def _last_row(plant) -> dict:
    """``V_NT``, ``Vy`` and ``k_B`` of a plant's last recorded row (the plant's current time,
    state and inputs: the values its time series has), without building a table."""
    from ..column.layout import I_V, I_Y, S_KB

    nt = plant.column.n_trays
    out, scal = plant.internals_now()
    V_NT, y_NT = float(out[I_V, nt]), float(out[I_Y, nt])
    return {"V_NT": V_NT, "Vy": V_NT * y_NT, "k_B": float(scal[S_KB])}


#: A flow [mol/min] below minus this is negative (zero heat input gives flows of rounding size).
_NO_FLOW = 1e-6


class _NoVapourAtTop(Exception):
    """The startup reached t_p with a negative vapour flow at the top (see
    :func:`_no_vapour_at_top`)."""


def _no_vapour_at_top(plant, V_NT: float) -> str:
    """The failure of a startup that reached t_p with a negative vapour flow at the top (the
    energy balances condense all the vapour below, and the model, without vapour holdup, gives
    a negative flow there): the time and the cause, with the first recorded row where it
    began."""
    ts = plant.result().timeseries
    bad = ts.index[ts["V_NT"].to_numpy() < -_NO_FLOW]
    since = f"; first at t = {ts['t_min'][bad[0]]:.3f} min" if len(bad) else ""
    return (f"at t = {plant.t:.3f} min (the start of production): the vapour flow to the condenser "
            f"V_NT = {V_NT:.4g} mol/min is negative{since}. The trays' energy balances condense all "
            "the vapour from the still below the top, outside what the model holds (no negative flow); "
            "look at the heat input and the enthalpy data (heat capacities, heats of vaporisation)")


def _title(scn: Scenario) -> str:
    """A figure's title: the scenario's own, with the paper's figure as a reference."""
    ref = f" (cf. Jana 2007, {scn.figure})" if scn.figure not in ("", "-") else ""
    return f"batchstill, scenario {scn.id}: {scn.title}{ref}"


def _meta(scenario: Scenario, integrator: str, tolerances: Tolerances) -> dict:
    return {
        "scenario": scenario.id, "figure": scenario.figure, "title": scenario.title,
        "integrator": integrator, "rtol": tolerances.rtol, "atol": tolerances.atol,
        "versions": software_versions(),
        "configuration": {"column": describe(scenario.column), "charge": describe(scenario.charge),
                          "operation": describe(scenario.operation)},
    }


def _run_startup(scn: Scenario, integrator: str, tol: Tolerances, figures: bool) -> ScenarioOutcome:
    col, op = scn.column, scn.operation
    t_p = op.production_start
    plant = Plant(col, scn.charge, integrator=integrator, tolerances=tol)
    u = startup_inputs(col, op)
    message, status = None, RunStatus.OK
    try:
        plant.advance(t_p, u, scn.output_interval)
    except BatchStopped as err:
        message, status = str(err), RunStatus.STOPPED
    except IntegrationError as err:
        message, status = str(err), RunStatus.FAILED
    result = plant.result()
    ts = result.timeseries
    drum = col.drum
    metrics = {"meta": _meta(scn, integrator, tol), "completed": message is None, "message": message,
               "conservation": result.conservation()}
    if message is None:
        # continue at total reflux to the asymptote (not written to the time series)
        try:
            y_inf = plant.advance(scn.asymptote_horizon, u, scn.asymptote_horizon - t_p)
            x_D_inf = y_inf[col.n_stages + drum] / y_inf[drum]
        except (BatchStopped, IntegrationError):
            x_D_inf = float("nan")
        i = len(ts) - 1
        metrics["startup"] = startup_metrics(
            ts["t_min"], ts[f"x_{drum}"], ts["x_0"], t_p=t_p, x_D_inf=x_D_inf,
            Vy_at_tp=ts["Vy"].iloc[i], kB_at_tp=ts["k_B"].iloc[i])
        metrics["startup"]["paper"] = {"x_D_end": 0.87, "steady_state_min": 140.0,
                                       "Vy_at_tp": 118.12, "kB_at_tp": 2.395}
        metrics["startup"]["tray_holdup_mean_at_tp"] = float(
            np.mean([ts[f"m_{k}"].iloc[i] for k in range(1, col.n_trays + 1)]))
    figs = {}
    if figures:
        from ..plots import startup_figure

        ss = metrics.get("startup", {}).get("steady_state_min")
        figs[f"{scn.id}.png"] = startup_figure(ts, n_stages=col.n_stages, t_p=t_p, steady_state_min=ss,
                                               title=_title(scn))
    return ScenarioOutcome(scn, {"timeseries.csv": ts}, metrics, figs, message, status)


@dataclass(frozen=True)
class RunContext:
    """What a controller/estimator factory gets: the scenario and the state at t_p.

    Attributes
    ----------
    scenario : Scenario
    reflux_bias : float
        V_NT(t_p) - D_s [mol/min]: the open-loop reflux and the PI bias.
    true_Vy, true_kB : float
        True V_NT·y_NT [mol/min] and k_B at t_p (for "estimates start at the true values").
    Vy0, kB0 : float
        The initial estimates the scenario declares (the true values if it declares none).
    calibration : Calibration or None
        The instruments' calibration at total reflux over the startup's last
        ``controller.cgmc.calibration_time`` minutes
        (:func:`batchstill.estimation.calibration.calibrate`), with the run's noise seed; made
        where ``cgmc_ase`` runs, else None.
    """

    scenario: Scenario
    reflux_bias: float
    true_Vy: float
    true_kB: float
    Vy0: float
    kB0: float
    calibration: Calibration | None = None

    def ase(self):
        """The paper's ASE with the scenario's gains and initial estimates."""
        from ..estimation.ase import AdaptiveStateEstimator

        return AdaptiveStateEstimator(self.scenario.column.mixture, Vy0=self.Vy0, kB0=self.kB0,
                                      tuning=self.scenario.ase)


def builtin_run(name: str, ctx: RunContext):
    """``(controller, estimator)`` of a built-in run name (see :data:`~batchstill.scenarios.CONTROLLERS`).

    Parameters
    ----------
    name : str
        A built-in run: ``open_loop``, ``gmc_ase``, ``cgmc_ase``, ``pi`` or ``pi_tuned``.
    ctx : RunContext
        The scenario and the state at t_p.

    Returns
    -------
    tuple
        The controller (None in open loop) and the estimator (None for a PI).
    """
    from ..control import CascadeGMC, GMCController, OutputLimits, PIController

    scn = ctx.scenario
    c = scn.control
    lim = OutputLimits(0.0, scn.operation.reflux_max)
    if name == "open_loop":
        return None, ctx.ase()
    if name == "gmc_ase":
        return GMCController(K1=c.gmc_K1, K2=c.gmc_K2, limits=lim), ctx.ase()
    if name == "cgmc_ase":
        col = scn.column
        return (CascadeGMC(col.mixture, col.pressure, col.murphree_efficiency, tuning=c.cgmc, limits=lim),
                c.cgmc.observer(col.mixture, col.pressure, col.murphree_efficiency, ctx.calibration))
    if name in ("pi", "pi_tuned"):
        gain, ti = (c.pi_gain, c.pi_integral_time) if name == "pi" else (c.pi_tuned_gain, c.pi_tuned_integral_time)
        # physical: more reflux when the distillate is too lean; paper: the literal K_c < 0
        direction = 1 if c.pi_direction == "physical" else -1
        ceiling = "V_NT" if c.reflux_ceiling == "condensate" else None
        return PIController(gain=gain, integral_time=ti, limits=lim, direction=direction, ceiling=ceiling,
                            name=name), None
    raise ValueError(f"unknown controller {name!r}; built-in runs are open_loop, "
                     + ", ".join(CONTROLLERS))


def _run_production(scn: Scenario, integrator: str, tol: Tolerances, figures: bool,
                    extra: dict, progress=None, startup_cache: dict | None = None,
                    keep_series: bool = True) -> ScenarioOutcome:
    from ..simulation.simulator import Simulator

    op = scn.operation
    sim = Simulator(scn, integrator=integrator, tolerances=tol)
    metrics = {"meta": _meta(scn, integrator, tol), "runs": {}}
    metrics["meta"]["schedule"] = describe(scn.schedule)
    metrics["meta"]["control_interval_min"] = scn.control_interval
    metrics["meta"]["actuation"] = scn.actuation
    key = (scn.column, scn.charge, op.heat_input, op.production_start, scn.output_interval, integrator, tol)
    if startup_cache is not None and key in startup_cache:
        sim.use_startup(startup_cache[key])
    try:
        base = sim.startup()
        start = _last_row(base)
        if start["V_NT"] < -_NO_FLOW:
            raise _NoVapourAtTop(_no_vapour_at_top(base, start["V_NT"]))
        if startup_cache is not None:
            startup_cache[key] = base
    except (BatchStopped, IntegrationError, _NoVapourAtTop) as err:
        return _startup_stopped(scn, sim, metrics, err, figures,
                                RunStatus.STOPPED if isinstance(err, BatchStopped) else RunStatus.FAILED)
    R_s = float(start["V_NT"]) - op.distillate_flow
    Vy0, kB0 = scn.estimator_initial or (float(start["Vy"]), float(start["k_B"]))
    names = list(scn.controllers) + [n for n in extra if n not in scn.controllers]
    cal = _calibration(scn, base) if "cgmc_ase" in names else None
    ctx = RunContext(scn, R_s, float(start["Vy"]), float(start["k_B"]), Vy0, kB0, cal)
    metrics["meta"]["at_t_p"] = {"reflux_bias": R_s, "true_Vy": ctx.true_Vy, "true_kB": ctx.true_kB,
                                 "Vy0": Vy0, "kB0": kB0}
    if cal is not None:
        metrics["meta"]["at_t_p"]["calibration"] = cal.summary()
    series, messages, statuses = {}, [], {}
    seeds = _seeds(scn)
    for i, name in enumerate(names):
        controller, estimator = _plugin_run(name, extra[name], ctx) if name in extra else builtin_run(name, ctx)
        tick = None if progress is None else (
            lambda f, i=i, name=name: progress(name, (i + f) / len(names)))
        run, ts, message, statuses[name] = _one_run(scn, sim, controller, estimator, R_s, tick, keep_series)
        if keep_series:
            series[name] = ts
        if len(seeds) > 1:
            run["over_seeds"] = _over_seeds(scn, sim, base, ctx, name, extra, R_s, run, seeds)
        metrics["runs"][name] = run
        if message:
            messages.append(f"{name}: {message}")
    metrics["completed"] = not messages
    metrics["message"] = "; ".join(messages) or None
    if not keep_series:
        files = {}
    elif scn.kind == "estimator" and len(names) == 1:
        files = {"timeseries.csv": series[names[0]]}
    else:
        files = {f"timeseries_{n}.csv": series[n] for n in names}
    figs = _production_figures(scn, series, names) if figures else {}
    return ScenarioOutcome(scn, files, metrics, figs, metrics["message"], RunStatus.worst(statuses.values()),
                           statuses)


def _calibration(scn: Scenario, startup, seed: int | None = None):
    """The thermometers' calibration over the last minutes of ``startup`` (a Plant at t_p),
    with the noise of ``seed`` (default the scenario's)."""
    from ..estimation.calibration import calibrate

    t, y = startup.states()
    noise = scn.schedule.noise if seed is None else replace(scn.schedule.noise, seed=seed)
    return calibrate(scn.column, t, y, window=scn.control.cgmc.calibration_time, noise=noise,
                     faults=scn.schedule.faults)


#: The metrics a run's ``over_seeds`` summarises.
SEED_METRICS = ("ise", "iae", "max_abs_error", "reflux_total_variation", "time_at_bound_min", "reflux_swings",
                "distillate_on_spec_mol", "distillate_at_spec_mol", "distillate_mol")


def _seeds(scn: Scenario) -> list[int]:
    """The noise seeds a control scenario runs: ``noise_seeds`` from the scenario's seed on,
    or the scenario's alone (no noise, or an estimator scenario)."""
    s = scn.schedule.noise
    if scn.kind != "control" or not s.active:
        return [s.seed]
    return [s.seed + k for k in range(scn.noise_seeds)]


def _over_seeds(scn, sim, startup, ctx, name, extra, R_s, first: dict, seeds: list[int]) -> dict:
    """Run ``name`` again with each further seed (a calibration of its own each, the same
    startup) and summarise :data:`SEED_METRICS` over all seeds: ``{"seeds", "completed",
    "median": {...}, "p90": {...}, "max": {...}}``."""
    rows, done = [first], [bool(first["completed"])]
    for seed in seeds[1:]:
        c = replace(ctx, calibration=_calibration(scn, startup, seed) if ctx.calibration is not None else None)
        controller, estimator = _plugin_run(name, extra[name], c) if name in extra else builtin_run(name, c)
        run, _, _, _ = _one_run(scn, sim, controller, estimator, R_s, None, False, seed=seed)
        rows.append(run)
        done.append(bool(run["completed"]))
    out = {"seeds": list(seeds), "completed": sum(done)}
    for label, q in (("median", 50.0), ("p90", 90.0), ("max", 100.0)):
        out[label] = {k: float(np.percentile([float(r[k]) for r in rows], q)) for k in SEED_METRICS}
    return out


def _startup_stopped(scn: Scenario, sim, metrics: dict, err, figures: bool, status: RunStatus) -> ScenarioOutcome:
    """The outcome of a production scenario whose startup did not reach t_p: its time series
    and figure up to the event."""
    metrics.update(completed=False, message=f"startup: {err}")
    partial = sim.startup_record
    files, figs = {}, {}
    if partial is not None:
        res = partial.result()
        metrics["conservation"] = res.conservation()
        files["timeseries_startup.csv"] = res.timeseries
        if figures:
            from ..plots import startup_figure

            figs[f"{scn.id}.png"] = startup_figure(res.timeseries, n_stages=scn.column.n_stages,
                                                   t_p=scn.operation.production_start, steady_state_min=None,
                                                   title=_title(scn) + " (startup only)")
    return ScenarioOutcome(scn, files, metrics, figs, metrics["message"], status)


def _one_run(scn: Scenario, sim, controller, estimator, R_s: float, tick, keep_series: bool,
             seed: int | None = None):
    """``(metrics, series, message, status)`` of one run of a production scenario from the
    simulator's startup (the series a table, or the columns without one), with the noise of
    ``seed`` (default the scenario's)."""
    from ..metrics import estimator_metrics, run_metrics
    from ..simulation.simulator import run_closed_loop

    col, op, t_p = scn.column, scn.operation, scn.operation.production_start
    sim.reset(seed)
    out = run_closed_loop(sim, controller=controller, estimator=estimator, open_loop_reflux=R_s, progress=tick)
    ts = out.timeseries() if keep_series else out.columns()
    run = {"completed": out.message is None, "message": out.message,
           "controller_fallbacks": out.controller_fallbacks, "events": [str(e) for e in out.events[:200]]}
    run.update(run_metrics(ts, drum=col.drum, t_p=t_p, dt=scn.control_interval,
                           reflux_bounds=(0.0, op.reflux_max), m_D_ref=col.drum_holdup,
                           t_assess=scn.assessment_start))
    c = out.plant.conservation()
    run["conservation_total_rel_error"] = c["total_rel_error"]
    run["conservation_ethanol_rel_error"] = c["ethanol_rel_error"]
    if estimator is not None:
        production = np.asarray(ts["t_min"], dtype=float) >= t_p - 1e-9
        run["estimator"] = estimator_metrics(
            *(np.asarray(ts[c], dtype=float)[production] for c in ("t_min", "Vy_hat", "Vy", "kB_hat", "k_B")), t_p=t_p,
            change_times=[t for t, _ in scn.schedule.heat_input + scn.schedule.efficiency
                          + scn.schedule.pressure + scn.schedule.setpoint[1:]])
    return run, ts, out.message, out.status


def _production_figures(scn: Scenario, series: dict, names: list) -> dict:
    """The scenario's figure: the estimator's, or the runs side by side."""
    from ..plots import comparison_figure, estimator_figure

    col, op, title = scn.column, scn.operation, _title(scn)
    if scn.kind == "estimator":
        return {f"{scn.id}.png": estimator_figure(series[names[0]], drum=col.drum, t_p=op.production_start,
                                                  title=title, schedule=scn.schedule)}
    return {f"{scn.id}.png": comparison_figure(series, drum=col.drum, t_p=op.production_start, title=title,
                                               reflux_max=op.reflux_max, noisy=scn.schedule.noise.active)}
