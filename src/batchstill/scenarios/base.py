"""Scenario declarations: what is simulated, with which configuration, what changes when."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from ..column.config import Charge, Column, Operation

ScenarioKind = Literal["startup"]
KINDS = ("startup",)


@dataclass(frozen=True)
class Scenario:
    """A declared experiment.

    Parameters
    ----------
    id : str
        Short name used on the command line (``fig2``).
    figure : str
        The paper's figure it reproduces.
    title : str
        One-line description.
    kind : str
        ``"startup"``: total reflux from the charge to ``operation.production_start``.
    column, charge, operation
        Configuration (paper Table 1 and our calibration by default).
    output_interval : float
        Time between output rows in the startup [min].
    asymptote_horizon : float
        For ``startup``: total-reflux time at which x_D is taken as its asymptote, for the
        steady-state criterion [min].
    """

    id: str
    figure: str
    title: str
    kind: ScenarioKind = "startup"
    column: Column = field(default_factory=Column)
    charge: Charge = field(default_factory=Charge)
    operation: Operation = field(default_factory=Operation)
    output_interval: float = 1.0
    asymptote_horizon: float = 700.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"Scenario.kind = {self.kind!r} is not one of {KINDS}")
        if not 0.0 < self.output_interval <= 1.0:
            raise ValueError(f"Scenario.output_interval = {self.output_interval!r} min is outside (0, 1]")
        if not self.asymptote_horizon > self.operation.production_start:
            raise ValueError(f"Scenario.asymptote_horizon = {self.asymptote_horizon!r} min must exceed "
                             f"operation.production_start = {self.operation.production_start} min")
        self.charge.check_fits(self.column)
