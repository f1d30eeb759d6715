"""The controller issue: the paper's mechanism on its own drum model, the corrected ASE, and the
cascade GMC (cgmc_ase) against the paper's PI and an equally tuned PI on the physical plant."""

import dataclasses
import functools

import numpy as np
import pytest

from batchstill.report import _physical_sign_pi, paper_drum
from batchstill.scenarios import BENCHMARK, get_scenario
from batchstill.scenarios.runner import run_scenario

BENCH = [s.id for s in BENCHMARK]


@functools.lru_cache(maxsize=None)
def physical(sid):
    """The runs of scenario ``sid`` on the physical plant (each simulated once for the module)."""
    return run_scenario(get_scenario(sid), figures=False).metrics["runs"]


@functools.lru_cache(maxsize=None)
def on_paper_drum(sid):
    return run_scenario(paper_drum(get_scenario(sid)), figures=False,
                        controllers={"pi_physical_sign": _physical_sign_pi}).metrics["runs"]


# --- the paper's own drum ---------------------------------------------------------------------

@pytest.mark.parametrize("sid", ["fig8", "fig9", "fig10", "fig11"])
def test_on_the_paper_drum_the_papers_gmc_works_and_only_the_papers_pi_sign_does(sid):
    d, p = on_paper_drum(sid), physical(sid)
    assert d["gmc_ase"]["ise"] * 10 <= p["gmc_ase"]["ise"]  # the same law, ten times better there
    assert d["pi"]["ise"] * 10 <= d["pi_physical_sign"]["ise"]  # the paper's literal sign is right there
    assert d["gmc_ase"]["conservation_ethanol_rel_error"] > 1e-3  # that plant makes or destroys ethanol
    assert p["gmc_ase"]["conservation_ethanol_rel_error"] <= 1e-8


def test_paper_drum_variant_is_declared_as_the_paper_had_it():
    scn = paper_drum(get_scenario("fig8"))
    assert scn.id == "fig8_paper_drum"
    assert scn.column.drum_model == "paper_eq19" and scn.control.pi_direction == "paper"
    assert scn.controllers == ("gmc_ase", "pi")


# --- the corrected ASE ------------------------------------------------------------------------

def test_holdup_corrected_ase_recovers_the_component_vapour_flow_on_the_physical_plant():
    for term, bound in (("holdup_corrected", 0.02), ("paper", None)):
        scn = get_scenario("fig3")
        scn = dataclasses.replace(scn, ase=dataclasses.replace(scn.ase, drum_term=term))
        ts = run_scenario(scn, figures=False).timeseries["timeseries.csv"]
        late = ts[ts.t_min >= 142.0 - 1e-9]
        worst = float(np.max(np.abs(late.Vy_hat - late.Vy) / late.Vy))
        if bound is not None:
            assert worst <= bound, worst
        else:
            paper_worst = worst
    assert paper_worst > 0.01  # eq. 24 as printed is biased while the drum holdup moves


# --- cgmc_ase on the benchmark ------------------------------------------------------------------

@pytest.mark.parametrize("sid", BENCH)
def test_cgmc_beats_the_papers_pi_and_the_tuned_pi_in_ise(sid):
    r = physical(sid)
    assert r["cgmc_ase"]["completed"]
    assert r["cgmc_ase"]["ise"] < r["pi"]["ise"]
    assert r["cgmc_ase"]["ise"] < r["pi_tuned"]["ise"]


@pytest.mark.parametrize("sid", BENCH)
def test_cgmc_does_not_park_at_a_reflux_bound_and_the_drum_is_held(sid):
    r = physical(sid)
    assert r["cgmc_ase"]["time_at_reflux_bound_min"] < 0.25 * 45.0
    for name, run in r.items():
        assert run["drum_at_minimum_min"] == 0.0, name  # the limiter stays out of play
        assert run["conservation_total_rel_error"] <= 1e-8 and run["conservation_ethanol_rel_error"] <= 1e-8


def test_cgmc_reflux_is_smoother_than_the_tuned_pi_under_noise():
    r = physical("noisy-servo")
    assert r["cgmc_ase"]["reflux_total_variation"] < r["pi_tuned"]["reflux_total_variation"]


def test_the_papers_gmc_still_fails_on_the_physical_plant_with_the_drum_held():
    r = physical("servo")
    assert r["gmc_ase"]["ise"] > 100 * r["pi"]["ise"]


def test_cgmc_observer_estimates_the_component_vapour_flow():
    est = physical("servo")["cgmc_ase"]["estimator"]
    assert est["Vy_rmse"] < 2.0  # mol/min, of about 100


@pytest.mark.system
@pytest.mark.parametrize("sid", BENCH)
def test_halving_the_sample_time_changes_the_cascade_ise_by_less_than_2_percent(sid):
    # the PIs' heat-step ISE moves by 4-6 % (they cycle at this operating point; docs/cgmc.md)
    scn = dataclasses.replace(get_scenario(sid), controllers=("cgmc_ase",))
    half = run_scenario(dataclasses.replace(scn, control_interval=scn.control_interval / 2), figures=False)
    assert half.metrics["runs"]["cgmc_ase"]["ise"] == pytest.approx(physical(sid)["cgmc_ase"]["ise"], rel=0.02)


@pytest.mark.system
@pytest.mark.parametrize("sid", ["sensor-bias", "bias-onset", "pressure-step"])
def test_halving_the_sample_time_leaves_the_cascade_ise_of_the_trust_cases(sid):
    scn = dataclasses.replace(get_scenario(sid), controllers=("cgmc_ase",))
    whole = run_scenario(scn, figures=False, series=False).metrics["runs"]["cgmc_ase"]["ise"]
    half = run_scenario(dataclasses.replace(scn, control_interval=scn.control_interval / 2), figures=False,
                        series=False).metrics["runs"]["cgmc_ase"]["ise"]
    assert half == pytest.approx(whole, rel=0.02)


def _random_case(rng):
    """A seeded case of the kinds a plant meets (docs/cgmc.md, "Trust"): a thermometer offset
    from the start or appearing mid-batch, noise on both thermometers, a set-point ramp, a
    measured pressure step, or an offset with noise; on one of the three noise-free benchmark
    scenarios.  Returns (scenario id, values, faults)."""
    from batchstill.simulation.schedule import SensorFault

    kind = rng.choice(["bias", "onset", "noise", "ramp", "pressure", "combined"])
    sid = str(rng.choice(["servo", "heat-step", "efficiency-step"]))
    values, faults = {}, []
    if kind in ("bias", "onset", "combined"):
        start = 0.0 if kind != "onset" else round(float(rng.uniform(145.0, 175.0)), 2)
        faults.append(SensorFault(str(rng.choice(["T_NT", "T_D"])), "bias", start, 1e5,
                                  round(float(rng.uniform(-0.5, 0.5)), 3)))
    if kind in ("noise", "combined"):
        sd = round(float(rng.uniform(0.02, 0.15)), 3)
        values.update({"measurement.noise.T_D": sd, "measurement.noise.T_NT": sd,
                       "measurement.noise.seed": int(rng.integers(0, 10_000))})
    if kind == "ramp":
        a, b = (round(float(v), 3) for v in rng.uniform(0.80, 0.87, 2))
        t0, span, step = round(float(rng.uniform(145.0, 160.0)), 1), float(rng.uniform(10.0, 25.0)), \
            float(rng.choice([0.05, 0.25, 0.5, 1.0]))
        n = max(1, round(span / step))
        values["schedule.setpoint"] = [[140.0, a]] + [[round(t0 + step * k, 4), round(a + (b - a) * k / n, 6)]
                                                      for k in range(1, n + 1)]
        sid = "servo"
    if kind == "pressure":
        values["schedule.pressure"] = [[round(float(rng.uniform(150.0, 175.0)), 1),
                                        float(rng.uniform(740.0, 790.0)) / 760.0 * 101325.0]]
    return sid, values, tuple(faults)


@pytest.mark.system
def test_cgmc_ase_on_sixty_seeded_cases_it_was_not_tuned_on():
    """The acceptance of docs/cgmc.md on cases drawn at random: ISE at most 1.03 x the better PI's
    in at least 90 % of them, never 2 x worse, never more than 50 swings of the reflux."""
    from batchstill.configfile import scenario_with

    rng = np.random.default_rng(11)
    ratios, swings = [], []
    for _ in range(60):
        sid, values, faults = _random_case(rng)
        scn = scenario_with(get_scenario(sid), values) if values else get_scenario(sid)
        scn = dataclasses.replace(scn, controllers=("cgmc_ase", "pi", "pi_tuned"), noise_seeds=1,
                                  schedule=dataclasses.replace(scn.schedule, faults=faults))
        r = run_scenario(scn, figures=False, series=False).metrics["runs"]
        ratios.append(r["cgmc_ase"]["ise"] / min(r["pi"]["ise"], r["pi_tuned"]["ise"]))
        swings.append(r["cgmc_ase"]["reflux_swings"])
    ratios = np.array(ratios)
    assert np.mean(ratios <= 1.03) >= 0.9 and ratios.max() < 2.0 and max(swings) <= 50
