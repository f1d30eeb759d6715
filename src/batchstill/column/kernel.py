"""Compiled right-hand side of the rigorous batch rectifier (paper eqs. 10-17), its Jacobian
and its stop events.  The plain-numpy twin is :mod:`batchstill.column.model`.

Per stage n (0 still, 1..NT trays, NT+1 drum), with x = M/m:

* bubble point ``T_n, y*_n`` at the column pressure (Antoine + Wilson, ideal vapour);
* Murphree vapour efficiency on the trays ``y_n = y_{n-1} + E (y*_n - y_{n-1})``, the still an
  equilibrium stage ``y_0 = y*_0``;
* Francis-weir liquid flow from the tray holdup ``L_n = 60 c_w l_w h_ow^1.5 / v(x_n)``;
* vapour flows from the energy balances with negligible enthalpy accumulation
  (``m dh/dt = 0``, so ``d(m h)/dt = h dm/dt``):
  ``V_0 (H_0 - h_0) = Q_R + L_1 (h_1 - h_0)``,
  ``V_n (H_n - h_n) = V_{n-1} (H_{n-1} - h_n) + L_{n+1} (h_{n+1} - h_n)``, ``L_{NT+1} = R``
  at the drum's bubble point (total condensation, no subcooling);
* total reflux: ``R = V_NT``, ``D = 0`` (the drum holdup stays constant); production:
  ``R, D`` as demanded, limited so that the drum cannot deliver more than the condensate once
  it reaches its minimum holdup;
* the drum: ``d(m_D x_D)/dt = V_NT y_NT - (R + D) x_D`` (physical), or with the diagnostic
  ``paper_eq19`` drum ``d(m_D x_D)/dt = V_NT y_NT - (R + D) x_D + x_D dm_D/dt``, i.e. the paper's
  eq. 19 ``m_D x_D' = V_NT y_NT - (R + D) x_D``, which does not conserve ethanol.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .. import _jitcache  # noqa: F401 - numba's cache keyed on every kernel module (see there)
from ..thermo.kernels import (bubble_T_y, component_vapor_enthalpies, liquid_enthalpy_1,
                              liquid_molar_volume_1, tabulated)
from .layout import (I_H, I_H1V, I_H2V, I_HV, I_L, I_T, I_V, I_X, I_Y, I_YSTAR, N_INTERNAL_ROWS, P_AREA, P_CW,
                     P_DRUM_EQ19, P_HW, P_LW, P_MDBAND, P_MDMIN, P_NT, P_STILLDRY, P_TRAYDRY, S_D, S_DRUM_LIMIT,
                     S_KB, S_R, U_D, U_D_END, U_EFF, U_MODE, U_P, U_QR, U_R,
                     U_R_END, U_T0, U_T1)

_JIT = dict(cache=True, nogil=True, error_model="numpy")

#: Holdups below this are treated as this when forming x = M/m [mol] (dry-out ends runs earlier).
M_FLOOR = 1e-9


def _stage_properties(y, u, p, out, scal, k):
    """What stage ``k``'s own holdups fix (columns of ``out``): composition, bubble point,
    liquid enthalpy, the pure components' vapour enthalpies at the bubble temperature (rows
    ``I_H1V``, ``I_H2V``) and, on a tray, the Francis-weir liquid flow
    ``L_n = 60 c_w l_w h_ow^1.5 / v(x_n)`` (the still and the drum have no weir)."""
    nt = int(p[P_NT])
    ns = nt + 2
    m = y[k]
    if m < M_FLOOR:
        m = M_FLOOR
    x = y[ns + k] / m
    if x < 0.0:
        x = 0.0
    elif x > 1.0:
        x = 1.0
    out[I_X, k] = x
    found, T, K1, H1, H2 = tabulated(x, u[U_P], p)  # the mixture's table at this pressure
    if not found:  # another pressure: Newton, and the enthalpies at its temperature
        T, _, K1 = bubble_T_y(x, u[U_P], p)
        H1, H2 = component_vapor_enthalpies(T, p)
    out[I_T, k] = T
    out[I_YSTAR, k] = x * K1
    out[I_H, k] = liquid_enthalpy_1(x, T, p)
    out[I_H1V, k], out[I_H2V, k] = H1, H2
    if k == 0:
        scal[S_KB] = K1
        out[I_L, 0] = 0.0
    elif k <= nt:
        v = liquid_molar_volume_1(x, p)
        how = y[k] * v / p[P_AREA] - p[P_HW]
        out[I_L, k] = p[P_CW] * p[P_LW] * 60.0 * how * math.sqrt(how) / v if how > 0.0 else 0.0


stage_properties = nb.njit(**_JIT)(_stage_properties)
# internals' loop over the stages inlines it (numba's inlining, in that one place): a call
# per stage passes every array field by field and keeps the stages from overlapping in the
# processor; the price is a longer compilation of internals
_stage_properties_inlined = nb.njit(inline="always", **_JIT)(_stage_properties)


@nb.njit(**_JIT)
def demanded_flows(t, u):
    """Reflux and distillate demanded at ``t`` (linear ramp between U_T0 and U_T1, held outside)."""
    w = 0.0
    if u[U_T1] > u[U_T0]:
        w = (t - u[U_T0]) / (u[U_T1] - u[U_T0])
        if w < 0.0:
            w = 0.0
        elif w > 1.0:
            w = 1.0
    return u[U_R] + w * (u[U_R_END] - u[U_R]), u[U_D] + w * (u[U_D_END] - u[U_D])


@nb.njit(**_JIT)
def internals(t, y, u, p, out, scal):
    """Algebraic variables of the column at state ``y`` and inputs ``u``.

    Fills ``out[row, stage]`` (rows ``I_X, I_T, I_YSTAR, I_Y, I_L, I_V, I_H, I_HV, I_H1V,
    I_H2V``: x, T [K], equilibrium y*, vapour y leaving, liquid flow leaving [mol/min], vapour
    flow leaving [mol/min], liquid and vapour enthalpies, the pure components' vapour
    enthalpies at T [kJ/mol]) and ``scal`` (R, D [mol/min], k_B, drum limit factor in [0, 1]:
    1 = R and D as demanded).
    """
    for k in range(int(p[P_NT]) + 2):
        _stage_properties_inlined(y, u, p, out, scal, k)
    flows(t, y, u, p, out, scal)


@nb.njit(**_JIT)
def flows(t, y, u, p, out, scal):
    """Vapour compositions, enthalpies and flows from the stage properties already in ``out``
    (:func:`stage_properties`)."""
    nt = int(p[P_NT])
    drum = nt + 1
    eff = u[U_EFF]
    # Murphree vapour compositions (the still is an equilibrium stage) and vapour enthalpies
    # (the recursions are written so that each stage waits for the one beneath only through a
    # multiply-add: a division or a subtraction on that chain made it twice as long)
    out[I_Y, 0] = out[I_YSTAR, 0]
    keep = 1.0 - eff
    for n in range(1, nt + 1):
        out[I_Y, n] = keep * out[I_Y, n - 1] + eff * out[I_YSTAR, n]
    out[I_Y, drum] = out[I_X, drum]
    for n in range(nt + 1):  # ideal vapour: the mole-fraction average of the pure enthalpies
        yn = out[I_Y, n]
        out[I_HV, n] = yn * out[I_H1V, n] + (1.0 - yn) * out[I_H2V, n]
    out[I_HV, drum] = 0.0
    out[I_V, drum] = 0.0
    # Vapour flows upward from the energy balances
    h = out[I_H]
    Hv = out[I_HV]
    V = out[I_V]
    L = out[I_L]
    V[0] = (u[U_QR] + L[1] * (h[1] - h[0])) / (Hv[0] - h[0])
    for n in range(1, nt):
        rd = 1.0 / (Hv[n] - h[n])
        V[n] = V[n - 1] * ((Hv[n - 1] - h[n]) * rd) + L[n + 1] * (h[n + 1] - h[n]) * rd
    # top tray: the reflux enters at the drum's bubble point
    a = V[nt - 1] * (Hv[nt - 1] - h[nt]) / (Hv[nt] - h[nt])
    b = (h[drum] - h[nt]) / (Hv[nt] - h[nt])  # dV_NT/dR
    limit = 1.0
    if u[U_MODE] < 0.5:
        # total reflux: R = V_NT = a + b R
        R = a / (1.0 - b)
        D = 0.0
    else:
        R, D = demanded_flows(t, u)
        if R < 0.0:
            R = 0.0
        if D < 0.0:
            D = 0.0
        outflow = R + D
        vnt = a + b * R
        if outflow > vnt and outflow > 0.0:
            w = (y[drum] - p[P_MDMIN]) / p[P_MDBAND]
            if w < 1.0:
                if w < 0.0:
                    w = 0.0
                # scale R and D by phi so that phi (R + D) = w (R + D) + (1 - w) V_NT(phi R)
                phi = (w * outflow + (1.0 - w) * a) / (outflow - (1.0 - w) * b * R)
                if phi < 1.0:
                    limit = phi if phi > 0.0 else 0.0
                    R *= limit
                    D *= limit
    V[nt] = a + b * R
    L[drum] = R + D
    scal[S_R] = R
    scal[S_D] = D
    scal[S_DRUM_LIMIT] = limit


@nb.njit(**_JIT)
def rhs_from_internals(y, p, out, scal, dydt):
    """Material balances (paper eqs. 10, 11, 13, 14, 16, 17) and the product receiver."""
    nt = int(p[P_NT])
    ns = nt + 2
    drum = nt + 1
    x = out[I_X]
    yv = out[I_Y]
    L = out[I_L]
    V = out[I_V]
    R = scal[S_R]
    D = scal[S_D]
    # still
    dydt[0] = L[1] - V[0]
    dydt[ns] = L[1] * x[1] - V[0] * yv[0]
    # trays
    for n in range(1, nt + 1):
        if n < nt:
            lin = L[n + 1]
            xin = x[n + 1]
        else:
            lin = R
            xin = x[drum]
        dydt[n] = lin + V[n - 1] - L[n] - V[n]
        dydt[ns + n] = lin * xin + V[n - 1] * yv[n - 1] - L[n] * x[n] - V[n] * yv[n]
    # drum
    dydt[drum] = V[nt] - R - D
    dydt[ns + drum] = V[nt] * yv[nt] - (R + D) * x[drum]
    if p[P_DRUM_EQ19] > 0.5:  # the paper's eq. 19: m_D x_D' without the x_D m_D' term
        dydt[ns + drum] += x[drum] * dydt[drum]
    # receiver
    dydt[2 * ns] = D
    dydt[2 * ns + 1] = D * x[drum]


@nb.njit(**_JIT)
def rhs(t, y, u, p, dydt):
    """``dy/dt`` [mol/min] of the column at time ``t``, state ``y`` and inputs ``u``."""
    nt = int(p[P_NT])
    out = np.empty((N_INTERNAL_ROWS, nt + 2))
    scal = np.empty(4)
    internals(t, y, u, p, out, scal)
    rhs_from_internals(y, p, out, scal, dydt)


@nb.njit(**_JIT)
def jacobian(t, y, u, p, f0, J):
    """Forward-difference Jacobian ``J[i, j] = d f_i / d y_j`` around ``y`` (``f0 = f(y)``),
    dense.  CVODE uses the structured form instead (:mod:`batchstill.column.structured`); this
    one is its check and is there for users who want J itself.

    Perturbing stage k's holdups changes only stage k's properties (bubble point, enthalpies,
    weir flow), so these are computed once and only that stage's are recomputed per column; the
    cascades that follow need no power or exponential.  The receiver
    states do not feed back: their columns are zero.
    """
    n = y.shape[0]
    nt = int(p[P_NT])
    ns = nt + 2
    base = np.empty((N_INTERNAL_ROWS, ns))
    scal0 = np.empty(4)
    internals(t, y, u, p, base, scal0)
    out = np.empty((N_INTERNAL_ROWS, ns))
    scal = np.empty(4)
    yp = y.copy()
    f1 = np.empty(n)
    for j in range(n):
        for i in range(n):
            J[i, j] = 0.0
    for j in range(2 * ns):
        k = j if j < ns else j - ns
        yj = y[j]
        hj = 1.49e-8 * max(abs(yj), 1.0)
        yp[j] = yj + hj
        hj = yp[j] - yj
        for r in range(N_INTERNAL_ROWS):  # loops, not slice assignments: these compile much faster
            for c in range(ns):
                out[r, c] = base[r, c]
        for r in range(4):
            scal[r] = scal0[r]
        stage_properties(yp, u, p, out, scal, k)
        flows(t, yp, u, p, out, scal)
        rhs_from_internals(yp, p, out, scal, f1)
        for i in range(n):
            J[i, j] = (f1[i] - f0[i]) / hj
        yp[j] = yj


@nb.njit(**_JIT)
def stop_events(y, p, g):
    """Stop conditions (each crosses zero downward): a tray dries out, the still runs dry."""
    nt = int(p[P_NT])
    lowest = y[1]
    for n in range(2, nt + 1):
        if y[n] < lowest:
            lowest = y[n]
    g[0] = lowest - p[P_TRAYDRY]
    g[1] = y[0] - p[P_STILLDRY]


@nb.njit(**_JIT)
def internals_rows(T, Y, U, p, out, scal):
    """:func:`internals` for every row of ``T`` (times), ``Y`` (states), ``U`` (inputs) into
    ``out[row]`` (``(rows, N_INTERNAL_ROWS, n_stages)``) and ``scal[row]`` (``(rows, 4)``)."""
    for i in range(Y.shape[0]):
        internals(T[i], Y[i], U[i], p, out[i], scal[i])
