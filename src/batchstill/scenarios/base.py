"""Scenario declarations: what is simulated, with which configuration, what changes when."""

from __future__ import annotations

import re
from dataclasses import field
from typing import Annotated, Literal

from pydantic import BeforeValidator

from ..column.config import Charge, Column, Operation
from ..control.cascade import CascadeTuning
from ..estimation.ase import ASETuning
from ..simulation.schedule import ACTUATIONS, Schedule
from ..thermo.sensor import SensorModel
from ..settings import Flag, Integer, Real, configuration, setting, tuple_of
from ..validation import check_range

#: The set-point steps of the paper's Fig. 8 (x_Dsp 0.87 -> 0.85 at 155 min -> 0.83 at 170 min),
#: shared by the servo scenarios of the paper and of the benchmark.
SERVO = ((140.0, 0.87), (155.0, 0.85), (170.0, 0.83))

KINDS = ("startup", "estimator", "control")
ScenarioKind = Literal[KINDS]


def _start(value):
    """``assessment_start`` as read: ``"t_p"`` (TOML has no null) is None, the start of production."""
    return None if value == "t_p" else value


def _initial(value):
    """``estimator_initial`` as read: an empty array is None (the true values at t_p)."""
    if isinstance(value, (list, tuple)):
        return tuple(value) or None
    return value


#: (``|K_c|`` [mol/min], tau_i [min]) of ``pi_tuned``: ``batchstill tune pi_tuned`` (docs/cgmc.md).
PI_TUNED = (12391.663, 4.2970)


def _positive(name: str, v, high: float = 1e9) -> None:
    check_range(name, v, 0.0, high, low_open=True)


_PAPER4 = "paper section 4"


@configuration("controller")
class ControlSettings:
    """Controllers and their tuning: the paper's (section 4), the tuned PI and the cascade.

    ``level``: the paper's drum level PI (K_cD = 1e-6 mol/min per mol, tau_D = 10 000 min) or
    ours, retuned with ``level_gain`` and ``level_integral_time`` (docs/deviations.md).
    ``pi_direction = "physical"`` raises the reflux when the distillate is too lean;
    ``"paper"`` is the paper's literal K_c = -9997.5 with e = x_Dsp - x_D, right only on the
    ``paper_eq19`` drum (docs/deviations.md).  ``reflux_ceiling = "condensate"`` also limits
    the reflux to the condensate V_NT, so that no controller drains the drum the level loop
    holds (the benchmark scenarios); it applies to every run alike.
    """

    gmc_K1: Annotated[Real, setting("GMC proportional tuning K1", "1/min", ge=0.0, le=1e6,
                                    source=_PAPER4)] = 5.0
    gmc_K2: Annotated[Real, setting("GMC integral tuning K2", "1/min^2", ge=0.0, le=1e6, source=_PAPER4)] = 0.0005
    pi_gain: Annotated[Real, setting("|Kc| of the composition PI", "mol/min per mole fraction", gt=0.0, le=1e8,
                                     source=_PAPER4)] = 9997.5
    pi_integral_time: Annotated[Real, setting("tau_i of the composition PI", "min", gt=0.0, le=1e6,
                                              source=_PAPER4)] = 0.992
    level: Annotated[Literal["paper", "retuned"], setting(
        'drum level PI: "paper" (Kc_D = 1e-6, tau_D = 1e4 min) or "retuned"')] = "paper"
    level_gain: Annotated[Real, setting("Kc_D of the retuned level PI", "mol/min per mol", gt=0.0,
                                        le=1e6)] = 0.5
    level_integral_time: Annotated[Real, setting("tau_D of the retuned level PI", "min", gt=0.0, le=1e7)] = 20.0
    distillate_max: Annotated[Real, setting("upper bound of the distillate flow", "mol/min", gt=0.0,
                                            le=1e6)] = 225.0
    pi_direction: Annotated[Literal["physical", "paper"], setting(
        '"physical" (more reflux when x_D is low) or "paper" (the literal K_c < 0)')] = "physical"
    pi_tuned_gain: Annotated[Real, setting("|Kc| of pi_tuned", "mol/min per mole fraction", gt=0.0, le=1e8,
                                           source="batchstill tune pi_tuned")] = PI_TUNED[0]
    pi_tuned_integral_time: Annotated[Real, setting("tau_i of pi_tuned", "min", gt=0.0, le=1e6,
                                                    source="batchstill tune pi_tuned")] = PI_TUNED[1]
    cgmc: Annotated[CascadeTuning, setting("tuning of cgmc_ase: [controller.cgmc]")] = field(
        default_factory=CascadeTuning)
    reflux_ceiling: Annotated[Literal["bound", "condensate"], setting(
        '"bound" (R <= reflux_max) or "condensate" (also R <= V_NT: the drum is held)')] = "bound"
    level_feedforward: Annotated[Flag, setting(
        "distillate = V_NT - R plus the level PI's correction (holds the drum)")] = False

    @property
    def level_pi(self) -> tuple[float, float]:
        """(K_cD [mol/min per mol], tau_D [min]) in force."""
        return (1e-6, 10_000.0) if self.level == "paper" else (self.level_gain, self.level_integral_time)


@configuration("scenario")
class Scenario:
    """A declared experiment.

    ``kind``: ``"startup"`` is total reflux from the charge to ``operation.production_start``;
    ``"estimator"`` is the startup, then production in open loop (R held at V_NT(t_p) - D_s,
    level controller on) with the ASE running; ``"control"`` is the startup, then production
    with each of ``controllers`` on identical conditions.  A disturbance scenario starts its
    error metrics (``assessment_start``) after the approach to its operating point, so that
    they measure the disturbance's rejection, not the first set-point move.
    """

    id: Annotated[str, setting("short name of the scenario, used on the command line and in file names")]
    figure: Annotated[str, setting("the paper's figure it reproduces")]
    title: Annotated[str, setting("one-line description")]
    kind: Annotated[Literal[KINDS], setting(
        'what runs: "startup", "estimator" (open loop + ASE) or "control"')] = "startup"
    column: Annotated[Column, setting("the column: [column] and [mixture]")] = field(default_factory=Column)
    charge: Annotated[Charge, setting("the initial charge: [charge]")] = field(default_factory=Charge)
    operation: Annotated[Operation, setting("operating data: [operation]")] = field(default_factory=Operation)
    output_interval: Annotated[Real, setting("time between output rows in the startup", "min", ge=0.01,
                                             le=1.0)] = 1.0
    asymptote_horizon: Annotated[Real, setting("total-reflux time taken as the asymptote of x_D (startup), after "
                                               "production_start", "min", gt=0.0, le=1e5)] = 700.0
    t_end: Annotated[Real, setting("end of production", "min", gt=0.0, le=1e5)] = 185.0
    control_interval: Annotated[Real, setting("sample time of estimator and controllers, output interval in "
                                              "production", "min", ge=0.001, le=1.0)] = 0.05
    schedule: Annotated[Schedule, setting("set points and disturbances: [schedule], [measurement]")] = field(
        default_factory=Schedule)
    estimator_initial: Annotated[tuple[Real, Real] | None, setting(
        "initial [V_NT*y_NT mol/min, k_B -] estimates; [] = the true values at t_p"),
        BeforeValidator(_initial)] = None
    ase: Annotated[ASETuning, setting("estimator gains: [estimator]")] = field(default_factory=ASETuning)
    controllers: Annotated[tuple_of(str), setting(
        'runs: "open_loop" (estimator scenarios); "gmc_ase", "cgmc_ase", "pi", "pi_tuned" (control)')] = ()
    control: Annotated[ControlSettings, setting("controllers and their tuning: [controller]")] = field(
        default_factory=ControlSettings)
    actuation: Annotated[Literal[ACTUATIONS], setting(
        'how a new flow demand is applied: "ramp" over the sample or "hold"')] = "ramp"
    assessment_start: Annotated[Real | None, setting(
        'start of the error metrics (ISE, IAE, ...); "t_p" (None) for the start of production', "min",
        ge=0.0, le=1e5), BeforeValidator(_start)] = None
    noise_seeds: Annotated[Integer, setting(
        "noise seeds a control scenario with noise runs, from measurement.noise.seed on; with more than one "
        "each run's metrics also hold their median and 90th percentile over the seeds", "-", ge=1,
        le=1000)] = 1

    def __post_init__(self) -> None:
        if not _ID.fullmatch(self.id):
            raise ValueError(f"Scenario.id = {self.id!r} must be 1 to 64 letters, digits, '_', '-' or '.', "
                             "starting with a letter or digit (it names the scenario's files)")
        if not self.operation.production_start < self.asymptote_horizon:
            raise ValueError(f"Scenario.asymptote_horizon = {self.asymptote_horizon!r} min must lie in "
                             f"(operation.production_start = {self.operation.production_start}, 1e5] min")
        self.charge.check_fits(self.column)
        if self.kind == "startup":
            self._check_startup()
            return
        self._check_production_times()
        self._check_runs()
        self._check_production_schedule()
        if self.estimator_initial is not None:
            _positive("Scenario.estimator_initial[0] (V_NT·y_NT)", self.estimator_initial[0], 1e6)
            _positive("Scenario.estimator_initial[1] (k_B)", self.estimator_initial[1], 1e3)
        self._check_physics()

    def _check_production_times(self) -> None:
        """The control interval, the end and the start of the assessment, in whole samples."""
        t_p = self.operation.production_start
        if not t_p < self.t_end <= t_p + 5000:
            raise ValueError(f"Scenario.t_end = {self.t_end!r} min must lie in (production_start, production_start "
                             f"+ 5000] = ({t_p}, {t_p + 5000}] min")
        n = (self.t_end - t_p) / self.control_interval
        if n > 200_000:
            raise ValueError(f"Scenario: {n:.0f} control intervals of {self.control_interval} min from {t_p} to "
                             f"{self.t_end} min is more than the 200 000 allowed")
        if abs(n - round(n)) > 1e-6:
            raise ValueError(f"Scenario.t_end - production_start = {self.t_end - t_p} min is not a whole "
                             f"number of control intervals of {self.control_interval} min")
        if self.assessment_start is not None and not t_p <= self.assessment_start < self.t_end:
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
