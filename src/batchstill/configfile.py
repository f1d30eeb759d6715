"""A scenario as a TOML file: write one (complete and commented), read one (validated).

Layout (top-level tables) and the objects they fill::

    [scenario]        Scenario's own fields (id, kind, times, controllers, ...)
    [mixture]         Column.mixture: [mixture.light], [mixture.heavy], [mixture.wilson]
    [column]          Column (and [column.trays]: TrayGeometry)
    [charge]          Charge
    [operation]       Operation
    [measurement]     the sensors: [measurement.noise] (Noise) and [[measurement.faults]]
    [estimator]       ASETuning
    [controller]      ControlSettings
    [schedule]        set points and disturbances (Schedule)

Reading validates everything before any computation: unknown keys, types, ranges and the
physical consistency checks of the configuration objects.  Every problem is collected and
reported at once (:class:`ConfigError`), each naming the key path, the value and what is
allowed.  A missing key takes its default (the built-in scenario's value when one is named).
"""

from __future__ import annotations

import functools
import re
import tomllib
import types
import typing
from dataclasses import MISSING, fields, is_dataclass, replace
from pathlib import Path

from .column.config import Charge, Column, Operation
from .estimation.ase import ASETuning
from .scenarios.base import ControlSettings, Scenario
from .simulation.schedule import Noise, Schedule, SensorFault
from .thermo.mixture import Mixture
from .control.cascade import CascadeTuning  # noqa: F401  (named in messages)

#: One line of documentation per key (description and unit), written as the key's comment.
FIELD_DOCS: dict[str, str] = {
    "Scenario.id": "short name of the scenario",
    "Scenario.figure": "the paper's figure it reproduces",
    "Scenario.title": "one-line description",
    "Scenario.kind": 'what runs: "startup", "estimator" (open loop + ASE) or "control"',
    "Scenario.output_interval": "time between output rows in the startup [min], (0, 1]",
    "Scenario.asymptote_horizon": "total-reflux time taken as the asymptote of x_D (startup) [min]",
    "Scenario.t_end": "end of production [min]",
    "Scenario.control_interval": "sample time of estimator and controllers, output interval in production [min]",
    "Scenario.estimator_initial": "initial [V_NT*y_NT mol/min, k_B -] estimates; [] = the true values at t_p",
    "Scenario.controllers": 'runs: "open_loop" (estimator scenarios); "gmc_ase", "cgmc_ase", "pi", "pi_tuned" (control)',
    "Scenario.actuation": 'how a new flow demand is applied: "ramp" over the sample or "hold"',
    "Scenario.assessment_start": 'start of the error metrics (ISE, IAE, ...) [min]; "t_p" for the start of production',
    "Component.name": "component name",
    "Component.antoine_a": "Antoine A of ln(P/kPa) = A - B/(T/degC + C) [-]",
    "Component.antoine_b": "Antoine B [K]",
    "Component.antoine_c": "Antoine C [K]",
    "Component.molar_volume": "liquid molar volume [cm3/mol]",
    "Component.cp_liquid": "liquid heat capacity [J/(mol K)]",
    "Component.dh_vap_nbp": "enthalpy of vaporisation at the normal boiling point [kJ/mol]",
    "Component.t_boil": "normal boiling point [K]",
    "Component.t_crit": "critical temperature [K]",
    "Component.sources": "citations of the constants",
    "WilsonParameters.a12": "Wilson lambda12 - lambda11 [cal/mol]",
    "WilsonParameters.a21": "Wilson lambda21 - lambda22 [cal/mol]",
    "WilsonParameters.volume_ratio": "V2/V1 [-]; leave out to take it from the molar volumes",
    "WilsonParameters.source": "where the parameters come from",
    "Column.n_trays": "trays above the still [-]",
    "Column.murphree_efficiency": "vapour Murphree efficiency of the trays [-], (0, 1]",
    "Column.drum_holdup": "reflux-drum holdup, constant at total reflux [mol]",
    "Column.drum_min_holdup": "minimum drum holdup: reflux + distillate limited to the condensate there [mol]",
    "Column.drum_limit_band": "width of the smooth transition to that limit [mol]",
    "Column.tray_dry_holdup": "a tray below this holdup has dried out: the batch ends [mol]",
    "Column.still_dry_holdup": "a still below this holdup has run dry: the batch ends [mol]",
    "Column.pressure": "nominal column pressure, also the sensor model's [Pa]",
    "Column.drum_model": '"physical" (conserves ethanol) or "paper_eq19" (the paper\'s drum, diagnostic)',
    "TrayGeometry.diameter": "column inside diameter [m]",
    "TrayGeometry.active_area_fraction": "tray active area over the cross-section [-]",
    "TrayGeometry.weir_length": "outlet weir length [m], at most the diameter",
    "TrayGeometry.weir_height": "outlet weir height [m]",
    "TrayGeometry.weir_coefficient": "Francis weir coefficient [m^0.5/s] (1.84 in SI)",
    "Charge.total": "total charge, every holdup included [mol]",
    "Charge.composition": "ethanol mole fraction of the charge [-]",
    "Charge.tray_holdup": "liquid on each tray at the start [mol]",
    "Operation.heat_input": "heat input to the still [kJ/min]",
    "Operation.distillate_flow": "distillate flow in production, bias of the level PI [mol/min]",
    "Operation.production_start": "end of the total-reflux startup t_p [min]",
    "Operation.reflux_max": "upper bound of the reflux flow [mol/min]",
    "Noise.T_D": "standard deviation of the drum temperature noise [K]",
    "Noise.T_B": "standard deviation of the still temperature noise [K]",
    "Noise.T_1": "standard deviation of the tray-1 temperature noise [K]",
    "Noise.T_NT": "standard deviation of the top-tray temperature noise [K]",
    "Noise.seed": "seed of the noise generator [-]",
    "Noise.interval": "the noise holds each value for this long [min]",
    "SensorFault.sensor": 'faulty sensor: "T_D", "T_B", "T_1" or "T_NT"',
    "SensorFault.kind": '"stuck" (frozen reading), "missing" (no reading) or "bias"',
    "SensorFault.start": "fault begins [min]",
    "SensorFault.end": "fault ends [min]",
    "SensorFault.value": 'offset of a "bias" fault [K]',
    "ASETuning.alpha1": "gain of the x_D correction [1/min]",
    "ASETuning.alpha2": "gain of the V_NT*y_NT correction [1/min]",
    "ASETuning.alpha3": "gain of the x_B correction [1/min]",
    "ASETuning.alpha4": "gain of the k_B correction [1/min]",
    "ASETuning.drum_term": '"paper" (eq. 24) or "holdup_corrected" (adds x_D dm_D/dt from the measured holdup)',
    "ControlSettings.gmc_K1": "GMC proportional tuning K1 [1/min]",
    "ControlSettings.gmc_K2": "GMC integral tuning K2 [1/min^2]",
    "ControlSettings.pi_gain": "|Kc| of the composition PI [mol/min per mole fraction]",
    "ControlSettings.pi_integral_time": "tau_i of the composition PI [min]",
    "ControlSettings.level": 'drum level PI: "paper" (Kc_D = 1e-6, tau_D = 1e4 min) or "retuned"',
    "ControlSettings.level_gain": "Kc_D of the retuned level PI [mol/min per mol]",
    "ControlSettings.level_integral_time": "tau_D of the retuned level PI [min]",
    "ControlSettings.distillate_max": "upper bound of the distillate flow [mol/min]",
    "ControlSettings.pi_direction": '"physical" (more reflux when x_D is low) or "paper" (the literal K_c < 0)',
    "ControlSettings.pi_tuned_gain": "|Kc| of pi_tuned [mol/min per mole fraction] (batchstill tune pi_tuned)",
    "ControlSettings.pi_tuned_integral_time": "tau_i of pi_tuned [min]",
    "ControlSettings.reflux_ceiling": '"bound" (R <= reflux_max) or "condensate" (also R <= V_NT: the drum is held)',
    "ControlSettings.level_feedforward": "distillate = V_NT - R plus the level PI's correction (holds the drum)",
    "CascadeTuning.K1": "cgmc outer (drum) GMC proportional tuning [1/min]",
    "CascadeTuning.K2": "cgmc outer GMC integral tuning [1/min^2]",
    "CascadeTuning.K3": "cgmc inner (top tray) GMC tuning [1/min]",
    "CascadeTuning.alpha_drum": "gain of the drum observer [1/min]",
    "CascadeTuning.alpha_tray": "gain of the top-tray observer [1/min]",
    "CascadeTuning.filter_time": "time constant of the filter on T_D and T_NT [min]",
    "CascadeTuning.tray_holdup": "nominal top-tray holdup [mol]",
    "CascadeTuning.min_difference": "floor of x_D - x_NT in the inner law [-]",
    "CascadeTuning.K1_up": "outer proportional tuning while x_D is below its set point [1/min]; leave out for K1",
    "CascadeTuning.noise_ref": "temperature noise [K] at which a reading's weight halves (drum observer, filters)",
    "CascadeTuning.noise_ref_tray": "T_NT noise [K] at which the top-tray observer's gain halves; leave out for none",
    "Schedule.setpoint": "[[time min, x_Dsp -], ...] set-point steps",
    "Schedule.heat_input": "[[time min, Q_R kJ/min], ...] heat-input steps",
    "Schedule.efficiency": "[[time min, efficiency -], ...] Murphree-efficiency steps",
    "Schedule.pressure": "[[time min, pressure Pa], ...] column-pressure steps",
    "Schedule.heat_input_told": "whether the estimator is told the actual heat input",
}

_TOP = ("scenario", "mixture", "column", "charge", "operation", "measurement", "estimator",
        "controller", "schedule")


#: Configuration classes and the TOML tables they are read from (messages name key paths).
_TABLE_OF = {"Scenario": "scenario", "Column": "column", "TrayGeometry": "column.trays", "Charge": "charge",
             "Operation": "operation", "ASETuning": "estimator", "ControlSettings": "controller",
             "Noise": "measurement.noise", "Schedule": "schedule", "WilsonParameters": "mixture.wilson",
             "SensorFault": "measurement.faults[]", "CascadeTuning": "controller.cgmc"}
_CLASS_FIELD = re.compile(r"\b(" + "|".join(_TABLE_OF) + r")\.(\w+)")


def _key_paths(message: str) -> str:
    """``Charge.tray_holdup`` -> ``charge.tray_holdup`` in a message."""
    return _CLASS_FIELD.sub(lambda m: f"{_TABLE_OF[m.group(1)]}.{m.group(2)}", message)


class ConfigError(ValueError):
    """Every problem found in a configuration file, one per line.

    Parameters
    ----------
    problems : list of str
        One message a problem, each naming the key path, the value and what is allowed.
    """

    def __init__(self, problems: list[str]):
        self.problems = [_key_paths(p) for p in problems]
        super().__init__("\n".join(self.problems))


# ------------------------------------------------------------------------------------------
# writing
# ------------------------------------------------------------------------------------------

def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)  # round-trips exactly
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML form for {v!r}")


def _table(name: str, obj, skip=(), lines=None) -> list[str]:
    lines = [] if lines is None else lines
    lines.append(f"[{name}]")
    nested = []
    for f in fields(obj):
        if f.name in skip:
            continue
        v = getattr(obj, f.name)
        doc = FIELD_DOCS.get(f"{type(obj).__name__}.{f.name}", "")
        if is_dataclass(v):
            nested.append((f"{name}.{f.name}", v))
            continue
        if isinstance(v, dict):
            nested.append((f"{name}.{f.name}", v))
            continue
        if v is None:
            lines.append(f"# {f.name} =   # {doc}")
            continue
        lines.append(f"{f.name} = {_toml_value(v)}   # {doc}")
    lines.append("")
    for sub, v in nested:
        if isinstance(v, dict):
            lines.append(f"[{sub}]")
            lines += [f"{k} = {_toml_value(x)}" for k, x in v.items()]
            lines.append("")
        else:
            _table(sub, v, lines=lines)
    return lines


def scenario_to_toml(scn: Scenario) -> str:
    """The complete, commented TOML of ``scn`` (every parameter with its unit).

    Parameters
    ----------
    scn : Scenario
        Any scenario, built-in or not.

    Returns
    -------
    str
        TOML that :func:`load_scenario` reads back to an equal scenario.
    """
    from . import __version__

    lines = [f"# batchstill {__version__} scenario configuration: {scn.id} ({scn.figure})",
             "# Every value is written with its unit; a missing key takes the built-in default.",
             "# Run with:  batchstill run --config THIS_FILE.toml --out DIR", ""]
    _table("scenario", scn, skip=("column", "charge", "operation", "schedule", "ase", "control",
                                   "estimator_initial"), lines=lines)
    lines.insert(len(lines) - 1, f"estimator_initial = {_toml_value(list(scn.estimator_initial or []))}   "
                                  f"# {FIELD_DOCS['Scenario.estimator_initial']}")
    if scn.assessment_start is None:  # TOML has no null: the start of production is written "t_p"
        lines = [f'assessment_start = "t_p"   # {FIELD_DOCS["Scenario.assessment_start"]}'
                 if ln.startswith("# assessment_start =") else ln for ln in lines]
    _table("mixture", scn.column.mixture, lines=lines)
    _table("column", scn.column, skip=("mixture",), lines=lines)
    _table("charge", scn.charge, lines=lines)
    _table("operation", scn.operation, lines=lines)
    lines += ["[measurement]", "# temperatures of the drum (T_D), still (T_B) and tray 1 (T_1); compositions from",
              "# them by the sensor model at column.pressure", ""]
    _table("measurement.noise", scn.schedule.noise, lines=lines)
    for fault in scn.schedule.faults:
        lines.append("[[measurement.faults]]")
        lines += [f"{f.name} = {_toml_value(getattr(fault, f.name))}   # {FIELD_DOCS[f'SensorFault.{f.name}']}"
                  for f in fields(fault)]
        lines.append("")
    if not scn.schedule.faults:
        lines += ["# [[measurement.faults]]   # a sensor fault, any number of them:",
                  '# sensor = "T_D"   # ' + FIELD_DOCS["SensorFault.sensor"],
                  '# kind = "stuck"   # ' + FIELD_DOCS["SensorFault.kind"],
                  "# start = 160.0   # " + FIELD_DOCS["SensorFault.start"],
                  "# end = 170.0   # " + FIELD_DOCS["SensorFault.end"],
                  "# value = 0.0   # " + FIELD_DOCS["SensorFault.value"], ""]
    _table("estimator", scn.ase, lines=lines)
    _table("controller", scn.control, lines=lines)
    _table("schedule", scn.schedule, skip=("noise", "faults"), lines=lines)
    return "\n".join(lines).rstrip() + "\n"


# ------------------------------------------------------------------------------------------
# reading
# ------------------------------------------------------------------------------------------

def _type_name(v) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(v), type(v).__name__)


def _coerce(path: str, value, hint, problems: list[str]):
    """``value`` converted to the field's type ``hint``, or a problem recorded (returns MISSING)."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is float or (origin in (typing.Union, types.UnionType) and float in args):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            problems.append(f"{path} = {value!r} must be a number, not {_type_name(value)}")
            return MISSING
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            problems.append(f"{path} = {value!r} must be an integer, not {_type_name(value)}")
            return MISSING
        return value
    if hint is bool:
        if not isinstance(value, bool):
            problems.append(f"{path} = {value!r} must be true or false, not {_type_name(value)}")
            return MISSING
        return value
    if hint is str or origin is typing.Literal:
        if not isinstance(value, str):
            problems.append(f"{path} = {value!r} must be a string, not {_type_name(value)}")
            return MISSING
        return value
    if hint is dict:
        if not isinstance(value, dict) or not all(isinstance(v, str) for v in value.values()):
            problems.append(f"{path} must be a table of strings")
            return MISSING
        return dict(value)
    if origin is tuple:
        if not isinstance(value, list):
            problems.append(f"{path} = {value!r} must be an array, not {_type_name(value)}")
            return MISSING
        inner = args[0] if args else None
        if inner is str:
            if not all(isinstance(v, str) for v in value):
                problems.append(f"{path} = {value!r} must be an array of strings")
                return MISSING
            return tuple(value)
        # steps: an array of [time, value] pairs
        out = []
        for i, item in enumerate(value):
            if not (isinstance(item, list) and len(item) == 2
                    and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in item)):
                problems.append(f"{path}[{i}] = {item!r} must be a [time, value] pair of numbers")
                return MISSING
            out.append((float(item[0]), float(item[1])))
        return tuple(out)
    raise TypeError(f"no reader for {path} of type {hint!r}")  # a programming error


@functools.cache
def _type_hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _same_value(old, new) -> bool:
    """Whether ``new`` is ``old`` to the letter (the same type and text: 5 is not 5.0)."""
    return type(old) is type(new) and repr(old) == repr(new)


def _build(cls, table, path: str, base, problems: list[str], *, skip=(), extra=None):
    """An instance of dataclass ``cls`` from TOML ``table`` over defaults ``base``.

    Each value is type-checked, then checked alone against ``base`` (so that every bad value
    is reported, not only the first), then the whole object is made (consistency checks).
    """
    if not isinstance(table, dict):
        problems.append(f"{path} must be a table, not {_type_name(table)}")
        return base
    hints = _type_hints(cls)
    names = {f.name for f in fields(cls)} - set(skip)
    for key in table:
        if key not in names:
            problems.append(f"{path}.{key}: unknown key (allowed: {', '.join(sorted(names))})")
    values = dict(extra or {})
    n_before = len(problems)
    if extra:
        try:  # the sub-objects together, before the scalars are checked one by one
            base = replace(base, **extra)
        except (ValueError, TypeError) as err:
            problems.append(f"{path}: {err}")
            return base
    scalars = {}
    for f in fields(cls):
        if f.name in skip or f.name not in table:
            continue
        key = f"{path}.{f.name}"
        hint = hints[f.name]
        if is_dataclass(getattr(base, f.name)):
            values[f.name] = _build(hint, table[f.name], key, getattr(base, f.name), problems)
            continue
        v = _coerce(key, table[f.name], hint, problems)
        if v is not MISSING:
            scalars[f.name] = v
    if len(problems) > n_before:
        return base
    # only what differs from the defaults is replaced (a full file, e.g. a sweep's base, repeats
    # most of them; the object is checked whole either way)
    changed = {k: v for k, v in values.items() if getattr(base, k) is not v}
    changed.update((k, v) for k, v in scalars.items() if not _same_value(getattr(base, k), v))
    if not changed:
        return base
    try:
        return replace(base, **changed)
    except (ValueError, TypeError) as whole:
        # find the culprits: each value alone over the defaults (reports every bad value, not
        # only the first); if none fails alone, the combination is inconsistent
        for name, v in scalars.items():
            try:
                replace(base, **values, **{name: v})
            except (ValueError, TypeError) as err:
                problems.append(f"{path}.{name}: {err}")
        if len(problems) == n_before:
            problems.append(f"{path}: {whole}")
        return base


def _checked_mixture(mixture: Mixture, base: Mixture, column_table, pressure: float, problems: list[str]) -> Mixture:
    """``mixture`` if its bubble point is physical at the column pressure; otherwise the problem
    is recorded against the constants that make it fail, and ``base`` is returned."""
    from .thermo.vle import check_mixture

    P = column_table.get("pressure", pressure) if isinstance(column_table, dict) else pressure
    if isinstance(P, bool) or not isinstance(P, (int, float)) or not 5e3 <= P <= 1e6:
        P = pressure  # a bad pressure is reported with the column
    try:
        check_mixture(mixture, float(P))
        return mixture
    except ValueError as whole:
        culprits = []
        for part in ("light", "heavy", "wilson"):
            new_part, old_part = getattr(mixture, part), getattr(base, part)
            for f in fields(new_part):
                new, old = getattr(new_part, f.name), getattr(old_part, f.name)
                if f.compare and new != old:
                    trial = replace(base, **{part: replace(old_part, **{f.name: new})})
                    try:
                        check_mixture(trial, float(P))
                    except ValueError:
                        culprits.append(f"mixture.{part}.{f.name} = {new!r}")
        problems.append(f"{', '.join(culprits) or 'mixture'}: {whole}")
        return base


def _faults(items, path: str, problems: list[str]) -> tuple[SensorFault, ...]:
    if not isinstance(items, list):
        problems.append(f"{path} must be an array of tables ([[measurement.faults]])")
        return ()
    out = []
    for i, item in enumerate(items):
        f = _build(SensorFault, item, f"{path}[{i}]", SensorFault(), problems)
        out.append(f)
    return tuple(out)


def scenario_from_dict(data: dict, *, source: str = "<config>") -> Scenario:
    """A validated :class:`Scenario` from parsed TOML; raises :class:`ConfigError`.

    Parameters
    ----------
    data : dict
        The tables of a scenario file, as :mod:`tomllib` reads them.
    source : str
        What the data came from, for the messages.

    Returns
    -------
    Scenario
        The scenario the tables declare.
    """
    from .scenarios import SCENARIOS

    problems: list[str] = []
    for key in data:
        if key not in _TOP:
            problems.append(f"{key}: unknown table (allowed: {', '.join(_TOP)})")
    sc = data.get("scenario", {})
    if not isinstance(sc, dict):
        problems.append("scenario must be a table")
        sc = {}
    base = SCENARIOS.get(sc.get("id")) if isinstance(sc.get("id"), str) else None
    base = base or _default_scenario(sc.get("kind"))
    mixture = _build(Mixture, data.get("mixture", {}), "mixture", base.column.mixture, problems)
    mixture = _checked_mixture(mixture, base.column.mixture, data.get("column", {}), base.column.pressure, problems)
    column = _build(Column, data.get("column", {}), "column", base.column, problems, skip=("mixture",),
                    extra={"mixture": mixture})
    charge = _build(Charge, data.get("charge", {}), "charge", base.charge, problems)
    operation = _build(Operation, data.get("operation", {}), "operation", base.operation, problems)
    ase = _build(ASETuning, data.get("estimator", {}), "estimator", base.ase, problems)
    control = _build(ControlSettings, data.get("controller", {}), "controller", base.control, problems)
    meas = data.get("measurement", {})
    if not isinstance(meas, dict):
        problems.append("measurement must be a table")
        meas = {}
    for key in meas:
        if key not in ("noise", "faults"):
            problems.append(f"measurement.{key}: unknown key (allowed: faults, noise)")
    noise = _build(Noise, meas.get("noise", {}), "measurement.noise", base.schedule.noise, problems)
    faults = _faults(meas["faults"], "measurement.faults", problems) if "faults" in meas else base.schedule.faults
    schedule = _build(Schedule, data.get("schedule", {}), "schedule", base.schedule, problems,
                      skip=("noise", "faults"), extra={"noise": noise, "faults": faults})
    init = sc.get("estimator_initial", MISSING)
    if init is not MISSING:
        if not (isinstance(init, list) and len(init) in (0, 2)
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in init)):
            problems.append(f"scenario.estimator_initial = {init!r} must be [] or [V_NT*y_NT, k_B]")
            init = MISSING
    if problems:
        raise ConfigError([f"{source}: {p}" for p in problems])
    values = {"column": column, "charge": charge, "operation": operation, "schedule": schedule,
              "ase": ase, "control": control}
    if init is not MISSING:
        values["estimator_initial"] = tuple(float(v) for v in init) or None
    scalars = {k: v for k, v in sc.items() if k != "estimator_initial"}
    if scalars.get("assessment_start") == "t_p":
        del scalars["assessment_start"]
        values["assessment_start"] = None
    scn = _build(Scenario, scalars, "scenario", base, problems,
                 skip=tuple(values) + ("estimator_initial",), extra=values)
    if problems:
        raise ConfigError([f"{source}: {p}" for p in problems])
    return scn


def _default_scenario(kind) -> Scenario:
    """The defaults of a file that names no built-in scenario: Table 1, and the runs of its kind;
    a control scenario compares every controller with the benchmark's held drum (the fair
    comparison of docs/cgmc.md)."""
    from .scenarios import CONTROLLERS
    from .scenarios.benchmark import HELD_DRUM

    kind = kind if kind in ("startup", "estimator", "control") else "startup"
    runs = {"startup": (), "estimator": ("open_loop",), "control": CONTROLLERS}[kind]
    control = HELD_DRUM if kind == "control" else ControlSettings()
    schedule = Schedule() if kind == "startup" else Schedule(setpoint=((140.0, 0.87),))
    return Scenario(id="custom", figure="-", title="custom scenario", kind=kind, controllers=runs,
                    control=control, schedule=schedule)


def load_scenario(path) -> Scenario:
    """Read and validate a scenario TOML file; raises :class:`ConfigError` listing every problem
    (malformed TOML: the line and column).

    Parameters
    ----------
    path : str or path-like
        The scenario file (as ``batchstill config`` writes it; a missing key takes the built-in
        scenario's value).

    Returns
    -------
    Scenario
        The scenario the file declares.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError([f"{p}: {'is a directory, not a file' if p.is_dir() else 'no such file'}"])
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as err:
        raise ConfigError([f"{p}: not UTF-8 text ({err.reason})"]) from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError([f"{p}: malformed TOML: {err}"]) from None
    except RecursionError:
        raise ConfigError([f"{p}: arrays or tables are nested too deeply to be a scenario"]) from None
    except OSError as err:
        raise ConfigError([f"{p}: cannot be read ({err.strerror or err})"]) from None
    try:
        return scenario_from_dict(data, source=str(p))
    except RecursionError:
        raise ConfigError([f"{p}: arrays or tables are nested too deeply to be a scenario"]) from None

