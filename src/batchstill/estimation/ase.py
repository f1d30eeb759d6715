"""The adaptive state estimator (ASE) of the paper (eqs. 23-25).

Two decoupled Farza observers on the predictor model of the reflux drum and the still pot:

* subsystem 1, states ``(x_D, theta1 = V_NT y_NT)``::

      x^_D' = (theta1^ - (R + D) x_D) / m_D - 2 alpha1 (x^_D - x_D)
      theta1^' = -alpha2^2 m_D (x^_D - x_D)

* subsystem 2, states ``(x_B, theta2 = k_B)``::

      x^_B' = (L_1 (x_1 - x_B) + V_B x_B - V_B x_B theta2^) / m_B - 2 alpha3 (x^_B - x_B)
      theta2^' = +alpha4^2 m_B / (V_B x_B) (x^_B - x_B)

with the paper's tuning alpha = 200, 50, 30, 60 [1/min].  Between two samples the observer is
integrated exactly with the measured signals varying linearly between the two readings
(first-order hold) and the flows as metered over the interval: at these gains (time constants
of 1/400 to 1/30 min) a zero-order hold of the readings would let theta relax, within each
0.1 min sample, to the value that makes the held composition stationary.  ``V_B`` and ``L_1`` are what the
estimator can know: the still energy balance at the heat input it is told, with
``L_1 = V_B - D`` (paper eq. 10) and enthalpies from the measured compositions and
temperatures (the vapour taken in equilibrium with the measured x_B)::

      V_B (H_B - h_B) = Q_R + L_1 (h_1 - h_B)  =>  V_B = (Q_R - D (h_1 - h_B)) / (H_B - h_1)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np

from ..signals import Estimate, Measurement
from ..thermo.kernels import bubble_T_y, liquid_enthalpy_1, vapor_enthalpy_1
from ..thermo.mixture import Mixture
from ..validation import check_range
from .farza import FarzaObserver


#: Drum predictors of the ASE (see :class:`ASETuning`).
DRUM_TERMS = ("paper", "holdup_corrected")


@dataclass(frozen=True)
class ASETuning:
    """Gains of the ASE [1/min] (paper section 4.1.2: 200, 50, 30, 60) and its drum predictor.

    ``drum_term``: ``"paper"`` is eq. 24, ``m_D x_D' = theta1 - (R + D) x_D``, which omits the
    ``x_D dm_D/dt`` term (on a drum whose holdup moves, theta1 then settles on
    V_NT y_NT - x_D dm_D/dt); ``"holdup_corrected"`` adds it from the measured holdup,
    ``m_D x_D' = theta1 - (R + D) x_D - x_D dm_D/dt``, exact on a mass-consistent drum.
    """

    alpha1: float = 200.0
    alpha2: float = 50.0
    alpha3: float = 30.0
    alpha4: float = 60.0
    drum_term: Literal["paper", "holdup_corrected"] = "paper"

    def __post_init__(self) -> None:
        for name in ("alpha1", "alpha2", "alpha3", "alpha4"):
            check_range(f"ASETuning.{name}", getattr(self, name), 0.0, 1e5, low_open=True, unit="1/min")
        if self.drum_term not in DRUM_TERMS:
            raise ValueError(f"ASETuning.drum_term = {self.drum_term!r} is not one of {DRUM_TERMS}")


@nb.njit(cache=True)
def _still_flows(x_B, x_1, T_B, T_1, D, Q_R, P, packed):
    x_B = min(max(x_B, 0.0), 1.0)
    y_B = bubble_T_y(x_B, P, packed)[1]
    h_B = liquid_enthalpy_1(x_B, T_B, packed)
    h_1 = liquid_enthalpy_1(min(max(x_1, 0.0), 1.0), T_1, packed)
    H_B = vapor_enthalpy_1(y_B, T_B, packed)
    V_B = (Q_R - D * (h_1 - h_B)) / (H_B - h_1)
    return V_B, V_B - D


def still_flows(mixture: Mixture, packed: np.ndarray, m: Measurement) -> tuple[float, float]:
    """``(V_B, L_1)`` [mol/min] from the still energy balance at the heat input ``m.Q_R``
    (``mixture`` packed as ``packed``), the vapour in equilibrium with the measured x_B."""
    return _still_flows(m.x_B, m.x_1, m.T_B, m.T_1, m.D, m.Q_R, m.pressure, packed)


class AdaptiveStateEstimator:
    """The paper's ASE: estimates V_NT·y_NT and k_B from x_D, x_B, x_1 (sensor model).

    Parameters
    ----------
    mixture : Mixture
        Thermodynamic data the estimator uses for its still energy balance.
    Vy0, kB0 : float
        Initial estimates of V_NT·y_NT [mol/min] and k_B [-].
    tuning : ASETuning
        The four gains.
    """

    name = "ase"

    def __init__(self, mixture: Mixture, *, Vy0: float, kB0: float, tuning: ASETuning = ASETuning()):
        for label, v, lo, hi in (("Vy0", Vy0, 0.0, 1e6), ("kB0", kB0, 0.0, 1e3)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v < hi):
                raise ValueError(f"{label} = {v!r} is outside the allowed range [{lo}, {hi})")
        self.mixture = mixture
        self._packed = mixture.packed()
        self.tuning = tuning
        self.Vy0, self.kB0 = float(Vy0), float(kB0)
        # y = the measured composition, u = the Measurement, d = the drum holdup's rate dm_D/dt
        # [mol/min] (top; 0 for the paper's eq. 24) or (V_B, L_1) from still_flows (bottom)
        self.top = FarzaObserver(
            1, f=lambda y, m, d: 1.0 / m.m_D,
            g1=lambda y, m, d: -(m.R + m.D + d) * m.x_D / m.m_D,
            alpha=tuning.alpha1, alpha_theta=tuning.alpha2)
        self.bottom = FarzaObserver(
            1, f=lambda y, m, d: -d[0] * m.x_B / m.m_B,
            g1=lambda y, m, d: (d[1] * (m.x_1 - m.x_B) + d[0] * m.x_B) / m.m_B,
            alpha=tuning.alpha3, alpha_theta=tuning.alpha4)
        self.z_top = np.zeros(2)
        self.z_bottom = np.zeros(2)
        self.t = float("nan")
        self._prev: Measurement | None = None
        self._fresh = True  # False while readings are missing (the estimate is only held)

    def _estimate(self) -> Estimate:
        (xd, vy), (xb, kb) = self.z_top.tolist(), self.z_bottom.tolist()
        # finite (not diverged) and computed from the latest readings; a noisy estimate may
        # stray below zero for a moment and is still the observer's output
        ok = all(map(math.isfinite, (xd, vy, xb, kb))) and self._fresh
        return Estimate(self.t, vy, kb, xd, xb, ok)

    @property
    def estimate(self) -> Estimate:
        return self._estimate()

    def start(self, measurement: Measurement) -> Estimate:
        self.t = measurement.t
        self.z_top = np.array([measurement.x_D, self.Vy0])
        self.z_bottom = np.array([measurement.x_B, self.kB0])
        self._prev = measurement
        return self._estimate()

    def update(self, measurement: Measurement) -> Estimate:
        if self._prev is None:
            raise RuntimeError("AdaptiveStateEstimator.update called before start")
        m1 = measurement
        h = m1.t - self._prev.t
        if not h > 0:
            raise ValueError(f"measurement time {m1.t} is not after the previous one {self._prev.t}")
        self.t = m1.t
        used = (m1.x_D, m1.x_B, m1.x_1, m1.T_B, m1.T_1, m1.m_D, m1.m_B, m1.R, m1.D, m1.Q_R)
        if not all(map(math.isfinite, used)) or min(m1.x_B, m1.m_B, m1.m_D) <= 0.0:
            # a reading is missing, or f(y) is singular: hold the estimate (marked invalid) and
            # integrate from the last good reading when the readings return
            self._fresh = False
            return self._estimate()
        m0 = self._prev.with_flows(m1.R, m1.D)  # the flows metered over the interval
        d0 = still_flows(self.mixture, self._packed, m0)
        d1 = still_flows(self.mixture, self._packed, m1)
        if not (d0[0] > 0.0 and d1[0] > 0.0 and math.isfinite(d0[1]) and math.isfinite(d1[1])):
            self._fresh = False  # no boil-up: k_B is not observable; hold
            return self._estimate()
        self._prev = m1
        self._fresh = True
        # the drum holdup's rate over the interval, from the measured holdups
        mdot = (m1.m_D - m0.m_D) / h if self.tuning.drum_term == "holdup_corrected" else 0.0
        self.z_top = self.top.step(self.z_top, m0.x_D, m0, mdot, h, end=(m1.x_D, m1, mdot))
        self.z_bottom = self.bottom.step(self.z_bottom, m0.x_B, m0, d0, h, end=(m1.x_B, m1, d1))
        return self._estimate()
