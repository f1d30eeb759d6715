"""Running scenarios (batchstill.scenarios.runner): every run completes and conserves moles; its switches and plug-ins."""

import dataclasses
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support import outcome, short_fig3

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario
from batchstill.simulation.integrators import STOP_REASONS
from batchstill.simulation.schedule import Schedule


@st.composite
def operating_points(draw):
    from batchstill.column import Charge, Column, Operation, TrayGeometry

    n_trays = draw(st.integers(3, 25))
    column = Column(n_trays=n_trays, murphree_efficiency=draw(st.floats(0.3, 1.0)),
                    trays=TrayGeometry(weir_height=draw(st.floats(0.005, 0.06))),
                    drum_holdup=draw(st.floats(100.0, 2500.0)),
                    drum_min_holdup=50.0, pressure=draw(st.floats(60e3, 150e3)))
    charge = Charge(total=draw(st.floats(4000.0, 40000.0)), composition=draw(st.floats(0.02, 0.7)),
                    tray_holdup=draw(st.floats(5.0, 60.0)))
    operation = Operation(heat_input=draw(st.floats(500.0, 12000.0)),
                          distillate_flow=draw(st.floats(5.0, 150.0)),
                          production_start=draw(st.floats(10.0, 200.0)))
    return column, charge, operation


@settings(max_examples=200, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(operating_points())
def test_random_operating_points_complete_or_end_at_a_documented_event(point):
    column, charge, operation = point
    try:
        charge.check_fits(column)
    except ValueError:
        return  # rejected before any computation, with a message (tested above)
    t_p = round(operation.production_start, 1)
    operation = dataclasses.replace(operation, production_start=t_p)
    scn = dataclasses.replace(get_scenario("fig3"), column=column, charge=charge, operation=operation,
                              t_end=t_p + 5.0, control_interval=0.5,
                              schedule=Schedule(setpoint=((t_p, 0.5),)))
    oc = run_scenario(scn, figures=False)
    if oc.metrics["completed"]:
        r = oc.metrics["runs"]["open_loop"]
        assert r["conservation_total_rel_error"] <= 1e-8
        assert r["conservation_ethanol_rel_error"] <= 1e-8
        ts = oc.timeseries["timeseries.csv"]
        plant = [c for c in ts.columns if c.split("_")[0] in ("m", "x", "T") and c[2:].isdigit()]
        assert np.isfinite(ts[plant + ["R", "D", "V_NT", "k_B"]].to_numpy()).all()
        assert (ts[[f"m_{k}" for k in range(column.n_stages)]].to_numpy() > 0).all()
    else:
        assert any(reason in (oc.message or "") for reason in STOP_REASONS), oc.message


class _Controller:
    def start(self, *a):
        pass

    def update(self, *a):
        return 50.0


class _NoUpdate:
    def start(self, *a):
        pass


@pytest.mark.parametrize("kwargs", [{"figures": "no"}, {"series": "no"}, {"series": None}, {"figures": 0},
                                    {"series": [False]}])
def test_run_scenarios_switches_that_are_not_booleans_are_refused_by_name(kwargs):
    # "no" and [False] are truthy: run_scenario(series="no") kept the time series, silently
    name, value = next(iter(kwargs.items()))
    with pytest.raises(ValueError, match=rf"{name} = .* must be True or False"):
        run_scenario(get_scenario("fig8"), **kwargs)


def test_run_scenarios_switches_take_numpys_booleans():
    out = run_scenario(short_fig3(), figures=np.bool_(False), series=np.bool_(False))
    assert out.timeseries == {} and out.figures == {} and out.metrics["completed"]


@pytest.mark.parametrize("controllers, needle", [
    ([("u", None)], r"^controllers = \[\('u', None\)\] must be a mapping"),
    ({"": lambda ctx: (_Controller(), None)}, r"^controllers: the run name '' must be a non-empty string"),
    ({"u": _Controller()}, r"^controllers\['u'\] = .* must be a function f\(context\)"),
    ({"u": lambda ctx: None}, r"^controllers\['u'\] returned None; a factory returns \(controller or None, "),
    ({"u": lambda ctx: _Controller()}, r"^controllers\['u'\] returned <.*; a factory returns"),
    ({"u": lambda ctx: (_Controller(), None, None)}, r"^controllers\['u'\] returned \(.*; a factory returns"),
    ({"u": lambda ctx: (_NoUpdate(), None)}, r"^controllers\['u'\]: the controller .* has no method update"),
    ({"u": lambda ctx: (_Controller(), _Controller)},
     r"^controllers\['u'\]: the estimator .* is a class; the factory returns an instance"),
], ids=["not a mapping", "empty name", "not callable", "None", "one object", "three", "no update",
        "estimator class"])
def test_a_plugin_that_is_not_one_is_refused_by_name(controllers, needle):
    # they raised TypeErrors of the runner's insides ("cannot unpack non-iterable NoneType
    # object"), or failed the run at its first sample with an AttributeError
    scn = dataclasses.replace(get_scenario("fig8"), t_end=141.0, controllers=("pi",))
    with pytest.raises(ValueError, match=needle):
        run_scenario(scn, figures=False, controllers=controllers)


@pytest.mark.parametrize("sid", [f"fig{i}" for i in range(3, 12)])
def test_every_run_completes_and_conserves_moles(sid):
    oc = outcome(sid)
    assert oc.metrics["completed"], oc.message
    for name, r in oc.metrics["runs"].items():
        assert r["conservation_total_rel_error"] <= 1e-8, name
        assert r["conservation_ethanol_rel_error"] <= 1e-8, name
    for ts in oc.timeseries.values():
        assert (ts[[f"m_{k}" for k in range(16)]].to_numpy() > 0).all()
        assert (ts[["R", "D"]].to_numpy() >= 0).all()
        prod = ts[ts.t_min >= 140]
        assert np.max(np.diff(prod.t_min)) <= 0.1 + 1e-9  # at most 0.1 min apart in production


@pytest.mark.parametrize("sid", ["fig3", "fig8", "fig10"])
def test_the_raw_state_keeps_every_composition_physical(sid):
    # on the integrated state itself (ethanol moles over holdup), not on the time series, whose
    # compositions the kernel clips to [0, 1] and so could never fail
    from batchstill.scenarios.runner import RunContext, builtin_run
    from batchstill.simulation.simulator import Simulator, run_closed_loop

    scn = get_scenario(sid)
    sim = Simulator(scn)
    sim.reset()
    start = sim.true_state()
    ctx = RunContext(scn, start["V_NT"] - scn.operation.distillate_flow, start["Vy"], start["k_B"],
                     start["Vy"], start["k_B"])
    controller, estimator = builtin_run(scn.controllers[0], ctx)
    out = run_closed_loop(sim, controller=controller, estimator=estimator, open_loop_reflux=ctx.reflux_bias)
    y = np.vstack(out.plant._y)
    ns = scn.column.n_stages
    m, ethanol = y[:, :ns], y[:, ns:2 * ns]
    assert (m > 0).all()
    assert ethanol.min() >= -1e-9 and (ethanol - m).max() <= 1e-9  # 0 <= M_k <= m_k
    assert y[:, 2 * ns].min() >= 0 and (y[:, 2 * ns + 1] - y[:, 2 * ns]).max() <= 1e-9  # the receiver


def test_identical_conditions_for_both_controllers():
    ts = outcome("fig8").timeseries
    a, b = ts["timeseries_gmc_ase.csv"], ts["timeseries_pi.csv"]
    startup = a.t_min < 140
    assert np.array_equal(a[startup].to_numpy(), b[startup].to_numpy(), equal_nan=True)
    assert np.array_equal(a.x_D_sp.to_numpy(), b.x_D_sp.to_numpy(), equal_nan=True)


@pytest.mark.system
@pytest.mark.parametrize("sid", ["fig8", "fig9", "fig10", "fig11"])
def test_halving_the_control_interval_changes_ise_by_less_than_2_percent(sid):
    # the noise of fig11 lives on a fixed time grid, so halving samples the same noise
    scn = get_scenario(sid)
    base = outcome(sid).metrics["runs"]
    half = run_scenario(dataclasses.replace(scn, control_interval=scn.control_interval / 2), figures=False)
    for name, r in half.metrics["runs"].items():
        assert r["ise"] == pytest.approx(base[name]["ise"], rel=0.02), name


def _same(a, b):
    """Two metrics dicts equal to the last bit (JSON writes a float's every digit, NaN as NaN)."""
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def _off_grid_faulty():
    scn = get_scenario("noisy-servo")
    from batchstill.simulation.schedule import SensorFault

    sched = dataclasses.replace(scn.schedule, heat_input=((150.013, 4500.0), (152.0, 5000.0)),
                                faults=(SensorFault("T_D", "stuck", 145.0, 147.5),
                                        SensorFault("T_NT", "missing", 150.0, 151.0)))
    return dataclasses.replace(scn, schedule=sched, t_end=160.0)


@pytest.mark.parametrize("make", [lambda: get_scenario("fig8"), lambda: get_scenario("fig5"), _off_grid_faulty,
                                  lambda: dataclasses.replace(get_scenario("fig8"), column=dataclasses.replace(
                                      get_scenario("fig8").column, still_dry_holdup=7800.0))],
                         ids=["fig8", "fig5", "off-grid-faults-noise", "stopped"])
def test_metrics_without_the_time_series_are_the_same_numbers(make):
    # run_scenario(series=False) (a sweep's and the tuner's runs) computes every metric from the
    # runs' arrays instead of their tables: the same numbers, to the last bit, also for rows off
    # the sample grid (a disturbance between samples), a missing reading and a batch that stops
    scn = make()
    full, lean = run_scenario(scn, figures=False), run_scenario(scn, figures=False, series=False)
    assert lean.timeseries == {} and lean.figures == {} and full.timeseries
    assert full.message == lean.message
    _same(full.metrics["runs"], lean.metrics["runs"])
    # and a user's plug-in, which runs in the Python lane
    ratio = {"ratio": lambda ctx: (type("R", (), {"start": lambda self, *a: None,
                                                   "update": lambda self, *a: ctx.reflux_bias * 1.1})(), None)}
    fig8 = get_scenario("fig8")
    _same(run_scenario(fig8, figures=False, controllers=ratio).metrics["runs"]["ratio"],
          run_scenario(fig8, figures=False, series=False, controllers=ratio).metrics["runs"]["ratio"])


def test_run_scenario_refuses_what_is_not_a_scenario_naming_the_argument():
    with pytest.raises(TypeError, match=r"^scenario = 'fig8' must be a Scenario \(batchstill\.scenarios\.get_scenario"
                                        r"\('fig8'\) gives a built-in one\)$"):
        run_scenario("fig8")
    with pytest.raises(TypeError, match=r"^scenario = None must be a Scenario$"):
        run_scenario(None)
    with pytest.raises(TypeError, match=r"^tolerances = 1e-06 must be a Tolerances$"):
        run_scenario(get_scenario("fig8"), tolerances=1e-6)
