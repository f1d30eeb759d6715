"""Interrupts, in one place: the command's Ctrl-C and SIGTERM, the sections they must not cut
in half, and the local workers' handling of them.

- The command (:func:`command_signals`, used by :func:`batchstill.cli.main`): SIGINT and SIGTERM
  raise ``KeyboardInterrupt`` in the main thread while the command is armed; the exit status is
  then ``128 + signal`` (:func:`interrupted_code`).  An interrupt raised where Python cannot
  propagate it (a finaliser run by the garbage collector) is delivered again a moment later.
- Critical sections (:func:`critical`: taking a lock, swapping a folder): the handler only notes
  the signal (:func:`deferring`), and the section raises ``KeyboardInterrupt`` when it ends,
  where cleaning up is well defined.
- Local workers (:func:`worker_signals`, :func:`interruptible_task`): Ctrl-C stops a task only
  inside it; between two tasks it is kept for the next one.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager

# --- critical sections ---------------------------------------------------------------------

_critical = {"depth": 0, "pending": False}


def deferring() -> bool:
    """True inside a critical section (the caller notes the signal instead of raising)."""
    if _critical["depth"] > 0:
        _critical["pending"] = True
        return True
    return False


@contextmanager
def critical():
    """Run the block without being interrupted by the command's signal handler."""
    _critical["depth"] += 1
    try:
        yield
    finally:
        _critical["depth"] -= 1
    if _critical["depth"] == 0 and _critical["pending"]:
        _critical["pending"] = False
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
    a local worker, the compile helper); False if the parent ``parent`` is gone already (the
    caller then leaves)."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    return os.getppid() == parent


# --- the command ---------------------------------------------------------------------------

#: The command's interrupt: the first signal (``signal``), whether the handler may raise
#: (``armed``), whether it has raised (``raised``), and a pending second delivery.
_command: dict = {"signal": None, "armed": False, "raised": False}


def interrupted_code() -> int | None:
    """``128 + signal`` once the command was interrupted (130 Ctrl-C, 143 SIGTERM), else None."""
    sig = _command["signal"]
    return None if sig is None else 128 + sig


def note_signal(signum: int) -> None:
    """Record ``signum`` as the command's interrupt, as if it had arrived (for a caller that
    caught it in another form)."""
    _command["signal"] = _command["signal"] or signum


def _on_signal(signum, frame):
    if not _command["armed"] or _command["raised"]:
        # after the work is done and written (the command's own status stands), or a second
        # signal while the first one unwinds: nothing to interrupt
        return
    note_signal(signum)
    _command["raised"] = True
    if deferring():  # a lock or a folder swap in progress: raised when it ends
        return
    raise KeyboardInterrupt  # where it cannot propagate, _unraisable delivers it again


def _unraisable(info) -> None:
    """Python swallows an exception raised where it cannot propagate (a weakref callback, a
    ``__del__``, run by the garbage collector at any moment) and prints "Exception ignored": when
    that exception is our interrupt, deliver the signal again a moment later, in ordinary code;
    once an interrupt is under way, finalisers' failures are its consequences and not printed."""
    if issubclass(info.exc_type, KeyboardInterrupt) and _command["raised"] and _command["signal"]:
        _command["raised"] = False
        timer = threading.Timer(0.05, _deliver_again, (_command["signal"],))
        _command["redeliver"] = timer  # cancelled when the command ends first
        timer.start()
        return
    if _command["signal"]:
        # an interrupt is under way: a finaliser of an object it cut in half (one of llvmlite's
        # mid-compilation, say) fails as a consequence; that is not news, and no traceback
        return
    _command["unraisable_hook"](info)


def _deliver_again(signum) -> None:
    _command["redelivered"] = True
    os.kill(os.getpid(), signum)


def swallowed_interrupt() -> bool:
    """Cancel a pending second delivery (see :func:`_unraisable`); True if the interrupt was
    swallowed and never surfaced (the command then ends as interrupted all the same)."""
    timer = _command.pop("redeliver", None)
    if timer is None:
        return False
    timer.cancel()
    timer.join()
    return not _command.pop("redelivered", False)


def arm() -> None:
    """From now on a signal interrupts the command (see :func:`command_signals`)."""
    _command["armed"] = True
    _command["unraisable_hook"], sys.unraisablehook = sys.unraisablehook, _unraisable


def disarm() -> None:
    """The work is done: a signal no longer interrupts the command."""
    _command["armed"] = False


@contextmanager
def command_signals():
    """The command's handlers of SIGINT and SIGTERM while the block runs (left alone outside
    the main thread, where a library called the command); :func:`arm` makes them raise.  On
    leaving, a pending second delivery is cancelled and the previous handlers are back."""
    _command.update(signal=None, armed=False, raised=False, redelivered=False)
    handlers = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            handlers[sig] = signal.signal(sig, _on_signal)
    except ValueError:  # not the main thread
        pass
    hook = sys.unraisablehook
    try:
        yield
    finally:
        disarm()
        swallowed_interrupt()  # no second delivery may outlive our handlers
        sys.unraisablehook = hook
        for sig, h in handlers.items():
            signal.signal(sig, h)


# --- local workers -------------------------------------------------------------------------

#: A local worker's state for Ctrl-C: inside a task (``busy``), and an interrupt that came
#: while it was not (``pending``).
_worker = {"busy": False, "pending": False}


def _interrupt_in_task(signum, frame) -> None:
    """A local worker's SIGINT handler: ``KeyboardInterrupt`` inside a task (the task stops, and
    the pool hands the interrupt to the command); between two tasks the interrupt is kept for
    the next task, which then stops at its start (:func:`interruptible_task`).  Raising between
    two tasks would come out of the pool's wait for work (``call_queue.get``, whose lock it
    releases) and kill the worker with a traceback, or cut the send of a result in half;
    returning quietly there instead would keep the queue's lock for ever, and the other workers
    would never get the pool's request to stop.  The command, which Ctrl-C reaches too, cancels
    the tasks not yet started and closes the pool, which ends an idle worker."""
    if _worker["busy"]:
        raise KeyboardInterrupt
    _worker["pending"] = True


def worker_signals(ignore_interrupts: bool = False) -> None:
    """A local worker's signal handling: a new interpreter's (a forked worker inherits the
    command's handlers), but for Ctrl-C, which stops a task only inside it, or is ignored with
    ``ignore_interrupts``."""
    _worker.update(busy=False, pending=False, interrupted=False)
    signal.signal(signal.SIGINT, signal.SIG_IGN if ignore_interrupts else _interrupt_in_task)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    sys.unraisablehook = _worker_unraisable


def _worker_unraisable(info) -> None:
    """A local worker's hook for what Python cannot raise (see :func:`_unraisable`): a Ctrl-C
    raised inside a callback from C (llvmlite's, while numba compiles) is delivered again a
    moment later, in ordinary code, instead of printed as "Exception ignored" with a traceback;
    once a Ctrl-C came, finalisers' failures are its consequences and not printed either."""
    if issubclass(info.exc_type, KeyboardInterrupt):
        _worker["interrupted"] = True
        threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
        return
    if not _worker.get("interrupted"):
        sys.__unraisablehook__(info)


@contextmanager
def interruptible_task():
    """The body of a task in a local worker, the only place where Ctrl-C stops it (see
    :func:`_interrupt_in_task`); an interrupt that came while the worker waited for work stops
    the task at its start."""
    _worker["busy"] = True
    try:
        if _worker["pending"]:
            _worker["pending"] = False
            raise KeyboardInterrupt
        yield
    finally:
        _worker["busy"] = False
