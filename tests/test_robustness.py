"""Your own column from a file, and a program that never crashes, hangs or accepts nonsense:
TOML round trips, a table of bad inputs, single-value mutations of a config file, random
operating points (hypothesis) and fault injection."""

import dataclasses
import math
import re
import subprocess
import sys
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from batchstill.cli import main
from batchstill.configfile import ConfigError, load_scenario, scenario_from_dict, scenario_to_toml
from batchstill.scenarios import SCENARIOS, get_scenario
from batchstill.scenarios.runner import run_scenario
from batchstill.simulation.integrators import STOP_REASONS
from batchstill.simulation.schedule import Schedule, SensorFault


def short_fig3():
    """fig3 with a 2-minute production: the base of the mutation tests (fast)."""
    return dataclasses.replace(get_scenario("fig3"), t_end=142.0, control_interval=0.5)


# --- round trips -------------------------------------------------------------------------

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


# --- a table of bad inputs ---------------------------------------------------------------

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
                        str(tmp_path / "o")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 2 and all(ln.startswith("error:") for ln in lines)
    assert not (tmp_path / "o").exists()  # nothing computed, nothing written
    for args, needle in ((["run", "--config", str(tmp_path / "missing.toml")], "no such file"),
                         (["run", "fig3", "--config", str(f)], "not both"),
                         (["config", "fig99"], "unknown scenario")):
        r = subprocess.run([sys.executable, "-m", "batchstill.cli", *args], capture_output=True, text=True, timeout=300)
        assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr


# --- single-value mutations ----------------------------------------------------------------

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


# --- random operating points ------------------------------------------------------------------

@st.composite
def operating_points(draw):
    from batchstill.column import Charge, Column, Operation, TrayGeometry

    n_trays = draw(st.integers(3, 25))
    column = Column(n_trays=n_trays, murphree_efficiency=draw(st.floats(0.3, 1.0)),
                    trays=TrayGeometry(weir_height=draw(st.floats(0.005, 0.06))),
                    drum_holdup=draw(st.floats(100.0, 2500.0)),
                    drum_min_holdup=50.0, pressure=draw(st.floats(60e3, 150e3)))
    charge = Charge(total=draw(st.floats(4000.0, 40000.0)), composition=draw(st.floats(0.02, 0.7)),
                    tray_holdup=draw(st.floats(5.0, 60.0)))
    operation = Operation(heat_input=draw(st.floats(500.0, 12000.0)),
                          distillate_flow=draw(st.floats(5.0, 150.0)),
                          production_start=draw(st.floats(10.0, 200.0)))
    return column, charge, operation


@settings(max_examples=200, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(operating_points())
def test_random_operating_points_complete_or_end_at_a_documented_event(point):
    column, charge, operation = point
    try:
        charge.check_fits(column)
    except ValueError:
        return  # rejected before any computation, with a message (tested above)
    t_p = round(operation.production_start, 1)
    operation = dataclasses.replace(operation, production_start=t_p)
    scn = dataclasses.replace(get_scenario("fig3"), column=column, charge=charge, operation=operation,
                              t_end=t_p + 5.0, control_interval=0.5,
                              schedule=Schedule(setpoint=((t_p, 0.5),)))
    oc = run_scenario(scn, figures=False)
    if oc.metrics["completed"]:
        r = oc.metrics["runs"]["open_loop"]
        assert r["conservation_total_rel_error"] <= 1e-8
        assert r["conservation_ethanol_rel_error"] <= 1e-8
        ts = oc.timeseries["timeseries.csv"]
        plant = [c for c in ts.columns if c.split("_")[0] in ("m", "x", "T") and c[2:].isdigit()]
        assert np.isfinite(ts[plant + ["R", "D", "V_NT", "k_B"]].to_numpy()).all()
        assert (ts[[f"m_{k}" for k in range(column.n_stages)]].to_numpy() > 0).all()
    else:
        assert any(reason in (oc.message or "") for reason in STOP_REASONS), oc.message


# --- fault injection ---------------------------------------------------------------------

def _faulty(sid, *faults, controllers=None):
    base = get_scenario(sid)
    scn = dataclasses.replace(base, t_end=170.0, schedule=dataclasses.replace(base.schedule, faults=faults))
    if controllers:
        scn = dataclasses.replace(scn, controllers=controllers)
    return run_scenario(scn, figures=False)


def test_missing_drum_temperature_makes_gmc_fall_back_and_say_so():
    oc = _faulty("fig8", SensorFault("T_D", "missing", 150.0, 155.0))
    g = oc.metrics["runs"]["gmc_ase"]
    assert g["completed"] and g["controller_fallbacks"] > 0
    assert any("invalid" in e for e in g["events"]) and any("fell back" in e for e in g["events"])
    ts = oc.timeseries["timeseries_gmc_ase.csv"]
    during = ts[(ts.t_min >= 150.05) & (ts.t_min < 155)]
    assert during.T_D_meas_K.isna().all() and (during.estimate_valid == 0).all()
    held = during.R_cmd.dropna().unique()
    assert len(held) == 1  # one safe reflux, held
    after = ts[ts.t_min > 156]
    assert (after.estimate_valid == 1).all()
    p = oc.metrics["runs"]["pi"]
    assert p["completed"] and any("fell back" in e for e in p["events"])
    assert max(p["conservation_total_rel_error"], g["conservation_total_rel_error"]) <= 1e-8


def test_stuck_still_temperature_is_held_in_the_readings():
    oc = _faulty("fig3", SensorFault("T_B", "stuck", 150.0, 160.0))
    ts = oc.timeseries["timeseries.csv"]
    during = ts[(ts.t_min >= 150) & (ts.t_min < 160)]
    assert during.T_B_meas_K.nunique() == 1
    assert (during.T_0 - during.T_B_meas_K).abs().max() > 0.05  # the true still temperature moved on
    assert oc.metrics["completed"]


def test_bias_fault_shifts_the_reading():
    oc = _faulty("fig3", SensorFault("T_1", "bias", 150.0, 151.0, 0.4))
    ts = oc.timeseries["timeseries.csv"]
    during = ts[(ts.t_min >= 150) & (ts.t_min < 151)]
    assert np.allclose(during.T_1_meas_K - during.T_1, 0.4)


class DivergingEstimator:
    """An estimator that runs away after a few samples."""

    name = "diverging"

    def __init__(self):
        self.n = 0

    def _est(self, m):
        from batchstill.signals import Estimate

        self.n += 1
        vy = 110.0 if self.n < 20 else 110.0 * 10.0 ** min(self.n - 19, 300)
        return Estimate(t=m.t, Vy=vy if self.n < 40 else math.nan, k_B=2.4, x_D=m.x_D, x_B=m.x_B)

    def start(self, m):
        return self._est(m)

    def update(self, m):
        return self._est(m)


def test_gmc_does_not_follow_a_diverged_estimate():
    from batchstill.control import GMCController, OutputLimits

    scn = dataclasses.replace(get_scenario("fig8"), t_end=150.0, controllers=("pi",))
    oc = run_scenario(scn, figures=False, controllers={
        "gmc_diverging": lambda ctx: (GMCController(limits=OutputLimits(0, 225)), DivergingEstimator())})
    r = oc.metrics["runs"]["gmc_diverging"]
    assert r["completed"] and r["controller_fallbacks"] > 0
    assert any("fell back" in e for e in r["events"])
    ts = oc.timeseries["timeseries_gmc_diverging.csv"]
    late = ts[ts.t_min > 141.5].R_cmd.dropna()
    assert late.nunique() == 1 and late.iloc[0] < 225.0  # held, not driven to the bound by 1e300


def _run_returning(output, name: str):
    """Two minutes of fig8 with a controller of the user's whose every output is ``output``."""
    class Returning:
        def start(self, *a):
            pass

        def update(self, *a):
            return output

    scn = dataclasses.replace(get_scenario("fig8"), t_end=142.0, controllers=("pi",))
    oc = run_scenario(scn, figures=False, controllers={name: lambda ctx: (Returning(), None)})
    return oc, oc.metrics["runs"][name]


@pytest.mark.parametrize("output", [float("nan"), float("inf"), None, "50", True, np.array([50.0]), 50 + 0j],
                         ids=["nan", "inf", "None", "str", "bool", "1-element array", "complex"])
def test_a_controller_returning_nan_is_held_and_reported(output):
    # a string and a bool were taken as numbers (float("50"), float(True)), unreported
    oc, r = _run_returning(output, "broken")
    assert r["completed"]
    assert r["controller_fallbacks"] == 40  # every sample of the two minutes
    assert any("not a finite number" in e for e in r["events"])
    assert np.isfinite(oc.timeseries["timeseries_broken.csv"].R.to_numpy()).all()


@pytest.mark.parametrize("output", [50, np.float32(50.0), np.int64(50), np.array(50.0)],
                         ids=["int", "float32", "int64", "0-d array"])
def test_a_controllers_number_of_any_kind_is_its_reflux(output):
    _, r = _run_returning(output, "constant")
    assert r["completed"] and r["controller_fallbacks"] == 0 and r["reflux_min"] == r["reflux_max"] == 50.0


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


def test_files_are_written_atomically(tmp_path, monkeypatch):
    import batchstill.io as bio

    f = tmp_path / "metrics.json"
    bio.write_text(f, '{"old": true}\n')

    def crash(src, dst):  # the machine dies between writing the data and renaming it
        raise OSError("disk gone")

    monkeypatch.setattr(bio.os, "replace", crash)
    with pytest.raises(OSError):
        bio.write_json(f, {"new": list(range(100000))})
    assert f.read_text() == '{"old": true}\n'  # never half a file
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]  # no temporary left behind


class _Controller:
    def start(self, *a):
        pass

    def update(self, *a):
        return 50.0


class _NoUpdate:
    def start(self, *a):
        pass


@pytest.mark.parametrize("kwargs", [{"figures": "no"}, {"series": "no"}, {"series": None}, {"figures": 0},
                                    {"series": [False]}])
def test_run_scenarios_switches_that_are_not_booleans_are_refused_by_name(kwargs):
    # "no" and [False] are truthy: run_scenario(series="no") kept the time series, silently
    name, value = next(iter(kwargs.items()))
    with pytest.raises(ValueError, match=rf"{name} = .* must be True or False"):
        run_scenario(get_scenario("fig8"), **kwargs)


def test_run_scenarios_switches_take_numpys_booleans():
    out = run_scenario(short_fig3(), figures=np.bool_(False), series=np.bool_(False))
    assert out.timeseries == {} and out.figures == {} and out.metrics["completed"]


@pytest.mark.parametrize("controllers, needle", [
    ([("u", None)], r"^controllers = \[\('u', None\)\] must be a mapping"),
    ({"": lambda ctx: (_Controller(), None)}, r"^controllers: the run name '' must be a non-empty string"),
    ({"u": _Controller()}, r"^controllers\['u'\] = .* must be a function f\(context\)"),
    ({"u": lambda ctx: None}, r"^controllers\['u'\] returned None; a factory returns \(controller or None, "),
    ({"u": lambda ctx: _Controller()}, r"^controllers\['u'\] returned <.*; a factory returns"),
    ({"u": lambda ctx: (_Controller(), None, None)}, r"^controllers\['u'\] returned \(.*; a factory returns"),
    ({"u": lambda ctx: (_NoUpdate(), None)}, r"^controllers\['u'\]: the controller .* has no method update"),
    ({"u": lambda ctx: (_Controller(), _Controller)},
     r"^controllers\['u'\]: the estimator .* is a class; the factory returns an instance"),
], ids=["not a mapping", "empty name", "not callable", "None", "one object", "three", "no update",
        "estimator class"])
def test_a_plugin_that_is_not_one_is_refused_by_name(controllers, needle):
    # they raised TypeErrors of the runner's insides ("cannot unpack non-iterable NoneType
    # object"), or failed the run at its first sample with an AttributeError
    scn = dataclasses.replace(get_scenario("fig8"), t_end=141.0, controllers=("pi",))
    with pytest.raises(ValueError, match=needle):
        run_scenario(scn, figures=False, controllers=controllers)
