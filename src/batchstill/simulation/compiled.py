"""The built-in closed loop in compiled code: the fast lane of :func:`run_closed_loop`.

For the built-in runs (open loop, the paper's PI and GMC–ASE, the cascade GMC with its
observer, any of them with the scenario's level loop, noise and sensor faults), the whole
production phase runs in one compiled function: the sensors and the sensor model, the
estimator, the level loop and the controller (the same compiled steps the Python classes
call: :mod:`batchstill.estimation.kernels`, :mod:`batchstill.control.kernels`), the actuation
and the disturbances, and CVODE (:mod:`batchstill.simulation.sundials`).  The results are the
Python lane's to the last bit; a user's own controller or estimator runs in the Python lane.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba import types

from .. import _jitcache  # noqa: F401 - numba's cache keyed on every kernel module (see there)
from ..column import kernel
from ..column.layout import (I_V, N_INTERNAL_ROWS, N_INPUTS, S_D, S_R, U_D, U_D_END, U_EFF, U_MODE, U_P, U_QR,
                             U_R, U_R_END, U_T0, U_T1)
from ..control import kernels as CK
from ..estimation import kernels as EK
from ..signals import E_T, E_VALID, M_D, M_MD, M_VNT, M_XD, N_EST, N_MEAS
from ..twins import is_own
from . import sundials
from .schedule import step_value, step_values
from .sensors import _read, read_instruments

# controller kinds
CTL_OPEN, CTL_PI, CTL_GMC, CTL_CASCADE = 0, 1, 2, 3
# estimator kinds
EST_NONE, EST_ASE, EST_CASCADE = 0, 1, 2
# event codes (rows of the event table: t, code, value, fallback)
EV_INVALID, EV_VALID, EV_FALLBACK, EV_RECOVERED, EV_LEVEL_NAN, EV_REFLUX_NAN, EV_STOPPED, EV_FAILED = range(8)
N_SAMPLE_COLS = 17


@nb.njit(cache=True, error_model="numpy")
def _measure(t, y, ns, p_mix, P_true, P_sensor, x_top, T_lo, T_hi, draws, noise_t0, noise_interval, noise_active,
             faults, stuck, R, D, V, Q_told, m):
    """Fill ``m`` with the instruments' reading at ``t`` (as :class:`Sensors.read`)."""
    noise = np.zeros(4)
    if noise_active:
        k = int(math.floor((t - noise_t0) / noise_interval + 1e-9))
        for i in range(noise.shape[0]):  # loops, not slice assignments (a much shorter compile)
            noise[i] = draws[k, i]
    r = read_instruments(t, y, ns, P_true, P_sensor, noise, faults, stuck, p_mix, x_top, T_lo, T_hi)
    m[0], m[1], m[2], m[3], m[4], m[5], m[6] = t, r[0], r[1], r[2], r[4], r[5], r[6]
    m[7], m[8], m[9], m[10], m[11], m[12], m[13], m[14], m[15] = (y[ns - 1], y[0], R, D, Q_told, P_sensor, r[3],
                                                                  r[7], V)


@nb.njit(cache=True, error_model="numpy")
def _flows(t, y, u, p, ns, nt):
    out = np.empty((N_INTERNAL_ROWS, ns))
    scal = np.empty(4)
    kernel.internals(t, y, u, p, out, scal)
    return scal[S_R], scal[S_D], out[I_V, nt]


@nb.njit(cache=True, error_model="numpy")
def production_loop(h, ud, p, ns, nt, y, t_p, dt, n, t_end, t_last_solver,
                    sp_t, sp_v, heat_t, heat_v, heat0, eff_t, eff_v, eff0, pr_t, pr_v, pr0, changes,
                    told, Q_nominal, D_s, P_sensor, p_mix, x_top, T_lo, T_hi,
                    draws, noise_t0, noise_interval, noise_active, faults, stuck,
                    m0, lev_st, lev_par, level_sp,
                    ctl_kind, ctl_st, ctl_par, ctl_ceiling, open_R,
                    est_kind, est_st, est_par, est0,
                    reflux_ceiling, level_ff, ramp,
                    u0, T_rows, Y_rows, U_rows, I_rows, C_rows, S_rows, E_rows, counts, stop_info):
    """The built-in loop from t_p (the first reading ``m0``, the estimate ``est0`` after the
    estimator's start, controllers started) to ``t_end``; see the module docstring.

    Writes the plant rows (``T_rows``, ``Y_rows``, ``U_rows``), the sample rows ``S_rows``, the
    events ``E_rows`` and ``counts = [plant rows, sample rows, events, restarts]``;
    ``stop_info = [kind (0 none, 1 stop event, 2 solver failure), stop index or flag, t]``.
    Returns the final state vector.
    """
    m = m0.copy()
    est = est0.copy()
    mc = np.empty(N_MEAS)
    u = np.zeros(N_INPUTS)
    u_last = u0.copy()
    Yseg = np.empty((1, y.shape[0]))
    t_out = np.empty(1)
    info = np.zeros(3)
    n_rows, n_samp, n_ev, restarts = 0, 0, 0, 0
    have_demand = False
    dem_R, dem_D = 0.0, 0.0
    est_valid = True
    in_fallback = False
    stop_kind = 0
    t_last = t_last_solver
    for k in range(n):
        t0 = m[0]
        if k > 0:
            if est_kind == EST_ASE:
                EK.ase_update(est_st, est_par, m, est)
            elif est_kind == EST_CASCADE:
                EK.cascade_obs_update(est_st, est_par, m, est)
        if est_kind != EST_NONE:
            valid = est[E_VALID] > 0.5
            if valid != est_valid:
                est_valid = valid
                E_rows[n_ev, 0], E_rows[n_ev, 1] = t0, EV_VALID if valid else EV_INVALID
                n_ev += 1
        sp = step_value(sp_t, sp_v, np.nan, t0)
        # the level loop, then the reflux (the controller sees the new distillate demand)
        D = CK.pi_update(lev_st, lev_par, m[M_MD], np.nan, level_sp, dt)
        if not math.isfinite(D):
            fb = dem_D if have_demand else D_s
            E_rows[n_ev, 0], E_rows[n_ev, 1], E_rows[n_ev, 2], E_rows[n_ev, 3] = t0, EV_LEVEL_NAN, D, fb
            n_ev += 1
            D = fb
        if ctl_kind == CTL_OPEN:
            R = open_R
        else:
            for i in range(N_MEAS):
                mc[i] = m[i]
            mc[M_D] = D
            before = ctl_st[CK.PI_FALLBACKS] if ctl_kind == CTL_PI else (
                ctl_st[CK.GMC_FALLBACKS] if ctl_kind == CTL_GMC else ctl_st[CK.CG_FALLBACKS])
            if ctl_kind == CTL_PI:
                R = CK.pi_update(ctl_st, ctl_par, mc[M_XD], mc[M_VNT] if ctl_ceiling else np.nan, sp, dt)
            elif ctl_kind == CTL_GMC:
                R = CK.gmc_update(ctl_st, ctl_par, mc, est, sp, dt)
            else:
                R = CK.cascade_update(ctl_st, ctl_par, mc, est, sp, dt)
            if not math.isfinite(R):
                fb = dem_R if have_demand else open_R
                E_rows[n_ev, 0], E_rows[n_ev, 1], E_rows[n_ev, 2], E_rows[n_ev, 3] = t0, EV_REFLUX_NAN, R, fb
                n_ev += 1
                R = fb
            after = ctl_st[CK.PI_FALLBACKS] if ctl_kind == CTL_PI else (
                ctl_st[CK.GMC_FALLBACKS] if ctl_kind == CTL_GMC else ctl_st[CK.CG_FALLBACKS])
            fell_back = after > before
            if fell_back and not in_fallback:
                E_rows[n_ev, 0], E_rows[n_ev, 1], E_rows[n_ev, 2] = t0, EV_FALLBACK, R
                n_ev += 1
            elif in_fallback and not fell_back:
                E_rows[n_ev, 0], E_rows[n_ev, 1] = t0, EV_RECOVERED
                n_ev += 1
            in_fallback = fell_back
        # the actuator layer (Simulator.step)
        V = m[M_VNT]
        if reflux_ceiling and R > V:
            R = V
        if level_ff and math.isfinite(V):
            D = min(max(D - D_s + V - R, lev_par[CK.PP_LOW]), lev_par[CK.PP_HIGH])
        for i in range(N_MEAS):
            S_rows[n_samp, i] = m[i]
        for i in range(N_EST):
            S_rows[n_samp, N_MEAS + i] = est[i]
        S_rows[n_samp, N_MEAS + N_EST] = R
        S_rows[n_samp, N_MEAS + N_EST + 1] = D
        n_samp += 1
        # advance one sample (Simulator._advance)
        t1 = t_p + (k + 1) * dt
        if abs(t1 - t_end) < 1e-9:
            t1 = t_end
        ramped = ramp and have_demand
        sR, sD = (dem_R, dem_D) if ramped else (R, D)
        have_demand, dem_R, dem_D = True, R, D
        lo = np.searchsorted(changes, t0 - 1e-9)  # O(log n), as Simulator._advance
        hi = np.searchsorted(changes, t1)
        jump_at_t0 = lo < changes.shape[0] and abs(changes[lo] - t0) < 1e-9
        t = t0
        continuous = ramped and not jump_at_t0
        n_seg = 1
        for j in range(lo, hi):
            if changes[j] > t0:
                n_seg += 1
        seg_ends = np.empty(n_seg)
        i = 0
        for j in range(lo, hi):
            if changes[j] > t0:
                seg_ends[i] = changes[j]
                i += 1
        seg_ends[n_seg - 1] = t1
        for j in range(n_seg):
            tc = seg_ends[j]
            u[U_QR] = step_value(heat_t, heat_v, heat0, t)
            u[U_P] = step_value(pr_t, pr_v, pr0, t)
            u[U_EFF] = step_value(eff_t, eff_v, eff0, t)
            u[U_R], u[U_D], u[U_R_END], u[U_D_END] = sR, sD, R, D
            u[U_T0], u[U_T1] = t0, t1
            u[U_MODE] = 1.0
            for i in range(N_INPUTS):
                ud[sundials.UD_U + i] = u[i]
            reinit = not (continuous and t_last == t)
            if reinit:
                restarts += 1
            t_out[0] = tc
            sundials.segment(h, ud, t, y, t_out, reinit, Yseg, info)
            if info[0] < 0:  # solver failure: no row for this segment
                stop_kind = 2
                stop_info[1], stop_info[2] = info[0], t
                t_last = np.nan
                break
            t_seg = tc if info[1] < 0 else info[2]
            y = Yseg[0].copy()
            T_rows[n_rows] = t_seg
            for i in range(y.shape[0]):
                Y_rows[n_rows, i] = y[i]
            for i in range(N_INPUTS):
                U_rows[n_rows, i] = u[i]
            # the row's internals, for the flow meters below and for the output table
            kernel.internals(t_seg, y, u, p, I_rows[n_rows], C_rows[n_rows])
            n_rows += 1
            if info[1] >= 0:
                stop_kind = 1
                stop_info[1], stop_info[2] = info[1], t_seg
                t_last = np.nan
                break
            t_last = t_seg
            t, continuous = tc, False
        t_now = T_rows[n_rows - 1] if n_rows > 0 else t0
        if stop_kind == 2:  # the plant stays at its last recorded row (time, state and inputs)
            t_now = stop_info[2]
            if n_rows > 0:
                for i in range(N_INPUTS):
                    u_last[i] = U_rows[n_rows - 1, i]
        else:
            for i in range(N_INPUTS):
                u_last[i] = u[i]
        if stop_kind == 2 or n_rows == 0:
            Rm, Dm, Vm = _flows(t_now, y, u_last, p, ns, nt)
        else:  # the last row's (same time, state and inputs)
            Rm, Dm, Vm = C_rows[n_rows - 1, S_R], C_rows[n_rows - 1, S_D], I_rows[n_rows - 1, I_V, nt]
        Q_told = step_value(heat_t, heat_v, heat0, t_now) if told else Q_nominal
        _measure(t_now, y, ns, p_mix, step_value(pr_t, pr_v, pr0, t_now), P_sensor, x_top, T_lo, T_hi, draws, noise_t0,
                 noise_interval, noise_active, faults, stuck, Rm, Dm, Vm, Q_told, m)
        if stop_kind != 0:
            break
    if stop_kind == 0 and est_kind != EST_NONE:
        if est_kind == EST_ASE:
            EK.ase_update(est_st, est_par, m, est)
        else:
            EK.cascade_obs_update(est_st, est_par, m, est)
        for i in range(N_EST):
            S_rows[n_samp, N_MEAS + i] = est[i]
    else:
        S_rows[n_samp, N_MEAS:N_MEAS + N_EST] = np.nan
    for i in range(N_MEAS):
        S_rows[n_samp, i] = m[i]
    S_rows[n_samp, N_MEAS + N_EST] = np.nan
    S_rows[n_samp, N_MEAS + N_EST + 1] = np.nan
    n_samp += 1
    counts[0], counts[1], counts[2], counts[3] = n_rows, n_samp, n_ev, restarts
    stop_info[0] = stop_kind
    return y, t_last


# ------------------------------------------------------------------------------------------
# the Python side: which runs the compiled lane takes, and the call
# ------------------------------------------------------------------------------------------

def _controller_kind(controller):
    from ..control.cascade import CascadeGMC
    from ..control.gmc import GMCController
    from ..control.pi import PIController

    if controller is None:
        return CTL_OPEN, np.zeros(1), np.zeros(1), False
    if is_own(controller, PIController) and controller.measured_field == "x_D" \
            and controller.ceiling_field in (None, "V_NT"):
        return CTL_PI, controller.state, controller.par, controller.ceiling_field == "V_NT"
    if is_own(controller, GMCController):
        return CTL_GMC, controller.state, controller.par, False
    if is_own(controller, CascadeGMC):
        return CTL_CASCADE, controller.state, controller.par, False
    return None


def _estimator_kind(estimator):
    from ..estimation.ase import AdaptiveStateEstimator
    from ..estimation.cascade import CascadeObserver

    if estimator is None:
        return EST_NONE, np.zeros(1), np.zeros(1)
    if is_own(estimator, AdaptiveStateEstimator):
        return EST_ASE, estimator.state, estimator.par
    if is_own(estimator, CascadeObserver):
        return EST_CASCADE, estimator.state, estimator.par
    return None


def supported(sim, controller, estimator) -> bool:
    """Whether the compiled lane runs this loop (built-in controller and estimator, CVODE, a
    level loop of the built-in kind, a fresh simulator at t_p)."""
    from ..control.pi import PIController
    from .integrators import CvodeIntegrator

    integ = sim.plant.integrator if sim.plant is not None else None
    return (sim.at_start and is_own(integ, CvodeIntegrator)
            and is_own(sim.level, PIController) and sim.level.measured_field == "m_D" and sim.level.ceiling is None
            and _controller_kind(controller) is not None and _estimator_kind(estimator) is not None)


_EVENT_KIND = {EV_INVALID: "estimate_invalid", EV_VALID: "estimate_valid", EV_FALLBACK: "fallback",
               EV_RECOVERED: "recovered", EV_LEVEL_NAN: "not_finite", EV_REFLUX_NAN: "not_finite"}


def run(sim, controller, estimator, open_loop_reflux, est0):
    """The loop of :func:`~batchstill.simulation.simulator.run_closed_loop` in compiled code:
    ``sim`` is at t_p with the estimator and the controller started (``est0`` the estimate
    the estimator started with).  Leaves ``sim``, its plant and the controller exactly as the
    Python lane would; returns the solver's error, if it failed."""
    from ..column.layout import N_INPUTS as NI
    from ..signals import estimate_array, measurement_array

    plant, st, sched = sim.plant, sim.settings, sim.schedule
    col, op = sim.column, sim.operation
    ctl_kind, ctl_st, ctl_par, ceiling = _controller_kind(controller)
    est_kind, est_st, est_par = _estimator_kind(estimator)
    integ = plant.integrator
    n = sim.n_samples
    changes = np.asarray(sim.change_times, dtype=float)
    sensors = sim.sensors
    noise = sensors.noise
    draws, noise_t0 = sensors.noise_table(st.t_end + 2 * noise.interval)
    faults, stuck = sensors.fault_table, sensors.frozen  # the loop updates the frozen readings in place
    T_lo, T_hi = sensors.temperature_ends
    # the loop's outputs: plant rows (times, states, inputs, internal flows), samples, events
    m_rows = n + len(changes) + 2
    T_rows, Y_rows = np.empty(m_rows), np.empty((m_rows, plant.y.shape[0]))
    U_rows, S_rows = np.empty((m_rows, NI)), np.empty((n + 1, N_MEAS + N_EST + 2))
    I_rows, C_rows = np.empty((m_rows, N_INTERNAL_ROWS, col.n_stages)), np.empty((m_rows, 4))
    E_rows = np.full((4 * (n + 1), 4), np.nan)
    counts, stop_info = np.zeros(4, dtype=np.int64), np.zeros(3)
    t_last = integ.continues_from if integ.continues_from is not None else np.nan
    sp, heat, eff, pr = sim.step_signals
    e0 = estimate_array(est0) if est_kind != EST_NONE else np.full(N_EST, np.nan)
    lev = sim.level
    _, t_last = production_loop(
        integ.solver.h, integ.solver.ud, plant.params, col.n_stages, col.n_trays, plant.y.copy(), sim.t_p, st.dt, n,
        st.t_end, t_last, sp.times, sp.values, heat.times, heat.values, heat.default, eff.times, eff.values,
        eff.default, pr.times, pr.values, pr.default, changes,
        bool(sched.heat_input_told), float(op.heat_input), float(op.distillate_flow), float(col.pressure),
        sensors.packed, float(sensors.model.x_top), float(T_lo), float(T_hi), draws, noise_t0,
        float(noise.interval), bool(noise.active), faults, stuck, measurement_array(sim.measurement), lev.state,
        lev.par, float(sim.level_setpoint),
        ctl_kind, ctl_st, ctl_par, bool(ceiling), float(open_loop_reflux if open_loop_reflux is not None else 0.0),
        est_kind, est_st, est_par, e0, bool(st.reflux_ceiling), bool(st.level_feedforward), st.actuation == "ramp",
        np.array(plant.inputs, dtype=float), T_rows, Y_rows, U_rows, I_rows, C_rows, S_rows, E_rows, counts,
        stop_info)
    n_rows, n_samp, n_ev, restarts = (int(c) for c in counts)
    integ.restarts += restarts
    if n_rows:  # the plant's record, as the Python lane leaves it
        plant.append_record(T_rows[:n_rows].copy(), Y_rows[:n_rows].copy(), U_rows[:n_rows].copy(),
                            (I_rows[:n_rows].copy(), C_rows[:n_rows].copy()))
    _take_events(sim, getattr(controller, "name", "controller"), E_rows[:n_ev])
    error = _take_end(sim, stop_info, t_last)
    _take_samples(sim, S_rows[:n_samp], est_kind != EST_NONE, sp)
    return error


def _take_events(sim, name: str, rows) -> None:
    """The loop's event rows ``(t, code, value, fallback)`` as the simulator's events, worded as
    the Python lane words them (``name``: the controller's)."""
    from .events import loop_event

    for t, code, value, fb in rows:
        code = int(code)
        who = {EV_INVALID: "estimator", EV_VALID: "estimator", EV_LEVEL_NAN: "level controller",
               EV_REFLUX_NAN: "reflux controller"}.get(code, name)
        sim.events.append(loop_event(float(t), _EVENT_KIND[code], who, float(value), float(fb)))


def _take_end(sim, stop_info, t_last):
    """How the loop ended (``stop_info``: none, a stop event, a solver failure) recorded on the
    simulator, its plant and integrator; the solver's error, if it failed."""
    from .events import Event, RunStatus
    from .integrators import STOP_REASONS, IntegrationError

    plant, integ = sim.plant, sim.plant.integrator
    stop_kind = int(stop_info[0])
    if stop_kind == 1:
        plant.stop_time = plant.t
        plant.stop_reason = STOP_REASONS[int(stop_info[1])]
        sim.message, sim.status = f"batch stopped at t = {plant.t:.3f} min: {plant.stop_reason}", RunStatus.STOPPED
        sim.events.append(Event(plant.t, "stopped", "plant", sim.message))
        integ.carried_on_to(None)
        return None
    if stop_kind == 2:
        from .sundials import flag_message

        tl = float(stop_info[2])
        msg = f"CVODE failed after t = {tl:.4f} min: {flag_message(int(stop_info[1]))}"
        plant.stop_time, plant.stop_reason = tl, msg
        sim.message, sim.status = msg, RunStatus.FAILED
        sim.events.append(Event(tl, "failed", "solver", msg))
        integ.carried_on_to(None)
        return IntegrationError(msg, tl, plant.y.copy())
    integ.carried_on_to(float(t_last))
    return None


def _take_samples(sim, S, have_estimate: bool, setpoint) -> None:
    """The loop's sample rows ``S`` as the simulator's records (made when first asked for)."""
    from ..signals import Measurement, estimate_from_array

    def row(i):
        r = S[i]
        meas = Measurement(*(float(v) for v in r[:N_MEAS]))
        e = r[N_MEAS:N_MEAS + N_EST]
        est = None if not have_estimate or np.isnan(e[E_T]) else estimate_from_array(e)
        return meas, est, (float(r[N_MEAS + N_EST]), float(r[N_MEAS + N_EST + 1]))

    n = len(S)
    r = S[n - 2] if n > 1 else None
    sim.take_samples(row(n - 1), lambda: [row(i) for i in range(n - 1)],
                     None if r is None else (float(r[N_MEAS + N_EST]), float(r[N_MEAS + N_EST + 1])),
                     _samples_frame(S, have_estimate, setpoint.times, setpoint.values))


def _samples_frame(S, have_estimate: bool, sp_t, sp_v):
    """:meth:`Simulator.samples` from the compiled lane's sample rows, vectorised."""
    import pandas as pd

    from ..signals import E_KB, E_VY, E_XB, E_XD, M_T, M_T1, M_TB, M_TD, M_TNT, M_X1, M_XB, M_XNT
    from .events import SAMPLE_COLUMNS

    t = S[:, M_T]
    sp = step_values(sp_t, sp_v, np.nan, np.ascontiguousarray(t))
    e = S[:, N_MEAS:N_MEAS + N_EST]
    est = np.full((len(t), 5), np.nan)
    if have_estimate:
        present = ~np.isnan(e[:, E_T])
        est[present] = np.column_stack([e[:, E_VY], e[:, E_KB], e[:, E_XD], e[:, E_XB],
                                        (e[:, E_VALID] > 0.5).astype(float)])[present]
    data = np.column_stack([t, sp, S[:, M_XD], S[:, M_XB], S[:, M_X1], S[:, M_XNT], S[:, M_TD], S[:, M_TB],
                            S[:, M_T1], S[:, M_TNT], est, S[:, N_MEAS + N_EST], S[:, N_MEAS + N_EST + 1]])
    return pd.DataFrame(data, columns=("t_min",) + SAMPLE_COLUMNS)


def compile_plan() -> list:
    """What a first closed loop compiles besides the startup's kernels, in call order, split
    between this process and the compile helper (:mod:`batchstill.simulation.coldstart`).
    :func:`production_loop` itself compiles when it is first called, after the last
    item (``loop's callees``) has waited for the helper's share; the signatures are the ones the
    runs call with (``tests/simulation/test_coldstart.py`` checks it)."""
    from ..thermo import kernels as TK
    from .coldstart import HELPER, MAIN, Item
    from .coldstart import dispatcher_item as d

    v, m, f, i, b = types.float64[::1], types.float64[:, ::1], types.float64, types.int64, types.boolean
    helper = [
        d("ase_update", HELPER, EK.ase_update, (v, v, v, v)),
        d("cascade_obs_update", HELPER, EK.cascade_obs_update, (v, v, v, v)),
        d("gmc_update", HELPER, CK.gmc_update, (v, v, v, v, f, f)),
    ]
    return [
        d("bubble_point_1", MAIN, TK.bubble_point_1, (f, f, v)),
        d("sensor reading", MAIN, _read, (v, i, f, f, v, v, f, f, f)),
        *helper,
        d("pi_start", MAIN, CK.pi_start, (v, v, f, f, f)),
        d("pi_update", MAIN, CK.pi_update, (v, v, f, f, f, f)),
        d("ase_start", MAIN, EK.ase_start, (v, v, v, f, f, v)),
        d("gmc_start", MAIN, CK.gmc_start, (v, v, v, f, f)),
        d("cascade_update", MAIN, CK.cascade_update, (v, v, v, v, f, f)),
        d("step_value", MAIN, step_value, (v, v, f, f)),
        d("read_instruments", MAIN, read_instruments, (f, v, i, f, f, v, m, v, v, f, f, f), ("sensor reading",)),
        d("_measure", MAIN, _measure, (f, v, i, v, f, f, f, f, f, m, f, f, b, m, v, f, f, f, f, v),
          ("read_instruments",)),
        d("_flows", MAIN, _flows, (f, v, v, v, i, i)),
        Item("loop's callees", MAIN, lambda: None, lambda: False, tuple(it.name for it in helper)),
        d("cascade_obs_start", HELPER, EK.cascade_obs_start, (v, v, v, v)),
        d("cascade_start", HELPER, CK.cascade_start, (v, v, v, f, f)),
    ]
