"""Simulation results as labelled data, and the conservation check."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..column.config import Charge, Column
from ..column.layout import (I_L, I_T, I_V, I_X, I_Y, S_D, S_DRUM_LIMIT, S_KB,
                             S_R, U_EFF, U_P, U_QR)


def table_names(column: Column) -> list[str]:
    """The column names of :func:`algebraic_table` for ``column``, in order."""
    ns = column.n_stages
    return (["t_min"] + [f"m_{k}" for k in range(ns)] + [f"x_{k}" for k in range(ns)] + [f"T_{k}" for k in range(ns)]
            + ["R", "D", "Q_R", "P_Pa", "efficiency", "V_NT", "y_NT", "Vy", "V_B", "L_1", "k_B", "drum_limit",
               "receiver_mol", "receiver_x", "ethanol_mol"])


def algebraic_block(column: Column, t: np.ndarray, y: np.ndarray, u: np.ndarray, internals) -> np.ndarray:
    """The values of :func:`algebraic_table` as one float array (rows x :func:`table_names`),
    without the table: what a caller that only reads a few columns needs."""
    ns, nt = column.n_stages, column.n_trays
    n = len(t)
    u = np.asarray(u, dtype=float)
    out, scal = internals
    # one float block (faster to build and to read than a column-by-column frame)
    block = np.empty((n, 1 + 3 * ns + 15))
    block[:, 0] = t
    block[:, 1:1 + ns] = y[:, :ns]
    block[:, 1 + ns:1 + 2 * ns] = out[:, I_X, :]
    block[:, 1 + 2 * ns:1 + 3 * ns] = out[:, I_T, :]
    c = 1 + 3 * ns
    rec = y[:, 2 * ns]
    V_NT, y_NT = out[:, I_V, nt], out[:, I_Y, nt]
    for j, col in enumerate((scal[:, S_R], scal[:, S_D], u[:, U_QR], u[:, U_P], u[:, U_EFF], V_NT, y_NT, V_NT * y_NT,
                             out[:, I_V, 0], out[:, I_L, 1], scal[:, S_KB], scal[:, S_DRUM_LIMIT], rec,
                             np.divide(y[:, 2 * ns + 1], rec, out=np.zeros(n), where=rec > 0),
                             y[:, ns:2 * ns].sum(axis=1) + y[:, 2 * ns + 1])):
        block[:, c + j] = col
    return block


def algebraic_table(column: Column, t: np.ndarray, y: np.ndarray, u: np.ndarray, internals) -> pd.DataFrame:
    """The output columns for states ``y`` (rows) at times ``t`` with inputs ``u`` (rows).

    Columns: ``t_min``; per stage k = 0..NT+1 ``m_k`` [mol], ``x_k``, ``T_k`` [K]; ``R``, ``D``
    [mol/min], ``Q_R`` [kJ/min], ``P_Pa``, ``efficiency``, ``V_NT`` [mol/min], ``y_NT``,
    ``Vy`` [mol/min], ``V_B`` [mol/min], ``L_1`` [mol/min], ``k_B``, ``drum_limit``,
    ``receiver_mol``, ``receiver_x``, ``ethanol_mol``.  ``internals``: ``(out, scal)`` of
    :func:`batchstill.column.kernel.internals_rows` for these rows
    (:meth:`batchstill.simulation.engine.Plant.table` computes them).
    """
    return pd.DataFrame(algebraic_block(column, t, y, u, internals), columns=table_names(column))


def conservation_errors(column: Column, charge: Charge, y: np.ndarray) -> dict:
    """Largest relative drift of total and ethanol moles (still + trays + drum + receiver).

    Relative to the charge: ``max |sum(t) - charge| / charge`` over the rows of ``y``.
    """
    ns = column.n_stages
    total = y[:, :ns].sum(axis=1) + y[:, 2 * ns]
    eth = y[:, ns:2 * ns].sum(axis=1) + y[:, 2 * ns + 1]
    eth0 = charge.total * charge.composition
    return {
        "total_rel_error": float(np.max(np.abs(total - charge.total)) / charge.total),
        "ethanol_rel_error": float(np.max(np.abs(eth - eth0)) / eth0) if eth0 > 0 else float(np.max(np.abs(eth))),
    }


@dataclass
class SimulationResult:
    """A simulated batch: the time series, where it ended and why, and the configuration.

    Attributes
    ----------
    column, charge : Column, Charge
        What was simulated.
    timeseries : pandas.DataFrame
        One row per output time (``docs/output.md``).
    states : numpy.ndarray
        The state vector at each row.
    stop_time : float or None
        When a stop event ended the run [min].
    stop_reason : str or None
        Why.
    meta : dict
        Extra information.
    """

    column: Column
    charge: Charge
    timeseries: pd.DataFrame
    states: np.ndarray = field(repr=False)
    stop_time: float | None = None
    stop_reason: str | None = None
    meta: dict = field(default_factory=dict)

    @property
    def completed(self) -> bool:
        """True if the batch ran to its end (no stop event, no failure)."""
        return self.stop_reason is None

    def conservation(self) -> dict:
        return conservation_errors(self.column, self.charge, self.states)
