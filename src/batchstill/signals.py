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
