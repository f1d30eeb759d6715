"""The controller interface, and output clamping with anti-windup.

The closed loop calls, once at the start of production and then once per sample::

    controller.start(measurement, estimate, setpoint, bias)   # at t_p; bias = flow in force
    flow = controller.update(measurement, estimate, setpoint, dt)

``measurement`` and ``estimate`` are the same records every estimator and controller sees
(:mod:`batchstill.signals`); ``dt`` is the sample interval [min] (the time since the previous
call); the returned flow [mol/min] is applied until the next call (zero-order hold).
"""

from __future__ import annotations

from typing import Annotated, Protocol, runtime_checkable

from ..signals import Estimate, Measurement
from ..settings import Real, configuration, setting


@runtime_checkable
class Controller(Protocol):
    """What the closed loop needs from a reflux (or any single-output) controller."""

    name: str

    def start(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, bias: float) -> None:
        """Initialise at the first sample of production (bumplessly, from ``bias``).

        Parameters
        ----------
        measurement : Measurement
            The instruments' first reading.
        estimate : Estimate or None
            The estimator's first estimate (None without an estimator).
        setpoint : float
            The set point in force [-].
        bias : float
            The manipulated flow in force [mol/min].
        """
        ...

    def update(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, dt: float) -> float:
        """The manipulated flow for the next control interval.

        Parameters
        ----------
        measurement : Measurement
            The instruments' reading now.
        estimate : Estimate or None
            The estimate now (None without an estimator).
        setpoint : float
            The set point in force [-].
        dt : float
            The control interval [min].

        Returns
        -------
        float
            The demanded flow [mol/min]; a value that is not a finite number is held by the loop.
        """
        ...


@configuration(None)
class OutputLimits:
    """Bounds of a manipulated flow [mol/min], ``low < high``."""

    low: Annotated[Real, setting("lower bound of the flow", "mol/min", ge=0.0, le=1e9)] = 0.0
    high: Annotated[Real, setting("upper bound of the flow, above low", "mol/min", gt=0.0, le=1e9)] = 225.0

    def __post_init__(self) -> None:
        if not self.low < self.high:
            raise ValueError(f"OutputLimits = ({self.low!r}, {self.high!r}) must satisfy 0 <= low < high")

    def clamp(self, value: float) -> float:
        return min(max(value, self.low), self.high)


class ConditionalIntegrator:
    """Integral of the error that stops integrating while the output is saturated and the
    error would drive it further into saturation (conditional integration anti-windup)."""

    def __init__(self, value: float = 0.0):
        self.value = value

    def candidate(self, error: float, dt: float) -> float:
        return self.value + error * dt

    def accept(self, candidate: float, raw: float, clamped: float, pushes_up: bool) -> None:
        """Keep ``candidate`` unless ``raw`` was clipped on the side the error pushes to."""
        saturated_high = raw > clamped and pushes_up
        saturated_low = raw < clamped and not pushes_up
        if not (saturated_high or saturated_low):
            self.value = candidate
