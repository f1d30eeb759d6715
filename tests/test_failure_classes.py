"""One regression test (or more) per failure class of the second robustness round (issue 8).

Each test re-tries the class with its original case and with others of the same kind, and
asserts what the README promises: the exit status, one ``error:``/``warning:`` line naming the
key or the time, no traceback, nothing lost, nothing written outside ``--out``.
"""

from __future__ import annotations

import dataclasses
import json
import re
import signal
import stat
import subprocess
import textwrap
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from batchstill.cli import main
from batchstill.configfile import load_scenario, scenario_to_toml
from batchstill.io import verify_folder
from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario
from batchstill.simulation.schedule import Schedule, SensorFault

PY = sys.executable


def cli(*args, timeout=120, **kw):
    return subprocess.run([PY, "-m", "batchstill", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, **kw)


def short(sid="fig8", t_end=142.0, dt=0.1, **changes):
    """A built-in production scenario cut to a few minutes of production (fast)."""
    s = get_scenario(sid)
    kw = dict(t_end=t_end, control_interval=dt)
    if s.assessment_start is not None:
        kw["assessment_start"] = None
    if s.kind == "control":
        sp = tuple(p for p in s.schedule.setpoint if p[0] < t_end) or ((140.0, 0.85),)
        kw["schedule"] = dataclasses.replace(s.schedule, setpoint=sp)
    kw.update(changes)
    return dataclasses.replace(s, **kw)


def toml_of(scn, tmp_path, name="s.toml", edit=None) -> Path:
    text = scenario_to_toml(scn)
    if edit is not None:
        text = edit(text)
    f = tmp_path / name
    f.write_text(text)
    return f


def sub(pattern, repl):
    def f(text):
        out, n = re.subn(pattern, lambda m: repl, text, count=1, flags=re.M)  # repl taken literally
        assert n == 1, pattern
        return out
    return f


def one_message(stderr: str, kind: str = "error") -> str:
    assert "Traceback" not in stderr, stderr
    lines = [ln for ln in stderr.splitlines() if ln.startswith(f"{kind}:")]
    assert lines, stderr
    return lines[0]


def listing(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*")}


# --- 1. sensor faults from a TOML file ----------------------------------------------------

@pytest.mark.parametrize("sensor,kind", [("T_D", "stuck"), ("T_B", "missing"), ("T_1", "bias"), ("T_NT", "missing"),
                                         ("T_D", "bias")])
def test_sensor_faults_from_a_file_write_every_output(tmp_path, sensor, kind):
    scn = short("fig8", t_end=145.0)
    scn = dataclasses.replace(scn, schedule=dataclasses.replace(
        scn.schedule, faults=(SensorFault(sensor, kind, 141.0, 143.0, 0.5),)))
    f = toml_of(scn, tmp_path)
    out = tmp_path / "o"
    assert main(["run", "--config", str(f), "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["meta"]["schedule"]["faults"][0] == {"sensor": sensor, "kind": kind, "start": 141.0, "end": 143.0,
                                                  "value": 0.5}
    assert (out / "custom.png").exists() or any(p.suffix == ".png" for p in out.iterdir())
    assert verify_folder(out) == []


# --- 2. solver failure on the reference path ---------------------------------------------

def test_a_reference_path_failure_is_an_integration_error_not_an_attribute_error():
    from batchstill.column import Column, Charge
    from batchstill.column.startup import initial_state
    from batchstill.simulation.engine import startup_inputs
    from batchstill.simulation.integrators import IntegrationError, ScipyIntegrator
    from batchstill.column.config import Operation

    col = Column()
    integ = ScipyIntegrator(col)
    integ.model = lambda t, y, u: np.full_like(y, np.nan)  # fails before the first output time
    y0 = initial_state(col, Charge())
    with pytest.raises(IntegrationError) as info:
        integ.segment(0.0, y0, startup_inputs(col, Operation()), np.array([1.0, 2.0]))
    assert info.value.t == 0.0 and "after t = 0.0000 min" in str(info.value)


# --- 3 and 11. exit codes: a failure during a run is 1 (with the time), never 0 or 2 -----

def test_a_solver_failure_exits_1_names_the_time_and_keeps_the_data(tmp_path, monkeypatch, capsys):
    from batchstill.simulation import integrators

    real = integrators.CvodeIntegrator.segment

    def failing(self, t0, y0, u, t_out, **kw):
        if t0 >= 141.0:
            raise integrators.IntegrationError("CVODE failed after t = 141.0000 min: injected", t0, y0)
        return real(self, t0, y0, u, t_out, **kw)

    monkeypatch.setattr(integrators.CvodeIntegrator, "segment", failing)
    monkeypatch.setattr("batchstill.simulation.compiled.supported", lambda *a: False)  # the Python lane's segments
    f = toml_of(short("fig8"), tmp_path)
    out = tmp_path / "o"
    assert main(["run", "--config", str(f), "--out", str(out)]) == 1
    msg = one_message(capsys.readouterr().err)
    assert "141.0" in msg
    ts = pd.read_csv(out / "timeseries_pi.csv")
    assert ts.t_min.max() == pytest.approx(141.0, abs=0.11) and ts.t_min.min() == 0.0
    assert verify_folder(out) == []


def test_a_value_error_inside_the_estimator_is_a_run_failure_not_bad_input(tmp_path, monkeypatch, capsys):
    from batchstill.estimation import ase

    real = ase.AdaptiveStateEstimator.update

    def broken(self, m):
        if m.t > 140.95:
            raise ValueError("f(y) = 0: the observer's map is singular")
        return real(self, m)

    monkeypatch.setattr(ase.AdaptiveStateEstimator, "update", broken)
    f = toml_of(short("fig3"), tmp_path)
    out = tmp_path / "o"
    assert main(["run", "--config", str(f), "--out", str(out)]) == 1
    msg = one_message(capsys.readouterr().err)
    assert "t = 141.0000 min" in msg and "f(y) = 0" in msg
    ts = pd.read_csv(out / "timeseries.csv")
    assert 140.9 < ts.t_min.max() < 141.2  # kept up to the failure
    assert json.loads((out / "metrics.json").read_text())["completed"] is False


def test_a_value_error_that_escapes_a_run_is_a_run_failure_not_bad_input(tmp_path, monkeypatch, capsys):
    """The flag that tells a failure during a run (exit 1) from bad input (exit 2) was down again
    by the time the exit status was chosen: every ValueError that left a run exited 2 (the
    tune commands' request checks, which relied on it, now come before their runs)."""
    from batchstill.scenarios import runner

    def broken(*args, **kwargs):
        raise ValueError("a model's own check failed mid-run")

    monkeypatch.setattr(runner, "run_scenario", broken)
    assert main(["run", "fig2", "--out", str(tmp_path / "o")]) == 1
    assert one_message(capsys.readouterr().err) == "error: a model's own check failed mid-run"
    assert main(["run", "no-such-scenario", "--out", str(tmp_path / "o")]) == 2  # bad input is still 2
    assert "unknown scenario" in one_message(capsys.readouterr().err)
    assert main(["tune", "cgmc_ase", "--scenarios", "fig3"]) == 2
    assert "tuning needs control scenarios" in one_message(capsys.readouterr().err)


def test_a_startup_without_vapour_at_the_top_ends_with_the_time_and_the_cause(tmp_path, capsys):
    """Found by the mutation fuzzer (fig6, water's liquid heat capacity x10): the trays' energy
    balances condensed all the vapour below the top, the startup reached t_p with V_NT < 0,
    and the estimator's constructor refused its initial estimate, exit 2 naming "Vy0" (an
    internal quantity), as if the file were bad.  Now the startup ends there: exit 1, the
    time, the cause and when it began, and the startup's files written.  (Zero heat input,
    V_NT = 0, is no such failure: tests/test_robustness.py runs it.)"""
    f = toml_of(short("fig6"), tmp_path, edit=lambda t: t.replace("cp_liquid = 75.3 ", "cp_liquid = 753.0 ", 1))
    assert "cp_liquid = 753.0" in f.read_text()
    out = tmp_path / "o"
    assert main(["run", "--config", str(f), "--out", str(out)]) == 1
    msg = one_message(capsys.readouterr().err)
    assert msg.startswith("error: startup: at t = 140.000 min (the start of production): the vapour flow to the "
                          "condenser V_NT = -"), msg
    assert re.search(r"first at t = \d+\.\d{3} min", msg) and "Vy0" not in msg and "everything up to then" in msg
    ts = pd.read_csv(out / "timeseries_startup.csv")
    assert ts.t_min.max() == pytest.approx(140.0) and (ts.V_NT <= 0).any()
    assert json.loads((out / "metrics.json").read_text())["completed"] is False
    assert verify_folder(out) == []


def test_reproduce_exits_1_when_a_scenario_ends_early(tmp_path, monkeypatch, capsys):
    from batchstill import report

    monkeypatch.setattr(report, "reproduce_all", lambda out, **kw: {
        "markdown": Path(out) / "report.md", "html": Path(out) / "report.html", "failed": ["fig9"], "claims": []})
    assert main(["reproduce", "--out", str(tmp_path / "r")]) == 1
    assert "fig9" in one_message(capsys.readouterr().err)


def test_a_commands_return_code_is_the_exit_status(monkeypatch):
    import typer

    from batchstill import cli as cli_mod

    @cli_mod.app.command("_exit3", hidden=True)
    def _exit3():
        raise typer.Exit(3)

    try:
        assert main(["_exit3"]) == 3
    finally:
        cli_mod.app.registered_commands.pop()


# --- 4. signals --------------------------------------------------------------------------

@pytest.mark.system
@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("delay", [0.8, 2.5])
def test_an_interrupted_run_says_so_and_leaves_nothing_half_written(tmp_path, sig, code, delay):
    out = tmp_path / "o"
    p = subprocess.Popen([PY, "-m", "batchstill", "run", "fig8", "--out", str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    if p.returncode == 0:  # it finished first: a complete folder
        assert verify_folder(out) == []
        return
    assert p.returncode == code, err
    assert "Traceback" not in err and ("error: interrupted" in err or "error: terminated" in err), err
    assert not out.exists() or verify_folder(out) == []
    assert listing(tmp_path) <= {"o"} | ({f"o/{n}" for n in listing(out)} if out.exists() else set())


# --- 5. the folder contract --------------------------------------------------------------

def test_a_run_into_an_earlier_runs_folder_replaces_it_whole(tmp_path):
    out = tmp_path / "o"
    assert main(["run", "fig2", "--out", str(out)]) == 0
    first = listing(out)
    f = toml_of(short("fig3"), tmp_path)
    assert main(["run", "--config", str(f), "--out", str(out)]) == 0
    second = listing(out)
    assert "fig2.png" in first and "fig2.png" not in second  # nothing stale is left beside
    assert verify_folder(out) == []
    assert json.loads((out / "manifest.json").read_text())["scenario"] == "fig3"


def test_a_folder_with_foreign_files_is_refused_before_computing(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    assert main(["run", "fig2", "--out", str(out)]) == 2
    assert "not a batchstill run" in one_message(capsys.readouterr().err)
    assert (out / "thesis.tex").read_text() == "precious"


@pytest.mark.system
def test_a_killed_run_leaves_the_earlier_outputs_intact_and_the_next_run_tidies_up(tmp_path):
    out = tmp_path / "o"
    assert main(["run", "fig2", "--out", str(out)]) == 0
    before = {n: (out / n).read_bytes() for n in listing(out)}
    p = subprocess.Popen([PY, "-m", "batchstill", "run", "fig8", "--out", str(out)], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    time.sleep(2.0)
    p.kill()
    p.wait(timeout=30)
    if not (out / "fig8.png").exists():  # killed before the swap: the old run is intact
        assert {n: (out / n).read_bytes() for n in listing(out)} == before
    assert verify_folder(out) == []
    assert main(["run", "fig2", "--out", str(out)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no staging folder or lock left


@pytest.mark.system
def test_two_runs_into_one_folder_at_once_never_mix(tmp_path):
    out = tmp_path / "o"
    procs = [subprocess.Popen([PY, "-m", "batchstill", "run", sid, "--out", str(out)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for sid in ("fig8", "fig3")]
    res = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    codes = sorted(c for c, _ in res)
    assert codes in ([0, 0], [0, 2]), res
    for c, err in res:
        if c == 2:
            assert "another batchstill run" in one_message(err)
    assert verify_folder(out) == []
    sid = json.loads((out / "manifest.json").read_text())["scenario"]
    assert sid in ("fig8", "fig3") and f"{sid}.png" in listing(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


# --- 6. path traversal --------------------------------------------------------------------

@pytest.mark.parametrize("bad_id", ["../../x", "/tmp/evil", "a/b", "..", ".hidden", "x" * 65, "", "a b"])
def test_a_scenario_id_never_chooses_where_a_file_goes(tmp_path, bad_id, capsys):
    f = toml_of(short("fig3"), tmp_path, edit=sub(r'^id = .*$', f'id = {json.dumps(bad_id)}'))
    assert main(["run", "--config", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "scenario.id" in one_message(capsys.readouterr().err)
    assert not (tmp_path / "o").exists()


def test_run_names_from_the_library_become_safe_file_names(tmp_path):
    from batchstill.scenarios.runner import builtin_run

    scn = short("fig8", controllers=("pi",))
    oc = run_scenario(scn, figures=False, controllers={"../../escape": lambda ctx: builtin_run("pi", ctx)})
    out = tmp_path / "deep" / "o"
    paths = oc.write(out)
    assert all(p.resolve().parent == out.resolve() for p in paths)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["deep"]
    assert sorted(p.name for p in (tmp_path / "deep").iterdir()) == ["o"]


# --- 7. disturbances off the sample grid --------------------------------------------------

@pytest.mark.parametrize("t_step", [150.01, 141.337, 143.999])
def test_a_disturbance_off_the_sample_grid_is_honoured_and_measured(t_step):
    scn = get_scenario("heat-step")
    scn = dataclasses.replace(scn, t_end=146.0, assessment_start=None, schedule=dataclasses.replace(
        scn.schedule, heat_input=((t_step, 4000.0),)))
    if t_step > 146.0:
        scn = dataclasses.replace(scn, t_end=152.0)
    oc = run_scenario(scn, figures=False)
    assert oc.message is None
    for name, r in oc.metrics["runs"].items():
        assert np.isfinite(r["ise"]) and np.isfinite(r["iae"]), name
        assert len(r["setpoint_settling"]) == 1  # no invented set-point step
        ts = oc.timeseries[f"timeseries_{name}.csv"]
        prod = ts[ts.t_min >= 140.0]
        assert prod.x_D_sp.notna().all() and prod.R_cmd.iloc[:-1].notna().all()
        assert np.isclose(prod.t_min, t_step).any()  # the plant switched at the step itself
        q = prod.set_index("t_min").Q_R
        assert q[q.index < t_step - 1e-9].eq(5000.0).all() and q[q.index > t_step + 1e-9].eq(4000.0).all()
        if "estimator" in r:
            assert r["estimator"]["Vy_rmse"] is not None


# --- 8. control scenarios without a usable set point --------------------------------------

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


# --- 9. strings matplotlib would interpret ------------------------------------------------

@pytest.mark.parametrize("title", [r"$\frac{$", "$$", r"\$x$ ^_ {}", "a $b$ c $", r"$\undefined$"])
def test_titles_are_shown_as_typed(tmp_path, title):
    f = toml_of(get_scenario("fig2"), tmp_path, edit=sub(r'^title = .*$', f"title = {json.dumps(title)}"))
    out = tmp_path / "o"
    assert main(["run", "--config", str(f), "--out", str(out)]) == 0
    assert (out / "fig2.png").stat().st_size > 1000


# --- 10. a physical event in the startup of a production scenario --------------------------

def test_a_startup_event_keeps_the_startup_data_and_figure(tmp_path, capsys):
    scn = short("fig8")
    scn = dataclasses.replace(scn, column=dataclasses.replace(scn.column, tray_dry_holdup=28.0))
    f = toml_of(scn, tmp_path)
    out = tmp_path / "o"
    assert main(["run", "--config", str(f), "--out", str(out)]) == 0
    msg = one_message(capsys.readouterr().err, "warning")
    assert "a tray dried out" in msg and "t = " in msg
    ts = pd.read_csv(out / "timeseries_startup.csv")
    assert 0 < ts.t_min.max() < 140.0 and len(ts) > 10
    assert (out / "fig8.png").exists() and verify_folder(out) == []


# --- 12. deep nesting ----------------------------------------------------------------------

@pytest.mark.parametrize("depth", [1000, 100_000])
def test_deeply_nested_toml_is_bad_input(tmp_path, depth, capsys):
    f = tmp_path / "deep.toml"
    f.write_text("[scenario]\nid = " + "[" * depth + "]" * depth + "\n")
    assert main(["run", "--config", str(f), "--out", str(tmp_path / "o")]) == 2
    one_message(capsys.readouterr().err)


# --- 13. fit-wilson on degenerate data -----------------------------------------------------

@pytest.mark.parametrize("rows,args,needle", [
    ("80,0.2,0.1\n85,0.4,0.3\n90,0.6,0.5\n", [], "y < x at every point"),
    ("100,0,0\n78.3,1,1\n90,0,0\n", [], "0 point(s) with 0 < x < 1"),
    ("1200,0.2,0.4\n1201,0.4,0.5\n1202,0.6,0.65\n", [], "cannot belong to 101325 Pa"),
    ("84,0.1,0.44\n81,0.3,0.58\n79,0.6,0.70\n", ["--pressure", "1e7"], "cannot belong to 1e+07 Pa"),
])
def test_fit_wilson_refuses_degenerate_data(tmp_path, rows, args, needle, capsys):
    f = tmp_path / "d.csv"
    f.write_text("T_C,x,y\n" + rows)
    assert main(["fit-wilson", str(f), *args]) == 2
    assert needle in one_message(capsys.readouterr().err)


def test_fit_wilson_warns_with_statistics_on_a_poor_fit(tmp_path, capsys):
    f = tmp_path / "d.csv"
    f.write_text("T_C,x,y\n95,0.1,0.2\n75,0.3,0.9\n92,0.6,0.62\n70,0.8,0.95\n")  # inconsistent data
    assert main(["fit-wilson", str(f)]) == 0
    err = capsys.readouterr().err
    assert "warning: the fit is poor: mean |dT| = 7.93 K" in err and "Traceback" not in err


def test_fit_wilson_perry_toml_runs_in_a_config(tmp_path, capsys):
    assert main(["fit-wilson", "perry", "--format", "toml"]) == 0
    block = capsys.readouterr().out
    assert block.splitlines()[1] == "[mixture.wilson]"
    text = scenario_to_toml(get_scenario("fig2"))
    text = re.sub(r"\[mixture\.wilson\]\n(?:[^\[]*\n)", block.split("\n", 1)[1] + "\n", text, count=1)
    f = tmp_path / "w.toml"
    f.write_text(text)
    scn = load_scenario(f)
    assert scn.column.mixture.wilson.a12 == pytest.approx(float(re.search(r"a12 = (\S+)", block).group(1)))


# --- 14. vle beyond the critical point -----------------------------------------------------

@pytest.mark.parametrize("args", [["--x", "1", "--pressure", "1e7"], ["--x", "0,0.5", "--pressure", "9e6"]])
def test_vle_above_the_critical_temperature_is_refused(args, capsys):
    assert main(["vle", *args]) == 2
    err = one_message(capsys.readouterr().err)
    assert "--pressure" in err and "critical" in err


# --- 15. schedule steps before t_p; schedules in a startup -----------------------------------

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


# --- 16. long schedules ----------------------------------------------------------------------

def test_a_long_schedule_costs_about_the_same_as_a_short_one():
    # 20 000 heat-input steps inside a 2-minute production: each sample looks up its steps in
    # O(log n), so the run takes seconds, not the minutes a rescan per sample took
    scn = short("fig3", t_end=142.0, dt=0.5)
    times = 140.5 + np.arange(20_000) * (1.0 / 20_000)
    steps = tuple((float(t), 5000.0) for t in times)
    scn = dataclasses.replace(scn, schedule=dataclasses.replace(scn.schedule, heat_input=steps))
    t0 = time.perf_counter()
    oc = run_scenario(scn, figures=False)
    assert oc.message is None
    assert time.perf_counter() - t0 < 120  # a bound against a hang, not a speed figure


# --- 17. physically inconsistent data ----------------------------------------------------------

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


# --- 18. command-line edges ---------------------------------------------------------------------

def test_an_empty_out_is_refused(tmp_path, capsys):
    assert main(["run", "fig2", "--out", ""]) == 2
    assert "--out is empty" in one_message(capsys.readouterr().err)


@pytest.mark.parametrize("suffix,magic", [(".pdf", b"%PDF"), (".svg", b"<?xml"), (".png", b"\x89PNG")])
def test_vle_plot_writes_the_format_its_name_says(tmp_path, suffix, magic):
    f = tmp_path / f"txy{suffix}"
    assert main(["vle", "--plot", str(f)]) == 0
    assert f.read_bytes().startswith(magic)


@pytest.mark.parametrize("target,needle", [(".", "is a folder"), ("x.jpg", "must end in one of")])
def test_vle_plot_to_a_bad_target_is_refused_before_the_table(tmp_path, target, needle, capsys):
    assert main(["vle", "--plot", str(tmp_path / target)]) == 2
    out = capsys.readouterr()
    assert out.out == "" and needle in one_message(out.err)


def test_a_controller_listed_twice_is_refused(tmp_path, capsys):
    f = toml_of(short("fig8"), tmp_path, edit=sub(r"^controllers = .*$", 'controllers = ["pi", "pi"]'))
    assert main(["run", "--config", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "more than once" in one_message(capsys.readouterr().err)


@pytest.mark.system
def test_a_closed_stdout_pipe_is_reported_on_stderr():
    p = subprocess.Popen([PY, "-m", "batchstill", "vle", "--x", ",".join(["0.5"] * 20000)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.read(10)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 1
    assert "error: standard output was closed" in err and "Traceback" not in err


@pytest.mark.system
def test_version_and_python_dash_m():
    r = cli("--version")
    assert r.returncode == 0 and re.fullmatch(r"batchstill \d+\.\d+\.\d+\S*\n", r.stdout)


# --- 19. the library API validates like the TOML reader ----------------------------------------------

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


def test_the_compiled_bubble_point_never_returns_an_unconverged_iterate():
    from batchstill.thermo import kernels
    from batchstill.thermo.mixture import ethanol_water
    from batchstill.thermo.vle import bubble_point

    mix = ethanol_water()
    p = mix.packed()
    assert 350 < kernels.bubble_T_y(0.3, 101325.0, p)[0] < 360
    # at 1e11 Pa Newton does not converge: the reference path says so, the kernels return NaN
    with pytest.raises(RuntimeError, match="did not converge"):
        bubble_point(mix, 0.5, 1e11)
    assert np.isnan(kernels.bubble_T_y(0.5, 1e11, p)[0])
    assert np.isnan(kernels.bubble_point_1(0.5, 1e11, p)[0])

# --- 20. permissions ----------------------------------------------------------------------------------

@pytest.mark.system
@pytest.mark.parametrize("umask,file_mode,dir_mode", [(0o022, 0o644, 0o755), (0o002, 0o664, 0o775)])
def test_outputs_honour_the_umask(tmp_path, umask, file_mode, dir_mode):
    out = tmp_path / "o"
    r = subprocess.run([PY, "-c", f"import os, sys; os.umask({umask}); from batchstill.cli import main; "
                                  f"sys.exit(main(['run', 'fig2', '--out', {str(out)!r}]))"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert stat.S_IMODE(out.stat().st_mode) == dir_mode
    for f in out.iterdir():
        assert stat.S_IMODE(f.stat().st_mode) == file_mode, f


@pytest.mark.system
def test_a_signal_inside_a_finaliser_is_delivered_again_not_swallowed(monkeypatch):
    # found by the long adversarial run and by hand: a KeyboardInterrupt raised in a weakref
    # callback (matplotlib's, the garbage collector's) is printed as "Exception ignored" with
    # a traceback, and lost
    import threading

    from batchstill import interrupts

    timers = []
    monkeypatch.setattr(threading, "Timer", lambda delay, fn, args: timers.append((delay, fn, args)) or
                        type("T", (), {"start": lambda self: None, "cancel": lambda self: None,
                                       "join": lambda self: None})())
    monkeypatch.setitem(interrupts._command, "redeliver", None)
    monkeypatch.setitem(interrupts._command, "armed", True)
    monkeypatch.setitem(interrupts._command, "raised", False)
    monkeypatch.setitem(interrupts._command, "signal", None)
    printed = []
    monkeypatch.setitem(interrupts._command, "unraisable_hook", printed.append)
    monkeypatch.setattr(sys, "unraisablehook", interrupts._unraisable)

    class Finalised:
        def __del__(self):
            interrupts._on_signal(signal.SIGINT, None)  # raises KeyboardInterrupt, which Python swallows here

    Finalised()  # collected at once
    assert printed == []  # not printed as "Exception ignored"
    assert len(timers) == 1 and timers[0][2] == (signal.SIGINT,) and not interrupts._command["raised"]
    with pytest.raises(KeyboardInterrupt):  # the redelivered signal, in ordinary code
        interrupts._on_signal(signal.SIGINT, None)
    # anything else unraisable is still reported as Python would (no interrupt under way)
    monkeypatch.setitem(interrupts._command, "signal", None)

    class Broken:
        def __del__(self):
            raise ValueError("boom")

    Broken()
    assert len(printed) == 1 and printed[0].exc_type is ValueError
    # once an interrupt is under way, a finaliser of an object it cut in half fails as a
    # consequence (seen in CI: llvmlite's, interrupted mid-compilation): not printed
    monkeypatch.setitem(interrupts._command, "signal", signal.SIGINT)
    Broken()
    assert len(printed) == 1


@pytest.mark.system
def test_a_signal_swallowed_in_a_finaliser_does_not_kill_the_process_after_the_command_ends(tmp_path):
    # found by the adversarial signals: the interrupt raised inside a finaliser is delivered
    # again 50 ms later; when the command ended sooner, that delivery arrived after the handlers
    # were restored and killed the process (or raised a KeyboardInterrupt with a traceback).
    # Now the command ends as interrupted: status 130, one message, nothing after it
    script = tmp_path / "s.py"
    script.write_text(textwrap.dedent("""
        import gc, os, signal, sys, time
        from batchstill import cli

        class Finalised:
            def __del__(self):
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.01)  # the handler runs here, inside the finaliser

        command = cli._main

        def patched(argv):
            code = command(argv)
            f = Finalised()
            f.cycle = f
            del f
            gc.collect()  # the finaliser runs as the command ends
            return code

        cli._main = patched
        code = cli.main(["vle", "--x", "0.3"])
        time.sleep(0.3)  # a delivery that outlived main would land here
        sys.exit(code)
    """))
    r = subprocess.run([PY, str(script)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 130, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and r.stderr.count("error: interrupted") == 1, r.stderr


@pytest.mark.system
def test_an_interrupt_that_python_remembers_does_not_turn_the_status_into_killed(tmp_path):
    # found by the signal tests under load (one run in five with two busy cores): CPython
    # remembers a KeyboardInterrupt raised inside code that a C extension runs through PyRun_*
    # (even one that was handled) and, at exit, kills itself with SIGINT whatever status the
    # program returns: "error: terminated" was printed and the status was -2, not 143
    script = tmp_path / "interrupted_entry.py"  # run with -m, as `python -m batchstill` is
    script.write_text(textwrap.dedent("""
        import ctypes, signal, sys
        from batchstill import cli, interrupts, __main__ as entry_point

        def interrupted(argv):
            ctypes.pythonapi.PyRun_SimpleString(b"raise KeyboardInterrupt")  # sets CPython's flag
            interrupts.note_signal(signal.SIGTERM)
            raise KeyboardInterrupt

        cli._main = interrupted
        sys.exit(entry_point.entry())
    """))
    r = subprocess.run([PY, "-m", "interrupted_entry"], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 143, (r.returncode, r.stderr)
    assert r.stderr.strip().endswith("error: terminated"), r.stderr


@pytest.mark.system
def test_a_solver_failure_prints_nothing_of_sundials_own():
    # SUNDIALS' logger wrote its warnings to stdout ("[WARNING][rank 0][.../cvode.c:1516][CVode]
    # Internal t = 140 and h = 2.9e-160 are such that t + h = t on the next step"), into a
    # command's output; the failure is reported by batchstill, with its time and cause
    code = textwrap.dedent("""
        from batchstill.scenarios import get_scenario
        from batchstill.simulation.simulator import Simulator
        from batchstill.simulation.integrators import IntegrationError
        sim = Simulator(get_scenario("fig8"))
        sim.reset()
        try:
            sim.step(1e308)
        except IntegrationError as e:
            print("failed:", e)
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("failed: CVODE failed after t = 140.0000 min: "), p.stdout
    assert p.stdout.count("\n") == 1 and "WARNING" not in p.stdout + p.stderr, (p.stdout, p.stderr)
