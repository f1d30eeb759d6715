"""The compiled column model (batchstill.column.kernel) against the numpy reference: balances, Jacobian, hydraulics."""

import numpy as np
import pytest

from batchstill.column import Charge, Column, initial_state, kernel
from batchstill.column.layout import I_L, I_V, N_INTERNAL_ROWS, make_inputs, pack_parameters
from batchstill.column.model import ReferenceModel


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
