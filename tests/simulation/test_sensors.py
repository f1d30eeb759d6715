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


def test_the_pressure_gauge_reads_the_true_pressure_with_its_noise_and_faults():
    from batchstill.simulation.schedule import Noise
    from batchstill.simulation.sensors import Sensors

    from batchstill.scenarios import get_scenario
    from batchstill.simulation.simulator import Simulator

    col = get_scenario("servo").column
    y = Simulator(get_scenario("servo")).startup().y
    assert Sensors(col).read(140.0, y, 104000.0, 5000.0).P == 104000.0
    # its noise has a stream of its own: the thermometers read the same with or without it
    quiet = Sensors(col, Noise(T_D=0.05, T_NT=0.05, seed=3))
    loud = Sensors(col, Noise(T_D=0.05, T_NT=0.05, P=200.0, seed=3))
    a, b = quiet.read(140.0, y, 101325.0, 5000.0), loud.read(140.0, y, 101325.0, 5000.0)
    assert (a.T_D, a.T_NT) == (b.T_D, b.T_NT) and a.P == 101325.0 and 0.0 < abs(b.P - 101325.0) < 2000.0
    faults = (SensorFault("P", "bias", 141.0, 150.0, -500.0), SensorFault("P", "missing", 150.0, 155.0),
              SensorFault("P", "stuck", 155.0, 160.0))
    s = Sensors(col, Noise(), faults)
    assert s.read(142.0, y, 101325.0, 5000.0).P == 100825.0
    assert np.isnan(s.read(151.0, y, 101325.0, 5000.0).P)
    assert s.read(155.0, y, 101325.0, 5000.0).P == s.read(157.0, y, 103000.0, 5000.0).P == 101325.0
    # a thermometer's offset stays within [-100, 100] K; the gauge's is in Pa
    with pytest.raises(ValueError, match=r"value = 500.0 K on the thermometer T_D .* \[-100, 100\] K"):
        SensorFault("T_D", "bias", 141.0, 150.0, 500.0)


def test_cgmc_ase_compensates_a_measured_pressure_change():
    """An unmeasured pressure step biases every temperature-based composition (fig7); read at
    the gauge's pressure, cgmc_ase's servo run is the run without the step."""
    import dataclasses

    from batchstill.configfile import scenario_with
    from batchstill.scenarios import get_scenario
    from batchstill.scenarios.runner import run_scenario

    def ise(values, faults=()):
        scn = scenario_with(dataclasses.replace(get_scenario("servo"), controllers=("cgmc_ase",)), values)
        scn = dataclasses.replace(scn, schedule=dataclasses.replace(scn.schedule, faults=faults))
        return run_scenario(scn, figures=False, series=False).metrics["runs"]["cgmc_ase"]["ise"]

    P0, P1 = 101325.0, 780.0 / 760.0 * 101325.0
    step = {"schedule.pressure": [[160.0, P1]]}
    drift = {"schedule.pressure": [[160.0 + 0.05 * k, P0 + (P1 - P0) * k / 200] for k in range(1, 201)]}
    base = ise({})
    no_gauge = (SensorFault("P", "missing", 0.0, 1e5),)
    assert ise(step) == pytest.approx(base, rel=0.02) and ise(drift) == pytest.approx(base, rel=0.02)
    # without the gauge a drift over 10 min biases every reading; a step moves both
    # thermometers at once and is taken as their offsets (jump_threshold)
    assert ise(drift, no_gauge) > 5 * base
    assert ise(step, no_gauge) == pytest.approx(base, rel=0.02)
    # an offset of the gauge is calibrated at total reflux against the nominal pressure
    assert ise(step, (SensorFault("P", "bias", 0.0, 1e5, -1500.0),)) == pytest.approx(base, rel=0.02)
