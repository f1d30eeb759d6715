"""The Wilson fit (batchstill.thermo.fit) and its command."""

from __future__ import annotations

import re

import pytest
from support import one_message

from batchstill.cli import main
from batchstill.configfile import load_scenario, scenario_to_toml
from batchstill.scenarios import get_scenario
from batchstill.thermo.fit import fit_statistics, fit_wilson, perry_ethanol_water, read_vle_csv
from batchstill.thermo.mixture import WILSON_FITTED, WilsonParameters, ethanol_water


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


def test_refit_reproduces_shipped_parameters(mixture):
    params, stats = fit_wilson(ethanol_water("chemsep").with_wilson(
        WilsonParameters(382.30, 955.45)), perry_ethanol_water())
    assert params.a12 == pytest.approx(WILSON_FITTED.a12, abs=0.05)
    assert params.a21 == pytest.approx(WILSON_FITTED.a21, abs=0.05)
    # the fit improves on the starting set
    start = fit_statistics(ethanol_water("chemsep"), perry_ethanol_water())
    assert stats.mean_abs_dT < start.mean_abs_dT


def test_read_vle_csv_rejects_malformed_data(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("T_C,x,y\n80,0.5,abc\n81,0.4,0.6\n82,0.3,0.55\n")
    with pytest.raises(ValueError, match="not numeric"):
        read_vle_csv(bad)
    bad.write_text("T,x\n80,0.5\n")
    with pytest.raises(ValueError, match="header"):
        read_vle_csv(bad)
    bad.write_text("T_C,x,y\n80,1.5,0.6\n81,0.4,0.6\n82,0.3,0.55\n")
    with pytest.raises(ValueError, match="outside"):
        read_vle_csv(bad)
    with pytest.raises(ValueError, match="does not exist"):
        read_vle_csv(tmp_path / "missing.csv")
