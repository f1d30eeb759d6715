"""The closed loop (batchstill.simulation.loop): fallbacks, held demands, users' controllers, typed status."""

import dataclasses
import math

import numpy as np
import pytest
from support import _faulty, outcome

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario
from batchstill.simulation.schedule import SensorFault


def test_missing_drum_temperature_makes_gmc_fall_back_and_say_so():
    oc = _faulty("fig8", SensorFault("T_D", "missing", 150.0, 155.0))
    g = oc.metrics["runs"]["gmc_ase"]
    assert g["completed"] and g["controller_fallbacks"] > 0
    assert any("invalid" in e for e in g["events"]) and any("fell back" in e for e in g["events"])
    ts = oc.timeseries["timeseries_gmc_ase.csv"]
    during = ts[(ts.t_min >= 150.05) & (ts.t_min < 155)]
    assert during.T_D_meas_K.isna().all() and (during.estimate_valid == 0).all()
    held = during.R_cmd.dropna().unique()
    assert len(held) == 1  # one safe reflux, held
    after = ts[ts.t_min > 156]
    assert (after.estimate_valid == 1).all()
    p = oc.metrics["runs"]["pi"]
    assert p["completed"] and any("fell back" in e for e in p["events"])
    assert max(p["conservation_total_rel_error"], g["conservation_total_rel_error"]) <= 1e-8


class DivergingEstimator:
    """An estimator that runs away after a few samples."""

    name = "diverging"

    def __init__(self):
        self.n = 0

    def _est(self, m):
        from batchstill.signals import Estimate

        self.n += 1
        vy = 110.0 if self.n < 20 else 110.0 * 10.0 ** min(self.n - 19, 300)
        return Estimate(t=m.t, Vy=vy if self.n < 40 else math.nan, k_B=2.4, x_D=m.x_D, x_B=m.x_B)

    def start(self, m):
        return self._est(m)

    def update(self, m):
        return self._est(m)


def test_gmc_does_not_follow_a_diverged_estimate():
    from batchstill.control import GMCController, OutputLimits

    scn = dataclasses.replace(get_scenario("fig8"), t_end=150.0, controllers=("pi",))
    oc = run_scenario(scn, figures=False, controllers={
        "gmc_diverging": lambda ctx: (GMCController(limits=OutputLimits(0, 225)), DivergingEstimator())})
    r = oc.metrics["runs"]["gmc_diverging"]
    assert r["completed"] and r["controller_fallbacks"] > 0
    assert any("fell back" in e for e in r["events"])
    ts = oc.timeseries["timeseries_gmc_diverging.csv"]
    late = ts[ts.t_min > 141.5].R_cmd.dropna()
    assert late.nunique() == 1 and late.iloc[0] < 225.0  # held, not driven to the bound by 1e300


def _run_returning(output, name: str):
    """Two minutes of fig8 with a controller of the user's whose every output is ``output``."""
    class Returning:
        def start(self, *a):
            pass

        def update(self, *a):
            return output

    scn = dataclasses.replace(get_scenario("fig8"), t_end=142.0, controllers=("pi",))
    oc = run_scenario(scn, figures=False, controllers={name: lambda ctx: (Returning(), None)})
    return oc, oc.metrics["runs"][name]


@pytest.mark.parametrize("output", [float("nan"), float("inf"), None, "50", True, np.array([50.0]), 50 + 0j],
                         ids=["nan", "inf", "None", "str", "bool", "1-element array", "complex"])
def test_a_controller_returning_nan_is_held_and_reported(output):
    # a string and a bool were taken as numbers (float("50"), float(True)), unreported
    oc, r = _run_returning(output, "broken")
    assert r["completed"]
    assert r["controller_fallbacks"] == 40  # every sample of the two minutes
    assert any("not a finite number" in e for e in r["events"])
    assert np.isfinite(oc.timeseries["timeseries_broken.csv"].R.to_numpy()).all()


@pytest.mark.parametrize("output", [50, np.float32(50.0), np.int64(50), np.array(50.0)],
                         ids=["int", "float32", "int64", "0-d array"])
def test_a_controllers_number_of_any_kind_is_its_reflux(output):
    _, r = _run_returning(output, "constant")
    assert r["completed"] and r["controller_fallbacks"] == 0 and r["reflux_min"] == r["reflux_max"] == 50.0


def test_user_controller_and_estimator_run_on_fig8():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "control" / "custom_controller.py"
    spec = importlib.util.spec_from_file_location("custom_controller", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    oc = mod.main()
    r = oc.metrics["runs"]
    assert set(r) == {"gmc_ase", "pi", "ratio_pi"}
    assert r["ratio_pi"]["completed"]
    assert r["ratio_pi"]["ise"] < r["gmc_ase"]["ise"]
    assert r["ratio_pi"]["estimator"]["kB_rmse"] < 0.01


def test_a_runs_status_is_typed_on_its_outcome():
    # ok to its end; stopped at a physical event (the still runs dry); failed when a controller
    # raises: the outcome says which, without reading the messages
    from batchstill.simulation.events import RunStatus

    oc = outcome("fig8")
    assert oc.status is RunStatus.OK and oc.run_status == {"gmc_ase": RunStatus.OK, "pi": RunStatus.OK}
    base = get_scenario("fig3")
    dry = dataclasses.replace(base, t_end=240.0, operation=dataclasses.replace(
        base.operation, distillate_flow=150.0, heat_input=12000.0))
    oc = run_scenario(dry, figures=False, series=False)
    assert oc.status is RunStatus.STOPPED and oc.run_status["open_loop"] is RunStatus.STOPPED
    assert "ran dry" in oc.message

    class Raising:
        def start(self, *a):
            pass

        def update(self, *a):
            raise ValueError("broken")

    oc = run_scenario(get_scenario("fig8"), figures=False, series=False,
                      controllers={"raising": lambda ctx: (Raising(), None)})
    assert oc.run_status == {"gmc_ase": RunStatus.OK, "pi": RunStatus.OK, "raising": RunStatus.FAILED}
    assert oc.status is RunStatus.FAILED and RunStatus.worst([]) is RunStatus.OK
