"""Numba's cache notices an edit to any kernel module (batchstill._jitcache): the CVODE callbacks
link code of other files, and numba keys a cached function on its own file only."""

from __future__ import annotations

import shutil
import subprocess
import sys

import numba
import pytest

from batchstill import _jitcache
from batchstill.simulation.coldstart import in_cache

MODULES = ("batchstill.thermo.kernels", "batchstill.column.kernel", "batchstill.column.structured",
           "batchstill.control.kernels", "batchstill.estimation.kernels", "batchstill.simulation.compiled",
           "batchstill.simulation.sensors", "batchstill.simulation.steps", "batchstill.simulation.sundials")


def test_every_cached_kernel_is_keyed_on_all_kernel_modules():
    import importlib

    from batchstill.simulation import sundials

    found = 0
    for name in MODULES:
        mod = importlib.import_module(name)
        for obj in vars(mod).values():
            if (isinstance(obj, numba.core.registry.CPUDispatcher) and obj.__module__ == name
                    and type(getattr(obj, "_cache", None)).__name__ not in ("NoneType", "NullCache")):
                assert _jitcache.is_stamped(obj), f"{name}.{obj.__name__}"
                found += 1
    for cb in ("rhs", "jacobian", "events", "lsetup", "lsolve"):
        assert _jitcache.is_stamped(sundials._callback(cb)), cb
    assert found >= 30


def test_a_function_outside_batchstill_keeps_numbas_locator(tmp_path):
    f = tmp_path / "other.py"
    f.write_text("import numba\n@numba.njit(cache=True)\ndef g(x):\n    return x + 1\n")
    sys.path.insert(0, str(tmp_path))
    try:
        import other
    finally:
        sys.path.remove(str(tmp_path))
    assert not _jitcache.is_stamped(other.g) and other.g(1) == 2


def test_the_digest_follows_every_kernel_modules_contents(tmp_path):
    root = tmp_path / "pkg"
    shutil.copytree(_jitcache._ROOT, root, ignore=shutil.ignore_patterns("__pycache__"))
    d0 = _jitcache.digest_of(root)
    assert d0 == _jitcache.core_digest()
    f = root / "column" / "structured.py"
    f.write_text(f.read_text() + "\n# an edit\n")
    d1 = _jitcache.digest_of(root)
    assert d1 != d0
    (root / "cli.py").write_text("# not a kernel module\n")  # outside the core: no recompilation
    assert _jitcache.digest_of(root) == d1


@pytest.mark.system
def test_a_changed_digest_makes_the_linked_callbacks_stale():
    """With another digest (as after an edit of structured.py) the linear solver's callbacks,
    defined in sundials.py, are no longer in the cache; with this one they are."""
    from batchstill.simulation import sundials

    sundials.callback_addresses()  # compiled or loaded: cached now
    assert in_cache(sundials._callback("lsolve"))
    code = ("import batchstill._jitcache as J; J._DIGEST.append(b'another'); "
            "from batchstill.simulation import sundials as S; from batchstill.simulation.coldstart import in_cache; "
            "print([in_cache(S._callback(n)) for n in ('rhs', 'lsolve')], "
            "in_cache(__import__('batchstill.column.structured', fromlist=['x']).solve))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[False, False] False"
