"""Sweeps (batchstill.sweep): spec, runs, storage and resume, local and Dask execution, summary and figures."""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from support import PY, patience

from batchstill.cli import main
from batchstill.io import verify_folder
from batchstill.sweep import SweepError, load_sweep, run_sweep
from batchstill.sweep.spec import Parameter

BIN = Path(sys.executable).parent


SWEEP = """
base = "fig8"
controllers = ["cgmc_ase", "pi"]
runs = {runs}
seed = 11
chunk = {chunk}

[parameters."column.murphree_efficiency"]
distribution = "uniform"
low = 0.6
high = 0.9

[parameters."operation.heat_input"]
distribution = "normal"
mean = 5000.0
std = 200.0
low = 4500.0
high = 5500.0

[parameters."measurement.noise.T_D"]
distribution = "grid"
values = [0.0, 0.02]
"""


def spec(tmp_path, runs=16, chunk=2, text=SWEEP) -> Path:
    f = tmp_path / "sweep.toml"
    f.write_text(text.format(runs=runs, chunk=chunk))
    return f


def results(d: Path) -> pd.DataFrame:
    return pd.read_parquet(d / "runs.parquet").drop(columns="wall_s")


@pytest.fixture(scope="session")
def reference(shared_path):
    """The uninterrupted sweep that resumed, extended and clustered sweeps must equal: run once
    for the whole test session, whatever the number of test processes."""
    def sweep(d):
        assert main(["sweep", str(spec(d)), "--out", str(d / "o"), "--workers", "2"]) == 0

    return results(shared_path("sweep-reference", sweep) / "o")


@pytest.mark.system
def test_a_local_sweep_writes_one_row_per_run_and_controller(reference, tmp_path):
    df = reference
    assert len(df) == 32 and list(df.columns[:2]) == ["run", "controller"]
    assert all(tuple(g) == ("cgmc_ase", "pi") for _, g in df.groupby("run").controller)
    assert (df.status == "ok").all() and df.error.eq("").all()
    assert df["column.murphree_efficiency"].between(0.6, 0.9).all()
    assert df["operation.heat_input"].between(4500, 5500).all()
    assert set(df["measurement.noise.T_D"]) == {0.0, 0.02}
    assert (df.conservation_ethanol_rel_error < 1e-8).all()
    # a run is reproducible from (seed, run) alone: run 5 again, alone
    sw = load_sweep(spec(tmp_path))
    from batchstill.sweep import run_one

    rows = pd.DataFrame(run_one(sw.as_dict(), sw.base_toml, 5)).drop(columns="wall_s")
    mine = df[df.run == 5].reset_index(drop=True)
    for c in ("ise", "iae", "column.murphree_efficiency", "distillate_on_spec_mol"):
        assert np.array_equal(rows[c].to_numpy(), mine[c].to_numpy()), c


@pytest.mark.system
def test_a_numpy_integer_sets_the_workers(reference, tmp_path):
    # what np.arange or a count read from an array gives is an integer
    run_sweep(load_sweep(spec(tmp_path, runs=2)), tmp_path / "o", workers=np.int64(1))
    mine = results(tmp_path / "o")
    theirs = reference[reference.run < 2].reset_index(drop=True)
    pd.testing.assert_frame_equal(mine, theirs)


@pytest.mark.system
def test_spawned_workers_give_the_forked_workers_results(reference, tmp_path):
    # with another thread running, the local workers are spawned, not forked (and the figures
    # drawn in this process): the same rows either way
    import threading

    from batchstill.parallel import pool_context as _pool_context

    stop = threading.Event()
    t = threading.Thread(target=stop.wait, daemon=True)
    t.start()
    try:
        assert _pool_context().get_start_method() == "spawn"
        assert main(["sweep", str(spec(tmp_path)), "--out", str(tmp_path / "o"), "--workers", "2"]) == 0
    finally:
        stop.set()
        t.join()
    if sys.platform.startswith("linux"):
        assert _pool_context().get_start_method() == "fork"
    pd.testing.assert_frame_equal(results(tmp_path / "o"), reference)
    assert (tmp_path / "o" / "distributions.png").stat().st_size > 10_000


@pytest.mark.system
def test_the_summary_and_the_figures(reference, tmp_path):
    import json

    d = tmp_path / "o"
    assert main(["sweep", str(spec(tmp_path, runs=6)), "--out", str(d), "--workers", "1"]) == 0
    s = json.loads((d / "summary.json").read_text())
    st = s["metrics"]["ise"]["pi"]
    assert st["n"] == 6 and st["q05"] <= st["median"] <= st["q95"]
    assert 0.0 <= s["beats"]["ise"]["cgmc_ase over pi"] <= 1.0
    assert abs(s["beats"]["ise"]["cgmc_ase over pi"] + s["beats"]["ise"]["pi over cgmc_ase"] - 1.0) < 1e-12
    for name in ("distributions.png", "vs_column.murphree_efficiency.png", "vs_operation.heat_input.png"):
        assert (d / name).stat().st_size > 1000
    assert verify_folder(d) == []
    # the first 6 runs equal the 16-run sweep's first 6 (each run depends only on (seed, run))
    pd.testing.assert_frame_equal(results(d), reference[reference.run < 6].reset_index(drop=True))


def test_the_figures_show_every_metric_and_say_when_one_has_no_value(reference, tmp_path):
    from batchstill.plots import plt
    from batchstill.sweep import METRICS, sweep_figure

    sw = load_sweep(spec(tmp_path))
    df = reference.assign(wall_s=0.0)
    df.loc[df.controller == "pi", "x_D_end"] = np.nan  # one controller without a value: its box is empty
    df["distillate_purity"] = np.nan  # no controller with a value: the panel says so
    for path in (None, "column.murphree_efficiency", "measurement.noise.T_D"):
        fig = sweep_figure(df, sw, path)
        try:
            panels = [ax for ax in fig.axes if ax.get_title()]
            assert [ax.get_title() for ax in panels] == list(METRICS)
            blank = {ax.get_title() for ax in panels if any(t.get_text() == "no finite value" for t in ax.texts)}
            assert blank == {"distillate_purity"}
            drawn = {ax.get_title(): ax for ax in panels}
            if path is None:  # one box per controller, labelled
                assert [t.get_text() for t in drawn["ise"].get_xticklabels()] == list(sw.controllers)
            else:  # a point per (run, controller) whose status is ok
                pts = sum(len(line.get_xdata()) for line in drawn["ise"].get_lines())
                assert pts == int((df.status == "ok").sum())
                assert drawn["ise"].get_xlabel() == path
            if (df.loc[df.status == "ok", "ise"] > 0).all():
                assert drawn["ise"].get_yscale() == "log"
            if df["controller_fallbacks"].nunique() == 1:  # a count: whole ticks, even when every run has the same
                fig.canvas.draw()
                ticks = drawn["controller_fallbacks"].get_yticks()
                assert len(ticks) >= 2 and np.all(ticks == np.round(ticks)), ticks
        finally:
            plt.close(fig)


def _sweep_until(f: Path, d: Path, workers: int, *, chunks: int, poll: float = 0.1, **popen) -> subprocess.Popen:
    """``batchstill sweep f --out d --workers N`` started in a new process, returned once it has
    written ``chunks`` chunk files (or after 120 s)."""
    popen = popen or dict(stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    p = subprocess.Popen([PY, "-m", "batchstill", "sweep", str(f), "--out", str(d), "--workers", str(workers)],
                         **popen)
    deadline = time.time() + patience(120)
    while time.time() < deadline and len(list((d / "chunks").glob("*.parquet"))) < chunks:
        time.sleep(poll)
    return p


@pytest.mark.system
def test_killed_half_way_the_same_command_finishes_with_the_same_results(reference, tmp_path):
    f = spec(tmp_path)
    d = tmp_path / "o"
    p = _sweep_until(f, d, 2, chunks=2, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                     start_new_session=True)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait(timeout=patience(30))
    kept = len(list((d / "chunks").glob("*.parquet")))
    assert 2 <= kept < 8 and not (d / "runs.parquet").exists()
    assert main(["sweep", str(f), "--out", str(d), "--workers", "2"]) == 0
    pd.testing.assert_frame_equal(results(d), reference)


@pytest.mark.system
def test_a_chunk_file_cut_short_by_a_kill_is_removed_and_recomputed(reference, tmp_path):
    # the local workers write their own chunk files (atomically: a temporary file, then a
    # rename); a process killed between the two leaves the temporary file, which the next run
    # removes, and a chunk file that is not parquet is recomputed
    f = spec(tmp_path)
    d = tmp_path / "o"
    assert main(["sweep", str(f), "--out", str(d), "--workers", "2"]) == 0
    chunks = sorted((d / "chunks").glob("chunk-*.parquet"))
    stray = d / "chunks" / f".{chunks[0].name}.x1y2.tmp"
    stray.write_bytes(chunks[0].read_bytes()[:100])
    chunks[1].write_bytes(b"PAR1 not really")
    (d / "runs.parquet").unlink()
    assert main(["sweep", str(f), "--out", str(d), "--workers", "2"]) == 0
    assert not stray.exists() and not list((d / "chunks").glob(".*"))
    pd.testing.assert_frame_equal(results(d), reference)


def _other_schema(f: Path) -> None:
    pd.read_parquet(f).drop(columns=["run", "controller"]).to_parquet(f)


def _nan_run(f: Path) -> None:
    df = pd.read_parquet(f)
    df["run"] = np.nan
    df.to_parquet(f)


def _edited_value(f: Path) -> None:  # as a user would edit it: read, change, write back
    df = pd.read_parquet(f)
    df.loc[0, "ise"] *= 0.5
    df.to_parquet(f, index=False)


def _edited_keeping_the_checksum(f: Path) -> None:  # the recorded checksum copied into the edited table
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(f)
    df = table.to_pandas()
    df.loc[0, "ise"] *= 0.5
    pq.write_table(pa.Table.from_pandas(df, preserve_index=False).replace_schema_metadata(table.schema.metadata), f)


@pytest.mark.system
@pytest.mark.parametrize("damage, why", [
    (_other_schema, "its columns are not this sweep's"),
    (_nan_run, "its values differ from the checksum it was written with"),
    (_edited_value, "its values differ from the checksum it was written with"),
    (_edited_keeping_the_checksum, "its values differ from the checksum it was written with"),
])
def test_a_chunk_that_is_not_the_sweeps_own_is_recomputed_with_a_warning(reference, tmp_path, capsys, damage, why):
    f = spec(tmp_path, runs=4)
    d = tmp_path / "o"
    assert main(["--quiet", "sweep", str(f), "--out", str(d), "--workers", "1"]) == 0
    chunk = sorted((d / "chunks").glob("chunk-*.parquet"))[1]
    damage(chunk)
    capsys.readouterr()
    assert main(["--quiet", "sweep", str(f), "--out", str(d), "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert f"warning: {chunk}: {why}; removed, its runs are computed again" in err and "Traceback" not in err
    pd.testing.assert_frame_equal(results(d), reference[reference.run < 4].reset_index(drop=True))
    assert verify_folder(d) == []


@contextmanager
def counting_runs():
    """The runs a serial sweep computes in this process, in order (run_one counted)."""
    import batchstill.sweep.run as S

    computed: list[int] = []
    real = S.run_one

    def counting(sd, bt, run):
        computed.append(run)
        return real(sd, bt, run)

    S.run_one = counting
    try:
        yield computed
    finally:
        S.run_one = real


@pytest.mark.system
def test_a_resume_keeps_the_finished_runs_whatever_chunks_made_them(reference, tmp_path):
    """Interrupted with chunks of one run on two local workers, resumed with chunks of three on
    one (as a cluster's or another machine's chunks differ): only the missing runs are
    computed, and the results are the reference's.  A file of the older naming (chunk index
    first) is read too, and a file whose rows are not its runs is recomputed."""
    d = tmp_path / "o"
    assert main(["--quiet", "sweep", str(spec(tmp_path, chunk=1)), "--out", str(d), "--workers", "2"]) == 0
    chunks = sorted((d / "chunks").glob("chunk-*.parquet"))
    assert [c.name for c in chunks[:2]] == ["chunk-0000000-0000000.parquet", "chunk-0000001-0000001.parquet"]
    for c in chunks[5:]:  # runs 5..15 "not finished"
        c.unlink()
    chunks[0].rename(d / "chunks" / "chunk-00000-0-0.parquet")  # the older naming
    chunks[1].rename(d / "chunks" / "chunk-0000001-0000002.parquet")  # claims run 2, holds run 1 only
    (d / "runs.parquet").unlink()
    with counting_runs() as computed:
        assert main(["--quiet", "sweep", str(spec(tmp_path, chunk=3)), "--out", str(d), "--workers", "1"]) == 0
    assert sorted(computed) == [1, *range(5, 16)]
    pd.testing.assert_frame_equal(results(d), reference)


@pytest.mark.system
def test_a_larger_runs_extends_a_finished_sweep_and_a_smaller_keeps_the_first(reference, tmp_path):
    d = tmp_path / "o"
    assert main(["--quiet", "sweep", str(spec(tmp_path, runs=6)), "--out", str(d), "--workers", "1"]) == 0
    pd.testing.assert_frame_equal(results(d), reference[reference.run < 6].reset_index(drop=True))
    with counting_runs() as computed:
        assert main(["--quiet", "sweep", str(spec(tmp_path, runs=16)), "--out", str(d), "--workers", "1"]) == 0
        assert sorted(computed) == list(range(6, 16))
        pd.testing.assert_frame_equal(results(d), reference)
        assert main(["--quiet", "sweep", str(spec(tmp_path, runs=3)), "--out", str(d), "--workers", "1"]) == 0
        assert sorted(computed) == list(range(6, 16))  # nothing more computed
    pd.testing.assert_frame_equal(results(d), reference[reference.run < 3].reset_index(drop=True))
    assert json.loads((d / "sweep.json").read_text())["runs"] == 3


@pytest.mark.system
def test_the_bench_sweep_figures_and_their_ceiling():
    # the speed-up cannot exceed the ceiling (the serial time over the parallel sweep's CPU
    # time per core) when every core has a worker, and the ceiling counts the workers' CPU
    # time: without it, it would be many times the number of workers (a loose bound: the
    # other test processes may slow the serial sweeps down, never the CPU time counted)
    from batchstill.bench import _cpu_s, sweep_figures

    workers = os.cpu_count() or 1
    r = sweep_figures(runs=4, workers=workers, repeat=1)
    assert r["sweep_workers"] == workers and r["sweep_runs_per_s"] > 0
    assert 0 < r["sweep_parallel_speedup"] <= 1.05 * r["sweep_parallel_ceiling"]
    assert r["sweep_parallel_ceiling"] < 4 * workers
    # the CPU time counted includes a finished child's
    before = _cpu_s()
    subprocess.run([PY, "-c", "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.5: pass"],
                   check=True)
    assert _cpu_s() - before >= 0.45


_DYING = """
import os, signal, sys
from pathlib import Path
import batchstill.sweep.run as S
from batchstill.cli import main
marker, always = Path(sys.argv[1]), sys.argv[2] == "always"
run_one = S.run_one
def dying(sd, bt, run):  # run 5 kills its worker: once, or every time
    if run == 5 and (always or not marker.exists()):
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return run_one(sd, bt, run)
S.run_one = dying
sys.exit(main(sys.argv[3:]))
"""


@pytest.mark.system
def test_a_local_worker_that_dies_loses_only_its_chunks(reference, tmp_path):
    # the pool breaks with its worker: the unfinished chunks go to a new pool, with a warning
    d = tmp_path / "o"
    p = subprocess.run([PY, "-c", _DYING, str(tmp_path / "died"), "once", "sweep", str(spec(tmp_path)),
                        "--out", str(d), "--workers", "2"], capture_output=True, text=True, timeout=patience(300),
                       check=False)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "died").exists()
    assert "warning: a local worker died (killed by SIGKILL); its unfinished chunks are run again (1 of 3" in p.stderr
    assert not list((d / "chunks").glob(".*"))
    pd.testing.assert_frame_equal(results(d), reference)


@pytest.mark.system
def test_a_chunk_that_always_kills_its_worker_stops_the_sweep_with_the_rest_kept(tmp_path):
    d = tmp_path / "o"
    p = subprocess.run([PY, "-c", _DYING, str(tmp_path / "died"), "always", "sweep", str(spec(tmp_path)),
                        "--out", str(d), "--workers", "2"], capture_output=True, text=True, timeout=patience(300),
                       check=False)
    assert p.returncode == 1, p.stderr
    assert "error: a local worker died 4 times (killed by SIGKILL); the sweep stops" in p.stderr
    assert p.stderr.count("warning: a local worker died") == 3
    assert not (d / "runs.parquet").exists() and not list((d / "chunks").glob(".*"))
    kept = sorted(f.name for f in (d / "chunks").glob("*.parquet"))
    assert "chunk-0000004-0000005.parquet" not in kept and len(kept) >= 1


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, IndexError):
        return False


@pytest.mark.system
def test_a_local_pool_never_starts_more_processes_than_chunks(tmp_path, in_new_process):
    # a forked pool starts all its processes at once: 64 asked for, 2 chunks, 2 processes
    f = spec(tmp_path, runs=4, chunk=2)
    out = json.loads(in_new_process("""
        import json, sys, concurrent.futures as cf
        sizes = []
        class Counted(cf.ProcessPoolExecutor):
            def __init__(self, max_workers=None, **kw):
                sizes.append(max_workers)
                super().__init__(max_workers=max_workers, **kw)
        cf.ProcessPoolExecutor = Counted
        from batchstill.sweep import load_sweep, run_sweep
        run_sweep(load_sweep(sys.argv[1]), sys.argv[2], workers=64)
        print(json.dumps(sizes))
    """, f, tmp_path / "o"))
    assert out[0] == 2  # the runs' pool; then the figures' (at most one process a figure)
    assert all(n <= 4 for n in out[1:]), out
    df = results(tmp_path / "o")
    assert len(df) == 8 and (df.status == "ok").all()


@pytest.mark.system
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_command_killed_alone_leaves_no_worker_behind_and_its_folder_free(reference, tmp_path):
    # SIGKILL to the command only (not its process group): its workers must not live on waiting
    # for work, nor keep the folder's lock
    f = spec(tmp_path)
    d = tmp_path / "o"
    p = _sweep_until(f, d, 2, chunks=1, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers = [int(w) for w in subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True,
                                              text=True).stdout.split()]
    p.kill()
    p.wait(timeout=patience(30))
    assert workers
    deadline = time.time() + patience(15)
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers)
    assert main(["sweep", str(f), "--out", str(d), "--workers", "2"]) == 0
    pd.testing.assert_frame_equal(results(d), reference)


@pytest.mark.system
def test_an_interrupted_sweep_exits_130_and_resumes(reference, tmp_path):
    f = spec(tmp_path)
    d = tmp_path / "o"
    p = _sweep_until(f, d, 2, chunks=1)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=patience(60))
    assert p.returncode in (0, 130) and "Traceback" not in err, err
    assert main(["sweep", str(f), "--out", str(d), "--workers", "1"]) == 0
    pd.testing.assert_frame_equal(results(d), reference)


def _interrupted_and_resumed(reference, tmp_path, rng) -> tuple:
    """A sweep on 1 or 2 local workers stopped by SIGINT, SIGTERM or SIGKILL (to its process
    group) at a random moment, then the same file resumed on 1 or 2 workers (another chunk plan
    too): the exit status means what the README says, and the results are the reference's."""
    f = spec(tmp_path)
    d = tmp_path / "o"
    workers, again = rng.choice([1, 2]), rng.choice([1, 2])
    sig = rng.choice([signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
    delay = rng.uniform(0.3, 4.0)
    p = subprocess.Popen([PY, "-m", "batchstill", "sweep", str(f), "--out", str(d), "--workers", str(workers)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    time.sleep(delay)
    os.killpg(p.pid, sig)
    _, err = p.communicate(timeout=patience(60))
    code = p.returncode
    assert "Traceback" not in err and "internal error" not in err, err
    if sig == signal.SIGKILL:
        assert code in (0, -9), (code, err)
    else:
        assert code in (0, 128 + sig, -sig), (code, err)  # -sig: before the handlers were installed
        if code == 128 + sig:
            assert ("error: interrupted" if sig == signal.SIGINT else "error: terminated") in err
    if (d / "runs.parquet").exists():  # stopped after the table was written (figures, manifest): it is whole
        pd.testing.assert_frame_equal(results(d), reference)
    assert not list(d.glob("chunks/.*")) or sig == signal.SIGKILL  # a kill may leave a temporary file
    assert main(["--quiet", "sweep", str(f), "--out", str(d), "--workers", str(again)]) == 0
    pd.testing.assert_frame_equal(results(d), reference)
    assert verify_folder(d) == [] and not list(d.glob("chunks/.*"))
    return workers, again, sig, round(delay, 2), code


@pytest.mark.system
@pytest.mark.parametrize("k", range(2))
def test_a_sweep_stopped_at_a_random_moment_resumes_to_the_same_results(reference, tmp_path, k):
    import random

    _interrupted_and_resumed(reference, tmp_path, random.Random(40 + k))


@pytest.mark.fuzz
@pytest.mark.parametrize("k", range(12))
def test_a_sweep_stopped_at_a_random_moment_resumes_to_the_same_results_long(reference, tmp_path, k):
    import random

    print(_interrupted_and_resumed(reference, tmp_path, random.Random(400 + k)))


@pytest.mark.system
@pytest.mark.parametrize("runs_done", [1, 3])
def test_an_interrupt_inside_a_serial_run_is_not_recorded_as_a_failed_run(reference, tmp_path, runs_done):
    # with --workers 1 the runs execute in the signalled process itself: a Ctrl-C that lands
    # inside compiled code surfaces as a SystemError caused by the KeyboardInterrupt; it must
    # stop the sweep, never become a "failed" row that a resume would keep
    f = spec(tmp_path, chunk=1)
    d = tmp_path / "o"
    p = _sweep_until(f, d, 1, chunks=runs_done, poll=0.005)
    time.sleep(0.03 * runs_done)  # inside the next run's production loop
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=patience(60))
    assert p.returncode in (0, 130) and "Traceback" not in err, err
    kept = [pd.read_parquet(c) for c in sorted((d / "chunks").glob("*.parquet"))]
    assert kept and all((c.status == "ok").all() for c in kept), [c.error.tolist() for c in kept]
    assert main(["sweep", str(f), "--out", str(d), "--workers", "1"]) == 0
    pd.testing.assert_frame_equal(results(d), reference)


def test_an_interrupt_is_found_behind_the_error_compiled_code_raises():
    from batchstill.interrupts import interrupt_in

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ki:
            raise SystemError("returned a result with an exception set") from ki
    except SystemError as err:
        assert isinstance(interrupt_in(err), KeyboardInterrupt)
    assert interrupt_in(ValueError("a real failure")) is None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _scheduler() -> tuple[str, subprocess.Popen]:
    port = _free_port()
    p = subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                          "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True)
    time.sleep(2.0)
    return f"tcp://127.0.0.1:{port}", p


def _worker(addr: str, threads: int = 1, **env) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / "dask"), "worker", addr, "--nworkers", "1", "--nthreads", str(threads),
                             "--no-dashboard", "--no-nanny"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True, env={**os.environ, **env})


def _wait_for_workers(addr: str, n: int) -> None:
    from distributed import Client

    with Client(addr, timeout="30s") as c:
        c.wait_for_workers(n, timeout=patience(60))


def _stop(procs) -> None:
    for p in procs:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait(timeout=patience(30))


@pytest.fixture
def cluster():
    addr, scheduler = _scheduler()
    procs = [scheduler, _worker(addr), _worker(addr)]
    _wait_for_workers(addr, 2)
    yield addr, procs
    _stop(procs)


@pytest.mark.system
def test_the_same_sweep_on_a_dask_cluster_gives_the_same_results(reference, cluster, tmp_path):
    addr, _ = cluster
    d = tmp_path / "o"
    assert main(["sweep", str(spec(tmp_path)), "--out", str(d), "--scheduler", addr]) == 0
    pd.testing.assert_frame_equal(results(d), reference)


def _other_install(tmp_path) -> Path:
    """A copy of batchstill's package with one module edited: another install's code."""
    import shutil

    import batchstill

    root = tmp_path / "other"
    shutil.copytree(Path(batchstill.__file__).parent, root / "batchstill",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    with open(root / "batchstill" / "thermo" / "vle.py", "a") as fh:
        fh.write("\n# an edit of the model on one machine\n")
    return root


@pytest.mark.system
def test_dask_workers_with_other_code_are_refused_before_any_run(tmp_path, capsys):
    import warnings

    from distributed import Client

    from batchstill.sweep import NoWorkersYet, SchedulerRefused, ThreadedWorkers, check_workers

    addr, scheduler = _scheduler()
    procs = [scheduler]
    try:
        with Client(addr, timeout="30s") as c, warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            check_workers(c, addr)  # no worker yet: the sweep would wait, and says so
        assert [w.category for w in seen] == [NoWorkersYet] and "dask worker " + addr in str(seen[0].message)
        procs += [_worker(addr, threads=2), _worker(addr, PYTHONPATH=str(_other_install(tmp_path)))]
        _wait_for_workers(addr, 2)
        with Client(addr, timeout="30s") as c, pytest.warns(ThreadedWorkers, match=r"1 of .* 2 threads"), \
                pytest.raises(ValueError, match="1 of 2 workers run other code"):
            check_workers(c, addr)
        d = tmp_path / "o"
        assert main(["sweep", str(spec(tmp_path)), "--out", str(d), "--scheduler", addr]) == 2
        err = capsys.readouterr().err
        assert "1 of 2 workers run other code" in err and "code " in err and err.count("error:") == 1, err
        assert not d.exists()  # refused before anything was written
        with pytest.warns(ThreadedWorkers), pytest.raises(SchedulerRefused, match="1 of 2 workers run other code"):
            run_sweep(load_sweep(spec(tmp_path)), d, scheduler=addr)  # the API too writes nothing
        assert not d.exists()
        broken = tmp_path / "broken" / "batchstill"
        broken.mkdir(parents=True)
        (broken / "__init__.py").write_text('raise ImportError("a broken install")\n')
        procs.append(_worker(addr, PYTHONPATH=str(broken.parent)))  # a worker that cannot import batchstill
        _wait_for_workers(addr, 3)
        assert main(["sweep", str(spec(tmp_path)), "--out", str(d), "--scheduler", addr]) == 2
        err = capsys.readouterr().err
        assert "1 of 3 workers cannot run batchstill" in err and "a broken install" in err, err
        assert err.count("error:") == 1 and "internal error" not in err and not d.exists()
    finally:
        _stop(procs)


def test_a_chunk_on_other_code_fails_before_any_run(tmp_path):
    from batchstill.sweep import OtherCode, code_identity, run_chunk

    sw = load_sweep(spec(tmp_path))
    other = {**code_identity(), "numba": "0.1.0"}
    with pytest.raises(OtherCode, match=r"numba .* -> 0\.1\.0"):
        run_chunk(sw.as_dict(), sw.base_toml, [0], other)


@pytest.mark.system
def test_a_folder_made_by_other_code_is_refused(reference, tmp_path, capsys):
    """A resume after an upgrade would mix two codes' numbers in one runs.parquet."""
    from batchstill.sweep import code_identity

    d = tmp_path / "o"
    f = spec(tmp_path, runs=2)
    assert main(["--quiet", "sweep", str(f), "--out", str(d), "--workers", "1"]) == 0
    marker = d / "sweep.json"
    doc = json.loads(marker.read_text())
    assert doc["code"] == code_identity()
    before = {p.name: p.read_bytes() for p in d.rglob("*") if p.is_file()}
    for key, value in (("batchstill", "0.0.9"), ("code", "0" * 16), ("scikit-sundae", "9.9")):
        marker.write_text(json.dumps({**doc, "code": {**doc["code"], key: value}}))
        assert main(["--quiet", "sweep", str(spec(tmp_path, runs=4)), "--out", str(d), "--workers", "1"]) == 2
        err = capsys.readouterr().err
        assert "other code" in err and f"{key} {value} -> " in err and err.count("error:") == 1, err
        assert {p.name: p.read_bytes() for p in d.rglob("*") if p.is_file() and p != marker} == \
            {k: v for k, v in before.items() if k != "sweep.json"}
    marker.write_text(json.dumps(doc))
    assert main(["--quiet", "sweep", str(spec(tmp_path, runs=4)), "--out", str(d), "--workers", "1"]) == 0
    pd.testing.assert_frame_equal(results(d), reference[reference.run < 4].reset_index(drop=True))


@pytest.mark.system
def test_a_dask_worker_that_dies_loses_only_its_chunk(reference, cluster, tmp_path):
    addr, procs = cluster
    d = tmp_path / "o"
    p = subprocess.Popen([PY, "-m", "batchstill", "sweep", str(spec(tmp_path)), "--out", str(d), "--scheduler", addr],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + patience(120)
    while time.time() < deadline and len(list((d / "chunks").glob("*.parquet"))) < 1:
        time.sleep(0.05)
    os.killpg(procs[1].pid, signal.SIGKILL)  # one of the two workers
    _, err = p.communicate(timeout=patience(300))
    assert p.returncode == 0, err
    pd.testing.assert_frame_equal(results(d), reference)


@pytest.mark.parametrize("edit,needle", [
    (lambda t: t.replace('"column.murphree_efficiency"', '"column.murphree_efficency"'), "unknown parameter path"),
    (lambda t: t.replace("std = 200.0", "std = -5.0"), "std = -5.0 must not be negative"),
    (lambda t: t.replace("low = 0.6\nhigh = 0.9", "low = 0.9\nhigh = 0.6"), "the bounds are reversed"),
    (lambda t: t.replace('["cgmc_ase", "pi"]', '["cgmc_ase", "mpc"]'), "unknown controller 'mpc'"),
    (lambda t: t.replace('base = "fig8"', 'base = "fig99"'), "neither a built-in scenario"),
    (lambda t: t.replace("runs = 16", "runs = 0"), "runs = 0"),
    (lambda t: t.replace('distribution = "uniform"', 'distribution = "beta"'), "is not one of"),
    (lambda t: t.replace("high = 0.9", "high = 1.5"), "murphree_efficiency"),
    (lambda t: t.replace('"operation.heat_input"', '"scenario.title"'), "not a number"),
    (lambda t: t.replace('"operation.heat_input"', '"column.trays"'),
     "column.trays is a table, not a number; name one of its keys (column.trays.diameter,"),
    (lambda t: t.replace('"operation.heat_input"', '"schedule.setpoint"'),
     "schedule.setpoint is an array, not a number; name an element (such as schedule.setpoint[0][1])"),
    # a truncated normal whose bounds lie in its far tail: refused at once, before the output
    # folder is made, not at the first run's draw
    (lambda t: t.replace("low = 4500.0\nhigh = 5500.0", "low = 6000.0\nhigh = 7000.0"),
     'bad.toml: parameters."operation.heat_input": the bounds [6000.0, 7000.0] hold 2.9e-07 of the normal'),
    (lambda t: t.replace("std = 200.0\nlow = 4500.0\nhigh = 5500.0", "std = 0.0\nlow = 5100.0"),
     "the bounds [5100.0, inf] hold 0 of the normal distribution"),
    # an integer parameter varies by a grid of integers only
    (lambda t: t.replace('"column.murphree_efficiency"', '"column.n_trays"').replace("low = 0.6\nhigh = 0.9",
                                                                                    "low = 10\nhigh = 20"),
     'column.n_trays is an integer (the base has 14); vary it with distribution = "grid"'),
    (lambda t: t.replace('"measurement.noise.T_D"', '"measurement.noise.seed"'),
     "values = [0.0, 0.02] must be integers: measurement.noise.seed is an integer"),
    # bounds on a grid would be ignored: refused
    (lambda t: t.replace("values = [0.0, 0.02]", "values = [0.0, 0.02]\nlow = 0.01"),
     "a grid takes its values only (low, high bound a drawn distribution)"),
    (lambda t: t.replace('distribution = "grid"', "distribution = []"), "distribution = [] is not one of"),
    # a normal or lognormal whose draws leave the key's declared range
    (lambda t: t.replace('distribution = "uniform"\nlow = 0.6\nhigh = 0.9', 'distribution = "normal"\nmean = 0.8\n'
                         'std = 0.1'),
     "0.023 of the normal distribution's draws fall outside the range (0.0, 1.0] that column.murphree_efficiency "
     "allows"),
    (lambda t: t.replace('distribution = "normal"\nmean = 5000.0\nstd = 200.0\nlow = 4500.0\nhigh = 5500.0',
                         'distribution = "lognormal"\nmedian = 5000.0\nsigma = 700.0\nlow = 1000.0'),
     "0.99 of the lognormal distribution's draws fall outside the range [0.0, 1000000.0] that operation.heat_input"),
])
def test_bad_sweep_files_are_refused_before_any_run(tmp_path, edit, needle, capsys):
    f = tmp_path / "bad.toml"
    f.write_text(edit(SWEEP.format(runs=16, chunk=2)))
    with pytest.raises(SweepError):
        load_sweep(f)
    assert main(["sweep", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_a_startup_base_is_refused_in_one_line(tmp_path, capsys):
    """A startup scenario as the base: one error, not a second one about the controllers it
    has none of."""
    f = tmp_path / "bad.toml"
    f.write_text('base = "fig2"\nruns = 2\n')
    assert main(["sweep", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    expected = f"error: {f}: base = 'fig2' is a startup scenario; a sweep compares production runs"
    assert err.strip().splitlines() == [expected]


def test_an_integer_parameter_varies_by_a_grid_of_integers(tmp_path):
    """``measurement.noise.seed`` and ``column.n_trays`` are integers: a grid of integers gives
    each run its own (an integer column in runs.parquet), and different noise seeds give
    different noise."""
    f = tmp_path / "s.toml"
    f.write_text('base = "fig11"\nruns = 3\nseed = 1\ncontrollers = ["pi"]\n'
                 '[parameters."measurement.noise.seed"]\ndistribution = "grid"\nvalues = [5, 6, 5]\n')
    sw = load_sweep(f)
    assert [sw.draw(i)["measurement.noise.seed"] for i in range(3)] == [5, 6, 5]
    assert type(sw.draw(0)["measurement.noise.seed"]) is int
    assert main(["--quiet", "sweep", str(f), "--out", str(tmp_path / "o")]) == 0
    df = results(tmp_path / "o")
    assert df["measurement.noise.seed"].dtype == np.int64 and list(df["measurement.noise.seed"]) == [5, 6, 5]
    assert (df.status == "ok").all()
    assert df.ise[0] == df.ise[2] != df.ise[1]


@pytest.mark.system
def test_an_unreachable_scheduler_is_refused_before_any_run(tmp_path, capsys):
    port = _free_port()
    assert main(["sweep", str(spec(tmp_path)), "--out", str(tmp_path / "o"), "--scheduler",
                 f"tcp://127.0.0.1:{port}"]) == 2
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    from batchstill.sweep import SchedulerRefused

    with pytest.raises(SchedulerRefused, match="cannot reach the Dask scheduler"):
        run_sweep(load_sweep(spec(tmp_path)), tmp_path / "o", scheduler=f"tcp://127.0.0.1:{port}")
    assert not (tmp_path / "o").exists()  # the API, too, writes nothing


@contextmanager
def _not_dask(kind: str):
    """A server on 127.0.0.1 that is not a Dask scheduler: ``silent`` (accepts, says nothing),
    ``banner`` (speaks first, as SSH does), ``closes`` (hangs up at once); yields its port."""
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    conns = []

    def serve():
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            conns.append(c)
            if kind == "banner":
                c.sendall(b"SSH-2.0-OpenSSH_9.2\r\n")
            elif kind == "closes":
                c.close()

    if kind != "silent":  # a silent one leaves the connections in its backlog, unanswered
        threading.Thread(target=serve, daemon=True).start()
    try:
        yield srv.getsockname()[1]
    finally:
        srv.close()
        for c in conns:
            c.close()


@pytest.mark.system
@pytest.mark.parametrize("kind, scheme, needle", [
    ("silent", "tcp", "nothing answered as a Dask scheduler within 5 s"),
    ("banner", "tcp", "no Dask scheduler answered there (MemoryError"),
    ("closes", "tcp", "the connection was closed before a Dask handshake"),
    ("silent", "tls", "a TLS address needs Dask's TLS settings"),
])
def test_a_server_that_is_not_a_dask_scheduler_is_refused_naming_the_option(tmp_path, capsys, kind, scheme, needle):
    with _not_dask(kind) as port:
        address = f"{scheme}://127.0.0.1:{port}"
        assert main(["sweep", str(spec(tmp_path)), "--out", str(tmp_path / "o"), "--scheduler", address]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: --scheduler {address}: ") and needle in err, err
        assert err.count("\n") == 1 and "Traceback" not in err and "Exception ignored" not in err
        assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("address, needle", [
    ("", "--scheduler is empty"),
    ("bogus", "--scheduler bogus: not a Dask scheduler's address"),
    ("tcp://", "not a Dask scheduler's address"),
    ("inproc://x", "an in-process address"),
    ("http://example.com:80", "unknown address scheme 'http'"),
    ("tcp://h:abc", "not a Dask scheduler's address"),
    ("tcp://:8786", "names no host"),
    ("tcp://[::1]:99999", "port 99999 must be in [1, 65535]"),
])
def test_a_malformed_scheduler_address_is_refused_at_once(tmp_path, capsys, monkeypatch, address, needle):
    # refused from its form, before any connection is tried (an empty one does not mean local)
    import distributed

    def no_client(*a, **k):
        raise AssertionError("a connection was tried")

    monkeypatch.setattr(distributed, "Client", no_client)
    assert main(["sweep", str(spec(tmp_path)), "--out", str(tmp_path / "o"), "--scheduler", address]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and err.startswith("error: --scheduler")
    assert not (tmp_path / "o").exists()
    with pytest.raises(ValueError, match="--scheduler"):
        run_sweep(load_sweep(spec(tmp_path)), tmp_path / "api", scheduler=address)
    assert not (tmp_path / "api").exists()


def test_workers_and_a_scheduler_together_are_refused(tmp_path, capsys):
    assert main(["sweep", str(spec(tmp_path)), "--out", str(tmp_path / "o"), "--scheduler",
                 "tcp://127.0.0.1:8786", "--workers", "2"]) == 2
    assert "give one of the two" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.system
def test_a_folder_of_another_sweep_is_refused(reference, tmp_path, capsys):
    d = tmp_path / "o"
    assert main(["sweep", str(spec(tmp_path, runs=2)), "--out", str(d), "--workers", "1"]) == 0
    for edit in (lambda t: t.replace("seed = 11", "seed = 12"), lambda t: t.replace("std = 200.0", "std = 201.0"),
                 lambda t: t.replace('["cgmc_ase", "pi"]', '["pi"]')):
        other = tmp_path / "other.toml"
        other.write_text(edit(SWEEP.format(runs=2, chunk=2)))
        assert main(["sweep", str(other), "--out", str(d), "--workers", "1"]) == 2
        assert "another sweep" in capsys.readouterr().err


def test_the_api_refuses_a_folder_of_the_users_files_and_a_file_as_the_command_does(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    with pytest.raises(ValueError, match=r"^out_dir .*mine: the folder holds files that are not a batchstill sweep's"):
        run_sweep(load_sweep(spec(tmp_path, runs=2)), mine)
    assert sorted(p.name for p in mine.iterdir()) == ["thesis.tex"]
    (tmp_path / "f").write_text("a file")
    for where in ("f", "f/sub"):
        with pytest.raises(ValueError, match=rf"^out_dir {tmp_path / where}: {tmp_path / 'f'} exists and is not a "
                                             r"directory"):
            run_sweep(load_sweep(spec(tmp_path, runs=2)), tmp_path / where)


@pytest.mark.system
def test_a_file_added_to_a_finished_sweep_is_not_its_own(tmp_path, capsys):
    d = tmp_path / "o"
    assert main(["--quiet", "sweep", str(spec(tmp_path, runs=2)), "--out", str(d), "--workers", "1"]) == 0
    (d / "thesis.tex").write_text("precious")  # then resumed: the manifest lists the sweep's files only
    assert main(["--quiet", "sweep", str(spec(tmp_path, runs=2)), "--out", str(d), "--workers", "1"]) == 0
    listed = json.loads((d / "manifest.json").read_text())["files"]
    assert "thesis.tex" not in listed and "runs.parquet" in listed and any(k.startswith("chunks/") for k in listed)
    capsys.readouterr()
    assert main(["run", "fig2", "--out", str(d)]) == 2  # a run would have replaced the folder
    assert "thesis.tex: not in the manifest" in capsys.readouterr().err
    assert (d / "thesis.tex").read_text() == "precious"


@pytest.mark.parametrize("where", ["f", "f/sub", "f/sub/deeper"])
def test_an_output_folder_at_or_under_a_file_is_refused_naming_the_option(tmp_path, capsys, where):
    (tmp_path / "f").write_text("a file")
    assert main(["sweep", str(spec(tmp_path, runs=2)), "--out", str(tmp_path / where)]) == 2
    err = capsys.readouterr().err
    assert f"error: --out {tmp_path / where}: {tmp_path / 'f'} exists and is not a directory" in err
    assert (tmp_path / "f").read_text() == "a file"


def test_a_sweep_json_that_is_not_a_sweeps_is_another_sweep(tmp_path, capsys):
    d = tmp_path / "o"
    d.mkdir()
    for text in ("[]", '"x"', "{not json", '{"fingerprint": 3}'):
        (d / "sweep.json").write_text(text)
        assert main(["sweep", str(spec(tmp_path, runs=2)), "--out", str(d)]) == 2
        assert "another sweep" in capsys.readouterr().err
        assert sorted(p.name for p in d.iterdir()) == ["sweep.json"]


@pytest.mark.system
def test_a_folder_of_the_previous_version_resumes(reference, tmp_path):
    """batchstill <= 0.1.x fingerprinted the number of runs too: its folders still resume."""
    d = tmp_path / "o"
    f = spec(tmp_path, runs=2)
    assert main(["--quiet", "sweep", str(f), "--out", str(d), "--workers", "1"]) == 0
    marker = d / "sweep.json"
    old = json.loads(marker.read_text())
    old["fingerprint"] = load_sweep(f).fingerprint(with_runs=True)
    assert old["fingerprint"] != load_sweep(f).fingerprint()
    marker.write_text(json.dumps(old))
    assert main(["--quiet", "sweep", str(f), "--out", str(d), "--workers", "1"]) == 0
    pd.testing.assert_frame_equal(results(d), reference[reference.run < 2].reset_index(drop=True))


def test_the_share_inside_the_bounds_is_the_distributions():
    """load_sweep's check of truncated distributions (MIN_MASS) against scipy.stats."""
    from scipy import stats

    from batchstill.sweep.spec import _mass_within

    cases = [("normal", dict(mean=5000.0, std=200.0, low=4500.0, high=5500.0), stats.norm(5000.0, 200.0)),
             ("normal", dict(mean=0.8, std=0.1, high=0.75), stats.norm(0.8, 0.1)),
             ("lognormal", dict(median=2.0, sigma=0.5, low=1.0, high=3.0), stats.lognorm(0.5, scale=2.0)),
             ("lognormal", dict(median=2.0, sigma=0.5, low=-1.0, high=1.5), stats.lognorm(0.5, scale=2.0))]
    for dist, args, ref in cases:
        want = ref.cdf(args.get("high", np.inf)) - ref.cdf(args.get("low", -np.inf))
        assert _mass_within(dist, args) == pytest.approx(want, rel=1e-12, abs=1e-15)
    assert _mass_within("normal", dict(mean=1.0, std=0.0, low=0.0, high=2.0)) == 1.0


@pytest.mark.system
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_worker_whose_environment_pinned_the_mmap_threshold_gets_the_heap_back():
    """Dask's nanny sets MALLOC_TRIM_THRESHOLD_, which pins glibc's mmap threshold at 128 KiB
    (every larger array mapped and unmapped: runs ~20 % slower); a chunk restores the threshold
    glibc would reach by itself, and leaves a deliberate MALLOC_MMAP_THRESHOLD_, or no setting,
    alone."""
    code = """
import ctypes
from batchstill.parallel import restore_mmap_threshold as f
class Info(ctypes.Structure):  # glibc's struct mallinfo2
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                "fsmblks", "uordblks", "fordblks", "keepcost")]
libc = ctypes.CDLL(None)
libc.mallinfo2.restype = Info
first = f()
before = libc.mallinfo2().hblks
block = bytearray(1_000_000)  # 1 MB: above a pinned threshold, below the restored one
print(first, f(), libc.mallinfo2().hblks > before)
"""
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    cases = [({"MALLOC_TRIM_THRESHOLD_": "65536"}, "True True False"),  # from the heap again
             ({"MALLOC_TRIM_THRESHOLD_": "65536", "MALLOC_MMAP_THRESHOLD_": "131072"}, "False False True"),
             ({}, "False False True")]  # left alone: glibc's dynamic threshold starts at 128 KiB
    for extra, expected in cases:
        out = subprocess.run([PY, "-c", code], env={**env, **extra}, capture_output=True, text=True, check=True)
        assert out.stdout.split() == expected.split(), (extra, out.stdout, out.stderr)


def _a_local_worker(parent, q, inbox, task, ignore_interrupts, idle_first):
    """A process started as the pool starts its workers, then idle (waiting for work, as a
    pool's worker does between tasks) or inside a task (a chunk of the sweep ``task``); with
    ``idle_first``, idle and then given the task."""
    from batchstill.parallel import worker_start as _worker_start
    from batchstill.sweep import load_sweep
    from batchstill.sweep.execute import run_and_keep

    _worker_start(parent, ignore_interrupts)
    if task is None:
        q.put("ready")
        q.put(f"got {inbox.get()}")
        return
    sw = load_sweep(Path(task[0]))
    q.put("ready")
    if idle_first:
        q.put(f"got {inbox.get()}")
    try:
        run_and_keep(sw.as_dict(), sw.base_toml, list(range(40)), task[1])
    except KeyboardInterrupt:
        q.put("interrupted inside the task")


@pytest.mark.system
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forked workers")
@pytest.mark.parametrize("case", ["figures' worker, idle", "runs' worker, in a chunk", "runs' worker, idle"])
def test_ctrl_c_leaves_a_figure_worker_drawing_and_stops_a_runs_worker_inside_a_chunk(tmp_path, capfd, case):
    """Ctrl-C reaches every process of the terminal's group.  A figures' worker ignores it (the
    command stops, its pool letting a figure being drawn finish): interrupted while waiting
    for the pool to close, each printed a traceback (found by the random-signal test in CI).
    A runs' worker stops inside its chunk with KeyboardInterrupt, which the pool hands to the
    command; one waiting for work stays alive without a word (it printed a traceback: found
    by the random-signal test in CI on a slow machine) and stops its next chunk at the start,
    before any run."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    chunk = tmp_path / "chunk.parquet"
    task = None if case.startswith("figures") else (str(spec(tmp_path, runs=40)), str(chunk))
    idle = case.endswith("idle")
    q, inbox = ctx.Queue(), ctx.Queue()
    proc = ctx.Process(target=_a_local_worker, args=(os.getpid(), q, inbox, task, task is None, idle))
    proc.start()
    assert q.get(timeout=patience(60)) == "ready"
    time.sleep(0.5)  # idle: waiting on the queue; a task: inside its runs
    os.kill(proc.pid, signal.SIGINT)
    if idle:
        time.sleep(0.5)
        assert proc.is_alive()
        inbox.put("the next task")
        assert q.get(timeout=patience(60)) == "got the next task"
    if task is not None:
        t0 = time.perf_counter()
        assert q.get(timeout=patience(60)) == "interrupted inside the task"
        assert not chunk.exists()
        if idle:  # at the chunk's start: 40 runs take seconds
            assert time.perf_counter() - t0 < patience(1.0)
    proc.join(timeout=patience(60))
    err = capfd.readouterr().err
    assert proc.exitcode == 0, (case, proc.exitcode, err)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err


@pytest.mark.system
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forked workers")
def test_an_interrupt_as_the_workers_die_leaves_no_traceback_in_the_pools_thread(tmp_path, monkeypatch):
    """SIGTERM to the process group: the workers die and the command stops at the same time.
    The command cancelled its chunks not started while the pool's thread, which had seen a
    worker die, marked the same chunks failed: InvalidStateError in that thread, printed as a
    traceback (Python 3.11; found by the random-signal test).  Here a progress tick kills the
    workers and raises, as the command's signal handler does, while the pool's thread is
    held at the start of its handling of the dead workers (the interleaving of that failure,
    where the interrupt came between the thread's wake-up and its marking of the chunks)."""
    import multiprocessing as mp
    import threading
    from concurrent.futures import process

    import batchstill.sweep as S
    from batchstill.sweep.execute import _run_local

    errors, entered = [], threading.Event()
    monkeypatch.setattr(threading, "excepthook", lambda args: errors.append(args.exc_value))
    original = process._ExecutorManagerThread.terminate_broken

    def held(self, cause):
        entered.set()
        time.sleep(0.3)
        return original(self, cause)

    monkeypatch.setattr(process._ExecutorManagerThread, "terminate_broken", held)
    sw = load_sweep(spec(tmp_path, runs=8, chunk=1))
    plan = S.plan_chunks(sw, 2)

    def tick():
        for p in mp.active_children():
            os.kill(p.pid, signal.SIGKILL)
        assert entered.wait(10)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _run_local(2, sw.as_dict(), sw.base_toml, plan, list(range(len(plan))),
                     lambda i: tmp_path / f"c{i}.parquet", lambda *a, **k: None, None, tick)
    assert errors == []


def test_a_startup_that_fails_is_a_failed_run_and_a_physical_stop_is_a_stopped_one(tmp_path):
    """``status``: ``stopped`` only for a physical event (README); a startup that reached t_p
    without vapour at the top (water's heat capacity x10) was ``stopped`` too."""
    f = tmp_path / "s.toml"
    f.write_text('base = "fig8"\nruns = 2\nseed = 1\ncontrollers = ["pi"]\n'
                 '[parameters."mixture.heavy.cp_liquid"]\ndistribution = "grid"\nvalues = [75.3, 753.0]\n')
    run_sweep(load_sweep(f), tmp_path / "o", workers=1)
    df = pd.read_parquet(tmp_path / "o" / "runs.parquet").set_index("mixture.heavy.cp_liquid")
    assert df.loc[75.3, "status"] == "ok" and df.loc[753.0, "status"] == "failed"
    assert "the vapour flow to the condenser V_NT = -" in df.loc[753.0, "error"]


def test_a_normal_within_the_declared_range_but_for_a_negligible_tail_is_accepted(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(SWEEP.format(runs=4, chunk=2).replace("low = 4500.0\nhigh = 5500.0\n", ""))
    sw = load_sweep(f)  # heat input ~ N(5000, 200) without bounds: below 0 with a share of 1e-138
    assert all(0.0 <= sw.draw(i)["operation.heat_input"] <= 1e6 for i in range(4))


def test_a_wide_lognormal_draws_only_finite_values():
    # exp of a normal with sigma 700 overflows in about 15 % of the draws
    p = Parameter("measurement.noise.T_D", "lognormal", {"median": 0.01, "sigma": 700.0})
    rng = np.random.default_rng(3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        draws = [p.draw(rng, i) for i in range(200)]
    assert all(math.isfinite(v) and v > 0 for v in draws)


def test_a_sweep_in_which_no_run_ends_ok_still_writes_its_summary_figures_and_manifest(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text('base = "fig8"\nruns = 2\nseed = 1\ncontrollers = ["pi"]\n'
                 '[parameters."mixture.heavy.cp_liquid"]\ndistribution = "grid"\nvalues = [753.0, 1000.0]\n')
    d = tmp_path / "o"
    assert main(["--quiet", "sweep", str(f), "--out", str(d), "--workers", "1"]) == 0, capsys.readouterr().err
    assert set(pd.read_parquet(d / "runs.parquet").status) == {"failed", "stopped"}  # no run ok
    listed = json.loads((d / "manifest.json").read_text())
    names = json.dumps(listed)
    for name in ("runs.parquet", "summary.json", "distributions.png", "vs_mixture.heavy.cp_liquid.png"):
        assert (d / name).is_file() and name in names, name
    assert json.loads((d / "summary.json").read_text())["metrics"]["ise"]["pi"] == {"n": 0}


@pytest.mark.system
def test_the_example_script_plots_a_sweeps_folder_and_says_when_there_is_none(tmp_path):
    script = Path(__file__).resolve().parents[2] / "examples" / "sweep" / "plot_sweep_results.py"
    env = dict(os.environ, MPLBACKEND="Agg")
    missing = subprocess.run([PY, str(script), str(tmp_path / "none")], capture_output=True, text=True, env=env,
                             cwd=tmp_path, timeout=patience(120))
    assert missing.returncode == 1 and "no runs.parquet here" in missing.stderr
    assert "Traceback" not in missing.stderr and not list(tmp_path.iterdir())
    d = tmp_path / "o"
    assert main(["--quiet", "sweep", str(spec(tmp_path, runs=2)), "--out", str(d), "--workers", "1"]) == 0
    before = sorted(p.name for p in d.rglob("*"))
    done = subprocess.run([PY, str(script), str(d), str(tmp_path / "ise.png")], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=patience(120))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "ise.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "lower ISE in" in done.stdout and sorted(p.name for p in d.rglob("*")) == before


@pytest.mark.parametrize("change, needle", [
    (dict(workers=0), "workers = 0 must be an integer in [1, 1024]"),
    (dict(workers=-2), "workers = -2 must be"),
    (dict(workers=2.5), "workers = 2.5 must be"),
    (dict(workers=True), "workers = True must be"),
    (dict(workers="2"), "workers = '2' must be"),
    (dict(workers=2000), "workers = 2000 must be"),
    (dict(scheduler=8786), "scheduler = 8786 must be"),
    (dict(scheduler="tcp://127.0.0.1:8786", workers=2), "give one of the two"),
    (dict(progress=5), "progress = 5 must be a function"),
    (dict(out_dir=""), "out_dir = '' must name a folder"),
    (dict(out_dir=3), "out_dir = 3 must name a folder"),
    (dict(sweep="fig8"), "sweep = 'fig8' must be a Sweep"),
])
def test_run_sweeps_bad_arguments_are_refused_by_name_before_anything_is_written(tmp_path, monkeypatch, change,
                                                                                  needle):
    import distributed

    monkeypatch.setattr(distributed, "Client", lambda *a, **k: pytest.fail("a connection was tried"))
    monkeypatch.chdir(tmp_path)  # an empty out_dir would have been this folder
    args = dict(sweep=load_sweep(spec(tmp_path)), out_dir=tmp_path / "o")
    args.update(change)
    before = sorted(tmp_path.iterdir())
    with pytest.raises(ValueError) as err:
        run_sweep(args.pop("sweep"), args.pop("out_dir"), **args)
    assert needle in str(err.value) and sorted(tmp_path.iterdir()) == before


def test_a_sweep_file_with_a_byte_order_mark_reads_as_without(tmp_path):
    f, g = tmp_path / "s.toml", tmp_path / "bom.toml"
    f.write_text(SWEEP.format(runs=4, chunk=2))
    g.write_bytes(b"\xef\xbb\xbf" + f.read_bytes())
    a, b = load_sweep(f), load_sweep(g)
    assert [a.draw(i) for i in range(4)] == [b.draw(i) for i in range(4)]
