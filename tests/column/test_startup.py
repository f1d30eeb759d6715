"""The total-reflux startup (batchstill.column.startup and the engine): the charge held, moles conserved, the paper's calibration."""

import numpy as np
import pytest

from batchstill.column import Charge, initial_state
from batchstill.simulation.engine import simulate_startup


def test_initial_state_holds_the_charge(column):
    ch = Charge()
    y = initial_state(column, ch)
    ns = column.n_stages
    assert y[:ns].sum() == pytest.approx(ch.total)
    assert y[ns:2 * ns].sum() == pytest.approx(ch.total * ch.composition)
    assert y[column.drum] == column.drum_holdup
    with pytest.raises(ValueError, match="Charge.total"):
        initial_state(column, Charge(total=500.0))


def test_startup_conserves_moles(startup_fast):
    c = startup_fast.conservation()
    assert c["total_rel_error"] <= 1e-8
    assert c["ethanol_rel_error"] <= 1e-8
    ts = startup_fast.timeseries
    assert ts["receiver_mol"].abs().max() == 0.0
    xs = ts[[f"x_{k}" for k in range(16)]].to_numpy()
    assert np.all((xs >= 0) & (xs <= 1))
    assert (ts[[f"m_{k}" for k in range(16)]].to_numpy() > 0).all()


def test_startup_meets_the_paper_calibration_targets(startup_fast):
    ts = startup_fast.timeseries
    assert ts["t_min"].iloc[-1] == pytest.approx(140.0)
    assert ts["x_15"].iloc[-1] == pytest.approx(0.87, abs=0.01)
    assert ts["Vy"].iloc[-1] == pytest.approx(118.12, rel=0.15)
    assert ts["k_B"].iloc[-1] == pytest.approx(2.395, rel=0.15)
    # about 30 mol per tray at total-reflux flows
    m_trays = ts[[f"m_{k}" for k in range(1, 15)]].iloc[-1]
    assert 25 <= m_trays.mean() <= 35
    # the distillate enriches monotonically, the still depletes
    assert np.all(np.diff(ts["x_15"]) > 0)
    assert np.all(np.diff(ts["x_0"]) < 0)


def test_fast_path_agrees_with_reference_path(startup_fast):
    ref = simulate_startup(integrator="scipy")
    a, b = startup_fast.timeseries, ref.timeseries
    assert len(a) == len(b)
    for k in (0, 1, 7, 14, 15):
        assert np.max(np.abs(a[f"x_{k}"] - b[f"x_{k}"])) < 2e-4
        assert np.max(np.abs(a[f"m_{k}"] - b[f"m_{k}"]) / b[f"m_{k}"]) < 2e-4
    assert np.max(np.abs(a["Vy"] - b["Vy"])) < 0.05


def test_tighter_tolerance_converges(startup_fast):
    from batchstill.simulation.integrators import Tolerances

    tight = simulate_startup(tolerances=Tolerances(1e-9, 1e-9)).timeseries
    err = np.max(np.abs(startup_fast.timeseries["x_15"] - tight["x_15"]))
    assert err < 1e-4
