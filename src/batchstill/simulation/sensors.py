"""The instruments: temperatures (with seeded noise), holdups, flows, and the sensor model."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .. import _jitcache  # noqa: F401 - numba's cache keyed on every kernel module (see there)
from ..column.config import Column
from ..signals import Measurement
from ..thermo.kernels import bubble_T_y, composition_from_temperature_ends
from ..thermo.sensor import SensorModel
from ..thermo.tables import packed_with_table
from .schedule import SENSORS, FaultKind, Noise, SensorFault

# the fault codes as compile-time constants of the compiled sensor model
FAULT_MISSING, FAULT_BIAS = int(FaultKind.MISSING), int(FaultKind.BIAS)


class Sensors:
    """Reads a :class:`~batchstill.signals.Measurement` from the plant state.

    Temperatures are the bubble points of the drum, still, tray-1 and top-tray liquids at the
    *true* pressure, plus Gaussian noise; compositions come from them through the sensor model
    at the *nominal* pressure ``column.pressure``.  The pressure gauge reads the true pressure
    plus its noise.
    """

    def __init__(self, column: Column, noise: Noise = Noise(), faults: tuple[SensorFault, ...] = ()):
        from . import coldstart

        coldstart.share("closed_loop")  # the first loop's kernels (once per process)
        self.column = column
        self.noise = noise
        self.faults = tuple(faults)
        #: per fault: [sensor index, FaultKind, start, end, value] (see :func:`read_instruments`)
        self.fault_table = np.array([[SENSORS.index(f.sensor), int(f.code), f.start, f.end, f.value]
                                     for f in self.faults], dtype=float).reshape(-1, 5)
        #: per fault: the frozen reading of a stuck sensor while the fault lasts, else NaN
        self.frozen = np.full(len(self.faults), np.nan)
        self.model = SensorModel(column.mixture, column.pressure)
        self._packed = packed_with_table(column.mixture, column.pressure)
        self._rng = np.random.default_rng(noise.seed)
        self._rng_top = np.random.default_rng([noise.seed, 1])  # the top-tray sensor's own stream
        self._rng_p = np.random.default_rng([noise.seed, 3])  # the pressure gauge's
        self._sd = np.array([noise.T_D, noise.T_B, noise.T_1])
        self._ends = tuple(reversed(self.model.temperature_range))  # (T at x = 0, T at x_top)
        self._zero = np.zeros(len(SENSORS))
        self._t0: float | None = None
        self._draws: list[np.ndarray] = []

    @property
    def packed(self) -> np.ndarray:
        """The mixture's constants and bubble-point table at the sensor model's pressure."""
        return self._packed

    @property
    def temperature_ends(self) -> tuple[float, float]:
        """``(T at x = 0, T at x_top)`` [K]: the temperatures the sensor model inverts between."""
        return self._ends

    def noise_table(self, t_end: float) -> tuple[np.ndarray, float]:
        """``(draws, t0)``: every noise value up to ``t_end`` [min] (rows of the noise grid,
        :data:`~batchstill.simulation.schedule.SENSORS` columns, drawn in order as readings would
        draw them) and the grid's origin [min]; ``(zeros((1, 5)), 0.0)`` without noise."""
        if not self.noise.active:
            return np.zeros((1, len(SENSORS))), 0.0
        self._noise_at(t_end)
        return np.array(self._draws), float(self._t0)

    def _noise_at(self, t: float) -> np.ndarray:
        """Noise of the grid interval containing ``t`` (grid from the first reading)."""
        if self._t0 is None:
            self._t0 = t
        k = int(np.floor((t - self._t0) / self.noise.interval + 1e-9))
        while len(self._draws) <= k:
            d = np.empty(len(SENSORS))
            d[:3] = self._sd * self._rng.standard_normal(3)
            d[3] = self.noise.T_NT * self._rng_top.standard_normal()
            d[4] = self.noise.P * self._rng_p.standard_normal()
            self._draws.append(d)
        return self._draws[k]

    def read(self, t: float, y: np.ndarray, pressure: float, Q_R_told: float) -> Measurement:
        col = self.column
        noise = self._noise_at(t) if self.noise.active else self._zero
        T_lo, T_hi = self._ends
        r = read_instruments(float(t), y, col.n_stages, float(pressure), col.pressure, noise, self.fault_table,
                             self.frozen, self._packed, self.model.x_top, T_lo, T_hi)
        return Measurement(t, r[0], r[1], r[2], r[4], r[5], r[6], float(y[col.drum]), float(y[0]),
                           float("nan"), float("nan"), Q_R_told, col.pressure, r[3], r[7], P=r[8])


@nb.njit(cache=True, error_model="numpy")
def _read(y, ns, P_true, P_sensor, noise, p, x_top, T_lo, T_hi):
    """(T_D, T_B, T_1, T_NT, x_D, x_B, x_1, x_NT, P): bubble temperatures at the true pressure
    plus noise, the sensor model's compositions at the assumed pressure, and the pressure gauge's
    reading (the true pressure plus its noise)."""
    out = np.empty(9)
    out[8] = P_true + noise[4]
    stages = (ns - 1, 0, 1, ns - 2)
    for i in range(4):
        k = stages[i]
        x = y[ns + k] / y[k]
        T = bubble_T_y(min(max(x, 0.0), 1.0), P_true, p)[0] + noise[i]
        out[i] = T
        out[4 + i] = composition_from_temperature_ends(T, P_sensor, p, x_top, T_lo, T_hi)
    return out


@nb.njit(cache=True, error_model="numpy")
def read_instruments(t, y, ns, P_true, P_sensor, noise, faults, frozen, p, x_top, T_lo, T_hi):
    """The readings at ``t`` [min] (as :func:`_read`) with the sensor faults in force, the one
    definition of the faulty instruments for both lanes of the closed loop.

    ``noise`` [K] per sensor (:data:`~batchstill.simulation.schedule.SENSORS`); ``faults`` rows
    ``[sensor index, FaultKind, start, end, value]``, a fault in force over
    ``[start, end)`` within 1e-9 min; ``frozen`` (updated here) holds each stuck sensor's frozen
    reading while its fault lasts (NaN otherwise).  A missing reading is NaN, a biased one is
    off by ``value`` [K; Pa for the pressure gauge], and a stuck one keeps the first reading of
    its fault (noise included)."""
    total = noise.copy()
    have_clean = False
    clean = np.zeros(9)
    for i in range(faults.shape[0]):
        j, kind, start, end, value = int(faults[i, 0]), int(faults[i, 1]), faults[i, 2], faults[i, 3], faults[i, 4]
        if not (start - 1e-9 <= t < end - 1e-9):
            frozen[i] = np.nan
            continue
        if kind == FAULT_MISSING:
            total[j] = np.nan
        elif kind == FAULT_BIAS:
            total[j] += value
        else:  # stuck: freeze the first faulty reading
            if not have_clean:
                clean = _read(y, ns, P_true, P_sensor, noise, p, x_top, T_lo, T_hi)
                have_clean = True
            c = clean[j] if j < 4 else clean[8]  # a thermometer's reading, or the gauge's
            if math.isnan(frozen[i]):
                frozen[i] = c
            total[j] = frozen[i] - (c - noise[j])
    return _read(y, ns, P_true, P_sensor, total, p, x_top, T_lo, T_hi)


def read_instruments_at(column: Column, t: np.ndarray, y: np.ndarray, noise: np.ndarray,
                        faults: tuple[SensorFault, ...] = ()) -> np.ndarray:
    """The instruments' readings [K; Pa for the gauge] (rows of ``t``, columns
    :data:`~batchstill.simulation.schedule.SENSORS`) of the states ``y`` at the nominal
    pressure, with ``noise`` [K] (same shape) and the ``faults`` in force at each time; what
    :func:`read_instruments` reads, for a record of states (the calibration's readings)."""
    s = Sensors(column, Noise(), faults)
    T_lo, T_hi = s.temperature_ends
    out = np.empty((len(t), len(SENSORS)))
    for k in range(len(t)):
        r = read_instruments(float(t[k]), np.ascontiguousarray(y[k], dtype=float), column.n_stages,
                             column.pressure, column.pressure, np.ascontiguousarray(noise[k], dtype=float),
                             s.fault_table, s.frozen, s.packed, s.model.x_top, T_lo, T_hi)
        out[k, :4], out[k, 4] = r[:4], r[8]
    return out


def model_temperatures(column: Column, y: np.ndarray) -> np.ndarray:
    """The bubble temperatures [K] of the thermometers' stages and the nominal pressure [Pa]
    (columns :data:`~batchstill.simulation.schedule.SENSORS`) in the states ``y`` (rows): what
    perfect instruments read on the model."""
    return read_instruments_at(column, np.zeros(len(y)), y, np.zeros((len(y), len(SENSORS))))
