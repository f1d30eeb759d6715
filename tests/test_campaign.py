"""The adversarial campaign: generated configurations, command lines, signals at random moments, concurrent runs and sweep files, each keeping the promise of docs/robustness.md."""

from __future__ import annotations

import copy
import errno
import dataclasses
import io
import json
import math
import os
import random
import re
import signal
import subprocess
import time
import tomllib
import warnings
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
import tomli_w
from support import PY, patience

from batchstill.cli import main
from batchstill.configfile import ConfigError, load_scenario, scenario_to_toml
from batchstill.io import verify_folder
from batchstill.scenarios import SCENARIOS, get_scenario

pytestmark = pytest.mark.system  # the command line, processes and signals end to end


EXIT_CODES = {0, 1, 2, 130, 143}


def shortened(sid: str):
    """Scenario ``sid`` with a 3-minute production (the mutations then run in a fraction of a
    second); a startup is left as it is."""
    s = get_scenario(sid)
    if s.kind == "startup":
        return s
    kw = dict(t_end=143.0, control_interval=0.1, assessment_start=None)
    if s.kind == "control":
        kw["schedule"] = dataclasses.replace(
            s.schedule, setpoint=tuple(p for p in s.schedule.setpoint if p[0] < 143.0),
            heat_input=tuple(p for p in s.schedule.heat_input if p[0] < 143.0),
            efficiency=tuple(p for p in s.schedule.efficiency if p[0] < 143.0),
            pressure=tuple(p for p in s.schedule.pressure if p[0] < 143.0))
    return dataclasses.replace(s, **kw)


def leaves(d, prefix=()):
    """Every (path, value) of a parsed TOML document down to scalars and arrays."""
    for k, v in d.items():
        p = prefix + (k,)
        if isinstance(v, dict):
            yield from leaves(v, p)
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, item in enumerate(v):
                yield from leaves(item, p + (i,))
        else:
            yield p, v


def get_in(d, path):
    for k in path:
        d = d[k]
    return d


def set_in(d, path, value):
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def del_in(d, path):
    for k in path[:-1]:
        d = d[k]
    del d[path[-1]]


#: Strings that reach file names, plot titles and messages.
HOSTILE_STRINGS = ["../../escape", "/tmp/abs", "a/b", "..", ".", "", " ", "$\\frac{$", "$$", "\\", "x" * 5000,
                   "é漢字🙂", "line\nbreak", "tab\tx", "nul\u0000x", "%s%n", "{0}", "<script>", "CON", "-rf"]


NUMBERS = [0, -1, 1, -1e-300, 1e-300, 1e300, -1e300, math.inf, -math.inf, math.nan, 2**63 - 1, -(2**63), 0.5, 1e-9]


def mutate(doc: dict, rng: random.Random) -> tuple[dict, tuple, str]:
    """One schema-aware mutation of ``doc``: (new document, mutated key path, operator)."""
    doc = copy.deepcopy(doc)
    paths = list(leaves(doc))
    path, value = rng.choice(paths)
    op = rng.choice(["type", "range", "range", "structure", "string", "delete", "unknown", "array"])
    if op == "type":
        new = rng.choice(["text", True, [1.0], {"a": 1}, 7, 7.5, []])
        if type(new) is type(value):
            new = "text" if not isinstance(value, str) else 3.0
        set_in(doc, path, new)
    elif op == "range":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            if isinstance(value, list) and value and isinstance(value[0], list):  # steps: a bad step
                set_in(doc, path, [[rng.choice(NUMBERS), rng.choice(NUMBERS)]])
            else:
                set_in(doc, path, rng.choice(NUMBERS))
        else:
            factor = rng.choice([0.0, -1.0, 1e6, 1e-6, 1.0 + 1e-12, 1.5, 0.5, 2.0, 10.0])
            new = value * factor if rng.random() < 0.7 else rng.choice(NUMBERS)
            if isinstance(value, int) and not isinstance(new, int) and math.isfinite(new) and abs(new) < 2**62:
                new = int(new)
            set_in(doc, path, new)
    elif op == "structure":
        depth = rng.choice([2, 5, 50])
        new = value
        for _ in range(depth):
            new = [new]
        set_in(doc, path, new)
    elif op == "string":
        set_in(doc, path, rng.choice(HOSTILE_STRINGS))
    elif op == "delete":
        del_in(doc, path)
    elif op == "unknown":
        parent = path[:-1]
        target = get_in(doc, parent) if parent else doc
        target[rng.choice(["colour", "n_traysx", "__class__", "id2"])] = 1.0
    else:  # arrays: empty, huge, wrong shape
        set_in(doc, path, rng.choice([[], [0.0] * rng.choice([3, 10_000]), [[1.0, 2.0, 3.0]], [["a", "b"]]]))
    return doc, path, op


def run_main(args, cwd: Path) -> tuple[int, str, str]:
    """``main(args)`` in-process from ``cwd`` as a user's shell would run it (warnings shown, not raised)."""
    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    os.chdir(cwd)
    try:
        with warnings.catch_warnings(), redirect_stdout(out), redirect_stderr(err):
            warnings.simplefilter("ignore")
            code = main(list(map(str, args)))
    finally:
        os.chdir(old)
    return code, out.getvalue(), err.getvalue()


def assert_promise(code: int, stderr: str, out: Path | None, root: Path, allowed_new: set[str]):
    """The README's promise for one finished command."""
    assert code in EXIT_CODES, (code, stderr)
    assert "Traceback" not in stderr, stderr
    assert "internal error" not in stderr, stderr
    if code != 0:
        assert any(ln.startswith("error:") for ln in stderr.splitlines()), stderr
    if out is not None and out.exists():
        assert verify_folder(out) == [], verify_folder(out)
    if out is not None and code == 2:
        assert not out.exists() or (out / "manifest.json").exists()  # bad input writes nothing
    new = {p.name for p in root.iterdir()} - allowed_new
    assert not new, f"written outside --out: {new}"


def conservation_ok(out: Path) -> None:
    m = json.loads((out / "metrics.json").read_text())
    if m.get("completed"):
        for r in m.get("runs", {}).values():
            assert r["conservation_total_rel_error"] < 1e-6 and r["conservation_ethanol_rel_error"] < 1e-6
        if "conservation" in m:
            assert max(m["conservation"].values()) < 1e-6


def cheap_enough(path: Path) -> bool:
    """Whether a configuration that loads is cheap enough to run in the suite (else it is only
    validated): long productions and very tall columns are legitimate but slow."""
    scn = load_scenario(path)
    if scn.column.n_trays > 40:
        return False
    if scn.kind == "startup":
        return scn.operation.production_start <= 600 and scn.output_interval >= 0.05 and scn.asymptote_horizon <= 2000
    n = (scn.t_end - scn.operation.production_start) / scn.control_interval
    return n <= 200 and scn.operation.production_start <= 600 and len(scn.controllers) <= 4


def _mutation_cases(sid: str, n: int, seed: int, tmp_path: Path, run_every: int) -> dict:
    base = tomllib.loads(scenario_to_toml(shortened(sid)))
    rng = random.Random(f"{seed}-{sid}")
    stats = {"tried": 0, "rejected": 0, "ran": 0, "validated_only": 0}
    for i in range(n):
        doc, path, op = mutate(base, rng)
        case = tmp_path / f"case{i}"
        case.mkdir()
        f = case / "m.toml"
        try:
            f.write_text(tomli_w.dumps(doc))
        except (TypeError, ValueError):  # not representable in TOML (e.g. a NUL in a key)
            continue
        stats["tried"] += 1
        key = ".".join(str(k) for k in path if not isinstance(k, int))
        try:
            load_scenario(f)
        except ConfigError as err:
            stats["rejected"] += 1
            msg = str(err)
            assert msg and "Traceback" not in msg
            # every problem names a key path (table.key) or the file's structure
            for line in msg.splitlines():
                assert re.search(r"[a-z_]+\.[a-z_\[\]0-9]+|malformed TOML|nested too deeply|scenario", line), line
            if op == "type" and path[0] != "mixture":
                leaf = path[-1] if isinstance(path[-1], str) else path[-2]
                assert leaf in msg or key.split(".")[0] in msg, (key, msg)
            code, _, err_text = run_main(["run", "--config", f, "--out", "o"], case)
            assert code == 2, (key, op, err_text)
            assert_promise(code, err_text, case / "o", case, {"m.toml"})
            continue
        except Exception as exc:  # noqa: BLE001 - anything else escaping the loader is a finding
            pytest.fail(f"{sid}: mutation {op} of {key} -> {type(exc).__name__}: {exc}")
        if i % run_every or not cheap_enough(f):
            stats["validated_only"] += 1
            continue
        code, _, err_text = run_main(["run", "--config", f, "--out", "o"], case)
        stats["ran"] += 1
        assert code in (0, 1), (key, op, err_text)
        assert_promise(code, err_text, case / "o", case, {"m.toml", "o"})
        if code == 0:
            conservation_ok(case / "o")
    return stats


@pytest.mark.parametrize("sid", list(SCENARIOS))
def test_mutated_configurations_keep_the_promise(sid, tmp_path):
    stats = _mutation_cases(sid, n=12, seed=2026, tmp_path=tmp_path, run_every=3)
    assert stats["tried"] >= 10 and stats["rejected"] >= 1


@pytest.mark.fuzz
@pytest.mark.parametrize("sid", list(SCENARIOS))
def test_mutated_configurations_keep_the_promise_long(sid, tmp_path):
    stats = _mutation_cases(sid, n=150, seed=7, tmp_path=tmp_path, run_every=2)
    print(f"\nFUZZ mutation {sid}: {stats}")


COMMANDS = ["list", "config", "vle", "fit-wilson", "run", "bogus", ""]


OPTIONS = ["--x", "--pressure", "--format", "--wilson", "--plot", "--out", "--config", "--integrator", "--rtol",
           "--atol", "--start", "--json", "--quiet", "--version", "--help", "--", "-x", "--out="]


VALUES = ["0.5", "0,0.5,1", "nan", "inf", "-1", "1e400", "", "0", "abc", "fig2", "fig8", "custom", "../escape", "..",
          "/dev/null", "/proc/1/nope", "json", "csv", "table", "toml", "chemsep", "scipy", "cvode", "1e-20", "1e-3",
          "p.png", "p.pdf", "p.svg", "p.jpg", "d.csv", "c.toml", "o", "o/sub", "a b", "$\\frac{$", "é", "-", "perry"]


def _command_line(rng: random.Random) -> list[str]:
    args = [rng.choice(COMMANDS)]
    for _ in range(rng.randint(0, 5)):
        r = rng.random()
        if r < 0.45:
            args += [rng.choice(OPTIONS), rng.choice(VALUES)]
        elif r < 0.7:
            args.append(rng.choice(OPTIONS))
        else:
            args.append(rng.choice(VALUES))
    if args[0] == "run":  # keep what runs cheap: a startup, or a short production from a file
        args = [a if a != "fig8" else "fig2" for a in args]
    return [a for a in args if a != ""] if rng.random() < 0.5 else args


def _cli_cases(n: int, seed: int, tmp_path: Path) -> int:
    rng = random.Random(seed)
    (tmp_path / "d.csv").write_text("T_C,x,y\n84,0.1,0.44\n81,0.3,0.58\n79,0.6,0.70\n")
    (tmp_path / "c.toml").write_text(scenario_to_toml(shortened("fig3")))
    fixed = {"d.csv", "c.toml"}
    for i in range(n):
        args = _command_line(rng)
        case = tmp_path / f"cli{i}"
        case.mkdir()
        for name in fixed:
            (case / name).write_bytes((tmp_path / name).read_bytes())
        t0 = time.monotonic()
        code, out, err = run_main(args, case)
        assert time.monotonic() - t0 < patience(120), args
        created = {p.name for p in case.iterdir()} - fixed
        assert code in EXIT_CODES, (args, code, err)
        assert "Traceback" not in err and "internal error" not in err, (args, err)
        if code != 0:
            assert any(ln.startswith("error:") for ln in err.splitlines()), (args, err)
        for name in created:  # whatever a command wrote is a complete output or a requested file
            p = case / name
            if p.is_dir():
                assert verify_folder(p) == [] or any(verify_folder(q) == [] for q in p.iterdir()), (args, name)
            else:
                assert name.startswith("p.") and p.suffix in (".png", ".pdf", ".svg"), (args, name)
        assert not (tmp_path.parent / "escape").exists()
    return n


def test_random_command_lines_keep_the_promise(tmp_path):
    assert _cli_cases(120, seed=11, tmp_path=tmp_path) == 120


@pytest.mark.fuzz
def test_random_command_lines_keep_the_promise_long(tmp_path):
    print(f"\nFUZZ cli: {_cli_cases(1500, seed=99, tmp_path=tmp_path)} command lines")


def _signal_case(tmp_path: Path, rng: random.Random, command: list[str], max_delay: float) -> int:
    out = tmp_path / "o"
    sig = rng.choice([signal.SIGINT, signal.SIGTERM])
    delay = rng.uniform(0.05, max_delay)
    p = subprocess.Popen([PY, "-m", "batchstill", *command, "--out", str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    time.sleep(delay)
    p.send_signal(sig)
    try:
        _, err = p.communicate(timeout=patience(60))
    except subprocess.TimeoutExpired:
        p.kill()
        pytest.fail(f"{command} did not stop within 60 s of signal {sig} at {delay:.2f} s")
    code = p.returncode
    if code < 0:  # killed by the signal during the interpreter's own start-up, before any of our code
        assert delay < 1.0 and not out.exists() and "Traceback" not in err, (code, delay, err)
        return code
    assert code in (0, 1, 128 + sig), (command, sig, delay, code, err)
    assert "Traceback" not in err, err
    if code == 128 + sig:
        assert ("error: interrupted" if sig == signal.SIGINT else "error: terminated") in err
    assert not out.exists() or verify_folder(out) == [], verify_folder(out)
    assert {q.name for q in tmp_path.iterdir()} <= {"o"}, list(tmp_path.iterdir())  # no staging, no lock
    return code


@pytest.mark.parametrize("k", range(4))
def test_a_signal_at_a_random_moment_of_a_run(tmp_path, k):
    _signal_case(tmp_path, random.Random(100 + k), ["run", "fig8"], max_delay=3.0)


def test_a_signal_at_a_random_moment_of_reproduce(tmp_path):
    # 3.8 s: inside the scenarios on every machine (a warm reproduce on two processes took
    # 10.6-21 s here, and a quiet machine is two to three times faster; 8 s drew 5.9 s)
    code = _signal_case(tmp_path, random.Random(5), ["reproduce"], max_delay=5.0)
    assert code != 0


@pytest.mark.fuzz
@pytest.mark.parametrize("k", range(30))
def test_a_signal_at_a_random_moment_long(tmp_path, k):
    rng = random.Random(1000 + k)
    cmd = rng.choice([["run", "fig8"], ["run", "fig11"], ["run", "fig2"], ["reproduce"]])
    _signal_case(tmp_path, rng, cmd, max_delay=6.0 if cmd == ["reproduce"] else 3.0)


def _concurrent_case(tmp_path: Path, rng: random.Random, n: int) -> None:
    out = tmp_path / "o"
    if rng.random() < 0.5:  # sometimes over an earlier run
        assert run_main(["run", "fig2", "--out", out], tmp_path)[0] == 0
    sids = [rng.choice(["fig2", "fig3", "fig8"]) for _ in range(n)]
    procs = []
    for sid in sids:
        procs.append(subprocess.Popen([PY, "-m", "batchstill", "run", sid, "--out", str(out)],
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        time.sleep(rng.uniform(0, 0.3))
    results = [(p.wait(timeout=patience(180)), p.stderr.read()) for p in procs]
    assert any(c == 0 for c, _ in results), results
    for c, err in results:
        assert c in (0, 2) and "Traceback" not in err, (c, err)
        if c == 2:
            assert "another batchstill run is writing into this folder" in err
    assert verify_folder(out) == []
    sid = json.loads((out / "manifest.json").read_text())["scenario"]
    assert sid in sids or sid == "fig2"
    assert {q.name for q in tmp_path.iterdir()} == {"o"}


def test_concurrent_runs_into_one_folder(tmp_path):
    _concurrent_case(tmp_path, random.Random(3), 3)


@pytest.mark.fuzz
@pytest.mark.parametrize("k", range(10))
def test_concurrent_runs_into_one_folder_long(tmp_path, k):
    _concurrent_case(tmp_path, random.Random(300 + k), 2 + k % 3)


#: A valid sweep of every distribution, an integer grid included, on a shortened base (b.toml).
SWEEP_DOC = {
    "base": "b.toml", "controllers": ["pi"], "runs": 3, "seed": 5, "chunk": 2,
    "parameters": {
        "column.murphree_efficiency": {"distribution": "uniform", "low": 0.6, "high": 0.9},
        "operation.heat_input": {"distribution": "normal", "mean": 5000.0, "std": 200.0, "low": 4500.0,
                                 "high": 5500.0},
        "column.drum_holdup": {"distribution": "lognormal", "median": 900.0, "sigma": 0.05},
        "measurement.noise.T_D": {"distribution": "grid", "values": [0.0, 0.02]},
        "measurement.noise.seed": {"distribution": "grid", "values": [1, 2]},
    },
}


def _base_paths(base_doc: dict) -> list[str]:
    """Every key path of the base scenario's TOML as a sweep names it (tables, arrays and strings
    included: a sweep must refuse what is not a number), and array elements."""
    out = []

    def walk(d, prefix):
        for k, v in d.items():
            p = f"{prefix}.{k}" if prefix else k
            out.append(p)
            if isinstance(v, dict):
                walk(v, p)
            elif isinstance(v, list):
                for i, item in enumerate(v[:2]):
                    out.append(f"{p}[{i}]")
                    if isinstance(item, list):
                        out.extend(f"{p}[{i}][{j}]" for j in range(len(item)))
    walk(base_doc, "")
    return out


def mutate_sweep(doc: dict, rng: random.Random, base_paths: list[str]) -> tuple[dict, str]:
    """One mutation of a sweep file: the generic ones of :func:`mutate`, or one of a sweep's own
    (a parameter renamed to another key path of the base, a distribution swapped, bounds
    reversed or pushed into a tail, a hostile base, a parameter table replaced)."""
    r = rng.random()
    if r < 0.35:
        new, path, op = mutate(doc, rng)
        return new, f"{op} {'.'.join(map(str, path))}"
    doc = copy.deepcopy(doc)
    params = doc["parameters"]
    name = rng.choice(list(params))
    if r < 0.6:  # a valid variation, so that accepted files run too
        what = rng.choice(["drop", "runs", "seed", "controllers", "chunk"])
        if what == "drop":
            del params[name]
        elif what == "runs":
            doc["runs"] = rng.randint(1, 4)
        elif what == "seed":
            doc["seed"] = rng.choice([0, 1, 2**63 - 1, rng.randint(0, 10**9)])
        elif what == "controllers":
            doc["controllers"] = rng.sample(["pi", "gmc_ase", "cgmc_ase", "pi_tuned"], rng.randint(1, 3))
        else:
            doc["chunk"] = rng.randint(1, 5)
        return doc, f"valid {what}"
    op = rng.choice(["rename", "rename", "swap", "bounds", "tail", "base", "empty_grid", "extra", "int_grid"])
    if op == "rename":
        params[rng.choice(base_paths + ["column.nope", "a..b", "column.trays.weir_height[0]", "schedule.setpoint[9][1]",
                                        "x" * 300, "é", "column[0]"])] = params.pop(name)
    elif op == "swap":
        spec = params[name]
        spec["distribution"] = rng.choice(["uniform", "normal", "lognormal", "grid", "beta", "", "GRID"])
    elif op == "bounds":
        spec = params[name]
        spec["low"], spec["high"] = spec.get("high", 1.0), spec.get("low", 0.0)
    elif op == "tail":
        spec = params[name]
        spec["low"] = rng.choice([1e6, -1e6, 9000.0, 0.999])
        spec.pop("high", None)
    elif op == "base":
        doc["base"] = rng.choice(["fig2", "fig99", "../../escape.toml", "/etc/passwd", ".", "", "chunks", "b.toml/x",
                                  "sweep.toml", "fig8"])
    elif op == "empty_grid":
        params[name] = {"distribution": "grid", "values": rng.choice([[], [math.nan], ["a"], [[1.0]], [True]])}
    elif op == "extra":
        params[name][rng.choice(["mean", "median", "values", "step", "Low"])] = 1.0
    else:
        params[name] = {"distribution": "grid", "values": rng.choice([[10, 20], [0, 3], [14], [2**40], [-1, 5]])}
        if rng.random() < 0.5:
            params[rng.choice(["column.n_trays", "measurement.noise.seed"])] = params.pop(name)
    return doc, f"{op} {name}"


def _sweep_cases(n: int, seed: int, tmp_path: Path, run_every: int) -> dict:
    from batchstill.sweep import SweepError, load_sweep

    base_text = scenario_to_toml(shortened("fig8"))
    base_paths = _base_paths(tomllib.loads(base_text))
    rng = random.Random(seed)
    stats = {"tried": 0, "refused": 0, "ran": 0, "validated_only": 0}
    for i in range(n):
        doc, what = mutate_sweep(SWEEP_DOC, rng, base_paths)
        case = tmp_path / f"sweep{i}"
        case.mkdir()
        (case / "b.toml").write_text(base_text)
        f = case / "sweep.toml"
        try:
            f.write_text(tomli_w.dumps(doc))
        except (TypeError, ValueError):  # not representable in TOML
            continue
        stats["tried"] += 1
        try:
            sw = load_sweep(f)
        except SweepError as err:
            stats["refused"] += 1
            lines = str(err).splitlines()
            assert lines and all(ln.startswith(f"{f}:") for ln in lines), (what, lines)  # each names the file
            code, _, err_text = run_main(["sweep", f, "--out", "o", "--workers", "1"], case)
            assert code == 2, (what, err_text)
            assert_promise(code, err_text, case / "o", case, {"b.toml", "sweep.toml"})
            assert not (case / "o").exists(), what  # refused before anything is written
            continue
        except Exception as exc:  # noqa: BLE001 - anything else escaping the loader is a finding
            pytest.fail(f"sweep mutation {what} -> {type(exc).__name__}: {exc}")
        for r in range(min(sw.runs, 50)):  # every accepted file draws within its bounds
            for prm, v in sw.draw(r).items():
                a = next(p for p in sw.parameters if p.path == prm).args
                assert a.get("low", -math.inf) <= v <= a.get("high", math.inf), (what, prm, v)
        scn_ok = True
        try:
            cheap = load_scenario(case / "b.toml") if sw.base == "b.toml" else get_scenario(sw.base)
            scn_ok = cheap.column.n_trays <= 40 and (cheap.t_end - cheap.operation.production_start) <= 10
        except (ConfigError, KeyError):
            scn_ok = False
        if i % run_every or sw.runs > 4 or not scn_ok or any(
                p.path == "column.n_trays" and max(p.args["values"]) > 40 for p in sw.parameters if p.integer):
            stats["validated_only"] += 1
            continue
        code, _, err_text = run_main(["--quiet", "sweep", f, "--out", "o", "--workers", "1"], case)
        stats["ran"] += 1
        assert code in (0, 1), (what, err_text)
        assert_promise(code, err_text, case / "o", case, {"b.toml", "sweep.toml", "o"})
        if code == 0:
            import pandas as pd

            df = pd.read_parquet(case / "o" / "runs.parquet")
            assert list(df.columns[:2]) == ["run", "controller"]
            assert len(df) == sw.runs * len(sw.controllers), what
            assert set(df.status) <= {"ok", "stopped", "failed"}
    return stats


def test_mutated_sweep_files_keep_the_promise(tmp_path):
    stats = _sweep_cases(40, seed=2026, tmp_path=tmp_path, run_every=4)
    assert stats["tried"] >= 35 and stats["refused"] >= 5 and stats["ran"] >= 1, stats


@pytest.mark.fuzz
def test_mutated_sweep_files_keep_the_promise_long(tmp_path):
    stats = _sweep_cases(400, seed=77, tmp_path=tmp_path, run_every=3)
    print(f"\nFUZZ sweep files: {stats}")


# --- the Python API's arguments ------------------------------------------------------------

#: Values that a caller may pass by mistake: other types, numbers out of range, numpy's numbers.
API_VALUES = [None, "fig8", "", 5, -1, 0, 2.5, -0.0, math.nan, math.inf, -math.inf, 10**400, True, b"x", [], [1.0],
              {}, {"a": 1}, object(), type, Path("nonexistent/deeper"), 1e-300, 1e300]


def _api_calls(tmp_path: Path):
    """(name of the argument, a call that takes its value): the public entry points' arguments."""
    from batchstill.envs import BatchDistillationEnv
    from batchstill.scenarios.runner import run_scenario
    from batchstill.simulation.integrators import Tolerances
    from batchstill.simulation.simulator import Simulator
    from batchstill.sweep import load_sweep, run_sweep
    from batchstill.thermo.mixture import ethanol_water
    from batchstill.thermo.vle import bubble_point

    scn, mix = shortened("fig8"), ethanol_water()
    sweep_file = tmp_path / "api-sweep.toml"
    sweep_file.write_text('base = "fig8"\nruns = 2\nseed = 1\ncontrollers = ["pi"]\n'
                          '[parameters."column.murphree_efficiency"]\ndistribution = "uniform"\nlow = 0.6\nhigh = 0.9\n')

    def stepped(**kw):
        sim = Simulator(scn)
        sim.reset()
        sim.step(**{"reflux": 50.0, **kw})

    def reset_env(seed):
        BatchDistillationEnv(scn).reset(seed=seed)

    return [
        ("scenario", lambda v: Simulator(v)),
        ("tolerances", lambda v: Simulator(scn, tolerances=v)),
        ("integrator", lambda v: Simulator(scn, integrator=v)),
        ("reflux", lambda v: stepped(reflux=v)),
        ("dt", lambda v: stepped(dt=v)),
        ("estimate", lambda v: stepped(estimate=v)),
        ("seed", lambda v: Simulator(scn).reset(seed=v)),
        ("scenario", lambda v: BatchDistillationEnv(v)),
        ("action", lambda v: BatchDistillationEnv(scn, action=v)),
        ("seed", reset_env),
        ("scenario", lambda v: run_scenario(v)),
        ("tolerances", lambda v: run_scenario(scn, tolerances=v)),
        ("figures", lambda v: run_scenario(scn, figures=v)),
        ("x", lambda v: bubble_point(mix, v, 101325.0)),
        ("P", lambda v: bubble_point(mix, 0.3, v)),
        ("rtol", lambda v: Tolerances(rtol=v)),
        ("out_dir", lambda v: run_sweep(load_sweep(sweep_file), v)),
        ("workers", lambda v: run_sweep(load_sweep(sweep_file), tmp_path / "api-out", workers=v)),
        ("scheduler", lambda v: run_sweep(load_sweep(sweep_file), tmp_path / "api-out", scheduler=v)),
    ]


def _api_cases(n: int, seed: int, tmp_path: Path) -> dict:
    """Each case: one public call, one argument given a value of :data:`API_VALUES`.  The call
    works, or raises ``TypeError``/``ValueError`` whose message names the argument; never
    another exception from batchstill's insides, a warning on stderr, or a file outside
    ``tmp_path``."""
    rng = random.Random(seed)
    calls = _api_calls(tmp_path)
    seen = {"worked": 0, "refused": 0}
    here, before = os.getcwd(), sorted(os.listdir())
    work = tmp_path / "cwd"  # where a relative path among the values lands
    work.mkdir()
    os.chdir(work)
    try:
        for _ in range(n):
            name, call = rng.choice(calls)
            value = rng.choice(API_VALUES)
            err = io.StringIO()
            with redirect_stderr(err), warnings.catch_warnings():
                warnings.simplefilter("error")
                try:
                    call(value)
                    seen["worked"] += 1
                except (TypeError, ValueError) as e:
                    assert name in str(e), (name, value, e)
                    seen["refused"] += 1
            assert "Traceback" not in err.getvalue(), (name, value, err.getvalue())
    finally:
        os.chdir(here)
    assert sorted(os.listdir(here)) == before  # nothing written where the suite runs
    return seen


def test_the_apis_arguments_keep_the_promise(tmp_path):
    seen = _api_cases(80, seed=3, tmp_path=tmp_path)
    assert seen["refused"] > 0 and seen["worked"] > 0


@pytest.mark.fuzz
def test_the_apis_arguments_keep_the_promise_long(tmp_path):
    seen = _api_cases(1000, seed=30, tmp_path=tmp_path)
    print(f"API arguments: {seen}")


# --- output folders on the file system -------------------------------------------------------

def _snapshot(root: Path) -> dict:
    """Every entry below ``root``: a file's bytes, a link's target, a folder's mark."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        out[rel] = ("link", os.readlink(p)) if p.is_symlink() else ("dir",) if p.is_dir() else ("file", p.read_bytes())
    return out


def _a_name(rng: random.Random) -> str:
    """A folder name: short or near the 255-byte limit (or past it), ASCII or multibyte, odd
    characters."""
    alphabet = ["a", "Z", "0", "_", "-", ".", " ", "é", "日", "~", "[", "]", "*", "?", "$", "'"]
    length = rng.choice([1, 5, 20, 120, 200, 226, 240, 250, 255, 256, 300])
    name = ""
    while len(os.fsencode(name + "x")) <= length:
        name += rng.choice(alphabet)
    return name if name.strip(". ") else "n" + name


def _a_target(case: Path, rng: random.Random) -> tuple[Path, bool]:
    """An ``--out`` in ``case`` and whether it holds something of the user's (an earlier run to
    which files were added or edited, a folder of other files, a file on the way, links)."""
    name = _a_name(rng)
    kind = rng.choice(["new", "nested", "earlier", "earlier+file", "earlier+edit", "foreign", "file", "under-file",
                       "link", "dangling-link", "link-to-file", "link-loop"])
    out = case / name
    if len(os.fsencode(name)) > 255:  # nothing can be set up under a name no file system takes
        return out, False
    try:
        if kind == "nested":
            out = case / _a_name(rng) / name
        elif kind.startswith("earlier") or kind == "link":
            target = case / "earlier" if kind == "link" else out
            code, _, err = run_main(["--quiet", "run", "fig2", "--out", target], case)
            assert code == 0, err
            if kind == "earlier+file":
                (out / "thesis.tex").write_text("mine")
            elif kind == "earlier+edit":
                (out / "metrics.json").write_text("{}")
            elif kind == "link":
                out.symlink_to(target, target_is_directory=True)
        elif kind == "foreign":
            out.mkdir()
            (out / "notes.txt").write_text("mine")
        elif kind == "file":
            out.write_text("a file")
        elif kind == "under-file":
            (case / "f").write_text("a file")
            out = case / "f" / name
        elif kind == "dangling-link":
            out.symlink_to(case / "elsewhere")
        elif kind == "link-to-file":
            (case / "f").write_text("a file")
            out.symlink_to(case / "f")
        elif kind == "link-loop":
            out.symlink_to(out)
    except OSError as err:  # a name the file system takes for the run only: no setting up
        assert err.errno == errno.ENAMETOOLONG, err
        return out, False
    return out, kind not in ("new", "nested")


def _folder_cases(n: int, seed: int, tmp_path: Path) -> dict:
    """``run fig2 --out`` at a generated location.  The promise: exit 0 with the folder
    complete (its manifest verifies), or exit 2 with one ``error:`` line naming ``--out``; never
    another status or a traceback; nothing of the user's changed or lost, nothing written
    outside the folder (and the hidden siblings, which are gone afterwards)."""
    rng = random.Random(seed)
    seen = {"written": 0, "refused": 0}
    for i in range(n):
        case = tmp_path / f"fs{i}"
        case.mkdir()
        out, users = _a_target(case, rng)
        before = _snapshot(case)
        code, _, err = run_main(["--quiet", "run", "fig2", "--out", out], case)
        assert code in (0, 2) and "Traceback" not in err and "internal error" not in err, (out, code, err)
        after = _snapshot(case)
        if code == 2:
            assert err.startswith("error: --out ") and err.count("\n") == 1, (out, err)
            assert after == before, out
            seen["refused"] += 1
            continue
        written = Path(os.path.realpath(out))
        assert verify_folder(written) == [], (out, verify_folder(written))
        mine = {k: v for k, v in before.items() if not (case / k).resolve().is_relative_to(written)
                or (case / k).is_symlink()}
        assert all(after.get(k) == v for k, v in mine.items()), out  # the user's entries are as they were
        hidden = [k for k in after if ".batchstill-" in k]
        assert not hidden, (out, hidden)
        seen["written"] += 1
        if users:
            assert not any(k.endswith(("thesis.tex", "notes.txt")) for k in before if k not in after), out
    return seen


def test_output_folders_on_the_file_system_keep_the_promise(tmp_path):
    seen = _folder_cases(30, seed=5, tmp_path=tmp_path)
    assert seen["written"] > 0 and seen["refused"] > 0


@pytest.mark.fuzz
def test_output_folders_on_the_file_system_keep_the_promise_long(tmp_path):
    print(f"output folders: {_folder_cases(1000, seed=50, tmp_path=tmp_path)}")


# --- a full disk and a read-only file system ---------------------------------------------------

@contextmanager
def _mounted(where: Path, size_k: int):
    """A tmpfs of ``size_k`` KiB at ``where`` (root only; skipped where mounting is not allowed)."""
    where.mkdir()
    try:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_k}k", "tmpfs", str(where)], capture_output=True,
                           text=True)
    except FileNotFoundError:
        pytest.skip("no mount command here: the full-disk family needs one, and root")
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip() or r.returncode}): the full-disk family needs root")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def _full_disk_cases(n: int, seed: int, tmp_path: Path) -> dict:
    """``run`` into a tmpfs of a random size, sometimes over an earlier run, sometimes remounted
    read-only first.  The promise: exit 0 with the folder complete; or exit 1 with one line
    ``error: cannot write PATH (--out): reason`` naming no hidden file (2 for a read-only
    location, found before computing); the earlier run as it was, no hidden sibling left."""
    rng = random.Random(seed)
    seen = {"written": 0, "full": 0, "read-only": 0}
    for i in range(n):
        sid = rng.choice(["fig2", "fig3", "fig8"])
        with _mounted(tmp_path / f"disk{i}", rng.choice([64, 200, 400, 800, 1600, 4000])) as disk:
            out = disk / "o"
            earlier = rng.random() < 0.5 and run_main(["--quiet", "run", "fig2", "--out", out], tmp_path)[0] == 0
            before = _snapshot(disk)
            read_only = rng.random() < 0.2
            if read_only:
                subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
            code, _, err = run_main(["--quiet", "run", sid, "--out", out], tmp_path)
            after = _snapshot(disk)
            assert "Traceback" not in err and "internal error" not in err and ".batchstill-" not in err, err
            if code == 0:
                assert verify_folder(out) == [] and not any(".batchstill-" in k for k in after), (sid, err)
                seen["written"] += 1
            elif read_only:
                assert code == 2 and err.startswith("error: --out ") and "read-only file system" in err, err
                assert after == before
                seen["read-only"] += 1
            else:
                assert code == 1 and err.count("\n") == 1, err
                assert re.match(rf"error: cannot write {re.escape(str(out))}(/\S+)? \(--out\): No space left on device$",
                                err.strip()), err
                assert after == before, (sid, earlier)  # the earlier run, or nothing, as it was
                seen["full"] += 1
    return seen


def test_a_full_disk_and_a_read_only_file_system_keep_the_promise(tmp_path):
    seen = _full_disk_cases(8, seed=2, tmp_path=tmp_path)
    assert seen["full"] > 0


@pytest.mark.fuzz
def test_a_full_disk_and_a_read_only_file_system_keep_the_promise_long(tmp_path):
    print(f"full disk: {_full_disk_cases(120, seed=20, tmp_path=tmp_path)}")
