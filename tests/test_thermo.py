"""Thermodynamics against published data, the thermo package and its own derivatives."""

import numpy as np
import pytest

from batchstill.thermo import kernels, vle
from batchstill.thermo.fit import fit_statistics, fit_wilson, perry_ethanol_water, read_vle_csv
from batchstill.thermo.mixture import (ETHANOL, MMHG, WATER, WILSON_FITTED, Mixture,
                                       WilsonParameters, ethanol_water)
from batchstill.thermo.sensor import SensorModel


def test_antoine_normal_boiling_points():
    # SVA Table B.2 gives 78.2 degC (ethanol) and 100.0 degC (water) at 101.325 kPa
    assert vle.saturation_temperature(WATER, 101325.0) - 273.15 == pytest.approx(100.0, abs=0.05)
    assert vle.saturation_temperature(ETHANOL, 101325.0) - 273.15 == pytest.approx(78.2, abs=0.1)
    T = np.array([320.0, 350.0, 380.0])
    assert np.allclose(vle.saturation_temperature(WATER, vle.vapor_pressure(WATER, T)), T, atol=1e-9)


def test_fitted_set_meets_spec_targets_against_perry(mixture):
    s = fit_statistics(mixture, perry_ethanol_water())
    assert s.n_points == 16
    assert s.mean_abs_dT <= 0.3
    assert s.max_abs_dT <= 1.0
    assert s.mean_abs_dy <= 0.01
    assert 0.88 <= s.azeotrope_x <= 0.91


def test_fitted_azeotrope_matches_measured_one(mixture):
    # measured azeotrope at 1 atm: x = 0.894 at 78.15 degC (Perry); 95.6 wt % at 78.17 degC (Evans 1916)
    x_az, T_az = vle.azeotrope(mixture, 101325.0)
    assert x_az == pytest.approx(0.894, abs=0.01)
    assert T_az - 273.15 == pytest.approx(78.16, abs=0.3)


def test_chemsep_set_puts_the_azeotrope_near_0875():
    x_az, _ = vle.azeotrope(ethanol_water("chemsep"), 101325.0)
    assert x_az == pytest.approx(0.875, abs=0.005)


def test_fitted_set_agrees_with_independent_chemsep_set(mixture):
    # two independently obtained Wilson sets must predict close bubble temperatures
    x = np.linspace(0.0, 1.0, 41)
    a = vle.bubble_point(mixture, x, 101325.0)
    b = vle.bubble_point(ethanol_water("chemsep"), x, 101325.0)
    assert np.max(np.abs(a.T - b.T)) < 1.0
    assert np.max(np.abs(a.y - b.y)) < 0.03


def test_refit_reproduces_shipped_parameters(mixture):
    params, stats = fit_wilson(ethanol_water("chemsep").with_wilson(
        WilsonParameters(382.30, 955.45)), perry_ethanol_water())
    assert params.a12 == pytest.approx(WILSON_FITTED.a12, abs=0.05)
    assert params.a21 == pytest.approx(WILSON_FITTED.a21, abs=0.05)
    # the fit improves on the starting set
    start = fit_statistics(ethanol_water("chemsep"), perry_ethanol_water())
    assert stats.mean_abs_dT < start.mean_abs_dT


@pytest.mark.parametrize("wilson", ["fitted", "chemsep"])
def test_wilson_gammas_match_thermo_package(wilson):
    thermo_wilson = pytest.importorskip("thermo.wilson")
    mix = ethanol_water(wilson)
    r21 = mix.volume_ratio
    R = 1.98720425864083
    # thermo: lambda_ij = exp(a_ij + b_ij / T); ours Lambda12 = (V2/V1) exp(-a12/(R T))
    a = [[0.0, np.log(r21)], [np.log(1.0 / r21), 0.0]]
    b = [[0.0, -mix.wilson.a12 / R], [-mix.wilson.a21 / R, 0.0]]
    for T in (330.0, 351.0, 373.0):
        for x in (0.001, 0.1, 0.3, 0.5, 0.87, 0.999):
            ref = thermo_wilson.Wilson(T=T, xs=[x, 1 - x], lambda_as=a, lambda_bs=b).gammas()
            g1, g2 = vle.wilson_gammas(mix, x, T)
            assert g1 == pytest.approx(ref[0], rel=1e-8)
            assert g2 == pytest.approx(ref[1], rel=1e-8)


def test_bubble_point_converges_everywhere(mixture):
    x = np.linspace(0.0, 1.0, 201)
    p = mixture.packed()
    for P in np.array([600.0, 700.0, 760.0, 800.0, 900.0]) * MMHG:
        bp = vle.bubble_point(mixture, x, P)
        assert bp.iterations <= 8
        g1, g2 = vle.wilson_gammas(mixture, x, bp.T)
        s = x * g1 * vle.vapor_pressure(ETHANOL, bp.T) + (1 - x) * g2 * vle.vapor_pressure(WATER, bp.T)
        assert np.max(np.abs(s / P - 1.0)) < 1e-10
        assert np.all((bp.y >= 0) & (bp.y <= 1))
        # the compiled kernel gives the same answer
        k = kernels.bubble_points_with_derivatives(x, P, p)
        assert np.max(np.abs(k[0] - bp.T)) < 1e-8
        assert np.max(np.abs(k[1] - bp.y)) < 1e-10
        assert np.max(np.abs(k[3] - bp.dT_dx)) < 1e-6
        assert np.max(np.abs(k[4] - bp.dy_dx)) < 1e-8


def test_bubble_point_rejects_nonpositive_pressure(mixture):
    with pytest.raises(ValueError, match="pressure"):
        vle.bubble_point(mixture, 0.3, -5.0)


@pytest.mark.parametrize("x", [0.0, 0.02, 0.3, 0.7, 0.894, 0.97, 1.0])
def test_analytic_derivatives_match_finite_differences(mixture, x):
    P, h = 101325.0, 1e-6
    bp = vle.bubble_point(mixture, x, P)
    lo, hi = max(x - h, 0.0), min(x + h, 1.0)
    a, b = vle.bubble_point(mixture, lo, P), vle.bubble_point(mixture, hi, P)
    assert bp.dT_dx == pytest.approx(float((b.T - a.T) / (hi - lo)), rel=1e-4, abs=1e-5)
    assert bp.dy_dx == pytest.approx(float((b.y - a.y) / (hi - lo)), rel=1e-4, abs=1e-6)
    dP = 1.0
    c, d = vle.bubble_point(mixture, x, P - dP), vle.bubble_point(mixture, x, P + dP)
    assert bp.dT_dP == pytest.approx(float((d.T - c.T) / (2 * dP)), rel=1e-5)
    # the compiled kernel's derivatives are the same
    k = kernels.bubble_point_1(x, P, mixture.packed())
    assert k[3] == pytest.approx(float(bp.dT_dx), rel=1e-8, abs=1e-9)
    assert k[4] == pytest.approx(float(bp.dy_dx), rel=1e-8, abs=1e-10)
    assert k[5] == pytest.approx(float(bp.dT_dP), rel=1e-8)


def test_wilson_temperature_derivatives(mixture):
    x, T, h = 0.4, 350.0, 1e-4
    d = vle._ln_gammas(mixture, np.array(x), np.array(T))
    up = vle._ln_gammas(mixture, np.array(x), np.array(T + h))
    dn = vle._ln_gammas(mixture, np.array(x), np.array(T - h))
    assert d[4] == pytest.approx(float((up[0] - dn[0]) / (2 * h)), rel=1e-6)
    assert d[5] == pytest.approx(float((up[1] - dn[1]) / (2 * h)), rel=1e-6)


def test_enthalpies_watson_and_latent_heat():
    assert vle.heat_of_vaporization(ETHANOL, ETHANOL.t_boil) == pytest.approx(38.56)
    assert vle.heat_of_vaporization(WATER, WATER.t_boil) == pytest.approx(40.65)
    # latent heat falls with temperature and vanishes at the critical point
    assert vle.heat_of_vaporization(WATER, 400.0) < 40.65
    assert vle.heat_of_vaporization(WATER, WATER.t_crit) == 0.0
    mix = ethanol_water()
    # saturated vapour minus saturated liquid of the same composition is the latent heat
    T = 360.0
    dh = vle.vapor_enthalpy(mix, 0.4, T) - vle.liquid_enthalpy(mix, 0.4, T)
    assert dh == pytest.approx(0.4 * vle.heat_of_vaporization(ETHANOL, T) + 0.6 * vle.heat_of_vaporization(WATER, T))
    assert vle.liquid_enthalpy(mix, 0.3, 298.15) == 0.0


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


def test_read_vle_csv_rejects_malformed_data(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("T_C,x,y\n80,0.5,abc\n81,0.4,0.6\n82,0.3,0.55\n")
    with pytest.raises(ValueError, match="not numeric"):
        read_vle_csv(bad)
    bad.write_text("T,x\n80,0.5\n")
    with pytest.raises(ValueError, match="header"):
        read_vle_csv(bad)
    bad.write_text("T_C,x,y\n80,1.5,0.6\n81,0.4,0.6\n82,0.3,0.55\n")
    with pytest.raises(ValueError, match="outside"):
        read_vle_csv(bad)
    with pytest.raises(ValueError, match="does not exist"):
        read_vle_csv(tmp_path / "missing.csv")


def test_mixture_is_data():
    # another binary is only data: a hypothetical ideal pair (Wilson 0, equal volumes) obeys Raoult
    ideal = Mixture(ETHANOL, WATER, WilsonParameters(0.0, 0.0, volume_ratio=1.0))
    g1, g2 = vle.wilson_gammas(ideal, 0.3, 350.0)
    assert g1 == pytest.approx(1.0) and g2 == pytest.approx(1.0)
    assert vle.azeotrope(ideal, 101325.0) is None
    with pytest.raises(ValueError, match="WilsonParameters.a12"):
        WilsonParameters(float("nan"), 1.0)


def test_fitted_set_agrees_with_an_independent_unifac_prediction(mixture):
    # original UNIFAC (group contribution, no ethanol/water data of its own) through the thermo
    # package, with our Antoine constants: an independent check of the fitted Wilson set
    unifac = pytest.importorskip("thermo.unifac")
    from scipy.optimize import brentq

    groups = [{1: 1, 2: 1, 14: 1}, {16: 1}]  # CH3, CH2, OH | H2O
    P = 101325.0

    def gammas(x, T):
        return unifac.UNIFAC.from_subgroups(T=T, xs=[x, 1 - x], chemgroups=groups, version=0).gammas()

    xs = np.array([0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.85, 0.95])
    ours = vle.bubble_point(mixture, xs, P)
    for x, T, y in zip(xs, ours.T, ours.y):
        def f(t):
            g = gammas(x, t)
            return x * g[0] * vle.vapor_pressure(ETHANOL, t) + (1 - x) * g[1] * vle.vapor_pressure(WATER, t) - P

        Tu = brentq(f, 340.0, 380.0)
        yu = x * gammas(x, Tu)[0] * vle.vapor_pressure(ETHANOL, Tu) / P
        assert abs(T - Tu) < 1.2
        assert abs(y - yu) < 0.03


@pytest.mark.parametrize("wilson", ["fitted", "chemsep"])
def test_the_bubble_point_table_agrees_with_the_root(wilson):
    # packed_with_table(mixture, P) carries a table of bubble points: the right-hand side reads them from
    # it, Newton elsewhere starts from it; both must give the root of the numpy reference (to
    # machine precision), at every x, and the same as the cold start within its tolerance
    from batchstill.thermo.mixture import GUESS_SIZE, N_MIX_PARAMS, ethanol_water

    mix = ethanol_water(wilson)
    P = 101325.0
    from batchstill.thermo.tables import packed_with_table

    cold, table = mix.packed(), packed_with_table(mix, P)
    assert len(table) == N_MIX_PARAMS + GUESS_SIZE and table[N_MIX_PARAMS] == P
    assert np.array_equal(table[:N_MIX_PARAMS], cold)
    x = np.concatenate([np.linspace(0.0, 1.0, 401), np.random.default_rng(3).uniform(0, 0.02, 200)])
    ref = vle.bubble_point(mix, x, P, tol=1e-14)
    # the table's interpolant is closer to the root than Newton's acceptance (4e-10 K)
    guess = np.array([kernels.bubble_guess(xi, P, table) for xi in x])
    assert np.max(np.abs(guess - ref.T)) < 5e-11
    T_tab, y_tab, K_tab = np.array([kernels.bubble_T_y(xi, P, table) for xi in x]).T
    assert np.array_equal(T_tab, guess) and np.max(np.abs(y_tab - ref.y)) < 1e-12
    assert np.max(np.abs(K_tab / ref.K1 - 1.0)) < 1e-11
    # the pure components' vapour enthalpies at the bubble temperature, read from the table
    rows = np.array([kernels.tabulated(xi, P, table) for xi in x])
    assert rows[:, 0].all() and np.array_equal(rows[:, 1], T_tab) and np.array_equal(rows[:, 2], K_tab)
    H_ref = np.array([kernels.component_vapor_enthalpies(t, cold) for t in ref.T])
    assert np.max(np.abs(rows[:, 3:] - H_ref)) < 1e-11  # kJ/mol, of ~40-50
    assert not kernels.tabulated(0.3, 90000.0, table)[0] and not kernels.tabulated(0.3, P, cold)[0]
    for p in (cold, table):
        T = np.array([kernels.bubble_T_y(xi, P, p)[0] for xi in x])
        y = np.array([kernels.bubble_T_y(xi, P, p)[1] for xi in x])
        T1 = np.array([kernels.bubble_point_1(xi, P, p)[0] for xi in x])
        assert np.max(np.abs(T - ref.T)) < 1e-9 and np.max(np.abs(T1 - ref.T)) < 1e-9
        assert np.max(np.abs(y - ref.y)) < 1e-11
    # at another pressure the table is not used: the same bits as without it
    for xi in (0.01, 0.3, 0.8):
        assert kernels.bubble_T_y(xi, 90000.0, table) == kernels.bubble_T_y(xi, 90000.0, cold)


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
