"""Scenario files (batchstill.configfile): round trips, bad files refused naming the key, every error at once."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys
import tomllib

import pytest
from support import one_message, patience, short_fig3, sub, toml_of

from batchstill.cli import main
from batchstill.configfile import ConfigError, load_scenario, scenario_from_dict, scenario_to_toml
from batchstill.scenarios import SCENARIOS, get_scenario
from batchstill.scenarios.runner import run_scenario
from batchstill.simulation.integrators import STOP_REASONS
from batchstill.simulation.schedule import Schedule, SensorFault


@pytest.mark.parametrize("title", [r"$\frac{$", "$$", r"\$x$ ^_ {}", "a $b$ c $", r"$\undefined$"])
def test_titles_are_shown_as_typed(tmp_path, title):
    f = toml_of(get_scenario("fig2"), tmp_path, edit=sub(r'^title = .*$', f"title = {json.dumps(title)}"))
    out = tmp_path / "o"
    assert main(["run", "--config", str(f), "--out", str(out)]) == 0
    assert (out / "fig2.png").stat().st_size > 1000


@pytest.mark.parametrize("depth", [1000, 100_000])
def test_deeply_nested_toml_is_bad_input(tmp_path, depth, capsys):
    f = tmp_path / "deep.toml"
    f.write_text("[scenario]\nid = " + "[" * depth + "]" * depth + "\n")
    assert main(["run", "--config", str(f), "--out", str(tmp_path / "o")]) == 2
    one_message(capsys.readouterr().err)


def _api_cases():
    from batchstill.column import Charge, Column, Operation
    from batchstill.column.config import TrayGeometry
    from batchstill.scenarios.base import ControlSettings
    from batchstill.simulation.engine import simulate_startup
    from batchstill.simulation.schedule import Noise
    from batchstill.thermo.mixture import ethanol_water
    from batchstill.thermo.vle import bubble_point

    fig8 = get_scenario("fig8")
    return [
        (lambda: Column(trays={}), "Column.trays"),
        (lambda: Column(mixture="x"), "Column.mixture"),
        (lambda: Column(n_trays=True), "Column.n_trays"),
        (lambda: Column(murphree_efficiency="0.8"), "Column.murphree_efficiency"),
        (lambda: TrayGeometry(diameter=None), "TrayGeometry.diameter"),
        (lambda: Charge(total=True), "Charge.total"),
        (lambda: Operation(heat_input=[5000]), "Operation.heat_input"),
        (lambda: dataclasses.replace(fig8, column=None), "Scenario.column"),
        (lambda: dataclasses.replace(fig8, schedule={}), "Scenario.schedule"),
        (lambda: dataclasses.replace(fig8, t_end=float("nan")), "Scenario.t_end"),
        (lambda: ControlSettings(gmc_K1=True), "ControlSettings.gmc_K1"),
        (lambda: Noise(seed=True), "Noise.seed"),
        (lambda: Schedule(setpoint=[(140.0, True)]), "Schedule"),
        (lambda: simulate_startup(t_end=float("inf")), "t_end"),
        (lambda: simulate_startup(t_end=1e10), "t_end"),
        (lambda: simulate_startup(output_interval=1e-9), "output rows"),
        (lambda: simulate_startup(output_interval=0), "output_interval"),
        (lambda: simulate_startup(output_interval=-1), "output_interval"),
        (lambda: simulate_startup(output_interval=True), "output_interval"),
        (lambda: simulate_startup(column="big"), "column"),
        (lambda: bubble_point(ethanol_water(), 2.0, 101325.0), "outside the allowed range [0, 1]"),
        (lambda: bubble_point(ethanol_water(), [0.5, -0.1], 101325.0), "outside the allowed range [0, 1]"),
    ]


@pytest.mark.parametrize("i", range(22))
def test_public_constructors_validate_like_the_file_reader(i):
    make, needle = _api_cases()[i]
    with pytest.raises(ValueError) as info:
        make()
    assert needle in str(info.value)


@pytest.mark.parametrize("sid", list(SCENARIOS))
def test_config_round_trips_every_builtin_scenario_exactly(sid):
    scn = SCENARIOS[sid]
    text = scenario_to_toml(scn)
    back = scenario_from_dict(tomllib.loads(text))
    assert back == scn and repr(back) == repr(scn)  # the same numbers, written the same (5.0, not 5)
    # a value restated as an integer is read as the float its field holds, as any other value
    doc = tomllib.loads(text)
    doc["column"]["pressure"] = int(scn.column.pressure) + 1
    assert repr(scenario_from_dict(doc).column.pressure) == repr(float(int(scn.column.pressure) + 1))
    doc["column"]["pressure"] = int(scn.column.pressure)
    if scn.column.pressure == int(scn.column.pressure):
        assert repr(scenario_from_dict(doc)) == repr(scn)
    # every written key carries its unit or meaning as a comment
    for line in text.splitlines():
        if "=" in line and not line.startswith("#") and not line.startswith("["):
            key = line.split("=")[0].strip()
            if key not in ("antoine", "molar_volume", "cp_liquid", "dh_vap_nbp", "t_boil", "t_crit"):
                assert "#" in line, line


@pytest.mark.parametrize("sid", ["fig2", "fig3"])
def test_run_from_config_file_reproduces_the_builtin_run(sid, tmp_path, capsys):
    cfg = tmp_path / f"{sid}.toml"
    assert main(["config", sid]) == 0
    cfg.write_text(capsys.readouterr().out)
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "file")]) == 0
    assert main(["run", sid, "--out", str(tmp_path / "builtin")]) == 0
    name = "timeseries.csv"
    assert (tmp_path / "file" / name).read_bytes() == (tmp_path / "builtin" / name).read_bytes()


def test_faults_round_trip():
    scn = dataclasses.replace(get_scenario("fig8"), schedule=dataclasses.replace(
        get_scenario("fig8").schedule, faults=(SensorFault("T_B", "missing", 150.0, 152.0),
                                               SensorFault("T_D", "bias", 160.0, 161.0, 0.3))))
    assert scenario_from_dict(tomllib.loads(scenario_to_toml(scn))) == scn


def _fig8_toml():
    return scenario_to_toml(get_scenario("fig8"))


def _sub(pattern, repl):
    def f(text):
        out, n = re.subn(pattern, repl, text, count=1, flags=re.M)
        assert n == 1, pattern
        return out
    return f


BAD_FILES = [
    (_sub(r"^drum_holdup = .*$", "drum_holdup = -5.0"), "column.drum_holdup"),
    (_sub(r"^drum_holdup = .*$", 'drum_holdup = "big"'), "column.drum_holdup = 'big' must be a number"),
    (_sub(r"^drum_holdup = .*$", "drum_holdup = 9700.0"), "charge.total"),
    (_sub(r"^drum_min_holdup = .*$", "drum_min_holdup = 2000.0"), "column.drum_min_holdup"),
    (_sub(r"^n_trays = .*$", "n_trays = 0"), "column.n_trays"),
    (_sub(r"^n_trays = .*$", "n_trays = 3.5"), "column.n_trays = 3.5 must be an integer"),
    (_sub(r"^n_trays = .*$", "n_trays = true"), "must be an integer, not a boolean"),
    (_sub(r"^murphree_efficiency = .*$", "murphree_efficiency = 1.5"), "column.murphree_efficiency"),
    (_sub(r"^murphree_efficiency = .*$", "murphree_efficiency = 0.0"), "column.murphree_efficiency"),
    (_sub(r"^pressure = 101325.0 .*$", "pressure = -101325.0"), "column.pressure"),
    (_sub(r"^pressure = 101325.0 .*$", "pressure = 760.0"), "column.pressure"),
    (_sub(r"^diameter = .*$", "diameter = 0.0"), "column.trays.diameter"),
    (_sub(r"^weir_length = .*$", "weir_length = 0.5"), "weir_length"),
    (_sub(r"^weir_height = .*$", "weir_height = 0.03\nfoo = 1"), "column.trays.foo: unknown key"),
    (_sub(r"^total = .*$", "total = 0.0"), "charge.total"),
    (_sub(r"^total = .*$", "total = 500.0"), "charge.total"),
    (_sub(r"^composition = .*$", "composition = 1.2"), "charge.composition"),
    (_sub(r"^composition = .*$", "composition = -0.1"), "charge.composition"),
    (_sub(r"^tray_holdup = .*$", "tray_holdup = 0.1"), "tray_holdup"),
    (_sub(r"^heat_input = 5000.0 .*$", "heat_input = -1.0"), "operation.heat_input"),
    (_sub(r"^heat_input = 5000.0 .*$", "heat_input = 1e12"), "operation.heat_input"),
    (_sub(r"^production_start = .*$", "production_start = 0.0"), "operation.production_start"),
    (_sub(r"^production_start = .*$", "production_start = 190.0"), "scenario.t_end"),
    (_sub(r"^reflux_max = .*$", "reflux_max = 0.0"), "operation.reflux_max"),
    (_sub(r"^t_end = .*$", "t_end = 1e9"), "scenario.t_end"),
    (_sub(r"^t_end = .*$", "t_end = 185.013"), "whole number"),
    (_sub(r"^control_interval = .*$", "control_interval = 0.0"), "control_interval"),
    (_sub(r"^kind = .*$", 'kind = "magic"'), "scenario.kind"),
    (_sub(r"^controllers = .*$", 'controllers = ["mpc"]'), "unknown controller 'mpc'"),
    (_sub(r"^controllers = .*$", "controllers = 3"), "scenario.controllers = 3 must be an array"),
    (_sub(r"^actuation = .*$", 'actuation = "teleport"'), "actuation"),
    (_sub(r"^estimator_initial = .*$", "estimator_initial = [80.0]"), "scenario.estimator_initial"),
    (_sub(r"^estimator_initial = .*$", "estimator_initial = [-80.0, 1.0]"), "estimator_initial"),
    (_sub(r"^setpoint = .*$", "setpoint = [[140.0, 0.95]]"), "azeotrope"),
    (_sub(r"^setpoint = .*$", "setpoint = [[140.0, 1.5]]"), "schedule.setpoint"),
    (_sub(r"^setpoint = .*$", "setpoint = [[150.0, 0.8], [145.0, 0.8]]"), "increase"),
    (_sub(r"^setpoint = .*$", "setpoint = [140.0, 0.87]"), "schedule.setpoint[0]"),
    (_sub(r"^heat_input = \[\].*$", "heat_input = [[160.0, -4000.0]]"), "schedule.heat_input"),
    (_sub(r"^pressure = \[\].*$", "pressure = [[160.0, 1e9]]"), "schedule.pressure"),
    (_sub(r"^heat_input_told = .*$", "heat_input_told = 1"), "schedule.heat_input_told"),
    (_sub(r"^T_D = .*$", "T_D = -0.05"), "measurement.noise.T_D"),
    (_sub(r"^seed = .*$", "seed = -3"), "measurement.noise.seed"),
    (_sub(r"^interval = .*$", "interval = 0.0"), "measurement.noise.interval"),
    (_sub(r"^alpha1 = .*$", "alpha1 = 0.0"), "estimator.alpha1"),
    (_sub(r"^alpha_tray = .*$", "alpha_tray = 1e-100"), "controller.cgmc.alpha_tray = 1e-100 1/min is outside the "
                                                        "allowed range [1e-06, 10000.0]"),
    (_sub(r"^pi_gain = .*$", "pi_gain = -9997.5"), "controller.pi_gain"),
    (_sub(r"^level = .*$", 'level = "tight"'), "controller.level"),
    (_sub(r"^gmc_K1 = .*$", "gmc_K1 = nan"), "controller.gmc_K1"),
    (_sub(r"^a12 = .*$", 'a12 = "x"'), "mixture.wilson.a12"),
    (_sub(r"^antoine_b = 3795.17 .*$", "antoine_b = 99999.0"), "mixture.light.antoine_b"),
    (_sub(r"^t_crit = 513.9 .*$", "t_crit = 300.0"), "t_crit"),
    (lambda t: t + '\n[[measurement.faults]]\nsensor = "T_X"\n', "measurement.faults[0].sensor"),
    (lambda t: t + '\n[[measurement.faults]]\nkind = "stuck"\nstart = 170.0\nend = 160.0\n', "measurement.faults[0]"),
    (lambda t: t + "\n[pumps]\nn = 2\n", "pumps: unknown table"),
    (lambda t: t.replace("[scenario]", "[scenario]\nspeed = 3", 1), "scenario.speed: unknown key"),
    (_sub(r"^drum_model = .*$", 'drum_model = "leaky"'), "column.drum_model"),
    (_sub(r"^pi_direction = .*$", 'pi_direction = "backwards"'), "controller.pi_direction"),
    (_sub(r"^reflux_ceiling = .*$", 'reflux_ceiling = "sky"'), "controller.reflux_ceiling"),
    (_sub(r"^level_feedforward = .*$", "level_feedforward = 1"), "controller.level_feedforward"),
    (_sub(r"^pi_tuned_gain = .*$", "pi_tuned_gain = -1.0"), "controller.pi_tuned_gain"),
    (_sub(r"^drum_term = .*$", 'drum_term = "guess"'), "estimator.drum_term"),
    (_sub(r"^K3 = .*$", "K3 = 0.0"), "controller.cgmc.K3"),
    (_sub(r"^min_difference = .*$", "min_difference = -0.1"), "controller.cgmc.min_difference"),
    (_sub(r"^T_NT = .*$", "T_NT = -1.0"), "measurement.noise.T_NT"),
    (_sub(r"^controllers = .*$", 'controllers = ["cgmc"]'), "unknown controller 'cgmc'"),
    (_sub(r'^assessment_start = "t_p".*$', "assessment_start = 100.0"), "scenario.assessment_start"),
    (_sub(r'^assessment_start = "t_p".*$', 'assessment_start = "t_q"'), "scenario.assessment_start"),
    (lambda t: t + "\n[broken\n", "malformed TOML"),
    (lambda t: "scenario = 5\n", "scenario must be a table"),
]


@pytest.mark.parametrize("mutate,needle", BAD_FILES, ids=[str(i) for i in range(len(BAD_FILES))])
def test_bad_config_files_are_rejected_with_the_key_named(mutate, needle, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(mutate(_fig8_toml()))
    with pytest.raises(ConfigError) as info:
        load_scenario(f)
    assert needle in str(info.value)
    assert all(p.startswith(str(f)) for p in info.value.problems)


def test_every_error_is_reported_at_once(tmp_path):
    text = _fig8_toml()
    for pat, rep in ((r"^drum_holdup = .*$", "drum_holdup = -5.0"), (r"^alpha1 = .*$", "alpha1 = -1.0"),
                     (r"^pi_gain = .*$", 'pi_gain = "x"'), (r"^T_D = .*$", "T_D = -1.0")):
        text = _sub(pat, rep)(text)
    f = tmp_path / "bad.toml"
    f.write_text(text + "\n[pumps]\n")
    with pytest.raises(ConfigError) as info:
        load_scenario(f)
    msg = str(info.value)
    for key in ("column.drum_holdup", "estimator.alpha1", "controller.pi_gain", "measurement.noise.T_D", "pumps"):
        assert key in msg
    assert len(info.value.problems) == 5


@pytest.mark.system
def test_cli_reports_config_errors_with_status_2_and_no_traceback(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(_sub(r"^drum_holdup = .*$", "drum_holdup = -5.0")(_fig8_toml()) + "\n[pumps]\n")
    r = subprocess.run([sys.executable, "-m", "batchstill.cli", "run", "--config", str(f), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, timeout=patience(300))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 2 and all(ln.startswith("error:") for ln in lines)
    assert not (tmp_path / "o").exists()  # nothing computed, nothing written
    for args, needle in ((["run", "--config", str(tmp_path / "missing.toml")], "no such file"),
                         (["run", "fig3", "--config", str(f)], "not both"),
                         (["config", "fig99"], "unknown scenario")):
        r = subprocess.run([sys.executable, "-m", "batchstill.cli", *args], capture_output=True, text=True, timeout=patience(300))
        assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr


def _leaves(d, prefix=()):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, prefix + (k,))
        else:
            yield prefix + (k,), v


def _set(d, path, value):
    for k in path[:-1]:
        d = d[k]
    if value is _DELETE:
        del d[path[-1]]
    else:
        d[path[-1]] = value


_DELETE = object()


MUTATIONS = {"negative": -7.0, "zero": 0.0, "huge": 1e12, "string": "abc", "delete": _DELETE}


@pytest.mark.system
def test_mutating_any_single_value_runs_or_names_the_key():
    import copy

    base = tomllib.loads(scenario_to_toml(short_fig3()))
    leaves = [p for p, _ in _leaves(base) if "sources" not in p]
    assert len(leaves) > 60
    outcomes = {"ran": 0, "rejected": 0}
    for path in leaves:
        for label, value in MUTATIONS.items():
            data = copy.deepcopy(base)
            _set(data, path, value)
            key = ".".join(path)
            try:
                scn = scenario_from_dict(data)
            except ConfigError as err:
                assert key in str(err) or (label == "delete"), (key, label, str(err))
                outcomes["rejected"] += 1
                continue
            oc = run_scenario(scn, figures=False)
            if not oc.metrics["completed"]:
                assert any(r in (oc.message or "") for r in STOP_REASONS), (key, label, oc.message)
            outcomes["ran"] += 1
        data = copy.deepcopy(base)
        parent = data
        for k in path[:-1]:
            parent = parent[k]
        parent["no_such_key"] = 1
        with pytest.raises(ConfigError, match="no_such_key: unknown key"):
            scenario_from_dict(data)
    assert outcomes["ran"] > 20 and outcomes["rejected"] > 100


def test_a_batch_that_runs_dry_writes_everything_and_exits_0(tmp_path, capsys):
    cfg = tmp_path / "dry.toml"
    assert main(["config", "fig3"]) == 0
    text = capsys.readouterr().out
    text = _sub(r"^distillate_flow = .*$", "distillate_flow = 150.0")(text)
    text = _sub(r"^heat_input = 5000.0 .*$", "heat_input = 12000.0")(text)
    text = _sub(r"^t_end = .*$", "t_end = 240.0")(text)
    cfg.write_text(text)
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert "warning:" in err and "ran dry" in err
    m = (tmp_path / "o" / "metrics.json").read_text()
    assert "the still ran dry" in m
    import pandas as pd

    ts = pd.read_csv(tmp_path / "o" / "timeseries.csv")
    assert ts.t_min.iloc[-1] < 240.0 and ts.m_0.iloc[-1] == pytest.approx(50.0, rel=1e-2)


def test_a_solver_failure_mid_run_keeps_the_output_and_names_the_time(tmp_path, monkeypatch):
    from batchstill.simulation import integrators

    real = integrators.CvodeIntegrator.segment

    def failing(self, t0, y0, u, t_out, **kw):
        if t0 >= 150.0:
            raise integrators.IntegrationError(f"CVODE failed after t = {t0:.4f} min: injected", t0, y0)
        return real(self, t0, y0, u, t_out, **kw)

    monkeypatch.setattr(integrators.CvodeIntegrator, "segment", failing)
    oc = run_scenario(dataclasses.replace(get_scenario("fig3"), t_end=160.0), figures=False)
    assert not oc.metrics["completed"]
    assert "t = 150.0000 min" in oc.message and "injected" in oc.message
    oc.write(tmp_path)
    import pandas as pd

    ts = pd.read_csv(tmp_path / "timeseries.csv")
    assert ts.t_min.iloc[-1] == pytest.approx(150.0)
    assert len(ts) > 140


def test_a_scenario_file_with_a_byte_order_mark_reads_as_without(tmp_path):
    f = toml_of(short_fig3(), tmp_path)
    g = tmp_path / "bom.toml"
    g.write_bytes(b"\xef\xbb\xbf" + f.read_bytes())
    assert load_scenario(g) == load_scenario(f)
