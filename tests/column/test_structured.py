"""The structured Jacobian and the banded Newton solve CVODE uses (column/structured.py)."""

import dataclasses

import numpy as np
import pytest

from batchstill.column import Charge, Column, Operation, kernel
from batchstill.column import structured as S
from batchstill.column.layout import N_INTERNAL_ROWS, P_MDBAND, P_MDMIN, S_DRUM_LIMIT, make_inputs, pack_parameters
from batchstill.simulation.engine import simulate_startup, startup_inputs
from batchstill.simulation.sundials import to_solver


def _column(n_trays, drum_model="physical"):
    return dataclasses.replace(Column(drum_model=drum_model), n_trays=n_trays)


def _band(column, y, u, t=0.0):
    p = pack_parameters(column)
    n = y.size
    ns = column.n_stages
    B = np.full((S.n_augmented(n), S.WIDTH), np.nan)
    S.augmented_jacobian(t, y, u, p, B, np.empty((ns, 6, 2)), np.empty((N_INTERNAL_ROWS, ns)), np.empty(4),
                         np.empty((N_INTERNAL_ROWS, ns)))
    return B


def _dense(B):
    """The band as a dense matrix (entries of the band storage outside the matrix must be 0)."""
    na = B.shape[0]
    K = np.zeros((na, na))
    for i in range(na):
        for c in range(S.WIDTH):
            j = i + c - S.LOWER
            if 0 <= j < na:
                K[i, j] = B[i, c]
            else:
                assert B[i, c] == 0.0
    return K


def _solver_order(n):
    order = np.empty(n)
    to_solver(np.arange(n, dtype=float), order)
    return order.astype(int)  # z[i] = y[order[i]]


def _jacobian_from_band(B, n):
    """J in solver order by eliminating the cascade: f_s - f_c g_c^-1 g_s."""
    K = _dense(B)
    nt = (n - 2) // 2 - 2
    casc = np.array([S.is_cascade_row(i, nt) for i in range(B.shape[0])])
    pos = S.augmented_positions(n)
    assert sorted(pos) == list(np.flatnonzero(~casc))  # every state once, the cascade apart
    c = np.flatnonzero(casc)
    Kcc = K[np.ix_(c, c)]
    return K[np.ix_(pos, pos)] - K[np.ix_(pos, c)] @ np.linalg.solve(Kcc, K[np.ix_(c, pos)])


def _dense_jacobian(column, y, u, t=0.0):
    p = pack_parameters(column)
    f0 = np.empty_like(y)
    kernel.rhs(t, y, u, p, f0)
    J = np.empty((y.size, y.size))
    kernel.jacobian(t, y, u, p, f0, J)
    order = _solver_order(y.size)
    return J[np.ix_(order, order)]


def _assert_same_jacobian(column, y, u, t=0.0):
    Js = _jacobian_from_band(_band(column, y, u, t), y.size)
    Jd = _dense_jacobian(column, y, u, t)
    # both use the same forward differences of the stage properties; the dense one also
    # differences the flows (its noise ~1e-7 of the largest entry)
    assert np.max(np.abs(Js - Jd)) < 2e-6 * np.abs(Jd).max()
    return Js


@pytest.mark.parametrize("n_trays", [1, 2, 14, 40])
@pytest.mark.parametrize("drum_model", ["physical", "paper_eq19"])
@pytest.mark.parametrize("production", [False, True])
def test_the_structured_jacobian_is_the_dense_one(rng, n_trays, drum_model, production, random_state, random_inputs):
    column = _column(n_trays, drum_model)
    for _ in range(4):
        u = random_inputs(production, rng)
        if rng.uniform() < 0.5:
            u[1] = 101325.0  # the tabulated pressure (the other: Newton bubble points)
        _assert_same_jacobian(column, random_state(column, rng), u)


@pytest.mark.parametrize("w", [-0.5, 0.0, 0.3, 0.99])
def test_the_structured_jacobian_follows_the_drum_limit(rng, w, random_state):
    """Near its minimum holdup the drum scales R and D by a factor that depends on V_NT and
    on its holdup (kernel.flows): the cascade's theta row."""
    column = Column()
    p = pack_parameters(column)
    ns = column.n_stages
    y = random_state(column, rng)
    y[ns - 1] = p[P_MDMIN] + w * p[P_MDBAND]
    y[2 * ns - 1] = 0.85 * y[ns - 1]
    u = make_inputs(heat_input=5000.0, pressure=101325.0, efficiency=0.8, reflux=200.0, distillate=80.0,
                    production=True)
    out, scal = np.empty((N_INTERNAL_ROWS, ns)), np.empty(4)
    kernel.internals(0.0, y, u, p, out, scal)
    assert 0.0 < scal[S_DRUM_LIMIT] < 1.0  # the limit is active
    _assert_same_jacobian(column, y, u)


def _startup_states(column):
    charge = dataclasses.replace(Charge(), total=Charge().total + (column.n_trays - 14) * Charge().tray_holdup)
    res = simulate_startup(column, charge, Operation(), output_interval=0.25)
    assert res.completed
    return res.states[[0, 4, 20, 60, -1]]  # trays filling, the front moving, steady


@pytest.mark.parametrize("n_trays", [14, 112])
def test_the_banded_newton_solve_is_the_dense_solve(rng, n_trays, random_state, random_inputs):
    """On states of a real startup (dry trays below the liquid front included) and random
    states in production, for the range of gamma CVODE uses, the factorisation without row
    exchanges solves the Newton system to rounding (no pivot growth)."""
    column = _column(n_trays)
    n = 2 * column.n_stages + 2
    cases = [(y, startup_inputs(column, Operation())) for y in _startup_states(column)]
    cases += [(random_state(column, rng), random_inputs(True, rng)) for _ in range(3)]
    for y, u in cases:
        B = _band(column, y, u)
        J = _jacobian_from_band(B, n)
        for gamma in (1e-6, 1e-3, 0.05, 1.0, 30.0):
            A = np.empty_like(B)
            assert S.factorise(B, gamma, A) == 0
            r = rng.normal(size=n)
            x = np.empty(n)
            S.solve(A, r, np.empty(B.shape[0]), x)
            M = np.eye(n) - gamma * J
            # backward stable (numpy's own: ~1e-16; ours at most 1e-14 here), and so as
            # accurate as the conditioning allows (up to 3e8 for gamma = 30 in production)
            assert np.abs(M @ x - r).max() < 1e-13 * np.abs(M).max() * np.abs(x).max()
            ref = np.linalg.solve(M, r)
            assert np.max(np.abs(x - ref)) < 1e-8 * np.abs(ref).max()


def test_the_factorisation_stays_in_the_band(rng, random_state, random_inputs):
    """The LU factors of the augmented Newton matrix have no entry outside the band (so the
    cost per unknown does not grow with the trays), and factorise computes exactly them."""
    column = _column(10)
    u = random_inputs(True, rng)
    y = random_state(column, rng)
    B = _band(column, y, u)
    gamma = 0.2
    M = _dense(B).copy()
    nt = column.n_trays
    for i in range(M.shape[0]):
        if not S.is_cascade_row(i, nt):
            M[i] *= -gamma
            M[i, i] += 1.0
    for k in range(M.shape[0] - 1):  # Doolittle without row exchanges
        M[k + 1:, k] /= M[k, k]
        M[k + 1:, k + 1:] -= np.outer(M[k + 1:, k], M[k, k + 1:])
    A = np.empty_like(B)
    assert S.factorise(B, gamma, A) == 0
    A[:, S.LOWER] = 1.0 / A[:, S.LOWER]  # the diagonal holds the pivots' reciprocals
    band = _dense(np.where(np.isnan(A), 0.0, A))
    rows, cols = np.indices(M.shape)
    outside = (cols - rows > S.UPPER) | (rows - cols > S.LOWER)
    assert np.all(np.abs(M[outside]) < 1e-12 * np.abs(M).max())
    assert np.allclose(band[~outside], M[~outside], rtol=1e-10, atol=1e-12 * np.abs(M).max())


def test_a_zero_pivot_is_reported_not_divided_by():
    column = _column(3)
    B = np.zeros((S.n_augmented(2 * column.n_stages + 2), S.WIDTH))
    # all-zero Jacobian: the state rows are the identity, the first cascade row is zero
    assert S.factorise(B, 0.1, np.empty_like(B)) == 1


@pytest.mark.parametrize("n_trays", [1, 2])
def test_the_smallest_columns_integrate_like_the_reference(n_trays):
    """With one or two trays the augmented system (13 or 17 unknowns) is no wider than its
    band: CVODE with the structured solve still agrees with the scipy reference path."""
    column = _column(n_trays)
    charge = dataclasses.replace(Charge(), total=Charge().total + (n_trays - 14) * Charge().tray_holdup)
    fast = simulate_startup(column, charge, Operation(), t_end=60.0)
    ref = simulate_startup(column, charge, Operation(), t_end=60.0, integrator="scipy")
    assert fast.completed and ref.completed
    rel = np.abs(fast.states - ref.states) / np.maximum(np.abs(ref.states), 1.0)
    assert rel.max() < 2e-5


def test_cvode_solves_with_the_structured_linear_solver():
    """The solver's SUNDIALS linear solver carries batchstill's set-up and solve (its layout
    found by address on a dense solver), and CVODE calls them: a startup factorises."""
    import ctypes

    from batchstill.simulation import sundials
    from batchstill.simulation.engine import Plant

    lay = sundials._linear_solver_layout()
    assert len({lay["GetType"], lay["Setup"], lay["Solve"], lay["Free"]}) == 4
    plant = Plant(Column(), Charge())
    h = plant.integrator.solver.h
    words = (ctypes.c_uint64 * 4).from_address(int(h[sundials.H_LS]))
    assert words[0] == plant.integrator.solver.ud.ctypes.data  # its content: the user data
    ops = (ctypes.c_uint64 * (lay["Free"] + 1)).from_address(words[lay["ops_word"]])
    assert ops[lay["Setup"]] == sundials._callback_address("lsetup")
    assert ops[lay["Solve"]] == sundials._callback_address("lsolve")
    plant.advance(30.0, startup_inputs(Column(), Operation()), 1.0)
    setups = ctypes.c_long()
    ctypes.CDLL(None).CVodeGetNumLinSolvSetups(ctypes.c_void_p(int(h[sundials.H_MEM])), ctypes.byref(setups))
    assert setups.value > 10
    assert plant.integrator.solver.stats()["lin_setups"] == setups.value


def test_solver_stats_count_since_the_last_reinitialisation():
    """``Solver.stats``: CVODE's counters, consistent with each other (every step takes at least
    one Newton iteration, each a right-hand side; a factorisation at most every step), and
    reset by the next segment's re-initialisation."""
    from batchstill.simulation.engine import Plant

    plant = Plant(Column(), Charge())
    u = startup_inputs(Column(), Operation())
    plant.advance(30.0, u, 1.0)
    s = plant.integrator.solver.stats()
    assert set(s) == {"steps", "rhs_evals", "jac_evals", "lin_setups", "newton_iters", "err_test_fails",
                      "newton_conv_fails"}
    assert s["rhs_evals"] > s["newton_iters"] >= s["steps"] > 100
    assert s["steps"] >= s["lin_setups"] >= s["jac_evals"] >= 1
    assert s["err_test_fails"] + s["newton_conv_fails"] < s["steps"]
    plant.advance(30.5, u, 0.5)  # a new segment: re-initialised
    s2 = plant.integrator.solver.stats()
    assert 0 < s2["steps"] < s["steps"] / 10


@pytest.mark.parametrize("n_trays", [1, 2, 3, 14])
def test_the_linear_algebra_stays_inside_its_arrays(rng, n_trays, random_state, random_inputs):
    """Bounds-checked twins of factorise and solve (numba checks every index; the kernels do
    not) on the smallest columns, where the band's ends meet: an index past an array's end
    is an IndexError here, not memory overwritten (as a factorisation that updated a row past
    the last once did)."""
    import numba

    factorise = numba.njit(boundscheck=True)(S.factorise.py_func)
    solve = numba.njit(boundscheck=True)(S.solve.py_func)
    column = _column(n_trays)
    n = 2 * column.n_stages + 2
    for production in (False, True):
        B = _band(column, random_state(column, rng), random_inputs(production, rng))
        A = np.empty_like(B)
        assert factorise(B, 0.3, A) == 0
        assert np.array_equal(np.nan_to_num(A), np.nan_to_num(_factorised(B, 0.3)))
        x = np.empty(n)
        solve(A, rng.normal(size=n), np.empty(B.shape[0]), x)
        assert np.all(np.isfinite(x))


def _factorised(B, gamma):
    A = np.empty_like(B)
    assert S.factorise(B, gamma, A) == 0
    return A
