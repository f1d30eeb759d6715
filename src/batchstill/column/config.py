"""Configuration of the batch rectifier: geometry, charge and operating data (paper Table 1).

Every field carries its unit; values are checked when the object is made and an error names
the field and the allowed range.  Variants are made with :func:`dataclasses.replace`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Literal

import numpy as np

from ..thermo.mixture import P_ATM, Mixture, ethanol_water
from ..validation import check_range, check_types


def _require(obj, name: str, low: float, high: float, *, low_open=False, high_open=False) -> None:
    check_range(f"{type(obj).__name__}.{name}", getattr(obj, name), low, high, low_open=low_open,
                high_open=high_open)


@dataclass(frozen=True)
class TrayGeometry:
    """Sieve-tray geometry for the Francis weir (Luyben 1990, eq. 3.33, SI form).

    ``Q = 1.84 * weir_length * h_ow**1.5`` [m3/s] with the height over the weir
    ``h_ow = max(V_liquid / active_area - weir_height, 0)`` [m] (clear liquid, ideal mixing of
    molar volumes).  The paper gives no geometry; these defaults were chosen to hold about
    30 mol per tray at total-reflux flows (see docs/deviations.md).

    Parameters
    ----------
    diameter : float
        Column inside diameter [m].
    active_area_fraction : float
        Tray active (bubbling) area over the column cross-section [-].
    weir_length : float
        Outlet weir length [m].
    weir_height : float
        Outlet weir height [m].
    weir_coefficient : float
        Francis coefficient [m^0.5/s] (1.84 in SI units).
    """

    diameter: float = 0.25
    active_area_fraction: float = 0.85
    weir_length: float = 0.18
    weir_height: float = 0.030
    weir_coefficient: float = 1.84

    def __post_init__(self) -> None:
        check_types(self)
        _require(self, "diameter", 0.0, 20.0, low_open=True)
        _require(self, "active_area_fraction", 0.0, 1.0, low_open=True)
        _require(self, "weir_length", 0.0, self.diameter, low_open=True)
        _require(self, "weir_height", 0.0, 1.0)
        _require(self, "weir_coefficient", 0.0, 10.0, low_open=True)

    @property
    def active_area(self) -> float:
        """Tray active area [m2]."""
        return self.active_area_fraction * math.pi * self.diameter**2 / 4.0


#: Reflux-drum models (see :class:`Column`).
DRUM_MODELS = ("physical", "paper_eq19")


@dataclass(frozen=True)
class Column:
    """The rigorous batch rectifier (paper section 3).

    Stages are numbered from the bottom: 0 still pot (equilibrium stage), 1..n_trays trays,
    n_trays + 1 the reflux drum of the total condenser.

    Parameters
    ----------
    mixture : Mixture
        Thermodynamic data.
    n_trays : int
        Trays above the still [-] (paper: 15 "including the still pot", i.e. 14).
    murphree_efficiency : float
        Vapour-phase Murphree efficiency of the trays [-] (paper: 0.8).
    trays : TrayGeometry
        Tray hydraulics.
    drum_holdup : float
        Reflux-drum holdup [mol], constant during total reflux (not in the paper; calibrated).
    drum_min_holdup : float
        Minimum drum holdup [mol]: at it, reflux plus distillate are limited to the condensate.
    drum_limit_band : float
        Width of the smooth transition to that limit [mol].
    tray_dry_holdup : float
        A tray holding less than this [mol] has dried out: the batch ends.
    still_dry_holdup : float
        A still holding less than this [mol] has run dry: the batch ends.
    pressure : float
        Nominal column pressure [Pa], all stages (paper: atmospheric).
    drum_model : {"physical", "paper_eq19"}
        ``"physical"`` (default): the drum's outflows leave at the drum composition, so
        ``m_D x_D' = V_NT (y_NT - x_D)`` and ethanol is conserved.  ``"paper_eq19"``: a
        diagnostic plant whose drum obeys the paper's eq. 19 literally,
        ``x_D' = (V_NT y_NT - (R + D) x_D) / m_D`` with ``m_D`` from the total balance; it drops
        the ``x_D m_D'`` term and so creates or destroys ethanol (docs/deviations.md).
    """

    mixture: Mixture = ethanol_water()
    n_trays: int = 14
    murphree_efficiency: float = 0.8
    trays: TrayGeometry = TrayGeometry()
    drum_holdup: float = 900.0
    drum_min_holdup: float = 90.0
    drum_limit_band: float = 9.0
    tray_dry_holdup: float = 0.5
    still_dry_holdup: float = 50.0
    pressure: float = P_ATM
    drum_model: Literal["physical", "paper_eq19"] = "physical"

    def __post_init__(self) -> None:
        check_types(self)
        if not isinstance(self.n_trays, int) or isinstance(self.n_trays, bool) or not 1 <= self.n_trays <= 200:
            raise ValueError(f"Column.n_trays = {self.n_trays!r} must be an integer in [1, 200]")
        _require(self, "murphree_efficiency", 0.0, 1.0, low_open=True)
        _require(self, "drum_holdup", 0.0, 1e9, low_open=True)
        _require(self, "drum_min_holdup", 0.0, self.drum_holdup, high_open=True)
        _require(self, "drum_limit_band", 0.0, 1e9, low_open=True)
        _require(self, "tray_dry_holdup", 0.0, 1e9, low_open=True)
        _require(self, "still_dry_holdup", 0.0, 1e9, low_open=True)
        _require(self, "pressure", 5e3, 1e6)
        if self.drum_model not in DRUM_MODELS:
            raise ValueError(f"Column.drum_model = {self.drum_model!r} is not one of {DRUM_MODELS}")
        from ..thermo.vle import check_mixture

        check_mixture(self.mixture, self.pressure)

    @property
    def n_stages(self) -> int:
        """Still + trays + drum."""
        return self.n_trays + 2

    @property
    def drum(self) -> int:
        """Index of the reflux drum."""
        return self.n_trays + 1


@dataclass(frozen=True)
class Charge:
    """Initial charge (paper Table 1).

    Parameters
    ----------
    total : float
        Total charge [mol], every holdup included (paper: 10 000).
    composition : float
        Ethanol mole fraction of the charge [-] (paper: 0.30).
    tray_holdup : float
        Liquid on each tray at the start [mol] (paper: 30).
    """

    total: float = 10_000.0
    composition: float = 0.30
    tray_holdup: float = 30.0

    def __post_init__(self) -> None:
        check_types(self)
        _require(self, "total", 0.0, 1e9, low_open=True)
        _require(self, "composition", 0.0, 1.0)
        _require(self, "tray_holdup", 0.0, 1e7)

    def still_holdup(self, column: Column) -> float:
        """Still-pot holdup at the start [mol] (what the trays and the drum do not hold)."""
        return self.total - column.n_trays * self.tray_holdup - column.drum_holdup

    def check_fits(self, column: Column) -> None:
        """Raise if the trays and the drum need more than the charge leaves for the still, or
        if the trays start below the dry-out holdup."""
        if not self.tray_holdup > column.tray_dry_holdup:
            raise ValueError(f"Charge.tray_holdup = {self.tray_holdup} mol must exceed Column.tray_dry_holdup = "
                             f"{column.tray_dry_holdup} mol (the trays would start dry)")
        still = self.still_holdup(column)
        if still <= column.still_dry_holdup:
            raise ValueError(
                f"Charge.total = {self.total} mol leaves {still:.1f} mol in the still after "
                f"{column.n_trays} trays x {self.tray_holdup} mol and the drum's "
                f"{column.drum_holdup} mol; it must leave more than Column.still_dry_holdup = "
                f"{column.still_dry_holdup} mol")


@dataclass(frozen=True)
class Operation:
    """Operating data (paper Table 1).

    Parameters
    ----------
    heat_input : float
        Heat input to the still [kJ/min] (paper: 5000).
    distillate_flow : float
        Distillate flow in production, bias of the level controller [mol/min] (paper: 60).
    production_start : float
        End of the total-reflux startup, start of production t_p [min] (paper: ~140).
    reflux_max : float
        Upper bound of the reflux flow [mol/min] (paper: 225).
    """

    heat_input: float = 5000.0
    distillate_flow: float = 60.0
    production_start: float = 140.0
    reflux_max: float = 225.0

    def __post_init__(self) -> None:
        check_types(self)
        _require(self, "heat_input", 0.0, 1e6)
        _require(self, "distillate_flow", 0.0, 1e6)
        _require(self, "production_start", 0.0, 5000.0, low_open=True)
        _require(self, "reflux_max", 0.0, 1e7, low_open=True)


def describe(obj) -> dict:
    """A plain dict of a configuration dataclass (nested, also inside tuples and dicts), for
    reports and metadata: every value is a JSON type."""
    return {f.name: _plain(getattr(obj, f.name)) for f in fields(obj)}


def _plain(v):
    if hasattr(v, "__dataclass_fields__"):
        return describe(v)
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, np.generic):
        return v.item()
    return v
