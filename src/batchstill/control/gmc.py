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

from ..signals import Estimate, Measurement
from .base import ConditionalIntegrator, OutputLimits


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
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"GMC {label} = {v!r} must be non-negative")
        if not (math.isfinite(plausible_factor) and plausible_factor > 1.0):
            raise ValueError(f"GMC plausible_factor = {plausible_factor!r} must exceed 1")
        self.K1, self.K2, self.limits = K1, K2, limits
        self.plausible_factor = plausible_factor
        self.integral = ConditionalIntegrator()
        self.output = float("nan")
        self.fallbacks = 0
        self.Vy_max = math.inf

    def start(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, bias: float) -> None:
        self.integral = ConditionalIntegrator()
        self.output = self.limits.clamp(bias)
        self.fallbacks = 0
        ref = (measurement.R + measurement.D) * measurement.x_D
        if not math.isfinite(ref) or ref <= 0:
            ref = (bias + (measurement.D if math.isfinite(measurement.D) else 0.0)) * measurement.x_D
        self.Vy_max = self.plausible_factor * ref if math.isfinite(ref) and ref > 0 else math.inf

    def usable(self, measurement: Measurement, estimate: Estimate | None) -> bool:
        """Whether the law may be applied: a valid, plausible estimate and a usable x_D."""
        return (estimate is not None and estimate.valid and estimate.Vy is not None
                and math.isfinite(estimate.Vy) and abs(estimate.Vy) <= self.Vy_max
                and math.isfinite(measurement.x_D) and measurement.x_D > 0.0
                and math.isfinite(measurement.m_D) and math.isfinite(measurement.D))

    def update(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, dt: float) -> float:
        m = measurement
        if not self.usable(m, estimate):
            self.fallbacks += 1
            return self.output
        e = setpoint - m.x_D
        cand = self.integral.candidate(e, dt)
        raw = (estimate.Vy - m.m_D * (self.K1 * e + self.K2 * cand)) / m.x_D - m.D
        out = self.limits.clamp(raw)
        # a positive error lowers R in this law: saturation at the low bound is "pushed" by e > 0
        self.integral.accept(cand, raw, out, pushes_up=e < 0)
        self.output = out
        return out
