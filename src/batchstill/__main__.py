"""``python -m batchstill`` and the ``batchstill`` command: the command line.

A signal that arrives while the program is still importing is remembered (not raised in the
middle of an import) and reported by :func:`batchstill.cli.main` as an interruption.
"""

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
    return code


if __name__ == "__main__":
    sys.exit(entry())
