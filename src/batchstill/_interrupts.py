"""Critical sections that an interrupt must not cut in half (taking a lock, swapping a folder).

The command line's signal handler (:mod:`batchstill.cli`) asks :func:`deferring` whether it may
raise now; inside :func:`critical` it only notes the signal, and the section raises
``KeyboardInterrupt`` when it ends, where cleaning up is well defined.
"""

from __future__ import annotations

from contextlib import contextmanager

_state = {"depth": 0, "pending": False}


def deferring() -> bool:
    """True inside a critical section (the caller notes the signal instead of raising)."""
    if _state["depth"] > 0:
        _state["pending"] = True
        return True
    return False


@contextmanager
def critical():
    """Run the block without being interrupted by the command line's signal handler."""
    _state["depth"] += 1
    try:
        yield
    finally:
        _state["depth"] -= 1
    if _state["depth"] == 0 and _state["pending"]:
        _state["pending"] = False
        raise KeyboardInterrupt


def interrupt_in(err: BaseException) -> BaseException | None:
    """The interrupt (``KeyboardInterrupt``, ``SystemExit``) behind ``err``, if any.

    A signal handler that raises while compiled code runs surfaces as ``SystemError("... returned
    a result with an exception set")`` caused by the ``KeyboardInterrupt``: code that records
    an ``Exception`` as a failed run must re-raise the interrupt instead."""
    seen = set()
    e: BaseException | None = err
    while e is not None and id(e) not in seen:
        if isinstance(e, (KeyboardInterrupt, SystemExit)):
            return e
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return None


def die_with_parent(parent: int) -> bool:
    """Ask the kernel to kill this process when its parent dies (Linux ``PR_SET_PDEATHSIG``;
    a sweep's forked worker, the compile helper); False if the parent ``parent`` is gone already
    (the caller then leaves)."""
    import os
    import sys

    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    return os.getppid() == parent
