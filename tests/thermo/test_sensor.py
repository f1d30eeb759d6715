"""The sensor model (batchstill.thermo.sensor): temperature to composition."""

import numpy as np
import pytest

from batchstill.thermo import kernels, vle
from batchstill.thermo.mixture import MMHG
from batchstill.thermo.sensor import SensorModel


def test_sensor_round_trip_on_the_lower_branch(mixture):
    s = SensorModel(mixture, 101325.0)
    assert 0.88 < s.x_top < 0.91
    x = np.linspace(0.0, s.x_top - 1e-3, 60)
    T = vle.bubble_point(mixture, x, 101325.0).T
    assert np.max(np.abs(s.composition(T) - x)) < 1e-7


def test_sensor_clamps_outside_its_range(mixture):
    s = SensorModel(mixture, 101325.0)
    T_top, T_bottom = s.temperature_range
    assert s.composition(T_bottom + 5.0) == 0.0
    assert s.composition(T_top - 0.5) == pytest.approx(s.x_top)
    # monotone: hotter means leaner
    T = np.linspace(T_top + 1e-3, T_bottom - 1e-3, 50)
    assert np.all(np.diff(s.composition(T)) < 0)


def test_sensor_at_wrong_pressure_is_biased(mixture):
    # the point of the paper's pressure scenario: a higher true pressure raises T, the sensor
    # (at 760 mmHg) reads a leaner liquid
    T_true = vle.bubble_point(mixture, 0.8, 780 * MMHG).T
    x_read = SensorModel(mixture, 760 * MMHG).composition(T_true)
    assert x_read < 0.8 - 0.05


def test_sensor_sensitivity_grows_towards_the_azeotrope(mixture):
    s = SensorModel(mixture)
    assert s.sensitivity(0.87) > 10 * s.sensitivity(0.3)


def test_the_sensor_inversion_started_from_the_table_finds_the_same_composition(mixture):
    sm = SensorModel(mixture, 101325.0)
    hot, cold = reversed(sm.temperature_range)
    T = np.linspace(cold + 1e-6, hot - 1e-6, 300)
    with_table = np.array([kernels.composition_from_temperature_ends(t, 101325.0, sm._packed, sm.x_top, hot, cold)
                           for t in T])
    without = np.array([kernels.composition_from_temperature_ends(t, 101325.0, mixture.packed(), sm.x_top, hot,
                                                                  cold) for t in T])
    assert np.max(np.abs(with_table - without)) < 1e-9
    assert np.max(np.abs(vle.bubble_point(mixture, with_table, 101325.0).T - T)) < 1e-9
    # the guess alone is already close (a start, not an answer); NaN (the linear start is used)
    # only within the last grid piece below the azeotrope, where T(x) turns
    g = np.array([kernels.composition_guess(t, 101325.0, sm._packed, sm.x_top) for t in T])
    ok = np.isfinite(g)
    assert ok.mean() > 0.95 and np.all(with_table[~ok] > 0.85)
    assert np.max(np.abs(g[ok] - with_table[ok])) < 1e-5
    assert np.isnan(kernels.composition_guess(T[10], 101325.0, mixture.packed(), sm.x_top))


def test_a_missing_reading_has_no_composition_and_reads_no_table_out_of_bounds():
    """A NaN temperature (a missing sensor) inverts to NaN, and the table gives NaN for a NaN or
    negative composition, with bounds-checked twins (numba checks every index): the table index
    of int(sqrt(nan)) is undefined, and after a change of the kernels it crashed the process."""
    import math

    import numba

    from batchstill.column import Column
    from batchstill.thermo.tables import packed_with_table

    col = Column()
    p = packed_with_table(col.mixture, col.pressure)
    P = col.pressure
    x_top = 0.894
    T_lo, T_hi = kernels.bubble_point_1(0.0, P, p)[0], kernels.bubble_point_1(x_top, P, p)[0]
    tab = numba.njit(boundscheck=True)(kernels.tabulated.py_func)
    for x in (math.nan, -0.1):
        for f in (kernels.tabulated, tab):
            found, *values = f(x, P, p)
            assert found and all(math.isnan(v) for v in values), (x, values)
    inv = numba.njit(boundscheck=True)(kernels.composition_from_temperature_ends.py_func)
    for f in (kernels.composition_from_temperature_ends, inv):
        assert math.isnan(f(math.nan, P, p, x_top, T_lo, T_hi))
        x = f(0.5 * (T_lo + T_hi), P, p, x_top, T_lo, T_hi)  # and a reading still inverts
        assert 0.0 < x < x_top and abs(kernels.bubble_point_1(x, P, p)[0] - 0.5 * (T_lo + T_hi)) < 1e-8
