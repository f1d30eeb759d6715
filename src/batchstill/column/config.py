"""Configuration of the batch rectifier: geometry, charge and operating data (paper Table 1).

Every field is declared once (:mod:`batchstill.settings`): type, unit, range, default, what it
is and where the default comes from; values are checked when the object is made and an error
names the field and the allowed range.  Variants are made with :func:`dataclasses.replace`.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Annotated, Literal

import numpy as np

from ..settings import Integer, Real, configuration, setting
from ..thermo.mixture import P_ATM, Mixture, ethanol_water

@configuration("column.trays")
class TrayGeometry:
    """Sieve-tray geometry for the Francis weir (Luyben 1990, eq. 3.33, SI form).

    ``Q = 1.84 * weir_length * h_ow**1.5`` [m3/s] with the height over the weir
    ``h_ow = max(V_liquid / active_area - weir_height, 0)`` [m] (clear liquid, ideal mixing of
    molar volumes).  The paper gives no geometry; these defaults were chosen to hold about
    30 mol per tray at total-reflux flows (see docs/deviations.md).
    """

    diameter: Annotated[Real, setting("column inside diameter", "m", gt=0.0, le=20.0, source="calibrated")] = 0.25
    active_area_fraction: Annotated[Real, setting("tray active area over the cross-section", "-", gt=0.0, le=1.0,
                                                  source="calibrated")] = 0.85
    weir_length: Annotated[Real, setting("outlet weir length, at most the diameter", "m", gt=0.0, le=20.0,
                                         source="calibrated")] = 0.18
    weir_height: Annotated[Real, setting("outlet weir height", "m", ge=0.0, le=1.0, source="calibrated")] = 0.030
    weir_coefficient: Annotated[Real, setting("Francis weir coefficient (1.84 in SI)", "m^0.5/s", gt=0.0, le=10.0,
                                              source="Luyben 1990, eq. 3.33")] = 1.84

    def __post_init__(self) -> None:
        if not self.weir_length <= self.diameter:
            raise ValueError(f"TrayGeometry.weir_length = {self.weir_length!r} is outside the allowed range "
                             f"(0.0, diameter = {self.diameter!r}]")

    @property
    def active_area(self) -> float:
        """Tray active area [m2]."""
        return self.active_area_fraction * math.pi * self.diameter**2 / 4.0


#: Reflux-drum models (see :class:`Column`).
DRUM_MODELS = ("physical", "paper_eq19")


@configuration("column")
class Column:
    """The rigorous batch rectifier (paper section 3).

    Stages are numbered from the bottom: 0 still pot (equilibrium stage), 1..n_trays trays,
    n_trays + 1 the reflux drum of the total condenser.  ``drum_model = "physical"`` (default):
    the drum's outflows leave at the drum composition, so ``m_D x_D' = V_NT (y_NT - x_D)`` and
    ethanol is conserved.  ``"paper_eq19"``: a diagnostic plant whose drum obeys the paper's
    eq. 19 literally, ``x_D' = (V_NT y_NT - (R + D) x_D) / m_D`` with ``m_D`` from the total
    balance; it drops the ``x_D m_D'`` term and so creates or destroys ethanol
    (docs/deviations.md).
    """

    mixture: Annotated[Mixture, setting("thermodynamic data: [mixture] tables")] = ethanol_water()
    n_trays: Annotated[Integer, setting("trays above the still", "-", ge=1, le=200,
                                        source='paper: 15 "including the still pot"')] = 14
    murphree_efficiency: Annotated[Real, setting("vapour Murphree efficiency of the trays", "-", gt=0.0, le=1.0,
                                                 source="paper: 0.8")] = 0.8
    trays: Annotated[TrayGeometry, setting("tray hydraulics: [column.trays]")] = TrayGeometry()
    drum_holdup: Annotated[Real, setting("reflux-drum holdup, constant at total reflux", "mol", gt=0.0, le=1e9,
                                         source="calibrated")] = 900.0
    drum_min_holdup: Annotated[Real, setting("minimum drum holdup: reflux + distillate limited to the condensate "
                                             "there, below drum_holdup", "mol", ge=0.0, le=1e9)] = 90.0
    drum_limit_band: Annotated[Real, setting("width of the smooth transition to that limit", "mol", gt=0.0,
                                             le=1e9)] = 9.0
    tray_dry_holdup: Annotated[Real, setting("a tray below this holdup has dried out: the batch ends", "mol",
                                             gt=0.0, le=1e9)] = 0.5
    still_dry_holdup: Annotated[Real, setting("a still below this holdup has run dry: the batch ends", "mol",
                                              gt=0.0, le=1e9)] = 50.0
    pressure: Annotated[Real, setting("nominal column pressure, also the sensor model's", "Pa", ge=5e3, le=1e6,
                                      source="paper: atmospheric")] = P_ATM
    drum_model: Annotated[Literal["physical", "paper_eq19"], setting(
        '"physical" (conserves ethanol) or "paper_eq19" (the paper\'s drum, diagnostic)')] = "physical"

    def __post_init__(self) -> None:
        if not self.drum_min_holdup < self.drum_holdup:
            raise ValueError(f"Column.drum_min_holdup = {self.drum_min_holdup!r} is outside the allowed range "
                             f"[0.0, drum_holdup = {self.drum_holdup!r})")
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


@configuration("charge")
class Charge:
    """Initial charge (paper Table 1)."""

    total: Annotated[Real, setting("total charge, every holdup included", "mol", gt=0.0, le=1e9,
                                   source="paper Table 1")] = 10_000.0
    composition: Annotated[Real, setting("ethanol mole fraction of the charge", "-", ge=0.0, le=1.0,
                                         source="paper Table 1")] = 0.30
    tray_holdup: Annotated[Real, setting("liquid on each tray at the start", "mol", ge=0.0, le=1e7,
                                         source="paper Table 1")] = 30.0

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


@configuration("operation")
class Operation:
    """Operating data (paper Table 1)."""

    heat_input: Annotated[Real, setting("heat input to the still", "kJ/min", ge=0.0, le=1e6,
                                        source="paper Table 1")] = 5000.0
    distillate_flow: Annotated[Real, setting("distillate flow in production, bias of the level PI", "mol/min",
                                             ge=0.0, le=1e6, source="paper Table 1")] = 60.0
    production_start: Annotated[Real, setting("end of the total-reflux startup t_p", "min", gt=0.0, le=5000.0,
                                              source="paper: about 140")] = 140.0
    reflux_max: Annotated[Real, setting("upper bound of the reflux flow", "mol/min", gt=0.0, le=1e7,
                                        source="paper Table 1")] = 225.0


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
