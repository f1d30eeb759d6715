"""Vapour-liquid equilibrium (batchstill.thermo.vle): published data, the azeotrope, derivatives, enthalpies."""

import numpy as np
import pytest

from batchstill.thermo import kernels, vle
from batchstill.thermo.fit import fit_statistics, perry_ethanol_water
from batchstill.thermo.mixture import ETHANOL, MMHG, WATER, ethanol_water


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


@pytest.mark.parametrize("P", [-5.0, 0.0, np.inf, np.nan])
def test_bubble_point_names_a_pressure_that_is_not_positive_and_finite(mixture, P):
    with pytest.raises(ValueError, match=rf"^bubble_point: P = {P!r} Pa must be a positive finite pressure$"):
        vle.bubble_point(mixture, 0.3, P)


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


@pytest.mark.parametrize("name, x, P, needle", [
    ("x", "fig8", 101325.0, "x = 'fig8' must be a number or an array of numbers"),
    ("x", {}, 101325.0, "x = {} must be a number or an array of numbers"),
    ("P", 0.3, object(), "P = <object object at"),
    ("P", [0.1, 0.2, 0.3], [1e5, 1e5], "must be one pressure or one for each x (3,)"),
    ("P", 0.3, 1e300, "P = 1e+300 Pa is beyond ethanol's Antoine equation"),
])
def test_bubble_point_names_an_argument_that_is_not_a_number_it_can_take(mixture, name, x, P, needle):
    with pytest.raises(ValueError, match=rf"^bubble_point: {name} = ") as err:
        vle.bubble_point(mixture, x, P)
    assert needle in str(err.value)
