"""The instruments (batchstill.simulation.sensors): stuck, missing and biased readings."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from support import _faulty, short, toml_of

from batchstill.cli import main
from batchstill.io import verify_folder
from batchstill.simulation.schedule import SensorFault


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
