"""One range check for every configuration object, so that every message has the same form:
``<Class>.<field> = <value> is outside the allowed range [low, high)``."""

from __future__ import annotations

import math


def check_range(label: str, value, low: float, high: float, *, low_open: bool = False,
                high_open: bool = False, unit: str = "") -> None:
    """Raise ``ValueError`` unless ``value`` is a finite real number (not a bool) in the range.

    >>> check_range("Charge.total", 10.0, 0.0, 1e9, low_open=True)
    >>> check_range("Charge.total", -1.0, 0.0, 1e9, low_open=True)
    Traceback (most recent call last):
    ...
    ValueError: Charge.total = -1.0 is outside the allowed range (0.0, 1000000000.0]
    """
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        ok = (value > low if low_open else value >= low) and (value < high if high_open else value <= high)
    if not ok:
        lb, rb = ("(" if low_open else "["), (")" if high_open else "]")
        u = f" {unit}" if unit else ""
        raise ValueError(f"{label} = {value!r}{u} is outside the allowed range {lb}{low}, {high}{rb}")


_HINTS: dict[type, dict] = {}


def _type_ok(value, hint) -> bool:
    import numbers
    import types
    import typing

    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is typing.Any:
        return True
    if origin in (typing.Union, types.UnionType):
        return any(_type_ok(value, a) for a in args)
    if hint is type(None):
        return value is None
    if origin is typing.Literal:
        return isinstance(value, str) and value in args
    if hint is float:
        return isinstance(value, numbers.Real) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if hint is bool:
        return isinstance(value, (bool,)) or type(value).__name__ == "bool_"
    if hint is str:
        return isinstance(value, str)
    if origin is tuple or hint is tuple:
        if not isinstance(value, (tuple, list)):
            return False
        if not args:
            return True
        if len(args) == 2 and args[1] is Ellipsis:
            return all(_type_ok(v, args[0]) for v in value)
        return len(value) == len(args) and all(_type_ok(v, a) for v, a in zip(value, args))
    if origin is dict or hint is dict:
        return isinstance(value, dict)
    if isinstance(hint, type):
        return isinstance(value, hint)
    return True


def _describe_hint(hint) -> str:
    import types
    import typing

    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe_hint(a) for a in args)
    if hint is type(None):
        return "None"
    if origin is typing.Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if hint is float:
        return "a number"
    if hint is int:
        return "an integer"
    if hint is bool:
        return "True or False"
    if hint is str:
        return "a string"
    if origin is tuple or hint is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a tuple of {_describe_hint(args[0])}"
        return "a tuple of " + ", ".join(_describe_hint(a) for a in args)
    if isinstance(hint, type):
        return f"a {hint.__name__}"
    return str(hint)


def check_types(obj) -> None:
    """Raise ``ValueError`` naming the field unless every field of dataclass ``obj`` has the type
    its annotation declares (a bool is not a number; a table is not a ``TrayGeometry``) -- the
    public constructors check what the TOML reader checks."""
    import typing
    from dataclasses import fields

    cls = type(obj)
    hints = _HINTS.get(cls)
    if hints is None:
        hints = _HINTS[cls] = typing.get_type_hints(cls)
    for f in fields(obj):
        v = getattr(obj, f.name)
        if not _type_ok(v, hints[f.name]):
            raise ValueError(f"{cls.__name__}.{f.name} = {v!r:.80} must be {_describe_hint(hints[f.name])}")
