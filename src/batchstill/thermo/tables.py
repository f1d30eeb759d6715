"""The binary fast path: bubble points tabulated at one pressure and packed after a
mixture's constants, where the compiled kernels read them instead of iterating (and start
their inversions from them).  The table is computed once from the numpy reference
(:mod:`batchstill.thermo.vle`), converged to machine precision."""

from __future__ import annotations

import functools

import numpy as np

from .mixture import GUESS_N, GUESS_SIZE, T_REF, Mixture
from .vle import bubble_point, heat_of_vaporization, vapor_enthalpy


def packed_with_table(mixture: Mixture, pressure: float) -> np.ndarray:
    """:meth:`Mixture.packed <batchstill.thermo.mixture.Mixture.packed>` followed by the table of
    bubble points at ``pressure`` [Pa] (:func:`bubble_table`): at that pressure only, the kernels
    read bubble points from it instead of iterating."""
    return np.concatenate([mixture.packed(), bubble_table(mixture, float(pressure))])


@functools.lru_cache(maxsize=64)
def bubble_table(mixture: Mixture, P: float) -> np.ndarray:
    """The table block of ``mixture`` at ``P`` [Pa] (see :data:`GUESS_SIZE`; ``x = s^2``,
    ``s_i = i / (GUESS_N - 1)``): the bubble temperature, K1 and the pure components' vapour
    enthalpies with their exact slopes in ``s``, from the numpy bubble point converged to
    machine precision; all NaN (no table: the kernels iterate from a cold start) if a bubble
    point cannot be computed there."""
    table = np.full(GUESS_SIZE, np.nan)
    s = np.linspace(0.0, 1.0, GUESS_N)
    x = s * s
    blocks = None
    try:
        with np.errstate(all="ignore"):
            bp = bubble_point(mixture, x, P, tol=1e-14)
            T, dT_ds = bp.T, bp.dT_dx * 2.0 * s
            # K1 = y / x: dK1/dx = (dy/dx - K1) / x, and dK1/ds = 2 s dK1/dx vanishes at s = 0
            blocks = [T, dT_ds, bp.K1, np.where(x > 0.0, (bp.dy_dx - bp.K1) / np.where(x > 0.0, x, 1.0), 0.0) * 2.0 * s]
            for y, c in ((1.0, mixture.light), (0.0, mixture.heavy)):  # H_i(T(s)) and its slope
                tr = (c.t_crit - T) / (c.t_crit - c.t_boil)
                dwatson_dT = -0.38 * heat_of_vaporization(c, T) / (tr * (c.t_crit - c.t_boil))
                blocks += [vapor_enthalpy(mixture, y, T, T_REF), (c.cp_liquid * 1e-3 + dwatson_dT) * dT_ds]
    except (ValueError, RuntimeError, ArithmeticError):
        blocks = None
    if blocks is not None and all(np.all(np.isfinite(b)) for b in blocks):
        table[0] = P
        table[1:] = np.concatenate(blocks)
    table.flags.writeable = False
    return table
