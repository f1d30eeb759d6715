"""The Python API takes numpy's numbers as it takes Python's.

Indexing an array, ``np.arange``, ``np.linspace`` and a Gymnasium box all give numpy scalars
(``np.float32``, ``np.int64``); a user's loop passes them on.  Every number of every
configuration object of a scenario (found by walking the scenario, so that a new field is
covered without a new test), the Simulator's ``step`` and ``reset`` and ``run_sweep``'s
``workers`` must treat a numpy scalar as the Python number it equals: the same object, stored
as a Python number (so that its ``repr`` and the files written from it do not change), and for
a value out of range the same message, naming the field and the range.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from batchstill.configfile import scenario_to_toml
from batchstill.control.base import OutputLimits
from batchstill.scenarios import get_scenario
from batchstill.simulation.integrators import Tolerances


def _config_objects(obj, path="scenario"):
    """(path, object) of every dataclass reachable from ``obj`` through fields and tuples."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        yield path, obj
        for f in dataclasses.fields(obj):
            yield from _config_objects(getattr(obj, f.name), f"{path}.{f.name}")
    elif isinstance(obj, tuple):
        for i, item in enumerate(obj):
            yield from _config_objects(item, f"{path}[{i}]")


def _number_fields():
    """(path, object, field) of every number (not a bool) of the configuration objects of the
    scenarios that between them hold every kind: a startup, a control and an estimator
    scenario, one with sensor faults; plus the API's own small objects."""
    seen = set()
    for sid in ("fig2", "fig8", "fig3", "noisy-servo", "fig11"):
        for path, obj in _config_objects(get_scenario(sid)):
            for f in dataclasses.fields(obj):
                v = getattr(obj, f.name)
                key = (type(obj).__name__, f.name)
                if type(v) in (int, float) and key not in seen:
                    seen.add(key)
                    yield f"{path}.{f.name}", obj, f.name
    from batchstill.simulation.schedule import SensorFault

    for obj in (OutputLimits(), Tolerances(), SensorFault()):  # no built-in scenario has a fault
        for f in dataclasses.fields(obj):
            if type(getattr(obj, f.name)) in (int, float):
                yield f"{type(obj).__name__}.{f.name}", obj, f.name


FIELDS = list(_number_fields())


def _outcome(obj, name, value):
    """``("ok", repr of the object, type of the field)`` or ``("error", type, message)``."""
    try:
        new = dataclasses.replace(obj, **{name: value})
    except ValueError as exc:  # a configuration error is a ValueError (of its own class)
        return ("error", "ValueError", str(exc))
    except Exception as exc:  # noqa: BLE001 - the outcome is compared, whatever it is
        return ("error", type(exc).__name__, str(exc))
    return ("ok", repr(new), type(getattr(new, name)).__name__)


def _numpy_variants(v):
    """numpy scalars near ``v`` and out of every range: (numpy value, the Python value it equals)."""
    out = []
    candidates = [v, -1.0, 0.0, 1e300, -1e300, 2 * v + 1] if isinstance(v, float) else [v, -1, 0, 10**9, 2 * v + 1]
    for c in candidates:
        if isinstance(v, float) or isinstance(c, float):
            out += [np.float64(c), np.float32(c)] if abs(c) < 3e38 else [np.float64(c)]
        else:
            out += [np.int64(c), np.int32(c)] if abs(c) < 2**31 else [np.int64(c)]
    return [(z, z.item()) for z in out]


def test_the_walk_finds_the_numbers_of_every_configuration_object():
    names = {type(obj).__name__ for _, obj, _ in FIELDS}
    # the classes a scenario is made of, each with numbers: a walk that stopped early finds fewer
    for cls in ("Scenario", "Column", "TrayGeometry", "WilsonParameters", "Component", "Charge", "Operation",
                "ControlSettings", "CascadeTuning", "ASETuning", "Noise", "SensorFault", "OutputLimits",
                "Tolerances"):
        assert cls in names, (cls, sorted(names))
    assert len(FIELDS) >= 70, len(FIELDS)


@pytest.mark.parametrize("path, obj, name", FIELDS, ids=[p for p, _, _ in FIELDS])
def test_a_numpy_number_is_the_python_number_it_equals(path, obj, name):
    v = getattr(obj, name)
    for z, py in _numpy_variants(v):
        theirs, ours = _outcome(obj, name, z), _outcome(obj, name, py)
        assert theirs == ours, f"{path} = {z!r}: {theirs} but {py!r}: {ours}"
        if theirs[0] == "ok":
            assert theirs[2] in ("int", "float")  # stored as a Python number


@pytest.mark.parametrize("value", [10**400, -10**400, np.float64("nan"), float("-inf")],
                         ids=["1e400", "-1e400", "nan", "-inf"])
def test_a_number_beyond_a_float_is_refused_by_name_or_taken(value):
    # math.isfinite(10**400) raises OverflowError: the range checks passed it on
    for path, obj, name in FIELDS:
        outcome = _outcome(obj, name, value)
        assert outcome[0] == "ok" or (outcome[1] == "ValueError" and name in outcome[2]), (path, outcome)


def test_numpy_bools_and_numbers_inside_tuples_are_stored_as_pythons():
    from batchstill.simulation.schedule import Noise, Schedule

    s = Schedule(setpoint=((np.float64(150.0), np.float32(0.5)),), heat_input_told=np.bool_(True),
                 noise=Noise(T_D=np.float32(0.25), seed=np.int64(3)))
    assert s == Schedule(setpoint=((150.0, 0.5),), heat_input_told=True, noise=Noise(T_D=0.25, seed=3))
    assert type(s.setpoint[0][0]) is float and type(s.heat_input_told) is bool and type(s.noise.seed) is int
    assert "np." not in repr(s)


def test_a_scenario_made_of_numpy_numbers_writes_the_same_configuration():
    scn = get_scenario("fig8")
    col = dataclasses.replace(scn.column, n_trays=np.int64(scn.column.n_trays),
                              murphree_efficiency=np.float64(scn.column.murphree_efficiency),
                              pressure=np.int64(int(scn.column.pressure)) if scn.column.pressure == int(scn.column.pressure)
                              else np.float64(scn.column.pressure))
    op = dataclasses.replace(scn.operation, heat_input=np.float64(scn.operation.heat_input))
    theirs = dataclasses.replace(scn, column=col, operation=op, t_end=np.float64(scn.t_end))
    ours = dataclasses.replace(scn, column=dataclasses.replace(scn.column, pressure=col.pressure))
    assert scenario_to_toml(theirs) == scenario_to_toml(ours)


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


def test_the_controllers_estimators_and_env_take_numpy_numbers():
    from batchstill.control.gmc import GMCController as GMC
    from batchstill.control.pi import PIController
    from batchstill.envs.distillation import BatchDistillationEnv
    from batchstill.estimation.ase import AdaptiveStateEstimator
    from batchstill.estimation.farza import FarzaObserver

    lim = OutputLimits(np.int64(0), np.float32(225.0))
    assert lim == OutputLimits(0, 225.0)
    pi = PIController(gain=np.float32(100.0), integral_time=np.int64(5), limits=lim)
    assert (pi.gain, pi.integral_time) == (100.0, 5.0)
    GMC(K1=np.float32(5.0), K2=np.float64(5e-4), plausible_factor=np.int64(5))
    AdaptiveStateEstimator(get_scenario("fig8").column.mixture, Vy0=np.float32(120.0), kB0=np.int64(2))
    FarzaObserver(np.int64(1), lambda x, u: x, lambda x, u: x, alpha=1.0)
    BatchDistillationEnv("fig8", bound_penalty=np.float32(1e-4), drum_penalty=np.int64(0))
    with pytest.raises(ValueError, match="GMC plausible_factor = 'x' must exceed 1"):
        GMC(plausible_factor="x")
    with pytest.raises(ValueError, match="OutputLimits.low = 'a' must be a number"):
        OutputLimits("a", 1.0)
    from batchstill.tuning import check_tune_pi_request, check_tune_request

    check_tune_request("pi_tuned", max_evals=np.int64(10))
    check_tune_pi_request(get_scenario("fig8"), max_evals=np.int32(10))
    with pytest.raises(ValueError, match=r"max_evals = np.int64\(2\) is outside the allowed range \[3, 10000\]"):
        check_tune_request("pi_tuned", max_evals=np.int64(2))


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


def test_the_environment_renders_only_after_a_reset():
    from batchstill.envs.distillation import BatchDistillationEnv

    env = BatchDistillationEnv("fig8", render_mode="rgb_array")
    with pytest.raises(RuntimeError, match=r"^call reset\(\) before render\(\)$"):
        env.render()  # it said "call reset() before samples()", the simulator's insides
    env.reset(seed=1)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8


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
