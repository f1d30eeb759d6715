"""One run and one chunk of runs of a sweep, in whatever process computes them."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import threading
import time

from ..parallel import OtherCode, code_identity, identity_difference, limit_threads, restore_mmap_threshold
from ..simulation.events import RunStatus
from .spec import METRICS, sweep_from_dict


_STARTUPS: dict = {}


_STARTUPS_LOCK = threading.Lock()


def run_one(sweep_dict: dict, base_toml: dict, run: int) -> list[dict]:
    """The rows of run ``run``: one per controller (a failed run gives rows with its error)."""
    from ..interrupts import interrupt_in
    from ..configfile import scenario_with
    from ..scenarios.runner import run_scenario

    sweep = sweep_from_dict(sweep_dict, base_toml)
    values = sweep.draw(run)
    rows = []
    t0 = time.perf_counter()
    try:
        scn = scenario_with(base_scenario(base_toml), values, source=f"run {run}")
        scn = dataclasses.replace(scn, controllers=sweep.controllers)
        outcome = run_scenario(scn, figures=False, startup_cache=_STARTUPS, series=False)
        with _STARTUPS_LOCK:  # a sweep over startup parameters: keep the 8 newest startups
            for key in list(_STARTUPS)[:-8]:  # (one copy: the threads of a Dask worker share the cache)
                _STARTUPS.pop(key, None)
        wall = time.perf_counter() - t0
        for name in sweep.controllers:
            r = outcome.metrics["runs"].get(name)
            row = {"run": run, "controller": name, **values}
            if r is None:  # the startup ended the batch
                row.update({k: math.nan for k in METRICS},
                           status="stopped" if outcome.status is RunStatus.STOPPED else "failed",
                           error=outcome.message or "no result", wall_s=wall)
            else:
                row.update({k: _float(r.get(k)) for k in METRICS})
                row.update(status=outcome.run_status[name].value, error=r.get("message") or "",
                           wall_s=wall / len(sweep.controllers))
            rows.append(row)
    except Exception as err:  # noqa: BLE001 - a run that fails is recorded and the sweep goes on
        if (stop := interrupt_in(err)) is not None:  # an interrupt is not a failed run
            raise stop from None
        wall = time.perf_counter() - t0
        for name in sweep.controllers:
            rows.append({"run": run, "controller": name, **values, **{k: math.nan for k in METRICS},
                         "status": "failed", "error": f"{type(err).__name__}: {err}", "wall_s": wall})
    return rows


_BASES: dict[str, object] = {}


def base_scenario(base_toml: dict):
    """The :class:`~batchstill.Scenario` of a sweep's base TOML, made once a process."""
    from ..configfile import scenario_from_dict

    key = json.dumps(base_toml, sort_keys=True)
    with _STARTUPS_LOCK:  # the threads of a Dask worker share it
        scn = _BASES.get(key)
        if scn is None:
            _BASES.clear()  # one sweep at a time
            scn = _BASES[key] = scenario_from_dict(base_toml, source="the sweep's base scenario")
    return scn


def run_chunk(sweep_dict: dict, base_toml: dict, runs: list[int], code: dict | None = None) -> list[dict]:
    """Every row of the runs ``runs`` (the unit of work sent to a process or a Dask worker).
    ``code``: the command's :func:`code_identity`; a process whose own differs raises
    :class:`OtherCode` before any run."""
    if code is not None and (diff := identity_difference(code_identity(), code)):
        import socket

        raise OtherCode(f"the worker on {socket.gethostname()} (process {os.getpid()}) runs other code than the "
                        f"command (worker -> command: {diff}): install the same batchstill and libraries on "
                        "every worker")
    limit_threads()
    restore_mmap_threshold()
    out = []
    for i in runs:
        out += run_one(sweep_dict, base_toml, i)
    return out


def _float(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan
