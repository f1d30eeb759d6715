"""The configuration declared once: each field's type, unit, range, default, description and source.

Every configuration object (:class:`~batchstill.column.config.Column`,
:class:`~batchstill.column.config.Charge`, ..., :class:`~batchstill.scenarios.base.Scenario`) is
a frozen dataclass made with :func:`configuration`, whose fields are declared as ::

    total: Annotated[Real, setting("total charge, every holdup included", "mol", gt=0.0, le=1e9)] = 10_000.0

From that one declaration come

- the validation (pydantic v2, strict: a bool is not a number, a string is not a number, a table
  is not a ``TrayGeometry``) with messages that name the key, the value and what is allowed,
  every problem of one object at once (:class:`ConfigurationError`);
- the ``Parameters`` section of the class's docstring;
- the comments of ``batchstill config``'s TOML and the configuration reference of the
  documentation (:func:`declarations`);
- the sweep's key paths (:func:`batchstill.configfile.scenario_with`).

Checks that relate fields to each other or to physics (a weir no longer than the diameter, a
charge that fills the column, a bubble point at the pressure) stay in the classes'
``__post_init__``, which pydantic runs after the fields are valid.

Numbers of numpy's (``np.float32(0.7)``, ``np.int64(14)``) and ``Fraction`` are accepted and
stored as the Python numbers they equal; arrays (TOML's lists) are accepted where a tuple is
declared and stored as tuples.
"""

from __future__ import annotations

import functools
import math
import numbers
import types
import typing
from dataclasses import MISSING, dataclass, fields
from typing import Annotated, Any

import numpy as np
import pydantic
import pydantic.dataclasses
from pydantic import BeforeValidator, ConfigDict, Field, ValidationError
from pydantic.fields import FieldInfo


def _number(value):
    """A real number that is not a Python ``int``/``float`` (numpy's, ``Fraction``) as the
    Python number it equals; anything else (bools included) unchanged, for pydantic to judge."""
    if type(value) in (int, float) or isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        return value
    return int(value) if isinstance(value, numbers.Integral) else float(value)


def _flag(value):
    """numpy's ``bool_`` as ``bool``."""
    return bool(value) if isinstance(value, np.bool_) else value


def _tuples(value):
    """Arrays (lists, also nested) as tuples, their numbers as Python numbers."""
    if isinstance(value, (list, tuple)):
        return tuple(_tuples(v) for v in value)
    return _number(value)


def _real(value):
    """:func:`_number`, with an integer beyond a float's range as infinity (refused as out of
    range, not as "not a number")."""
    if type(value) is int and abs(value) > 2**1023:
        return math.inf if value > 0 else -math.inf
    return _number(value)


#: A real number [any unit] (not a bool).
Real = Annotated[float, BeforeValidator(_real)]
#: An integer (Python's or numpy's; not a bool).
Integer = Annotated[int, BeforeValidator(_number)]
#: True or False (numpy's ``bool_`` accepted).
Flag = Annotated[bool, BeforeValidator(_flag)]
#: Steps of a schedule: ``((time [min], value), ...)`` in time order.
Steps = Annotated[tuple[tuple[float, float], ...], BeforeValidator(_tuples)]


def tuple_of(item) -> Any:
    """A tuple of ``item`` that also accepts an array (list)."""
    return Annotated[tuple[item, ...], BeforeValidator(lambda v: tuple(v) if isinstance(v, list) else v)]


def setting(doc: str, unit: str = "", *, gt: float | None = None, ge: float | None = None,
            lt: float | None = None, le: float | None = None, source: str = "") -> FieldInfo:
    """The declaration of one field, for its annotation: ``Annotated[Real, setting(...)]``.

    Parameters
    ----------
    doc : str
        One line that says what the field is (the TOML comment and the reference's text).
    unit : str
        Its unit (``"mol"``, ``"1/min"``; ``"-"`` for a dimensionless number, ``""`` for none).
    gt, ge, lt, le : float, optional
        Bounds: greater than, at least, less than, at most.  A bounded number must be finite.
    source : str
        Where the default comes from (``"paper Table 1"``, ``"calibrated"``, ...).

    Returns
    -------
    pydantic.fields.FieldInfo
        The constraints and the text, as pydantic reads them.
    """
    return Field(gt=gt, ge=ge, lt=lt, le=le, description=doc, json_schema_extra={"unit": unit, "source": source})


_CONFIG = ConfigDict(strict=True, extra="forbid", arbitrary_types_allowed=True, allow_inf_nan=False,
                     revalidate_instances="never")

#: The configuration classes by name, and the TOML table each is read from.
TABLES: dict[str, str] = {}


@dataclass(frozen=True)
class Problem:
    """One problem of a configuration object.

    Attributes
    ----------
    loc : tuple of str or int
        Where in the object: field names and indices; empty for a problem of the whole object.
    text : str
        What is wrong: after the key (``" = -1.0 is outside the allowed range (0.0, 1e9]"``), or
        the whole message when ``loc`` is empty.
    """

    loc: tuple
    text: str

    def message(self, owner: str) -> str:
        """The message, the key written from ``owner`` (a class name or a TOML key path)."""
        if not self.loc:
            return self.text
        key = owner + "".join(f"[{k}]" if isinstance(k, int) else f".{k}" for k in self.loc)
        return key + self.text


class ConfigurationError(ValueError):
    """Every problem of one configuration object, one a line.

    Parameters
    ----------
    owner : str
        The class's name (or a TOML key path) the keys of the messages start from.
    problems : list of Problem
        What is wrong.

    Attributes
    ----------
    problems : list of Problem
        What is wrong, for a reader that writes the keys from another owner.
    """

    def __init__(self, owner: str, problems: list[Problem]):
        self.owner = owner
        self.problems = problems
        super().__init__("\n".join(p.message(owner) for p in problems))


def configuration(table: str | None):
    """Make the decorated class a frozen, validated configuration dataclass read from TOML ``table``.

    Parameters
    ----------
    table : str or None
        The TOML table the class is read from (``"charge"``, ``"controller.cgmc"``,
        ``"measurement.faults[]"``); None for an object that no scenario file holds.

    Returns
    -------
    callable
        The class decorator.
    """

    def make(cls):
        cls = pydantic.dataclasses.dataclass(frozen=True, config=_CONFIG)(cls)
        validated_init = cls.__init__

        @functools.wraps(validated_init)
        def __init__(self, *args, **kwargs):
            try:
                validated_init(self, *args, **kwargs)
            except ValidationError as err:
                raise ConfigurationError(cls.__name__, problems_of(cls, err)) from None

        cls.__init__ = __init__
        if table is not None:
            TABLES[cls.__name__] = table
        cls.__doc__ = _with_parameters(cls)
        return cls

    return make


# ------------------------------------------------------------------------------------------
# the declarations, read back
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Declaration:
    """One field of a configuration class, as declared.

    Attributes
    ----------
    name : str
        The field (and TOML key).
    type : str
        Its type in words (``"float"``, ``"{'paper', 'retuned'}"``, ``"CascadeTuning"``).
    unit : str
        Its unit (``""`` when it has none).
    range : str
        The allowed range (``"(0, 1e+09]"``; ``""`` when unbounded).
    default : object
        Its default (``dataclasses.MISSING`` when it must be given).
    doc : str
        What it is, in one line.
    source : str
        Where the default comes from.
    nested : type or None
        The configuration class of a field that holds one.
    """

    name: str
    type: str
    unit: str
    range: str
    default: Any
    doc: str
    source: str
    nested: type | None

    @property
    def comment(self) -> str:
        """The field's one-line documentation: what, unit, range (the TOML comment)."""
        unit = f" [{self.unit}]" if self.unit else ""
        rng = f", {self.range}" if self.range else ""
        return f"{self.doc}{unit}{rng}"


@functools.cache
def declarations(cls) -> tuple[Declaration, ...]:
    """The declared fields of configuration class ``cls``, in order.

    Parameters
    ----------
    cls : type
        A class made with :func:`configuration`.

    Returns
    -------
    tuple of Declaration
        One per field.
    """
    out = []
    for f in fields(cls):
        info: FieldInfo = cls.__pydantic_fields__[f.name]
        extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
        default = f.default if f.default is not MISSING else (
            f.default_factory() if f.default_factory is not MISSING else MISSING)
        hint = info.annotation
        nested = hint if isinstance(hint, type) and hasattr(hint, "__pydantic_fields__") else None
        out.append(Declaration(name=f.name, type=type_text(hint), unit=extra.get("unit", ""),
                               range=range_text(info), default=default, doc=info.description or "",
                               source=extra.get("source", ""), nested=nested))
    return tuple(out)


def bounds(cls, name: str) -> dict:
    """The declared bounds of field ``name`` of configuration class ``cls``.

    Parameters
    ----------
    cls : type
        A class made with :func:`configuration`.
    name : str
        One of its fields.

    Returns
    -------
    dict
        Those of ``gt``, ``ge``, ``lt``, ``le`` that the declaration sets (empty when the field
        is unbounded or not a number).
    """
    return _bounds(cls.__pydantic_fields__[name])


def _bounds(info: FieldInfo) -> dict:
    out = {}
    for m in info.metadata:
        for k in ("gt", "ge", "lt", "le"):
            if getattr(m, k, None) is not None:
                out[k] = getattr(m, k)
    return out


def _num(v) -> str:
    return repr(v)


def range_text(info: FieldInfo) -> str:
    """The allowed range of a declared number as an interval (``"(0.0, 1000000000.0]"``), or
    ``""`` for none."""
    b = _bounds(info)
    if not b:
        return ""
    low = "(" + _num(b["gt"]) if "gt" in b else ("[" + _num(b["ge"]) if "ge" in b else "(-inf")
    high = _num(b["lt"]) + ")" if "lt" in b else (_num(b["le"]) + "]" if "le" in b else "inf)")
    return f"{low}, {high}"


def _strip(hint):
    """``hint`` without ``Annotated`` and with ``None`` as the last member of a union."""
    while typing.get_origin(hint) is Annotated:
        hint = typing.get_args(hint)[0]
    return hint


def type_text(hint) -> str:
    """A field's type in words, for documentation (``float``, ``int or None``,
    ``{'paper', 'retuned'}``, ``tuple of str``)."""
    hint = _strip(hint)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(type_text(a) for a in args)
    if hint is type(None):
        return "None"
    if origin is typing.Literal:
        return "{" + ", ".join(repr(a) for a in args) + "}"
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            inner = type_text(args[0])
            return f"tuple of ({inner})" if " " in inner and not inner.startswith("(") else f"tuple of {inner}"
        return "(" + ", ".join(type_text(a) for a in args) + ")"
    if origin is dict or hint is dict:
        return "dict"
    return getattr(hint, "__name__", str(hint))


def _allowed(hint) -> str:
    """What a value of type ``hint`` must be, in words (``a number``, ``one of 'a', 'b'``)."""
    hint = _strip(hint)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_allowed(a) for a in args)
    if hint is type(None):
        return "None"
    if origin is typing.Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if hint is float:
        return "a number"
    if hint is int:
        return "an integer"
    if hint is bool:
        return "true or false"
    if hint is str:
        return "a string"
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            if typing.get_origin(_strip(args[0])) is tuple:
                return "an array of [time, value] pairs of numbers"
            return f"an array of {_plural(_allowed(args[0]))}"
        each = {_allowed(a) for a in args}
        if len(each) == 1:
            return f"an array of {len(args)} {_plural(each.pop())}"
        return "an array of " + ", ".join(_allowed(a) for a in args)
    if origin is dict or hint is dict:
        return "a table"
    if isinstance(hint, type):
        return f"a {hint.__name__}"
    return str(hint)


def _plural(words: str) -> str:
    return {"a number": "numbers", "a string": "strings", "an integer": "integers"}.get(
        words, words.removeprefix("a ") + "s" if words.startswith("a ") else words)


def value_kind(v) -> str:
    """What ``v`` is, in a message's words (``a string``, ``a table``, ``an array``)."""
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
            tuple: "an array", dict: "a table", type(None): "nothing"}.get(type(v), f"a {type(v).__name__}")


#: What an element inside a tuple must be, by pydantic's error type.
_ELEMENT = {"float_type": "a number", "int_type": "an integer", "bool_type": "true or false",
            "string_type": "a string", "tuple_type": "an array", "too_short": "a [time, value] pair",
            "too_long": "a [time, value] pair"}
_RANGE_ERRORS = {"greater_than", "greater_than_equal", "less_than", "less_than_equal", "finite_number"}


def problems_of(cls, err: ValidationError) -> list[Problem]:
    """The problems of pydantic's ``err`` (raised making a ``cls``) in batchstill's words."""
    out = []
    names = [f.name for f in fields(cls)]
    for e in err.errors(include_url=False):
        loc, kind, value = tuple(e["loc"]), e["type"], e.get("input")
        if kind == "value_error" and not loc:  # raised by __post_init__: its own message
            out.append(Problem((), str(e["ctx"]["error"])))
            continue
        if not loc:
            out.append(Problem((), f"{cls.__name__}: {e['msg']}"))
            continue
        if isinstance(loc[0], int):  # a positional argument: its field
            loc = (names[loc[0]] if loc[0] < len(names) else f"<argument {loc[0] + 1}>",) + loc[1:]
        name = loc[0]
        if kind == "unexpected_keyword_argument":
            out.append(Problem((name,), f": unknown key (allowed: {', '.join(sorted(names))})"))
            continue
        if kind == "unexpected_positional_argument":
            out.append(Problem((), f"{cls.__name__}: takes {len(names)} fields ({', '.join(names)}); "
                                   f"more were given"))
            continue
        if kind in ("missing_argument", "missing"):
            out.append(Problem((name,), " is required"))
            continue
        info = cls.__pydantic_fields__.get(name)
        if kind in _RANGE_ERRORS and info is not None and len(loc) == 1:
            unit = (info.json_schema_extra or {}).get("unit", "")
            unit = f" {unit}" if unit and unit != "-" else ""
            out.append(Problem(loc, f" = {_number(value)!r}{unit} is outside the allowed range {range_text(info)}"))
            continue
        if len(loc) == 1 and info is not None:
            allowed = _allowed(info.annotation)
        elif kind in ("dataclass_exact_type", "dataclass_type", "is_instance_of"):
            allowed = f"a {e.get('ctx', {}).get('class_name', 'configuration object')}"
        else:
            allowed = _ELEMENT.get(kind, e["msg"].removeprefix("Input should be ").lower())
        out.append(Problem(loc, f" = {_short(value)} must be {allowed}, not {value_kind(value)}"))
    return out


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _with_parameters(cls) -> str:
    """``cls``'s docstring with a numpydoc ``Parameters`` section made from its declarations."""
    lines = ["", "Parameters", "----------"]
    for d in declarations(cls):
        head = f"{d.name} : {d.type}"
        if d.default is not MISSING and not hasattr(d.default, "__dataclass_fields__"):
            head += f", default {d.default!r}"
        lines.append(head)
        unit = f" [{d.unit}]" if d.unit else ""
        rng = f" Allowed: {d.range}." if d.range else ""
        src = f" Source: {d.source}." if d.source else ""
        text = (d.doc[:1].upper() + d.doc[1:]).replace("|", "\\|") if d.doc else ""
        lines.append(f"    {text}{unit}.{rng}{src}" if text else f"    {d.nested.__name__ if d.nested else ''}")
    doc = (cls.__doc__ or "").rstrip()
    return _dedent(doc) + "\n" + "\n".join(lines) + "\n"


def _dedent(doc: str) -> str:
    import inspect

    return inspect.cleandoc(doc)
