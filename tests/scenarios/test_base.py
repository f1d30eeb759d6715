"""Scenario declarations (batchstill.scenarios.base): the registry and the declarations refused by name."""

from __future__ import annotations

import dataclasses

import pytest
from support import one_message, short, sub, toml_of

from batchstill.cli import main
from batchstill.scenarios import SCENARIOS, get_scenario
from batchstill.simulation.schedule import Noise, Schedule


@pytest.mark.parametrize("edit,needle", [
    (sub(r"^setpoint = .*$", "setpoint = []"), "schedule.setpoint is empty"),
    (sub(r"^setpoint = .*$", "setpoint = [[141.0, 0.85]]"), "schedule.setpoint[0] at t = 141.0"),
    (sub(r"^setpoint = .*$", "setpoint = [[100.0, 0.8], [120.0, 0.85]]"), "schedule.setpoint[1]"),
    (sub(r"^production_start = .*$", "production_start = 0.5"), "schedule.setpoint[0] at t = 140.0"),
])
def test_a_control_scenario_needs_a_set_point_from_t_p(tmp_path, edit, needle, capsys):
    f = toml_of(short("fig8"), tmp_path, edit=edit)
    assert main(["run", "--config", str(f), "--out", str(tmp_path / "o")]) == 2
    assert needle in one_message(capsys.readouterr().err)


def test_a_startup_scenario_switched_to_control_is_refused(tmp_path, capsys):
    f = toml_of(get_scenario("fig2"), tmp_path, edit=sub(r'^kind = .*$', 'kind = "control"'))
    assert main(["run", "--config", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "scenario.controllers" in err or "schedule.setpoint" in err


@pytest.mark.parametrize("key", ["heat_input", "efficiency", "pressure"])
def test_disturbances_before_t_p_are_refused(tmp_path, key, capsys):
    value = {"heat_input": 4000.0, "efficiency": 0.5, "pressure": 103000.0}[key]
    f = toml_of(short("fig3"), tmp_path, edit=sub(rf"^{key} = \[\]   # \[\[time.*$", f"{key} = [[100.0, {value}]]"))
    assert main(["run", "--config", str(f), "--out", str(tmp_path / "o")]) == 2
    assert f"schedule.{key}[0] at t = 100.0 min is before operation.production_start" in one_message(
        capsys.readouterr().err)


@pytest.mark.parametrize("key,value", [("heat_input", "[[50.0, 4000.0]]"), ("setpoint", "[[140.0, 0.8]]")])
def test_a_startup_refuses_a_schedule_it_would_ignore(tmp_path, key, value, capsys):
    f = toml_of(get_scenario("fig2"), tmp_path, edit=sub(rf"^{key} = \[\]   # \[\[time.*$", f"{key} = {value}"))
    assert main(["run", "--config", str(f), "--out", str(tmp_path / "o")]) == 2
    assert f"schedule.{key} is not used by a startup" in one_message(capsys.readouterr().err)


@pytest.mark.parametrize("edit,needle", [
    (sub(r"^t_boil = 351.44 .*$", "t_boil = 100.0"), "t_boil"),
    (sub(r"^dh_vap_nbp = 38.56 .*$", "dh_vap_nbp = 1e-9"), "dh_vap_nbp"),
    (sub(r"^composition = .*$", "composition = 0.0"), "charge.composition"),
    (sub(r"^composition = .*$", "composition = 0.02"), "schedule.setpoint[0]"),
    (lambda t: t.replace("[mixture.light]", "[mixture.tmp]").replace("[mixture.heavy]", "[mixture.light]")
     .replace("[mixture.tmp]", "[mixture.heavy]"), "light and heavy swapped"),
])
def test_physically_inconsistent_data_is_refused(tmp_path, edit, needle, capsys):
    f = toml_of(short("fig8"), tmp_path, edit=edit)
    assert main(["run", "--config", str(f), "--out", str(tmp_path / "o")]) == 2
    assert needle in capsys.readouterr().err


def test_a_controller_listed_twice_is_refused(tmp_path, capsys):
    f = toml_of(short("fig8"), tmp_path, edit=sub(r"^controllers = .*$", 'controllers = ["pi", "pi"]'))
    assert main(["run", "--config", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "more than once" in one_message(capsys.readouterr().err)


def test_registry_has_one_scenario_per_figure_the_benchmark_and_the_trust_cases():
    from batchstill.scenarios import PAPER_SCENARIOS, TRUST
    from batchstill.tuning import TUNING_SCENARIOS

    assert list(PAPER_SCENARIOS) == [f"fig{i}" for i in range(2, 12)]
    trust = ["sensor-bias", "sensor-bias-warm", "bias-onset", "ramp", "noisy-heat", "pressure-step"]
    assert list(SCENARIOS) == list(PAPER_SCENARIOS) + ["servo", "heat-step", "efficiency-step", "noisy-servo"] + trust
    # the tuner never sees a case of trust, and every noisy case is judged over 20 seeds
    assert not set(TUNING_SCENARIOS) & {s.id for s in TRUST}
    assert all(s.noise_seeds == 20 for s in SCENARIOS.values() if s.kind == "control" and s.schedule.noise.active
               and s.id in trust + ["noisy-servo"])
    assert {SCENARIOS[f"fig{i}"].kind for i in range(3, 8)} == {"estimator"}
    assert {SCENARIOS[f"fig{i}"].kind for i in range(8, 12)} == {"control"}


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
