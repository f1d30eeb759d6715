"""Helpers that tests of several modules share (``pythonpath`` in pyproject.toml puts them on the path)."""

from __future__ import annotations

import dataclasses
import functools
import os
import re
import sys
from pathlib import Path

from batchstill.configfile import scenario_to_toml
from batchstill.control import OutputLimits
from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario
from batchstill.signals import Measurement


def meas(x_D=0.87, m_D=900.0, D=60.0, R=68.0):
    return Measurement(t=0.0, T_D=351.2, T_B=356.0, T_1=353.0, x_D=x_D, x_B=0.2, x_1=0.5, m_D=m_D,
                       m_B=8000.0, R=R, D=D, Q_R=5000.0, pressure=101325.0)


LIM = OutputLimits(0.0, 225.0)


PY = sys.executable


def patience(seconds: float) -> float:
    """A bound against a hang, ``seconds`` on a quiet machine, stretched by the machine's load
    (the 1-minute load average per core, when above one): a loaded CI machine is slower, not
    broken."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = 0.0
    return seconds * max(1.0, load / cores)


def short(sid="fig8", t_end=142.0, dt=0.1, **changes):
    """A built-in production scenario cut to a few minutes of production (fast)."""
    s = get_scenario(sid)
    kw = dict(t_end=t_end, control_interval=dt)
    if s.assessment_start is not None:
        kw["assessment_start"] = None
    if s.kind == "control":
        sp = tuple(p for p in s.schedule.setpoint if p[0] < t_end) or ((140.0, 0.85),)
        kw["schedule"] = dataclasses.replace(s.schedule, setpoint=sp)
    kw.update(changes)
    return dataclasses.replace(s, **kw)


def toml_of(scn, tmp_path, name="s.toml", edit=None) -> Path:
    text = scenario_to_toml(scn)
    if edit is not None:
        text = edit(text)
    f = tmp_path / name
    f.write_text(text)
    return f


def sub(pattern, repl):
    def f(text):
        out, n = re.subn(pattern, lambda m: repl, text, count=1, flags=re.M)  # repl taken literally
        assert n == 1, pattern
        return out
    return f


def one_message(stderr: str, kind: str = "error") -> str:
    assert "Traceback" not in stderr, stderr
    lines = [ln for ln in stderr.splitlines() if ln.startswith(f"{kind}:")]
    assert lines, stderr
    return lines[0]


def listing(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*")}


def short_fig3():
    """fig3 with a 2-minute production: the base of the mutation tests (fast)."""
    return dataclasses.replace(get_scenario("fig3"), t_end=142.0, control_interval=0.5)


def _faulty(sid, *faults, controllers=None):
    base = get_scenario(sid)
    scn = dataclasses.replace(base, t_end=170.0, schedule=dataclasses.replace(base.schedule, faults=faults))
    if controllers:
        scn = dataclasses.replace(scn, controllers=controllers)
    return run_scenario(scn, figures=False)


@functools.lru_cache(maxsize=None)
def outcome(sid: str):
    return run_scenario(get_scenario(sid), figures=False)


def runs(sid):
    return outcome(sid).metrics["runs"]
