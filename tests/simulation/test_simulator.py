"""The public Simulator (batchstill.simulation.simulator): stepping, numpy inputs, disturbances, noise, integrators."""

from __future__ import annotations

import dataclasses
import math
import re
import time

import numpy as np
import pytest
from support import patience, runs, short

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario
from batchstill.simulation.schedule import Noise, Schedule


def test_the_simulator_steps_alike_with_numpy_inputs():
    from batchstill.simulation.simulator import Simulator

    scn = get_scenario("fig8")

    def drive(num):
        sim = Simulator(scn)
        sim.reset(seed=num(5, int))
        for k in range(6):
            sim.step(num(40.0 + k, float), num(60, int) if k % 2 else None, num(0.05 * (1 + k % 3), float))
        return sim.data

    py = drive(lambda v, kind: kind(v))
    for np_type in (np.float64, np.float32):
        def num(v, kind, np_type=np_type):
            return np.int64(v) if kind is int else np_type(v)
        if np_type is np.float32:  # the same values, as float32 holds them
            py32 = drive(lambda v, kind: kind(v) if kind is int else float(np.float32(v)))
            assert drive(num).equals(py32)
        else:
            assert drive(num).equals(py)


def test_a_step_too_short_to_move_the_clock_names_dt():
    from batchstill.simulation.simulator import Simulator

    sim = Simulator(get_scenario("fig8"))
    sim.reset()
    sim.step(50.0)
    for dt in (5e-324, math.ulp(sim.t) / 4):
        with pytest.raises(ValueError, match=r"^dt = .* is too short to advance the time from t = "):
            sim.step(50.0, dt=dt)
    assert sim.step(50.0).t > 140.05  # and the batch goes on


def test_a_simulator_not_yet_reset_says_so_and_a_missing_reflux_is_named():
    from batchstill.simulation.simulator import Simulator

    sim = Simulator(get_scenario("fig8"))
    for what, call in (("t", lambda: sim.t), ("setpoint", lambda: sim.setpoint), ("data", lambda: sim.data),
                       ("samples()", sim.samples), ("true_state()", sim.true_state),
                       ("annotate()", lambda: sim.annotate(None)), ("level_demand()", sim.level_demand),
                       ("step()", lambda: sim.step(50.0))):
        with pytest.raises(RuntimeError, match=rf"^call reset\(\) before {re.escape(what)}$"):
            call()
    assert sim.done  # a question one may ask at any time: no batch is running
    sim.reset()
    with pytest.raises(ValueError, match=r"^reflux = None must be a finite number"):
        sim.step(None)
    t0 = sim.t
    assert sim.step(50.0).t == pytest.approx(t0 + sim.dt)  # and the batch goes on


@pytest.mark.parametrize("t_step", [150.01, 141.337, 143.999])
def test_a_disturbance_off_the_sample_grid_is_honoured_and_measured(t_step):
    scn = get_scenario("heat-step")
    scn = dataclasses.replace(scn, t_end=146.0, assessment_start=None, schedule=dataclasses.replace(
        scn.schedule, heat_input=((t_step, 4000.0),)))
    if t_step > 146.0:
        scn = dataclasses.replace(scn, t_end=152.0)
    oc = run_scenario(scn, figures=False)
    assert oc.message is None
    for name, r in oc.metrics["runs"].items():
        assert np.isfinite(r["ise"]) and np.isfinite(r["iae"]), name
        assert len(r["setpoint_settling"]) == 1  # no invented set-point step
        ts = oc.timeseries[f"timeseries_{name}.csv"]
        prod = ts[ts.t_min >= 140.0]
        assert prod.x_D_sp.notna().all() and prod.R_cmd.iloc[:-1].notna().all()
        assert np.isclose(prod.t_min, t_step).any()  # the plant switched at the step itself
        q = prod.set_index("t_min").Q_R
        assert q[q.index < t_step - 1e-9].eq(5000.0).all() and q[q.index > t_step + 1e-9].eq(4000.0).all()
        if "estimator" in r:
            assert r["estimator"]["Vy_rmse"] is not None


def test_a_long_schedule_costs_about_the_same_as_a_short_one():
    # 20 000 heat-input steps inside a 2-minute production: each sample looks up its steps in
    # O(log n), so the run takes seconds, not the minutes a rescan per sample took
    scn = short("fig3", t_end=142.0, dt=0.5)
    times = 140.5 + np.arange(20_000) * (1.0 / 20_000)
    steps = tuple((float(t), 5000.0) for t in times)
    scn = dataclasses.replace(scn, schedule=dataclasses.replace(scn.schedule, heat_input=steps))
    t0 = time.perf_counter()
    oc = run_scenario(scn, figures=False)
    assert oc.message is None
    assert time.perf_counter() - t0 < patience(120)  # a bound against a hang, not a speed figure


def test_hold_and_ramp_actuation_agree():
    hold = run_scenario(dataclasses.replace(get_scenario("fig9"), actuation="hold"), figures=False)
    for name, r in hold.metrics["runs"].items():
        assert r["ise"] == pytest.approx(runs("fig9")[name]["ise"], rel=0.02), name


def test_fast_and_reference_integrators_agree_in_production():
    scn = dataclasses.replace(get_scenario("fig5"), t_end=150.0, control_interval=0.5,
                              schedule=Schedule(setpoint=((140.0, 0.87),), heat_input=((145.0, 4000.0),)))
    a = run_scenario(scn, figures=False).timeseries["timeseries.csv"]
    b = run_scenario(scn, integrator="scipy", figures=False).timeseries["timeseries.csv"]
    for c in ("x_15", "x_0", "m_15", "Vy_hat", "kB_hat"):
        assert np.max(np.abs(a[c] - b[c]) / np.maximum(np.abs(b[c]), 1e-3)) < 1e-3, c


def test_noise_is_seeded_and_deterministic():
    scn = dataclasses.replace(get_scenario("fig11"), controllers=("pi",), t_end=145.0)
    a = run_scenario(scn, figures=False).timeseries["timeseries_pi.csv"]
    b = run_scenario(scn, figures=False).timeseries["timeseries_pi.csv"]
    assert np.array_equal(a.T_D_meas_K.to_numpy(), b.T_D_meas_K.to_numpy(), equal_nan=True)
    other = dataclasses.replace(scn, schedule=dataclasses.replace(scn.schedule, noise=Noise(T_D=0.05, seed=1)))
    c = run_scenario(other, figures=False).timeseries["timeseries_pi.csv"]
    assert not np.array_equal(a.T_D_meas_K.to_numpy(), c.T_D_meas_K.to_numpy(), equal_nan=True)
    noise = (a.T_D_meas_K - a.T_15).dropna().to_numpy()  # reading minus the true drum temperature
    assert noise.std() == pytest.approx(0.05, rel=0.3)
    assert abs(noise.mean()) < 0.03


@pytest.mark.parametrize("bad", ["fig8", None, 5, get_scenario("fig8").column])
def test_a_simulator_of_what_is_not_a_scenario_is_refused_naming_the_argument(bad):
    from batchstill.simulation.simulator import Simulator

    with pytest.raises(TypeError, match=r"^scenario = .* must be a Scenario \(batchstill\.scenarios\.get_scenario"):
        Simulator(bad)


def test_the_simulator_refuses_tolerances_and_an_estimate_of_another_type():
    from batchstill.simulation.simulator import Simulator

    with pytest.raises(TypeError, match=r"^tolerances = 1e-06 must be a Tolerances"):
        Simulator(get_scenario("fig8"), tolerances=1e-6)
    sim = Simulator(get_scenario("fig8"))
    sim.reset()
    with pytest.raises(TypeError, match=r"^estimate = 'x' must be an Estimate"):
        sim.step(50.0, estimate="x")
    n = len(sim.samples())
    sim.step(50.0)  # the refused step left the batch as it was
    assert len(sim.samples()) == n + 1 and sim.data.x_D.notna().any()


def test_a_demand_beyond_any_columns_flows_is_refused_naming_it():
    from batchstill.simulation.simulator import Simulator

    sim = Simulator(get_scenario("fig8"))
    sim.reset()
    for kw, name in (({"reflux": 1e300}, "reflux"), ({"reflux": 50.0, "distillate": -1e12}, "distillate")):
        with pytest.raises(ValueError, match=rf"^{name} = .* mol/min is beyond any column's flows"):
            sim.step(**kw)
    m = sim.step(1e6)  # a large demand is limited by what the drum gives
    assert 0.0 < m.R < 1e3 and m.m_D > 0.0
