"""The instruments: temperatures (with seeded noise), holdups, flows, and the sensor model."""

from __future__ import annotations

import numpy as np

from ..column.config import Column
from ..signals import Measurement
from ..thermo.kernels import bubble_T_y, composition_from_temperature_1
from ..thermo.sensor import SensorModel
from .schedule import Noise


class Sensors:
    """Reads a :class:`~batchstill.signals.Measurement` from the plant state.

    Temperatures are the bubble points of the drum, still and tray-1 liquids at the *true*
    pressure, plus Gaussian noise; compositions come from them through the sensor model at the
    *nominal* pressure ``column.pressure``.
    """

    def __init__(self, column: Column, noise: Noise = Noise()):
        self.column = column
        self.noise = noise
        self.model = SensorModel(column.mixture, column.pressure)
        self._packed = column.mixture.packed()
        self._rng = np.random.default_rng(noise.seed)
        self._sd = np.array([noise.T_D, noise.T_B, noise.T_1])

    def read(self, t: float, y: np.ndarray, pressure: float, Q_R_told: float) -> Measurement:
        col = self.column
        ns, drum = col.n_stages, col.drum
        p = self._packed
        T = np.empty(3)
        for i, k in enumerate((drum, 0, 1)):
            x = y[ns + k] / y[k]
            T[i] = bubble_T_y(min(max(x, 0.0), 1.0), pressure, p)[0]
        if self.noise.active:
            T = T + self._sd * self._rng.standard_normal(3)
        P0, xt = col.pressure, self.model.x_top
        xs = [composition_from_temperature_1(Ti, P0, p, xt) for Ti in T]
        return Measurement(t=t, T_D=T[0], T_B=T[1], T_1=T[2], x_D=xs[0], x_B=xs[1], x_1=xs[2],
                           m_D=float(y[drum]), m_B=float(y[0]), R=float("nan"), D=float("nan"),
                           Q_R=Q_R_told, pressure=P0)
