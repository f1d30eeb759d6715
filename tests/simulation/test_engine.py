"""The plant engine (batchstill.simulation.engine): physical stops, solver failures, restarts at input jumps."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from batchstill.column import Charge, Column
from batchstill.column.layout import make_inputs
from batchstill.scenarios import get_scenario
from batchstill.simulation.engine import BatchStopped, Plant, simulate_startup


def test_drum_cannot_deliver_more_than_it_holds():
    col = Column()
    plant = Plant(col, Charge())
    plant.advance(140.0, make_inputs(heat_input=5000, pressure=101325, efficiency=0.8), 1.0)
    # demand far more than the condensate: the drum runs down to its minimum and stays there
    u = make_inputs(heat_input=5000, pressure=101325, efficiency=0.8, reflux=200, distillate=60,
                    production=True)
    plant.advance(175.0, u, 0.5)
    ts = plant.result().timeseries
    assert ts["m_15"].min() >= col.drum_min_holdup - 1e-3
    late = ts[ts.t_min > 165]
    assert np.all(late["drum_limit"] < 1.0)
    assert np.allclose(late["R"] + late["D"], late["V_NT"], rtol=1e-6)
    c = plant.result().conservation()
    assert max(c.values()) < 1e-8


def test_still_running_dry_ends_the_batch_with_a_message():
    col = Column()
    plant = Plant(col, Charge())
    u = make_inputs(heat_input=5000, pressure=101325, efficiency=0.8, reflux=0, distillate=500,
                    production=True)
    with pytest.raises(BatchStopped, match="still ran dry"):
        plant.advance(400.0, u, 1.0)
    r = plant.result()
    assert r.stop_reason == "the still ran dry"
    assert r.timeseries["m_0"].iloc[-1] == pytest.approx(col.still_dry_holdup, rel=1e-3)
    assert max(r.conservation().values()) < 1e-8


def test_tray_dry_out_ends_the_startup_with_a_message():
    col = dataclasses.replace(Column(), tray_dry_holdup=28.0)
    r = simulate_startup(col)
    assert r.stop_reason == "a tray dried out"
    assert r.stop_time < 140.0
    last = r.timeseries.iloc[-1]
    assert min(last[f"m_{k}"] for k in range(1, 15)) == pytest.approx(28.0, rel=1e-3)


def test_a_reference_path_failure_is_an_integration_error_not_an_attribute_error():
    from batchstill.column import Charge, Column
    from batchstill.column.config import Operation
    from batchstill.column.startup import initial_state
    from batchstill.simulation.engine import startup_inputs
    from batchstill.simulation.integrators import IntegrationError, ScipyIntegrator

    col = Column()
    integ = ScipyIntegrator(col)
    integ.model = lambda t, y, u: np.full_like(y, np.nan)  # fails before the first output time
    y0 = initial_state(col, Charge())
    with pytest.raises(IntegrationError) as info:
        integ.segment(0.0, y0, startup_inputs(col, Operation()), np.array([1.0, 2.0]))
    assert info.value.t == 0.0 and "after t = 0.0000 min" in str(info.value)


def test_the_integrator_restarts_at_each_input_jump_and_only_there():
    from batchstill.control import OutputLimits, level_controller
    from batchstill.simulation.closed_loop import run_production
    from batchstill.simulation.engine import Plant, startup_inputs

    scn = get_scenario("fig9")  # heat-input steps at 160.3 and 165 min, on the sample grid
    plant = Plant(scn.column, scn.charge)
    plant.advance(140.0, startup_inputs(scn.column, scn.operation), 1.0)
    before = plant.integrator.restarts
    run_production(plant, operation=scn.operation, schedule=scn.schedule, t_end=170.0, dt=0.05,
                   level=level_controller(gain=1e-6, integral_time=1e4, limits=OutputLimits(0, 225)),
                   controller=None, estimator=None, open_loop_reflux=68.0)
    # the switch to production, the two heat-input steps; the ramps in between carry on
    assert plant.integrator.restarts - before == 3
