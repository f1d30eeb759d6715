"""Declared changes over time: set points, disturbances, noise.

A :class:`Schedule` is data: each signal is a tuple of ``(time [min], value)`` steps that take
effect at their time and hold until the next one.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from .. import _jitcache  # noqa: F401 - numba's cache keyed on every kernel module (see there)
from ..validation import check_range, check_types, is_finite, is_integer

Steps = tuple[tuple[float, float], ...]

#: How a new flow demand is applied over a sample: ``"ramp"`` (linearly from the last one) or
#: ``"hold"`` (at once, held to the next sample).
ACTUATIONS = ("ramp", "hold")

#: The temperature sensors: reflux drum, still pot, tray 1, top tray (stage n_trays).
SENSORS = ("T_D", "T_B", "T_1", "T_NT")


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


@dataclass(frozen=True)
class Noise:
    """Additive Gaussian measurement noise on the temperatures, seeded.

    Standard deviations [K] of the drum, still, tray-1 and top-tray temperature sensors.  The
    paper's "amp T_D = +-0.05" is read as a standard deviation of 0.05 K
    (docs/deviations.md).  The noise is a sequence of independent values on a fixed time grid
    of ``interval`` [min] (held in between), so that changing the control interval samples the
    same noise.  The top-tray sensor draws from a stream of its own (same seed), so adding it
    leaves the other three sequences unchanged.

    Attributes
    ----------
    T_D, T_B, T_1, T_NT : float
        Standard deviation of each thermometer's noise [K], in [0, 10].
    seed : int
        Seed of the noise's random streams (non-negative).
    interval : float
        Time between two noise values [min], in [0.01, 10].
    """

    T_D: float = 0.0
    T_B: float = 0.0
    T_1: float = 0.0
    T_NT: float = 0.0
    seed: int = 2007
    interval: float = 0.1

    def __post_init__(self) -> None:
        check_types(self)
        for name in SENSORS:
            check_range(f"Noise.{name}", getattr(self, name), 0.0, 10.0, unit="K")
        if not (is_integer(self.seed) and self.seed >= 0):
            raise ValueError(f"Noise.seed = {self.seed!r} must be a non-negative integer")
        check_range("Noise.interval", self.interval, 0.01, 10.0, unit="min")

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


@dataclass(frozen=True)
class SensorFault:
    """A temperature sensor fault over ``[start, end)`` [min].

    ``kind``: ``"stuck"`` (the reading freezes at its value when the fault starts),
    ``"missing"`` (no reading: NaN), ``"bias"`` (the reading is off by ``value`` [K]).

    Attributes
    ----------
    sensor : {"T_D", "T_B", "T_1", "T_NT"}
        The faulty thermometer.
    kind : {"stuck", "missing", "bias"}
        What the fault does (:class:`FaultKind`).
    start, end : float
        The fault lasts over ``[start, end)`` [min].
    value : float
        Offset of a ``"bias"`` fault [K], in [-100, 100].
    """

    sensor: str = "T_D"
    kind: str = "stuck"
    start: float = 160.0
    end: float = 170.0
    value: float = 0.0

    def __post_init__(self) -> None:
        check_types(self)
        if self.sensor not in SENSORS:
            raise ValueError(f"SensorFault.sensor = {self.sensor!r} is not one of {SENSORS}")
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"SensorFault.kind = {self.kind!r} is not one of {FAULT_KINDS}")
        for name in ("start", "end"):
            check_range(f"SensorFault.{name}", getattr(self, name), 0.0, 1e5, unit="min")
        if not self.end > self.start:
            raise ValueError(f"SensorFault.end = {self.end!r} min must be after start = {self.start!r} min")
        check_range("SensorFault.value", self.value, -100.0, 100.0, unit="K")

    @property
    def code(self) -> FaultKind:
        """:attr:`kind` as a :class:`FaultKind`."""
        return FaultKind[self.kind.upper()]


@dataclass(frozen=True)
class Schedule:
    """Set points and disturbances during production.

    Attributes
    ----------
    setpoint : steps of x_Dsp [-]
    heat_input : steps of Q_R [kJ/min] (unmeasured unless ``heat_input_told``)
    efficiency : steps of the trays' Murphree efficiency [-]
    pressure : steps of the column pressure [Pa] (the sensor model keeps the nominal one)
    heat_input_told : bool
        Whether the estimator is told the actual heat input.
    noise : Noise
    faults : tuple of SensorFault
        Temperature sensor faults.
    """

    setpoint: Steps = ()
    heat_input: Steps = ()
    efficiency: Steps = ()
    pressure: Steps = ()
    heat_input_told: bool = False
    noise: Noise = field(default_factory=Noise)
    faults: tuple[SensorFault, ...] = ()

    def __post_init__(self) -> None:
        check_types(self)
        _check_steps("setpoint", self.setpoint, 0.0, 1.0, low_open=True)
        _check_steps("heat_input", self.heat_input, 0.0, 1e6)
        _check_steps("efficiency", self.efficiency, 0.0, 1.0, low_open=True)
        _check_steps("pressure", self.pressure, 5e3, 1e6)
        if not isinstance(self.heat_input_told, bool):
            raise ValueError(f"Schedule.heat_input_told = {self.heat_input_told!r} must be true or false")
        for i, fault in enumerate(self.faults):
            if not isinstance(fault, SensorFault):
                raise ValueError(f"Schedule.faults[{i}] = {fault!r} is not a SensorFault")

    def change_times(self) -> list[float]:
        """Every time at which a plant input changes (set points excluded)."""
        return sorted({t for steps in (self.heat_input, self.efficiency, self.pressure) for t, _ in steps})

    def last_change(self) -> float | None:
        """The last disturbance or set-point change, or None."""
        times = [t for steps in (self.setpoint, self.heat_input, self.efficiency, self.pressure) for t, _ in steps]
        return max(times) if times else None
