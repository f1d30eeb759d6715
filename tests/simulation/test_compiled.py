"""The compiled control loop gives the Python lane's results to the last bit, in every branch:
each built-in controller and estimator, noise, sensor faults, disturbances on and off the
sample grid, a hold actuation, the held drum, a stop event and a solver failure."""

import dataclasses

import numpy as np
import pytest

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import RunContext, builtin_run
from batchstill.simulation.schedule import SensorFault
from batchstill.simulation.simulator import Simulator, run_closed_loop


def _both(scn, run):
    out = {}
    for lane in ("python", "compiled"):
        sim = Simulator(scn)
        sim.reset()
        st = sim.true_state()
        Vy0, kB0 = scn.estimator_initial or (st["Vy"], st["k_B"])
        ctx = RunContext(scn, st["V_NT"] - scn.operation.distillate_flow, st["Vy"], st["k_B"], Vy0, kB0)
        controller, estimator = builtin_run(run, ctx)
        o = run_closed_loop(sim, controller=controller, estimator=estimator, open_loop_reflux=ctx.reflux_bias,
                            lane=lane)
        out[lane] = (o, sim, controller)
    return out


def _assert_identical(out):
    (a, sa, ca), (b, sb, cb) = out["python"], out["compiled"]
    ta, tb = a.timeseries(), b.timeseries()
    assert list(ta.columns) == list(tb.columns) and ta.shape == tb.shape
    assert np.array_equal(ta.to_numpy(float), tb.to_numpy(float), equal_nan=True)
    assert [str(e) for e in a.events] == [str(e) for e in b.events]
    assert (a.message, a.controller_fallbacks) == (b.message, b.controller_fallbacks)
    assert sa.k == sb.k and sa.plant.integrator.restarts == sb.plant.integrator.restarts
    assert np.array_equal(sa.plant.y, sb.plant.y)
    if ca is not None:
        assert np.array_equal(ca.state, cb.state, equal_nan=True)


@pytest.mark.parametrize("sid,run", [("fig8", "gmc_ase"), ("fig8", "pi"), ("fig4", "open_loop"), ("fig9", "gmc_ase"),
                                     ("fig10", "pi"), ("fig11", "gmc_ase"), ("fig7", "open_loop"),
                                     ("servo", "cgmc_ase"), ("noisy-servo", "cgmc_ase"), ("heat-step", "pi_tuned")])
def test_the_compiled_lane_is_the_python_lane(sid, run):
    _assert_identical(_both(get_scenario(sid), run))


@pytest.mark.parametrize("run", ["gmc_ase", "cgmc_ase", "pi"])
def test_faults_off_grid_disturbances_and_a_hold(run):
    scn = get_scenario("noisy-servo")
    sched = dataclasses.replace(scn.schedule, heat_input=((150.013, 4500.0), (152.0, 5000.0)),
                                faults=(SensorFault("T_D", "stuck", 145.0, 147.5), SensorFault("T_NT", "missing",
                                                                                               150.0, 151.0),
                                        SensorFault("T_B", "bias", 160.0, 161.0, 0.4)))
    scn = dataclasses.replace(scn, schedule=sched, actuation="hold", t_end=165.0)
    _assert_identical(_both(scn, run))


def test_a_stop_event_in_production():
    scn = get_scenario("fig8")
    scn = dataclasses.replace(scn, column=dataclasses.replace(scn.column, still_dry_holdup=7800.0))
    out = _both(scn, "pi")
    assert out["compiled"][0].message and "still ran dry" in out["compiled"][0].message
    _assert_identical(out)


def test_a_solver_failure_in_production(monkeypatch):
    # the solver gives up (too few steps allowed) at the same sample in both lanes
    from batchstill.simulation import sundials

    real = sundials.Solver.__init__

    def few_steps(self, *a, **kw):
        kw["max_num_steps"] = 12
        real(self, *a, **kw)

    scn = dataclasses.replace(get_scenario("fig8"), t_end=150.0)
    sim = Simulator(scn)
    sim.startup()
    monkeypatch.setattr(sundials.Solver, "__init__", few_steps)
    out = {}
    for lane in ("python", "compiled"):
        s2 = Simulator(scn)
        s2._startup = sim._startup
        s2.reset()
        st = s2.true_state()
        ctx = RunContext(scn, st["V_NT"] - 60.0, st["Vy"], st["k_B"], st["Vy"], st["k_B"])
        c, e = builtin_run("pi", ctx)
        o = run_closed_loop(s2, controller=c, estimator=e, open_loop_reflux=ctx.reflux_bias, lane=lane)
        out[lane] = (o, s2, c)
    assert out["compiled"][0].message and "CVODE failed" in out["compiled"][0].message
    _assert_identical(out)


def test_a_users_controller_takes_the_python_lane():
    from batchstill.simulation import compiled

    class Mine:
        def start(self, *a):
            pass

        def update(self, m, e, sp, dt):
            return 100.0

    sim = Simulator(get_scenario("fig8"))
    sim.reset()
    assert not compiled.supported(sim, Mine(), None)
    with pytest.raises(ValueError, match="compiled lane"):
        run_closed_loop(sim, controller=Mine(), open_loop_reflux=68.0, lane="compiled")


def test_a_subclass_or_a_replaced_method_takes_the_python_lane(monkeypatch):
    # the compiled lane stands in only for the library's own classes with their own methods
    from batchstill.control import OutputLimits, PIController
    from batchstill.simulation import compiled
    from batchstill.simulation.integrators import CvodeIntegrator

    sim = Simulator(get_scenario("fig8"))
    sim.reset()
    pi = PIController(gain=80.0, integral_time=3.0, limits=OutputLimits(0.0, 225.0))
    assert compiled.supported(sim, pi, None)

    class Tweaked(PIController):
        pass

    assert not compiled.supported(sim, Tweaked(gain=80.0, integral_time=3.0, limits=OutputLimits(0.0, 225.0)), None)
    pi.update = lambda *a: 50.0  # on the object
    assert not compiled.supported(sim, pi, None)
    del pi.update
    monkeypatch.setattr(PIController, "update", lambda self, *a: 50.0)  # on the class
    assert not compiled.supported(sim, pi, None)
    monkeypatch.undo()
    assert compiled.supported(sim, pi, None)
    original = CvodeIntegrator.segment
    monkeypatch.setattr(CvodeIntegrator, "segment", lambda self, *a, **k: original(self, *a, **k))
    assert not compiled.supported(sim, pi, None)  # a wrapped solver: its wrapper must run
