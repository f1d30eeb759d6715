"""``cgmc_ase``: a physically consistent adaptive generic model controller (cascade).

The paper's GMC (eq. 20) inverts a drum model in which the reflux acts on x_D with the wrong
sign on a mass-consistent plant.  This controller keeps the paper's framework (GMC, Lee &
Sullivan 1988, with lumped unknowns estimated by Farza observers, paper eqs. 1-9) but writes
the models where the manipulated reflux acts with its true sign.  x_D has relative degree 2 in
R (R -> top tray -> drum), so the law is a cascade (derivation and tuning: docs/cgmc.md), with
the top tray's vapour the Murphree blend ``y_NT = theta_drum + E y*(x_NT)`` (``E`` the
column's nominal efficiency, ``y*`` the equilibrium vapour):

* **outer loop, reflux drum** (``m_D x_D' = V_NT (y_NT - x_D)``): GMC asks
  ``x_D' = r' + K1 e + K2 int e`` (e = x_Dsp - x_D, r' the set point's rate on a ramp, see
  :func:`~batchstill.control.kernels.setpoint_rate`), i.e. the top vapour
  ``y_NT* = x_D + m_D (r' + K1 e + K2 int e) / V_NT``, and so the top tray's target::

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
from typing import Annotated

import numpy as np

from ..signals import Estimate, Measurement, estimate_array, measurement_array
from ..thermo.mixture import Mixture
from ..twins import compiled_twin
from . import kernels as K
from ..estimation.farza import MIN_GAIN
from ..settings import Real, configuration, setting
from .base import ConditionalIntegrator, OutputLimits


#: Where the tuned defaults come from.
_TUNED = "batchstill tune cgmc_ase (docs/cgmc.md)"


@configuration("controller.cgmc")
class CascadeTuning:
    """Tuning of ``cgmc_ase``: the cascade GMC and its observers (docs/cgmc.md).  The defaults
    are ``batchstill tune cgmc_ase`` on the benchmark; :data:`CASCADE_DESIGN` is where it
    starts.  Near the azeotrope the inner gain grows as 1 / (x_D - x_NT); ``min_difference``
    bounds it.  With ``noise_ref`` the filter and the drum observer's gain follow the measured
    noise (a reading's weight halves at ``noise_ref``); ``None`` leaves them unscheduled.
    """

    K1: Annotated[Real, setting("cgmc outer (drum) GMC proportional tuning", "1/min", gt=0.0, le=1e3,
                                source=_TUNED)] = 0.55031
    K2: Annotated[Real, setting("cgmc outer GMC integral tuning", "1/min^2", ge=0.0, le=1e3, source=_TUNED)] = 0.0028297
    K3: Annotated[Real, setting("cgmc inner (top tray) GMC tuning", "1/min", gt=0.0, le=1e4, source=_TUNED)] = 8.5649
    alpha_drum: Annotated[Real, setting("gain of the drum observer", "1/min", ge=MIN_GAIN, le=1e4, source=_TUNED)] = 1.7424
    alpha_tray: Annotated[Real, setting("gain of the top-tray observer", "1/min", ge=MIN_GAIN, le=1e4,
                                        source=_TUNED)] = 12.230
    filter_time: Annotated[Real, setting("time constant of the filter on T_D and T_NT (0: none)", "min", ge=0.0,
                                         le=100.0, source=_TUNED)] = 0.18105
    tray_holdup: Annotated[Real, setting("nominal top-tray holdup (not measured)", "mol", gt=0.0, le=1e6)] = 27.0
    min_difference: Annotated[Real, setting("floor of x_D - x_NT in the inner law", "-", gt=0.0, le=1.0)] = 0.003
    K1_up: Annotated[Real | None, setting("outer proportional tuning while x_D is below its set point; leave "
                                          "out for K1", "1/min", gt=0.0, le=1e3, source=_TUNED)] = 0.51333
    noise_ref: Annotated[Real | None, setting("temperature noise at which a reading's weight halves (drum "
                                              "observer, filters); leave out for none", "K", gt=0.0, le=10.0,
                                              source=_TUNED)] = 0.0050205
    noise_ref_tray: Annotated[Real | None, setting("T_NT noise at which the top-tray observer's gain halves; "
                                                   "leave out for none", "K", gt=0.0, le=10.0,
                                                   source=_TUNED)] = 0.019251
    noise_ref_inner: Annotated[Real | None, setting("T_NT noise at which the inner loop's gain K3 halves and its "
                                                    "floor min_difference doubles; leave out for none", "K",
                                                    gt=0.0, le=10.0)] = None
    jump_threshold: Annotated[Real | None, setting("the least step of T_D or T_NT between two samples taken as a "
                                                   "new offset of the thermometer, not a change of the process "
                                                   "(also at least 6 noise deviations); leave out for none", "K",
                                                   gt=0.0, le=100.0)] = 0.03
    calibration_time: Annotated[Real, setting("the last minutes of the total-reflux startup over which T_D, T_NT "
                                              "and the pressure gauge are calibrated against the model (0: no "
                                              "calibration)",
                                              "min", ge=0.0, le=1e4)] = 20.0

    def observer(self, mixture: Mixture, pressure: float, efficiency: float, calibration=None):
        """The :class:`~batchstill.estimation.CascadeObserver` with these gains, for a column of
        nominal Murphree ``efficiency``, with the thermometers' ``calibration`` at total reflux
        (:func:`batchstill.estimation.calibration.calibrate`; None: none)."""
        from ..estimation.cascade import CascadeObserver

        return CascadeObserver(mixture, pressure, efficiency=efficiency, alpha_drum=self.alpha_drum,
                               alpha_tray=self.alpha_tray, filter_time=self.filter_time,
                               tray_holdup=self.tray_holdup, noise_ref=self.noise_ref,
                               noise_ref_tray=self.noise_ref_tray, calibration=calibration,
                               jump_threshold=self.jump_threshold)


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
                                    pressure, sm.x_top,
                                    math.nan if tn.noise_ref_inner is None else tn.noise_ref_inner], sm._packed])
        self.state = np.zeros(K.CG_N_STATE)
        self.state[[K.CG_OUT, K.CG_TARGET, K.CG_SP]] = math.nan

    output = property(lambda self: float(self.state[K.CG_OUT]))
    fallbacks = property(lambda self: int(self.state[K.CG_FALLBACKS]))
    target = property(lambda self: float(self.state[K.CG_TARGET]))
    setpoint_rate = property(lambda self: float(self.state[K.CG_RATE]))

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
