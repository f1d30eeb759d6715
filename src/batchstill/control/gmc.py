"""Generic model control of the distillate composition (Lee & Sullivan 1988; paper eq. 20).

    R = [theta1^ - m_D (K1 e + K2 int e dt)] / x_D - D,     e = x_Dsp - x_D

from the drum model ``x_D' = (V_NT y_NT - (R + D) x_D) / m_D`` (paper eq. 19, m_D taken
constant) and the estimate ``theta1^`` of ``V_NT y_NT``.  The output is clamped to its limits
with conditional-integration anti-windup.  If the estimate is missing or marked invalid the
controller holds its last output (a safe fallback rather than following a diverged estimate).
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

    def __init__(self, *, K1: float = 5.0, K2: float = 0.0005, limits: OutputLimits = OutputLimits()):
        for label, v in (("K1", K1), ("K2", K2)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"GMC {label} = {v!r} must be non-negative")
        self.K1, self.K2, self.limits = K1, K2, limits
        self.integral = ConditionalIntegrator()
        self.output = float("nan")
        self.fallbacks = 0

    def start(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, bias: float) -> None:
        self.integral = ConditionalIntegrator()
        self.output = self.limits.clamp(bias)
        self.fallbacks = 0

    def update(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, dt: float) -> float:
        m = measurement
        if estimate is None or not estimate.valid or estimate.Vy is None or not math.isfinite(estimate.Vy) \
                or m.x_D <= 0.0:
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
