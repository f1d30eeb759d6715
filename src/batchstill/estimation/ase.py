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

from typing import Annotated, Literal

import numpy as np

from ..signals import N_EST, Estimate, Measurement, estimate_from_array, measurement_array
from ..thermo.mixture import Mixture
from ..twins import compiled_twin
from ..settings import Real, configuration, setting
from ..validation import is_finite
from .farza import MIN_GAIN, FarzaObserver
from .kernels import ASE_N_STATE, ASE_PREV, ASE_TH1, ASE_TH2, ASE_XB, ASE_XD, ase_start, ase_update
from .kernels import still_flows as _still_flows_kernel


#: Drum predictors of the ASE (see :class:`ASETuning`).
DRUM_TERMS = ("paper", "holdup_corrected")


@configuration("estimator")
class ASETuning:
    """Gains of the ASE (paper section 4.1.2: 200, 50, 30, 60 1/min) and its drum predictor.

    ``drum_term``: ``"paper"`` is eq. 24, ``m_D x_D' = theta1 - (R + D) x_D``, which omits the
    ``x_D dm_D/dt`` term (on a drum whose holdup moves, theta1 then settles on
    V_NT y_NT - x_D dm_D/dt); ``"holdup_corrected"`` adds it from the measured holdup,
    ``m_D x_D' = theta1 - (R + D) x_D - x_D dm_D/dt``, exact on a mass-consistent drum.
    """

    alpha1: Annotated[Real, setting("gain of the x_D correction", "1/min", ge=MIN_GAIN, le=1e5,
                                    source="paper section 4.1.2")] = 200.0
    alpha2: Annotated[Real, setting("gain of the V_NT*y_NT correction", "1/min", ge=MIN_GAIN, le=1e5,
                                    source="paper section 4.1.2")] = 50.0
    alpha3: Annotated[Real, setting("gain of the x_B correction", "1/min", ge=MIN_GAIN, le=1e5,
                                    source="paper section 4.1.2")] = 30.0
    alpha4: Annotated[Real, setting("gain of the k_B correction", "1/min", ge=MIN_GAIN, le=1e5,
                                    source="paper section 4.1.2")] = 60.0
    drum_term: Annotated[Literal[DRUM_TERMS], setting(
        '"paper" (eq. 24) or "holdup_corrected" (adds x_D dm_D/dt from the measured holdup)')] = "paper"


def still_flows(mixture: Mixture, packed: np.ndarray, m: Measurement) -> tuple[float, float]:
    """``(V_B, L_1)`` [mol/min] from the still energy balance at the heat input ``m.Q_R``
    (``mixture`` packed as ``packed``), the vapour in equilibrium with the measured x_B."""
    return _still_flows_kernel(m.x_B, m.x_1, m.T_B, m.T_1, m.D, m.Q_R, m.pressure, packed)


@compiled_twin()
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
            if not (is_finite(v) and lo <= v < hi):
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
        # the compiled step (one source with the compiled closed loop): two one-dimensional
        # Farza observers with these instances' gains [2 alpha, alpha_theta^2]
        self.par = np.concatenate([[self.top._S_inv_CT[0, 0], self.top._S_inv_CT[1, 0],
                                    self.bottom._S_inv_CT[0, 0], self.bottom._S_inv_CT[1, 0],
                                    1.0 if tuning.drum_term == "holdup_corrected" else 0.0], self._packed])
        self.state = np.full(ASE_N_STATE, np.nan)
        self._est = np.full(N_EST, np.nan)
        self._started = False

    @property
    def z_top(self) -> np.ndarray:
        """(x_D^, theta1^ = V_NT·y_NT^)."""
        return self.state[ASE_XD:ASE_TH1 + 1].copy()

    @property
    def z_bottom(self) -> np.ndarray:
        """(x_B^, theta2^ = k_B^)."""
        return self.state[ASE_XB:ASE_TH2 + 1].copy()

    @property
    def estimate(self) -> Estimate:
        return estimate_from_array(self._est)

    def start(self, measurement: Measurement) -> Estimate:
        ase_start(self.state, self.par, measurement_array(measurement), self.Vy0, self.kB0, self._est)
        self._started = True
        return estimate_from_array(self._est)

    def update(self, measurement: Measurement) -> Estimate:
        if not self._started:
            raise RuntimeError("AdaptiveStateEstimator.update called before start")
        if ase_update(self.state, self.par, measurement_array(measurement), self._est) < 0:
            raise ValueError(f"measurement time {measurement.t} is not after the previous one "
                             f"{self.state[ASE_PREV]}")
        return estimate_from_array(self._est)
