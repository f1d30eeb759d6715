"""Which objects the compiled closed loop may stand in for.

A class whose methods have a compiled twin in :mod:`batchstill.simulation.compiled` is marked
with :func:`compiled_twin`, which records the methods as the library defines them.  The compiled
lane runs an object only if :func:`is_own` holds: the object is of exactly that class, and the
class's methods are still the recorded ones (a subclass, or a method replaced on the class or
on the object, runs in the Python lane, where the replacement is honoured).
"""

from __future__ import annotations

_RECORDED: dict[type, dict[str, object]] = {}


def compiled_twin(*methods: str):
    """Class decorator: the methods ``methods`` (default ``start`` and ``update``) have a
    compiled twin; records them as defined."""
    names = methods or ("start", "update")

    def mark(cls):
        _RECORDED[cls] = {m: getattr(cls, m) for m in names}
        return cls

    return mark


def is_own(obj, cls) -> bool:
    """Whether ``obj`` is a ``cls`` with the library's own methods (see the module docstring)."""
    recorded = _RECORDED.get(cls)
    if recorded is None or type(obj) is not cls:
        return False
    inst = getattr(obj, "__dict__", {})
    return all(getattr(cls, m, None) is f and m not in inst for m, f in recorded.items())
