"""Every experiment of the paper: declarations, conservation, the paper's claims as measured on
our plant (including the ones that do not reproduce), and discretisation convergence."""

import dataclasses
import functools
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from batchstill.scenarios import SCENARIOS, get_scenario
from batchstill.scenarios.runner import run_scenario
from batchstill.simulation.schedule import Noise, Schedule


@functools.lru_cache(maxsize=None)
def outcome(sid: str):
    return run_scenario(get_scenario(sid), figures=False)


def runs(sid):
    return outcome(sid).metrics["runs"]


def test_registry_has_one_scenario_per_figure_and_the_benchmark():
    from batchstill.scenarios import PAPER_SCENARIOS

    assert list(PAPER_SCENARIOS) == [f"fig{i}" for i in range(2, 12)]
    assert list(SCENARIOS) == list(PAPER_SCENARIOS) + ["servo", "heat-step", "efficiency-step", "noisy-servo"]
    assert {SCENARIOS[f"fig{i}"].kind for i in range(3, 8)} == {"estimator"}
    assert {SCENARIOS[f"fig{i}"].kind for i in range(8, 12)} == {"control"}


@pytest.mark.parametrize("sid", [f"fig{i}" for i in range(3, 12)])
def test_every_run_completes_and_conserves_moles(sid):
    oc = outcome(sid)
    assert oc.metrics["completed"], oc.message
    for name, r in oc.metrics["runs"].items():
        assert r["conservation_total_rel_error"] <= 1e-8, name
        assert r["conservation_ethanol_rel_error"] <= 1e-8, name
    for ts in oc.timeseries.values():
        assert (ts[[f"m_{k}" for k in range(16)]].to_numpy() > 0).all()
        assert (ts[["R", "D"]].to_numpy() >= 0).all()
        prod = ts[ts.t_min >= 140]
        assert np.max(np.diff(prod.t_min)) <= 0.1 + 1e-9  # at most 0.1 min apart in production


@pytest.mark.parametrize("sid", ["fig3", "fig8", "fig10"])
def test_the_raw_state_keeps_every_composition_physical(sid):
    # on the integrated state itself (ethanol moles over holdup), not on the time series, whose
    # compositions the kernel clips to [0, 1] and so could never fail
    from batchstill.scenarios.runner import RunContext, builtin_run
    from batchstill.simulation.simulator import Simulator, run_closed_loop

    scn = get_scenario(sid)
    sim = Simulator(scn)
    sim.reset()
    start = sim.true_state()
    ctx = RunContext(scn, start["V_NT"] - scn.operation.distillate_flow, start["Vy"], start["k_B"],
                     start["Vy"], start["k_B"])
    controller, estimator = builtin_run(scn.controllers[0], ctx)
    out = run_closed_loop(sim, controller=controller, estimator=estimator, open_loop_reflux=ctx.reflux_bias)
    y = np.vstack(out.plant._y)
    ns = scn.column.n_stages
    m, ethanol = y[:, :ns], y[:, ns:2 * ns]
    assert (m > 0).all()
    assert ethanol.min() >= -1e-9 and (ethanol - m).max() <= 1e-9  # 0 <= M_k <= m_k
    assert y[:, 2 * ns].min() >= 0 and (y[:, 2 * ns + 1] - y[:, 2 * ns]).max() <= 1e-9  # the receiver


def test_identical_conditions_for_both_controllers():
    ts = outcome("fig8").timeseries
    a, b = ts["timeseries_gmc_ase.csv"], ts["timeseries_pi.csv"]
    startup = a.t_min < 140
    assert np.array_equal(a[startup].to_numpy(), b[startup].to_numpy(), equal_nan=True)
    assert np.array_equal(a.x_D_sp.to_numpy(), b.x_D_sp.to_numpy(), equal_nan=True)


# --- the paper's claims that reproduce ----------------------------------------------------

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


# --- the paper's claims that do not reproduce on a mass-consistent plant ------------------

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


# --- discretisation ------------------------------------------------------------------------

@pytest.mark.system
@pytest.mark.parametrize("sid", ["fig8", "fig9", "fig10", "fig11"])
def test_halving_the_control_interval_changes_ise_by_less_than_2_percent(sid):
    # the noise of fig11 lives on a fixed time grid, so halving samples the same noise
    scn = get_scenario(sid)
    base = outcome(sid).metrics["runs"]
    half = run_scenario(dataclasses.replace(scn, control_interval=scn.control_interval / 2), figures=False)
    for name, r in half.metrics["runs"].items():
        assert r["ise"] == pytest.approx(base[name]["ise"], rel=0.02), name


def test_hold_and_ramp_actuation_agree():
    hold = run_scenario(dataclasses.replace(get_scenario("fig9"), actuation="hold"), figures=False)
    for name, r in hold.metrics["runs"].items():
        assert r["ise"] == pytest.approx(runs("fig9")[name]["ise"], rel=0.02), name


def test_fast_and_reference_integrators_agree_in_production():
    scn = dataclasses.replace(get_scenario("fig5"), t_end=150.0, control_interval=0.5,
                              schedule=Schedule(setpoint=((140.0, 0.87),), heat_input=((145.0, 4000.0),)))
    a = run_scenario(scn, figures=False).timeseries["timeseries.csv"]
    b = run_scenario(scn, integrator="scipy", figures=False).timeseries["timeseries.csv"]
    for c in ("x_15", "x_0", "m_15", "Vy_hat", "kB_hat"):
        assert np.max(np.abs(a[c] - b[c]) / np.maximum(np.abs(b[c]), 1e-3)) < 1e-3, c


def test_noise_is_seeded_and_deterministic():
    scn = dataclasses.replace(get_scenario("fig11"), controllers=("pi",), t_end=145.0)
    a = run_scenario(scn, figures=False).timeseries["timeseries_pi.csv"]
    b = run_scenario(scn, figures=False).timeseries["timeseries_pi.csv"]
    assert np.array_equal(a.T_D_meas_K.to_numpy(), b.T_D_meas_K.to_numpy(), equal_nan=True)
    other = dataclasses.replace(scn, schedule=dataclasses.replace(scn.schedule, noise=Noise(T_D=0.05, seed=1)))
    c = run_scenario(other, figures=False).timeseries["timeseries_pi.csv"]
    assert not np.array_equal(a.T_D_meas_K.to_numpy(), c.T_D_meas_K.to_numpy(), equal_nan=True)
    noise = (a.T_D_meas_K - a.T_15).dropna().to_numpy()  # reading minus the true drum temperature
    assert noise.std() == pytest.approx(0.05, rel=0.3)
    assert abs(noise.mean()) < 0.03


# --- bad declarations ------------------------------------------------------------------------

@pytest.mark.parametrize("change,needle", [
    (dict(schedule=Schedule(setpoint=((140.0, 0.95),))), "azeotrope"),
    (dict(controllers=("mpc",)), "unknown controller 'mpc'"),
    (dict(controllers=()), "controllers is empty"),
    (dict(t_end=185.03), "whole number"),
    (dict(t_end=100.0), "t_end"),
    (dict(control_interval=0.0), "control_interval"),
    (dict(actuation="teleport"), "actuation"),
    (dict(estimator_initial=(-5.0, 1.0)), "estimator_initial"),
])
def test_bad_scenario_declarations_are_rejected(change, needle):
    with pytest.raises(ValueError, match=needle):
        dataclasses.replace(get_scenario("fig8"), **change)


@pytest.mark.parametrize("kwargs,needle", [
    (dict(setpoint=((140.0, 1.5),)), r"setpoint\[0\]"),
    (dict(setpoint=((150.0, 0.8), (145.0, 0.8))), "increase"),
    (dict(heat_input=((150.0, -10.0),)), r"heat_input\[0\]"),
    (dict(efficiency=((150.0, 0.0),)), "efficiency"),
    (dict(pressure=((150.0, 0.0),)), "pressure"),
])
def test_bad_schedules_are_rejected(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        Schedule(**kwargs)


def test_noise_rejects_bad_values():
    with pytest.raises(ValueError, match="Noise.T_D"):
        Noise(T_D=-1.0)


# --- plug-ins ------------------------------------------------------------------------------

def test_user_controller_and_estimator_run_on_fig8():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "control" / "custom_controller.py"
    spec = importlib.util.spec_from_file_location("custom_controller", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    oc = mod.main()
    r = oc.metrics["runs"]
    assert set(r) == {"gmc_ase", "pi", "ratio_pi"}
    assert r["ratio_pi"]["completed"]
    assert r["ratio_pi"]["ise"] < r["gmc_ase"]["ise"]
    assert r["ratio_pi"]["estimator"]["kB_rmse"] < 0.01


def _same(a, b):
    """Two metrics dicts equal to the last bit (JSON writes a float's every digit, NaN as NaN)."""
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def _off_grid_faulty():
    scn = get_scenario("noisy-servo")
    from batchstill.simulation.schedule import SensorFault

    sched = dataclasses.replace(scn.schedule, heat_input=((150.013, 4500.0), (152.0, 5000.0)),
                                faults=(SensorFault("T_D", "stuck", 145.0, 147.5),
                                        SensorFault("T_NT", "missing", 150.0, 151.0)))
    return dataclasses.replace(scn, schedule=sched, t_end=160.0)


@pytest.mark.parametrize("make", [lambda: get_scenario("fig8"), lambda: get_scenario("fig5"), _off_grid_faulty,
                                  lambda: dataclasses.replace(get_scenario("fig8"), column=dataclasses.replace(
                                      get_scenario("fig8").column, still_dry_holdup=7800.0))],
                         ids=["fig8", "fig5", "off-grid-faults-noise", "stopped"])
def test_metrics_without_the_time_series_are_the_same_numbers(make):
    # run_scenario(series=False) (a sweep's and the tuner's runs) computes every metric from the
    # runs' arrays instead of their tables: the same numbers, to the last bit, also for rows off
    # the sample grid (a disturbance between samples), a missing reading and a batch that stops
    scn = make()
    full, lean = run_scenario(scn, figures=False), run_scenario(scn, figures=False, series=False)
    assert lean.timeseries == {} and lean.figures == {} and full.timeseries
    assert full.message == lean.message
    _same(full.metrics["runs"], lean.metrics["runs"])
    # and a user's plug-in, which runs in the Python lane
    ratio = {"ratio": lambda ctx: (type("R", (), {"start": lambda self, *a: None,
                                                   "update": lambda self, *a: ctx.reflux_bias * 1.1})(), None)}
    fig8 = get_scenario("fig8")
    _same(run_scenario(fig8, figures=False, controllers=ratio).metrics["runs"]["ratio"],
          run_scenario(fig8, figures=False, series=False, controllers=ratio).metrics["runs"]["ratio"])


# --- the report ----------------------------------------------------------------------------

@pytest.mark.system
def test_reproduce_writes_every_file(tmp_path):
    from batchstill.cli import main

    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    for sid, scn in SCENARIOS.items():
        d = tmp_path / sid
        assert (d / f"{sid}.png").exists()
        m = json.loads((d / "metrics.json").read_text())
        if scn.kind == "control":
            for run in scn.controllers:
                assert (d / f"timeseries_{run}.csv").exists()
            assert set(m["runs"]) == set(scn.controllers)
        elif scn.kind == "estimator":
            assert (d / "timeseries.csv").exists()
            keys = {"ise", "iae", "max_abs_error", "reflux_total_variation", "time_at_reflux_bound_min",
                    "drum_holdup_range_pct", "distillate_mol", "distillate_purity",
                    "conservation_total_rel_error", "conservation_ethanol_rel_error", "estimator"}
            assert keys <= set(m["runs"]["open_loop"])
            assert {"Vy_rmse", "kB_rmse", "Vy_settle_min", "kB_settle_min"} <= set(m["runs"]["open_loop"]["estimator"])
    for variant in ("fig8_paper_drum", "fig3_ase_corrected", "fig8_level_retuned"):
        assert (tmp_path / variant / "metrics.json").exists()
    md = (tmp_path / "report.md").read_text()
    html = (tmp_path / "report.html").read_text()
    for text in (md, html):
        # both verdicts appear, as verdicts (a bare "reproduced" would match inside "not reproduced")
        assert "**not reproduced**" in text or "<strong>not reproduced</strong>" in text
        assert re.search(r"(?<!not )(\*\*|<strong>)reproduced(\*\*|</strong>)", text)
        assert "Deviations from the paper" in text and "numpy" in text
        for section in ("Headline", "Glossary", "Our self-checks", "On the paper's own drum model",
                        "Beyond the paper"):
            assert section in text
    for i in range(2, 12):
        assert f"fig{i}/fig{i}.png" in md
    assert "data:image/png;base64," in html and "<img src='fig" not in html  # figures embedded
    _same_numbers_as_stored(tmp_path)


REFERENCE = Path(__file__).parent / "data" / "reproduce_metrics"


def _numbers_differ(ours, ref, path=""):
    """The first place where ``ours`` and the stored ``ref`` differ: a number by more than 1e-9
    relative (1e-12 absolute near zero), any other value, a key or a length at all."""
    if isinstance(ref, dict):
        if not isinstance(ours, dict) or set(ours) != set(ref):
            return f"{path}: keys {sorted(ours) if isinstance(ours, dict) else ours!r} != {sorted(ref)}"
        return next((d for k in ref if (d := _numbers_differ(ours[k], ref[k], f"{path}.{k}"))), None)
    if isinstance(ref, list):
        if not isinstance(ours, list) or len(ours) != len(ref):
            return f"{path}: {ours!r} != {ref!r}"
        return next((d for i, (a, b) in enumerate(zip(ours, ref)) if (d := _numbers_differ(a, b, f"{path}[{i}]"))), None)
    if isinstance(ref, float) and not isinstance(ours, bool) and isinstance(ours, (int, float)):
        if not math.isclose(ours, ref, rel_tol=1e-9, abs_tol=1e-12) and not (math.isnan(ours) and math.isnan(ref)):
            return f"{path}: {ours!r} != {ref!r}"
        return None
    return None if ours == ref else f"{path}: {ours!r} != {ref!r}"


def _same_numbers_as_stored(out):
    """Every ``metrics.json`` of a reproduction equals the stored copy of main's outputs
    (``tests/data/reproduce_metrics``, written by ``batchstill reproduce`` at 808a9fc): a
    restructuring of the code changes no number."""
    stored = sorted(p.stem for p in REFERENCE.glob("*.json"))
    written = sorted(p.parent.name for p in out.glob("*/metrics.json"))
    assert written == stored
    for sid in stored:
        ours = json.loads((out / sid / "metrics.json").read_text())
        ours["meta"].pop("versions")
        diff = _numbers_differ(ours, json.loads((REFERENCE / f"{sid}.json").read_text()))
        assert diff is None, f"{sid}{diff}"


def test_the_integrator_restarts_at_each_input_jump_and_only_there():
    from batchstill.control import OutputLimits, level_controller
    from batchstill.simulation.closed_loop import run_production
    from batchstill.simulation.engine import Plant, startup_inputs

    scn = get_scenario("fig9")  # heat-input steps at 160.3 and 165 min, on the sample grid
    plant = Plant(scn.column, scn.charge)
    plant.advance(140.0, startup_inputs(scn.column, scn.operation), 1.0)
    before = plant.integrator.restarts
    run_production(plant, operation=scn.operation, schedule=scn.schedule, t_end=170.0, dt=0.05,
                   level=level_controller(gain=1e-6, integral_time=1e4, limits=OutputLimits(0, 225)),
                   controller=None, estimator=None, open_loop_reflux=68.0)
    # the switch to production, the two heat-input steps; the ramps in between carry on
    assert plant.integrator.restarts - before == 3


def test_a_runs_status_is_typed_on_its_outcome():
    # ok to its end; stopped at a physical event (the still runs dry); failed when a controller
    # raises: the outcome says which, without reading the messages
    from batchstill.simulation.events import RunStatus

    oc = outcome("fig8")
    assert oc.status is RunStatus.OK and oc.run_status == {"gmc_ase": RunStatus.OK, "pi": RunStatus.OK}
    base = get_scenario("fig3")
    dry = dataclasses.replace(base, t_end=240.0, operation=dataclasses.replace(
        base.operation, distillate_flow=150.0, heat_input=12000.0))
    oc = run_scenario(dry, figures=False, series=False)
    assert oc.status is RunStatus.STOPPED and oc.run_status["open_loop"] is RunStatus.STOPPED
    assert "ran dry" in oc.message

    class Raising:
        def start(self, *a):
            pass

        def update(self, *a):
            raise ValueError("broken")

    oc = run_scenario(get_scenario("fig8"), figures=False, series=False,
                      controllers={"raising": lambda ctx: (Raising(), None)})
    assert oc.run_status == {"gmc_ase": RunStatus.OK, "pi": RunStatus.OK, "raising": RunStatus.FAILED}
    assert oc.status is RunStatus.FAILED and RunStatus.worst([]) is RunStatus.OK
