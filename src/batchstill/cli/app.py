"""The commands of the ``batchstill`` command line (a thin layer over the library)."""

from __future__ import annotations

import json
import os
from contextlib import contextmanager
from enum import Enum
from pathlib import Path
from typing import Optional

import typer

from .. import __version__
from ..parallel import MAX_WORKERS
from .common import STATE, UserError, output_target, running

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, rich_markup_mode=None,
                  context_settings={"help_option_names": ["-h", "--help"]},
                  help="Simulate, estimate and control batch distillation columns "
                       "(reproduction of Jana 2007, ISA Trans. 46:49-57).")

def _version(value: bool):
    if value:
        typer.echo(f"batchstill {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(ctx: typer.Context,
          version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="print the version and exit"),
          quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bars and no notes on stderr "
                                                                 "(warnings and errors are still printed)")):
    """Simulate, estimate and control batch distillation columns (reproduction of Jana 2007)."""
    STATE["quiet"] = quiet
    sub = ctx.invoked_subcommand
    # said when the command starts computing (running()), so that bad input stays one line
    STATE["compile_note"] = (not quiet and sub in ("run", "reproduce", "bench", "tune", "tune-pi", "sweep")
                             and not _kernels_cached())


def _kernels_cached() -> bool:
    """Whether numba's cache holds the compiled column kernel (else the first run compiles it)."""
    import importlib.util

    cache_dir = os.environ.get("NUMBA_CACHE_DIR")
    if cache_dir:
        return any(Path(cache_dir).rglob("kernel.*.nbi"))
    spec = importlib.util.find_spec("batchstill.column.kernel")
    if spec is None or spec.origin is None:
        return True
    here = Path(spec.origin).parent / "__pycache__"
    return any(here.glob("kernel.*.nbi")) or not os.access(Path(spec.origin).parent, os.W_OK)


def _check_out_dir(path, option: str = "--out") -> Path:
    """Refuse an output folder that cannot be one, before anything is computed."""
    from ..io import check_output_folder

    try:
        p = check_output_folder(path, option)
    except ValueError as err:
        raise UserError(str(err)) from None
    output_target(option, p)
    return p


@contextmanager
def _locked(out: Path):
    """Hold the output folder's lock for the whole command (bad input, exit 2, if it is taken)."""
    from ..io import FolderBusy, folder_lock

    try:
        lock = folder_lock(out)
        lock.__enter__()
    except FolderBusy as err:
        raise UserError(str(err)) from None
    try:
        yield out
    finally:
        lock.__exit__(None, None, None)


def _check_file_target(path: Path, option: str, suffixes: tuple[str, ...]) -> None:
    """Refuse a file path that cannot be written (a folder, an unknown suffix), before computing."""
    if str(path) in ("", "."):
        raise UserError(f"{option} is empty: name the file")
    if path.is_dir():
        raise UserError(f"{option} {path} is a folder; name a file")
    if suffixes and path.suffix.lower() not in suffixes:
        raise UserError(f"{option} {path}: the file name must end in one of {', '.join(suffixes)}")
    from ..io import check_parents

    try:
        check_parents(path, option)
    except ValueError as err:
        raise UserError(str(err)) from None
    output_target(option, path)


class Fmt(str, Enum):
    json = "json"
    csv = "csv"
    table = "table"


class WilsonSet(str, Enum):
    fitted = "fitted"
    chemsep = "chemsep"


class FigureFormat(str, Enum):
    png = "png"
    svg = "svg"
    pdf = "pdf"


class IntegratorName(str, Enum):
    cvode = "cvode"
    scipy = "scipy"


@app.command("list")
def list_scenarios():
    """List the scenarios with a one-line description."""
    from ..scenarios import SCENARIOS

    width = max(len(s.id) for s in SCENARIOS.values())
    fig = max(len(s.figure) for s in SCENARIOS.values())
    for s in SCENARIOS.values():
        typer.echo(f"{s.id:<{width}}  {s.figure:<{fig}}  {s.title}")


@app.command()
def run(scenario: Optional[str] = typer.Argument(None, metavar="SCENARIO", help="scenario id (see `batchstill list`)"),
        config: Optional[Path] = typer.Option(None, "--config", metavar="FILE", help="a scenario TOML file (see `batchstill config`)"),
        out: str = typer.Option("out", "--out", metavar="DIR", help="output folder (made whole or not at all; see docs/robustness.md)"),
        integrator: IntegratorName = typer.Option(IntegratorName.cvode, "--integrator", metavar="NAME", help="cvode (fast) or scipy (reference)"),
        rtol: float = typer.Option(1e-6, "--rtol", metavar="R", help="relative integration tolerance [-], 1e-14..1e-2"),
        atol: float = typer.Option(1e-6, "--atol", metavar="A", help="absolute integration tolerance [mol], 1e-14..1e-2"),
        figure_format: FigureFormat = typer.Option(FigureFormat.png, "--figure-format", metavar="FORMAT", help="png, svg or pdf")):
    """Run one scenario (built-in, or from a TOML file) and write its files into OUT.

    A batch that ends at a physical event (a tray dries out, the still runs dry) is a result:
    its files are written, a warning names the time and the cause, and the exit status is 0.
    A failure during the run (the solver, an estimator or controller) exits with status 1
    (files up to then are written); bad input with status 2, before anything is computed.
    """
    from ..configfile import load_scenario
    from ..scenarios import get_scenario
    from ..scenarios.runner import run_scenario
    from ..simulation.events import RunStatus
    from ..simulation.integrators import Tolerances

    if (scenario is None) == (config is None):
        raise UserError("give either a scenario id or --config FILE.toml (not both)")
    tol = Tolerances(rtol, atol)
    out = _check_out_dir(out)
    scn = load_scenario(config) if config is not None else get_scenario(scenario)
    from rich.console import Console
    from rich.progress import Progress

    console = Console(stderr=True)
    with _locked(out), running():
        with Progress(console=console, transient=True, disable=STATE["quiet"] or not console.is_terminal) as prog:
            task = prog.add_task(f"running {scn.id}", total=1.0)
            outcome = run_scenario(scn, integrator=integrator.value, tolerances=tol,
                                   progress=lambda name, f: prog.update(task, completed=f,
                                                                        description=f"{scn.id}: {name}"))
        paths = outcome.write(out, lock=False, figure_format=figure_format.value)
    for p in paths:
        typer.echo(str(p))
    if not STATE["quiet"]:
        for name, r in outcome.metrics.get("runs", {}).items():
            for ev in r.get("events", [])[:5]:
                typer.echo(f"note: {name}: {ev}", err=True)
    if outcome.message:
        failed = outcome.status is RunStatus.FAILED
        typer.echo(f"{'error' if failed else 'warning'}: {outcome.message} (everything up to then is written)",
                   err=True)
        if failed:
            raise typer.Exit(1)


@app.command()
def config(scenario: str = typer.Argument(..., metavar="SCENARIO", help="scenario id (see `batchstill list`)")):
    """Print the complete, commented TOML of a built-in scenario (every parameter with its unit)."""
    from ..configfile import scenario_to_toml
    from ..scenarios import get_scenario

    typer.echo(scenario_to_toml(get_scenario(scenario)), nl=False)


def _parse_x(text: str) -> list[float]:
    try:
        xs = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"--x {text!r}: expected comma-separated numbers such as 0.1,0.2,0.3") from None
    if not xs:
        raise UserError("--x: no composition given")
    for v in xs:
        if not 0.0 <= v <= 1.0:
            raise UserError(f"--x: composition {v} is outside the allowed range [0, 1]")
    return xs


@app.command()
def vle(x: str = typer.Option("0,0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.9,1", "--x", metavar="LIST",
                              help="liquid mole fractions of ethanol, comma-separated, each in [0, 1]"),
        pressure: float = typer.Option(101325.0, "--pressure", metavar="PA", help="pressure [Pa], 1e3..1e7"),
        fmt: Fmt = typer.Option(Fmt.table, "--format", metavar="FORMAT", help="json, csv or table"),
        wilson: WilsonSet = typer.Option(WilsonSet.fitted, "--wilson", metavar="SET", help="Wilson parameter set"),
        plot: Optional[Path] = typer.Option(None, "--plot", metavar="FILE", help="also draw the T-x-y diagram into this file (.png, .svg or .pdf)")):
    """Bubble temperature [K] and vapour composition for each liquid composition."""
    from ..thermo.mixture import ethanol_water
    from ..thermo.vle import bubble_point, check_mixture

    from ..io import FIGURE_FORMATS

    xs = _parse_x(x)
    if plot is not None:
        _check_file_target(plot, "--plot", tuple("." + f for f in FIGURE_FORMATS))
    if not 1e3 <= pressure <= 1e7:
        raise UserError(f"--pressure {pressure} Pa is outside the allowed range [1000, 1e7] Pa")
    mix = ethanol_water(wilson.value)
    try:
        check_mixture(mix, pressure)
    except ValueError as err:
        raise UserError(f"--pressure {pressure:g} Pa: {err}") from None
    with running():
        bp = bubble_point(mix, xs, pressure)
    rows = [{"x": xi, "T_K": float(t), "y": float(yi)} for xi, t, yi in zip(xs, bp.T, bp.y)]
    if fmt is Fmt.json:
        typer.echo(json.dumps(rows))
    elif fmt is Fmt.csv:
        typer.echo("x,T_K,y")
        for r in rows:
            typer.echo(f"{r['x']:.6g},{r['T_K']:.6f},{r['y']:.6f}")
    else:
        typer.echo(f"{'x':>8} {'T_K':>10} {'T_C':>8} {'y':>8}")
        for r in rows:
            typer.echo(f"{r['x']:8.4f} {r['T_K']:10.4f} {r['T_K'] - 273.15:8.3f} {r['y']:8.4f}")
    if plot is not None:
        from ..io import save_figure
        from ..plots import txy_figure
        from ..thermo.fit import perry_ethanol_water

        data = perry_ethanol_water() if abs(pressure - 101325.0) < 1.0 else None
        with running():
            save_figure(plot, txy_figure(mix, pressure, data, label=f"(Wilson {wilson.value})"))
        if not STATE["quiet"]:
            typer.echo(f"wrote {plot}", err=True)


class FitFormat(str, Enum):
    text = "text"
    json = "json"
    toml = "toml"


@app.command("fit-wilson")
def fit_wilson_cmd(data_arg: Optional[str] = typer.Argument(None, metavar="DATA",
                                                          help="CSV with columns T_C (or T_K), x, y; or 'perry' for the "
                                                               "shipped Perry 1 atm ethanol/water table"),
                   data_opt: Optional[str] = typer.Option(None, "--data", metavar="DATA",
                                                          help="the same as the DATA argument (e.g. --data perry)"),
                   pressure: float = typer.Option(101325.0, "--pressure", metavar="PA", help="pressure of the data [Pa], 1e3..1e7"),
                   start: WilsonSet = typer.Option(WilsonSet.fitted, "--start", metavar="SET", help="starting parameter set (its volume ratio is kept)"),
                   fmt: FitFormat = typer.Option(FitFormat.text, "--format", metavar="FORMAT",
                                                 help="text, json, or toml (a [mixture.wilson] block for a config file)"),
                   as_json: bool = typer.Option(False, "--json", help="print JSON (same as --format json)")):
    """Fit Wilson a12, a21 [cal/mol] to isobaric VLE data (least squares on bubble T and y)."""
    from ..thermo.fit import fit_statistics, fit_warnings, fit_wilson, perry_ethanol_water, read_vle_csv
    from ..thermo.mixture import ethanol_water

    if (data_arg is None) == (data_opt is None):
        raise UserError("give the data once: a CSV file or 'perry', as DATA or with --data")
    data = data_arg if data_arg is not None else data_opt
    if not 1e3 <= pressure <= 1e7:
        raise UserError(f"--pressure {pressure} Pa is outside the allowed range [1000, 1e7] Pa")
    if data == "perry":
        if abs(pressure - 101325.0) > 1.0:
            raise UserError(f"--pressure {pressure:g} Pa: the Perry table is at 101325 Pa")
        d = perry_ethanol_water()
    else:
        d = read_vle_csv(Path(data), P=pressure)
    mix = ethanol_water(start.value)
    from ..thermo.fit import check_data

    check_data(mix, d)  # bad data is bad input (exit 2)
    with running():
        before = fit_statistics(mix, d)
        params, stats = fit_wilson(mix, d)
    warnings = fit_warnings(stats, at_bound=max(abs(params.a12), abs(params.a21)) >= 5e4 - 1.0)
    if as_json:
        fmt = FitFormat.json
    result = {"a12_cal_mol": params.a12, "a21_cal_mol": params.a21,
              "volume_ratio": mix.volume_ratio, "statistics": stats.as_dict(), "warnings": warnings,
              "start": {"set": start.value, "a12_cal_mol": mix.wilson.a12, "a21_cal_mol": mix.wilson.a21,
                        "statistics": before.as_dict()}}
    for w in warnings:
        typer.echo(f"warning: {w}", err=True)
    if fmt is FitFormat.json:
        typer.echo(json.dumps(result, indent=2))
        return
    if fmt is FitFormat.toml:
        src = params.source.replace("\\", "/").replace('"', "'")
        typer.echo(f"# batchstill fit-wilson: {stats.n_points} points at {pressure:.6g} Pa, mean |dT| = "
                   f"{stats.mean_abs_dT:.3f} K, mean |dy| = {stats.mean_abs_dy:.4f}")
        typer.echo("[mixture.wilson]")
        typer.echo(f"a12 = {params.a12!r}   # Wilson lambda12 - lambda11 [cal/mol]")
        typer.echo(f"a21 = {params.a21!r}   # Wilson lambda21 - lambda22 [cal/mol]")
        typer.echo(f"volume_ratio = {mix.volume_ratio!r}   # V2/V1 [-]")
        typer.echo(f'source = "{src}"')
        return
    typer.echo(f"data: {data} ({stats.n_points} points at {pressure:.0f} Pa)")
    typer.echo(f"Wilson a12 = {params.a12:.4f} cal/mol, a21 = {params.a21:.4f} cal/mol, V2/V1 = {mix.volume_ratio:.5f}")
    for label, st in (("fitted", stats), (f"start ({start.value})", before)):
        az = "none" if st.azeotrope_x is None else f"x = {st.azeotrope_x:.4f} at {st.azeotrope_T - 273.15:.2f} degC"
        typer.echo(f"{label:>16}: mean|dT| = {st.mean_abs_dT:.3f} K, max|dT| = {st.max_abs_dT:.3f} K, "
                   f"mean|dy| = {st.mean_abs_dy:.4f}, max|dy| = {st.max_abs_dy:.4f}, azeotrope {az}")


@app.command()
def bench(as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
          repeat: int = typer.Option(5, "--repeat", metavar="N", min=1, max=100, help="repetitions (best is reported)"),
          quick: bool = typer.Option(False, "--quick", help="only the startup and bubble-point figures")):
    """Time the fast and the reference paths, a closed-loop batch and the whole reproduction."""
    from ..bench import run_benchmarks

    with running():
        res = run_benchmarks(repeat, full=not quick)
    if as_json:
        typer.echo(json.dumps(res))
    else:
        for k, v in res.items():
            typer.echo(f"{k:>28}: {v}")


@app.command("tune-pi")
def tune_pi_cmd(scenario: str = typer.Argument(..., metavar="SCENARIO", help="a control scenario: fig8, fig9, fig10 or fig11"),
                max_evals: int = typer.Option(60, "--max-evals", metavar="N", min=3, max=10000, help="simulations at most"),
                as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Find the ISE-optimal PI settings on SCENARIO and report them beside the paper's."""
    from rich.progress import Progress

    from ..scenarios import get_scenario
    from ..tuning import check_tune_pi_request, tune_pi

    scn = get_scenario(scenario)
    try:
        check_tune_pi_request(scn, max_evals)
    except ValueError as err:
        raise UserError(str(err)) from None
    with running(), Progress(transient=True, disable=STATE["quiet"]) as prog:
        task = prog.add_task(f"tuning PI on {scenario}", total=max_evals)
        res = tune_pi(scn, max_evals=max_evals, progress=lambda n, total: prog.update(task, completed=n))
    if as_json:
        res.pop("history")
        typer.echo(json.dumps(res, indent=2))
        return
    p, o = res["paper"], res["optimal"]
    typer.echo(f"PI tuning on {scenario} ({res['evaluations']} simulations, ISE on the true x_D):")
    typer.echo(f"  paper:   |Kc| = {p['gain']:10.2f} mol/min, tau_i = {p['integral_time_min']:8.4f} min, ISE = {p['ise']:.6g}")
    typer.echo(f"  optimal: |Kc| = {o['gain']:10.2f} mol/min, tau_i = {o['integral_time_min']:8.4f} min, ISE = {o['ise']:.6g}")


@app.command("tune")
def tune_cmd(controller: str = typer.Argument(..., metavar="CONTROLLER", help="pi_tuned or cgmc_ase"),
             scenarios: str = typer.Option("servo,heat-step,efficiency-step,noisy-servo", "--scenarios", metavar="LIST",
                                           help="comma-separated control scenarios (built-in ids or TOML files) the objective sums over"),
             max_evals: int = typer.Option(400, "--max-evals", metavar="N", min=3, max=10000, help="simulations of the set at most"),
             as_json: bool = typer.Option(False, "--json", help="print JSON"),
             write: Optional[Path] = typer.Option(None, "--write", metavar="FILE", help="also write the constants as a TOML file"),
             workers: Optional[int] = typer.Option(None, "--workers", metavar="N", min=1, max=MAX_WORKERS,
                                                   help="local processes simulating an evaluation's scenarios side by "
                                                        "side (default: every core; 1: one process)"),
             seeds: int = typer.Option(1, "--seeds", metavar="N", min=1, max=1000,
                                       help="noise seeds each noisy scenario runs; the objective takes the medians "
                                            "(default 1: the scenario's own seed)")):
    """Tune CONTROLLER's constants on the benchmark (same optimiser, budget and objective for every
    controller; docs/cgmc.md) and print them as a [controller] TOML block."""
    from rich.progress import Progress

    from ..tuning import check_tune_request, tune

    names = [v.strip() for v in scenarios.split(",") if v.strip()]
    if write is not None:
        _check_file_target(write, "--write", (".toml",))
    try:
        check_tune_request(controller, tuple(names), max_evals, seeds)
    except ValueError as err:
        raise UserError(str(err)) from None
    # no refresh thread (the bar is refreshed at each evaluation), so that the workers can be
    # forked from this process
    with running(), Progress(transient=True, disable=as_json or STATE["quiet"], auto_refresh=False) as prog:
        task = prog.add_task(f"tuning {controller}", total=max_evals)
        res = tune(controller, scenarios=tuple(names), max_evals=max_evals, workers=workers, seeds=seeds,
                   progress=lambda n, total: prog.update(task, completed=n, refresh=True))
    _print_tuning(controller, res, as_json)  # the result first: a failed --write loses nothing
    if write is not None:
        from ..io import write_text

        with running():
            write_text(write, res.toml())


def _print_tuning(controller: str, res, as_json: bool) -> None:
    if as_json:
        typer.echo(json.dumps(res.as_dict(), indent=2))
        return
    typer.echo(f"{controller} tuned on {', '.join(res.scenarios)} ({res.evaluations} evaluations): "
               f"objective {res.objective_start:.4g} -> {res.objective_best:.4g}")
    for sid in res.scenarios:
        typer.echo(f"  {sid:>16}: ISE {res.ise_start[sid]:.4g} -> {res.ise_best[sid]:.4g} "
                   f"(paper PI {res.reference_ise[sid]:.4g})")
    typer.echo(res.toml(), nl=False)


@app.command()
def sweep(spec: Path = typer.Argument(..., metavar="SPEC.toml", help="the sweep file (docs: batchstill.sweep)"),
          out: str = typer.Option(..., "--out", metavar="DIR", help="output folder (resumable: finished runs are kept)"),
          scheduler: Optional[str] = typer.Option(None, "--scheduler", metavar="ADDRESS",
                                                  help="a Dask scheduler, e.g. tcp://127.0.0.1:8786 (default: local processes)"),
          workers: Optional[int] = typer.Option(None, "--workers", metavar="N", min=1, max=MAX_WORKERS,
                                                help="local processes (default: every core; not with --scheduler)")):
    """Run many batches of a scenario with varied parameters (Monte Carlo or grids) and write
    DIR/runs.parquet, DIR/summary.json and figures; the same command resumes an interrupted sweep."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn, TimeRemainingColumn

    from ..io import FolderBusy, check_parents
    from ..sweep import SchedulerRefused, check_scheduler_address, folder_problem, load_sweep, run_sweep

    sw = load_sweep(spec)
    if str(out) == "":
        raise UserError("--out is empty: name the output folder")
    o = Path(out)
    try:
        check_parents(o, "--out", include_self=True)  # a file on the way: nothing could be written
    except ValueError as err:
        raise UserError(str(err)) from None
    if (problem := folder_problem(sw, o)) is not None:
        raise UserError(f"--out {problem}")
    output_target("--out", o)
    if scheduler is not None and workers is not None:
        raise UserError("--workers sets the number of local processes; with --scheduler the cluster's "
                        "workers run the sweep: give one of the two")
    if scheduler is not None:
        try:
            check_scheduler_address(scheduler)  # its form; the scheduler is reached by run_sweep
        except ValueError as err:
            raise UserError(str(err)) from None
    console = Console(stderr=True)
    cols = ("{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), "left", TimeRemainingColumn())
    try:
        # local workers: no refresh thread (the sweep refreshes the bar every half second), so
        # that the workers can be forked from this process
        with running(), Progress(*cols, console=console, disable=STATE["quiet"] or not console.is_terminal,
                                 auto_refresh=bool(scheduler)) as prog:
            task = prog.add_task(f"sweep of {sw.base}", total=sw.runs)
            summary = run_sweep(sw, o, scheduler=scheduler, workers=workers,
                                progress=lambda n, total: prog.update(task, completed=n, refresh=not scheduler))
    except (FolderBusy, SchedulerRefused) as err:  # refused before anything was written
        raise UserError(str(err)) from None
    failed = {c: v.get("failed", 0) for c, v in summary["status"].items()}
    n_runs, n_c = sw.runs, len(sw.controllers)
    typer.echo(f"wrote {o / 'runs.parquet'} ({n_runs} run{'s' * (n_runs != 1)} x {n_c} controller{'s' * (n_c != 1)}) "
               f"and {o / 'summary.json'}")
    for c in sw.controllers:
        st = summary["metrics"]["ise"].get(c, {})
        if st.get("n"):
            typer.echo(f"  {c:>9}: ISE median {st['median']:.4g}, q05-q95 {st['q05']:.3g}-{st['q95']:.3g} ({st['n']} ok)")
    if any(failed.values()):
        typer.echo("warning: failed runs (recorded with their error in runs.parquet): "
                   + ", ".join(f"{c} {n}" for c, n in failed.items() if n), err=True)


@app.command()
def reproduce(out: str = typer.Option("reproduction", "--out", metavar="DIR", help="output folder"),
              integrator: IntegratorName = typer.Option(IntegratorName.cvode, "--integrator", metavar="NAME", help="cvode (fast) or scipy (reference)"),
              figure_format: FigureFormat = typer.Option(FigureFormat.png, "--figure-format", metavar="FORMAT",
                                                         help="png, svg or pdf (a PDF also as PNG for the report)"),
              workers: Optional[int] = typer.Option(None, "--workers", metavar="N", min=1, max=MAX_WORKERS,
                                                    help="local processes running the scenarios side by side "
                                                         "(default: every core; 1: one process)")):
    """Run every scenario into OUT/<id>/ and write OUT/report.md and OUT/report.html."""
    from ..report import reproduce_all

    out = _check_out_dir(out)
    with _locked(out), running():
        report = reproduce_all(out, integrator=integrator.value, progress=not STATE["quiet"], lock=False,
                               figure_format=figure_format.value, workers=workers)
    typer.echo(f"wrote {report['markdown']} and {report['html']}")
    if report["failed"]:
        typer.echo(f"error: {len(report['failed'])} scenario(s) ended early: {', '.join(report['failed'])} "
                   "(see the report)", err=True)
        raise typer.Exit(1)
