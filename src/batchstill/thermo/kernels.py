"""Compiled (numba) thermodynamic kernels: the inner loop of the simulator.

Same equations as :mod:`batchstill.thermo.vle` (tested against it), written as scalar loops
over stages on a packed parameter vector (:meth:`batchstill.thermo.mixture.Mixture.packed`,
indices ``I*``).  Units: T [K], P [Pa], enthalpies [kJ/mol], molar volumes [m3/mol].
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .. import _jitcache  # noqa: F401 - numba's cache keyed on every kernel module (see there)
from .mixture import (GUESS_N, N_MIX_PARAMS, N_MIX_TABLE, IA1, IA2, IB1, IB2, IC1, IC2, ICP1, ICP2, IH1, IH2, IR12, IR21, ITB1,
                      ITB2, ITC1, ITC2, ITREF, IV1, IV2, IW12, IW21, T0_C)

_JIT = dict(cache=True, fastmath=False, nogil=True, error_model="numpy")

BUBBLE_TOL = 1e-12  # accept T when the Newton step is below this times T (T within ~4e-10 K)
BUBBLE_MAX_ITER = 30


@nb.njit(**_JIT)
def _ln_gammas(x, T, p):
    x1 = x
    x2 = 1.0 - x
    l12 = p[IR21] * math.exp(-p[IW12] / T)
    l21 = p[IR12] * math.exp(-p[IW21] / T)
    s1 = x1 + l12 * x2
    s2 = x2 + l21 * x1
    d = l12 / s1 - l21 / s2
    lg1 = -math.log(s1) + x2 * d
    lg2 = -math.log(s2) - x1 * d
    dd_dx = -l12 * (1.0 - l12) / (s1 * s1) + l21 * (l21 - 1.0) / (s2 * s2)
    lg1_x = -(1.0 - l12) / s1 - d + x2 * dd_dx
    lg2_x = -(l21 - 1.0) / s2 - d - x1 * dd_dx
    dl12 = l12 * p[IW12] / (T * T)
    dl21 = l21 * p[IW21] / (T * T)
    lg1_t = (-x2 / s1 + x1 * x2 / (s1 * s1)) * dl12 - (x2 * x2 / (s2 * s2)) * dl21
    lg2_t = -(x1 * x1 / (s1 * s1)) * dl12 + (-x1 / s2 + x1 * x2 / (s2 * s2)) * dl21
    return lg1, lg2, lg1_x, lg2_x, lg1_t, lg2_t


@nb.njit(**_JIT)
def bubble_point_1(x, P, p):
    """Bubble point of one liquid: ``(T, y, K1, dT_dx, dy_dx, dT_dP)``.

    ``x`` is clipped to [0, 1] (the solver's trial states stray by rounding); NaN if Newton does
    not converge in ``BUBBLE_MAX_ITER`` iterations.  Newton on ``ln(sum x_i gamma_i P_i^s) - ln P`` from the
    mole-fraction average of the pure boiling points.
    """
    return bubble_point_from(x, P, p, math.nan)


@nb.njit(**_JIT)
def bubble_point_from(x, P, p, T_start):
    """:func:`bubble_point_1` with Newton started from ``T_start`` [K] (NaN: :func:`bubble_guess`);
    a start near the root (an inversion's previous iterate) saves two or three evaluations."""
    if x < 0.0:
        x = 0.0
    elif x > 1.0:
        x = 1.0
    T = T_start if T_start > 0.0 else bubble_guess(x, P, p)
    lnP = math.log(P)
    for _ in range(BUBBLE_MAX_ITER):
        lg1, lg2, lg1_x, lg2_x, lg1_t, lg2_t = _ln_gammas(x, T, p)
        tc1 = T - T0_C + p[IC1]
        tc2 = T - T0_C + p[IC2]
        p1 = 1000.0 * math.exp(p[IA1] - p[IB1] / tc1)
        p2 = 1000.0 * math.exp(p[IA2] - p[IB2] / tc2)
        dlp1 = p[IB1] / (tc1 * tc1)
        dlp2 = p[IB2] / (tc2 * tc2)
        a1 = x * math.exp(lg1) * p1
        a2 = (1.0 - x) * math.exp(lg2) * p2
        s = a1 + a2
        gt = (a1 * (lg1_t + dlp1) + a2 * (lg2_t + dlp2)) / s
        step = (math.log(s) - lnP) / gt
        T -= step
        if abs(step) < BUBBLE_TOL * T:
            break
    else:
        T = math.nan  # no convergence: never a silent last iterate (callers see NaN)
    lg1, lg2, lg1_x, lg2_x, lg1_t, lg2_t = _ln_gammas(x, T, p)
    tc1 = T - T0_C + p[IC1]
    tc2 = T - T0_C + p[IC2]
    g1p1 = math.exp(lg1 + p[IA1] - p[IB1] / tc1) * 1000.0
    g2p2 = math.exp(lg2 + p[IA2] - p[IB2] / tc2) * 1000.0
    dlp1 = p[IB1] / (tc1 * tc1)
    dlp2 = p[IB2] / (tc2 * tc2)
    s = x * g1p1 + (1.0 - x) * g2p2
    gt = (x * g1p1 * (lg1_t + dlp1) + (1.0 - x) * g2p2 * (lg2_t + dlp2)) / s
    gx = (g1p1 * (1.0 + x * lg1_x) - g2p2 * (1.0 - (1.0 - x) * lg2_x)) / s
    dT_dx = -gx / gt
    K1 = g1p1 / s
    y = x * K1
    dy_dx = K1 * (1.0 + x * (lg1_x + (lg1_t + dlp1) * dT_dx))
    dT_dP = 1.0 / (P * gt)
    return T, y, K1, dT_dx, dy_dx, dT_dP


@nb.njit(**_JIT)
def _hermite(s, t0, d0, t1, d1):
    """The cubic Hermite piece through ``(0, t0)`` and ``(1, t1)`` with slopes ``d0``, ``d1``, at ``s``."""
    s2 = s * s
    s3 = s2 * s
    return (2.0 * s3 - 3.0 * s2 + 1.0) * t0 + (s3 - 2.0 * s2 + s) * d0 + (-2.0 * s3 + 3.0 * s2) * t1 + (s3 - s2) * d1


@nb.njit(**_JIT)
def tabulated(x, P, p):
    """``(found, T, K1, H1, H2)`` at ``x`` in [0, 1] from the bubble-point table in ``p``
    (:data:`~batchstill.thermo.mixture.GUESS_SIZE`): cubic Hermite interpolants in
    ``sqrt(x)`` of the bubble temperature [K], the light component's K-value and the pure
    components' vapour enthalpies at that temperature [kJ/mol]; ``found`` False (and zeros)
    if ``p`` has no table made at pressure ``P``."""
    if not (p.shape[0] >= N_MIX_TABLE and p[N_MIX_PARAMS] == P):
        return False, 0.0, 0.0, 0.0, 0.0
    if not (x >= 0.0):  # NaN (or negative): no table index from it (int(nan) is undefined)
        return True, math.nan, math.nan, math.nan, math.nan
    h = 1.0 / (GUESS_N - 1)
    r = math.sqrt(x) / h
    i = int(r)
    if i > GUESS_N - 2:
        i = GUESS_N - 2
    r -= i
    v = N_MIX_PARAMS + 1 + i  # block b: values at v + 2 b GUESS_N, slopes d/ds GUESS_N further
    T = _hermite(r, p[v], p[v + GUESS_N] * h, p[v + 1], p[v + 1 + GUESS_N] * h)
    v += 2 * GUESS_N
    K1 = _hermite(r, p[v], p[v + GUESS_N] * h, p[v + 1], p[v + 1 + GUESS_N] * h)
    v += 2 * GUESS_N
    H1 = _hermite(r, p[v], p[v + GUESS_N] * h, p[v + 1], p[v + 1 + GUESS_N] * h)
    v += 2 * GUESS_N
    H2 = _hermite(r, p[v], p[v + GUESS_N] * h, p[v + 1], p[v + 1 + GUESS_N] * h)
    return True, T, K1, H1, H2


@nb.njit(**_JIT)
def bubble_guess(x, P, p):
    """Starting temperature for the bubble point of ``x`` (in [0, 1]) at ``P``: the table's
    interpolant if ``p`` has a table for this pressure (within 2e-11 K of the root for
    ethanol/water), else the mole-fraction average of the pure boiling points.  Either start
    converges to the same bubble point."""
    found, T, _, _, _ = tabulated(x, P, p)
    if found:
        return T
    lnp_kpa = math.log(P / 1000.0)
    return x * (p[IB1] / (p[IA1] - lnp_kpa) - p[IC1] + T0_C) + (1.0 - x) * (
        p[IB2] / (p[IA2] - lnp_kpa) - p[IC2] + T0_C)


@nb.njit(**_JIT)
def composition_guess(T, P, p, x_top):
    """Starting ``x`` in [0, x_top] for the inversion of ``T_bubble(x, P) = T`` from the table
    in ``p`` (NaN without a table for ``P``): the cubic Hermite piece that brackets ``T``,
    solved by Newton on its parameter."""
    if not (p.shape[0] >= N_MIX_TABLE and p[N_MIX_PARAMS] == P):  # no table for this pressure
        return math.nan
    h = 1.0 / (GUESS_N - 1)
    T0 = N_MIX_PARAMS + 1
    D0 = N_MIX_PARAMS + 1 + GUESS_N
    top = int(math.sqrt(x_top) / h) + 1  # T decreases on the grid points 0..top (x up to x_top)
    if top > GUESS_N - 1:
        top = GUESS_N - 1
    lo, hi = 0, top
    if not (p[T0 + lo] >= T >= p[T0 + hi]):
        return math.nan
    while hi - lo > 1:  # p[T0 + lo] >= T >= p[T0 + hi]
        mid = (lo + hi) // 2
        if p[T0 + mid] >= T:
            lo = mid
        else:
            hi = mid
    t0, t1 = p[T0 + lo], p[T0 + hi]
    d0, d1 = p[D0 + lo] * h, p[D0 + hi] * h
    s = (t0 - T) / (t0 - t1) if t0 > t1 else 0.5
    for _ in range(8):
        s2 = s * s
        f = _hermite(s, t0, d0, t1, d1) - T
        df = (6.0 * s2 - 6.0 * s) * t0 + (3.0 * s2 - 4.0 * s + 1.0) * d0 + (6.0 * s - 6.0 * s2) * t1 \
            + (3.0 * s2 - 2.0 * s) * d1
        if not df < 0.0:
            break
        sn = s - f / df
        if sn < 0.0:
            sn = 0.0
        elif sn > 1.0:
            sn = 1.0
        done = abs(sn - s) < 1e-12
        s = sn
        if done:
            break
    x = ((lo + s) * h) ** 2
    return x if x < x_top else x_top


@nb.njit(**_JIT)
def bubble_T_y(x, P, p):
    """Lean bubble point for the right-hand side: ``(T, y, K1)`` without derivatives.

    With a table for ``P`` in ``p`` (:meth:`Mixture.packed`), its cubic Hermite interpolant in
    ``sqrt(x)`` (T within 2e-11 K, y within 2e-13 of the root for ethanol/water); otherwise
    the Newton iteration of :func:`bubble_point_1` from :func:`bubble_guess`, accepting the
    iterate whose step is below ``BUBBLE_TOL * T`` (T within ~4e-10 K) and returning the
    vapour composition computed at that iterate.
    """
    if x < 0.0:
        x = 0.0
    elif x > 1.0:
        x = 1.0
    found, T, K1, _, _ = tabulated(x, P, p)
    if found:
        return T, x * K1, K1
    T = bubble_guess(x, P, p)
    lnP = math.log(P)
    x2 = 1.0 - x
    ep1 = 0.0
    s = 1.0
    for _ in range(BUBBLE_MAX_ITER):
        inv_t = 1.0 / T
        l12 = p[IR21] * math.exp(-p[IW12] * inv_t)
        l21 = p[IR12] * math.exp(-p[IW21] * inv_t)
        s1 = x + l12 * x2
        s2 = x2 + l21 * x
        d = l12 / s1 - l21 / s2
        dl12 = l12 * p[IW12] * inv_t * inv_t
        dl21 = l21 * p[IW21] * inv_t * inv_t
        lg1_t = (-x2 / s1 + x * x2 / (s1 * s1)) * dl12 - (x2 * x2 / (s2 * s2)) * dl21
        lg2_t = -(x * x / (s1 * s1)) * dl12 + (-x / s2 + x * x2 / (s2 * s2)) * dl21
        tc1 = T - T0_C + p[IC1]
        tc2 = T - T0_C + p[IC2]
        ep1 = 1000.0 * math.exp(x2 * d - math.log(s1) + p[IA1] - p[IB1] / tc1)  # gamma1 P1s
        ep2 = 1000.0 * math.exp(-x * d - math.log(s2) + p[IA2] - p[IB2] / tc2)  # gamma2 P2s
        a1 = x * ep1
        a2 = x2 * ep2
        s = a1 + a2
        gt = (a1 * (lg1_t + p[IB1] / (tc1 * tc1)) + a2 * (lg2_t + p[IB2] / (tc2 * tc2))) / s
        step = (math.log(s) - lnP) / gt
        if abs(step) < BUBBLE_TOL * T:
            break
        T -= step
    else:
        return math.nan, math.nan, math.nan  # no convergence: the solver rejects the step
    K1 = ep1 / s
    return T, x * K1, K1


@nb.njit(**_JIT)
def bubble_points(x, P, p, T_out, y_out, K_out):
    """Bubble points of every stage (vectorised loop); fills ``T_out``, ``y_out``, ``K_out``."""
    for k in range(x.shape[0]):
        T, y, K1 = bubble_T_y(x[k], P, p)
        T_out[k] = T
        y_out[k] = y
        K_out[k] = K1


@nb.njit(**_JIT)
def bubble_points_with_derivatives(x, P, p):
    """Array version returning ``(T, y, K1, dT_dx, dy_dx, dT_dP)`` arrays."""
    n = x.shape[0]
    out = np.empty((6, n))
    for k in range(n):
        r = bubble_point_1(x[k], P, p)
        for j in range(6):
            out[j, k] = r[j]
    return out


@nb.njit(**_JIT)
def _watson(T, h, tb, tc):
    tr = (tc - T) / (tc - tb)
    if tr < 0.0:
        tr = 0.0
    return h * tr**0.38


@nb.njit(**_JIT)
def heat_of_vaporization_1(T, p, which):
    """Watson correlation for component ``which`` (0 light, 1 heavy) [kJ/mol]."""
    if which == 0:
        return _watson(T, p[IH1], p[ITB1], p[ITC1])
    return _watson(T, p[IH2], p[ITB2], p[ITC2])


@nb.njit(**_JIT)
def liquid_enthalpy_1(x, T, p):
    """``h = (x Cp1 + (1 - x) Cp2)(T - T_ref)`` [kJ/mol]."""
    return (x * p[ICP1] + (1.0 - x) * p[ICP2]) * (T - p[ITREF])


@nb.njit(**_JIT)
def component_vapor_enthalpies(T, p):
    """The pure components' vapour enthalpies ``Cp_i (T - T_ref) + dHvap_i(T)`` [kJ/mol] at ``T``."""
    dt = T - p[ITREF]
    return p[ICP1] * dt + _watson(T, p[IH1], p[ITB1], p[ITC1]), p[ICP2] * dt + _watson(T, p[IH2], p[ITB2], p[ITC2])


@nb.njit(**_JIT)
def vapor_enthalpy_1(y, T, p):
    """``H = sum y_i [Cp_i (T - T_ref) + dHvap_i(T)]`` [kJ/mol]."""
    h1, h2 = component_vapor_enthalpies(T, p)
    return y * h1 + (1.0 - y) * h2


@nb.njit(**_JIT)
def liquid_molar_volume_1(x, p):
    """Ideal-mixing liquid molar volume [m3/mol]."""
    return x * p[IV1] + (1.0 - x) * p[IV2]


@nb.njit(**_JIT)
def composition_from_temperature_1(T, P, p, x_top):
    """Sensor inversion (see :func:`composition_from_temperature_ends`), computing the ends."""
    return composition_from_temperature_ends(T, P, p, x_top, bubble_point_1(0.0, P, p)[0],
                                             bubble_point_1(x_top, P, p)[0])


@nb.njit(**_JIT)
def composition_from_temperature_ends(T, P, p, x_top, T_lo, T_hi):
    """Sensor inversion on the lower branch: ``x`` in [0, x_top] with ``T_bubble(x, P) = T``.

    ``T_bubble`` decreases monotonically on [0, x_top] (``x_top`` the azeotrope, or 1 without
    one).  A temperature at or above the heavy component's boiling point gives 0; at or below
    ``T_bubble(x_top)`` gives ``x_top`` (the flat top is clamped).  Safeguarded Newton
    (bisection fallback) to ``|dT| < 1e-10`` K.  ``T_lo = T_bubble(0)`` (hottest) and
    ``T_hi = T_bubble(x_top)`` (coldest) are passed in.
    """
    if math.isnan(T):  # a missing reading has no composition
        return math.nan
    if T >= T_lo:
        return 0.0
    if T <= T_hi:
        return x_top
    a = 0.0
    b = x_top
    # initial guess from the table in p, else by linear interpolation between the ends
    x = composition_guess(T, P, p, x_top)
    if not (a <= x <= b):
        x = (T_lo - T) / (T_lo - T_hi) * x_top
    T_start = T  # the inner bubble points start from the last one, moved along its slope
    for _ in range(100):
        Tx, _, _, dT_dx, _, _ = bubble_point_from(x, P, p, T_start)
        f = Tx - T
        if abs(f) < 1e-10:
            return x
        if f > 0.0:
            a = x  # too hot: more light component needed
        else:
            b = x
        xn = x - f / dT_dx if dT_dx < 0.0 else 0.5 * (a + b)
        if not (a < xn < b):
            xn = 0.5 * (a + b)
        T_start = Tx + dT_dx * (xn - x) if math.isfinite(Tx) and math.isfinite(dT_dx) else math.nan
        x = xn
        if b - a < 1e-14:
            return x
    return x


@nb.njit(**_JIT)
def composition_from_vapour(y, P, p, x_top):
    """Liquid composition ``x`` in [0, x_top] whose equilibrium vapour is ``y``: the inverse of
    ``y*(x)`` on the branch below the azeotrope, where it increases monotonically (``y <= 0``
    gives 0, ``y >= y*(x_top)`` gives ``x_top``).  Safeguarded Newton (bisection fallback) to
    ``|dy| < 1e-12``."""
    if y <= 0.0:
        return 0.0
    y_top = bubble_point_1(x_top, P, p)[1]
    if y >= y_top:
        return x_top
    a = 0.0
    b = x_top
    x = y / y_top * x_top
    for _ in range(100):
        r = bubble_point_1(x, P, p)
        f = r[1] - y
        if abs(f) < 1e-12:
            return x
        if f < 0.0:
            a = x
        else:
            b = x
        xn = x - f / r[4] if r[4] > 0.0 else 0.5 * (a + b)
        if not (a < xn < b):
            xn = 0.5 * (a + b)
        x = xn
        if b - a < 1e-14:
            return x
    return x
