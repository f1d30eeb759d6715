"""PI controllers: the reflux composition controller (paper eq. 26) and the drum level
controller (paper eq. 27)."""

from __future__ import annotations

import math

import numpy as np

from ..signals import Estimate, Measurement
from ..twins import compiled_twin
from ..validation import is_finite, is_real
from . import kernels as K
from .base import ConditionalIntegrator, OutputLimits


def _field(name: str):
    if name not in Measurement._fields:
        raise ValueError(f"{name!r} is not a Measurement field ({', '.join(Measurement._fields)})")
    return lambda m: getattr(m, name)


@compiled_twin()
class PIController:
    """Positional PI ``u = bias + K_c (e + I / tau_i)`` with clamping and anti-windup.

    ``e = setpoint - measured`` for a direct-acting loop (``direction = +1``: more output when
    the measurement is below its set point), ``e = measured - setpoint`` for a reverse-acting
    one (``direction = -1``).  ``K_c`` is the magnitude of the gain.  The start is bumpless:
    the integral is initialised so that the first output equals the bias.  Without a usable
    reading (NaN) the output is held and the integral left alone (counted in ``fallbacks``).
    The law is the compiled :func:`batchstill.control.kernels.pi_update`.

    Parameters
    ----------
    gain : float
        ``|K_c|`` [output unit per measurement unit].
    integral_time : float
        tau_i [min].
    limits : OutputLimits
        Output bounds.
    direction : {+1, -1}
        Action direction (see above).
    measured : str or callable ``Measurement -> float``
        Which measured value is controlled: a :class:`~batchstill.signals.Measurement` field
        name (``"x_D"``) or a function.
    ceiling : str, callable ``Measurement -> float`` or None
        A further upper bound read from the measurement each sample (e.g. the condensate
        ``"V_NT"``, so that a reflux controller never asks more than the drum receives); the
        anti-windup knows it.
    """

    def __init__(self, *, gain: float, integral_time: float, limits: OutputLimits,
                 direction: int = 1, measured="x_D", name: str = "pi", ceiling=None):
        for label, v in (("gain", gain), ("integral_time", integral_time)):
            if not is_real(v):
                raise ValueError(f"PI {label} = {v!r} must be a number")
        if not (is_finite(gain) and gain >= 0.0):
            raise ValueError(f"PI gain = {gain!r} must be a non-negative number (its magnitude)")
        if not (is_finite(integral_time) and integral_time > 0.0):
            raise ValueError(f"PI integral_time = {integral_time!r} min must be positive")
        if direction not in (1, -1) or isinstance(direction, bool):
            raise ValueError(f"PI direction = {direction!r} must be +1 or -1")
        self.gain, self.integral_time, self.limits = float(gain), float(integral_time), limits
        self.direction, self.name = direction, name
        self.measured_field = measured if isinstance(measured, str) else None
        self.measured = _field(measured) if isinstance(measured, str) else measured
        self.ceiling_field = ceiling if isinstance(ceiling, str) else None
        self.ceiling = _field(ceiling) if isinstance(ceiling, str) else ceiling
        self.par = np.array([self.gain, self.integral_time, limits.low, limits.high, float(direction)])
        self.state = np.array([0.0, 0.0, math.nan, 0.0])

    bias = property(lambda self: float(self.state[K.PI_BIAS]))
    output = property(lambda self: float(self.state[K.PI_OUT]))
    fallbacks = property(lambda self: int(self.state[K.PI_FALLBACKS]))

    @property
    def integral(self) -> ConditionalIntegrator:
        """The integral of the error (a copy)."""
        return ConditionalIntegrator(float(self.state[K.PI_I]))

    def error(self, measurement: Measurement, setpoint: float) -> float:
        return self.direction * (setpoint - self.measured(measurement))

    def start(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, bias: float) -> None:
        K.pi_start(self.state, self.par, float(self.measured(measurement)), float(setpoint), float(bias))

    def update(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, dt: float) -> float:
        c = math.nan if self.ceiling is None else float(self.ceiling(measurement))
        return float(K.pi_update(self.state, self.par, float(self.measured(measurement)), c, float(setpoint),
                                 float(dt)))


def level_controller(*, gain: float, integral_time: float, limits: OutputLimits) -> PIController:
    """Drum level PI on the distillate (paper eq. 27), reverse acting: D rises with m_D.

    The paper writes ``e_D = m_Dsp - m_D`` with ``K_cD > 0``, which would lower D when the drum
    is too full; we use the physically correct direction (see docs/deviations.md).

    Parameters
    ----------
    gain : float
        K_cD [mol/min per mol], its magnitude.
    integral_time : float
        tau_D [min].
    limits : OutputLimits
        Bounds of the distillate [mol/min].

    Returns
    -------
    PIController
        Measuring ``m_D`` and setting D.
    """
    return PIController(gain=gain, integral_time=integral_time, limits=limits, direction=-1,
                        measured="m_D", name="level")
