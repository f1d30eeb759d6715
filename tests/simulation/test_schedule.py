"""The schedule's one look-up and the fault kinds (batchstill.simulation.schedule)."""

import bisect
import math

import numpy as np
import pytest

from batchstill.simulation.schedule import FAULT_KINDS, FaultKind, SensorFault, StepSignal, step_value, step_values


def test_the_value_in_force_is_the_last_step_at_or_before_t_within_1e_9_min():
    rng = np.random.default_rng(26)
    for _ in range(200):
        times = np.cumsum(rng.uniform(0.01, 5.0, rng.integers(0, 12)))
        values = rng.uniform(-1, 1, times.size)
        ts = np.concatenate([rng.uniform(-1, times[-1] + 1 if times.size else 5, 20), times, times - 2e-9,
                             times - 5e-10])
        for t in ts:
            i = bisect.bisect_right(times.tolist(), t + 1e-9)  # the definition, in plain Python
            expected = values[i - 1] if i else 7.0
            assert step_value(times, values, 7.0, t) == expected
        assert np.array_equal(step_values(times, values, 7.0, ts),
                              np.array([step_value(times, values, 7.0, t) for t in ts]))


def test_a_step_signal_holds_its_default_before_the_first_step():
    sig = StepSignal(((140.0, 0.87), (155.0, 0.85)), 0.9)
    assert [sig.at(t) for t in (0.0, 139.9, 140.0 - 5e-10, 154.0, 155.0, 1e4)] == [0.9, 0.9, 0.87, 0.87, 0.85, 0.85]
    assert math.isnan(StepSignal((), float("nan")).at(150.0))  # no step: the default (no set point)


def test_the_fault_kinds_are_the_enum_and_a_fault_knows_its_code():
    assert FAULT_KINDS == ("stuck", "missing", "bias")
    for kind in FAULT_KINDS:
        assert SensorFault("T_D", kind).code is FaultKind[kind.upper()]
    with pytest.raises(ValueError, match=r"SensorFault.kind = 'frozen' must be one of 'stuck', 'missing', 'bias'"):
        SensorFault("T_D", "frozen")
