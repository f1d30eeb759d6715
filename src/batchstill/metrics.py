"""Pure metric functions on time series (no I/O, no plotting)."""

from __future__ import annotations

import numpy as np

#: Steady-state band of the startup criterion: |x_D - x_D(infinity)| <= this [-].
STEADY_STATE_BAND = 0.005


def settling_time(t, value, final, band: float, t0: float | None = None) -> float | None:
    """First time after which ``|value - final| <= band`` holds to the end [min].

    ``t0`` is where the clock starts (returned times are absolute).  ``None`` if the value is
    outside the band at the last sample.

    >>> settling_time([0, 1, 2, 3], [0.0, 0.5, 0.9, 1.0], 1.0, 0.2)
    2.0
    """
    t = np.asarray(t, dtype=float)
    v = np.asarray(value, dtype=float)
    if t0 is not None:
        keep = t >= t0
        t, v = t[keep], v[keep]
    if t.size == 0:
        return None
    outside = np.abs(v - final) > band
    if outside[-1]:
        return None
    if not outside.any():
        return float(t[0])
    return float(t[np.flatnonzero(outside)[-1] + 1])


def startup_metrics(t, x_D, x_B, *, t_p: float, x_D_inf: float, Vy_at_tp: float, kB_at_tp: float) -> dict:
    """Metrics of the total-reflux startup.

    ``steady_state_min`` is the first time after which x_D stays within
    :data:`STEADY_STATE_BAND` of its total-reflux asymptote ``x_D_inf``.
    """
    t = np.asarray(t, dtype=float)
    x_D = np.asarray(x_D, dtype=float)
    x_B = np.asarray(x_B, dtype=float)
    i = int(np.argmin(np.abs(t - t_p)))
    return {
        "t_p_min": float(t_p),
        "x_D_end": float(x_D[i]),
        "x_B_end": float(x_B[i]),
        "x_D_asymptote": float(x_D_inf),
        "steady_state_min": settling_time(t, x_D, x_D_inf, STEADY_STATE_BAND),
        "steady_state_criterion": f"first time after which |x_D - x_D_asymptote| <= {STEADY_STATE_BAND}",
        "Vy_at_tp": float(Vy_at_tp),
        "kB_at_tp": float(kB_at_tp),
    }
