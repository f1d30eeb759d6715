"""The first run's compilation shared with a helper process (batchstill.simulation.coldstart)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from support import patience

from batchstill.simulation import coldstart, compiled, sundials
from batchstill.simulation.engine import simulate_startup

TWO_CORES = len(os.sched_getaffinity(0)) >= 2 if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1) >= 2

# In a new process with an empty kernel cache, a startup, then fig8 with the three built-in
# controllers: the final states' bytes (hex) and, for every dispatcher of the two plans, how
# often this process loaded it from the cache and compiled it, and whether its specialisations
# are the plan's one (another would be compiled twice).
FIRST_RUN = """
import json
from dataclasses import replace
from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario
from batchstill.simulation import compiled, sundials
from batchstill.simulation.engine import simulate_startup
r = simulate_startup()
res = run_scenario(replace(get_scenario("fig8"), controllers=("gmc_ase", "pi", "cgmc_ase")), figures=False)
finals = [r.states[-1].tobytes().hex()] + [
    df.select_dtypes("number").to_numpy()[-1].tobytes().hex() for _, df in sorted(res.timeseries.items())]
stats = {}
for plan in (sundials.compile_plan, compiled.compile_plan):
    for it in plan():
        if it.dispatcher is not None:
            st = it.dispatcher.stats
            stats[it.name] = [sum(st.cache_hits.values()), sum(st.cache_misses.values()),
                              it.dispatcher.signatures in ([], [it.signature])]
callbacks = {name: f._cache_hits for name, f in sundials._CALLBACKS.items()}
print(json.dumps({"finals": finals, "stats": stats, "callbacks": callbacks}))
"""


def _first_run(tmp_path, name: str, **env) -> dict:
    cache = tmp_path / name
    cache.mkdir()
    run_env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), **env)
    out = subprocess.run([sys.executable, "-c", FIRST_RUN], env=run_env, capture_output=True, text=True,
                         timeout=patience(300), check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_plan_is_in_call_order_and_split_between_the_two_processes():
    for plan in (sundials.compile_plan, compiled.compile_plan):
        items = plan()
        seen = set()
        for it in items:
            assert set(it.calls) <= seen, f"{it.name} is listed before what it calls"
            seen.add(it.name)
        assert len(seen) == len(items)
        assert {it.owner for it in items} == {coldstart.MAIN, coldstart.HELPER}


@pytest.mark.system
@pytest.mark.skipif(not TWO_CORES, reason="the helper starts only with a second core")
def test_a_cold_first_run_shares_its_compilation_and_gives_the_same_bits_as_one_process(tmp_path):
    shared = _first_run(tmp_path, "shared")
    # what the command line looks for to decide whether to announce a first compilation
    assert any((tmp_path / "shared").rglob("kernel.*.nbi"))
    alone = _first_run(tmp_path, "alone", BATCHSTILL_COMPILE_HELPER="0")
    assert shared["finals"] == alone["finals"]
    helper_items = {it.name for plan in (sundials.compile_plan, compiled.compile_plan)
                    for it in plan() if it.owner == coldstart.HELPER}
    for name, (hits, misses, plans_signature) in shared["stats"].items():
        assert plans_signature, name
        if name in helper_items:  # the helper compiled it: this process loaded it if it called it
            assert misses == 0 and hits <= 1, name
        else:
            assert (hits, misses) == (0, 1), name
    for name in ("internals", "ase_update", "gmc_update", "cascade_obs_start"):
        assert shared["stats"][name][:2] == [1, 0], name
    # the callbacks the plan gives the helper (the Jacobian's) were loaded from its cache, the
    # others compiled here
    owners = {it.name.removesuffix(" callback"): it.owner for it in sundials.compile_plan()
              if it.name.endswith(" callback")}
    assert owners["jacobian"] == coldstart.HELPER and owners["rhs"] == coldstart.MAIN
    assert shared["callbacks"] == {name: int(owner == coldstart.HELPER) for name, owner in owners.items()}
    assert alone["callbacks"] == dict.fromkeys(owners, 0)
    # alone, everything is compiled here, once, for the plan's signature
    assert all(st == [0, 1, True] for st in alone["stats"].values()), alone["stats"]


def test_the_helper_stays_off_when_asked_or_when_the_cache_is_warm(monkeypatch):
    simulate_startup()
    items = sundials.compile_plan()
    assert not coldstart._worth_a_helper(items)  # everything is cached now
    monkeypatch.setenv(coldstart.ENV, "0")
    assert not coldstart._worth_a_helper([coldstart.Item("x", coldstart.HELPER, lambda: None, lambda: False)])
    monkeypatch.setenv(coldstart.ENV, "1")
    assert coldstart._worth_a_helper([coldstart.Item("x", coldstart.HELPER, lambda: None, lambda: False)]) \
        == TWO_CORES


def test_waiting_ends_when_the_other_process_is_gone_and_then_this_one_compiles():
    done = []
    items = [coldstart.Item("theirs", coldstart.HELPER, lambda: done.append("theirs"), lambda: False),
             coldstart.Item("mine", coldstart.MAIN, lambda: done.append("mine"), lambda: False, ("theirs",))]
    t0 = time.monotonic()
    coldstart._walk(items, coldstart.MAIN, other_alive=lambda: time.monotonic() < t0 + 0.05)
    assert done == ["mine"]  # never the other's item; and it did not wait for PATIENCE
    assert time.monotonic() - t0 < patience(5.0)


def _children(pid: int) -> list[int]:
    kids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                kids.append(int(entry))
    return kids


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _helper_of(main: subprocess.Popen) -> int:
    """The pid of the compile helper ``main`` starts (within a minute)."""
    deadline = time.monotonic() + patience(60)
    while time.monotonic() < deadline and main.poll() is None:
        kids = _children(main.pid)
        if kids:
            return kids[0]
        time.sleep(0.01)
    raise AssertionError("no helper was started")


def _gone(pid: int, seconds: float = 10.0) -> bool:
    deadline = time.monotonic() + seconds
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.02)
    return not _alive(pid)


@pytest.mark.system
@pytest.mark.skipif(not sys.platform.startswith("linux") or not TWO_CORES, reason="Linux, two cores")
def test_the_helper_dies_with_a_killed_first_run(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    code = "from batchstill.simulation.engine import simulate_startup; simulate_startup()"
    main = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        helper = _helper_of(main)
        main.send_signal(signal.SIGKILL)
        main.wait()
        assert _gone(helper)
    finally:
        if main.poll() is None:
            main.kill()
            main.wait()


@pytest.mark.system
@pytest.mark.skipif(not sys.platform.startswith("linux") or not TWO_CORES, reason="Linux, two cores")
def test_an_interrupt_while_compiling_stops_the_helper_and_exits_130(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    out = tmp_path / "out"
    main = subprocess.Popen([sys.executable, "-m", "batchstill", "run", "fig2", "--out", str(out)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        helper = _helper_of(main)
        time.sleep(0.3)  # inside the compilation
        main.send_signal(signal.SIGINT)
        _, err = main.communicate(timeout=patience(60))
        assert main.returncode == 130, err
        assert "error: interrupted" in err
        assert _gone(helper)
        assert not out.exists()  # nothing half-written
    finally:
        if main.poll() is None:
            main.kill()
            main.wait()
