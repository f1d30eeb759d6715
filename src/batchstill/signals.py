"""The data that flows between the plant, the estimators and the controllers.

Plain immutable records (named tuples: cheap in the closed loop's hot path), so that any estimator or controller (the paper's, an EKF, an NMPC, an RL
policy) sees exactly the same thing: what the plant's instruments say, never its true state.
"""

from __future__ import annotations

from typing import NamedTuple


class Measurement(NamedTuple):
    """What the instruments report at time ``t`` (paper section 4.1.2).

    Compositions are not measured: ``x_D``, ``x_B`` and ``x_1`` come from the measured
    temperatures through the sensor model at the *nominal* pressure (an unknown pressure change
    therefore biases them).  ``R`` and ``D`` are the flow meters' readings: the flows applied
    over the sample interval that ends at ``t``.

    Attributes
    ----------
    t : float
        Time [min].
    T_D, T_B, T_1 : float
        Measured temperatures of the reflux drum, the still pot and tray 1 [K] (noise included).
    x_D, x_B, x_1 : float
        Compositions from the sensor model [-].
    m_D, m_B : float
        Drum and still holdups [mol].
    R, D : float
        Reflux and distillate flows in force just before ``t`` [mol/min].
    Q_R : float
        Heat input the estimator is told [kJ/min] (the nominal value unless a scenario says the
        estimator is informed of a change).
    pressure : float
        Pressure the sensor model assumes [Pa].
    T_NT, x_NT : float
        Measured temperature of the top tray [K] and its composition from the sensor model [-]:
        the thermometer the cascade controller adds (``cgmc_ase``); the paper's controllers do
        not use it.
    V_NT : float
        Condensate flow into the drum [mol/min]: the drum balance R + D + dm_D/dt from the
        flow meters and the level.
    P : float
        Measured column pressure [Pa] (noise ``measurement.noise.P``, faults ``sensor = "P"``);
        ``pressure`` is what the sensor model assumes, this is what the gauge reads.
    """

    t: float
    T_D: float
    T_B: float
    T_1: float
    x_D: float
    x_B: float
    x_1: float
    m_D: float
    m_B: float
    R: float
    D: float
    Q_R: float
    pressure: float
    T_NT: float = float("nan")
    x_NT: float = float("nan")
    V_NT: float = float("nan")
    P: float = float("nan")

    def with_flows(self, R: float, D: float) -> "Measurement":
        """The same reading with other flows."""
        return self._replace(R=R, D=D)


class Estimate(NamedTuple):
    """An estimator's output at time ``t``.

    ``Vy`` is the component vapour flow leaving the top tray V_NT·y_NT [mol/min], ``k_B`` the
    still-pot K-value y_B/x_B [-], ``x_D`` and ``x_B`` the estimated compositions [-].  An
    estimator that does not estimate a quantity leaves it ``None``; ``valid`` is False when the
    estimator knows its output cannot be trusted (a controller must then fall back).

    The cascade observer (:class:`batchstill.estimation.CascadeObserver`) also fills ``x_NT``
    (the top tray's composition [-]), ``theta_drum`` (y_NT - x_NT [-], the vapour's enrichment
    over the top tray's liquid) and ``theta_tray`` (the top tray's lumped vapour terms over
    V_NT [-]).

    Attributes
    ----------
    t : float
        Time of the estimate [min].
    Vy, k_B : float or None
        V_NT·y_NT [mol/min] and the still's K-value y_B/x_B [-].
    x_D, x_B : float or None
        Estimated drum and still compositions [-].
    valid : bool
        False when the estimate must not be followed.
    x_NT, theta_drum, theta_tray : float or None
        The cascade observer's top-tray composition [-] and parameters [-].
    noise : float or None
        The noise the estimator measures on the top-tray thermometer it reads [K] (the
        cascade observer's; a controller may schedule its gains on it).
    """

    t: float
    Vy: float | None = None
    k_B: float | None = None
    x_D: float | None = None
    x_B: float | None = None
    valid: bool = True
    x_NT: float | None = None
    theta_drum: float | None = None
    theta_tray: float | None = None
    noise: float | None = None


# -- the records as float vectors, for compiled code ----------------------------------------------

#: Positions of the :class:`Measurement` fields in its float vector (``np.array(measurement)``).
(M_T, M_TD, M_TB, M_T1, M_XD, M_XB, M_X1, M_MD, M_MB, M_R, M_D, M_QR, M_P, M_TNT, M_XNT,
 M_VNT, M_PM) = range(17)
N_MEAS = 17
#: Positions of the :class:`Estimate` fields in its float vector (None as NaN, valid as 0/1).
E_T, E_VY, E_KB, E_XD, E_XB, E_VALID, E_XNT, E_TD, E_TT, E_NOISE = range(10)
N_EST = 10


def measurement_array(m: Measurement):
    """``m`` as a float vector (positions ``M_*``)."""
    import numpy as np

    return np.array(m, dtype=float)


def estimate_array(e: Estimate | None):
    """``e`` as a float vector (positions ``E_*``; None fields NaN; no estimate: all NaN)."""
    import numpy as np

    if e is None:
        return np.full(N_EST, np.nan)
    return np.array([np.nan if v is None else float(v) for v in e], dtype=float)


def estimate_from_array(a) -> Estimate:
    """The :class:`Estimate` of a float vector (NaN fields None)."""
    import math

    def opt(v):
        v = float(v)
        return None if math.isnan(v) else v

    return Estimate(float(a[E_T]), opt(a[E_VY]), opt(a[E_KB]), opt(a[E_XD]), opt(a[E_XB]), bool(a[E_VALID] > 0.5),
                    opt(a[E_XNT]), opt(a[E_TD]), opt(a[E_TT]), opt(a[E_NOISE]))

