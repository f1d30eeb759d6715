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
