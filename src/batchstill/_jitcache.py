"""Numba's on-disk cache, made to notice an edit to any of batchstill's numerical modules.

Numba keys a cached function on its own source file only: a function that calls, or links in,
code of another file keeps its compiled copy of that code when only the other file changes.
The column's CVODE callbacks (:mod:`batchstill.simulation.sundials`) link the right-hand side,
the structured Jacobian and the linear solver from :mod:`batchstill.column` and
:mod:`batchstill.thermo`; after an edit of ``structured.py`` they went on solving with the old
code while the same functions called from Python used the new one.  :func:`install` gives
every cached function of batchstill's numerical subpackages (:data:`CORE`) a source stamp made
of its own file's and of the contents of *all* their modules (:func:`core_digest`), so that
an edit of any of them recompiles everything that may depend on it.  An installed release never
changes its files; this is for editable installs, where users change the model.

Each kernel module imports this module, which calls :func:`install`, before it defines its
first compiled function (the cache's locator is chosen when a function is decorated).  Functions outside batchstill keep
numba's own locators.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

#: The subpackages whose modules hold compiled code or the constants it is compiled with.
CORE = ("thermo", "column", "simulation", "control", "estimation")
_ROOT = Path(__file__).resolve().parent
_DIGEST: list[bytes] = []
_INSTALLED: list[bool] = []


def digest_of(root: Path) -> bytes:
    """SHA-256 of the paths and contents of the modules of :data:`CORE` under ``root``."""
    h = hashlib.sha256()
    for p in sorted(q for d in CORE for q in (Path(root) / d).glob("*.py")):
        h.update(p.relative_to(root).as_posix().encode() + b"\0")
        h.update(p.read_bytes() + b"\0")
    return h.digest()


def core_digest() -> bytes:
    """:func:`digest_of` batchstill's own modules (once a process)."""
    if not _DIGEST:
        _DIGEST.append(digest_of(_ROOT))
    return _DIGEST[0]


def _in_core(py_file) -> bool:
    try:
        p = Path(py_file).resolve()
    except (OSError, TypeError, ValueError):
        return False
    return any(p.is_relative_to(_ROOT / d) for d in CORE)


def _stamped(locator_class):
    """``locator_class`` for batchstill's core files only, its stamp joined by the core's digest."""

    class Stamped(locator_class):
        @classmethod
        def from_function(cls, py_func, py_file):
            if not _in_core(py_file):
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self):
            return super().get_source_stamp(), core_digest()

    Stamped.__name__ = Stamped.__qualname__ = f"BatchstillStamped{locator_class.__name__}"
    return Stamped


def install() -> None:
    """Put the stamped locators before numba's own (once a process; idempotent)."""
    if _INSTALLED:
        return
    _INSTALLED.append(True)
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # (private in older numba)
    own = [c for c in impl._locator_classes if not c.__name__.startswith("BatchstillStamped")]
    impl._locator_classes = [_stamped(c) for c in own] + own


def is_stamped(compiled) -> bool:
    """Whether a cached dispatcher or C callback uses a stamped locator."""
    try:
        return type(compiled._cache._impl.locator).__name__.startswith("BatchstillStamped")
    except AttributeError:
        return False


install()  # on import: each kernel module imports this module before it compiles anything
