"""Compiled steps of the built-in estimators: one source for the Python classes and the
compiled closed loop (:mod:`batchstill.simulation.compiled`), so that both give the same
numbers.

Every estimator keeps its state in a float vector ``st`` and its constants in ``par``; it reads
a measurement vector (positions ``M_*`` of :mod:`batchstill.signals`) and writes an estimate
vector (positions ``E_*``).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .. import _jitcache  # noqa: F401 - numba's cache keyed on every kernel module (see there)
from ..signals import (E_KB, E_NOISE, E_T, E_TD, E_TT, E_VALID, E_VY, E_XB, E_XD, E_XNT, M_D, M_MB, M_MD, M_P,
                       M_PM, M_QR, M_R, M_T, M_T1, M_TB, M_TD, M_TNT, M_VNT, M_X1, M_XB, M_XD, N_MEAS)
from ..thermo.kernels import (bubble_point_1, bubble_T_y, composition_from_temperature_ends,
                              liquid_enthalpy_1, vapor_enthalpy_1)

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@nb.njit(**_JIT)
def flow2(a11, a12, a21, a22, b1, b2, s1, s2, z1, z2, h):
    """``(ok, z1(h), z2(h))`` of ``z' = A z + b + s t`` for 2 x 2 ``A``; ok False if singular.

    ``exp(A h) = c I + s (A - tau I)`` (tau = tr A / 2, disc = tau^2 - det A) written with
    exponentials that cannot overflow for a stable ``A``; the particular solution is
    ``p(t) = c0 + c1 t`` with ``A c1 = -s`` and ``A c0 = c1 - b``.
    """
    tau = 0.5 * (a11 + a22)
    det = a11 * a22 - a12 * a21
    scale = max(abs(a11), abs(a12 * a21) ** 0.5, abs(a22), 1e-300)
    if abs(det) < 1e-12 * scale * scale:
        return False, 0.0, 0.0
    disc = tau * tau - det
    if disc > 1e-14 * scale * scale:
        d = math.sqrt(disc)
        ep, em = math.exp((tau + d) * h), math.exp((tau - d) * h)
        c, sh = 0.5 * (ep + em), 0.5 * (ep - em) / d
    elif disc < -1e-14 * scale * scale:
        w = math.sqrt(-disc)
        et = math.exp(tau * h)
        c, sh = et * math.cos(w * h), et * math.sin(w * h) / w
    else:
        et = math.exp(tau * h)
        c, sh = et, et * h
    p11, p12, p21, p22 = c + sh * (a11 - tau), sh * a12, sh * a21, c + sh * (a22 - tau)
    c11 = -(a22 * s1 - a12 * s2) / det
    c12 = -(-a21 * s1 + a11 * s2) / det
    r1, r2 = c11 - b1, c12 - b2
    c01 = (a22 * r1 - a12 * r2) / det
    c02 = (-a21 * r1 + a11 * r2) / det
    e1, e2 = z1 - c01, z2 - c02
    return True, c01 + c11 * h + p11 * e1 + p12 * e2, c02 + c12 * h + p21 * e1 + p22 * e2


@nb.njit(**_JIT)
def farza1_step(x, th, y0, y1, f0, f1, g10, g11, g20, g21, ax, at, h):
    """One step of a one-dimensional Farza observer (paper eqs. 7-9), first-order hold.

    ``x' = f theta + g1 - ax (x - y)``, ``theta' = g2 - (at / f) (x - y)`` with the data moving
    linearly from ``(y0, f0, g10, g20)`` to ``(y1, f1, g11, g21)`` over ``h`` and ``f`` and the
    gain frozen at their mean; integrated exactly.  Returns ``(ok, x, theta)``.
    """
    if f0 == 0.0 or f1 == 0.0:
        return False, x, th
    f, k2 = 0.5 * (f0 + f1), 0.5 * (at / f0 + at / f1)
    b10, b20 = g10 + ax * y0, g20 + k2 * y0
    b11, b21 = g11 + ax * y1, g21 + k2 * y1
    return flow2(-ax, f, -k2, 0.0, b10, b20, (b11 - b10) / h, (b21 - b20) / h, x, th, h)


# -- the paper's ASE -----------------------------------------------------------------------------

# state: t, x_D^, theta1^, x_B^, theta2^, fresh, previous measurement (N_MEAS)
ASE_T, ASE_XD, ASE_TH1, ASE_XB, ASE_TH2, ASE_FRESH, ASE_PREV = range(7)
ASE_N_STATE = ASE_PREV + N_MEAS
# constants: ax_top, at_top, ax_bottom, at_bottom, holdup-corrected (0/1), then the mixture
ASE_AX1, ASE_AT1, ASE_AX2, ASE_AT2, ASE_CORR, ASE_MIX = range(6)


@nb.njit(**_JIT)
def still_flows(x_B, x_1, T_B, T_1, D, Q_R, P, packed):
    """``(V_B, L_1)`` [mol/min] from the still energy balance at the heat input ``Q_R``, the
    vapour in equilibrium with the measured x_B (see :mod:`batchstill.estimation.ase`)."""
    x_B = min(max(x_B, 0.0), 1.0)
    y_B = bubble_T_y(x_B, P, packed)[1]
    h_B = liquid_enthalpy_1(x_B, T_B, packed)
    h_1 = liquid_enthalpy_1(min(max(x_1, 0.0), 1.0), T_1, packed)
    H_B = vapor_enthalpy_1(y_B, T_B, packed)
    V_B = (Q_R - D * (h_1 - h_B)) / (H_B - h_1)
    return V_B, V_B - D


@nb.njit(**_JIT)
def ase_estimate(st, est):
    xd, vy, xb, kb = st[ASE_XD], st[ASE_TH1], st[ASE_XB], st[ASE_TH2]
    ok = math.isfinite(xd) and math.isfinite(vy) and math.isfinite(xb) and math.isfinite(kb) and st[ASE_FRESH] > 0.5
    est[:] = np.nan
    est[E_T], est[E_VY], est[E_KB], est[E_XD], est[E_XB] = st[ASE_T], vy, kb, xd, xb
    est[E_VALID] = 1.0 if ok else 0.0


@nb.njit(**_JIT)
def ase_start(st, par, m, Vy0, kB0, est):
    st[ASE_T] = m[M_T]
    st[ASE_XD], st[ASE_TH1] = m[M_XD], Vy0
    st[ASE_XB], st[ASE_TH2] = m[M_XB], kB0
    st[ASE_FRESH] = 1.0
    for i in range(N_MEAS):  # a loop, not a slice assignment (a much shorter compile)
        st[ASE_PREV + i] = m[i]
    ase_estimate(st, est)


@nb.njit(**_JIT)
def ase_update(st, par, m1, est):
    """Advance the ASE from its previous measurement to ``m1``; returns 0, or -1 if ``m1`` is
    not after the previous measurement."""
    prev = st[ASE_PREV:ASE_PREV + N_MEAS]
    h = m1[M_T] - prev[M_T]
    if not h > 0:
        return -1
    st[ASE_T] = m1[M_T]
    usable = True
    for i in (M_XD, M_XB, M_X1, M_TB, M_T1, M_MD, M_MB, M_R, M_D, M_QR):
        if not math.isfinite(m1[i]):
            usable = False
    if not usable or min(m1[M_XB], min(m1[M_MB], m1[M_MD])) <= 0.0:
        st[ASE_FRESH] = 0.0  # hold the estimate, marked invalid
        ase_estimate(st, est)
        return 0
    m0 = prev.copy()
    m0[M_R], m0[M_D] = m1[M_R], m1[M_D]  # the flows metered over the interval
    packed = par[ASE_MIX:]
    V0, L0 = still_flows(m0[M_XB], m0[M_X1], m0[M_TB], m0[M_T1], m0[M_D], m0[M_QR], m0[M_P], packed)
    V1, L1 = still_flows(m1[M_XB], m1[M_X1], m1[M_TB], m1[M_T1], m1[M_D], m1[M_QR], m1[M_P], packed)
    if not (V0 > 0.0 and V1 > 0.0 and math.isfinite(L0) and math.isfinite(L1)):
        st[ASE_FRESH] = 0.0  # no boil-up: k_B is not observable; hold
        ase_estimate(st, est)
        return 0
    for i in range(N_MEAS):
        st[ASE_PREV + i] = m1[i]
    st[ASE_FRESH] = 1.0
    mdot = (m1[M_MD] - m0[M_MD]) / h if par[ASE_CORR] > 0.5 else 0.0
    ok, x, th = farza1_step(st[ASE_XD], st[ASE_TH1], m0[M_XD], m1[M_XD], 1.0 / m0[M_MD], 1.0 / m1[M_MD],
                            -(m0[M_R] + m0[M_D] + mdot) * m0[M_XD] / m0[M_MD],
                            -(m1[M_R] + m1[M_D] + mdot) * m1[M_XD] / m1[M_MD], 0.0, 0.0,
                            par[ASE_AX1], par[ASE_AT1], h)
    st[ASE_XD], st[ASE_TH1] = (x, th) if ok else (np.nan, np.nan)
    ok, x, th = farza1_step(st[ASE_XB], st[ASE_TH2], m0[M_XB], m1[M_XB],
                            -V0 * m0[M_XB] / m0[M_MB], -V1 * m1[M_XB] / m1[M_MB],
                            (L0 * (m0[M_X1] - m0[M_XB]) + V0 * m0[M_XB]) / m0[M_MB],
                            (L1 * (m1[M_X1] - m1[M_XB]) + V1 * m1[M_XB]) / m1[M_MB], 0.0, 0.0,
                            par[ASE_AX2], par[ASE_AT2], h)
    st[ASE_XB], st[ASE_TH2] = (x, th) if ok else (np.nan, np.nan)
    ase_estimate(st, est)
    return 0


# -- the cascade observer (cgmc_ase) -------------------------------------------------------------

HIST = 256  # ring buffer of recent readings (t, T_D, T_NT) for the noise estimate
(CO_T, CO_XD, CO_THD, CO_XNT, CO_THT, CO_TFD, CO_TFT, CO_VAR_D, CO_VAR_T, CO_W_D, CO_W_T, CO_FRESH,
 CO_PR, CO_PMD, CO_PV, CO_PXD, CO_PXNT, CO_GAP_D, CO_GAP_T, CO_OFF_D, CO_OFF_T, CO_LAST_D, CO_LAST_T, CO_HEAD,
 CO_COUNT, CO_HIST) = range(26)
# CO_GAP_D, CO_GAP_T: 1 while the T_D, T_NT reading is missing (its channel runs on the model);
# CO_OFF_D, CO_OFF_T: the offsets found in production (jumps, see _offset_jumps) [K];
# CO_LAST_D, CO_LAST_T: the last readings with every offset taken out [K] (NaN after a gap)
CO_N_STATE = CO_HIST + 3 * HIST
(CP_P, CP_XTOP, CP_E, CP_FILTER, CP_MNT, CP_NREF, CP_NREF_T, CP_NMEM, CP_NLAG, CP_AXD, CP_ATD, CP_AXT, CP_ATT,
 CP_HOT, CP_COLD, CP_BD, CP_BT, CP_T0D, CP_T0T, CP_V0D, CP_V0T, CP_BP, CP_JUMP, CP_MIX) = range(24)
# CP_BD, CP_BT: the offsets subtracted from T_D, T_NT [K]; CP_T0D, CP_T0T: the filtered
# temperatures at the start [K] (NaN: the first reading); CP_V0D, CP_V0T: the noise variances
# at the start [K^2]; CP_BP: the offset subtracted from the pressure reading [Pa] (see
# batchstill.estimation.calibration); CP_JUMP: the least jump of a reading taken as a new
# offset [K] (NaN: none)
#: A jump must also exceed this many standard deviations of a difference of two noisy readings.
JUMP_SIGMAS = 6.0


@nb.njit(**_JIT)
def y_star(x, P, packed):
    """Equilibrium vapour of liquid ``x`` [-]."""
    return bubble_point_1(min(max(x, 0.0), 1.0), P, packed)[1]


@nb.njit(**_JIT)
def about(x_hat, P, packed, x_top):
    """``(x, bubble point of x)``: the estimate kept below the azeotrope, where the readings
    are linearised, and its bubble point ``(T, y, K1, dT_dx, dy_dx, dT_dP)``; one evaluation a
    channel and sample, for the reading, the jump test and the filter's restart."""
    xl = min(max(x_hat, 0.0), x_top - 0.01)
    return xl, bubble_point_1(xl, P, packed)


@nb.njit(**_JIT)
def reading(T, xl, r):
    """The composition reading of temperature ``T`` linearised about the estimate ``xl`` with
    its bubble point ``r`` (:func:`about`): ``x^ + (T - T_bubble(x^)) / (dT/dx)(x^)``."""
    return xl + (T - r[0]) / r[3]


@nb.njit(**_JIT)
def compensated(T, x_hat, m, par):
    """``T`` [K] at the sensor model's pressure: the measured temperature less the shift of the
    bubble point at ``x_hat`` from that pressure to the gauge's reading (its calibrated offset
    taken out); ``T`` itself without a pressure reading."""
    P_m = m[M_PM] - par[CP_BP]
    P = par[CP_P]
    if not (math.isfinite(P_m) and P_m > 0.0) or P_m == P:
        return T
    xl = min(max(x_hat, 0.0), 1.0)
    return T - (bubble_point_1(xl, P_m, par[CP_MIX:])[0] - bubble_point_1(xl, P, par[CP_MIX:])[0])


@nb.njit(**_JIT)
def cascade_estimate(st, par, est):
    x_D, theta_d = st[CO_XD], st[CO_THD]
    x_NT, theta_t = st[CO_XNT], st[CO_THT]
    ok = (st[CO_FRESH] > 0.5 and math.isfinite(theta_d) and math.isfinite(theta_t) and math.isfinite(x_D)
          and math.isfinite(x_NT))
    est[:] = np.nan
    est[E_T] = st[CO_T]
    if ok:
        est[E_VY] = st[CO_PV] * (theta_d + par[CP_E] * y_star(x_NT, par[CP_P], par[CP_MIX:]))
    est[E_XD], est[E_XNT], est[E_TD], est[E_TT] = x_D, x_NT, theta_d, theta_t
    est[E_NOISE] = math.sqrt(st[CO_VAR_T])
    est[E_VALID] = 1.0 if ok else 0.0


@nb.njit(**_JIT)
def _offset_jumps(st, par, m, T_new, have, h, rD, rT):
    """The readings with the offsets found in production taken out (updated here).

    A thermometer that steps between two samples by more than ``jump_threshold`` (beyond the
    change the observer's model predicts over the sample) and more than :data:`JUMP_SIGMAS`
    noise standard deviations of a difference has moved, not the process: the model's drum and
    top tray follow the metered flows, a drum temperature changes by about 0.001 K in a sample
    of this column, and a pressure change is compensated before.  The step is taken as a new
    offset (an offset appearing mid-batch, or going away).  ``rD, rT``: the bubble points at the
    estimates (:func:`about`).
    """
    E = par[CP_E]
    xD, xNT = st[CO_XD], st[CO_XNT]
    ys = rT[1]
    slope = (rD[3], rT[3])
    # the model's change of each estimate over the sample, from its balance at the estimates
    dx = (h * m[M_VNT] * (st[CO_THD] + E * ys - xD) / m[M_MD],
          h * (m[M_R] * (xD - xNT) + m[M_VNT] * (st[CO_THT] - E * ys)) / par[CP_MNT])
    out = [T_new[0], T_new[1]]
    for s in range(2):
        if not have[s]:
            st[CO_LAST_D + s] = np.nan
            continue
        T = T_new[s] - st[CO_OFF_D + s]
        jump = T - st[CO_LAST_D + s] - slope[s] * dx[s]
        limit = max(par[CP_JUMP], JUMP_SIGMAS * math.sqrt(2.0 * st[CO_VAR_D + s]))
        if math.isfinite(jump) and abs(jump) > limit:
            st[CO_OFF_D + s] += jump
            T -= jump
        st[CO_LAST_D + s] = T  # the next sample compares with this reading, offsets taken out
        out[s] = T
    return out[0], out[1]


@nb.njit(**_JIT)
def _flows_usable(m):
    return (math.isfinite(m[M_MD]) and math.isfinite(m[M_R]) and math.isfinite(m[M_VNT]) and m[M_MD] > 0.0
            and m[M_VNT] > 0.0)


@nb.njit(**_JIT)
def _channel(st, i, have, y0, y1, f0, f1, g0, g1, a_x, a_th, h):
    """Advance one observer channel (its estimate at ``st[i]``, its parameter at ``st[i + 1]``)
    over ``h`` with ``x' = f theta + g``, ``f, g`` linear over the step: the Farza step with
    the readings ``y0, y1`` where the reading is there, else the model alone with theta held.
    Returns the composition the channel's data takes for its reading at the step's end."""
    if have:
        ok, x, th = farza1_step(st[i], st[i + 1], y0, y1, f0, f1, g0, g1, 0.0, 0.0, a_x, a_th, h)
        st[i], st[i + 1] = (x, th) if ok else (np.nan, np.nan)
        return y1
    st[i] = st[i] + 0.5 * h * (st[i + 1] * (f0 + f1) + g0 + g1)
    return st[i]


@nb.njit(**_JIT)
def _usable(m):
    return (math.isfinite(m[M_TD]) and math.isfinite(m[M_TNT]) and math.isfinite(m[M_MD]) and math.isfinite(m[M_R])
            and math.isfinite(m[M_VNT]) and m[M_MD] > 0.0 and m[M_VNT] > 0.0)


@nb.njit(**_JIT)
def _push(st, t, TD, TNT):
    """Append a reading to the ring buffer."""
    i = int((st[CO_HEAD] + st[CO_COUNT]) % HIST)
    st[CO_HIST + 3 * i], st[CO_HIST + 3 * i + 1], st[CO_HIST + 3 * i + 2] = t, TD, TNT
    if st[CO_COUNT] < HIST:
        st[CO_COUNT] += 1
    else:
        st[CO_HEAD] = (st[CO_HEAD] + 1) % HIST


@nb.njit(**_JIT)
def cascade_obs_start(st, par, m, est):
    st[:] = 0.0
    st[CO_T] = m[M_T]
    packed = par[CP_MIX:]
    P, x_top, hot, cold = par[CP_P], par[CP_XTOP], par[CP_HOT], par[CP_COLD]
    T_D, T_NT = m[M_TD] - par[CP_BD], m[M_TNT] - par[CP_BT]
    T_D = compensated(T_D, composition_from_temperature_ends(T_D, P, packed, x_top, hot, cold), m, par)
    T_NT = compensated(T_NT, composition_from_temperature_ends(T_NT, P, packed, x_top, hot, cold), m, par)
    st[CO_TFD] = T_D if math.isnan(par[CP_T0D]) else par[CP_T0D]
    st[CO_TFT] = T_NT if math.isnan(par[CP_T0T]) else par[CP_T0T]
    st[CO_VAR_D], st[CO_VAR_T] = par[CP_V0D], par[CP_V0T]
    st[CO_LAST_D], st[CO_LAST_T] = T_D, T_NT
    for s in range(2):
        st[CO_W_D + s] = 1.0 if math.isnan(par[CP_NREF]) else 1.0 / (1.0 + math.sqrt(st[CO_VAR_D + s]) / par[CP_NREF])
    x_D = composition_from_temperature_ends(st[CO_TFD], P, packed, x_top, hot, cold)
    x_NT = composition_from_temperature_ends(st[CO_TFT], P, packed, x_top, hot, cold)
    E = par[CP_E]
    # production starts from (quasi) steady total reflux: both derivatives ~ 0
    st[CO_XD], st[CO_THD] = x_D, x_D - E * y_star(x_NT, P, packed)
    st[CO_XNT], st[CO_THT] = x_NT, E * y_star(x_NT, P, packed) - m[M_R] * (x_D - x_NT) / m[M_VNT]
    st[CO_PR], st[CO_PMD], st[CO_PV], st[CO_PXD], st[CO_PXNT] = m[M_R], m[M_MD], m[M_VNT], x_D, x_NT
    _push(st, m[M_T], T_D, T_NT)
    st[CO_FRESH] = 1.0 if _usable(m) else 0.0
    cascade_estimate(st, par, est)


@nb.njit(**_JIT)
def cascade_obs_update(st, par, m, est):
    """Advance the cascade observer to measurement ``m``; returns 0, or -1 if ``m`` is not
    after the previous measurement."""
    h = m[M_T] - st[CO_T]
    if not h > 0:
        return -1
    st[CO_T] = m[M_T]
    have = (math.isfinite(m[M_TD]), math.isfinite(m[M_TNT]))
    if not (_flows_usable(m) and (have[0] or have[1])):
        st[CO_FRESH] = 0.0  # hold the estimate, marked invalid
        cascade_estimate(st, par, est)
        return 0
    t = m[M_T]
    T_new = (compensated(m[M_TD] - par[CP_BD], st[CO_XD], m, par),
             compensated(m[M_TNT] - par[CP_BT], st[CO_XNT], m, par))
    packed = par[CP_MIX:]
    P, x_top, E, m_NT = par[CP_P], par[CP_XTOP], par[CP_E], par[CP_MNT]
    xlD, rD = about(st[CO_XD], P, packed, x_top)
    xlT, rT = about(st[CO_XNT], P, packed, x_top)
    if not math.isnan(par[CP_JUMP]):
        T_new = _offset_jumps(st, par, m, T_new, have, h, rD, rT)
    for s in range(2):
        if not have[s]:
            st[CO_GAP_D + s] = 1.0
        elif st[CO_GAP_D + s] > 0.5:
            # back after a gap: the filter restarts from the estimate's temperature, not from
            # the last reading before the gap (no bump)
            st[CO_TFD + s] = rD[0] if s == 0 else rT[0]
            st[CO_GAP_D + s] = 0.0
    # second differences over a fixed time lag: drop readings older than 2 lags (keeping two)
    _push(st, t, T_new[0], T_new[1])
    lag = par[CP_NLAG]
    while st[CO_COUNT] > 2:
        j = int((st[CO_HEAD] + 1) % HIST)
        if st[CO_HIST + 3 * j] <= t - 2.0 * lag + 1e-9:
            st[CO_HEAD] = j
            st[CO_COUNT] -= 1
        else:
            break
    best, i1 = np.inf, 0
    for k in range(int(st[CO_COUNT])):
        i = int((st[CO_HEAD] + k) % HIST)
        d = abs(st[CO_HIST + 3 * i] - (t - lag))
        if d < best:
            best, i1 = d, i
    i2 = int(st[CO_HEAD])
    b = -math.expm1(-h / par[CP_NMEM])
    for s in range(2):
        d2 = T_new[s] - 2.0 * st[CO_HIST + 3 * i1 + 1 + s] + st[CO_HIST + 3 * i2 + 1 + s]
        if math.isfinite(d2):  # not across a gap in the reading
            st[CO_VAR_D + s] += b * (d2 * d2 / 6.0 - st[CO_VAR_D + s])
        st[CO_W_D + s] = 1.0 if math.isnan(par[CP_NREF]) else 1.0 / (1.0 + math.sqrt(st[CO_VAR_D + s]) / par[CP_NREF])
    for s in range(2):
        if have[s]:
            tf = par[CP_FILTER] * (1.0 - st[CO_W_D + s]) if not math.isnan(par[CP_NREF]) else par[CP_FILTER]
            st[CO_TFD + s] += (1.0 if tf <= 0.0 else -math.expm1(-h / tf)) * (T_new[s] - st[CO_TFD + s])
    # a channel without its reading takes its estimate for the reading, and runs on the model
    x_D = reading(st[CO_TFD], xlD, rD) if have[0] else st[CO_XD]
    x_NT = reading(st[CO_TFT], xlT, rT) if have[1] else st[CO_XNT]
    R0, mD0, V0, xD0, xNT0 = st[CO_PR], st[CO_PMD], st[CO_PV], st[CO_PXD], st[CO_PXNT]
    sD = st[CO_W_D]
    f0, f1 = V0 / mD0, m[M_VNT] / m[M_MD]
    ys0, ys1 = y_star(xNT0, P, packed), y_star(x_NT, P, packed)  # both channels' equilibrium terms
    g0 = V0 * (E * ys0 - xD0) / mD0
    g1 = m[M_VNT] * (E * ys1 - x_D) / m[M_MD]
    x_D = _channel(st, CO_XD, have[0], xD0, x_D, f0, f1, g0, g1, par[CP_AXD] * sD, par[CP_ATD] * sD * sD, h)
    sT = 1.0 if math.isnan(par[CP_NREF_T]) else 1.0 / (1.0 + math.sqrt(st[CO_VAR_T]) / par[CP_NREF_T])
    f0, f1 = V0 / m_NT, m[M_VNT] / m_NT
    g0 = (R0 * (xD0 - xNT0) - V0 * E * ys0) / m_NT
    g1 = (m[M_R] * (x_D - x_NT) - m[M_VNT] * E * ys1) / m_NT
    x_NT = _channel(st, CO_XNT, have[1], xNT0, x_NT, f0, f1, g0, g1, par[CP_AXT] * sT, par[CP_ATT] * sT * sT, h)
    st[CO_PR], st[CO_PMD], st[CO_PV], st[CO_PXD], st[CO_PXNT] = m[M_R], m[M_MD], m[M_VNT], x_D, x_NT
    st[CO_FRESH] = 1.0
    cascade_estimate(st, par, est)
    return 0
