"""The observers of the cascade controller ``cgmc_ase`` (docs/cgmc.md).

Two one-dimensional Farza observers (paper eqs. 5-9, the one
:class:`~batchstill.estimation.farza.FarzaObserver`) on balances that hold on a
mass-consistent plant, with the top tray's vapour written as the Murphree blend
``y_NT = (1 - E) y_(NT-1) + E y*(x_NT)`` at the column's nominal efficiency ``E``:

* **drum** (output x_D), ``m_D x_D' = V_NT (y_NT - x_D)``::

      x_D' = V_NT [theta_drum + E y*(x_NT) - x_D] / m_D,     theta_drum ~ (1 - E) y_(NT-1)

  so that ``V_NT y_NT = V_NT (theta_drum + E y*(x_NT))`` is estimated as well;

* **top tray** (output x_NT), ``m_NT x_NT' = R (x_D - x_NT) + V_(NT-1) y_(NT-1) - V_NT y_NT
  + (V_NT - V_(NT-1)) x_NT``, i.e. with V_(NT-1) ~ V_NT::

      x_NT' = [R (x_D - x_NT) + V_NT (theta_tray - E y*(x_NT))] / m_NT,   theta_tray ~ E y_(NT-1)

  with the nominal tray holdup ``m_NT`` (not measured).

The equilibrium term ``E y*(x_NT)`` is known (the mixture's VLE): it carries the tray's
self-regulation (a richer tray sends a richer vapour away) and the way the drum's feed
follows the tray, so that the unknowns are the slowly varying vapour from the tray below.
Both unknowns are compositions: scaled by the measured condensate V_NT, they do not jump
when the boil-up does (a heat-input step).  A mismatch of the efficiency (an efficiency
step) is absorbed by them.

Measurements: T_D and T_NT (the top-tray thermometer this observer adds to the paper's
instruments), the drum holdup m_D, the metered reflux R and the condensate V_NT = R + D +
dm_D/dt (the drum balance), and the column pressure where it is measured (``Measurement.P``):
each temperature is compensated to the sensor model's pressure, ``T - [T_bubble(x^, P) -
T_bubble(x^, P_nominal)]`` at the estimate x^, so that a pressure change is not read as a
composition change.  Both temperatures are low-pass filtered (first order, exact over
the sample), then turned into compositions linearly about the observers' estimates,
``x = x^ + (T - T_bubble(x^)) / (dT/dx)(x^)``: near the azeotrope the sensor model's
inversion is flat and clips at x_az, so that noise becomes a bias; the linearised reading
has none.  The drum observer's gain is scheduled on the noise of T_D measured from the
readings' second differences, ``alpha / (1 + sigma_T / noise_ref)``, and the temperature
filter engages with the noise (its time constant ``filter_time (1 - 1 / (1 + sigma / noise_ref))``
per sensor): a clean reading is not delayed.  Between two samples
each observer is integrated exactly with its data varying linearly (first-order hold), like
the paper's ASE.

Real instruments (docs/cgmc.md, "Calibration at total reflux"): a ``calibration`` at total
reflux takes the thermometers' and the gauge's offsets out of every reading and starts the
observer from the startup's filtered history; a reading that steps between two samples by
more than the model can explain (``jump_threshold``) is taken as a new offset of its
thermometer; and a channel whose reading is missing runs on its balance with its parameter
held (the estimate stays valid), its filter restarting from the estimate when the reading
returns.
"""

from __future__ import annotations

import math

import numpy as np

from ..signals import N_EST, Estimate, Measurement, estimate_from_array, measurement_array
from ..thermo.kernels import bubble_point_1, composition_from_temperature_ends
from ..thermo.mixture import Mixture
from ..thermo.sensor import SensorModel
from ..twins import compiled_twin
from . import kernels as K
from .calibration import Calibration
from .farza import FarzaObserver


def _variance(sd: float) -> float:
    """``sd**2`` [K^2], 0 for an unknown (NaN) noise."""
    return 0.0 if math.isnan(sd) else sd * sd


@compiled_twin()
class CascadeObserver:
    """Estimates theta_drum (and so V_NT·y_NT) and theta_tray from T_D, T_NT, m_D, R, V_NT.

    Parameters
    ----------
    mixture : Mixture
        Thermodynamic data of the sensor model and of the equilibrium term.
    pressure : float
        Pressure the sensor model assumes [Pa].
    efficiency : float
        Nominal Murphree efficiency of the top tray [-] (the column's design value).
    alpha_drum, alpha_tray : float
        Observer gains [1/min] (each channel ``e'' + 2 alpha e' + alpha^2 e = 0``).
    filter_time : float
        Time constant of the temperature filter [min] (0: none).
    tray_holdup : float
        Nominal top-tray holdup [mol].
    noise_ref : float or None
        Temperature noise [K] at which a reading's weight halves: the drum observer's gain and
        the filters are scheduled on it (None: no schedule).
    noise_ref_tray : float or None
        The same for the top-tray observer's gain (None: not scheduled).
    noise_memory : float
        Time over which the noise is measured [min].
    noise_lag : float
        Time lag of the second differences the noise is measured from [min] (the time between
        independent readings).
    calibration : Calibration, optional
        The thermometers' calibration at total reflux
        (:func:`batchstill.estimation.calibration.calibrate`): its corrected offsets are taken
        out of every T_D, T_NT and pressure reading, and the observer starts from its filtered
        temperatures and noise; None: no offsets, the first reading and no noise.
    jump_threshold : float or None
        The least step of T_D or T_NT between two samples [K] taken as a new offset of the
        thermometer (see :func:`batchstill.estimation.kernels._offset_jumps`); None: none.
    """

    name = "cascade_observer"

    def __init__(self, mixture: Mixture, pressure: float, *, efficiency: float, alpha_drum: float,
                 alpha_tray: float, filter_time: float, tray_holdup: float, noise_ref: float | None = None,
                 noise_ref_tray: float | None = None, noise_memory: float = 2.0, noise_lag: float = 0.1,
                 calibration: Calibration | None = None, jump_threshold: float | None = None):
        sm = SensorModel(mixture, pressure)
        self._packed, self.x_top, self._P = sm._packed, sm.x_top, pressure
        self.efficiency, self.filter_time, self.tray_holdup = efficiency, filter_time, tray_holdup
        self.noise_ref, self.noise_ref_tray = noise_ref, noise_ref_tray
        # the two one-dimensional Farza observers (their gains [2 alpha, alpha^2]); the data
        # they read is computed in the compiled step (batchstill.estimation.kernels)
        self.drum = FarzaObserver(1, f=lambda y, u, d: u[1] / u[0], g1=lambda y, u, d: 0.0, alpha=alpha_drum)
        self.tray = FarzaObserver(1, f=lambda y, u, d: u[1] / tray_holdup, g1=lambda y, u, d: 0.0, alpha=alpha_tray)
        hot, cold = reversed(sm.temperature_range)
        nan = math.nan
        self.calibration = calibration
        cal = [0.0, 0.0, nan, nan, 0.0, 0.0, 0.0]
        self.jump_threshold = jump_threshold
        if calibration is not None:
            d, t = calibration.of("T_D"), calibration.of("T_NT")
            cal = [d["corrected"], t["corrected"], d["start"], t["start"], _variance(d["noise"]),
                   _variance(t["noise"]), calibration.of("P")["corrected"]]
        cal.append(nan if jump_threshold is None else jump_threshold)
        self.par = np.concatenate([[pressure, sm.x_top, efficiency, filter_time, tray_holdup,
                                    nan if noise_ref is None else noise_ref,
                                    nan if noise_ref_tray is None else noise_ref_tray, noise_memory, noise_lag,
                                    self.drum._S_inv_CT[0, 0], self.drum._S_inv_CT[1, 0],
                                    self.tray._S_inv_CT[0, 0], self.tray._S_inv_CT[1, 0], hot, cold, *cal],
                                   self._packed])
        self.state = np.zeros(K.CO_N_STATE)
        self._est = np.full(N_EST, np.nan)
        self._started = False

    def y_star(self, x: float) -> float:
        """Equilibrium vapour of liquid ``x`` at the sensor model's pressure [-]."""
        return bubble_point_1(min(max(x, 0.0), 1.0), self._P, self._packed)[1]

    def compositions(self, T_D: float, T_NT: float) -> tuple[float, float]:
        """x_D, x_NT from temperatures through the sensor model."""
        hot, cold = self.par[K.CP_HOT], self.par[K.CP_COLD]
        inv = composition_from_temperature_ends
        return (inv(T_D, self._P, self._packed, self.x_top, hot, cold),
                inv(T_NT, self._P, self._packed, self.x_top, hot, cold))

    @property
    def weights(self) -> tuple[float, float]:
        """The readings' weights ``1 / (1 + sigma / noise_ref)`` (T_D, T_NT)."""
        return float(self.state[K.CO_W_D]), float(self.state[K.CO_W_T])

    @property
    def offsets(self) -> tuple[float, float]:
        """The offsets of T_D and T_NT found in production [K] (beyond the calibration's)."""
        return float(self.state[K.CO_OFF_D]), float(self.state[K.CO_OFF_T])

    @property
    def z_drum(self) -> np.ndarray:
        return self.state[K.CO_XD:K.CO_THD + 1].copy()

    @property
    def z_tray(self) -> np.ndarray:
        return self.state[K.CO_XNT:K.CO_THT + 1].copy()

    def start(self, measurement: Measurement) -> Estimate:
        K.cascade_obs_start(self.state, self.par, measurement_array(measurement), self._est)
        self._started = True
        return estimate_from_array(self._est)

    def update(self, measurement: Measurement) -> Estimate:
        if not self._started:
            raise RuntimeError("CascadeObserver.update called before start")
        if K.cascade_obs_update(self.state, self.par, measurement_array(measurement), self._est) < 0:
            raise ValueError(f"measurement time {measurement.t} is not after the previous one")
        return estimate_from_array(self._est)
