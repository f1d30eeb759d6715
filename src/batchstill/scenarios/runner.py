"""Running a declared scenario and writing its files."""

from __future__ import annotations

import platform
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .. import __version__
from ..column.config import describe
from ..io import save_figure, write_csv, write_json
from ..metrics import startup_metrics
from ..simulation.engine import BatchStopped, Plant, startup_inputs
from ..simulation.integrators import IntegrationError, Tolerances
from .base import Scenario


def software_versions() -> dict:
    """Versions of Python and of the libraries the results depend on."""
    import importlib.metadata as md

    out = {"batchstill": __version__, "python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("numpy", "scipy", "numba", "scikit-sundae", "pandas", "matplotlib"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    return out


@dataclass
class ScenarioOutcome:
    """What a scenario produced: time series by file name, metrics, figures by file name."""

    scenario: Scenario
    timeseries: dict[str, pd.DataFrame]
    metrics: dict
    figures: dict = field(default_factory=dict)
    message: str | None = None

    def write(self, out_dir) -> list[Path]:
        """Write every file into ``out_dir`` (each atomically); returns the paths."""
        out = Path(out_dir)
        paths = [write_csv(out / name, df) for name, df in self.timeseries.items()]
        paths.append(write_json(out / "metrics.json", self.metrics))
        paths += [save_figure(out / name, fig) for name, fig in self.figures.items()]
        self.figures = {}
        return paths


def run_scenario(scenario: Scenario, *, integrator: str = "cvode",
                 tolerances: Tolerances = Tolerances(), figures: bool = True) -> ScenarioOutcome:
    """Run ``scenario`` and return its outcome (nothing is written)."""
    if scenario.kind == "startup":
        return _run_startup(scenario, integrator, tolerances, figures)
    raise ValueError(f"scenario kind {scenario.kind!r} has no runner")  # guarded by Scenario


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
    message = None
    try:
        plant.advance(t_p, u, scn.output_interval)
    except BatchStopped as err:
        message = str(err)
    except IntegrationError as err:
        message = str(err)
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
                                               title=f"{scn.figure} (Jana 2007): {scn.title}")
    return ScenarioOutcome(scn, {"timeseries.csv": ts}, metrics, figs, message)
