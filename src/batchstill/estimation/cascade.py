"""The observers of the cascade controller ``cgmc_ase`` (docs/cgmc.md).

Two one-dimensional Farza observers (paper eqs. 5-9, the one
:class:`~batchstill.estimation.farza.FarzaObserver`) on balances that hold on a
mass-consistent plant, with the top tray's vapour written as the Murphree blend
``y_NT = (1 - E) y_(NT-1) + E y*(x_NT)`` at the column's nominal efficiency ``E``:

* **drum** (output x_D), ``m_D x_D' = V_NT (y_NT - x_D)``::

      x_D' = V_NT [theta_drum + E y*(x_NT) - x_D] / m_D,     theta_drum ~ (1 - E) y_(NT-1)

  so that ``V_NT y_NT = V_NT (theta_drum + E y*(x_NT))`` is estimated as well;

* **top tray** (output x_NT), ``m_NT x_NT' = R (x_D - x_NT) + V_(NT-1) y_(NT-1) - V_NT y_NT
  + (V_NT - V_(NT-1)) x_NT``, i.e. with V_(NT-1) ~ V_NT::

      x_NT' = [R (x_D - x_NT) + V_NT (theta_tray - E y*(x_NT))] / m_NT,   theta_tray ~ E y_(NT-1)

  with the nominal tray holdup ``m_NT`` (not measured).

The equilibrium term ``E y*(x_NT)`` is known (the mixture's VLE): it carries the tray's
self-regulation (a richer tray sends a richer vapour away) and the way the drum's feed
follows the tray, so that the unknowns are the slowly varying vapour from the tray below.
Both unknowns are compositions: scaled by the measured condensate V_NT, they do not jump
when the boil-up does (a heat-input step).  A mismatch of the efficiency (an efficiency
step) is absorbed by them.

Measurements: T_D and T_NT (the top-tray thermometer this observer adds to the paper's
instruments), the drum holdup m_D, the metered reflux R and the condensate V_NT = R + D +
dm_D/dt (the drum balance).  Both temperatures are low-pass filtered (first order, exact over
the sample), then turned into compositions linearly about the observers' estimates,
``x = x^ + (T - T_bubble(x^)) / (dT/dx)(x^)``: near the azeotrope the sensor model's
inversion is flat and clips at x_az, so that noise becomes a bias; the linearised reading
has none.  The drum observer's gain is scheduled on the noise of T_D measured from the
readings' second differences, ``alpha / (1 + sigma_T / noise_ref)``, and the temperature
filter engages with the noise (its time constant ``filter_time (1 - 1 / (1 + sigma / noise_ref))``
per sensor): a clean reading is not delayed.  Between two samples
each observer is integrated exactly with its data varying linearly (first-order hold), like
the paper's ASE.
"""

from __future__ import annotations

import collections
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
        Thermodynamic data of the sensor model and of the equilibrium term.
    pressure : float
        Pressure the sensor model assumes [Pa].
    efficiency : float
        Nominal Murphree efficiency of the top tray [-] (the column's design value).
    alpha_drum, alpha_tray : float
        Observer gains [1/min] (each channel ``e'' + 2 alpha e' + alpha^2 e = 0``).
    filter_time : float
        Time constant of the temperature filter [min] (0: none).
    tray_holdup : float
        Nominal top-tray holdup [mol].
    noise_ref : float or None
        Temperature noise [K] at which a reading's weight halves: the drum observer's gain and
        the filters are scheduled on it (None: no schedule).
    noise_ref_tray : float or None
        The same for the top-tray observer's gain (None: not scheduled).
    noise_memory : float
        Time over which the noise is measured [min].
    noise_lag : float
        Time lag of the second differences the noise is measured from [min] (the time between
        independent readings).
    """

    name = "cascade_observer"

    def __init__(self, mixture: Mixture, pressure: float, *, efficiency: float, alpha_drum: float,
                 alpha_tray: float, filter_time: float, tray_holdup: float, noise_ref: float | None = None,
                 noise_ref_tray: float | None = None,
                 noise_memory: float = 2.0, noise_lag: float = 0.1):
        sm = SensorModel(mixture, pressure)
        self._packed, self.x_top, self._P = sm._packed, sm.x_top, pressure
        self._hot_cold = tuple(reversed(sm.temperature_range))
        self.efficiency = efficiency
        self.filter_time, self.tray_holdup = filter_time, tray_holdup
        self.noise_ref, self.noise_memory, self.noise_lag = noise_ref, noise_memory, noise_lag
        self.noise_ref_tray = noise_ref_tray
        E = efficiency
        # data u: drum (m_D, V_NT, x_NT, x_D); tray (R, V_NT, x_D, x_NT)
        self.drum = FarzaObserver(1, f=lambda y, u, d: u[1] / u[0],
                                  g1=lambda y, u, d: u[1] * (E * self.y_star(u[2]) - u[3]) / u[0],
                                  alpha=alpha_drum)
        self.tray = FarzaObserver(1, f=lambda y, u, d: u[1] / tray_holdup,
                                  g1=lambda y, u, d: (u[0] * (u[2] - u[3]) - u[1] * E * self.y_star(u[3]))
                                  / tray_holdup, alpha=alpha_tray)
        self.z_drum = np.zeros(2)
        self.z_tray = np.zeros(2)
        self.t = math.nan
        self._T = (math.nan, math.nan)
        self._history = collections.deque()
        self._var = [0.0, 0.0]
        self.weights = (1.0, 1.0)
        self._prev: tuple | None = None
        self._fresh = True

    def y_star(self, x: float) -> float:
        """Equilibrium vapour of liquid ``x`` at the sensor model's pressure [-]."""
        return bubble_point_1(min(max(x, 0.0), 1.0), self._P, self._packed)[1]

    def compositions(self, T_D: float, T_NT: float) -> tuple[float, float]:
        """x_D, x_NT from temperatures through the sensor model."""
        hot, cold = self._hot_cold
        inv = composition_from_temperature_ends
        return (inv(T_D, self._P, self._packed, self.x_top, hot, cold),
                inv(T_NT, self._P, self._packed, self.x_top, hot, cold))

    def _reading(self, T: float, x_hat: float) -> float:
        """The composition reading linearised about the estimate,
        ``x^ + (T - T_bubble(x^)) / (dT/dx)(x^)``: no clipping bias near the azeotrope (its
        error is the temperature noise over the slope, zero on average).  The slope is taken
        no closer to the azeotrope than ``x_top - 0.01``, where it vanishes."""
        xl = min(max(x_hat, 0.0), self.x_top - 0.01)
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
        Vy = V * (theta_d + self.efficiency * self.y_star(x_NT)) if ok else math.nan
        return Estimate(self.t, Vy=Vy, x_D=x_D, valid=ok, x_NT=x_NT, theta_drum=theta_d, theta_tray=theta_t)

    def start(self, measurement: Measurement) -> Estimate:
        m = measurement
        self.t = m.t
        self._T = (m.T_D, m.T_NT)  # the filtered temperatures
        self._history = collections.deque([(m.t, m.T_D, m.T_NT)])  # recent readings, for the noise
        self._var = [0.0, 0.0]
        self.weights = (1.0, 1.0)
        x_D, x_NT = self.compositions(m.T_D, m.T_NT)
        E = self.efficiency
        # production starts from (quasi) steady total reflux: both derivatives ~ 0
        self.z_drum = np.array([x_D, x_D - E * self.y_star(x_NT)])
        self.z_tray = np.array([x_NT, E * self.y_star(x_NT) - m.R * (x_D - x_NT) / m.V_NT])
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
        # each reading's noise from its second differences (blind to the smooth process trend);
        # a reading's weight 1 / (1 + sigma / noise_ref) is 1 without noise
        # second differences over a fixed time lag (not per sample), so that the estimate does
        # not depend on the sample time
        self._history.append((m.t, m.T_D, m.T_NT))
        while len(self._history) > 2 and self._history[1][0] <= m.t - 2.0 * self.noise_lag + 1e-9:
            self._history.popleft()
        T1 = min(self._history, key=lambda r: abs(r[0] - (m.t - self.noise_lag)))
        T2 = self._history[0]
        b = -math.expm1(-h / self.noise_memory)
        weights = []
        for i, T in enumerate((m.T_D, m.T_NT)):
            d2 = T - 2.0 * T1[1 + i] + T2[1 + i]
            self._var[i] += b * (d2 * d2 / 6.0 - self._var[i])  # 6 sigma^2 for independent readings
            weights.append(1.0 if self.noise_ref is None else 1.0 / (1.0 + math.sqrt(self._var[i]) / self.noise_ref))
        self.weights = tuple(weights)
        # the filter engages with the noise: a clean reading is not delayed (a lag inside the
        # fast inner loop would destabilise it)
        T_f = list(self._T)
        for i, T in enumerate((m.T_D, m.T_NT)):
            tf = self.filter_time * (1.0 - self.weights[i]) if self.noise_ref is not None else self.filter_time
            T_f[i] += (1.0 if tf <= 0.0 else -math.expm1(-h / tf)) * (T - T_f[i])
        self._T = (T_f[0], T_f[1])
        x_D = self._reading(self._T[0], float(self.z_drum[0]))
        x_NT = self._reading(self._T[1], float(self.z_tray[0]))
        self.z_drum = self.drum.step(self.z_drum, xD0, (mD0, V0, xNT0, xD0), None, h,
                                     end=(x_D, (m.m_D, m.V_NT, x_NT, x_D), None), scale=self.weights[0])
        tray_scale = 1.0
        if self.noise_ref_tray is not None:
            tray_scale = 1.0 / (1.0 + math.sqrt(self._var[1]) / self.noise_ref_tray)
        self.z_tray = self.tray.step(self.z_tray, xNT0, (R0, V0, xD0, xNT0), None, h,
                                     end=(x_NT, (m.R, m.V_NT, x_D, x_NT), None), scale=tray_scale)
        self._prev = ((m.R, m.m_D, m.V_NT), x_D, x_NT)
        self._fresh = True
        return self._estimate()
