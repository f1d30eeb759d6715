"""The bubble-point table (batchstill.thermo.tables) against the root."""

import numpy as np
import pytest

from batchstill.thermo import kernels, vle


@pytest.mark.parametrize("wilson", ["fitted", "chemsep"])
def test_the_bubble_point_table_agrees_with_the_root(wilson):
    # packed_with_table(mixture, P) carries a table of bubble points: the right-hand side reads them from
    # it, Newton elsewhere starts from it; both must give the root of the numpy reference (to
    # machine precision), at every x, and the same as the cold start within its tolerance
    from batchstill.thermo.mixture import GUESS_SIZE, N_MIX_PARAMS, ethanol_water

    mix = ethanol_water(wilson)
    P = 101325.0
    from batchstill.thermo.tables import packed_with_table

    cold, table = mix.packed(), packed_with_table(mix, P)
    assert len(table) == N_MIX_PARAMS + GUESS_SIZE and table[N_MIX_PARAMS] == P
    assert np.array_equal(table[:N_MIX_PARAMS], cold)
    x = np.concatenate([np.linspace(0.0, 1.0, 401), np.random.default_rng(3).uniform(0, 0.02, 200)])
    ref = vle.bubble_point(mix, x, P, tol=1e-14)
    # the table's interpolant is closer to the root than Newton's acceptance (4e-10 K)
    guess = np.array([kernels.bubble_guess(xi, P, table) for xi in x])
    assert np.max(np.abs(guess - ref.T)) < 5e-11
    T_tab, y_tab, K_tab = np.array([kernels.bubble_T_y(xi, P, table) for xi in x]).T
    assert np.array_equal(T_tab, guess) and np.max(np.abs(y_tab - ref.y)) < 1e-12
    assert np.max(np.abs(K_tab / ref.K1 - 1.0)) < 1e-11
    # the pure components' vapour enthalpies at the bubble temperature, read from the table
    rows = np.array([kernels.tabulated(xi, P, table) for xi in x])
    assert rows[:, 0].all() and np.array_equal(rows[:, 1], T_tab) and np.array_equal(rows[:, 2], K_tab)
    H_ref = np.array([kernels.component_vapor_enthalpies(t, cold) for t in ref.T])
    assert np.max(np.abs(rows[:, 3:] - H_ref)) < 1e-11  # kJ/mol, of ~40-50
    assert not kernels.tabulated(0.3, 90000.0, table)[0] and not kernels.tabulated(0.3, P, cold)[0]
    for p in (cold, table):
        T = np.array([kernels.bubble_T_y(xi, P, p)[0] for xi in x])
        y = np.array([kernels.bubble_T_y(xi, P, p)[1] for xi in x])
        T1 = np.array([kernels.bubble_point_1(xi, P, p)[0] for xi in x])
        assert np.max(np.abs(T - ref.T)) < 1e-9 and np.max(np.abs(T1 - ref.T)) < 1e-9
        assert np.max(np.abs(y - ref.y)) < 1e-11
    # at another pressure the table is not used: the same bits as without it
    for xi in (0.01, 0.3, 0.8):
        assert kernels.bubble_T_y(xi, 90000.0, table) == kernels.bubble_T_y(xi, 90000.0, cold)
