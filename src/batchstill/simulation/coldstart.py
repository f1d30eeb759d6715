"""A first run's compilation, shared with a helper process.

The first use after an install compiles the numerical kernels (numba, seconds); numba caches
them on disk and later runs load them in milliseconds.  When the cache is cold and the machine
has a second core, :func:`share` starts one short-lived helper process (the same Python, the
same numba cache) and the two compile the kernels of a *plan* side by side: an ordered list of
items, each owned by this process or the helper, each naming the items it calls.  Before an
item, each process waits until the other's items it calls are in numba's cache (so it loads
them instead of compiling them again), then compiles its own item, which writes it to the
cache for the other.  The list is in call order (an item comes after everything it calls), so
neither can wait for the other in a circle.

Nothing depends on the helper: this process stops waiting once the helper has exited (or after
:data:`PATIENCE` seconds) and compiles what is missing itself, as it would alone, and numba's
cache writes are atomic (a temporary file, then a rename).  The helper may finish its last
items after :func:`share` returns (ones this process calls later); it dies with this process
(``PR_SET_PDEATHSIG`` on Linux) and at once if this process is interrupted during
:func:`share`, writes nothing but numba's cache, and prints nothing.  Set
``BATCHSTILL_COMPILE_HELPER=0`` to compile in one process.

Two plans: ``startup`` (the column's kernels and the solver's callbacks, when the first solver
is made: :func:`batchstill.simulation.sundials.compile_plan`) and ``closed_loop`` (the sensors,
estimators and controllers of the compiled loop, when the first sensors are made:
:func:`batchstill.simulation.compiled.compile_plan`).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

#: The environment variable that turns the helper off (``0``); the helper sees ``helper``.
ENV = "BATCHSTILL_COMPILE_HELPER"
#: Longest wait for the other process's item while it is alive [s].
PATIENCE = 120.0
_POLL = 0.005

MAIN, HELPER = "main", "helper"


@dataclass(frozen=True)
class Item:
    """One compilation: ``compile()`` compiles it (or loads it from the cache), ``cached()``
    says whether numba's cache holds it; ``calls``: the names of the plan's items it calls."""

    name: str
    owner: str
    compile: Callable[[], object]
    cached: Callable[[], bool]
    calls: tuple[str, ...] = field(default=())
    #: for a dispatcher's item: the dispatcher and the signature it compiles
    dispatcher: object = None
    signature: tuple | None = None


def dispatcher_item(name: str, owner: str, dispatcher, signature: tuple, calls: tuple[str, ...] = ()) -> Item:
    """An item compiling one numba dispatcher for one signature."""
    return Item(name, owner, lambda: dispatcher.compile(signature), lambda: in_cache(dispatcher), tuple(calls),
                dispatcher, tuple(signature))


def in_cache(compiled) -> bool:
    """Whether numba's on-disk cache holds a fresh entry for ``compiled`` (a dispatcher or a
    C callback with caching on): its index exists, matches the source and lists an overload."""
    try:
        return bool(compiled._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 - no cache, or another numba's internals: say no
        return False


#: plan name -> (module, function) giving its items (imported in the helper only as needed: the
#: startup's helper does not import the closed loop's modules)
PLANS = {"startup": ("batchstill.simulation.sundials", "compile_plan"),
         "closed_loop": ("batchstill.simulation.compiled", "compile_plan")}


def _plan_items(plan_name: str) -> list[Item]:
    import importlib

    module, function = PLANS[plan_name]
    return getattr(importlib.import_module(module), function)()


_DONE: set[str] = set()
_HELPERS: list = []  # helpers that may still be finishing their share (reaped at the next share)


def share(plan_name: str) -> None:
    """Compile the items of the plan ``plan_name`` (:data:`PLANS`) with a helper process when that
    helps: the cache lacks one of the helper's items, another core is free, numba compiles at
    all and ``BATCHSTILL_COMPILE_HELPER`` is not ``0``.  Once per plan and process (later calls
    return at once); without a helper the items compile when first called, as usual."""
    if plan_name in _DONE:
        return
    _DONE.add(plan_name)
    items = _plan_items(plan_name)
    helper = None
    if _worth_a_helper(items):
        helper = _start_helper(plan_name)
    if helper is None:
        return
    try:
        _walk(items, MAIN, other_alive=lambda: helper.poll() is None)
    except BaseException:  # an interrupt, or a compilation error: the helper's work is moot
        helper.kill()
        helper.wait()
        raise
    # it may still be compiling its last items (ones this process calls later): let it finish
    _HELPERS[:] = [h for h in _HELPERS if h.poll() is None] + [helper]


def _worth_a_helper(items: list[Item]) -> bool:
    if os.environ.get(ENV) in ("0", "helper"):
        return False
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    if cores < 2:
        return False
    import numba

    if numba.config.DISABLE_JIT:
        return False
    return any(it.owner == HELPER and not it.cached() for it in items)


def _start_helper(plan_name: str):
    # the helper imports this very batchstill (not another one on its path) to fill the same cache:
    # the folder that holds the package (this file is batchstill/simulation/coldstart.py)
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    path = os.environ.get("PYTHONPATH")
    env = dict(os.environ, **{ENV: "helper", "PYTHONPATH": root + (os.pathsep + path if path else "")})
    code = ("import sys; from batchstill.simulation.coldstart import helper_main; "
            f"sys.exit(helper_main({plan_name!r}, {os.getpid()}))")
    try:
        return subprocess.Popen([sys.executable, "-c", code], env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, close_fds=True)
    except OSError:
        return None


def helper_main(plan_name: str, parent: int) -> int:
    """The helper process: compile the helper's items of ``plan_name``, then exit."""
    from ..interrupts import die_with_parent

    if not die_with_parent(parent):
        return 1
    items = _plan_items(plan_name)
    last = max((i for i, it in enumerate(items) if it.owner == HELPER), default=-1)
    _walk(items[:last + 1], HELPER, other_alive=lambda: os.getppid() == parent)
    return 0


def _walk(items: list[Item], me: str, other_alive: Callable[[], bool]) -> None:
    """Compile ``me``'s items in order, each after the other's items it calls are cached."""
    by_name = {it.name: it for it in items}
    deadline = time.monotonic() + PATIENCE
    for it in items:
        if it.owner != me:
            continue
        for name in it.calls:
            dep = by_name[name]
            if dep.owner == me:
                continue
            while not dep.cached() and other_alive() and time.monotonic() < deadline:
                time.sleep(_POLL)
        it.compile()
