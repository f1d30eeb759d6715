"""The ``batchstill`` command line: a thin layer over the library.

Exit status (docs/cli.md, docs/robustness.md): 0 done (a batch that ends at a physical event is a
result, with a ``warning:``); 1 a failure during a run (``error:`` naming the time and the cause;
everything up to then kept); 2 bad input, found before anything is computed (``error:`` naming
the key or option and what is allowed); 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
Never a traceback (``BATCHSTILL_DEBUG=1`` shows one for an internal error).
"""

from __future__ import annotations

import errno
import os
import signal
import sys
from pathlib import Path

import typer

from .. import interrupts
from .app import app
from .common import STATE, RunFailed, UserError, say

__all__ = ["app", "main", "RunFailed", "UserError"]


def main(argv: list[str] | None = None, *, early_signals: list | None = None) -> int:
    """Entry point: run the app and turn every outcome into an exit status (module docstring).

    ``early_signals``: where signals that arrived while the program was importing were noted.
    """
    STATE.update(running=False, quiet=False, outputs={})
    with interrupts.command_signals():
        if early_signals:
            sig = early_signals[0]
            say(["error: interrupted" if sig == signal.SIGINT else "error: terminated"])
            return 128 + sig
        interrupts.arm()
        try:
            code = _main(argv)
        except KeyboardInterrupt:  # arrived while a failure was being reported
            code = interrupts.interrupted_code() or 130
            say(["error: interrupted" if code == 130 else "error: terminated"])
        interrupts.disarm()
        if interrupts.swallowed_interrupt() and code != interrupts.interrupted_code():
            # the interrupt was raised inside a finaliser and lost, and the command ended before
            # it was delivered again: it ends as interrupted all the same, never killed after
            # reporting (a second delivery after our handlers are gone would kill the process)
            code = interrupts.interrupted_code() or 130
            say(["error: interrupted" if code == 130 else "error: terminated"])
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            code = _broken_pipe()
        return code


def _broken_pipe() -> int:
    # stdout was closed by the reader (e.g. `| head`): say so once, and keep Python's exit-time
    # flush from failing again
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass
    say(["error: standard output was closed before everything was printed"])
    return 1


def _is_output_error(e: BaseException) -> bool:
    mod = sys.modules.get("batchstill.io")  # no import here: a signal may be arriving
    return mod is not None and isinstance(e, mod.OutputError)


def _with_option(e) -> str:
    """An output error's message with the option that named the file or folder."""
    path = Path(os.path.abspath(e.path))
    for option, target in STATE.get("outputs", {}).items():
        if path == target or target in path.parents:
            return e.strerror.replace(f"cannot write {e.path}", f"cannot write {e.path} ({option})", 1)
    return e.strerror


def _is_config_error(e: BaseException) -> bool:
    mod = sys.modules.get("batchstill.configfile")  # no import here: a signal may be arriving
    return mod is not None and isinstance(e, mod.ConfigError)


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """A library's warning as one ``warning:`` line (each text once), not Python's two lines."""
    text = " ".join(str(message).split())
    seen = STATE.setdefault("warned", set())
    if text not in seen:
        seen.add(text)
        say([f"warning: {text}"])


def _main(argv) -> int:
    import warnings

    shown, warnings.showwarning = warnings.showwarning, _show_warning
    STATE["warned"], STATE["failed_in_run"] = set(), None
    try:
        return _dispatch(argv)
    finally:
        warnings.showwarning = shown


def _dispatch(argv) -> int:
    try:
        rv = app(args=argv, standalone_mode=False)
        code = interrupts.interrupted_code()
        if code is not None:  # the parser turned the interrupt into a return value of 130
            say(["error: interrupted" if code == 130 else "error: terminated"])
            return code
        return rv if isinstance(rv, int) and not isinstance(rv, bool) else 0
    except typer.Exit as e:
        code = interrupts.interrupted_code()
        if code is not None or isinstance(e.__context__, KeyboardInterrupt):  # typer turns Ctrl-C into Exit(130)
            say(["error: interrupted" if code in (None, 130) else "error: terminated"])
            return code or 130
        return e.exit_code
    except BaseException as e:  # noqa: BLE001 - every outcome becomes an exit status
        code = interrupts.interrupted_code()
        if code is not None or isinstance(e, KeyboardInterrupt) or type(e).__name__ == "Abort":
            say(["error: interrupted" if code in (None, 130) else "error: terminated"])
            return code or 130
        if isinstance(e, BrokenPipeError):
            return _broken_pipe()
        if isinstance(e, SystemExit):
            ctx = e.__context__
            if isinstance(ctx, OSError) and getattr(ctx, "errno", None) == errno.EPIPE:
                return _broken_pipe()  # the parser's own handling of a closed pipe says nothing
            return e.code if isinstance(e.code, int) else 1
        if type(e).__name__ == "NoArgsIsHelpError":  # no command given: the help, as --help shows it
            typer.echo(e.format_message() if not hasattr(e, "ctx") or e.ctx is None else e.ctx.get_help())
            return 0
        if hasattr(e, "format_message") and isinstance(getattr(e, "exit_code", None), int):
            # the command-line parser's usage errors (unknown command or option, bad value)
            say([f"error: {' '.join(e.format_message().split())}"])
            return 2 if e.exit_code == 2 else 1
        if _is_output_error(e):  # a write failed: one status for every command, before or after its work
            say([f"error: {_with_option(e)}"])
            return 1
        if isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EDQUOT) and not e.filename:
            say([f"error: cannot write the standard output: {e.strerror}"])
            return 1
        during = STATE["running"] or STATE.get("failed_in_run") is e
        if isinstance(e, UserError) or _is_config_error(e) or type(e).__name__ == "SweepError" or (not during and isinstance(e, (ValueError, OSError))):
            say([f"error: {line}" for line in (str(e).splitlines() or [type(e).__name__])])
            return 2
        if isinstance(e, (RunFailed, ValueError, OSError, ArithmeticError, RuntimeError)) and not isinstance(
                e, (NotImplementedError, RecursionError)):
            say([f"error: {line}" for line in (str(e).splitlines() or [type(e).__name__])])
            return 1
        if os.environ.get("BATCHSTILL_DEBUG"):
            raise
        say([f"error: internal error ({type(e).__name__}: {' '.join(str(e).split())[:300]}); "
              "please report it (BATCHSTILL_DEBUG=1 shows the traceback)"])
        return 1
