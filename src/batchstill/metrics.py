"""Pure metric functions on time series (no I/O, no plotting)."""

from __future__ import annotations

import math

import numpy as np

#: Steady-state band of the startup criterion: ``|x_D - x_D(infinity)|`` <= this [-].
STEADY_STATE_BAND = 0.005


def settling_time(t, value, final, band: float, t0: float | None = None) -> float | None:
    """First time after which ``|value - final| <= band`` holds to the end [min].

    ``t0`` is where the clock starts (returned times are absolute).  ``None`` if the value is
    outside the band at the last sample.

    >>> settling_time([0, 1, 2, 3], [0.0, 0.5, 0.9, 1.0], 1.0, 0.2)
    2.0
    """
    t = np.asarray(t, dtype=float)
    v = np.asarray(value, dtype=float)
    if t0 is not None:
        keep = t >= t0
        t, v = t[keep], v[keep]
    if t.size == 0:
        return None
    outside = np.abs(v - final) > band
    if outside[-1]:
        return None
    if not outside.any():
        return float(t[0])
    return float(t[np.flatnonzero(outside)[-1] + 1])


def startup_metrics(t, x_D, x_B, *, t_p: float, x_D_inf: float, Vy_at_tp: float, kB_at_tp: float) -> dict:
    """Metrics of the total-reflux startup.

    ``steady_state_min`` is the first time after which x_D stays within
    :data:`STEADY_STATE_BAND` of its total-reflux asymptote ``x_D_inf``.
    """
    t = np.asarray(t, dtype=float)
    x_D = np.asarray(x_D, dtype=float)
    x_B = np.asarray(x_B, dtype=float)
    i = int(np.argmin(np.abs(t - t_p)))
    return {
        "t_p_min": float(t_p),
        "x_D_end": float(x_D[i]),
        "x_B_end": float(x_B[i]),
        "x_D_asymptote": float(x_D_inf),
        "steady_state_min": settling_time(t, x_D, x_D_inf, STEADY_STATE_BAND),
        "steady_state_criterion": f"first time after which |x_D - x_D_asymptote| <= {STEADY_STATE_BAND}",
        "Vy_at_tp": float(Vy_at_tp),
        "kB_at_tp": float(kB_at_tp),
    }


def _interval_errors(t, x, sp):
    """Errors at both ends of each sample interval with the set point in force on it.

    The set point is piecewise constant, changing at sample times; on ``[t_k, t_k+1]`` it is
    ``sp_k``.  Taking ``sp_(k+1)`` at the right end (a plain trapezoid on ``sp - x``) would
    smear each set-point step over one interval, an O(dt) error in ISE that is several per
    cent at dt = 0.1 min.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    sp = np.asarray(sp, dtype=float)
    return t, sp[:-1] - x[:-1], sp[:-1] - x[1:]


def ise(t, x, sp) -> float:
    """Integral of the squared error ``(sp - x)^2`` [min] (trapezoid, steps of sp respected).

    >>> round(ise([0, 1, 2], [0.0, 0.0, 0.0], [1.0, 2.0, 2.0]), 6)
    5.0

    Parameters
    ----------
    t : array_like
        Times [min].
    x, sp : array_like
        The controlled variable and its set point at those times [-].

    Returns
    -------
    float
        ISE [min].
    """
    t, a, b = _interval_errors(t, x, sp)
    return float(np.sum(0.5 * (a**2 + b**2) * np.diff(t)))


def iae(t, x, sp) -> float:
    """Integral of the absolute error ``|sp - x|`` [min] (trapezoid, steps of sp respected).

    Parameters
    ----------
    t : array_like
        Times [min].
    x, sp : array_like
        The controlled variable and its set point at those times [-].

    Returns
    -------
    float
        IAE [min].
    """
    t, a, b = _interval_errors(t, x, sp)
    return float(np.sum(0.5 * (np.abs(a) + np.abs(b)) * np.diff(t)))


def total_variation(u) -> float:
    """Sum of ``|u_k - u_(k-1)|`` over the samples [unit of u]."""
    u = np.asarray(u, dtype=float)
    u = u[np.isfinite(u)]
    return float(np.sum(np.abs(np.diff(u)))) if u.size > 1 else 0.0


def time_at_bounds(u, dt: float, low: float, high: float, tol: float = 1e-6) -> float:
    """Time [min] the sampled command ``u`` spends at either bound (each sample counts dt)."""
    u = np.asarray(u, dtype=float)
    u = u[np.isfinite(u)]
    return float(np.sum((u >= high - tol) | (u <= low + tol)) * dt)


def bound_visits(u, condensate, low: float, high: float, tol: float = 1e-6) -> np.ndarray:
    """Per sample of the command ``u``: -1 at the lower bound, +1 at the upper bound or at total
    reflux (``u`` at least the condensate ``condensate`` of the same sample), 0 in between."""
    u = np.asarray(u, dtype=float)
    v = np.asarray(condensate, dtype=float)
    top = (u >= high - tol) | (np.isfinite(v) & (u >= v - tol))
    return np.where(u <= low + tol, -1, np.where(top, 1, 0))


def reflux_swings(visits) -> int:
    """Passages from one bound to the other in :func:`bound_visits` (time between bounds in
    between, however long, still makes one swing).

    >>> reflux_swings([-1, 0, 1, 1, 0, 0, -1, 1])
    3
    """
    at = np.asarray(visits)[np.asarray(visits) != 0]
    return int(np.sum(at[1:] != at[:-1]))


def setpoint_settling(t, x, sp, band: float = STEADY_STATE_BAND) -> list[dict]:
    """Per set-point step: the time [min after the step] after which ``|x - sp|`` <= band holds
    until the next step (None if never)."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    sp = np.asarray(sp, dtype=float)
    steps = np.flatnonzero(np.isfinite(sp[1:]) & np.isfinite(sp[:-1]) & (sp[1:] != sp[:-1])) + 1
    starts = [0] + [int(i) for i in steps]
    out = []
    for j, i0 in enumerate(starts):
        i1 = starts[j + 1] if j + 1 < len(starts) else len(sp)
        ts = settling_time(t[i0:i1], x[i0:i1], sp[i0], band)
        out.append({"t_step_min": float(t[i0]), "setpoint": float(sp[i0]),
                    "settling_min": None if ts is None else ts - float(t[i0])})
    return out


def estimate_settling(t, est, true, *, t_ref: float, rel_band: float = 0.05) -> float | None:
    """Minutes after ``t_ref`` from which ``|est - true| <= rel_band |true|`` holds to the end."""
    t = np.asarray(t, dtype=float)
    e = np.asarray(est, dtype=float)
    tr = np.asarray(true, dtype=float)
    keep = (t >= t_ref - 1e-9) & np.isfinite(e)
    t, e, tr = t[keep], e[keep], tr[keep]
    if t.size == 0:
        return None
    outside = np.abs(e - tr) > rel_band * np.abs(tr)
    if outside[-1]:
        return None
    if not outside.any():
        return 0.0
    return float(t[np.flatnonzero(outside)[-1] + 1] - t_ref)


def estimator_metrics(t, Vy_hat, Vy, kB_hat, kB, *, t_p: float, change_times: list[float]) -> dict:
    """RMSE of the two estimates over production, settling (5 %) after the last change (or t_p)
    and after every change, and the largest relative error."""
    t = np.asarray(t, dtype=float)
    out = {}
    refs = [t_p] + [c for c in change_times if c > t_p]
    for name, e, tr in (("Vy", Vy_hat, Vy), ("kB", kB_hat, kB)):
        e = np.asarray(e, dtype=float)
        tr = np.asarray(tr, dtype=float)
        ok = np.isfinite(e)
        out[f"{name}_rmse"] = float(np.sqrt(np.mean((e[ok] - tr[ok]) ** 2))) if ok.any() else None
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.abs(e - tr) / np.abs(tr)  # inf where the truth is 0 (e.g. no ethanol left)
        ok &= np.isfinite(rel)
        out[f"{name}_max_rel_error"] = float(np.max(rel[ok])) if ok.any() else None
        late = ok & (t >= t_p + 1.0 - 1e-9)
        out[f"{name}_max_rel_error_after_1min"] = float(np.max(rel[late])) if late.any() else None
        out[f"{name}_settle_min"] = estimate_settling(t, e, tr, t_ref=refs[-1])
        per = []
        for j, r in enumerate(refs):
            end = refs[j + 1] if j + 1 < len(refs) else t[-1] + 1.0
            win = t < end
            per.append({"t_ref_min": r, "settle_min": estimate_settling(t[win], e[win], tr[win], t_ref=r)})
        out[f"{name}_settle_after_each"] = per
    return out


def distillate_on_spec(t, D, x, sp, band: float = STEADY_STATE_BAND) -> float:
    """Product [mol] collected while ``|x - sp| <= band`` (trapezoid on ``D`` over the samples
    whose both ends are on specification).

    >>> distillate_on_spec([0, 1, 2], [10.0, 10.0, 10.0], [0.85, 0.85, 0.80], [0.85, 0.85, 0.85])
    10.0
    """
    t, D, x, sp = (np.asarray(v, dtype=float) for v in (t, D, x, sp))
    ok = np.abs(x - sp) <= band
    both = ok[:-1] & ok[1:]
    return float(np.sum((0.5 * (D[:-1] + D[1:]) * np.diff(t))[both]))


def distillate_at_spec(t, D, x, sp, band: float = STEADY_STATE_BAND) -> float:
    """Product [mol] whose receiver meets its specification: each stretch of constant set point
    is a cut, and a cut counts whole when the average composition of what it drew, ∫D x dt /
    ∫D dt, is at least its set point less ``band`` (trapezoids on the samples).

    Unlike :func:`distillate_on_spec`, a draw is judged by the cut it goes into, not by the
    instant: product drawn while x_D sweeps through the band on its way down does not count
    when the cut it dilutes is off specification, and purity above the set point is no fault.

    >>> distillate_at_spec([0, 1, 2, 3], [10.0, 10.0, 10.0, 10.0], [0.86, 0.84, 0.84, 0.84], [0.85] * 4)
    0.0
    >>> distillate_at_spec([0, 1, 2, 3], [10.0, 10.0, 10.0, 10.0], [0.86, 0.846, 0.846, 0.846], [0.85] * 4)
    30.0
    """
    t, D, x, sp = (np.asarray(v, dtype=float) for v in (t, D, x, sp))
    if t.size < 2:
        return 0.0
    dm = 0.5 * (D[:-1] + D[1:]) * np.diff(t)
    dx = 0.5 * (D[:-1] * x[:-1] + D[1:] * x[1:]) * np.diff(t)
    total = 0.0
    cut = np.r_[0, np.cumsum(sp[1:-1] != sp[:-2])] if t.size > 2 else np.zeros(1, dtype=int)
    for k in np.unique(cut):
        m = cut == k
        amount = float(np.sum(dm[m]))
        if amount > 0.0 and np.sum(dx[m]) / amount >= sp[:-1][m][0] - band:
            total += amount
    return total


def _nan_or(reduce, a) -> float:
    """``reduce`` over the finite values of ``a``, NaN (silently) if there are none."""
    a = np.asarray(a, dtype=float)
    return float(reduce(a)) if np.isfinite(a).any() else math.nan


def run_metrics(ts, *, drum: int, t_p: float, dt: float, reflux_bounds: tuple[float, float],
                m_D_ref: float, t_assess: float | None = None) -> dict:
    """Control metrics of one production run from its time series (rows with t >= t_p).

    ``ts``: the run's time series, a table or a mapping from column name to values (what
    :meth:`~batchstill.simulation.simulator.ProductionOutcome.columns` gives).  Errors use the
    *true* distillate composition ``x_<drum>`` against ``x_D_sp``; the error metrics (``ise``,
    ``iae``, ``max_abs_error``, ``setpoint_settling``) are integrated from ``t_assess`` (default
    ``t_p``), everything else over the whole production.

    Parameters
    ----------
    ts : pandas.DataFrame or mapping
        The run's time series (or its columns by name).
    drum : int
        The drum's stage index.
    t_p : float
        Start of production [min].
    dt : float
        Control interval [min].
    reflux_bounds : tuple of float
        The reflux's bounds [mol/min].
    m_D_ref : float
        The drum's nominal holdup [mol].
    t_assess : float, optional
        Start of the error metrics [min] (default ``t_p``).

    Returns
    -------
    dict
        The metrics of ``metrics.json``'s runs (``docs/output.md``).
    """
    keep = np.asarray(ts["t_min"], dtype=float) >= t_p - 1e-9

    def col(name):
        return np.asarray(ts[name], dtype=float)[keep]

    t = col("t_min")
    x = col(f"x_{drum}")
    sp = col("x_D_sp")
    t_assess = t_p if t_assess is None else t_assess
    w = t >= t_assess - 1e-9
    tw, xw, spw = t[w], x[w], sp[w]
    m_D = col(f"m_{drum}")
    # per-sample sums (time at a bound, total variation) over the sample grid only: a disturbance
    # off the grid adds a plant row between two samples
    grid = np.abs((t - t_p) / dt - np.round((t - t_p) / dt)) < 1e-6
    cmd = col("R_cmd")[grid]
    condensate = col("V_NT")[grid]
    visits = bound_visits(cmd[:-1], condensate[:-1], *reflux_bounds)
    heat = col("Q_R")
    received = col("receiver_mol")
    return {
        "assessment_start_min": float(t_assess),
        "ise": ise(tw, xw, spw),
        "iae": iae(tw, xw, spw),
        "max_abs_error": _nan_or(np.nanmax, np.abs(spw - xw)),
        "setpoint_settling": setpoint_settling(tw, xw, spw),
        "reflux_total_variation": total_variation(cmd),
        "time_at_reflux_bound_min": time_at_bounds(cmd, dt, *reflux_bounds),
        "time_at_total_reflux_min": float(np.sum(cmd[:-1] >= condensate[:-1] - 1e-6) * dt),
        "time_at_bound_min": float(np.sum(visits != 0) * dt),
        "reflux_swings": reflux_swings(visits),
        "reflux_min": _nan_or(np.nanmin, cmd), "reflux_max": _nan_or(np.nanmax, cmd),
        "drum_holdup_range_pct": float((m_D.max() - m_D.min()) / m_D_ref * 100.0),
        "drum_at_minimum_min": float(np.sum(col("drum_limit")[grid][1:] < 1.0) * dt),
        "distillate_mol": float(received[-1] - received[0]),
        "distillate_purity": float(col("receiver_x")[-1]),
        "distillate_on_spec_mol": distillate_on_spec(t, col("D"), x, sp),
        "distillate_at_spec_mol": distillate_at_spec(t, col("D"), x, sp),
        "energy_used_kJ": float(np.sum(0.5 * (heat[:-1] + heat[1:]) * np.diff(t))),
        "x_D_end": float(x[-1]),
    }
