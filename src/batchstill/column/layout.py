"""Named layout of the state vector, the input vector and the packed parameter vector.

State (``n_stages = n_trays + 2``, stage 0 still, 1..n_trays trays, n_trays + 1 drum)::

    y[0 : ns]        m_k   stage liquid holdups                [mol]
    y[ns : 2 ns]     M_k   stage ethanol (light) holdups        [mol]
    y[2 ns]          receiver holdup                            [mol]
    y[2 ns + 1]      receiver ethanol                           [mol]

Holdups and component holdups (not mole fractions) are the states so that the integrator keeps
total and component moles exactly (linear invariants of the right-hand side).

Inputs ``u`` over one segment::

    u[U_QR]     heat input to the still          [kJ/min]
    u[U_P]      column pressure                  [Pa]
    u[U_EFF]    Murphree efficiency of the trays [-]
    u[U_R]      reflux flow demanded at U_T0     [mol/min]   (production)
    u[U_D]      distillate flow demanded at U_T0 [mol/min]   (production)
    u[U_MODE]   0 total reflux (R = V_NT, D = 0), 1 production
    u[U_R_END]  reflux flow demanded at U_T1     [mol/min]
    u[U_D_END]  distillate flow demanded at U_T1 [mol/min]
    u[U_T0], u[U_T1]  ramp times [min]: the demanded flows move linearly from their start to
                their end values between U_T0 and U_T1 (a valve stroking over the sample) and
                hold outside; U_T1 <= U_T0 means constant flows (zero-order hold)
"""

from __future__ import annotations

import numpy as np

from ..thermo.mixture import N_MIX_TABLE
from ..thermo.tables import packed_with_table
from .config import Column

U_QR, U_P, U_EFF, U_R, U_D, U_MODE, U_R_END, U_D_END, U_T0, U_T1 = range(10)
N_INPUTS = 10
MODE_TOTAL_REFLUX = 0.0
MODE_PRODUCTION = 1.0

# Column parameters after the mixture's in the packed vector.
P_NT = N_MIX_TABLE + 0  # number of trays
P_AREA = N_MIX_TABLE + 1  # active area [m2]
P_LW = N_MIX_TABLE + 2  # weir length [m]
P_HW = N_MIX_TABLE + 3  # weir height [m]
P_CW = N_MIX_TABLE + 4  # Francis coefficient [m^0.5/s]
P_MDMIN = N_MIX_TABLE + 5  # drum minimum holdup [mol]
P_MDBAND = N_MIX_TABLE + 6  # drum limit band [mol]
P_TRAYDRY = N_MIX_TABLE + 7  # tray dry-out holdup [mol]
P_STILLDRY = N_MIX_TABLE + 8  # still dry holdup [mol]
P_DRUM_EQ19 = N_MIX_TABLE + 9  # 1: the drum obeys the paper's eq. 19 (no x_D m_D' term), 0: physical
N_PARAMS = N_MIX_TABLE + 10

# Internal variables returned by the kernel (rows of the `internals` array, per stage).
# (I_H1V, I_H2V: the pure components' vapour enthalpies at the stage temperature, from which
# the flows form I_HV; kept per stage so that a Jacobian column recomputes one stage's only)
I_X, I_T, I_YSTAR, I_Y, I_L, I_V, I_H, I_HV, I_H1V, I_H2V = range(10)
N_INTERNAL_ROWS = 10
# Scalars (in the last row's first entries: see kernel.internals)
S_R, S_D, S_KB, S_DRUM_LIMIT = range(4)


def pack_parameters(column: Column) -> np.ndarray:
    """Mixture and column constants in one float vector for the kernels."""
    p = np.zeros(N_PARAMS)
    p[:N_MIX_TABLE] = packed_with_table(column.mixture, column.pressure)
    p[P_NT] = column.n_trays
    p[P_AREA] = column.trays.active_area
    p[P_LW] = column.trays.weir_length
    p[P_HW] = column.trays.weir_height
    p[P_CW] = column.trays.weir_coefficient
    p[P_MDMIN] = column.drum_min_holdup
    p[P_MDBAND] = column.drum_limit_band
    p[P_TRAYDRY] = column.tray_dry_holdup
    p[P_STILLDRY] = column.still_dry_holdup
    p[P_DRUM_EQ19] = 1.0 if column.drum_model == "paper_eq19" else 0.0
    return p


def make_inputs(*, heat_input: float, pressure: float, efficiency: float, reflux: float = 0.0,
                distillate: float = 0.0, production: bool = False, reflux_end: float | None = None,
                distillate_end: float | None = None, ramp: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """An input vector ``u`` (see the module docstring); without ``*_end`` the flows are held."""
    u = np.zeros(N_INPUTS)
    u[U_QR], u[U_P], u[U_EFF] = heat_input, pressure, efficiency
    u[U_R], u[U_D] = reflux, distillate
    u[U_R_END] = reflux if reflux_end is None else reflux_end
    u[U_D_END] = distillate if distillate_end is None else distillate_end
    u[U_T0], u[U_T1] = ramp
    u[U_MODE] = MODE_PRODUCTION if production else MODE_TOTAL_REFLUX
    return u


def demanded_flows(t: float, u: np.ndarray) -> tuple[float, float]:
    """Reflux and distillate demanded at time ``t`` by inputs ``u`` [mol/min] (before limits)."""
    w = 0.0
    if u[U_T1] > u[U_T0]:
        w = min(max((t - u[U_T0]) / (u[U_T1] - u[U_T0]), 0.0), 1.0)
    return u[U_R] + w * (u[U_R_END] - u[U_R]), u[U_D] + w * (u[U_D_END] - u[U_D])
