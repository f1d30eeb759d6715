"""The controllers: directions, bumpless start, clamping and anti-windup, fallback."""

import math

import pytest

from batchstill.control import ConditionalIntegrator, GMCController, OutputLimits, PIController, level_controller
from batchstill.signals import Estimate, Measurement


def meas(x_D=0.87, m_D=900.0, D=60.0, R=68.0):
    return Measurement(t=0.0, T_D=351.2, T_B=356.0, T_1=353.0, x_D=x_D, x_B=0.2, x_1=0.5, m_D=m_D,
                       m_B=8000.0, R=R, D=D, Q_R=5000.0, pressure=101325.0)


LIM = OutputLimits(0.0, 225.0)


def test_pi_start_is_bumpless_and_raises_reflux_when_lean():
    pi = PIController(gain=9997.5, integral_time=0.992, limits=LIM)
    pi.start(meas(x_D=0.865), None, 0.87, 68.0)
    assert pi.output == 68.0
    assert pi.update(meas(x_D=0.865), None, 0.87, 0.1) == pytest.approx(68.0 + 9997.5 * 0.005 * 0.1 / 0.992)
    pi2 = PIController(gain=1000.0, integral_time=1.0, limits=LIM)
    pi2.start(meas(x_D=0.87), None, 0.87, 68.0)
    assert pi2.update(meas(x_D=0.86), None, 0.87, 0.1) > 68.0  # too lean: more reflux
    pi3 = PIController(gain=1000.0, integral_time=1.0, limits=LIM)
    pi3.start(meas(x_D=0.87), None, 0.87, 68.0)
    assert pi3.update(meas(x_D=0.88), None, 0.87, 0.1) < 68.0  # too rich: less reflux


def test_pi_clamps_and_does_not_wind_up():
    pi = PIController(gain=1000.0, integral_time=1.0, limits=LIM)
    pi.start(meas(), None, 0.87, 68.0)
    for _ in range(500):  # 50 min far too lean: saturates at the upper bound
        out = pi.update(meas(x_D=0.70), None, 0.87, 0.1)
    assert out == 225.0
    frozen = pi.integral.value
    pi.update(meas(x_D=0.70), None, 0.87, 0.1)
    assert pi.integral.value == frozen  # no integration while saturated in the error's direction
    # error reverses: the output leaves the bound at once (a wound-up integral would hold it)
    assert pi.update(meas(x_D=0.90), None, 0.87, 0.1) < 225.0


def test_conditional_integrator_integrates_when_the_error_pulls_out_of_saturation():
    ci = ConditionalIntegrator(1.0)
    ci.accept(2.0, raw=300.0, clamped=225.0, pushes_up=False)
    assert ci.value == 2.0
    ci.accept(3.0, raw=300.0, clamped=225.0, pushes_up=True)
    assert ci.value == 2.0


def test_gmc_is_the_papers_eq_20():
    g = GMCController(K1=5.0, K2=0.0005, limits=LIM)
    m = meas(x_D=0.86)
    g.start(m, None, 0.87, 68.0)
    est = Estimate(t=0.0, Vy=112.0, k_B=2.4)
    R = g.update(m, est, 0.87, 0.1)
    e = 0.87 - 0.86
    assert R == pytest.approx((112.0 - 900.0 * (5.0 * e + 0.0005 * e * 0.1)) / 0.86 - 60.0)
    # the drum model (eq. 19) calls for *less* reflux when the distillate is too lean
    assert R < 112.0 / 0.86 - 60.0


def test_gmc_falls_back_to_its_last_output_on_an_invalid_estimate():
    g = GMCController(limits=LIM)
    m = meas()
    g.start(m, None, 0.87, 68.0)
    first = g.update(m, Estimate(t=0.0, Vy=111.0, k_B=2.4), 0.87, 0.1)
    assert g.update(m, Estimate(t=0.1, Vy=math.nan, k_B=2.4, valid=False), 0.87, 0.1) == first
    assert g.update(m, None, 0.87, 0.1) == first
    assert g.fallbacks == 2


def test_level_controller_raises_distillate_when_the_drum_is_too_full():
    lc = level_controller(gain=0.5, integral_time=20.0, limits=OutputLimits(0.0, 225.0))
    lc.start(meas(m_D=900.0), None, 900.0, 60.0)
    assert lc.update(meas(m_D=950.0), None, 900.0, 0.1) > 60.0
    lc2 = level_controller(gain=0.5, integral_time=20.0, limits=OutputLimits(0.0, 225.0))
    lc2.start(meas(m_D=900.0), None, 900.0, 60.0)
    assert lc2.update(meas(m_D=850.0), None, 900.0, 0.1) < 60.0


@pytest.mark.parametrize("kwargs,needle", [
    (dict(gain=-1.0, integral_time=1.0, limits=LIM), "gain"),
    (dict(gain=1.0, integral_time=0.0, limits=LIM), "integral_time"),
    (dict(gain=1.0, integral_time=1.0, limits=LIM, direction=0), "direction"),
])
def test_pi_rejects_bad_settings(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        PIController(**kwargs)


def test_output_limits_validate():
    with pytest.raises(ValueError, match="OutputLimits"):
        OutputLimits(10.0, 5.0)
    with pytest.raises(ValueError, match="GMC K1"):
        GMCController(K1=-1.0)


# --- the cascade GMC (cgmc_ase) --------------------------------------------------------------

def _cascade_estimate(x_D=0.83, x_NT=0.815, theta_drum=0.17, theta_tray=0.64):
    return Estimate(t=0.0, Vy=None, x_D=x_D, valid=True, x_NT=x_NT, theta_drum=theta_drum, theta_tray=theta_tray)


def _cascade(**kw):
    from batchstill.control import CascadeGMC, CascadeTuning
    from batchstill.thermo.mixture import ethanol_water

    c = CascadeGMC(ethanol_water(), 101325.0, 0.8, tuning=CascadeTuning(**kw), limits=LIM)
    m = meas(x_D=0.83, R=90.0)._replace(V_NT=127.0)
    c.start(m, _cascade_estimate(), 0.83, 90.0)
    return c, m


def test_cascade_outer_loop_asks_a_richer_top_tray_when_the_distillate_is_lean():
    from batchstill.thermo.vle import bubble_point
    from batchstill.thermo.mixture import ethanol_water

    c, m = _cascade(K2=0.0)
    c.update(m, _cascade_estimate(x_D=0.830), 0.83, 0.05)
    at_sp = c.target
    c.update(m, _cascade_estimate(x_D=0.825), 0.83, 0.05)
    lean = c.target
    # m_D x_D' = V_NT (theta_drum + E y*(x_NT) - x_D): at e = 0 the target holds x_D' = 0
    y_star = float(bubble_point(ethanol_water(), at_sp, 101325.0).y)
    assert 0.17 + 0.8 * y_star == pytest.approx(0.830, abs=1e-9)
    assert lean > at_sp


def test_cascade_inner_loop_raises_reflux_when_the_top_tray_is_lean():
    c, m = _cascade(K2=0.0)
    R_rich = c.update(m, _cascade_estimate(x_NT=0.8170), 0.83, 0.05)
    R_lean = c.update(m, _cascade_estimate(x_NT=0.8165), 0.83, 0.05)
    assert R_lean > R_rich  # reflux is richer than the tray: more of it enriches the tray


def test_cascade_never_asks_more_than_the_condensate_and_falls_back_without_an_estimate():
    c, m = _cascade()
    R = c.update(m, _cascade_estimate(x_D=0.80), 0.83, 0.05)  # very lean: wants all the reflux it can get
    assert R == pytest.approx(m.V_NT)
    held = c.update(m, _cascade_estimate()._replace(valid=False), 0.83, 0.05)
    assert held == R and c.fallbacks == 1
    assert c.update(m, None, 0.83, 0.05) == R and c.fallbacks == 2


@pytest.mark.parametrize("field,value", [("K1", -1.0), ("K3", 0.0), ("alpha_drum", -2.0), ("filter_time", -0.1),
                                         ("tray_holdup", 0.0), ("min_difference", 2.0), ("K1_up", -1.0),
                                         ("noise_ref", 0.0), ("noise_ref_tray", -1.0), ("K2", float("nan"))])
def test_cascade_tuning_rejects_bad_values(field, value):
    from batchstill.control import CascadeTuning

    with pytest.raises(ValueError, match=f"CascadeTuning.{field}"):
        CascadeTuning(**{field: value})
