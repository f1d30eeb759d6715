"""Checks of single values outside the declared configuration (:mod:`batchstill.settings`
declares the configuration's fields): what a number is, and one range check whose message has
the configuration's form, ``<Class>.<field> = <value> is outside the allowed range [low, high)``.

A number is any real number but a bool: Python's ``int`` and ``float``, numpy's scalars
(``np.float32(0.7)``, ``np.int64(14)``: what indexing an array or ``np.arange`` gives), a
``Fraction``.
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
