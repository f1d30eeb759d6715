"""The configuration declared once (batchstill.settings): the declarations validate, document and write every key; numbers of numpy's are Python's."""

from __future__ import annotations

import dataclasses
import json
import re
import tomllib
import typing

import numpy as np
import pytest

from batchstill.configfile import (
    TABLE_CLASSES,
    ConfigError,
    key_reference,
    scenario_from_dict,
    scenario_to_toml,
    scenario_with,
)
from batchstill.control.base import OutputLimits
from batchstill.scenarios import get_scenario
from batchstill.settings import TABLES, ConfigurationError, declarations
from batchstill.simulation.integrators import Tolerances


def _config_objects(obj, path="scenario"):
    """(path, object) of every dataclass reachable from ``obj`` through fields and tuples."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        yield path, obj
        for f in dataclasses.fields(obj):
            yield from _config_objects(getattr(obj, f.name), f"{path}.{f.name}")
    elif isinstance(obj, tuple):
        for i, item in enumerate(obj):
            yield from _config_objects(item, f"{path}[{i}]")


def _number_fields():
    """(path, object, field) of every number (not a bool) of the configuration objects of the
    scenarios that between them hold every kind: a startup, a control and an estimator
    scenario, one with sensor faults; plus the API's own small objects."""
    seen = set()
    for sid in ("fig2", "fig8", "fig3", "noisy-servo", "fig11"):
        for path, obj in _config_objects(get_scenario(sid)):
            for f in dataclasses.fields(obj):
                v = getattr(obj, f.name)
                key = (type(obj).__name__, f.name)
                if type(v) in (int, float) and key not in seen:
                    seen.add(key)
                    yield f"{path}.{f.name}", obj, f.name
    from batchstill.simulation.schedule import SensorFault

    for obj in (OutputLimits(), Tolerances(), SensorFault()):  # no built-in scenario has a fault
        for f in dataclasses.fields(obj):
            if type(getattr(obj, f.name)) in (int, float):
                yield f"{type(obj).__name__}.{f.name}", obj, f.name


FIELDS = list(_number_fields())


def _outcome(obj, name, value):
    """``("ok", repr of the object, type of the field)`` or ``("error", type, message)``."""
    try:
        new = dataclasses.replace(obj, **{name: value})
    except ValueError as exc:  # a configuration error is a ValueError (of its own class)
        return ("error", "ValueError", str(exc))
    except Exception as exc:  # noqa: BLE001 - the outcome is compared, whatever it is
        return ("error", type(exc).__name__, str(exc))
    return ("ok", repr(new), type(getattr(new, name)).__name__)


def _numpy_variants(v):
    """numpy scalars near ``v`` and out of every range: (numpy value, the Python value it equals)."""
    out = []
    candidates = [v, -1.0, 0.0, 1e300, -1e300, 2 * v + 1] if isinstance(v, float) else [v, -1, 0, 10**9, 2 * v + 1]
    for c in candidates:
        if isinstance(v, float) or isinstance(c, float):
            out += [np.float64(c), np.float32(c)] if abs(c) < 3e38 else [np.float64(c)]
        else:
            out += [np.int64(c), np.int32(c)] if abs(c) < 2**31 else [np.int64(c)]
    return [(z, z.item()) for z in out]


def test_the_walk_finds_the_numbers_of_every_configuration_object():
    names = {type(obj).__name__ for _, obj, _ in FIELDS}
    # the classes a scenario is made of, each with numbers: a walk that stopped early finds fewer
    for cls in ("Scenario", "Column", "TrayGeometry", "WilsonParameters", "Component", "Charge", "Operation",
                "ControlSettings", "CascadeTuning", "ASETuning", "Noise", "SensorFault", "OutputLimits",
                "Tolerances"):
        assert cls in names, (cls, sorted(names))
    assert len(FIELDS) >= 70, len(FIELDS)


@pytest.mark.parametrize("path, obj, name", FIELDS, ids=[p for p, _, _ in FIELDS])
def test_a_numpy_number_is_the_python_number_it_equals(path, obj, name):
    v = getattr(obj, name)
    for z, py in _numpy_variants(v):
        theirs, ours = _outcome(obj, name, z), _outcome(obj, name, py)
        assert theirs == ours, f"{path} = {z!r}: {theirs} but {py!r}: {ours}"
        if theirs[0] == "ok":
            assert theirs[2] in ("int", "float")  # stored as a Python number


@pytest.mark.parametrize("value", [10**400, -10**400, np.float64("nan"), float("-inf")],
                         ids=["1e400", "-1e400", "nan", "-inf"])
def test_a_number_beyond_a_float_is_refused_by_name_or_taken(value):
    # math.isfinite(10**400) raises OverflowError: the range checks passed it on
    for path, obj, name in FIELDS:
        outcome = _outcome(obj, name, value)
        assert outcome[0] == "ok" or (outcome[1] == "ValueError" and name in outcome[2]), (path, outcome)


def test_numpy_bools_and_numbers_inside_tuples_are_stored_as_pythons():
    from batchstill.simulation.schedule import Noise, Schedule

    s = Schedule(setpoint=((np.float64(150.0), np.float32(0.5)),), heat_input_told=np.bool_(True),
                 noise=Noise(T_D=np.float32(0.25), seed=np.int64(3)))
    assert s == Schedule(setpoint=((150.0, 0.5),), heat_input_told=True, noise=Noise(T_D=0.25, seed=3))
    assert type(s.setpoint[0][0]) is float and type(s.heat_input_told) is bool and type(s.noise.seed) is int
    assert "np." not in repr(s)


def test_a_scenario_made_of_numpy_numbers_writes_the_same_configuration():
    scn = get_scenario("fig8")
    col = dataclasses.replace(scn.column, n_trays=np.int64(scn.column.n_trays),
                              murphree_efficiency=np.float64(scn.column.murphree_efficiency),
                              pressure=np.int64(int(scn.column.pressure)) if scn.column.pressure == int(scn.column.pressure)
                              else np.float64(scn.column.pressure))
    op = dataclasses.replace(scn.operation, heat_input=np.float64(scn.operation.heat_input))
    theirs = dataclasses.replace(scn, column=col, operation=op, t_end=np.float64(scn.t_end))
    ours = dataclasses.replace(scn, column=dataclasses.replace(scn.column, pressure=col.pressure))
    assert scenario_to_toml(theirs) == scenario_to_toml(ours)


CLASSES = sorted({cls for _, cls in TABLE_CLASSES}, key=lambda c: c.__name__)


def _numeric(cls, name) -> bool:
    hint = typing.get_type_hints(cls, include_extras=False)[name]
    args = typing.get_args(hint) or (hint,)
    return any(a in (int, float) for a in args)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_every_field_is_declared_with_what_it_is_and_every_number_with_unit_and_range(cls):
    for d in declarations(cls):
        assert d.doc, f"{cls.__name__}.{d.name} has no description"
        if _numeric(cls, d.name):
            assert d.unit, f"{cls.__name__}.{d.name}: a number without a unit ('-' if dimensionless)"
            assert d.range, f"{cls.__name__}.{d.name}: a number without an allowed range"


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_the_docstring_lists_every_declared_field(cls):
    section = cls.__doc__.split("Parameters\n----------\n", 1)[1]
    listed = re.findall(r"^(\w+) : ", section, flags=re.M)
    assert listed == [d.name for d in declarations(cls)]


def test_the_toml_comments_are_the_declarations():
    text = scenario_to_toml(get_scenario("fig8"))
    comments = {}
    table = None
    for line in text.splitlines():
        if m := re.match(r"^\[\[?([\w.]+)\]\]?$", line):
            table = m.group(1)
        elif table and (m := re.match(r"^(\w+) = .*?   # (.*)$", line)):
            comments[(table, m.group(1))] = m.group(2)
    rows = {(r["table"], r["key"]): r for r in key_reference()}
    checked = 0
    for (table, key), comment in comments.items():
        if (table, key) in rows:
            cls = dict(TABLE_CLASSES)[table]
            assert comment == next(d.comment for d in declarations(cls) if d.name == key)
            checked += 1
    assert checked >= 90, checked


def test_the_key_reference_holds_every_key_of_every_table_once():
    rows = key_reference()
    seen = [(r["table"], r["key"]) for r in rows]
    assert len(seen) == len(set(seen))
    for table, cls in TABLE_CLASSES:
        keys = {r["key"] for r in rows if r["table"] == table}
        own = {d.name for d in declarations(cls) if d.nested is None} - ({"faults"} if table == "schedule" else set())
        assert keys == own, table
    # a file of the reference's defaults is a valid scenario equal to the one they come from
    doc: dict = {}
    for r in rows:
        if r["default"] and not r["default"].startswith("(") and r["table"] != "measurement.faults":
            node = doc
            for part in r["table"].split("."):
                node = node.setdefault(part, {})
            node[r["key"]] = tomllib.loads(f"v = {r['default']}")["v"]
    assert scenario_from_dict(doc) == scenario_from_dict({})


def test_every_problem_of_a_table_is_reported_at_once_with_key_value_and_range():
    with pytest.raises(ConfigError) as err:
        scenario_from_dict({"charge": {"total": -5, "composition": True, "zz": 1},
                            "controller": {"cgmc": {"K1": 0}}, "scenario": {"t_end": "late"}})
    lines = err.value.problems
    assert "<config>: charge.total = -5 mol is outside the allowed range (0.0, 1000000000.0]" in lines
    assert "<config>: charge.composition = True must be a number, not a boolean" in lines
    assert any(p.startswith("<config>: charge.zz: unknown key (allowed: composition, total, tray_holdup)")
               for p in lines)
    assert "<config>: controller.cgmc.K1 = 0 1/min is outside the allowed range (0.0, 1000.0]" in lines
    assert "<config>: scenario.t_end = 'late' must be a number, not a string" in lines
    assert len(lines) == 5, lines


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_a_value_outside_the_declared_range_is_refused_naming_field_value_and_range(cls):
    base = {"Component": lambda: get_scenario("fig8").column.mixture.light,
            "WilsonParameters": lambda: get_scenario("fig8").column.mixture.wilson,
            "Scenario": lambda: get_scenario("fig8")}.get(cls.__name__, cls)()
    info = cls.__pydantic_fields__
    for d in declarations(cls):
        bounds = {k: getattr(m, k) for m in info[d.name].metadata for k in ("gt", "ge", "lt", "le")
                  if getattr(m, k, None) is not None}
        for key, bad in (("gt", lambda b: b), ("ge", lambda b: b - 1), ("lt", lambda b: b), ("le", lambda b: b + 1)):
            if key not in bounds:
                continue
            v = bad(bounds[key])
            v = float(v) if isinstance(v, float) or "float" in d.type else int(v)
            with pytest.raises(ConfigurationError) as err:
                dataclasses.replace(base, **{d.name: v})
            assert f"{cls.__name__}.{d.name} = {v!r}" in str(err.value) and d.range in str(err.value)


def test_a_configuration_error_is_a_value_error_listing_its_problems():
    from batchstill.column.config import Charge

    with pytest.raises(ValueError) as err:
        Charge(total=np.float32(-1.0), composition="x")
    assert isinstance(err.value, ConfigurationError)
    assert str(err.value).splitlines() == [
        "Charge.total = -1.0 mol is outside the allowed range (0.0, 1000000000.0]",
        "Charge.composition = 'x' must be a number, not a string"]
    assert {p.loc for p in err.value.problems} == {("total",), ("composition",)}


def test_every_configuration_class_reads_from_its_table():
    for table, cls in TABLE_CLASSES:
        if cls.__name__ in TABLES:  # Component fills two tables: messages name them by path
            assert TABLES[cls.__name__].rstrip("[]") == table, cls


@pytest.mark.parametrize("values", [
    {"charge.composition": 0.33, "column.murphree_efficiency": 0.75},
    {"column.n_trays": 12, "measurement.noise.T_D": 0.05, "measurement.noise.seed": 7},
    {"schedule.heat_input[0][1]": 4500.0, "controller.cgmc.K1": 0.6, "estimator.alpha1": 150.0},
    {"mixture.wilson.a12": 380.0, "column.trays.weir_height": 0.028, "scenario.t_end": 180.0},
    {"operation.heat_input": 5200, "controller.pi_gain": 5000.0, "measurement.faults[0].value": -0.1},
])
def test_typed_values_make_the_scenario_a_file_with_them_makes(values):
    base = dataclasses.replace(get_scenario("heat-step"), schedule=dataclasses.replace(
        get_scenario("heat-step").schedule, faults=(get_scenario("fig8").schedule.faults or ())))
    if "measurement.faults[0].value" in values:
        from batchstill.simulation.schedule import SensorFault

        base = dataclasses.replace(base, schedule=dataclasses.replace(
            base.schedule, faults=(SensorFault("T_NT", "bias", 160.0, 170.0, 0.0),)))
    doc = tomllib.loads(scenario_to_toml(base))
    for key, v in values.items():
        node = doc
        parts = re.findall(r"[A-Za-z_]\w*|\[\d+\]", key)
        parts = [int(p[1:-1]) if p.startswith("[") else p for p in parts]
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = v
    from_file = scenario_from_dict(json.loads(json.dumps(doc)))
    typed = scenario_with(base, values)
    assert typed == from_file
    assert scenario_to_toml(typed) == scenario_to_toml(from_file)


def test_a_typed_value_the_scenario_refuses_is_named_by_key_path():
    base = get_scenario("fig8")
    with pytest.raises(ConfigError, match=r"^run 3: charge\.composition = 1\.5 is outside the allowed range"):
        scenario_with(base, {"charge.composition": 1.5}, source="run 3")
    with pytest.raises(ConfigError, match=r"'charge\.nope': the scenario has no 'nope' there"):
        scenario_with(base, {"charge.nope": 1.0})
    with pytest.raises(ConfigError, match=r"not a key path of a scenario file"):
        scenario_with(base, {"plant.x": 1.0})
    with pytest.raises(ConfigError, match=r"'schedule\.heat_input\[5\]\[1\]': the scenario has no 5 there"):
        scenario_with(base, {"schedule.heat_input[5][1]": 1.0})
