"""The column's Jacobian in structured form, and the Newton solve it allows in O(n).

Eliminating the vapour flows and compositions makes the Jacobian ``J = df/dy`` dense below
the diagonal: ``V_n`` and ``y_n`` depend on every stage beneath (the energy balances and the
Murphree efficiency are recursions up the column), so a dense LU, its copies and its solves
cost O(n^2) a step.  Kept as unknowns of their own, they make the system banded.  With ``c``
the cascade variables (per stage ``k <= NT`` the vapour composition ``Y_k`` and flow ``V_k``;
at the top ``theta``: the reflux R at total reflux, the drum's limit factor in production, with
``R = rho_R theta`` and ``D = rho_D theta`` linearised) and ``s`` the states, the right-hand
side is ``f(s, c)`` and the cascade solves ``g(s, c) = 0``, so

    J = f_s - f_c g_c^{-1} g_s,

and CVODE's Newton system ``(I - gamma J) x = r`` is the *augmented* system

    [ I - gamma f_s   -gamma f_c ] [x]   [r]
    [      g_s            g_c    ] [w] = [0].

Unknowns in augmented order: per stage ``k = 0..NT`` ``(Y_k, V_k, m_k, M_k)``, then ``theta``,
the drum's ``(m_D, M_D)`` and the receiver's two states (:func:`augmented_positions`).  The
cascade comes first in each stage, so that an elimination without row exchanges follows the
physics: a stage's vapour carries its holdups' whole effect into their balances.  Every
equation couples neighbouring stages only: lower bandwidth :data:`LOWER` = 7, upper
:data:`UPPER` = 6, whatever the number of trays.

* :func:`augmented_jacobian` fills the band of ``[f_s f_c; g_s g_c]`` (the balance rows hold
  ``df/dz``, the cascade rows the linearised cascade).  The stage properties' derivatives are
  forward differences of :func:`kernel.stage_properties`, two per stage with the steps of
  :func:`kernel.jacobian`; the flows and balances are differentiated by hand.
* :func:`factorise` forms the Newton matrix for a gamma and factorises it (LU without row
  exchanges, skipping zero multipliers); :func:`solve` solves with it, from and to CVODE's
  solver order.

Per unknown, a factorisation costs at most LOWER (UPPER + 1) multiply-adds and a solve at
most LOWER + UPPER, O(n) for the column, where SUNDIALS' dense matrix costs O(n^2) a step in
its copies, scaling, LU and triangular solves.
:func:`kernel.jacobian`, the dense forward-difference Jacobian, is the check
(``tests/column/test_structured.py``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .. import _jitcache  # noqa: F401 - numba's cache keyed on every kernel module (see there)
from . import kernel
from .layout import (I_H, I_H1V, I_H2V, I_HV, I_L, I_V, I_X, I_Y, I_YSTAR, N_INTERNAL_ROWS, P_DRUM_EQ19,
                     P_MDBAND, P_MDMIN, P_NT, S_D, S_R, U_EFF, U_MODE)

_JIT = dict(cache=True, nogil=True, error_model="numpy")

LOWER = 7  #: lower bandwidth of the augmented system
UPPER = 6  #: upper bandwidth
WIDTH = LOWER + UPPER + 1  #: band storage columns: ``B[i, j - i + LOWER]`` is entry (i, j)
assert (LOWER, UPPER) == (7, 6)  # solve's unrolled sums are written for these

# the stage properties whose derivatives the cascade and the balances use (rows of `dprop`)
_PX, _PYS, _PH, _PH1, _PH2, _PL = range(6)
_PROP_ROWS = (I_X, I_YSTAR, I_H, I_H1V, I_H2V, I_L)


def n_augmented(n_states: int) -> int:
    """The number of unknowns of the augmented system of a column with ``n_states`` states."""
    nt = (n_states - 2) // 2 - 2
    return 4 * nt + 9


@nb.njit(**_JIT)
def _add(B, i, j, v):
    B[i, j - i + LOWER] += v


@nb.njit(**_JIT)
def _add_s(B, i, j, d, coef):
    """Row i gains ``coef * d`` over the two states from column j on (``d``: a stage property's
    derivatives, a row of ``dprop``)."""
    B[i, j - i + LOWER] += coef * d[0]
    B[i, j + 1 - i + LOWER] += coef * d[1]


@nb.njit(**_JIT)
def augmented_jacobian(t, y, u, p, B, dprop, base, scal, tmp):
    """The band of ``[f_s f_c; g_s g_c]`` at ``(t, y, u)`` into ``B`` (``(n_aug, WIDTH)``).

    Working arrays: ``dprop`` (``(stages, 6, 2)``), ``base`` and ``tmp``
    (``(N_INTERNAL_ROWS, stages)``), ``scal`` (4)."""
    nt = int(p[P_NT])
    ns = nt + 2
    drum = nt + 1
    na = 4 * nt + 9
    th = 4 * nt + 4  # theta's index
    for i in range(na):
        for c in range(WIDTH):
            B[i, c] = 0.0
    kernel.internals(t, y, u, p, base, scal)
    # the stage properties' derivatives by forward differences (stage k's holdups fix them)
    yp = y.copy()
    for k in range(ns):
        for r in range(N_INTERNAL_ROWS):
            tmp[r, k] = base[r, k]
        for side in range(2):
            j = k if side == 0 else ns + k
            yj = y[j]
            hj = 1.49e-8 * max(abs(yj), 1.0)
            yp[j] = yj + hj
            hj = yp[j] - yj
            kernel.stage_properties(yp, u, p, tmp, scal, k)  # (it writes scal's k_B only, unused here)
            for q in range(6):
                r = _PROP_ROWS[q]
                dprop[k, q, side] = (tmp[r, k] - base[r, k]) / hj
            yp[j] = yj
    x = base[I_X]
    h = base[I_H]
    H1 = base[I_H1V]
    H2 = base[I_H2V]
    L = base[I_L]
    Y = base[I_Y]
    V = base[I_V]
    Hv = base[I_HV]
    R = scal[S_R]
    D = scal[S_D]
    eff = u[U_EFF]
    # theta: R = rho_r theta, D = rho_d theta (linearised)
    production = u[U_MODE] >= 0.5
    if production:
        r_dem, d_dem = kernel.demanded_flows(t, u)  # as kernel.flows clips them
        r_dem = max(r_dem, 0.0)
        d_dem = max(d_dem, 0.0)
        rho_r, rho_d = r_dem, d_dem
    else:
        rho_r, rho_d = 1.0, 0.0

    # --- cascade rows -------------------------------------------------------------------
    for n in range(nt + 1):
        iY = 4 * n
        iV = 4 * n + 1
        # Murphree: Y_n - (1 - E) Y_{n-1} - E y*_n = 0 (the still: Y_0 - y*_0 = 0)
        _add(B, iY, iY, 1.0)
        if n == 0:
            _add_s(B, iY, 4 * n + 2, dprop[n, _PYS], -1.0)
        else:
            _add(B, iY, iY - 4, -(1.0 - eff))
            _add_s(B, iY, 4 * n + 2, dprop[n, _PYS], -eff)
        # energy: V_n (Hv_n - h_n) - V_{n-1} (Hv_{n-1} - h_n) - L_in (h_in - h_n) [- Q_R] = 0
        _add(B, iV, iV, Hv[n] - h[n])
        _add(B, iV, iY, V[n] * (H1[n] - H2[n]))
        if n < nt:
            lin = L[n + 1]
            hin = h[n + 1]
        else:
            lin = R
            hin = h[drum]
        vprev = V[n - 1] if n > 0 else 0.0
        _add_s(B, iV, 4 * n + 2, dprop[n, _PH1], V[n] * Y[n])
        _add_s(B, iV, 4 * n + 2, dprop[n, _PH2], V[n] * (1.0 - Y[n]))
        _add_s(B, iV, 4 * n + 2, dprop[n, _PH], -V[n] + vprev + lin)
        if n > 0:
            _add(B, iV, iV - 4, -(Hv[n - 1] - h[n]))
            _add(B, iV, iY - 4, -V[n - 1] * (H1[n - 1] - H2[n - 1]))
            _add_s(B, iV, 4 * (n - 1) + 2, dprop[n - 1, _PH1], -V[n - 1] * Y[n - 1])
            _add_s(B, iV, 4 * (n - 1) + 2, dprop[n - 1, _PH2], -V[n - 1] * (1.0 - Y[n - 1]))
        if n < nt:
            _add_s(B, iV, 4 * (n + 1) + 2, dprop[n + 1, _PL], -(hin - h[n]))
            _add_s(B, iV, 4 * (n + 1) + 2, dprop[n + 1, _PH], -lin)
        else:  # the reflux enters the top tray at the drum's bubble point
            _add(B, iV, th, -(hin - h[n]) * rho_r)
            _add_s(B, iV, 4 * nt + 5, dprop[drum, _PH], -lin)
    # theta's row
    if not production:  # total reflux: R - V_NT = 0
        _add(B, th, th, 1.0)
        _add(B, th, 4 * nt + 1, -1.0)
    else:
        limited = False
        outflow = rho_r + rho_d
        a = V[nt - 1] * (Hv[nt - 1] - h[nt]) / (Hv[nt] - h[nt])
        b = (h[drum] - h[nt]) / (Hv[nt] - h[nt])
        w = 0.0
        dw = 0.0
        if outflow > a + b * rho_r and outflow > 0.0:
            w = (y[drum] - p[P_MDMIN]) / p[P_MDBAND]
            dw = 1.0 / p[P_MDBAND]
            if w < 1.0:
                if w < 0.0:
                    w = 0.0
                    dw = 0.0
                phi = (w * outflow + (1.0 - w) * a) / (outflow - (1.0 - w) * b * rho_r)
                limited = 0.0 < phi < 1.0
        if limited:  # theta outflow - w outflow - (1 - w) V_NT = 0
            _add(B, th, th, outflow)
            _add(B, th, 4 * nt + 1, -(1.0 - w))
            _add(B, th, 4 * nt + 5, -(outflow - V[nt]) * dw)
        else:  # R and D as demanded, or limited to zero: fixed
            _add(B, th, th, 1.0)

    # --- balance rows: d f / d z ----------------------------------------------------------
    # the still and the trays (the still: no vapour from below, no weir: L_0 = 0)
    for n in range(nt + 1):
        im = 4 * n + 2
        iM = 4 * n + 3
        if n < nt:
            _add_s(B, im, 4 * (n + 1) + 2, dprop[n + 1, _PL], 1.0)
            _add_s(B, iM, 4 * (n + 1) + 2, dprop[n + 1, _PL], x[n + 1])
            _add_s(B, iM, 4 * (n + 1) + 2, dprop[n + 1, _PX], L[n + 1])
        else:
            _add(B, im, th, rho_r)
            _add(B, iM, th, rho_r * x[drum])
            _add_s(B, iM, 4 * nt + 5, dprop[drum, _PX], R)
        if n > 0:
            _add(B, im, 4 * n - 3, 1.0)  # V_{n-1}
            _add(B, iM, 4 * n - 3, Y[n - 1])
            _add(B, iM, 4 * n - 4, V[n - 1])  # Y_{n-1}
            _add_s(B, im, 4 * n + 2, dprop[n, _PL], -1.0)
            _add_s(B, iM, 4 * n + 2, dprop[n, _PL], -x[n])
            _add_s(B, iM, 4 * n + 2, dprop[n, _PX], -L[n])
        _add(B, im, 4 * n + 1, -1.0)  # V_n
        _add(B, iM, 4 * n + 1, -Y[n])
        _add(B, iM, 4 * n, -V[n])  # Y_n
    # drum
    im, iM = 4 * nt + 5, 4 * nt + 6
    _add(B, im, 4 * nt + 1, 1.0)
    _add(B, im, th, -(rho_r + rho_d))
    _add(B, iM, 4 * nt + 1, Y[nt])
    _add(B, iM, 4 * nt, V[nt])
    _add(B, iM, th, -(rho_r + rho_d) * x[drum])
    _add_s(B, iM, 4 * nt + 5, dprop[drum, _PX], -(R + D))
    if p[P_DRUM_EQ19] > 0.5:  # + x_D dm_D/dt
        _add(B, iM, 4 * nt + 1, x[drum])
        _add(B, iM, th, -(rho_r + rho_d) * x[drum])
        _add_s(B, iM, 4 * nt + 5, dprop[drum, _PX], V[nt] - R - D)
    # receiver: D and D x_D
    _add(B, 4 * nt + 7, th, rho_d)
    _add(B, 4 * nt + 8, th, rho_d * x[drum])
    _add_s(B, 4 * nt + 8, 4 * nt + 5, dprop[drum, _PX], D)


@nb.njit(inline="always", **_JIT)
def is_cascade_row(i, nt):
    """Whether row ``i`` of the augmented system is a cascade row (no gamma, no identity)."""
    if i == 4 * nt + 4:
        return True
    return i < 4 * nt + 4 and i % 4 < 2


def augmented_positions(n_states: int) -> np.ndarray:
    """The augmented-order position of each state in CVODE's solver order (each stage's
    holdup and ethanol side by side, then the receiver): what :func:`solve` uses."""
    ns = (n_states - 2) // 2
    nt = ns - 2
    pos = [4 * k + 2 + r for k in range(nt + 1) for r in range(2)]
    return np.array(pos + [4 * nt + 5 + r for r in range(4)])


@nb.njit(**_JIT)
def factorise(B, gamma, A):
    """The band of the augmented Newton matrix ``[I - gamma f_s, -gamma f_c; g_s g_c]`` into
    ``A`` from ``B`` (:func:`augmented_jacobian`), factorised in place by an LU
    factorisation without row exchanges: the unit lower factor's multipliers below the
    diagonal, the upper factor above it, and on the diagonal the pivots' *reciprocals* (a solve
    multiplies instead of dividing).  Returns 0, or ``k + 1`` if the ``k``-th pivot is zero.

    A zero multiplier is skipped; a pivot row's six entries right of the diagonal are applied
    whether zero or not (``x - m * 0`` is ``x`` exactly: the factors are those of an
    elimination that skipped them too, and branch-free rows of six run twice as fast)."""
    n = B.shape[0]
    nt = (n - 9) // 4
    for i in range(n):
        if is_cascade_row(i, nt):
            for c in range(WIDTH):
                A[i, c] = B[i, c]
        else:
            for c in range(WIDTH):
                A[i, c] = -gamma * B[i, c]
            A[i, LOWER] += 1.0
    for k in range(n):
        piv = A[k, LOWER]
        if piv == 0.0:
            return k + 1
        rp = 1.0 / piv
        A[k, LOWER] = rp
        if k < n - LOWER:  # whole rows below and right: registers, a fixed loop, unrolled updates
            u1, u2, u3 = A[k, LOWER + 1], A[k, LOWER + 2], A[k, LOWER + 3]
            u4, u5, u6 = A[k, LOWER + 4], A[k, LOWER + 5], A[k, LOWER + 6]
            for i in range(k + 1, k + LOWER + 1):
                c = k - i + LOWER
                if A[i, c] != 0.0:
                    mult = A[i, c] * rp
                    A[i, c] = mult
                    A[i, c + 1] -= mult * u1
                    A[i, c + 2] -= mult * u2
                    A[i, c + 3] -= mult * u3
                    A[i, c + 4] -= mult * u4
                    A[i, c + 5] -= mult * u5
                    A[i, c + 6] -= mult * u6
        else:  # the last rows: the band's end
            for i in range(k + 1, n):
                c = k - i + LOWER
                if A[i, c] != 0.0:
                    mult = A[i, c] * rp
                    A[i, c] = mult
                    for e in range(1, n - k):
                        A[i, c + e] -= mult * A[k, LOWER + e]
    return 0


@nb.njit(**_JIT)
def solve(A, r, w, x):
    """``x`` (solver order) solving ``(I - gamma J) x = r`` with ``A`` from :func:`factorise`;
    ``w``: storage for the augmented vector (``x`` may be ``r``)."""
    n = A.shape[0]
    nt = (n - 9) // 4
    for k in range(nt + 1):  # r into augmented order, zero on the cascade rows
        w[4 * k] = 0.0
        w[4 * k + 1] = 0.0
        w[4 * k + 2] = r[2 * k]
        w[4 * k + 3] = r[2 * k + 1]
    w[4 * nt + 4] = 0.0
    for q in range(4):  # the drum and the receiver
        w[4 * nt + 5 + q] = r[2 * nt + 2 + q]
    # Forward substitution.  Each row waits for the one before: the last seven values are kept
    # in registers (p1 = w[i - 1] ... p7 = w[i - 7]; a value read back from memory just after
    # it was written waits longer), and the sum without p1, in two halves, does not wait.
    for i in range(LOWER):
        s = w[i]
        for k in range(i):
            s -= A[i, k - i + LOWER] * w[k]
        w[i] = s
    p1, p2, p3, p4, p5, p6, p7 = w[6], w[5], w[4], w[3], w[2], w[1], w[0]
    for i in range(LOWER, n):
        a = A[i]
        s1 = w[i] - a[0] * p7 - a[2] * p5 - a[4] * p3
        s2 = a[1] * p6 + a[3] * p4 + a[5] * p2
        v = (s1 - s2) - a[6] * p1
        w[i] = v
        p7, p6, p5, p4, p3, p2, p1 = p6, p5, p4, p3, p2, p1, v
    # Back substitution (the diagonal holds the pivots' reciprocals), the value just above
    # in a register.  The Y and V rows are skipped: no state's row refers to them right of the
    # diagonal (those entries are exact zeros), so their values never reach the solution.
    for i in range(n - 1, n - 1 - UPPER, -1):
        s = w[i]
        for j in range(i + 1, n):
            s -= A[i, j - i + LOWER] * w[j]
        w[i] = s * A[i, LOWER]
    above = w[n - UPPER]
    for i in range(n - 1 - UPPER, -1, -1):
        if i % 4 < 2:  # Y_k, V_k
            above = w[i]
            continue
        a = A[i]
        s1 = w[i] - a[10] * w[i + 3] - a[12] * w[i + 5]
        s2 = a[9] * w[i + 2] + a[11] * w[i + 4] + a[13] * w[i + 6]
        v = ((s1 - s2) - a[8] * above) * a[LOWER]
        w[i] = v
        above = v
    for k in range(nt + 1):
        x[2 * k] = w[4 * k + 2]
        x[2 * k + 1] = w[4 * k + 3]
    for q in range(4):
        x[2 * nt + 2 + q] = w[4 * nt + 5 + q]