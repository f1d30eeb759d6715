"""The cascade GMC (batchstill.control.cascade) and its tuning."""

import numpy as np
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


def _rates(setpoints, dt=0.05):
    from batchstill.control import kernels as K

    st = np.zeros(K.CG_N_STATE)
    K.cascade_start(st, np.zeros(K.CGP_MIX), np.zeros(16), setpoints[0], 0.0)
    return np.array([K.setpoint_rate(st, sp, dt) for sp in setpoints[1:]])


def test_a_staircase_is_a_ramp_and_a_step_is_not():
    dt = 0.05
    # a ramp of -0.04 in 30 min written as a step every sample, then held
    stairs = list(0.87 - 0.04 * np.arange(601) / 600) + [0.83] * 40
    r = _rates(stairs, dt)
    assert r[0] == 0.0  # its first step is a step
    assert np.allclose(r[1:600], -0.04 / 30.0, rtol=1e-9)
    assert np.all(r[602:] == 0.0)  # held: the ramp is over once the next step is overdue
    # a step every 0.5 min: the rate is the step over the interval
    coarse = np.repeat(0.87 - 0.002 * np.arange(20), 10)
    assert np.allclose(_rates(list(coarse), dt)[19:195], -0.002 / 0.5)
    # single steps, steps far apart, and steps that turn back have no rate
    assert np.all(_rates([0.87] * 10 + [0.85] * 10, dt) == 0.0)
    assert np.all(_rates([0.87] * 10 + [0.85] * 300 + [0.83] * 10, dt) == 0.0)
    assert np.all(_rates([0.85, 0.86, 0.85, 0.86, 0.85], dt) == 0.0)


@pytest.mark.parametrize("start,end", [(0.87, 0.83), (0.83, 0.86)])
def test_cgmc_ase_follows_a_set_point_ramp_no_worse_than_either_pi(start, end):
    """The outer GMC asks x_D' = r' + K1 e + K2 int e: on a ramp it does not lag by r'/K1."""
    import dataclasses

    from batchstill.configfile import scenario_with
    from batchstill.scenarios import get_scenario
    from batchstill.scenarios.runner import run_scenario

    steps = [[140.0, start]] + [[150.0 + 0.5 * k, start + (end - start) * k / 60] for k in range(1, 61)]
    scn = scenario_with(dataclasses.replace(get_scenario("servo"), controllers=("cgmc_ase", "pi", "pi_tuned")),
                        {"schedule.setpoint": steps, "scenario.assessment_start": 150.0})
    runs = run_scenario(scn, figures=False, series=False).metrics["runs"]
    assert runs["cgmc_ase"]["ise"] <= 1.03 * min(runs["pi"]["ise"], runs["pi_tuned"]["ise"])


def test_the_inner_loop_scheduled_on_noise_trades_ise_for_a_reflux_that_is_no_relay():
    """noisy-servo over its 20 seeds: unscheduled, the reflux is a relay (most of the batch at
    a bound, about 30 swings); with noise_ref_inner = 0.008 K less than half the batch at a
    bound and at most 10 swings at the 90th percentile, at a higher ISE that still beats
    both PIs at the median and the 90th percentile."""
    import dataclasses

    from batchstill.configfile import scenario_with
    from batchstill.scenarios import get_scenario
    from batchstill.scenarios.runner import run_scenario

    def over(ref, runs=("cgmc_ase",)):
        scn = scenario_with(dataclasses.replace(get_scenario("noisy-servo"), controllers=runs),
                            {"controller.cgmc.noise_ref_inner": ref})
        return {k: r["over_seeds"] for k, r in run_scenario(scn, figures=False, series=False).metrics["runs"].items()}

    relay = over(None)["cgmc_ase"]
    assert relay["p90"]["time_at_bound_min"] > 35.0 and relay["p90"]["reflux_swings"] > 20
    runs = over(0.008, ("cgmc_ase", "pi", "pi_tuned"))
    smooth = runs["cgmc_ase"]
    assert smooth["p90"]["time_at_bound_min"] < 22.5 and smooth["p90"]["reflux_swings"] <= 10
    assert smooth["median"]["ise"] > relay["median"]["ise"]
    for q in ("median", "p90"):
        assert smooth[q]["ise"] < min(runs["pi"][q]["ise"], runs["pi_tuned"][q]["ise"])
