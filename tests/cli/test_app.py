"""The command line (batchstill.cli): every command, its outputs, its exit statuses and one-line errors."""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from support import PY, listing, one_message, patience, short, toml_of

from batchstill.cli import main
from batchstill.io import verify_folder
from batchstill.scenarios import SCENARIOS


def run_cli(*args):
    """Run the installed entry point in a subprocess (what a user runs)."""
    return subprocess.run([sys.executable, "-m", "batchstill.cli", *args], capture_output=True,
                          text=True, timeout=patience(300))


def test_list_names_every_scenario_in_aligned_columns(capsys):
    from batchstill.scenarios import SCENARIOS

    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == list(SCENARIOS)
    # the figure and the title start in the same column on every line, however long the id
    starts = {(ln.index(s.figure, len(s.id)), ln.index(s.title, len(s.id) + len(s.figure)))
              for ln, s in zip(lines, SCENARIOS.values())}
    assert len(starts) == 1


@pytest.mark.parametrize("command", ["", "list", "run", "config", "vle", "fit-wilson", "bench", "tune-pi", "tune",
                                     "sweep", "reproduce"])
def test_every_command_takes_dash_h_for_its_help(command, capsys):
    args = ([command] if command else []) + ["-h"]
    assert main(args) == 0 and "Usage:" in capsys.readouterr().out


def test_vle_json_has_the_documented_keys(capsys):
    assert main(["vle", "--x", "0.1,0.2,0.3", "--pressure", "101325", "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["x"] for r in rows] == [0.1, 0.2, 0.3]
    assert set(rows[0]) == {"x", "T_K", "y"}
    # Perry: x = 0.0966 at 86.7 degC, x = 0.2337 at 82.7 degC
    assert 355 < rows[0]["T_K"] < 362
    assert rows[0]["y"] < rows[1]["y"] < rows[2]["y"]


def test_vle_csv_and_chemsep(capsys):
    assert main(["vle", "--x", "0.5", "--format", "csv", "--wilson", "chemsep"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[0] == "x,T_K,y"
    assert len(out) == 2


def test_vle_plot_writes_png(tmp_path):
    f = tmp_path / "txy.png"
    assert main(["vle", "--plot", str(f)]) == 0
    assert f.read_bytes()[:4] == b"\x89PNG"


def test_fit_wilson_on_the_shipped_table(capsys):
    from importlib import resources

    path = resources.files("batchstill.thermo") / "data" / "ethanol_water_vle_1atm_perry.csv"
    assert main(["fit-wilson", str(path), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["a12_cal_mol"] == pytest.approx(384.36, abs=0.1)
    assert res["statistics"]["mean_abs_dT"] < 0.3


@pytest.mark.parametrize("args,needle", [
    (["run", "fig99"], "unknown scenario 'fig99'"),
    (["vle", "--x", "0.1,1.5"], "outside the allowed range [0, 1]"),
    (["vle", "--x", "a,b"], "comma-separated numbers"),
    (["vle", "--pressure", "-5"], "--pressure"),
    (["vle", "--format", "xml"], "xml"),
    (["vle", "--wilson", "nrtl"], "nrtl"),
    (["fit-wilson", "/nonexistent.csv"], "does not exist"),
    (["run", "fig2", "--rtol", "5"], "Tolerances.rtol"),
    (["frobnicate"], "frobnicate"),
])
@pytest.mark.system
def test_bad_input_gives_one_line_error_and_exit_2(args, needle):
    r = run_cli(*args)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("error:")
    assert needle in lines[0]


@pytest.mark.system
def test_malformed_data_file_is_rejected(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("this is not,a vle file\n1,2\n")
    r = run_cli("fit-wilson", str(bad))
    assert r.returncode == 2
    assert r.stderr.startswith("error:") and "header" in r.stderr
    assert "Traceback" not in r.stderr


def test_run_fig2_writes_the_documented_schema(tmp_path):
    out = tmp_path / "fig2"
    assert main(["run", "fig2", "--out", str(out)]) == 0
    ts = pd.read_csv(out / "timeseries.csv")
    m = json.loads((out / "metrics.json").read_text())
    assert (out / "fig2.png").read_bytes()[:4] == b"\x89PNG"
    cols = ["t_min", "R", "D", "Q_R", "V_NT", "y_NT", "Vy", "k_B", "receiver_mol", "receiver_x"]
    cols += [f"{q}_{k}" for k in range(16) for q in ("m", "x", "T")]
    assert set(cols) <= set(ts.columns)
    assert np.max(np.diff(ts["t_min"])) <= 1.0 + 1e-9
    s = m["startup"]
    assert s["x_D_end"] == pytest.approx(0.87, abs=0.01)
    assert 110 <= s["steady_state_min"] <= 160
    assert s["Vy_at_tp"] == pytest.approx(118.12, rel=0.15)
    assert s["kB_at_tp"] == pytest.approx(2.395, rel=0.15)
    assert m["conservation"]["total_rel_error"] <= 1e-8
    assert m["conservation"]["ethanol_rel_error"] <= 1e-8
    # conservation recomputed independently from the CSV columns
    total = sum(ts[f"m_{k}"] for k in range(16)) + ts["receiver_mol"]
    eth = sum(ts[f"m_{k}"] * ts[f"x_{k}"] for k in range(16)) + ts["receiver_mol"] * ts["receiver_x"]
    assert np.max(np.abs(total / 10000 - 1)) <= 1e-6
    assert np.max(np.abs(eth / 3000 - 1)) <= 1e-6
    assert m["meta"]["versions"]["numpy"] == np.__version__


def test_bench_json_keys(capsys):
    assert main(["bench", "--json", "--repeat", "1", "--quick"]) == 0
    res = json.loads(capsys.readouterr().out)
    for k in ("startup_ms", "startup_reference_ms", "bubble_point_us_per_stage", "startup_ms_112_trays",
              "startup_steps", "startup_steps_112_trays", "us_per_step", "us_per_step_112_trays"):
        assert res[k] > 0
    # the 112-tray ratio is the steps' ratio times the ratio of a step's cost
    per_step = res["us_per_step_112_trays"] / res["us_per_step"]
    assert res["trays_112_over_14"] == pytest.approx(res["steps_112_over_14"] * per_step, rel=0.02)
    # trays charged over their weirs: no liquid front, and the front's steps are what it saves
    for k in ("startup_ms_over_weir", "startup_ms_112_trays_over_weir", "startup_steps_over_weir",
              "startup_steps_112_trays_over_weir", "trays_112_over_14_over_weir"):
        assert res[k] > 0
    assert res["startup_steps_112_trays_over_weir"] < res["startup_steps_112_trays"] / 2
    assert res["front_steps_per_tray"] == pytest.approx(
        (res["startup_steps_112_trays"] - res["startup_steps_112_trays_over_weir"]) / 112, abs=0.051)


@pytest.mark.parametrize("n_trays", [14, 112])
def test_the_benchmarks_over_weir_charge_makes_every_weir_flow_from_the_start(n_trays):
    from batchstill.bench import _startup_case, over_weir_holdup
    from batchstill.column.config import Operation
    from batchstill.column.model import ReferenceModel
    from batchstill.column.startup import initial_state
    from batchstill.simulation.engine import startup_inputs

    for hold, flowing in ((None, False), (over_weir_holdup(), True)):
        col, ch = _startup_case(n_trays, hold)
        assert ch.still_holdup(col) == pytest.approx(8680.0)  # the still keeps its charge
        y0 = initial_state(col, ch)
        L = ReferenceModel(col).flows(0.0, y0, startup_inputs(col, Operation()))["L"][1:col.n_trays + 1]
        assert (np.all(L > 0) if flowing else np.all(L == 0)), (hold, L)


def test_run_fig8_writes_one_timeseries_per_controller(tmp_path):
    out = tmp_path / "fig8"
    assert main(["run", "fig8", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert set(m["runs"]) == {"gmc_ase", "pi"}
    for name in ("gmc_ase", "pi"):
        ts = pd.read_csv(out / f"timeseries_{name}.csv")
        for c in ("x_D_sp", "x_D_meas", "x_B_meas", "x_1_meas", "T_D_meas_K", "Vy_hat", "kB_hat",
                  "x_D_hat", "x_B_hat"):
            assert c in ts.columns
        prod = ts[ts.t_min >= 140]
        assert prod.x_D_sp.notna().all()
    assert "estimator" in m["runs"]["gmc_ase"] and "estimator" not in m["runs"]["pi"]
    assert (out / "fig8.png").read_bytes()[:4] == b"\x89PNG"


def test_tune_pi_improves_on_the_papers_ise(capsys):
    assert main(["tune-pi", "fig9", "--max-evals", "6", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["paper"]["gain"] == 9997.5
    assert res["optimal"]["ise"] <= res["paper"]["ise"]
    assert res["evaluations"] <= 7


@pytest.mark.system
def test_tune_pi_rejects_an_open_loop_scenario():
    r = run_cli("tune-pi", "fig3")
    assert r.returncode == 2 and "needs a control scenario" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.system
@pytest.mark.system
@pytest.mark.parametrize("args", [["run", "fig2", "--out", "{f}"], ["reproduce", "--out", "{f}/sub"],
                                  ["vle", "--plot", "{f}/x.png"]])
def test_an_output_path_that_cannot_be_a_directory_is_refused_first(tmp_path, args):
    f = tmp_path / "a_file"
    f.write_text("keep me")
    r = run_cli(*[a.format(f=f) for a in args])
    assert r.returncode == 2 and "is not a directory" in r.stderr and "Traceback" not in r.stderr
    assert r.stdout == "" and f.read_text() == "keep me"


def test_tune_reports_constants_and_never_worsens_the_objective(capsys, tmp_path):
    out = tmp_path / "tuned.toml"
    assert main(["tune", "pi_tuned", "--scenarios", "heat-step", "--max-evals", "6", "--json",
                 "--write", str(out)]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["keys"] == ["pi_tuned_gain", "pi_tuned_integral_time"] and res["evaluations"] == 6
    assert res["objective_best"] <= res["objective_start"]
    assert res["start"]["pi_tuned_gain"] == pytest.approx(9997.5)  # from the paper's gains
    text = out.read_text()
    assert text.startswith("[controller]") and "pi_tuned_gain" in text


def _disk_full(monkeypatch):
    import errno

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)  # every output file is synced before it is renamed in


def test_a_tuning_whose_write_fails_has_printed_its_constants_first(capsys, tmp_path, monkeypatch):
    out = tmp_path / "tuned.toml"
    _disk_full(monkeypatch)
    assert main(["tune", "pi_tuned", "--scenarios", "heat-step", "--max-evals", "3", "--json",
                 "--write", str(out)]) == 1
    cap = capsys.readouterr()
    assert json.loads(cap.out)["keys"] == ["pi_tuned_gain", "pi_tuned_integral_time"]  # nothing lost
    assert cap.err == f"error: cannot write {out} (--write): No space left on device\n"
    assert list(tmp_path.iterdir()) == []  # no temporary file left


@pytest.mark.parametrize("command", [["run", "fig2"], ["reproduce", "--workers", "1"]])
def test_a_run_whose_disk_is_full_names_the_file_and_the_option_and_keeps_the_earlier_run(
        capsys, tmp_path, monkeypatch, command):
    out = tmp_path / "o"
    assert main(["--quiet", "run", "fig2", "--out", str(out)]) == 0
    before = listing(out)
    _disk_full(monkeypatch)
    capsys.readouterr()
    assert main(["--quiet", *command, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert re.fullmatch(rf"error: cannot write {re.escape(str(out))}/\S+ \(--out\): No space left on device\n", err), err
    assert listing(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_an_output_location_that_cannot_be_written_is_refused_before_computing(capsys, tmp_path, monkeypatch):
    import batchstill.io

    monkeypatch.setattr(batchstill.io.os, "access", lambda path, mode: False)  # as a read-only mount answers
    for args, option in ((["run", "fig2", "--out", str(tmp_path / "o")], "--out"),
                         (["vle", "--plot", str(tmp_path / "t.png")], "--plot"),
                         (["tune", "pi_tuned", "--write", str(tmp_path / "t.toml")], "--write")):
        assert main(args) == 2
        err = capsys.readouterr()
        assert err.out == "" and err.err.startswith(f"error: {option} {tmp_path}") and \
            f"cannot write in {tmp_path} (no permission, or a read-only file system)" in err.err


@pytest.mark.system
def test_a_full_standard_output_is_a_failed_write_after_the_folder_is_written(tmp_path):
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "batchstill", "--quiet", "run", "fig2", "--out", str(tmp_path / "o")],
                           stdout=full, stderr=subprocess.PIPE, text=True, timeout=patience(300))
    assert r.returncode == 1 and r.stderr == "error: cannot write the standard output: No space left on device\n"
    assert verify_folder(tmp_path / "o") == []


@pytest.mark.parametrize("args,needle", [
    (["tune", "pid"], "cannot be tuned"),
    (["tune", "cgmc_ase", "--scenarios", "fig3"], "kind 'estimator'"),
    (["tune", "cgmc_ase", "--scenarios", "servo,servo"], "once"),
    (["tune", "cgmc_ase", "--scenarios", "nowhere"], "unknown scenario"),
])
def test_tune_rejects_bad_requests(args, needle, capsys):
    assert main(args) == 2
    assert needle in capsys.readouterr().err


@pytest.mark.parametrize("fmt,magic", [("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_figure_format_writes_files_of_that_type(tmp_path, fmt, magic):
    out = tmp_path / "o"
    assert main(["run", "fig2", "--out", str(out), "--figure-format", fmt]) == 0
    assert (out / f"fig2.{fmt}").read_bytes().startswith(magic)
    assert not (out / "fig2.png").exists()


def test_figures_are_titled_by_scenario_and_cite_the_paper_only_as_a_reference():
    import dataclasses

    from batchstill.scenarios import get_scenario
    from batchstill.scenarios.runner import _title

    assert _title(get_scenario("fig8")).startswith("batchstill, scenario fig8:")
    assert "(cf. Jana 2007, Fig. 8)" in _title(get_scenario("fig8"))
    mine = dataclasses.replace(get_scenario("fig2"), id="mine", figure="-", title="my column")
    assert _title(mine) == "batchstill, scenario mine: my column"


def test_quiet_silences_notes_but_not_warnings(tmp_path, capsys):
    import dataclasses

    from batchstill.column import Column
    from batchstill.configfile import scenario_to_toml
    from batchstill.scenarios import get_scenario

    scn = dataclasses.replace(get_scenario("fig2"), column=dataclasses.replace(Column(), tray_dry_holdup=28.0))
    f = tmp_path / "s.toml"
    f.write_text(scenario_to_toml(scn))
    assert main(["--quiet", "run", "--config", str(f), "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert "warning: batch stopped" in err and "note:" not in err


def test_the_first_run_says_it_compiles_the_kernels_after_checking_its_input(tmp_path, monkeypatch, capsys):
    app = importlib.import_module("batchstill.cli.app")  # the module, not the Typer app of that name
    monkeypatch.setattr(app, "_kernels_cached", lambda: False)
    assert main(["run", "fig99"]) == 2  # bad input stays one line
    assert capsys.readouterr().err.splitlines() == [
        "error: unknown scenario 'fig99'; known scenarios: " + ", ".join(SCENARIOS)]
    assert main(["run", "fig2", "--out", str(tmp_path / "a")]) == 0
    assert capsys.readouterr().err.startswith("note: compiling the numerical kernels for their first use")
    assert main(["--quiet", "run", "fig2", "--out", str(tmp_path / "b")]) == 0
    assert "note:" not in capsys.readouterr().err
    monkeypatch.setattr(app, "_kernels_cached", lambda: True)
    assert main(["run", "fig2", "--out", str(tmp_path / "c")]) == 0
    assert "note:" not in capsys.readouterr().err


def test_the_kernels_count_as_cached_when_the_cache_holds_the_column_kernel(tmp_path, monkeypatch):
    from batchstill.cli.app import _kernels_cached

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert not _kernels_cached()
    # the name numba gives the column kernel's index (tests/simulation/test_coldstart.py sees
    # a cold first run write it)
    (tmp_path / "batchstill" / "column").mkdir(parents=True)
    (tmp_path / "batchstill" / "column" / "kernel.flows-112.py311.nbi").write_bytes(b"")
    assert _kernels_cached()


@pytest.mark.system
def test_python_dash_m_and_version():
    r = subprocess.run([sys.executable, "-m", "batchstill", "--version"], capture_output=True, text=True, timeout=patience(60))
    from batchstill import __version__

    assert r.returncode == 0 and r.stdout.strip() == f"batchstill {__version__}"


def cli(*args, timeout=patience(120), **kw):
    return subprocess.run([PY, "-m", "batchstill", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, **kw)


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
    V_NT = 0, is no such failure: tests/test_configfile.py runs it.)"""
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


@pytest.mark.parametrize("args", [["--x", "1", "--pressure", "1e7"], ["--x", "0,0.5", "--pressure", "9e6"]])
def test_vle_above_the_critical_temperature_is_refused(args, capsys):
    assert main(["vle", *args]) == 2
    err = one_message(capsys.readouterr().err)
    assert "--pressure" in err and "critical" in err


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


@pytest.mark.system
def test_a_closed_stdout_pipe_is_reported_on_stderr():
    p = subprocess.Popen([PY, "-m", "batchstill", "vle", "--x", ",".join(["0.5"] * 20000)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.read(10)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=patience(60)) == 1
    assert "error: standard output was closed" in err and "Traceback" not in err


@pytest.mark.system
def test_version_and_python_dash_m():
    r = cli("--version")
    assert r.returncode == 0 and re.fullmatch(r"batchstill \d+\.\d+\.\d+\S*\n", r.stdout)
