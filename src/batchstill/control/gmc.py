"""Generic model control of the distillate composition (Lee & Sullivan 1988; paper eq. 20).

    R = [theta1^ - m_D (K1 e + K2 int e dt)] / x_D - D,     e = x_Dsp - x_D

from the drum model ``x_D' = (V_NT y_NT - (R + D) x_D) / m_D`` (paper eq. 19, m_D taken
constant) and the estimate ``theta1^`` of ``V_NT y_NT``.  The output is clamped to its limits
with conditional-integration anti-windup.

Safe fallback: if the estimate is missing, marked invalid, or diverged (``|theta1^|`` above
``plausible_factor`` times the component vapour flow at the start, ``(R + D) x_D`` with the
flows metered at the start, i.e. the condensate), or the
measured x_D is not usable, the controller holds its last output computed from a usable
estimate instead of following a diverged one, and counts the fallback.  (A noisy estimate
that strays below zero for a moment is not "diverged": the law is applied and the reflux
clamps at its bound, as the paper's law would.)
"""

from __future__ import annotations

import math

import numpy as np

from ..signals import Estimate, Measurement, estimate_array, measurement_array
from ..twins import compiled_twin
from ..validation import is_finite
from . import kernels as K
from .base import ConditionalIntegrator, OutputLimits


@compiled_twin()
class GMCController:
    """The paper's GMC reflux law.

    Parameters
    ----------
    K1 : float
        Proportional tuning [1/min] (paper: 5.0).
    K2 : float
        Integral tuning [1/min^2] (paper: 0.0005).
    limits : OutputLimits
        Reflux bounds [mol/min].
    """

    name = "gmc"

    def __init__(self, *, K1: float = 5.0, K2: float = 0.0005, limits: OutputLimits = OutputLimits(),
                 plausible_factor: float = 5.0):
        for label, v in (("K1", K1), ("K2", K2)):
            if not (is_finite(v) and v >= 0.0):
                raise ValueError(f"GMC {label} = {v!r} must be non-negative")
        if not (is_finite(plausible_factor) and plausible_factor > 1.0):
            raise ValueError(f"GMC plausible_factor = {plausible_factor!r} must exceed 1")
        self.K1, self.K2, self.limits = float(K1), float(K2), limits
        self.plausible_factor = plausible_factor
        self.par = np.array([self.K1, self.K2, limits.low, limits.high, float(plausible_factor)])
        self.state = np.array([0.0, math.nan, 0.0, math.inf])

    output = property(lambda self: float(self.state[K.GMC_OUT]))
    fallbacks = property(lambda self: int(self.state[K.GMC_FALLBACKS]))
    Vy_max = property(lambda self: float(self.state[K.GMC_VYMAX]))

    @property
    def integral(self) -> ConditionalIntegrator:
        return ConditionalIntegrator(float(self.state[K.GMC_I]))

    def start(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, bias: float) -> None:
        K.gmc_start(self.state, self.par, measurement_array(measurement), float(setpoint), float(bias))

    def usable(self, measurement: Measurement, estimate: Estimate | None) -> bool:
        """Whether the law may be applied: a valid, plausible estimate and a usable x_D."""
        return bool(K.gmc_usable(self.state, measurement_array(measurement), estimate_array(estimate)))

    def update(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, dt: float) -> float:
        return float(K.gmc_update(self.state, self.par, measurement_array(measurement), estimate_array(estimate),
                                  float(setpoint), float(dt)))
