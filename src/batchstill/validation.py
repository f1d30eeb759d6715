"""One range check for every configuration object, so that every message has the same form:
``<Class>.<field> = <value> is outside the allowed range [low, high)``.

A number is any real number but a bool: Python's ``int`` and ``float``, numpy's scalars
(``np.float32(0.7)``, ``np.int64(14)``: what indexing an array or ``np.arange`` gives), a
``Fraction``.  :func:`check_types` stores numpy's scalars in a configuration object as the
Python numbers they equal, so that the object's fields, its ``repr`` and the files written from
it are the same whichever kind the caller passed.
"""

from __future__ import annotations

import math
import numbers


def is_real(value) -> bool:
    """Whether ``value`` is a real number and not a bool (numpy's ``bool_`` is not a number)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def is_integer(value) -> bool:
    """Whether ``value`` is an integer (Python's or numpy's) and not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def is_finite(value) -> bool:
    """Whether ``value`` is a finite real number (:func:`is_real`; an integer too large for a
    float is not)."""
    try:
        return is_real(value) and math.isfinite(value)
    except OverflowError:  # math.isfinite(10**400)
        return False


def plain_number(value):
    """``value`` as the Python number it equals if it is a number of another kind (a numpy
    scalar: ``int`` for an integer, else ``float``), else ``value`` itself."""
    if type(value) in (int, float) or not is_real(value):
        return value
    return int(value) if is_integer(value) else float(value)


def check_range(label: str, value, low: float, high: float, *, low_open: bool = False,
                high_open: bool = False, unit: str = "") -> None:
    """Raise ``ValueError`` unless ``value`` is a finite real number (not a bool) in the range.

    >>> check_range("Charge.total", 10.0, 0.0, 1e9, low_open=True)
    >>> check_range("Charge.total", -1.0, 0.0, 1e9, low_open=True)
    Traceback (most recent call last):
    ...
    ValueError: Charge.total = -1.0 is outside the allowed range (0.0, 1000000000.0]
    """
    ok = is_finite(value)
    if ok:
        ok = (value > low if low_open else value >= low) and (value < high if high_open else value <= high)
    if not ok:
        lb, rb = ("(" if low_open else "["), (")" if high_open else "]")
        u = f" {unit}" if unit else ""
        raise ValueError(f"{label} = {plain_number(value)!r}{u} is outside the allowed range {lb}{low}, {high}{rb}")


_HINTS: dict[type, dict] = {}


def _type_ok(value, hint) -> bool:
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
        return is_real(value)
    if hint is int:
        return is_integer(value)
    if hint is bool:
        import numpy as np

        return isinstance(value, (bool, np.bool_))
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
        plain = _plain(v, hints[f.name])
        if plain is not v:  # a numpy scalar (or a tuple holding one): kept as the Python value
            object.__setattr__(obj, f.name, plain)


#: The types :func:`_plain` leaves as they are.
_PLAIN = frozenset((int, float, bool, str, type(None)))


def _plain(value, hint):
    """``value`` (of type ``hint``: :func:`_type_ok`) with the numbers it holds where ``hint``
    declares numbers as Python numbers (:func:`plain_number`) and numpy's bools as ``bool``;
    ``value`` itself when there is nothing to change."""
    if type(value) in _PLAIN or (type(value) is tuple and all(type(v) in _PLAIN for v in value)):
        return value  # nothing of numpy's: the common case, kept fast (a scenario has ~150 fields)
    import types
    import typing

    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        for a in args:
            if _type_ok(value, a):
                return _plain(value, a)
        return value
    if hint is float or hint is int:
        return plain_number(value)
    if hint is bool:
        return bool(value) if type(value) is not bool else value
    if (origin is tuple or hint is tuple) and args and isinstance(value, (tuple, list)):
        each = [args[0]] * len(value) if len(args) == 2 and args[1] is Ellipsis else list(args)
        items = [_plain(v, a) for v, a in zip(value, each)]
        if all(new is old for new, old in zip(items, value)):
            return value
        return type(value)(items)
    return value
