"""What the commands and the exit-status handling of the command line share."""

from __future__ import annotations

import sys
from contextlib import contextmanager


class UserError(Exception):
    """A bad input, reported as one line (exit 2)."""


class RunFailed(Exception):
    """A failure during a run, reported as one line (exit 1)."""


STATE = {"running": False, "quiet": False, "compile_note": False, "outputs": {}}


def output_target(option: str, path) -> None:
    """Note that ``option`` names the output file or folder ``path`` (for a write failure's
    message)."""
    import os
    from pathlib import Path

    STATE["outputs"][option] = Path(os.path.abspath(path))


@contextmanager
def running():
    """Inputs are validated: an exception from here on is a failure of the run (exit 1), not
    bad input (exit 2).  The first use of the compiled kernels is announced here, once."""
    if STATE.pop("compile_note", False):
        say(["note: compiling the numerical kernels for their first use (once per install; 5-30 s, then cached)"])
    STATE["running"] = True
    try:
        yield
    except BaseException as e:
        STATE["failed_in_run"] = e  # the flag is down again when the exit status is chosen
        raise
    finally:
        STATE["running"] = False


def say(lines) -> None:
    for line in lines:
        try:
            sys.stderr.write(line + "\n")
        except (OSError, ValueError):
            pass
    try:
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
