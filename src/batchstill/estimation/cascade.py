"""The observers of the cascade controller ``cgmc_ase`` (docs/cgmc.md).

Two one-dimensional Farza observers (paper eqs. 5-9, the one
:class:`~batchstill.estimation.farza.FarzaObserver`) on balances that hold on a
mass-consistent plant:

* **drum** (output x_D), ``m_D x_D' = V_NT (y_NT - x_D)`` written as::

      x_D' = V_NT [theta_drum + x_NT - x_D] / m_D,            theta_drum = y_NT - x_NT

  so that ``V_NT y_NT = V_NT (theta_drum + x_NT)`` is estimated as well;

* **top tray** (output x_NT), ``m_NT x_NT' = R (x_D - x_NT) + V_NT theta_tray``, the vapour
  terms ``V_(NT-1) (y_(NT-1) - x_NT) - V_NT (y_NT - x_NT)`` over V_NT lumped in::

      x_NT' = [V_NT theta_tray + R (x_D - x_NT)] / m_NT

  with the nominal tray holdup ``m_NT`` (not measured).

Both unknowns are composition differences: scaled by the measured condensate V_NT, they do
not jump when the boil-up does (a heat-input step), so the observers need not re-learn them.

Measurements: T_D and T_NT (the top-tray thermometer this observer adds to the paper's
instruments), the drum holdup m_D, the metered reflux R and the condensate V_NT = R + D +
dm_D/dt (the drum balance).  Both temperatures are low-pass filtered (first order, exact
over the sample) *before* the sensor model inverts them: near the azeotrope the inversion is
flat and clips at x_az, so a filter after the inversion would keep the clipping bias.  Between
two samples each observer is integrated exactly with its data varying linearly (first-order
hold), like the paper's ASE.
"""

from __future__ import annotations

import math

import numpy as np

from ..signals import Estimate, Measurement
from ..thermo.kernels import bubble_point_1, composition_from_temperature_ends
from ..thermo.mixture import Mixture
from ..thermo.sensor import SensorModel
from .farza import FarzaObserver


class CascadeObserver:
    """Estimates theta_drum (and so V_NT·y_NT) and theta_tray from T_D, T_NT, m_D, R, V_NT.

    Parameters
    ----------
    mixture : Mixture
        Thermodynamic data of the sensor model.
    pressure : float
        Pressure the sensor model assumes [Pa].
    alpha_drum, alpha_tray : float
        Observer gains [1/min] (each channel ``e'' + 2 alpha e' + alpha^2 e = 0``).
    filter_time : float
        Time constant of the temperature filter [min] (0: none).
    tray_holdup : float
        Nominal top-tray holdup [mol].
    """

    name = "cascade_observer"

    def __init__(self, mixture: Mixture, pressure: float, *, alpha_drum: float, alpha_tray: float,
                 filter_time: float, tray_holdup: float):
        sm = SensorModel(mixture, pressure)
        self._packed, self._x_top, self._P = sm._packed, sm.x_top, pressure
        self._hot_cold = tuple(reversed(sm.temperature_range))
        self.filter_time, self.tray_holdup = filter_time, tray_holdup
        # data u: drum (m_D, V_NT, x_NT, x_D); tray (R, V_NT, x_D, x_NT)
        self.drum = FarzaObserver(1, f=lambda y, u, d: u[1] / u[0],
                                  g1=lambda y, u, d: u[1] * (u[2] - u[3]) / u[0], alpha=alpha_drum)
        self.tray = FarzaObserver(1, f=lambda y, u, d: u[1] / tray_holdup,
                                  g1=lambda y, u, d: u[0] * (u[2] - u[3]) / tray_holdup, alpha=alpha_tray)
        self.z_drum = np.zeros(2)
        self.z_tray = np.zeros(2)
        self.t = math.nan
        self._T = (math.nan, math.nan)
        self._prev: tuple | None = None
        self._fresh = True

    def compositions(self, T_D: float, T_NT: float) -> tuple[float, float]:
        """x_D, x_NT from (filtered) temperatures through the sensor model."""
        hot, cold = self._hot_cold
        inv = composition_from_temperature_ends
        return (inv(T_D, self._P, self._packed, self._x_top, hot, cold),
                inv(T_NT, self._P, self._packed, self._x_top, hot, cold))

    def _pseudo(self, T: float, x_hat: float) -> float:
        """The composition reading linearised about the estimate,
        ``x^ + (T - T_bubble(x^)) / (dT/dx)(x^)``.

        Unlike the sensor model's inversion it has no clipping bias near the azeotrope: its
        error is the temperature noise over the slope, zero on average.  The slope is taken
        no closer to the azeotrope than ``x_top - 0.01`` (where it vanishes)."""
        xl = min(max(x_hat, 0.0), self._x_top - 0.01)
        T_b, _, _, dT_dx, _, _ = bubble_point_1(xl, self._P, self._packed)
        return xl + (T - T_b) / dT_dx

    @staticmethod
    def _usable(m: Measurement) -> bool:
        return (all(map(math.isfinite, (m.T_D, m.T_NT, m.m_D, m.R, m.V_NT))) and m.m_D > 0.0
                and m.V_NT > 0.0)

    def _estimate(self) -> Estimate:
        # the observers' compositions: they follow the model's response to the reflux at once
        # and the (filtered) readings with a lag of about 1 / (2 alpha)
        x_D, theta_d = float(self.z_drum[0]), float(self.z_drum[1])
        x_NT, theta_t = float(self.z_tray[0]), float(self.z_tray[1])
        V = self._prev[0][2]
        ok = self._fresh and all(map(math.isfinite, (theta_d, theta_t, x_D, x_NT)))
        return Estimate(self.t, Vy=V * (theta_d + x_NT), x_D=x_D, valid=ok, x_NT=x_NT,
                        theta_drum=theta_d, theta_tray=theta_t)

    def start(self, measurement: Measurement) -> Estimate:
        m = measurement
        self.t = m.t
        self._T = (m.T_D, m.T_NT)
        x_D, x_NT = self.compositions(m.T_D, m.T_NT)
        # production starts from (quasi) steady total reflux: both derivatives ~ 0
        self.z_drum = np.array([x_D, x_D - x_NT])
        self.z_tray = np.array([x_NT, -m.R * (x_D - x_NT) / m.V_NT])
        self._prev = ((m.R, m.m_D, m.V_NT), x_D, x_NT)
        self._fresh = self._usable(m)
        return self._estimate()

    def update(self, measurement: Measurement) -> Estimate:
        if self._prev is None:
            raise RuntimeError("CascadeObserver.update called before start")
        m = measurement
        (R0, mD0, V0), xD0, xNT0 = self._prev
        h = m.t - self.t
        if not h > 0:
            raise ValueError(f"measurement time {m.t} is not after the previous one {self.t}")
        self.t = m.t
        if not self._usable(m):  # hold the estimate, marked invalid
            self._fresh = False
            return self._estimate()
        tf = self.filter_time
        a = 1.0 if tf <= 0.0 else -math.expm1(-h / tf)  # exact first-order step over h
        self._T = (self._T[0] + a * (m.T_D - self._T[0]), self._T[1] + a * (m.T_NT - self._T[1]))
        x_D = self._pseudo(self._T[0], float(self.z_drum[0]))
        x_NT = self._pseudo(self._T[1], float(self.z_tray[0]))
        self.z_drum = self.drum.step(self.z_drum, xD0, (mD0, V0, xNT0, xD0), None, h,
                                     end=(x_D, (m.m_D, m.V_NT, x_NT, x_D), None))
        self.z_tray = self.tray.step(self.z_tray, xNT0, (R0, V0, xD0, xNT0), None, h,
                                     end=(x_NT, (m.R, m.V_NT, x_D, x_NT), None))
        self._prev = ((m.R, m.m_D, m.V_NT), x_D, x_NT)
        self._fresh = True
        return self._estimate()
