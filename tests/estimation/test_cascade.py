"""The cascade's observers (batchstill.estimation.cascade)."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.mark.parametrize("alpha", [10**400, "x", None, -1.0, float("nan"), [1.0, 2.0, 3.0], True],
                         ids=["1e400", "str", "None", "negative", "nan", "three for two", "bool"])
def test_the_observers_gain_that_is_not_one_is_refused_by_name(alpha):
    # a string and a list of the wrong length raised numpy's messages, 1e400 an OverflowError,
    # and True was a gain of 1
    from batchstill.estimation.farza import FarzaObserver

    with pytest.raises(ValueError, match=r"^alpha = .* must be positive \[1/min\]: one number or 2$"):
        FarzaObserver(2, lambda x, u: x, lambda x, u: x, alpha=alpha)
    ok = FarzaObserver(np.int64(2), lambda x, u: x, lambda x, u: x, alpha=np.array([np.float32(0.5), 2]))
    assert ok.n == 2 and type(ok.n) is int and ok.alpha.tolist() == [0.5, 2.0]


def _heat_step(faults):
    import dataclasses

    from batchstill.scenarios import get_scenario
    from batchstill.scenarios.runner import run_scenario

    scn = dataclasses.replace(get_scenario("heat-step"), controllers=("cgmc_ase",))
    scn = dataclasses.replace(scn, schedule=dataclasses.replace(scn.schedule, faults=tuple(faults)))
    return run_scenario(scn, figures=False, series=False).metrics["runs"]["cgmc_ase"]


@pytest.mark.parametrize("sensor", ["T_NT", "T_D"])
def test_a_missing_thermometer_runs_its_channel_on_the_model_and_returns_without_a_bump(sensor):
    """Ten minutes without one reading, across the heat step: the channel runs on its balance
    with its parameter held, the controller does not fall back, and the reading returns into a
    filter restarted from the estimate.  Holding the reflux instead cost 37x the ISE."""
    from batchstill.simulation.schedule import SensorFault

    clean = _heat_step(())
    gap = _heat_step((SensorFault(sensor, "missing", 158.0, 168.0),))
    assert gap["controller_fallbacks"] == 0 and gap["completed"]
    assert gap["ise"] == pytest.approx(clean["ise"], rel=0.12)
    # both thermometers gone: nothing to run on, the controller holds its reflux
    both = _heat_step((SensorFault("T_D", "missing", 158.0, 168.0), SensorFault("T_NT", "missing", 158.0, 168.0)))
    assert both["controller_fallbacks"] == 200
