"""The command line: outputs, schema, and one-line errors for bad input."""

import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from batchstill.cli import main


def run_cli(*args):
    """Run the installed entry point in a subprocess (what a user runs)."""
    return subprocess.run([sys.executable, "-m", "batchstill.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_list_names_fig2(capsys):
    assert main(["list"]) == 0
    assert "fig2" in capsys.readouterr().out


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
    from batchstill.column.model import ReferenceModel
    from batchstill.column.startup import initial_state
    from batchstill.simulation.engine import startup_inputs
    from batchstill.column.config import Operation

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
    from batchstill.scenarios import get_scenario
    from batchstill.scenarios.runner import _title
    import dataclasses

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


@pytest.mark.system
def test_the_first_run_says_it_compiles_the_kernels(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty-cache"))
    run = [sys.executable, "-m", "batchstill", "run", "fig2", "--out"]
    r = subprocess.run(run + [str(tmp_path / "a")], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0 and "note: compiling the numerical kernels" in r.stderr
    r = subprocess.run(run + [str(tmp_path / "b")], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0 and "compiling" not in r.stderr  # cached now


@pytest.mark.system
def test_python_dash_m_and_version():
    r = subprocess.run([sys.executable, "-m", "batchstill", "--version"], capture_output=True, text=True, timeout=60)
    from batchstill import __version__

    assert r.returncode == 0 and r.stdout.strip() == f"batchstill {__version__}"
