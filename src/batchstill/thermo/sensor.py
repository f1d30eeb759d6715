"""The sensor model of the paper (section 4.1.2): liquid composition from a measured temperature.

For a binary mixture at an assumed pressure, the bubble temperature ``T(x)`` is monotone
(decreasing) only below a minimum-boiling azeotrope.  The inversion therefore works on the
lower branch ``x in [0, x_az]``:

* ``T >= T_bubble(0)`` (at or above the heavy component's boiling point) gives ``x = 0``;
* ``T <= T_bubble(x_az)`` (at or below the azeotropic temperature, the flat top) gives
  ``x = x_az``;
* in between, the unique root of ``T_bubble(x, P) = T`` (safeguarded Newton, |dT| < 1e-10 K).

Near the azeotrope ``dT/dx -> 0``: a small temperature error becomes a large composition error
(``sensitivity`` tells how large).  Without an azeotrope the branch is [0, 1].
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from .kernels import bubble_point_1, composition_from_temperature_1
from .mixture import P_ATM, Mixture
from .tables import packed_with_table
from .vle import azeotrope


@functools.lru_cache(maxsize=64)
def _x_top(mixture: Mixture, pressure: float) -> float:
    """The top of the sensor's branch: the azeotrope's x, or 1 (computed once per mixture and
    pressure: every simulator and controller makes a sensor model)."""
    az = azeotrope(mixture, pressure)
    return 1.0 if az is None else float(az[0])


@dataclass(frozen=True)
class SensorModel:
    """Temperature -> composition inversion at an assumed pressure ``pressure`` [Pa]."""

    mixture: Mixture
    pressure: float = P_ATM
    x_top: float = field(init=False)
    _packed: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (self.pressure > 0.0 and np.isfinite(self.pressure)):
            raise ValueError(f"pressure = {self.pressure!r} Pa must be positive")
        object.__setattr__(self, "x_top", _x_top(self.mixture, float(self.pressure)))
        object.__setattr__(self, "_packed", packed_with_table(self.mixture, float(self.pressure)))

    @property
    def temperature_range(self) -> tuple[float, float]:
        """``(T at x_top, T at x = 0)`` [K]: the temperatures the sensor can resolve."""
        p = self._packed
        return bubble_point_1(self.x_top, self.pressure, p)[0], bubble_point_1(0.0, self.pressure, p)[0]

    def composition(self, T):
        """Liquid mole fraction [-] of the light component for temperature(s) ``T`` [K]."""
        T = np.asarray(T, dtype=float)
        flat = T.ravel()
        out = np.empty_like(flat)
        for i, t in enumerate(flat):
            out[i] = composition_from_temperature_1(t, self.pressure, self._packed, self.x_top)
        return out.reshape(T.shape) if T.ndim else float(out[0])

    def sensitivity(self, x):
        """``|dx/dT|`` [1/K] at composition ``x``: composition error per kelvin of sensor error."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        out = np.array([1.0 / abs(bubble_point_1(xi, self.pressure, self._packed)[3]) for xi in x])
        return out if out.size > 1 else float(out[0])
