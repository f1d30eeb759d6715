"""PI controllers: the reflux composition controller (paper eq. 26) and the drum level
controller (paper eq. 27)."""

from __future__ import annotations

import math

from ..signals import Estimate, Measurement
from .base import ConditionalIntegrator, OutputLimits


class PIController:
    """Positional PI ``u = bias + K_c (e + I / tau_i)`` with clamping and anti-windup.

    ``e = setpoint - measured`` for a direct-acting loop (``direction = +1``: more output when
    the measurement is below its set point), ``e = measured - setpoint`` for a reverse-acting
    one (``direction = -1``).  ``K_c`` is the magnitude of the gain.  The start is bumpless:
    the integral is initialised so that the first output equals the bias.  Without a usable
    reading (NaN) the output is held and the integral left alone (counted in ``fallbacks``).

    Parameters
    ----------
    gain : float
        |K_c| [output unit per measurement unit].
    integral_time : float
        tau_i [min].
    limits : OutputLimits
        Output bounds.
    direction : {+1, -1}
        Action direction (see above).
    measured : callable ``Measurement -> float``
        Which measured value is controlled.
    ceiling : callable ``Measurement -> float`` or None
        A further upper bound read from the measurement each sample (e.g. the condensate
        ``m.V_NT``, so that a reflux controller never asks more than the drum receives); the
        anti-windup knows it.
    """

    def __init__(self, *, gain: float, integral_time: float, limits: OutputLimits,
                 direction: int = 1, measured=lambda m: m.x_D, name: str = "pi", ceiling=None):
        if not (math.isfinite(gain) and gain >= 0.0):
            raise ValueError(f"PI gain = {gain!r} must be a non-negative number (its magnitude)")
        if not (math.isfinite(integral_time) and integral_time > 0.0):
            raise ValueError(f"PI integral_time = {integral_time!r} min must be positive")
        if direction not in (1, -1):
            raise ValueError(f"PI direction = {direction!r} must be +1 or -1")
        self.gain, self.integral_time, self.limits = gain, integral_time, limits
        self.direction, self.measured, self.name, self.ceiling = direction, measured, name, ceiling
        self.bias = 0.0
        self.integral = ConditionalIntegrator()
        self.output = float("nan")
        self.fallbacks = 0

    def error(self, measurement: Measurement, setpoint: float) -> float:
        return self.direction * (setpoint - self.measured(measurement))

    def start(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, bias: float) -> None:
        self.bias = bias
        # bumpless: e0 + I0 / tau_i = 0
        self.integral = ConditionalIntegrator(-self.error(measurement, setpoint) * self.integral_time)
        self.output = self.limits.clamp(bias)

    def update(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, dt: float) -> float:
        e = self.error(measurement, setpoint)
        if not math.isfinite(e):  # no usable reading: hold the output, leave the integral alone
            self.fallbacks += 1
            return self.output
        cand = self.integral.candidate(e, dt)
        raw = self.bias + self.gain * (e + cand / self.integral_time)
        out = self.limits.clamp(raw)
        if self.ceiling is not None:
            c = self.ceiling(measurement)
            if math.isfinite(c) and out > c:
                out = max(c, self.limits.low)
        self.integral.accept(cand, raw, out, pushes_up=e > 0)
        self.output = out
        return out


def level_controller(*, gain: float, integral_time: float, limits: OutputLimits) -> PIController:
    """Drum level PI on the distillate (paper eq. 27), reverse acting: D rises with m_D.

    The paper writes ``e_D = m_Dsp - m_D`` with ``K_cD > 0``, which would lower D when the drum
    is too full; we use the physically correct direction (see docs/deviations.md).
    """
    return PIController(gain=gain, integral_time=integral_time, limits=limits, direction=-1,
                        measured=lambda m: m.m_D, name="level")
