"""Scenario declarations: what is simulated, with which configuration, what changes when."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Literal

from ..column.config import Charge, Column, Operation
from ..control.cascade import CascadeTuning
from ..estimation.ase import ASETuning
from ..simulation.schedule import ACTUATIONS, Schedule
from ..thermo.sensor import SensorModel
from ..validation import check_range, check_types, is_finite

#: The set-point steps of the paper's Fig. 8 (x_Dsp 0.87 -> 0.85 at 155 min -> 0.83 at 170 min),
#: shared by the servo scenarios of the paper and of the benchmark.
SERVO = ((140.0, 0.87), (155.0, 0.85), (170.0, 0.83))

ScenarioKind = Literal["startup", "estimator", "control"]
KINDS = ("startup", "estimator", "control")


#: (``|K_c|`` [mol/min], tau_i [min]) of ``pi_tuned``: ``batchstill tune pi_tuned`` (docs/cgmc.md).
PI_TUNED = (12391.663, 4.2970)


def _positive(name: str, v, high: float = 1e9) -> None:
    check_range(name, v, 0.0, high, low_open=True)


@dataclass(frozen=True)
class ControlSettings:
    """Controllers and their tuning: the paper's (section 4), the tuned PI and the cascade.

    Parameters
    ----------
    gmc_K1 : float
        GMC proportional tuning [1/min] (paper: 5.0).
    gmc_K2 : float
        GMC integral tuning [1/min^2] (paper: 0.0005).
    pi_gain : float
        ``|K_c|`` of the composition PI [mol/min per mole fraction] (paper: 9997.5).
    pi_integral_time : float
        tau_i [min] (paper: 0.992).
    level : {"paper", "retuned"}
        Drum level PI: the paper's K_cD = 1e-6 mol/min per mol, tau_D = 10 000 min, or our
        retuned K_cD = ``level_gain``, tau_D = ``level_integral_time`` (docs/deviations.md).
    level_gain, level_integral_time : float
        The retuned level PI [mol/min per mol, min].
    distillate_max : float
        Upper bound of the distillate flow [mol/min].
    pi_direction : {"physical", "paper"}
        Sign of the composition PIs (``pi``, ``pi_tuned``): ``"physical"`` raises the reflux
        when the distillate is too lean; ``"paper"`` is the paper's literal K_c = -9997.5 with
        e = x_Dsp - x_D, which is right only on the ``paper_eq19`` drum (docs/deviations.md).
    pi_tuned_gain, pi_tuned_integral_time : float
        ``|K_c|`` [mol/min per mole fraction] and tau_i [min] of ``pi_tuned``, tuned with
        ``batchstill tune pi_tuned`` (docs/cgmc.md).
    cgmc : CascadeTuning
        Tuning of ``cgmc_ase``, tuned with ``batchstill tune cgmc_ase`` (docs/cgmc.md).
    reflux_ceiling : {"bound", "condensate"}
        ``"bound"``: the reflux is limited to [0, operation.reflux_max] only (the paper);
        ``"condensate"``: also to the condensate V_NT, so that no controller drains the drum
        the level loop holds (the benchmark scenarios).  Applied to every run alike.
    """

    gmc_K1: float = 5.0
    gmc_K2: float = 0.0005
    pi_gain: float = 9997.5
    pi_integral_time: float = 0.992
    level: Literal["paper", "retuned"] = "paper"
    level_gain: float = 0.5
    level_integral_time: float = 20.0
    distillate_max: float = 225.0
    pi_direction: Literal["physical", "paper"] = "physical"
    pi_tuned_gain: float = PI_TUNED[0]
    pi_tuned_integral_time: float = PI_TUNED[1]
    cgmc: CascadeTuning = field(default_factory=CascadeTuning)
    reflux_ceiling: Literal["bound", "condensate"] = "bound"
    level_feedforward: bool = False

    def __post_init__(self) -> None:
        check_types(self)
        if not (is_finite(self.gmc_K1) and self.gmc_K1 >= 0):
            raise ValueError(f"ControlSettings.gmc_K1 = {self.gmc_K1!r} must be non-negative [1/min]")
        if not (is_finite(self.gmc_K2) and self.gmc_K2 >= 0):
            raise ValueError(f"ControlSettings.gmc_K2 = {self.gmc_K2!r} must be non-negative [1/min^2]")
        _positive("ControlSettings.pi_gain", self.pi_gain, 1e8)
        _positive("ControlSettings.pi_integral_time", self.pi_integral_time, 1e6)
        if self.level not in ("paper", "retuned"):
            raise ValueError(f"ControlSettings.level = {self.level!r} is not one of ('paper', 'retuned')")
        _positive("ControlSettings.level_gain", self.level_gain, 1e6)
        _positive("ControlSettings.level_integral_time", self.level_integral_time, 1e7)
        _positive("ControlSettings.distillate_max", self.distillate_max, 1e6)
        if self.pi_direction not in ("physical", "paper"):
            raise ValueError(f"ControlSettings.pi_direction = {self.pi_direction!r} is not one of ('physical', 'paper')")
        _positive("ControlSettings.pi_tuned_gain", self.pi_tuned_gain, 1e8)
        _positive("ControlSettings.pi_tuned_integral_time", self.pi_tuned_integral_time, 1e6)
        if not isinstance(self.cgmc, CascadeTuning):
            raise ValueError(f"ControlSettings.cgmc = {self.cgmc!r} is not a CascadeTuning")
        if not isinstance(self.level_feedforward, bool):
            raise ValueError(f"ControlSettings.level_feedforward = {self.level_feedforward!r} must be true or false")
        if self.reflux_ceiling not in ("bound", "condensate"):
            raise ValueError(f"ControlSettings.reflux_ceiling = {self.reflux_ceiling!r} is not one of "
                             "('bound', 'condensate')")

    @property
    def level_pi(self) -> tuple[float, float]:
        """(K_cD [mol/min per mol], tau_D [min]) in force."""
        return (1e-6, 10_000.0) if self.level == "paper" else (self.level_gain, self.level_integral_time)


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
        ``"startup"``: total reflux from the charge to ``operation.production_start``;
        ``"estimator"``: startup, then production in open loop (R held at V_NT(t_p) - D_s,
        level controller on) with the ASE running; ``"control"``: startup, then production
        with each of ``controllers`` on identical conditions.
    column, charge, operation
        Configuration (paper Table 1 and our calibration by default).
    output_interval : float
        Time between output rows in the startup [min].
    asymptote_horizon : float
        For ``startup``: total-reflux time at which x_D is taken as its asymptote [min].
    t_end : float
        End of production [min].
    control_interval : float
        Sample time of estimator and controllers, and output interval in production [min].
    schedule : Schedule
        Set points, disturbances and noise during production.
    estimator_initial : (float, float) or None
        Initial (V_NT·y_NT [mol/min], k_B [-]) estimates; None starts at the true values.
    ase : ASETuning
        Estimator gains.
    controllers : tuple of str
        Runs to make: ``"gmc_ase"``, ``"pi"`` (``control``) or ``"open_loop"`` (``estimator``).
    control : ControlSettings
        Controller tunings and the level-controller choice.
    actuation : {"ramp", "hold"}
        How a new flow demand is applied over the sample (see simulation.closed_loop).
    assessment_start : float or None
        Start of the error metrics (ISE, IAE, max ``|error|``, set-point settling) [min]; None
        means t_p.  A disturbance scenario starts them after the approach to its operating
        point, so that they measure the disturbance's rejection, not the first set-point move.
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
    t_end: float = 185.0
    control_interval: float = 0.05
    schedule: Schedule = field(default_factory=Schedule)
    estimator_initial: tuple[float, float] | None = None
    ase: ASETuning = field(default_factory=ASETuning)
    controllers: tuple[str, ...] = ()
    control: ControlSettings = field(default_factory=ControlSettings)
    actuation: str = "ramp"
    assessment_start: float | None = None

    def __post_init__(self) -> None:
        check_types(self)
        if not _ID.fullmatch(self.id):
            raise ValueError(f"Scenario.id = {self.id!r} must be 1 to 64 letters, digits, '_', '-' or '.', "
                             "starting with a letter or digit (it names the scenario's files)")
        if self.kind not in KINDS:
            raise ValueError(f"Scenario.kind = {self.kind!r} is not one of {KINDS}")
        if not (isinstance(self.output_interval, (int, float)) and 0.01 <= self.output_interval <= 1.0):
            raise ValueError(f"Scenario.output_interval = {self.output_interval!r} min is outside [0.01, 1]")
        if not (isinstance(self.asymptote_horizon, (int, float))
                and self.operation.production_start < self.asymptote_horizon <= 1e5):
            raise ValueError(f"Scenario.asymptote_horizon = {self.asymptote_horizon!r} min must lie in "
                             f"(operation.production_start = {self.operation.production_start}, 1e5] min")
        self.charge.check_fits(self.column)
        if self.actuation not in ACTUATIONS:
            raise ValueError(f"Scenario.actuation = {self.actuation!r} is not one of {ACTUATIONS}")
        if self.kind == "startup":
            self._check_startup()
            return
        self._check_production_times()
        self._check_runs()
        self._check_production_schedule()
        if self.estimator_initial is not None:
            if len(self.estimator_initial) != 2:
                raise ValueError("Scenario.estimator_initial must be (V_NT·y_NT [mol/min], k_B [-])")
            _positive("Scenario.estimator_initial[0] (V_NT·y_NT)", self.estimator_initial[0], 1e6)
            _positive("Scenario.estimator_initial[1] (k_B)", self.estimator_initial[1], 1e3)
        self._check_physics()

    def _check_production_times(self) -> None:
        """The control interval, the end and the start of the assessment, in whole samples."""
        t_p = self.operation.production_start
        if not (isinstance(self.control_interval, (int, float)) and 0.001 <= self.control_interval <= 1.0):
            raise ValueError(f"Scenario.control_interval = {self.control_interval!r} min is outside [0.001, 1]")
        if not (is_finite(self.t_end) and t_p < self.t_end <= t_p + 5000):
            raise ValueError(f"Scenario.t_end = {self.t_end!r} min must lie in (production_start, production_start "
                             f"+ 5000] = ({t_p}, {t_p + 5000}] min")
        n = (self.t_end - t_p) / self.control_interval
        if n > 200_000:
            raise ValueError(f"Scenario: {n:.0f} control intervals of {self.control_interval} min from {t_p} to "
                             f"{self.t_end} min is more than the 200 000 allowed")
        if abs(n - round(n)) > 1e-6:
            raise ValueError(f"Scenario.t_end - production_start = {self.t_end - t_p} min is not a whole "
                             f"number of control intervals of {self.control_interval} min")
        if self.assessment_start is not None and not (
                isinstance(self.assessment_start, (int, float)) and t_p <= self.assessment_start < self.t_end):
            raise ValueError(f"Scenario.assessment_start = {self.assessment_start!r} min must lie in "
                             f"[production_start, t_end) = [{t_p}, {self.t_end}) min")

    def _check_runs(self) -> None:
        """The runs to make: known for the scenario's kind, each once."""
        allowed = ("open_loop",) if self.kind == "estimator" else CONTROLLERS
        if not self.controllers:
            raise ValueError(f"Scenario.controllers is empty; choose from {allowed}")
        for c in self.controllers:
            if c not in allowed:
                raise ValueError(f"unknown controller {c!r} for a {self.kind} scenario; allowed: {allowed}")
        dup = sorted({c for c in self.controllers if self.controllers.count(c) > 1})
        if dup:
            raise ValueError(f"Scenario.controllers lists {', '.join(dup)} more than once (each run is made once)")

    def _check_physics(self) -> None:
        """A bubble point at every scheduled pressure, and set points below the azeotrope."""
        from ..thermo.vle import check_mixture

        for t, P in self.schedule.pressure:
            try:
                check_mixture(self.column.mixture, P)
            except ValueError as err:
                raise ValueError(f"Schedule.pressure at t = {t} min: {err}") from None
        x_top = SensorModel(self.column.mixture, self.column.pressure).x_top
        for t, sp in self.schedule.setpoint:
            if not sp < x_top:
                raise ValueError(f"Schedule.setpoint x_Dsp = {sp} at t = {t} min is infeasible: it must lie "
                                 f"below the azeotrope x = {x_top:.4f} (the column cannot distil past it)")

    def _check_startup(self) -> None:
        """A startup runs at total reflux with the operation's inputs: a schedule or runs would
        be ignored, so they are refused."""
        s = self.schedule
        for name in ("setpoint", "heat_input", "efficiency", "pressure"):
            if getattr(s, name):
                raise ValueError(f"Schedule.{name} is not used by a startup scenario (total reflux with "
                                 "the operation's inputs); remove it, or choose kind = \"estimator\" or \"control\"")
        if s.faults:
            raise ValueError("measurement.faults are not used by a startup scenario (no sensor is read); remove "
                             "them, or choose kind = \"estimator\" or \"control\"")
        if self.controllers:
            raise ValueError(f"Scenario.controllers = {self.controllers!r}: a startup scenario runs no controller; "
                             "leave it empty, or choose kind = \"estimator\" or \"control\"")

    def _check_production_schedule(self) -> None:
        """Steps before t_p would act only as a jump at t_p: refused; a control scenario needs
        a set point in force from t_p; the charge must hold the ethanol the set points ask for."""
        s, t_p = self.schedule, self.operation.production_start
        for name in ("heat_input", "efficiency", "pressure"):
            for i, (t, _) in enumerate(getattr(s, name)):
                if t < t_p - 1e-9:
                    raise ValueError(f"Schedule.{name}[{i}] at t = {t} min is before operation.production_start "
                                     f"= {t_p} min: disturbances act in production; the startup runs with the "
                                     "operation's inputs")
        for i, f in enumerate(s.faults):
            if f.end <= t_p + 1e-9:
                raise ValueError(f"measurement.faults[{i}] ends at {f.end} min, before production starts at "
                                 f"{t_p} min (no sensor is read in the startup)")
        if not 0.0 < self.charge.composition < 1.0:
            raise ValueError(f"Charge.composition = {self.charge.composition!r} must lie in (0, 1) for a "
                             "production scenario (the charge must hold both components)")
        if self.kind != "control":
            return
        sp = s.setpoint
        if not sp:
            raise ValueError("Schedule.setpoint is empty: a control scenario needs a set point in force from "
                             f"operation.production_start = {t_p} min, e.g. [[{t_p}, 0.87]]")
        if sp[0][0] > t_p + 1e-9:
            raise ValueError(f"Schedule.setpoint[0] at t = {sp[0][0]} min is after operation.production_start = "
                             f"{t_p} min: the controllers need a set point from t_p; start with [{t_p}, ...]")
        if len(sp) > 1 and sp[1][0] <= t_p + 1e-9:
            raise ValueError(f"Schedule.setpoint[1] at t = {sp[1][0]} min is at or before operation.production_start "
                             f"= {t_p} min: only the last set point before t_p would count; give one")
        ethanol = self.charge.total * self.charge.composition
        for i, (t, v) in enumerate(sp):
            if v * self.column.drum_holdup > ethanol:
                raise ValueError(f"Schedule.setpoint[{i}] x_Dsp = {v} at t = {t} min is infeasible: the drum "
                                 f"({self.column.drum_holdup} mol) would hold {v * self.column.drum_holdup:.0f} mol "
                                 f"of ethanol, more than the charge's {ethanol:.0f} mol")

_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}")

#: Controllers a ``control`` scenario may compare: the paper's GMC-ASE, the cascade GMC, the
#: paper's PI and the PI tuned like the cascade (docs/cgmc.md).
CONTROLLERS = ("gmc_ase", "cgmc_ase", "pi", "pi_tuned")
