"""Control metrics (batchstill.metrics): a bound includes total reflux, and swings are counted."""

from __future__ import annotations

import numpy as np
import pytest

from batchstill.metrics import bound_visits, reflux_swings, run_metrics


def test_total_reflux_is_a_bound_and_every_passage_between_bounds_is_a_swing():
    # the condensate is 128 mol/min, R_max 225: R at 128 is total reflux, an upper bound
    u = np.array([0.0, 60.0, 128.0, 128.0, 60.0, 0.0, 0.0, 225.0, 128.0 - 1e-3])
    v = np.full(u.size, 128.0)
    visits = bound_visits(u, v, 0.0, 225.0)
    assert visits.tolist() == [-1, 0, 1, 1, 0, -1, -1, 1, 0]
    assert reflux_swings(visits) == 3
    assert reflux_swings([0, 0, 0]) == 0 and reflux_swings([1, 0, 1, 1]) == 0
    # an unknown condensate leaves only the declared bounds
    assert bound_visits([128.0], [np.nan], 0.0, 225.0).tolist() == [0]


def _series(R, V, dt=0.05):
    n = len(R)
    t = 140.0 + dt * np.arange(n)
    return {"t_min": t, "x_3": np.full(n, 0.85), "x_D_sp": np.full(n, 0.85), "m_3": np.full(n, 900.0),
            "R_cmd": np.asarray(R, float), "V_NT": np.asarray(V, float), "Q_R": np.full(n, 5000.0),
            "receiver_mol": np.linspace(0.0, 10.0, n), "drum_limit": np.ones(n), "receiver_x": np.full(n, 0.85),
            "D": np.full(n, 60.0)}


@pytest.mark.parametrize("period", [2, 5, 11])
def test_a_relay_between_zero_and_total_reflux_is_reported_as_one(period):
    """A relay that never reaches R_max sat at 'no bound' by the old metric; now it is at a
    bound nearly all the time, with one swing per half period."""
    n = 400
    high = (np.arange(n) // period) % 2 == 1
    R = np.where(high, 128.0, 0.0)
    m = run_metrics(_series(R, np.full(n, 128.0)), drum=3, t_p=140.0, dt=0.05, reflux_bounds=(0.0, 225.0),
                    m_D_ref=900.0)
    assert m["time_at_bound_min"] == pytest.approx((n - 1) * 0.05)
    assert m["reflux_swings"] == int(np.sum(high[1:n - 1] != high[:n - 2]))
    assert m["time_at_bound_min"] >= max(m["time_at_reflux_bound_min"], m["time_at_total_reflux_min"]) - 1e-9
