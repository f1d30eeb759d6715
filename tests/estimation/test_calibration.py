"""The thermometers' calibration at total reflux (batchstill.estimation.calibration)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from batchstill.estimation.calibration import SIGNIFICANCE, calibrate
from batchstill.simulation.schedule import Noise, SensorFault


@pytest.fixture(scope="module")
def startup():
    """The benchmark column's startup to t_p = 140 min: (column, times, states)."""
    from batchstill.scenarios import get_scenario
    from batchstill.simulation.simulator import Simulator

    scn = get_scenario("heat-step")
    t, y = Simulator(scn).startup().states()
    return scn.column, t, y


def _bias(sensor, value, start=0.0):
    return SensorFault(sensor=sensor, kind="bias", start=start, end=1e5, value=value)


def test_a_noise_free_offset_is_found_exactly_and_corrected(startup):
    column, t, y = startup
    cal = calibrate(column, t, y, window=20.0, noise=Noise(), faults=(_bias("T_D", 0.3), _bias("T_NT", -0.27)))
    assert cal.t_start == pytest.approx(120.0) and cal.t_end == pytest.approx(140.0) and cal.readings == 21
    d, nt, b = cal.of("T_D"), cal.of("T_NT"), cal.of("T_B")
    assert d["offset"] == pytest.approx(0.3, abs=1e-9) and d["corrected"] == d["offset"]
    assert nt["offset"] == pytest.approx(-0.27, abs=1e-9) and nt["corrected"] == nt["offset"]
    assert b["offset"] == pytest.approx(0.0, abs=1e-9) and d["standard_error"] < 1e-9
    # the observers start from the model's temperature at t_p: the unbiased reading
    from batchstill.simulation.sensors import model_temperatures

    T_tp = model_temperatures(column, y[-1:])[0]
    assert d["start"] == T_tp[0] and nt["start"] == T_tp[3]


def test_noise_is_measured_and_an_offset_inside_it_is_not_corrected(startup):
    column, t, y = startup
    noise = Noise(T_D=0.05, T_NT=0.05, seed=11)
    for seed in range(12):
        cal = calibrate(column, t, y, window=20.0, noise=dataclasses.replace(noise, seed=seed))
        for s in ("T_D", "T_NT"):
            c = cal.of(s)
            assert 0.02 < c["noise"] < 0.09  # 21 readings of sigma 0.05
            assert c["standard_error"] == pytest.approx(c["noise"] / math.sqrt(21))
            assert (c["corrected"] == 0.0) == (abs(c["offset"]) <= SIGNIFICANCE * c["standard_error"])
        assert cal.of("T_B")["noise"] == 0.0
    # a real offset stands out of that noise and is corrected, to within its standard error
    cal = calibrate(column, t, y, window=20.0, noise=noise, faults=(_bias("T_NT", -0.3),))
    c = cal.of("T_NT")
    assert c["corrected"] == c["offset"] and abs(c["offset"] + 0.3) < 4 * c["standard_error"]


def test_what_happens_after_the_window_and_a_missing_reading(startup):
    column, t, y = startup
    later = calibrate(column, t, y, window=20.0, noise=Noise(), faults=(_bias("T_NT", -0.3, start=160.0),))
    assert later.of("T_NT")["offset"] == 0.0
    gone = calibrate(column, t, y, window=20.0, noise=Noise(),
                     faults=(SensorFault(sensor="T_NT", kind="missing", start=100.0, end=200.0),))
    c = gone.of("T_NT")
    assert math.isnan(c["offset"]) and c["corrected"] == 0.0 and math.isnan(c["start"])
    assert calibrate(column, t, y, window=0.0, noise=Noise()) is None
    assert calibrate(column, t[-1:], y[-1:], window=20.0, noise=Noise()) is None


def _cgmc(scn_id, values=(), faults=()):
    from batchstill.configfile import scenario_with
    from batchstill.scenarios import get_scenario
    from batchstill.scenarios.runner import run_scenario

    scn = dataclasses.replace(get_scenario(scn_id), controllers=("cgmc_ase",))
    scn = scenario_with(scn, dict(values)) if values else scn
    scn = dataclasses.replace(scn, schedule=dataclasses.replace(scn.schedule, faults=tuple(faults)))
    return run_scenario(scn, figures=False, series=False).metrics


def test_cgmc_ase_under_offsets_present_from_the_start():
    """A cold offset on T_NT made the cascade a relay (x_NT read above x_D); any offset of T_D
    biased its x_D.  Calibrated at total reflux, the noise-free run is the unbiased one."""
    clean = _cgmc("heat-step")["runs"]["cgmc_ase"]["ise"]
    for faults in ((_bias("T_NT", -0.3),), (_bias("T_D", 0.5),), (_bias("T_D", -0.5), _bias("T_NT", 0.3))):
        m = _cgmc("heat-step", faults=faults)
        assert m["runs"]["cgmc_ase"]["ise"] == pytest.approx(clean, rel=1e-6)
        assert "calibration" in m["meta"]["at_t_p"]
    raw = _cgmc("heat-step", {"controller.cgmc.calibration_time": 0.0, "controller.cgmc.jump_threshold": None},
                faults=(_bias("T_NT", -0.3),))
    assert raw["runs"]["cgmc_ase"]["ise"] > 100 * clean and "calibration" not in raw["meta"]["at_t_p"]


@pytest.mark.system
def test_the_filtered_start_lowers_noisy_servo_ise_over_20_seeds():
    """Started from the calibrated history, not one noisy reading: the median and the 90th
    percentile of noisy-servo's ISE over 20 noise seeds are both lower."""
    ise = {}
    for window in (0.0, 20.0):
        ise[window] = np.array([_cgmc("noisy-servo", {"controller.cgmc.calibration_time": window,
                                                      "measurement.noise.seed": seed})["runs"]["cgmc_ase"]["ise"]
                                for seed in range(1, 21)])
    assert np.median(ise[20.0]) < 0.7 * np.median(ise[0.0])
    assert np.percentile(ise[20.0], 90) < 0.5 * np.percentile(ise[0.0], 90)


@pytest.mark.parametrize("sensor", ["T_NT", "T_D"])
def test_an_offset_appearing_mid_batch_is_taken_as_a_jump_of_the_thermometer(sensor):
    """An offset from 160 min, 0.3 min before the heat step: the reading steps by more than the
    model's change over a sample, the step is taken as the thermometer's, and the run is the
    unbiased one.  Without the detector a -0.3 K T_NT offset made the reflux a relay."""
    clean = _cgmc("heat-step")["runs"]["cgmc_ase"]["ise"]
    for value in (-0.5, -0.05, 0.05, 0.3):
        run = _cgmc("heat-step", faults=(_bias(sensor, value, start=160.0),))["runs"]["cgmc_ase"]
        assert run["ise"] == pytest.approx(clean, rel=0.01), value
    off = _cgmc("heat-step", {"controller.cgmc.jump_threshold": None}, faults=(_bias(sensor, -0.3, start=160.0),))
    assert off["runs"]["cgmc_ase"]["ise"] > 100 * clean


@pytest.mark.parametrize("scn_id,values", [
    ("heat-step", {"schedule.heat_input": [[160.3, 3000.0], [165.0, 5000.0]]}),
    ("efficiency-step", {"schedule.efficiency": [[160.3, 0.2], [165.0, 0.8]]}),
    ("servo", {"schedule.setpoint": [[140.0, 0.87], [155.0, 0.80], [170.0, 0.86]]}),
    ("servo", {"column.n_trays": 20}),
    ("servo", {"schedule.pressure": [[160.0, 800.0 / 760.0 * 101325.0]]}),
])
def test_the_process_itself_never_trips_the_jump_detector(scn_id, values):
    """Large process disturbances move the readings by less than the threshold beyond what the
    model predicts: the runs are the same with the detector off."""
    on = _cgmc(scn_id, values)["runs"]["cgmc_ase"]["ise"]
    off = _cgmc(scn_id, {**values, "controller.cgmc.jump_threshold": None})["runs"]["cgmc_ase"]["ise"]
    assert on == off
