"""Compiled laws of the built-in controllers: one source for the Python classes and the
compiled closed loop (:mod:`batchstill.simulation.compiled`), so that both give the same
numbers.

Every controller keeps its state in a float vector ``st`` and its constants in ``par``; it reads
a measurement vector (positions ``M_*`` of :mod:`batchstill.signals`) and, for the model-based
ones, an estimate vector (positions ``E_*``).
"""

from __future__ import annotations

import math

import numba as nb

from .. import _jitcache  # noqa: F401 - numba's cache keyed on every kernel module (see there)
from ..signals import E_NOISE, E_TD, E_TT, E_VALID, E_VY, E_XD, E_XNT, M_D, M_MD, M_R, M_VNT, M_XD
from ..thermo.kernels import bubble_point_1, composition_from_vapour

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@nb.njit(**_JIT)
def accept(integral, candidate, raw, clamped, pushes_up):
    """Conditional-integration anti-windup: ``candidate`` unless ``raw`` was clipped on the side
    the error pushes to (see :class:`batchstill.control.base.ConditionalIntegrator`)."""
    saturated_high = raw > clamped and pushes_up
    saturated_low = raw < clamped and not pushes_up
    return integral if (saturated_high or saturated_low) else candidate


# -- PI (composition and level) --------------------------------------------------------------------

PI_BIAS, PI_I, PI_OUT, PI_FALLBACKS, PI_N_STATE = range(5)
# constants: |K_c|, tau_i, low, high, direction (+1/-1)
PP_GAIN, PP_TI, PP_LOW, PP_HIGH, PP_DIR, PI_N_PAR = range(6)


@nb.njit(**_JIT)
def pi_start(st, par, value, setpoint, bias):
    """Start at the measured ``value`` with output ``bias``."""
    st[PI_BIAS] = bias
    e = par[PP_DIR] * (setpoint - value)
    st[PI_I] = -e * par[PP_TI]  # bumpless: e0 + I0 / tau_i = 0
    st[PI_OUT] = min(max(bias, par[PP_LOW]), par[PP_HIGH])
    st[PI_FALLBACKS] = 0.0


@nb.njit(**_JIT)
def pi_update(st, par, value, ceiling, setpoint, dt):
    """The output for the measured ``value``; ``ceiling`` (NaN: none) is a further upper
    bound read from the measurement."""
    e = par[PP_DIR] * (setpoint - value)
    if not math.isfinite(e):  # no usable reading: hold the output, leave the integral alone
        st[PI_FALLBACKS] += 1.0
        return st[PI_OUT]
    cand = st[PI_I] + e * dt
    raw = st[PI_BIAS] + par[PP_GAIN] * (e + cand / par[PP_TI])
    out = min(max(raw, par[PP_LOW]), par[PP_HIGH])
    if math.isfinite(ceiling) and out > ceiling:
        out = max(ceiling, par[PP_LOW])
    st[PI_I] = accept(st[PI_I], cand, raw, out, e > 0)
    st[PI_OUT] = out
    return out


# -- the paper's GMC (eq. 20) ------------------------------------------------------------------------

GMC_I, GMC_OUT, GMC_FALLBACKS, GMC_VYMAX, GMC_N_STATE = range(5)
GP_K1, GP_K2, GP_LOW, GP_HIGH, GP_PLAUSIBLE, GMC_N_PAR = range(6)


@nb.njit(**_JIT)
def gmc_start(st, par, m, setpoint, bias):
    st[GMC_I] = 0.0
    st[GMC_OUT] = min(max(bias, par[GP_LOW]), par[GP_HIGH])
    st[GMC_FALLBACKS] = 0.0
    ref = (m[M_R] + m[M_D]) * m[M_XD]
    if not math.isfinite(ref) or ref <= 0:
        ref = (bias + (m[M_D] if math.isfinite(m[M_D]) else 0.0)) * m[M_XD]
    st[GMC_VYMAX] = par[GP_PLAUSIBLE] * ref if math.isfinite(ref) and ref > 0 else math.inf


@nb.njit(**_JIT)
def gmc_usable(st, m, est):
    return (est[E_VALID] > 0.5 and math.isfinite(est[E_VY]) and abs(est[E_VY]) <= st[GMC_VYMAX]
            and math.isfinite(m[M_XD]) and m[M_XD] > 0.0 and math.isfinite(m[M_MD]) and math.isfinite(m[M_D]))


@nb.njit(**_JIT)
def gmc_update(st, par, m, est, setpoint, dt):
    if not gmc_usable(st, m, est):
        st[GMC_FALLBACKS] += 1.0
        return st[GMC_OUT]
    e = setpoint - m[M_XD]
    cand = st[GMC_I] + e * dt
    raw = (est[E_VY] - m[M_MD] * (par[GP_K1] * e + par[GP_K2] * cand)) / m[M_XD] - m[M_D]
    out = min(max(raw, par[GP_LOW]), par[GP_HIGH])
    # a positive error lowers R in this law: saturation at the low bound is "pushed" by e > 0
    st[GMC_I] = accept(st[GMC_I], cand, raw, out, e < 0)
    st[GMC_OUT] = out
    return out


# -- the cascade GMC (cgmc_ase) -------------------------------------------------------------------------

CG_I, CG_OUT, CG_FALLBACKS, CG_TARGET, CG_SP, CG_AGE, CG_GAP, CG_STEP, CG_RATE, CG_N_STATE = range(10)
#: Set-point changes at most this far apart [min], in the same direction, make a ramp.
RAMP_GAP = 2.0
(CGP_K1, CGP_K2, CGP_K3, CGP_K1UP, CGP_MNT, CGP_DMIN, CGP_LOW, CGP_HIGH, CGP_E, CGP_P, CGP_XTOP, CGP_NREF,
 CGP_MIX) = range(13)


@nb.njit(**_JIT)
def cascade_start(st, par, m, setpoint, bias):
    st[CG_I] = 0.0
    st[CG_OUT] = min(max(bias, par[CGP_LOW]), par[CGP_HIGH])
    st[CG_FALLBACKS] = 0.0
    st[CG_TARGET] = math.nan
    st[CG_SP], st[CG_AGE], st[CG_GAP], st[CG_STEP], st[CG_RATE] = setpoint, math.inf, math.inf, 0.0, 0.0


@nb.njit(**_JIT)
def setpoint_rate(st, setpoint, dt):
    """Follow the set point over one sample of ``dt`` [min]; returns its rate [1/min].

    A set point that moves in steps at most :data:`RAMP_GAP` apart, each in the direction of
    the one before, is a ramp (a staircase, as a schedule of steps writes one): its rate is the
    last step over the time since the step before, held until the next step is overdue (1.5
    times that interval).  A single step, or steps further apart, has no rate: the error
    takes it.
    """
    st[CG_AGE] += dt
    if math.isfinite(setpoint) and setpoint != st[CG_SP]:
        step = setpoint - st[CG_SP] if math.isfinite(st[CG_SP]) else 0.0
        ramp = st[CG_AGE] <= RAMP_GAP + 1e-9 and step * st[CG_STEP] > 0.0
        st[CG_RATE] = step / st[CG_AGE] if ramp else 0.0
        st[CG_GAP], st[CG_STEP], st[CG_SP], st[CG_AGE] = st[CG_AGE], step, setpoint, 0.0
    elif st[CG_AGE] > 1.5 * st[CG_GAP] + 1e-9:
        st[CG_RATE] = 0.0
    return st[CG_RATE]


@nb.njit(**_JIT)
def cascade_usable(m, est):
    return (est[E_VALID] > 0.5 and math.isfinite(est[E_TD]) and math.isfinite(est[E_TT])
            and math.isfinite(est[E_XD]) and math.isfinite(est[E_XNT]) and math.isfinite(m[M_MD])
            and math.isfinite(m[M_VNT]) and m[M_VNT] > 0.0)


@nb.njit(**_JIT)
def cascade_update(st, par, m, est, setpoint, dt):
    rate = setpoint_rate(st, setpoint, dt)
    if not (cascade_usable(m, est) and math.isfinite(setpoint)):
        st[CG_FALLBACKS] += 1.0
        return st[CG_OUT]
    x_D, x_NT = est[E_XD], est[E_XNT]
    e = setpoint - x_D
    cand = st[CG_I] + e * dt
    K1 = par[CGP_K1] if (e <= 0 or math.isnan(par[CGP_K1UP])) else par[CGP_K1UP]
    E = par[CGP_E]
    packed = par[CGP_MIX:]
    # GMC on a moving set point asks x_D' = dx_Dsp/dt + K1 e + K2 int e
    y_target = x_D + m[M_MD] * (rate + K1 * e + par[CGP_K2] * cand) / m[M_VNT]
    target = composition_from_vapour((y_target - est[E_TD]) / E, par[CGP_P], packed, par[CGP_XTOP])
    st[CG_TARGET] = target
    y_star = bubble_point_1(min(max(x_NT, 0.0), 1.0), par[CGP_P], packed)[1]
    # under noise the inner loop slows: K3 w and a floor min_difference / w, with the weight
    # w = 1 / (1 + sigma_T / noise_ref_inner) of the top-tray thermometer's measured noise
    w = 1.0
    if math.isfinite(par[CGP_NREF]) and math.isfinite(est[E_NOISE]):
        w = 1.0 / (1.0 + est[E_NOISE] / par[CGP_NREF])
    raw = ((par[CGP_MNT] * par[CGP_K3] * w * (target - x_NT) - m[M_VNT] * (est[E_TT] - E * y_star))
           / max(x_D - x_NT, par[CGP_DMIN] / w))
    out = min(max(raw, par[CGP_LOW]), min(par[CGP_HIGH], m[M_VNT]))
    # more reflux when the distillate is lean: saturation high is "pushed" by e > 0
    st[CG_I] = accept(st[CG_I], cand, raw, out, e > 0)
    st[CG_OUT] = out
    return out
