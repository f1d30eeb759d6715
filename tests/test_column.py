"""The column model: compiled kernel against the numpy reference, conservation, limits."""

import dataclasses

import numpy as np
import pytest

from batchstill.column import Charge, Column, Operation, TrayGeometry, initial_state
from batchstill.column import kernel
from batchstill.column.layout import I_L, I_V, N_INTERNAL_ROWS, make_inputs, pack_parameters
from batchstill.column.model import ReferenceModel
from batchstill.simulation.engine import BatchStopped, Plant, simulate_startup


@pytest.mark.parametrize("drum_model", ["physical", "paper_eq19"])
@pytest.mark.parametrize("production", [False, True])
def test_kernel_matches_numpy_reference(rng, production, drum_model, random_state, random_inputs):
    column = Column(drum_model=drum_model)
    ref = ReferenceModel(column)
    p = pack_parameters(column)
    for _ in range(20):
        y = random_state(column, rng)
        u = random_inputs(production, rng)
        f = np.empty_like(y)
        kernel.rhs(0.0, y, u, p, f)
        assert np.allclose(f, ref(0.0, y, u), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("drum_model", ["physical", "paper_eq19"])
def test_kernel_matches_reference_on_the_drum_limit_and_on_ramps(rng, drum_model, random_state):
    # the branches the random states above rarely reach: a drum inside its minimum-holdup band
    # (the limiter scales R and D) and flows ramping between two demands within a sample
    column = Column(drum_model=drum_model)
    ref = ReferenceModel(column)
    p = pack_parameters(column)
    limited = 0
    for _ in range(40):
        y = random_state(column, rng)
        m = rng.uniform(column.drum_min_holdup - 2, column.drum_min_holdup + column.drum_limit_band + 2)
        y[column.drum + column.n_stages] *= m / y[column.drum]
        y[column.drum] = m
        t0 = rng.uniform(140, 150)
        u = make_inputs(heat_input=5000.0, pressure=101325.0, efficiency=0.8, reflux=rng.uniform(100, 225),
                        distillate=rng.uniform(20, 80), reflux_end=rng.uniform(0, 225),
                        distillate_end=rng.uniform(0, 80), ramp=(t0, t0 + 0.05), production=True)
        t = t0 + rng.uniform(0, 0.05)
        f = np.empty_like(y)
        kernel.rhs(t, y, u, p, f)
        assert np.allclose(f, ref(t, y, u), rtol=1e-9, atol=1e-9)
        out = np.empty((N_INTERNAL_ROWS, column.n_stages))
        scal = np.empty(4)
        kernel.internals(t, y, u, p, out, scal)
        limited += scal[3] < 1.0
    assert limited >= 5  # the limiter branch was exercised


def test_paper_eq19_drum_is_eq_19_and_does_not_conserve_ethanol(rng, random_state):
    column = Column(drum_model="paper_eq19")
    p = pack_parameters(column)
    ns, d = column.n_stages, column.drum
    y = random_state(column, rng)
    u = make_inputs(heat_input=5000.0, pressure=101325.0, efficiency=0.8, reflux=60.0, distillate=40.0,
                    production=True)
    f = np.empty_like(y)
    kernel.rhs(0.0, y, u, p, f)
    out, scal = np.empty((N_INTERNAL_ROWS, ns)), np.empty(4)
    kernel.internals(0.0, y, u, p, out, scal)
    x_D = y[ns + d] / y[d]
    V, yv, R, D = out[I_V, d - 1], out[3, d - 1], scal[0], scal[1]
    # m_D x_D' = d(m_D x_D)/dt - x_D dm_D/dt = V y_NT - (R + D) x_D  (paper eq. 19)
    assert f[ns + d] - x_D * f[d] == pytest.approx(V * yv - (R + D) * x_D, rel=1e-12)
    assert abs(f[:ns].sum() + f[2 * ns]) < 1e-10  # total moles still conserved
    assert abs(f[ns:2 * ns].sum() + f[2 * ns + 1] - x_D * f[d]) < 1e-10  # ethanol made: x_D dm_D/dt


def test_balances_telescope_to_zero(column, rng, random_state, random_inputs):
    p = pack_parameters(column)
    ns = column.n_stages
    for production in (False, True):
        y = random_state(column, rng)
        f = np.empty_like(y)
        kernel.rhs(0.0, y, random_inputs(production, rng), p, f)
        assert abs(f[:ns].sum() + f[2 * ns]) < 1e-10
        assert abs(f[ns:2 * ns].sum() + f[2 * ns + 1]) < 1e-10


def test_jacobian_matches_central_differences(column, rng, random_state, random_inputs):
    p = pack_parameters(column)
    y = random_state(column, rng)
    u = random_inputs(True, rng)
    f0 = np.empty_like(y)
    kernel.rhs(0.0, y, u, p, f0)
    J = np.empty((y.size, y.size))
    kernel.jacobian(0.0, y, u, p, f0, J)
    ref = ReferenceModel(column)
    Jc = np.zeros_like(J)
    for j in range(y.size):
        h = 1e-5 * max(abs(y[j]), 1.0)
        e = np.zeros_like(y)
        e[j] = h
        Jc[:, j] = (ref(0, y + e, u) - ref(0, y - e, u)) / (2 * h)
    scale = np.abs(Jc).max()
    assert np.max(np.abs(J - Jc)) < 1e-5 * scale


def test_total_reflux_keeps_drum_holdup_and_returns_all_condensate(column, rng, random_state, random_inputs):
    p = pack_parameters(column)
    y = random_state(column, rng)
    u = random_inputs(False, rng)
    out = np.empty((N_INTERNAL_ROWS, column.n_stages))
    scal = np.empty(4)
    kernel.internals(0.0, y, u, p, out, scal)
    assert scal[0] == pytest.approx(out[I_V, column.n_trays], rel=1e-12)  # R = V_NT
    assert scal[1] == 0.0
    f = np.empty_like(y)
    kernel.rhs(0.0, y, u, p, f)
    assert abs(f[column.drum]) < 1e-10
    assert f[2 * column.n_stages] == 0.0


def test_francis_weir_no_flow_below_weir_and_grows_above(column):
    p = pack_parameters(column)
    u = make_inputs(heat_input=5000, pressure=101325, efficiency=0.8)
    y = initial_state(column, Charge())
    ns = column.n_stages
    out = np.empty((N_INTERNAL_ROWS, ns))
    scal = np.empty(4)
    flows = []
    for m in (5.0, 45.0, 55.0, 70.0):  # the weir holds ~41 mol of x = 0.3
        y[3] = m
        y[ns + 3] = 0.3 * m
        kernel.internals(0.0, y, u, p, out, scal)
        flows.append(out[I_L, 3])
    assert flows[0] == 0.0
    assert 0 < flows[1] < flows[2] < flows[3]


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


def test_drum_cannot_deliver_more_than_it_holds():
    col = Column()
    plant = Plant(col, Charge())
    plant.advance(140.0, make_inputs(heat_input=5000, pressure=101325, efficiency=0.8), 1.0)
    # demand far more than the condensate: the drum runs down to its minimum and stays there
    u = make_inputs(heat_input=5000, pressure=101325, efficiency=0.8, reflux=200, distillate=60,
                    production=True)
    plant.advance(175.0, u, 0.5)
    ts = plant.result().timeseries
    assert ts["m_15"].min() >= col.drum_min_holdup - 1e-3
    late = ts[ts.t_min > 165]
    assert np.all(late["drum_limit"] < 1.0)
    assert np.allclose(late["R"] + late["D"], late["V_NT"], rtol=1e-6)
    c = plant.result().conservation()
    assert max(c.values()) < 1e-8


def test_still_running_dry_ends_the_batch_with_a_message():
    col = Column()
    plant = Plant(col, Charge())
    u = make_inputs(heat_input=5000, pressure=101325, efficiency=0.8, reflux=0, distillate=500,
                    production=True)
    with pytest.raises(BatchStopped, match="still ran dry"):
        plant.advance(400.0, u, 1.0)
    r = plant.result()
    assert r.stop_reason == "the still ran dry"
    assert r.timeseries["m_0"].iloc[-1] == pytest.approx(col.still_dry_holdup, rel=1e-3)
    assert max(r.conservation().values()) < 1e-8


def test_tray_dry_out_ends_the_startup_with_a_message():
    col = dataclasses.replace(Column(), tray_dry_holdup=28.0)
    r = simulate_startup(col)
    assert r.stop_reason == "a tray dried out"
    assert r.stop_time < 140.0
    last = r.timeseries.iloc[-1]
    assert min(last[f"m_{k}"] for k in range(1, 15)) == pytest.approx(28.0, rel=1e-3)


@pytest.mark.parametrize("field,value", [
    ("murphree_efficiency", 0.0), ("murphree_efficiency", 1.5), ("drum_holdup", -1.0),
    ("n_trays", 0), ("pressure", -101325.0), ("drum_min_holdup", 2000.0)])
def test_column_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=f"Column.{field}"):
        dataclasses.replace(Column(), **{field: value})


def test_geometry_and_operation_reject_bad_values():
    with pytest.raises(ValueError, match="weir_length"):
        TrayGeometry(weir_length=1.0)  # longer than the diameter
    with pytest.raises(ValueError, match="heat_input"):
        Operation(heat_input=-1.0)
    with pytest.raises(ValueError, match="composition"):
        Charge(composition=1.2)
