"""The closed loop's per-sample steps, compiled, over one loop record: the one definition of
what happens at a sample besides the controller, the estimator and the plant.

Both lanes of :func:`~batchstill.simulation.loop.run_closed_loop` and
:meth:`~batchstill.simulation.simulator.Simulator.step` call these functions: the compiled
lane from its loop (:func:`batchstill.simulation.compiled.production_loop`), the Python lane
and the Simulator from Python, with a user's controller or estimator called between them.

The loop record (:func:`new_record`) is a float array the Simulator owns:

==============  ===========================================================================
``L_HAVE``      1 once a demand was applied (the ramp starts from it; a held demand is it)
``L_R, L_D``    the last reflux and distillate applied [mol/min]
``L_VALID``     1 while the estimate was last reported valid
``L_FALLBACK``  1 while the controller was falling back at the last sample
==============  ===========================================================================

Each step is inlined where the compiled loop calls it (numba's ``inline="always"``: one
function to compile, not one each), and compiled on its own when Python calls it.

An event the steps decide on is returned as its code (:data:`~batchstill.simulation.events`
``EV_*``), -1 for none.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .. import _jitcache  # noqa: F401 - numba's cache keyed on every kernel module (see there)
from .events import EV_FALLBACK, EV_INVALID, EV_RECOVERED, EV_VALID

L_HAVE, L_R, L_D, L_VALID, L_FALLBACK = range(5)
N_LOOP = 5


def new_record() -> np.ndarray:
    """The loop record of a batch at t_p: no demand applied yet, the estimate valid, no
    fallback."""
    rec = np.zeros(N_LOOP)
    rec[L_VALID] = 1.0
    return rec


@nb.njit(cache=True, error_model="numpy", inline="always")
def validity_event(rec, valid):
    """The event of the estimate's validity ``valid`` at this sample (a change of it), or -1."""
    if valid == (rec[L_VALID] > 0.5):
        return -1
    rec[L_VALID] = 1.0 if valid else 0.0
    return EV_VALID if valid else EV_INVALID


@nb.njit(cache=True, error_model="numpy", inline="always")
def fallback_event(rec, fell_back):
    """The event of the controller falling back (``fell_back``: it did at this sample) or
    recovering, or -1."""
    was = rec[L_FALLBACK] > 0.5
    rec[L_FALLBACK] = 1.0 if fell_back else 0.0
    if fell_back and not was:
        return EV_FALLBACK
    if was and not fell_back:
        return EV_RECOVERED
    return -1


@nb.njit(cache=True, error_model="numpy", inline="always")
def held_distillate(rec, D_s):
    """The distillate [mol/min] that stands in for a level demand that is not a number: the
    last applied, or the operation's ``D_s`` before the first."""
    return rec[L_D] if rec[L_HAVE] > 0.5 else D_s


@nb.njit(cache=True, error_model="numpy", inline="always")
def held_reflux(rec, open_R):
    """The reflux [mol/min] that stands in for a controller's demand that is not a number: the
    last applied, or the open-loop reflux ``open_R`` before the first."""
    return rec[L_R] if rec[L_HAVE] > 0.5 else open_R


@nb.njit(cache=True, error_model="numpy", inline="always")
def actuate(R, D, V, reflux_ceiling, level_ff, D_s, low, high):
    """The flows ``(R, D)`` [mol/min] the basic layer applies for demands ``R`` and ``D`` (the
    level loop's) with the condensate ``V`` [mol/min]: the reflux limited to the condensate
    where the drum is held (``reflux_ceiling``), the distillate with the material-balance
    feedforward ``D - D_s + V - R`` within the level loop's ``[low, high]`` (``level_ff``)."""
    if reflux_ceiling and R > V:
        R = V
    if level_ff and math.isfinite(V):
        D = min(max(D - D_s + V - R, low), high)
    return R, D


@nb.njit(cache=True, error_model="numpy", inline="always")
def interval_end(t0, t_p, k, dt, dt_grid, t_end):
    """The end [min] of the interval of ``dt`` [min] from ``t0``, sample ``k`` of a batch from
    ``t_p`` on a grid of ``dt_grid``: on the grid ``t_p + (k + 1) dt`` (no drift from repeated
    sums), and ``t_end`` within 1e-9 of it."""
    if dt == dt_grid and abs(t0 - (t_p + k * dt)) < 1e-9:
        t1 = t_p + (k + 1) * dt
    else:
        t1 = t0 + dt
    if abs(t1 - t_end) < 1e-9:
        t1 = t_end
    return t1


@nb.njit(cache=True, error_model="numpy", inline="always")
def take_demand(rec, R, D, ramp):
    """Apply the demand ``(R, D)`` [mol/min]: ``(R0, D0, ramped)``, the flows the interval starts
    from (the last demand when the actuation ramps, ``ramp``, and there is one; else ``R, D``)."""
    ramped = ramp and rec[L_HAVE] > 0.5
    R0, D0 = (rec[L_R], rec[L_D]) if ramped else (R, D)
    rec[L_HAVE], rec[L_R], rec[L_D] = 1.0, R, D
    return R0, D0, ramped


@nb.njit(cache=True, error_model="numpy", inline="always")
def segment_ends(changes, t0, t1):
    """``(ends, jump_at_t0)``: the ends of the pieces of ``[t0, t1]`` [min] the plant is advanced
    over (each input change of ``changes``, increasing, strictly inside, then ``t1``) and
    whether a change falls on ``t0`` (a jump: the solver restarts there).  O(log n)."""
    lo = np.searchsorted(changes, t0 - 1e-9)
    hi = np.searchsorted(changes, t1)
    jump_at_t0 = lo < changes.shape[0] and abs(changes[lo] - t0) < 1e-9
    n = 1
    for j in range(lo, hi):
        if changes[j] > t0:
            n += 1
    ends = np.empty(n)
    i = 0
    for j in range(lo, hi):
        if changes[j] > t0:
            ends[i] = changes[j]
            i += 1
    ends[n - 1] = t1
    return ends, jump_at_t0


@nb.njit(cache=True, error_model="numpy", inline="always")
def noise_row(t, t0, interval):
    """The row of the noise table in force at ``t`` [min] (a grid of ``interval`` from ``t0``)."""
    return int(math.floor((t - t0) / interval + 1e-9))
