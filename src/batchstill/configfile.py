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

import re
import tomllib
from dataclasses import MISSING, fields, is_dataclass, replace
from pathlib import Path

from .column.config import Charge, Column, Operation, TrayGeometry
from .control.cascade import CascadeTuning
from .estimation.ase import ASETuning
from .scenarios.base import ControlSettings, Scenario
from .settings import TABLES, ConfigurationError, bounds, declarations, value_kind
from .simulation.schedule import Noise, Schedule, SensorFault
from .thermo.mixture import Component, Mixture, WilsonParameters

_TOP = ("scenario", "mixture", "column", "charge", "operation", "measurement", "estimator",
        "controller", "schedule")

_CLASS_FIELD = re.compile(r"\b(" + "|".join(TABLES) + r")\.(\w+)")


def _key_paths(message: str) -> str:
    """``Charge.tray_holdup`` -> ``charge.tray_holdup`` in a message (the TOML key path of a
    configuration class's field, :data:`batchstill.settings.TABLES`)."""
    return _CLASS_FIELD.sub(lambda m: f"{TABLES[m.group(1)]}.{m.group(2)}", message)


def _doc(cls, name: str) -> str:
    """The one-line comment of field ``name`` of ``cls``: what it is, its unit and range."""
    return next(d.comment for d in declarations(cls) if d.name == name)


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
        doc = _doc(type(obj), f.name)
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
                                  f"# {_doc(Scenario, 'estimator_initial')}")
    if scn.assessment_start is None:  # TOML has no null: the start of production is written "t_p"
        lines = [f'assessment_start = "t_p"   # {_doc(Scenario, "assessment_start")}'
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
        lines += [f"{f.name} = {_toml_value(getattr(fault, f.name))}   # {_doc(SensorFault, f.name)}"
                  for f in fields(fault)]
        lines.append("")
    if not scn.schedule.faults:
        lines += ["# [[measurement.faults]]   # a sensor fault, any number of them:",
                  '# sensor = "T_D"   # ' + _doc(SensorFault, "sensor"),
                  '# kind = "stuck"   # ' + _doc(SensorFault, "kind"),
                  "# start = 160.0   # " + _doc(SensorFault, "start"),
                  "# end = 170.0   # " + _doc(SensorFault, "end"),
                  "# value = 0.0   # " + _doc(SensorFault, "value"), ""]
    _table("estimator", scn.ase, lines=lines)
    _table("controller", scn.control, lines=lines)
    _table("schedule", scn.schedule, skip=("noise", "faults"), lines=lines)
    return "\n".join(lines).rstrip() + "\n"


# ------------------------------------------------------------------------------------------
# reading
# ------------------------------------------------------------------------------------------

def _same_value(old, new) -> bool:
    """Whether ``new`` is ``old`` to the letter (the same type and text: 5 is not 5.0)."""
    return type(old) is type(new) and repr(old) == repr(new)


def _build(cls, table, path: str, base, problems: list[str], *, skip=(), extra=None, whole=True):
    """An instance of configuration class ``cls`` from TOML ``table`` over defaults ``base``.

    The declarations validate every value at once (:mod:`batchstill.settings`); a nested table
    is built the same way first.  ``extra``: fields already built (objects of their own tables).
    The problems are noted with their key paths from ``path``; ``base`` is returned then.
    ``whole=False``: only the values' own problems count (other tables were refused, so a
    consistency check would judge defaults that stand in for them).
    """
    if not isinstance(table, dict):
        problems.append(f"{path} must be a table, not {value_kind(table)}")
        return base
    names = [f.name for f in fields(cls) if f.name not in skip]
    for key in table:
        if key not in names:
            problems.append(f"{path}.{key}: unknown key (allowed: {', '.join(sorted(names))})")
    n_before = len(problems)
    values = dict(extra or {})
    for d in declarations(cls):
        if d.name in skip or d.name not in table:
            continue
        if d.nested is not None:
            values[d.name] = _build(d.nested, table[d.name], f"{path}.{d.name}", getattr(base, d.name), problems)
        else:
            values[d.name] = table[d.name]
    nested_failed = len(problems) > n_before or not whole
    changed = {k: v for k, v in values.items() if not _same_value(getattr(base, k), v)}
    if not changed:
        return base
    try:
        return replace(base, **changed)
    except ConfigurationError as err:
        own = [p.message(path) for p in err.problems if p.loc]
        whole = [_here(p.text, cls, path) for p in err.problems if not p.loc]
    except ValueError as err:  # a consistency check of an object this one holds
        own, whole = [], [_here(str(err), cls, path)]
    problems += own
    if whole and not own and not nested_failed:
        problems += _culprits(base, changed, path, whole[0])
    return base


def _here(message: str, cls, path: str) -> str:
    """A message of ``cls`` with its fields named by their key paths from ``path``."""
    return re.sub(rf"\b{cls.__name__}\.(?=\w)", f"{path}.", message)


def _culprits(base, changed: dict, path: str, whole: str) -> list[str]:
    """``whole`` (the message of an inconsistent table), led by the keys of ``changed`` that
    make ``base`` inconsistent alone when the message names none of them."""
    keys = []
    for name, v in changed.items():
        if is_dataclass(v):
            continue
        try:
            replace(base, **{name: v})
        except ValueError:
            keys.append(f"{path}.{name}")
    if any(re.search(rf"{re.escape(k)}\b", whole) for k in keys):
        return [whole]
    return [f"{', '.join(keys) or path}: {whole}"]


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
    values = {"column": column, "charge": charge, "operation": operation, "schedule": schedule,
              "ase": ase, "control": control}
    scn = _build(Scenario, sc, "scenario", base, problems, skip=tuple(values), extra=values, whole=not problems)
    if problems:
        raise ConfigError([f"{source}: {p}" for p in problems])
    return scn


#: Where each top-level TOML table sits in a :class:`Scenario` (its attribute path).
_ATTRIBUTES = {"scenario": (), "mixture": ("column", "mixture"), "column": ("column",), "charge": ("charge",),
               "operation": ("operation",), "measurement": ("schedule",), "estimator": ("ase",),
               "controller": ("control",), "schedule": ("schedule",)}
_KEY = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def _attribute_path(key: str) -> tuple:
    """The attribute path in a :class:`Scenario` of TOML key path ``key``
    (``measurement.faults[0].value`` -> ``("schedule", "faults", 0, "value")``)."""
    parts, pos = [], 0
    for m in _KEY.finditer(key):
        if m.start() != pos:
            break
        parts.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
        pos = m.end()
    if pos != len(key) or not parts or parts[0] not in _ATTRIBUTES:
        raise KeyError(f"{key!r} is not a key path of a scenario file (such as charge.composition or "
                       "schedule.heat_input[0][1])")
    return _ATTRIBUTES[parts[0]] + tuple(parts[1:])


def _with(obj, path: tuple, value, key: str):
    """``obj`` with the value at attribute path ``path`` replaced by ``value`` (each object on
    the way made anew, so that it is validated)."""
    if not path:
        return value
    head, rest = path[0], path[1:]
    if isinstance(obj, tuple) and isinstance(head, int) and head < len(obj):
        return obj[:head] + (_with(obj[head], rest, value, key),) + obj[head + 1:]
    if is_dataclass(obj) and isinstance(head, str) and head in {f.name for f in fields(obj)}:
        return replace(obj, **{head: _with(getattr(obj, head), rest, value, key)})
    raise KeyError(f"{key!r}: the scenario has no {head!r} there")


def declared_bounds(scn: Scenario, key: str) -> dict:
    """The declared range of the number at TOML key path ``key`` of ``scn``.

    Parameters
    ----------
    scn : Scenario
        The scenario whose configuration holds the key.
    key : str
        A key path as in a scenario file (``column.murphree_efficiency``).

    Returns
    -------
    dict
        Those of ``gt``, ``ge``, ``lt``, ``le`` that the field's declaration sets; empty for an
        unbounded field or an element of an array (``schedule.heat_input[0][1]``).

    Raises
    ------
    KeyError
        ``key`` is not a key path of the scenario.
    """
    path = _attribute_path(key)
    *owner_path, name = path
    if isinstance(name, int):
        return {}
    try:
        owner = _at(scn, tuple(owner_path))
    except (AttributeError, IndexError, TypeError):
        raise KeyError(f"{key!r}: the scenario has no such key") from None
    if not (is_dataclass(owner) and name in {f.name for f in fields(owner)}):
        raise KeyError(f"{key!r}: the scenario has no {name!r} there")
    return bounds(type(owner), name)


def scenario_with(scn: Scenario, values: dict, *, source: str = "<values>") -> Scenario:
    """``scn`` with the values at TOML key paths replaced: typed values, validated as a file's.

    Parameters
    ----------
    scn : Scenario
        The scenario to start from.
    values : dict
        ``{key path: value}``, key paths as in a scenario file (``charge.composition``,
        ``measurement.noise.T_D``, ``schedule.heat_input[0][1]``).
    source : str
        What the values came from, for the messages.

    Returns
    -------
    Scenario
        The new scenario.

    Raises
    ------
    ConfigError
        A key path the scenario does not have, or a value it refuses, named by key path.
    """
    for key, value in values.items():
        try:
            scn = _with(scn, _attribute_path(key), value, key)
        except KeyError as err:
            raise ConfigError([f"{source}: {err.args[0]}"]) from None
        except ValueError as err:
            raise ConfigError([f"{source}: {line}" for line in str(err).splitlines()]) from None
    return scn


#: The tables of a scenario file and the configuration class each holds, in the file's order
#: (``measurement.faults`` is an array of such tables).
TABLE_CLASSES = (("scenario", Scenario), ("mixture.light", Component), ("mixture.heavy", Component),
                 ("mixture.wilson", WilsonParameters), ("column", Column), ("column.trays", TrayGeometry),
                 ("charge", Charge), ("operation", Operation), ("measurement.noise", Noise),
                 ("measurement.faults", SensorFault), ("estimator", ASETuning), ("controller", ControlSettings),
                 ("controller.cgmc", CascadeTuning), ("schedule", Schedule))


def key_reference() -> list[dict]:
    """Every key of a scenario file, from the declarations (:mod:`batchstill.settings`).

    Returns
    -------
    list of dict
        One per key, in file order: ``table``, ``key``, ``type``, ``default`` (TOML text, in a
        file that names no built-in scenario; ``None`` when the key must be given), ``unit``,
        ``range``, ``doc`` and ``source``.
    """
    base = _default_scenario("startup")
    rows = []
    for table, cls in TABLE_CLASSES:
        obj = SensorFault() if cls is SensorFault else _at(base, _attribute_path(table))
        for d in declarations(cls):
            if d.nested is not None or (cls is Schedule and d.name == "faults"):
                continue  # a table of its own
            v = getattr(obj, d.name)
            if d.name == "assessment_start" and v is None:
                default = '"t_p"'
            elif v is None:
                default = None if d.default is MISSING else ""
            else:
                default = "(a table)" if isinstance(v, dict) else _toml_value(list(v) if isinstance(v, tuple) else v)
            rows.append({"table": table, "key": d.name, "type": d.type, "default": default, "unit": d.unit,
                         "range": d.range, "doc": d.doc, "source": d.source})
    return rows


def _at(obj, path: tuple):
    for k in path:
        obj = obj[k] if isinstance(k, int) else getattr(obj, k)
    return obj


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
        data = tomllib.loads(p.read_text(encoding="utf-8-sig"))  # a byte-order mark is not TOML's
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

