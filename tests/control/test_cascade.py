"""The cascade GMC (batchstill.control.cascade) and its tuning."""

import pytest
from support import LIM, meas

from batchstill.signals import Estimate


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
    from batchstill.thermo.mixture import ethanol_water
    from batchstill.thermo.vle import bubble_point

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
