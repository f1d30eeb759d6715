"""Plain-numpy right-hand side of the batch rectifier: the checked reference path.

Same equations as the compiled :mod:`batchstill.column.kernel` (see its docstring), written
with the vectorised functions of :mod:`batchstill.thermo.vle` on the configuration objects, so
that the two are independent implementations of one model.
"""

from __future__ import annotations

import numpy as np

from ..thermo import vle
from .config import Column
from .layout import MODE_PRODUCTION, U_EFF, U_MODE, U_P, U_QR, demanded_flows


class ReferenceModel:
    """``f(t, y, u)`` in numpy for :func:`scipy.integrate.solve_ivp`."""

    def __init__(self, column: Column):
        self.column = column
        self.mixture = column.mixture
        g = column.trays
        self._cw = g.weir_coefficient * g.weir_length * 60.0
        self._area = g.active_area

    def flows(self, t: float, y: np.ndarray, u: np.ndarray) -> dict:
        """Compositions, temperatures and flows at time ``t``, state ``y`` and inputs ``u``."""
        col, mix = self.column, self.mixture
        nt, ns = col.n_trays, col.n_stages
        m = np.maximum(y[:ns], 1e-9)
        x = np.clip(y[ns:2 * ns] / m, 0.0, 1.0)
        bp = vle.bubble_point(mix, x, u[U_P])
        T, ystar = bp.T, bp.y
        yv = np.empty(ns)
        yv[0] = ystar[0]
        for n in range(1, nt + 1):
            yv[n] = yv[n - 1] + u[U_EFF] * (ystar[n] - yv[n - 1])
        yv[nt + 1] = x[nt + 1]
        h = vle.liquid_enthalpy(mix, x, T)
        Hv = vle.vapor_enthalpy(mix, yv, T)
        v = vle.liquid_molar_volume(mix, x)
        how = np.maximum(m * v / self._area - col.trays.weir_height, 0.0)
        L = self._cw * how**1.5 / v
        L[0] = 0.0
        L[nt + 1] = 0.0
        V = np.zeros(ns)
        V[0] = (u[U_QR] + L[1] * (h[1] - h[0])) / (Hv[0] - h[0])
        for n in range(1, nt):
            V[n] = (V[n - 1] * (Hv[n - 1] - h[n]) + L[n + 1] * (h[n + 1] - h[n])) / (Hv[n] - h[n])
        a = V[nt - 1] * (Hv[nt - 1] - h[nt]) / (Hv[nt] - h[nt])
        b = (h[nt + 1] - h[nt]) / (Hv[nt] - h[nt])
        if u[U_MODE] != MODE_PRODUCTION:
            R, D = a / (1.0 - b), 0.0
        else:
            R, D = (max(v, 0.0) for v in demanded_flows(t, u))
            out, vnt = R + D, a + b * R
            w = min(max((y[nt + 1] - col.drum_min_holdup) / col.drum_limit_band, 0.0), 1.0)
            if out > vnt and w < 1.0:
                phi = (w * out + (1.0 - w) * a) / (out - (1.0 - w) * b * R)
                if phi < 1.0:
                    R, D = R * max(phi, 0.0), D * max(phi, 0.0)
        V[nt] = a + b * R
        return dict(x=x, T=T, ystar=ystar, y=yv, L=L, V=V, R=R, D=D, K_B=bp.K1[0])

    def __call__(self, t: float, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        nt, ns = self.column.n_trays, self.column.n_stages
        f = self.flows(t, y, u)
        x, yv, L, V, R, D = f["x"], f["y"], f["L"], f["V"], f["R"], f["D"]
        Lin = np.append(L[2:nt + 1], R)  # liquid entering trays 1..NT
        xin = np.append(x[2:nt + 1], x[nt + 1])
        dm = np.empty(2 * ns + 2)
        dm[0] = L[1] - V[0]
        dm[ns] = L[1] * x[1] - V[0] * yv[0]
        trays = slice(1, nt + 1)
        below = slice(0, nt)
        dm[trays] = Lin + V[below] - L[trays] - V[trays]
        dm[ns + 1:ns + nt + 1] = Lin * xin + V[below] * yv[below] - L[trays] * x[trays] - V[trays] * yv[trays]
        dm[nt + 1] = V[nt] - R - D
        dm[ns + nt + 1] = V[nt] * yv[nt] - (R + D) * x[nt + 1]
        if self.column.drum_model == "paper_eq19":
            dm[ns + nt + 1] += x[nt + 1] * dm[nt + 1]
        dm[2 * ns] = D
        dm[2 * ns + 1] = D * x[nt + 1]
        return dm
