"""``python -m batchstill`` and the ``batchstill`` command: the command line.

A signal that arrives while the program is still importing is remembered (not raised in the
middle of an import) and reported by :func:`batchstill.cli.main` as an interruption.
"""

import os
import signal
import sys

_early: list[int] = []


def _record(signum, frame):
    _early.append(signum)


def entry() -> int:
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _record)
    from .cli import main

    code = main(early_signals=_early)
    # the work is done and written: a signal during the interpreter's shutdown must not turn
    # the status into "killed" (Python resets its own handlers to the default while finalising)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    if code in (128 + signal.SIGINT, 128 + signal.SIGTERM):
        # interrupted, reported, and every output complete or removed: leave now.  CPython
        # remembers a KeyboardInterrupt that was raised inside code a C extension ran through
        # PyRun_* -- even one our handler raised and main then handled -- and at exit kills the
        # process with SIGINT whatever status we return (status -2 instead of 130/143)
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError, AttributeError):
                pass
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(entry())
