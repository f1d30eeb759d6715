"""The per-sample steps both lanes of the closed loop share (batchstill.simulation.steps)."""

from __future__ import annotations

import bisect
import math

import numpy as np
import pytest

from batchstill.simulation import steps as ST
from batchstill.simulation.events import EV_FALLBACK, EV_INVALID, EV_RECOVERED, EV_VALID


def _pieces(changes, t0, t1):
    """The pieces of a sample as a plain reading of the rule: every change strictly inside
    (t0, t1) (within 1e-9 of t0 counts as at t0), then t1."""
    lo = bisect.bisect_left(changes, t0 - 1e-9)
    hi = bisect.bisect_left(changes, t1, lo)
    return [c for c in changes[lo:hi] if c > t0] + [t1], lo < len(changes) and abs(changes[lo] - t0) < 1e-9


def test_a_sample_is_cut_at_every_change_inside_it_and_a_change_at_its_start_is_a_jump():
    rng = np.random.default_rng(3)
    for _ in range(300):
        changes = np.unique(np.round(rng.uniform(140.0, 150.0, rng.integers(0, 12)), rng.integers(1, 4)))
        t0 = float(rng.choice(np.concatenate([changes, rng.uniform(139.0, 151.0, 3)])))
        t1 = t0 + float(rng.choice([0.05, 0.1, 1.0]))
        ends, jump = ST.segment_ends(changes, t0, t1)
        want, want_jump = _pieces(changes.tolist(), t0, t1)
        assert ends.tolist() == want and jump == want_jump
        assert np.all(np.diff(ends) > 0) and ends[-1] == t1 and np.all(ends > t0)


def test_a_sample_on_the_grid_ends_on_the_grid_without_drift():
    t_p, dt, t_end = 140.0, 0.05, 185.0
    t = t_p
    for k in range(900):
        t1 = ST.interval_end(t, t_p, k, dt, dt, t_end)
        assert t1 == (t_end if k == 899 else t_p + (k + 1) * dt)
        t = t1
    # off the grid (another dt, or a time not on it): t0 + dt, and t_end within 1e-9
    assert ST.interval_end(150.01, t_p, 200, dt, dt, t_end) == 150.01 + dt
    assert ST.interval_end(150.0, t_p, 200, 0.02, dt, t_end) == 150.02
    assert ST.interval_end(184.95, t_p, 899, dt, dt, 185.0 + 5e-10) == 185.0 + 5e-10


@pytest.mark.parametrize("ceiling", [False, True])
@pytest.mark.parametrize("ff", [False, True])
def test_the_basic_layer_limits_the_reflux_and_feeds_the_material_balance_forward(ceiling, ff):
    rng = np.random.default_rng(5)
    for _ in range(200):
        R, D, V = rng.uniform(0, 250), rng.uniform(0, 120), float(rng.choice([rng.uniform(0, 200), math.nan]))
        R1, D1 = ST.actuate(R, D, V, ceiling, ff, 60.0, 0.0, 225.0)
        assert R1 == (min(R, V) if ceiling and R > V else R)
        if ff and math.isfinite(V):
            assert D1 == min(max(D - 60.0 + V - R1, 0.0), 225.0) and 0.0 <= D1 <= 225.0
        else:
            assert D1 == D


def test_a_ramp_starts_from_the_last_demand_and_a_hold_from_the_new_one():
    rec = ST.new_record()
    assert ST.take_demand(rec, 50.0, 60.0, True) == (50.0, 60.0, False)  # nothing applied yet
    assert ST.take_demand(rec, 70.0, 55.0, True) == (50.0, 60.0, True)
    assert ST.take_demand(rec, 80.0, 50.0, False) == (80.0, 50.0, False)
    assert (rec[ST.L_R], rec[ST.L_D]) == (80.0, 50.0)
    assert ST.held_reflux(rec, 10.0) == 80.0 and ST.held_distillate(rec, 60.0) == 50.0
    fresh = ST.new_record()
    assert ST.held_reflux(fresh, 10.0) == 10.0 and ST.held_distillate(fresh, 60.0) == 60.0


def test_validity_and_fallback_events_mark_each_change_and_only_changes():
    rng = np.random.default_rng(11)
    rec = ST.new_record()
    seq = rng.random(500) < 0.7
    last = True
    for v in seq:
        code = ST.validity_event(rec, bool(v))
        assert code == (-1 if v == last else (EV_VALID if v else EV_INVALID))
        last = bool(v)
    last = False
    for f in rng.random(500) < 0.3:
        code = ST.fallback_event(rec, bool(f))
        assert code == (-1 if f == last else (EV_FALLBACK if f else EV_RECOVERED))
        last = bool(f)


def test_the_noise_grid_row_is_the_interval_holding_t():
    for k in range(2000):
        t = 140.0 + k * 0.1
        assert ST.noise_row(t, 140.0, 0.1) == k  # a grid point is the start of its own interval
        assert ST.noise_row(t + 0.05, 140.0, 0.1) == k
