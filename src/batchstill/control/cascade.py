"""``cgmc_ase``: a physically consistent adaptive generic model controller (cascade).

The paper's GMC (eq. 20) inverts a drum model in which the reflux acts on x_D with the wrong
sign on a mass-consistent plant.  This controller keeps the paper's framework (GMC, Lee &
Sullivan 1988, with lumped unknowns estimated by Farza observers, paper eqs. 1-9) but writes
the models where the manipulated reflux acts with its true sign.  x_D has relative degree 2 in
R (R -> top tray -> drum), so the law is a cascade (derivation and tuning: docs/cgmc.md), with
the top tray's vapour the Murphree blend ``y_NT = theta_drum + E y*(x_NT)`` (``E`` the
column's nominal efficiency, ``y*`` the equilibrium vapour):

* **outer loop, reflux drum** (``m_D x_D' = V_NT (y_NT - x_D)``): GMC asks
  ``x_D' = K1 e + K2 int e`` (e = x_Dsp - x_D), i.e. the top vapour
  ``y_NT* = x_D + m_D (K1 e + K2 int e) / V_NT``, and so the top tray's target::

      x_NT* = y*^-1((y_NT* - theta_drum^) / E)

* **inner loop, top tray** (``m_NT x_NT' = R (x_D - x_NT) + V_NT (theta_tray - E y*(x_NT))``):
  GMC asks ``x_NT' = K3 (x_NT* - x_NT)``, which gives the reflux, with the right sign (the
  reflux is richer than the tray, x_D > x_NT, so more of it enriches the tray)::

      R = [m_NT K3 (x_NT* - x_NT) - V_NT (theta_tray^ - E y*(x_NT))] / max(x_D - x_NT, min_difference)

theta_drum, theta_tray, and the compositions x_D, x_NT come from the
:class:`~batchstill.estimation.CascadeObserver`.  The reflux is bounded by
``[0, min(R_max, V_NT)]``: the controller is designed for a drum that the level loop holds,
and more reflux than the condensate V_NT would drain it; the integral stops while the output
is held at a bound the error pushes it into (conditional integration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..signals import Estimate, Measurement, estimate_array, measurement_array
from ..thermo.mixture import Mixture
from ..twins import compiled_twin
from . import kernels as K
from ..validation import check_range, check_types
from .base import ConditionalIntegrator, OutputLimits


@dataclass(frozen=True)
class CascadeTuning:
    """Tuning of ``cgmc_ase``: the cascade GMC and its observers (docs/cgmc.md).  The defaults
    are ``batchstill tune cgmc_ase`` on the benchmark; :data:`CASCADE_DESIGN` is where it
    starts.

    Parameters
    ----------
    K1 : float
        Outer GMC proportional tuning [1/min].
    K2 : float
        Outer GMC integral tuning [1/min^2].
    K3 : float
        Inner GMC tuning [1/min]: the top tray's desired approach rate to its target.
    alpha_drum : float
        Gain of the drum observer [1/min].
    alpha_tray : float
        Gain of the top-tray observer [1/min].
    filter_time : float
        Time constant of the first-order filter on T_D and T_NT under noise [min] (0: none);
        with ``noise_ref`` it engages with the measured noise.
    tray_holdup : float
        Nominal top-tray holdup m_NT [mol] (not measured).
    min_difference : float
        Floor of x_D - x_NT in the inner law [-]: near the azeotrope the inner gain grows as
        1 / (x_D - x_NT); the floor bounds it.
    K1_up : float or None
        Outer proportional tuning while x_D is below its set point [1/min] (None: K1).
    noise_ref : float or None
        Temperature noise [K] at which a reading's weight halves; the filter and the drum
        observer's gain follow the weight (None: no schedule, the filter always on).
    noise_ref_tray : float or None
        The same for the top-tray observer's gain (None: not scheduled).
    """

    K1: float = 0.55031
    K2: float = 0.0028297
    K3: float = 8.5649
    alpha_drum: float = 1.7424
    alpha_tray: float = 12.230
    filter_time: float = 0.18105
    tray_holdup: float = 27.0
    min_difference: float = 0.003
    K1_up: float | None = 0.51333
    noise_ref: float | None = 0.0050205
    noise_ref_tray: float | None = 0.019251

    def __post_init__(self) -> None:
        check_types(self)
        check_range("CascadeTuning.K1", self.K1, 0.0, 1e3, low_open=True, unit="1/min")
        check_range("CascadeTuning.K2", self.K2, 0.0, 1e3, unit="1/min^2")
        check_range("CascadeTuning.K3", self.K3, 0.0, 1e4, low_open=True, unit="1/min")
        check_range("CascadeTuning.alpha_drum", self.alpha_drum, 0.0, 1e4, low_open=True, unit="1/min")
        check_range("CascadeTuning.alpha_tray", self.alpha_tray, 0.0, 1e4, low_open=True, unit="1/min")
        check_range("CascadeTuning.filter_time", self.filter_time, 0.0, 100.0, unit="min")
        check_range("CascadeTuning.tray_holdup", self.tray_holdup, 0.0, 1e6, low_open=True, unit="mol")
        check_range("CascadeTuning.min_difference", self.min_difference, 0.0, 1.0, low_open=True)
        if self.K1_up is not None:
            check_range("CascadeTuning.K1_up", self.K1_up, 0.0, 1e3, low_open=True, unit="1/min")
        for name in ("noise_ref", "noise_ref_tray"):
            if getattr(self, name) is not None:
                check_range(f"CascadeTuning.{name}", getattr(self, name), 0.0, 10.0, low_open=True, unit="K")

    def observer(self, mixture: Mixture, pressure: float, efficiency: float):
        """The :class:`~batchstill.estimation.CascadeObserver` with these gains, for a column of
        nominal Murphree ``efficiency``."""
        from ..estimation.cascade import CascadeObserver

        return CascadeObserver(mixture, pressure, efficiency=efficiency, alpha_drum=self.alpha_drum,
                               alpha_tray=self.alpha_tray, filter_time=self.filter_time,
                               tray_holdup=self.tray_holdup, noise_ref=self.noise_ref,
                               noise_ref_tray=self.noise_ref_tray)


#: The design point of docs/cgmc.md (from the column's time scales), where tuning starts.
CASCADE_DESIGN = CascadeTuning(K1=0.5, K2=0.005, K3=10.0, alpha_drum=1.0, alpha_tray=3.0, filter_time=0.3,
                               tray_holdup=27.0, min_difference=0.003, K1_up=0.5, noise_ref=0.005,
                               noise_ref_tray=0.02)


@compiled_twin()
class CascadeGMC:
    """The cascade adaptive GMC of ``cgmc_ase`` (see the module docstring); it needs the
    estimate of a :class:`~batchstill.estimation.CascadeObserver`.

    Parameters
    ----------
    mixture : Mixture
        Thermodynamic data of the equilibrium term.
    pressure : float
        Pressure of the equilibrium term [Pa] (the sensor model's).
    efficiency : float
        Nominal Murphree efficiency of the top tray [-].
    tuning : CascadeTuning
    limits : OutputLimits
        Reflux bounds [mol/min]; the condensate V_NT is a further upper bound.
    """

    name = "cgmc"

    def __init__(self, mixture: Mixture, pressure: float, efficiency: float, *,
                 tuning: CascadeTuning = CascadeTuning(), limits: OutputLimits = OutputLimits()):
        from ..thermo.sensor import SensorModel

        sm = SensorModel(mixture, pressure)
        self.efficiency = efficiency
        self.tuning, self.limits = tuning, limits
        tn = tuning
        self.par = np.concatenate([[tn.K1, tn.K2, tn.K3, math.nan if tn.K1_up is None else tn.K1_up,
                                    tn.tray_holdup, tn.min_difference, limits.low, limits.high, efficiency,
                                    pressure, sm.x_top], sm._packed])
        self.state = np.array([0.0, math.nan, 0.0, math.nan])

    output = property(lambda self: float(self.state[K.CG_OUT]))
    fallbacks = property(lambda self: int(self.state[K.CG_FALLBACKS]))
    target = property(lambda self: float(self.state[K.CG_TARGET]))

    @property
    def integral(self) -> ConditionalIntegrator:
        return ConditionalIntegrator(float(self.state[K.CG_I]))

    @staticmethod
    def usable(measurement: Measurement, estimate: Estimate | None) -> bool:
        """A valid cascade estimate and usable drum readings."""
        return bool(K.cascade_usable(measurement_array(measurement), estimate_array(estimate)))

    def start(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, bias: float) -> None:
        K.cascade_start(self.state, self.par, measurement_array(measurement), float(setpoint), float(bias))

    def update(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, dt: float) -> float:
        return float(K.cascade_update(self.state, self.par, measurement_array(measurement),
                                      estimate_array(estimate), float(setpoint), float(dt)))
