"""The paper's claims and the behaviour of its figures (batchstill.scenarios.claims and the figure scenarios)."""

import pytest
from support import outcome, runs

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario


def test_fig4_estimates_converge_after_a_large_initialisation_error():
    est = runs("fig4")["open_loop"]["estimator"]
    assert est["Vy_settle_min"] is not None and est["Vy_settle_min"] <= 10
    assert est["kB_settle_min"] is not None and est["kB_settle_min"] <= 20
    # the run really starts from the declared error (the runner passes estimator_initial on) ...
    ts = outcome("fig4").timeseries["timeseries.csv"]
    first = ts[ts.t_min >= 140].iloc[0]
    assert abs(first.Vy_hat - first.Vy) / first.Vy > 0.25 and abs(first.kB_hat - first.k_B) / first.k_B > 0.4
    # ... and ends within 2 % of the truth
    last = ts.iloc[-1]
    assert abs(last.Vy_hat - last.Vy) / last.Vy < 0.02 and abs(last.kB_hat - last.k_B) / last.k_B < 0.02


@pytest.mark.parametrize("sid", ["fig3", "fig6"])
def test_estimates_stay_bounded_and_settle_after_each_step(sid):
    est = runs(sid)["open_loop"]["estimator"]
    for q in ("Vy", "kB"):
        assert est[f"{q}_max_rel_error_after_1min"] <= 0.5
        assert all(d["settle_min"] is not None for d in est[f"{q}_settle_after_each"])


def test_fig8_pi_reaches_the_reflux_bound():
    p = runs("fig8")["pi"]
    assert p["reflux_max"] == 225.0
    assert p["time_at_reflux_bound_min"] > 1.0


def test_fig11_noise_makes_the_pi_reflux_chatter_more_than_gmc_ase():
    r = runs("fig11")
    assert r["pi"]["reflux_total_variation"] > 2 * r["gmc_ase"]["reflux_total_variation"]
    assert r["pi"]["reflux_total_variation"] > 20 * runs("fig8")["pi"]["reflux_total_variation"]


@pytest.mark.xfail(strict=True, reason="paper claim not reproduced: eq. 20 (from the constant-holdup drum "
                                        "model, eq. 19) drives the reflux to zero; docs/deviations.md")
@pytest.mark.parametrize("sid", ["fig8", "fig9", "fig10", "fig11"])
def test_paper_claim_gmc_ase_has_lower_ise_than_pi(sid):
    r = runs(sid)
    assert r["gmc_ase"]["ise"] < r["pi"]["ise"]


@pytest.mark.parametrize("sid", ["fig8", "fig9", "fig10"])
def test_gmc_ase_collapses_to_zero_reflux_on_the_rigorous_plant(sid):
    # the mechanism behind the non-reproduction: with the drum outflows at x_D, R does not enter
    # d x_D/dt; eq. 20 lowers R when x_D is lean, which starves the column
    g = runs(sid)["gmc_ase"]
    ts = outcome(sid).timeseries["timeseries_gmc_ase.csv"]
    prod = ts[ts.t_min > 145]
    assert (prod.R_cmd.dropna() == 0.0).mean() > 0.9
    assert g["x_D_end"] < 0.6
    assert g["drum_holdup_range_pct"] > 100


@pytest.mark.xfail(strict=True, reason="paper claim not reproduced: with the paper's level PI the drum is not "
                                        "held, so the drum balance the ASE assumes is biased; docs/deviations.md")
def test_paper_claim_fig5_estimate_tracks_through_the_heat_input_step():
    est = runs("fig5")["open_loop"]["estimator"]
    assert all(d["settle_min"] is not None for d in est["Vy_settle_after_each"])


def test_fig5_with_the_retuned_level_controller_the_vy_estimate_tracks():
    from batchstill.report import level_retuned

    oc = run_scenario(level_retuned(get_scenario("fig5")), figures=False)
    est = oc.metrics["runs"]["open_loop"]["estimator"]
    assert all(d["settle_min"] is not None and d["settle_min"] < 5 for d in est["Vy_settle_after_each"])
    assert oc.metrics["runs"]["open_loop"]["drum_holdup_range_pct"] < 10


def test_fig3_drum_holdup_claim_needs_the_retuned_level_controller():
    from batchstill.report import level_retuned

    assert runs("fig3")["open_loop"]["drum_holdup_range_pct"] > 1.0  # paper gains: drum drifts
    oc = run_scenario(level_retuned(get_scenario("fig3")), figures=False)
    assert oc.metrics["runs"]["open_loop"]["drum_holdup_range_pct"] <= 1.0  # paper: +-0.5 %


def test_fig7_pressure_step_biases_the_sensor_model():
    ts = outcome("fig7").timeseries["timeseries.csv"]
    during = ts[(ts.t_min > 166) & (ts.t_min < 175)]
    # 780 mmHg read at 760: hotter liquid, read far leaner near the azeotrope
    assert (during.x_15 - during.x_D_meas).min() > 0.1
