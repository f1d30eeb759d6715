"""Declared changes over time: set points, disturbances, noise.

A :class:`Schedule` is data: each signal is a tuple of ``(time [min], value)`` steps that take
effect at their time and hold until the next one.
"""

from __future__ import annotations

import enum
import math
from dataclasses import field
from typing import Annotated, Literal

import numba as nb
import numpy as np

from .. import _jitcache  # noqa: F401 - numba's cache keyed on every kernel module (see there)
from ..settings import Flag, Integer, Real, Steps, configuration, setting, tuple_of
from ..validation import is_finite

#: How a new flow demand is applied over a sample: ``"ramp"`` (linearly from the last one) or
#: ``"hold"`` (at once, held to the next sample).
ACTUATIONS = ("ramp", "hold")

#: The instruments with noise and faults: the thermometers of the reflux drum, still pot, tray 1
#: and top tray (stage n_trays) [K], and the column's pressure gauge [Pa].
SENSORS = ("T_D", "T_B", "T_1", "T_NT", "P")
#: The thermometers among :data:`SENSORS`.
THERMOMETERS = SENSORS[:4]


def _check_steps(name: str, steps: Steps, low: float, high: float, *, low_open=False) -> None:
    last = -math.inf
    for i, item in enumerate(steps):
        if not (isinstance(item, (tuple, list)) and len(item) == 2):
            raise ValueError(f"Schedule.{name}[{i}] = {item!r} must be a (time, value) pair")
        t, v = item
        if not (is_finite(t) and t >= 0):
            raise ValueError(f"Schedule.{name}[{i}]: time {t!r} must be a non-negative number [min]")
        if t <= last:
            raise ValueError(f"Schedule.{name}[{i}]: times must increase ({t} after {last})")
        ok = is_finite(v) and (v > low if low_open else v >= low) and v <= high
        if not ok:
            lb = "(" if low_open else "["
            raise ValueError(f"Schedule.{name}[{i}]: value {v!r} is outside the allowed range {lb}{low}, {high}]")
        last = t


@nb.njit(cache=True, error_model="numpy")
def step_value(times, values, default, t):
    """The value in force at ``t`` [min] of a signal of steps: the value of the last step at or
    before ``t + 1e-9`` (``times`` increasing), else ``default``.  O(log n); the one look-up of
    a schedule, in both lanes of the closed loop.

    >>> float(step_value(np.array([140.0, 155.0]), np.array([0.87, 0.85]), 0.9, 150.0))
    0.87
    """
    lo, hi = 0, times.shape[0]
    x = t + 1e-9
    while lo < hi:  # bisect_right
        mid = (lo + hi) // 2
        if x < times[mid]:
            hi = mid
        else:
            lo = mid + 1
    return values[lo - 1] if lo > 0 else default


@nb.njit(cache=True, error_model="numpy")
def step_values(times, values, default, ts):
    """:func:`step_value` at each time of ``ts``."""
    out = np.empty(ts.shape[0])
    for i in range(ts.shape[0]):
        out[i] = step_value(times, values, default, ts[i])
    return out


class StepSignal:
    """One signal of a :class:`Schedule` (``steps``: ``(time [min], value)`` pairs) with the value
    ``default`` before its first step, looked up by :func:`step_value`."""

    def __init__(self, steps: Steps, default: float):
        self.times = np.array([float(t) for t, _ in steps], dtype=float)
        self.values = np.array([float(v) for _, v in steps], dtype=float)
        self.default = float(default)

    def at(self, t: float) -> float:
        """The value in force at ``t`` [min]."""
        return float(step_value(self.times, self.values, self.default, float(t)))


@configuration("measurement.noise")
class Noise:
    """Additive Gaussian measurement noise on the temperatures and the pressure, seeded.

    The paper's "amp T_D = +-0.05" is read as a standard deviation of 0.05 K
    (docs/deviations.md).  The noise is a sequence of independent values on a fixed time grid
    of ``interval`` [min] (held in between), so that changing the control interval samples the
    same noise.  The top-tray thermometer and the pressure gauge draw from streams of their own
    (same seed), so adding them leaves the other sequences unchanged.
    """

    T_D: Annotated[Real, setting("standard deviation of the drum temperature noise", "K", ge=0.0, le=10.0)] = 0.0
    T_B: Annotated[Real, setting("standard deviation of the still temperature noise", "K", ge=0.0, le=10.0)] = 0.0
    T_1: Annotated[Real, setting("standard deviation of the tray-1 temperature noise", "K", ge=0.0, le=10.0)] = 0.0
    T_NT: Annotated[Real, setting("standard deviation of the top-tray temperature noise", "K", ge=0.0,
                                  le=10.0)] = 0.0
    P: Annotated[Real, setting("standard deviation of the pressure gauge's noise", "Pa", ge=0.0, le=1e4)] = 0.0
    seed: Annotated[Integer, setting("seed of the noise generator", "-", ge=0)] = 2007
    interval: Annotated[Real, setting("the noise holds each value for this long", "min", ge=0.01, le=10.0)] = 0.1

    @property
    def active(self) -> bool:
        return any(getattr(self, name) > 0 for name in SENSORS)


class FaultKind(enum.IntEnum):
    """What a sensor fault does to its reading; the integer is the code the compiled sensor
    model reads (:func:`batchstill.simulation.sensors.read_instruments`)."""

    STUCK = 0  #: the reading freezes at its value when the fault starts
    MISSING = 1  #: no reading (NaN)
    BIAS = 2  #: the reading is off by the fault's value [K]


#: The names of :class:`FaultKind` as a scenario file writes them (``kind = "stuck"``).
FAULT_KINDS = tuple(k.name.lower() for k in FaultKind)


@configuration("measurement.faults[]")
class SensorFault:
    """A sensor fault over ``[start, end)`` [min]: the reading freezes at its value when the
    fault starts (``"stuck"``), is missing (NaN, ``"missing"``) or is off by ``value`` [K; Pa
    for the pressure gauge] (``"bias"``); :class:`FaultKind`."""

    sensor: Annotated[Literal[SENSORS], setting(
        'faulty sensor: the thermometer "T_D", "T_B", "T_1" or "T_NT", or the pressure gauge "P"')] = "T_D"
    kind: Annotated[Literal[FAULT_KINDS], setting(
        '"stuck" (frozen reading), "missing" (no reading) or "bias"')] = "stuck"
    start: Annotated[Real, setting("fault begins", "min", ge=0.0, le=1e5)] = 160.0
    end: Annotated[Real, setting("fault ends, after start", "min", ge=0.0, le=1e5)] = 170.0
    value: Annotated[Real, setting('offset of a "bias" fault: [-100, 100] K on a thermometer, [-1e5, 1e5] Pa '
                                   'on the pressure gauge', "K or Pa", ge=-1e5, le=1e5)] = 0.0

    def __post_init__(self) -> None:
        if not self.end > self.start:
            raise ValueError(f"SensorFault.end = {self.end!r} min must be after start = {self.start!r} min")
        if self.sensor != "P" and abs(self.value) > 100.0:
            raise ValueError(f"SensorFault.value = {self.value!r} K on the thermometer {self.sensor} is outside the "
                             "allowed range [-100, 100] K")

    @property
    def code(self) -> FaultKind:
        """:attr:`kind` as a :class:`FaultKind`."""
        return FaultKind[self.kind.upper()]


@configuration("schedule")
class Schedule:
    """Set points and disturbances during production: each signal is steps of ``(time [min],
    value)`` in time order.  The heat input is unmeasured unless ``heat_input_told``; the
    sensor model keeps the nominal pressure."""

    setpoint: Annotated[Steps, setting("[[time min, x_Dsp -], ...] set-point steps; x_Dsp in (0, 1]")] = ()
    heat_input: Annotated[Steps, setting("[[time min, Q_R kJ/min], ...] heat-input steps; Q_R in [0, 1e6]")] = ()
    efficiency: Annotated[Steps, setting("[[time min, efficiency -], ...] Murphree-efficiency steps; "
                                         "in (0, 1]")] = ()
    pressure: Annotated[Steps, setting("[[time min, pressure Pa], ...] column-pressure steps; "
                                       "in [5e3, 1e6]")] = ()
    heat_input_told: Annotated[Flag, setting("whether the estimator is told the actual heat input")] = False
    noise: Annotated[Noise, setting("measurement noise: [measurement.noise]")] = field(default_factory=Noise)
    faults: Annotated[tuple_of(SensorFault), setting("sensor faults: [[measurement.faults]]")] = ()

    def __post_init__(self) -> None:
        _check_steps("setpoint", self.setpoint, 0.0, 1.0, low_open=True)
        _check_steps("heat_input", self.heat_input, 0.0, 1e6)
        _check_steps("efficiency", self.efficiency, 0.0, 1.0, low_open=True)
        _check_steps("pressure", self.pressure, 5e3, 1e6)

    def change_times(self) -> list[float]:
        """Every time at which a plant input changes (set points excluded)."""
        return sorted({t for steps in (self.heat_input, self.efficiency, self.pressure) for t, _ in steps})

    def last_change(self) -> float | None:
        """The last disturbance or set-point change, or None."""
        times = [t for steps in (self.setpoint, self.heat_input, self.efficiency, self.pressure) for t, _ in steps]
        return max(times) if times else None
