"""The configuration declared once (batchstill.settings): the declarations validate, document
and write every key, and a sweep's typed values make the same scenario as a file would."""

import dataclasses
import json
import re
import tomllib
import typing

import numpy as np
import pytest

from batchstill.configfile import (TABLE_CLASSES, ConfigError, key_reference, scenario_from_dict, scenario_to_toml,
                                   scenario_with)
from batchstill.scenarios import get_scenario
from batchstill.settings import TABLES, ConfigurationError, declarations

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
