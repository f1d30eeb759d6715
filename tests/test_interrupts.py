"""Interrupts (batchstill.interrupts): Ctrl-C and SIGTERM at any moment, in finalisers, remembered by Python."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

import pytest
from support import PY, listing, patience

from batchstill.io import verify_folder


@pytest.mark.system
@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("delay", [0.8, 2.5])
def test_an_interrupted_run_says_so_and_leaves_nothing_half_written(tmp_path, sig, code, delay):
    out = tmp_path / "o"
    p = subprocess.Popen([PY, "-m", "batchstill", "run", "fig8", "--out", str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    p.send_signal(sig)
    _, err = p.communicate(timeout=patience(60))
    if p.returncode == 0:  # it finished first: a complete folder
        assert verify_folder(out) == []
        return
    assert p.returncode == code, err
    assert "Traceback" not in err and ("error: interrupted" in err or "error: terminated" in err), err
    assert not out.exists() or verify_folder(out) == []
    assert listing(tmp_path) <= {"o"} | ({f"o/{n}" for n in listing(out)} if out.exists() else set())


@pytest.mark.system
def test_a_signal_inside_a_finaliser_is_delivered_again_not_swallowed(monkeypatch):
    # a KeyboardInterrupt raised in a weakref callback (matplotlib's, the garbage collector's)
    # would be printed as "Exception ignored" with a traceback, and lost
    import threading

    from batchstill import interrupts

    timers = []
    monkeypatch.setattr(threading, "Timer", lambda delay, fn, args: timers.append((delay, fn, args)) or
                        type("T", (), {"start": lambda self: None, "cancel": lambda self: None,
                                       "join": lambda self: None})())
    monkeypatch.setitem(interrupts._command, "redeliver", None)
    monkeypatch.setitem(interrupts._command, "armed", True)
    monkeypatch.setitem(interrupts._command, "raised", False)
    monkeypatch.setitem(interrupts._command, "signal", None)
    printed = []
    monkeypatch.setitem(interrupts._command, "unraisable_hook", printed.append)
    monkeypatch.setattr(sys, "unraisablehook", interrupts._unraisable)

    class Finalised:
        def __del__(self):
            interrupts._on_signal(signal.SIGINT, None)  # raises KeyboardInterrupt, which Python swallows here

    Finalised()  # collected at once
    assert printed == []  # not printed as "Exception ignored"
    assert len(timers) == 1 and timers[0][2] == (signal.SIGINT,) and not interrupts._command["raised"]
    with pytest.raises(KeyboardInterrupt):  # the redelivered signal, in ordinary code
        interrupts._on_signal(signal.SIGINT, None)
    # anything else unraisable is still reported as Python would (no interrupt under way)
    monkeypatch.setitem(interrupts._command, "signal", None)

    class Broken:
        def __del__(self):
            raise ValueError("boom")

    Broken()
    assert len(printed) == 1 and printed[0].exc_type is ValueError
    # once an interrupt is under way, a finaliser of an object it cut in half fails as a
    # consequence (seen in CI: llvmlite's, interrupted mid-compilation): not printed
    monkeypatch.setitem(interrupts._command, "signal", signal.SIGINT)
    Broken()
    assert len(printed) == 1


@pytest.mark.system
def test_a_signal_swallowed_in_a_finaliser_does_not_kill_the_process_after_the_command_ends(tmp_path):
    # the interrupt raised inside a finaliser is delivered again 50 ms later; a command that
    # ends sooner must still end as interrupted (status 130, one message, nothing after it),
    # not be killed by that delivery after its handlers were restored
    script = tmp_path / "s.py"
    script.write_text(textwrap.dedent("""
        import gc, os, signal, sys, time
        from batchstill import cli

        class Finalised:
            def __del__(self):
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.01)  # the handler runs here, inside the finaliser

        command = cli._main

        def patched(argv):
            code = command(argv)
            f = Finalised()
            f.cycle = f
            del f
            gc.collect()  # the finaliser runs as the command ends
            return code

        cli._main = patched
        code = cli.main(["vle", "--x", "0.3"])
        time.sleep(0.3)  # a delivery that outlived main would land here
        sys.exit(code)
    """))
    r = subprocess.run([PY, str(script)], capture_output=True, text=True, timeout=patience(120))
    assert r.returncode == 130, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and r.stderr.count("error: interrupted") == 1, r.stderr


@pytest.mark.system
def test_an_interrupt_that_python_remembers_does_not_turn_the_status_into_killed(tmp_path):
    # CPython remembers a KeyboardInterrupt raised inside code that a C extension runs through
    # PyRun_* (even one that was handled) and, at exit, kills itself with SIGINT whatever status
    # the program returns: the status must stay 143 after "error: terminated"
    script = tmp_path / "interrupted_entry.py"  # run with -m, as `python -m batchstill` is
    script.write_text(textwrap.dedent("""
        import ctypes, signal, sys
        from batchstill import cli, interrupts, __main__ as entry_point

        def interrupted(argv):
            ctypes.pythonapi.PyRun_SimpleString(b"raise KeyboardInterrupt")  # sets CPython's flag
            interrupts.note_signal(signal.SIGTERM)
            raise KeyboardInterrupt

        cli._main = interrupted
        sys.exit(entry_point.entry())
    """))
    r = subprocess.run([PY, "-m", "interrupted_entry"], capture_output=True, text=True, timeout=patience(120), cwd=tmp_path)
    assert r.returncode == 143, (r.returncode, r.stderr)
    assert r.stderr.strip().endswith("error: terminated"), r.stderr


@pytest.mark.system
def test_a_ctrl_c_inside_a_callback_from_c_in_a_local_worker_prints_no_traceback(tmp_path):
    # numba compiling in a sweep's worker calls back from C (llvmlite's object cache) through
    # ctypes; a Ctrl-C raised there cannot propagate: it must be delivered again in ordinary code
    # (where the idle worker keeps it for its next task), not printed as "Exception ignored"
    script = tmp_path / "callback.py"
    script.write_text(textwrap.dedent("""
        import ctypes, time
        from batchstill import interrupts
        interrupts.worker_signals()

        @ctypes.CFUNCTYPE(None)
        def from_c():
            interrupts._worker["busy"] = True
            try:
                interrupts._interrupt_in_task(2, None)  # the SIGINT handler, as the signal runs it
            finally:
                interrupts._worker["busy"] = False

        from_c()
        deadline = time.time() + 10
        while not interrupts._worker["pending"] and time.time() < deadline:
            time.sleep(0.01)
        print("kept for the next task" if interrupts._worker["pending"] else "lost")
    """))
    r = subprocess.run([PY, str(script)], capture_output=True, text=True, timeout=patience(120))
    assert r.returncode == 0 and r.stdout.strip() == "kept for the next task", r.stderr
    assert r.stderr == ""
