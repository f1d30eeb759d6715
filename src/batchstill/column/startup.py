"""The total-reflux startup state (SPEC section 2)."""

from __future__ import annotations

import numpy as np

from .config import Charge, Column


def initial_state(column: Column, charge: Charge) -> np.ndarray:
    """State at t = 0: every stage holds liquid of the charge composition (at its bubble point).

    Trays hold ``charge.tray_holdup``, the drum ``column.drum_holdup``, the still the rest of
    ``charge.total``; the receiver is empty.
    """
    charge.check_fits(column)
    ns = column.n_stages
    y = np.zeros(2 * ns + 2)
    y[0] = charge.still_holdup(column)
    y[1:column.n_trays + 1] = charge.tray_holdup
    y[column.drum] = column.drum_holdup
    y[ns:2 * ns] = y[:ns] * charge.composition
    return y
