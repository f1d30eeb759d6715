"""The built-in closed loop in compiled code: the fast lane of :func:`run_closed_loop`.

For the built-in runs (open loop, the paper's PI and GMC–ASE, the cascade GMC with its
observer, any of them with the scenario's level loop, noise and sensor faults), the whole
production phase runs in one compiled function that loops over the per-sample steps both
lanes share (:mod:`batchstill.simulation.steps`: events, held demands, the basic layer, the
sample's interval and its pieces, the ramp) with the built-in estimator and controller
between them (the same compiled laws the Python classes call:
:mod:`batchstill.estimation.kernels`, :mod:`batchstill.control.kernels`), the sensor model
(:func:`batchstill.simulation.sensors.read_instruments`), the schedule's look-up
(:func:`batchstill.simulation.schedule.step_value`) and CVODE
(:mod:`batchstill.simulation.sundials`).  The results are the Python lane's to the last bit;
a user's own controller or estimator runs in the Python lane, between the same steps.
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
from . import steps as ST
from .events import EV_LEVEL_NAN, EV_REFLUX_NAN, EVENT_KIND
from .schedule import step_value, step_values
from .sensors import _read, read_instruments

# controller kinds
CTL_OPEN, CTL_PI, CTL_GMC, CTL_CASCADE = 0, 1, 2, 3
# estimator kinds
EST_NONE, EST_ASE, EST_CASCADE = 0, 1, 2
N_SAMPLE_COLS = 17


# the loop's parameters (``lp``), sensors (``sens``) and step signals (rows of ``sig_t``)
(LP_TP, LP_DT, LP_N, LP_TEND, LP_TOLD, LP_QNOM, LP_DS, LP_LEVEL_SP, LP_OPEN_R, LP_CEILING, LP_LEVEL_FF, LP_RAMP,
 LP_CTL_CEILING) = range(13)
SE_P, SE_XTOP, SE_TLO, SE_THI, SE_NOISE_T0, SE_NOISE_DT, SE_NOISE_ON = range(7)
SIG_SP, SIG_HEAT, SIG_EFF, SIG_P = range(4)


@nb.njit(cache=True, error_model="numpy")
def _measure(t, y, ns, p_mix, P_true, sens, draws, faults, stuck, R, D, V, Q_told, m):
    """Fill ``m`` with the instruments' reading at ``t`` (as :class:`Sensors.read`)."""
    noise = np.zeros(5)
    if sens[SE_NOISE_ON] > 0.5:
        k = ST.noise_row(t, sens[SE_NOISE_T0], sens[SE_NOISE_DT])
        for i in range(noise.shape[0]):  # loops, not slice assignments (a much shorter compile)
            noise[i] = draws[k, i]
    P_sensor = sens[SE_P]
    r = read_instruments(t, y, ns, P_true, P_sensor, noise, faults, stuck, p_mix, sens[SE_XTOP], sens[SE_TLO],
                         sens[SE_THI])
    m[0], m[1], m[2], m[3], m[4], m[5], m[6] = t, r[0], r[1], r[2], r[4], r[5], r[6]
    m[7], m[8], m[9], m[10], m[11], m[12], m[13], m[14], m[15], m[16] = (y[ns - 1], y[0], R, D, Q_told, P_sensor,
                                                                         r[3], r[7], V, r[8])


@nb.njit(cache=True, error_model="numpy")
def _flows(t, y, u, p, ns, nt):
    out = np.empty((N_INTERNAL_ROWS, ns))
    scal = np.empty(4)
    kernel.internals(t, y, u, p, out, scal)
    return scal[S_R], scal[S_D], out[I_V, nt]


@nb.njit(cache=True, error_model="numpy")
def production_loop(h, ud, p, ns, nt, y, lp, t_last, sig_t, sig_v, sig_0, changes, p_mix, sens, draws, faults, stuck,
                    m0, lev_st, lev_par, ctl_kind, ctl_st, ctl_par, est_kind, est_st, est_par, est0, rec,
                    u0, T_rows, Y_rows, U_rows, I_rows, C_rows, S_rows, E_rows, counts, stop_info):
    """The built-in loop from t_p (the first reading ``m0``, the estimate ``est0`` after the
    estimator's start, controllers started) to ``t_end``: at each sample the steps of
    :mod:`batchstill.simulation.steps` over the loop record ``rec``, with the built-in
    estimator and controller between them; see the module docstring.  ``lp``: the loop's
    parameters (``LP_*``), ``sens``: the sensors' (``SE_*``), ``sig_t, sig_v, sig_0``: the
    step signals (rows ``SIG_*``: times padded with +inf, values, the value before the first).

    Writes the plant rows (``T_rows``, ``Y_rows``, ``U_rows``), the sample rows ``S_rows``, the
    events ``E_rows`` and ``counts = [plant rows, sample rows, events, restarts]``;
    ``stop_info = [kind (0 none, 1 stop event, 2 solver failure), stop index or flag, t]``.
    Returns the final state vector and the time the solver can continue from (NaN: none).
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
    stop_kind = 0
    t_p, dt, t_end, D_s = lp[LP_TP], lp[LP_DT], lp[LP_TEND], lp[LP_DS]
    for k in range(int(lp[LP_N])):
        t0 = m[0]
        if k > 0:
            if est_kind == EST_ASE:
                EK.ase_update(est_st, est_par, m, est)
            elif est_kind == EST_CASCADE:
                EK.cascade_obs_update(est_st, est_par, m, est)
        if est_kind != EST_NONE:
            code = ST.validity_event(rec, est[E_VALID] > 0.5)
            if code >= 0:
                E_rows[n_ev, 0], E_rows[n_ev, 1] = t0, code
                n_ev += 1
        sp = step_value(sig_t[SIG_SP], sig_v[SIG_SP], sig_0[SIG_SP], t0)
        # the level loop, then the reflux (the controller sees the new distillate demand)
        D = CK.pi_update(lev_st, lev_par, m[M_MD], np.nan, lp[LP_LEVEL_SP], dt)
        if not math.isfinite(D):
            fb = ST.held_distillate(rec, D_s)
            E_rows[n_ev, 0], E_rows[n_ev, 1], E_rows[n_ev, 2], E_rows[n_ev, 3] = t0, EV_LEVEL_NAN, D, fb
            n_ev += 1
            D = fb
        if ctl_kind == CTL_OPEN:
            R = lp[LP_OPEN_R]
        else:
            R, n_ev = _control(ctl_kind, ctl_st, ctl_par, lp[LP_CTL_CEILING] > 0.5, m, mc, D, est, sp, dt, rec,
                               lp[LP_OPEN_R], t0, E_rows, n_ev)
        # the basic layer (Simulator.step), the sample's record, and the plant over the sample
        R, D = ST.actuate(R, D, m[M_VNT], lp[LP_CEILING] > 0.5, lp[LP_LEVEL_FF] > 0.5, D_s, lev_par[CK.PP_LOW],
                          lev_par[CK.PP_HIGH])
        _record_sample(S_rows, n_samp, m, est, R, D)
        n_samp += 1
        t1 = ST.interval_end(t0, t_p, k, dt, dt, t_end)
        sR, sD, ramped = ST.take_demand(rec, R, D, lp[LP_RAMP] > 0.5)
        seg_ends, jump_at_t0 = ST.segment_ends(changes, t0, t1)
        y, t_last, n_rows, n_restarts, stop_kind = _advance_sample(
            h, ud, p, y, t0, t1, sR, sD, R, D, ramped and not jump_at_t0, t_last, seg_ends, sig_t, sig_v, sig_0, u,
            Yseg, t_out, info, T_rows, Y_rows, U_rows, I_rows, C_rows, n_rows, stop_info)
        restarts += n_restarts
        # the reading at the sample's end (a solver failure: at the last recorded row)
        t_now = T_rows[n_rows - 1] if n_rows > 0 else t0
        if stop_kind == 2:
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
        Q_told = step_value(sig_t[SIG_HEAT], sig_v[SIG_HEAT], sig_0[SIG_HEAT], t_now) if lp[LP_TOLD] > 0.5 \
            else lp[LP_QNOM]
        _measure(t_now, y, ns, p_mix, step_value(sig_t[SIG_P], sig_v[SIG_P], sig_0[SIG_P], t_now), sens, draws,
                 faults, stuck, Rm, Dm, Vm, Q_told, m)
        if stop_kind != 0:
            break
    # the last reading, with the estimate of it (none after a stop) and no flows applied
    if stop_kind == 0 and est_kind == EST_ASE:
        EK.ase_update(est_st, est_par, m, est)
    elif stop_kind == 0 and est_kind == EST_CASCADE:
        EK.cascade_obs_update(est_st, est_par, m, est)
    else:
        est[:] = np.nan
    _record_sample(S_rows, n_samp, m, est, np.nan, np.nan)
    n_samp += 1
    counts[0], counts[1], counts[2], counts[3] = n_rows, n_samp, n_ev, restarts
    stop_info[0] = stop_kind
    return y, t_last


@nb.njit(cache=True, error_model="numpy", inline="always")
def _record_sample(S_rows, i, m, est, R, D):
    """Row ``i`` of the samples: the reading, the estimate and the flows applied."""
    for j in range(N_MEAS):
        S_rows[i, j] = m[j]
    for j in range(N_EST):
        S_rows[i, N_MEAS + j] = est[j]
    S_rows[i, N_MEAS + N_EST] = R
    S_rows[i, N_MEAS + N_EST + 1] = D


@nb.njit(cache=True, error_model="numpy")
def _advance_sample(h, ud, p, y, t0, t1, sR, sD, R, D, continuous, t_last, seg_ends, sig_t, sig_v, sig_0, u, Yseg,
                    t_out, info, T_rows, Y_rows, U_rows, I_rows, C_rows, n_rows, stop_info):
    """The plant over one sample ``[t0, t1]`` [min] by CVODE, one segment per piece of
    ``seg_ends`` (the disturbances in force at its start; the flows ramped from ``(sR, sD)``
    to ``(R, D)`` or held), a row each; ``continuous``: the solver may go on from ``t_last``.
    Returns ``(y, t_last, rows, restarts, stop kind)`` (stop kind: 0 none, 1 a stop event, 2 a
    solver failure, with ``stop_info``)."""
    restarts, stop_kind = 0, 0
    t = t0
    for j in range(seg_ends.shape[0]):
        tc = seg_ends[j]
        u[U_QR] = step_value(sig_t[SIG_HEAT], sig_v[SIG_HEAT], sig_0[SIG_HEAT], t)
        u[U_P] = step_value(sig_t[SIG_P], sig_v[SIG_P], sig_0[SIG_P], t)
        u[U_EFF] = step_value(sig_t[SIG_EFF], sig_v[SIG_EFF], sig_0[SIG_EFF], t)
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
        # the row's internals, for the flow meters and for the output table
        kernel.internals(t_seg, y, u, p, I_rows[n_rows], C_rows[n_rows])
        n_rows += 1
        if info[1] >= 0:
            stop_kind = 1
            stop_info[1], stop_info[2] = info[1], t_seg
            t_last = np.nan
            break
        t_last = t_seg
        t, continuous = tc, False
    return y, t_last, n_rows, restarts, stop_kind


@nb.njit(cache=True, error_model="numpy")
def _control(ctl_kind, ctl_st, ctl_par, ctl_ceiling, m, mc, D, est, sp, dt, rec, open_R, t0, E_rows, n_ev):
    """The built-in controller's reflux [mol/min] at this sample (it reads the reading ``m``
    with the new distillate demand ``D``), held where it is not a number, and its fallback
    events; returns ``(R, events written)``."""
    for i in range(N_MEAS):
        mc[i] = m[i]
    mc[M_D] = D
    if ctl_kind == CTL_PI:
        fb_slot = CK.PI_FALLBACKS
    elif ctl_kind == CTL_GMC:
        fb_slot = CK.GMC_FALLBACKS
    else:
        fb_slot = CK.CG_FALLBACKS
    before = ctl_st[fb_slot]
    if ctl_kind == CTL_PI:
        R = CK.pi_update(ctl_st, ctl_par, mc[M_XD], mc[M_VNT] if ctl_ceiling else np.nan, sp, dt)
    elif ctl_kind == CTL_GMC:
        R = CK.gmc_update(ctl_st, ctl_par, mc, est, sp, dt)
    else:
        R = CK.cascade_update(ctl_st, ctl_par, mc, est, sp, dt)
    if not math.isfinite(R):
        fb = ST.held_reflux(rec, open_R)
        E_rows[n_ev, 0], E_rows[n_ev, 1], E_rows[n_ev, 2], E_rows[n_ev, 3] = t0, EV_REFLUX_NAN, R, fb
        n_ev += 1
        R = fb
    code = ST.fallback_event(rec, ctl_st[fb_slot] > before)
    if code >= 0:
        E_rows[n_ev, 0], E_rows[n_ev, 1], E_rows[n_ev, 2] = t0, code, R
        n_ev += 1
    return R, n_ev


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
    signals = sim.step_signals
    sig_t, sig_v, sig_0 = _signal_table(signals)
    e0 = estimate_array(est0) if est_kind != EST_NONE else np.full(N_EST, np.nan)
    lev = sim.level
    lp = np.zeros(13)
    lp[[LP_TP, LP_DT, LP_N, LP_TEND, LP_TOLD, LP_QNOM, LP_DS, LP_LEVEL_SP, LP_OPEN_R, LP_CEILING, LP_LEVEL_FF, LP_RAMP,
        LP_CTL_CEILING]] = (sim.t_p, st.dt, n, st.t_end, bool(sched.heat_input_told), op.heat_input,
                            op.distillate_flow, sim.level_setpoint,
                            open_loop_reflux if open_loop_reflux is not None else 0.0, bool(st.reflux_ceiling),
                            bool(st.level_feedforward), st.actuation == "ramp", bool(ceiling))
    sens = np.array([col.pressure, sensors.model.x_top, T_lo, T_hi, noise_t0, noise.interval, noise.active],
                    dtype=float)
    _, t_last = production_loop(
        integ.solver.h, integ.solver.ud, plant.params, col.n_stages, col.n_trays, plant.y.copy(), lp, t_last,
        sig_t, sig_v, sig_0, changes, sensors.packed, sens, draws, faults, stuck, measurement_array(sim.measurement),
        lev.state, lev.par, ctl_kind, ctl_st, ctl_par, est_kind, est_st, est_par, e0, sim.loop_record,
        np.array(plant.inputs, dtype=float), T_rows, Y_rows, U_rows, I_rows, C_rows, S_rows, E_rows, counts, stop_info)
    n_rows, n_samp, n_ev, restarts = (int(c) for c in counts)
    integ.restarts += restarts
    if n_rows:  # the plant's record, as the Python lane leaves it
        plant.append_record(T_rows[:n_rows].copy(), Y_rows[:n_rows].copy(), U_rows[:n_rows].copy(),
                            (I_rows[:n_rows].copy(), C_rows[:n_rows].copy()))
    _take_events(sim, getattr(controller, "name", "controller"), E_rows[:n_ev])
    error = _take_end(sim, stop_info, t_last)
    _take_samples(sim, S_rows[:n_samp], est_kind != EST_NONE, signals[0])
    return error


def _signal_table(signals):
    """The step signals (set point, heat input, efficiency, pressure: :class:`StepSignal`) as
    the compiled loop reads them: times padded with +inf, values, the values before the first."""
    width = max(1, *(len(s.times) for s in signals))
    sig_t, sig_v = np.full((4, width), np.inf), np.zeros((4, width))
    for i, s in enumerate(signals):
        sig_t[i, :len(s.times)], sig_v[i, :len(s.values)] = s.times, s.values
    return sig_t, sig_v, np.array([s.default for s in signals], dtype=float)


def _take_events(sim, name: str, rows) -> None:
    """The loop's event rows ``(t, code, value, fallback)`` as the simulator's events, worded as
    the Python lane words them (``name``: the controller's)."""
    from .events import event_source, loop_event

    for t, code, value, fb in rows:
        code = int(code)
        sim.events.append(loop_event(float(t), EVENT_KIND[code], event_source(code, name), float(value), float(fb)))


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
    sim.take_samples(row(n - 1), lambda: [row(i) for i in range(n - 1)],
                     _samples_frame(S, have_estimate, setpoint.times, setpoint.values))


def _samples_frame(S, have_estimate: bool, sp_t, sp_v):
    """:meth:`Simulator.samples` from the compiled lane's sample rows, vectorised."""
    import pandas as pd

    from ..signals import E_KB, E_VY, E_XB, E_XD, M_PM, M_T, M_T1, M_TB, M_TD, M_TNT, M_X1, M_XB, M_XNT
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
                            S[:, M_T1], S[:, M_TNT], S[:, M_PM], est, S[:, N_MEAS + N_EST], S[:, N_MEAS + N_EST + 1]])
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
        d("_measure", MAIN, _measure, (f, v, i, v, f, v, m, m, v, f, f, f, f, v),
          ("read_instruments",)),
        d("_flows", MAIN, _flows, (f, v, v, v, i, i)),
        Item("loop's callees", MAIN, lambda: None, lambda: False, tuple(it.name for it in helper)),
        d("_control", MAIN, _control, (i, v, v, b, v, v, f, v, f, f, v, f, f, m, i),
          ("pi_update", "gmc_update", "cascade_update")),
        d("cascade_obs_start", HELPER, EK.cascade_obs_start, (v, v, v, v)),
        d("cascade_start", HELPER, CK.cascade_start, (v, v, v, f, f)),
    ]
