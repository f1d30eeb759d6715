"""Simulation results as labelled data, and the conservation check."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..column import kernel
from ..column.config import Charge, Column
from ..column.layout import (I_L, I_T, I_V, I_X, I_Y, N_INTERNAL_ROWS, S_D, S_DRUM_LIMIT, S_KB,
                             S_R, U_EFF, U_P, U_QR, pack_parameters)


def algebraic_table(column: Column, t: np.ndarray, y: np.ndarray, u: np.ndarray) -> pd.DataFrame:
    """The output columns for states ``y`` (rows) at times ``t`` with inputs ``u`` (rows).

    Columns: ``t_min``; per stage k = 0..NT+1 ``m_k`` [mol], ``x_k``, ``T_k`` [K]; ``R``, ``D``
    [mol/min], ``Q_R`` [kJ/min], ``P_Pa``, ``efficiency``, ``V_NT`` [mol/min], ``y_NT``,
    ``Vy`` [mol/min], ``V_B`` [mol/min], ``L_1`` [mol/min], ``k_B``, ``drum_limit``,
    ``receiver_mol``, ``receiver_x``.
    """
    p = pack_parameters(column)
    ns, nt = column.n_stages, column.n_trays
    n = len(t)
    u = np.asarray(u, dtype=float)
    out, scal = np.empty((n, N_INTERNAL_ROWS, ns)), np.empty((n, 4))
    kernel.internals_rows(np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(y, dtype=float),
                          np.ascontiguousarray(u, dtype=float), p, out, scal)
    X, T = out[:, I_X, :], out[:, I_T, :]
    cols = {"R": scal[:, S_R], "D": scal[:, S_D], "V_NT": out[:, I_V, nt], "y_NT": out[:, I_Y, nt],
            "V_B": out[:, I_V, 0], "L_1": out[:, I_L, 1], "k_B": scal[:, S_KB],
            "drum_limit": scal[:, S_DRUM_LIMIT]}
    data = {"t_min": np.asarray(t, dtype=float)}
    for k in range(ns):
        data[f"m_{k}"] = y[:, k]
    for k in range(ns):
        data[f"x_{k}"] = X[:, k]
    for k in range(ns):
        data[f"T_{k}"] = T[:, k]
    data["R"], data["D"] = cols["R"], cols["D"]
    data["Q_R"], data["P_Pa"], data["efficiency"] = u[:, U_QR], u[:, U_P], u[:, U_EFF]
    data["V_NT"], data["y_NT"] = cols["V_NT"], cols["y_NT"]
    data["Vy"] = cols["V_NT"] * cols["y_NT"]
    data["V_B"], data["L_1"] = cols["V_B"], cols["L_1"]
    data["k_B"], data["drum_limit"] = cols["k_B"], cols["drum_limit"]
    data["receiver_mol"] = y[:, 2 * ns]
    rec = y[:, 2 * ns]
    data["receiver_x"] = np.divide(y[:, 2 * ns + 1], rec, out=np.zeros(n), where=rec > 0)
    data["ethanol_mol"] = y[:, ns:2 * ns].sum(axis=1) + y[:, 2 * ns + 1]
    return pd.DataFrame(data)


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
    """A simulated batch: the time series, where it ended and why, and the configuration."""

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
