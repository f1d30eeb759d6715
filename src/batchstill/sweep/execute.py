"""Running a sweep into its folder: the chunks on local processes or a Dask cluster, resumed
from the chunks already kept."""

from __future__ import annotations

import os
from pathlib import Path

from ..interrupts import interruptible_task
from ..io import check_parents
from ..parallel import (SCHEDULER_HINT, check_worker_count, code_identity, dask_client, how_workers_ended,
                        local_pool)
from .run import run_chunk
from .spec import Sweep, sweep_from_dict
from .store import (chunk_name, finished_runs, folder_problem, frame, own_files, plan_chunks, remove_strays,
                    write_parquet)
from .summary import figures, summarize


def run_sweep(sweep: Sweep, out_dir, *, scheduler: str | None = None, workers: int | None = None,
              progress=None) -> dict:
    """Run ``sweep`` into ``out_dir`` (resuming: finished chunks are kept); returns the summary.

    ``scheduler``: a Dask scheduler address (``tcp://host:8786``); otherwise a local process
    pool of ``workers`` processes (default: every core).  ``progress(done, total)`` is told
    how many runs are finished (when a chunk finishes, and at least every half second while
    local workers run).  Bad arguments raise ``ValueError`` naming the argument, and a
    scheduler that cannot run the sweep :class:`SchedulerRefused`, before anything is written.

    Parameters
    ----------
    sweep : Sweep
        From :func:`load_sweep`.
    out_dir : str or path-like
        The output folder.
    scheduler : str, optional
        A Dask scheduler's address.
    workers : int, optional
        Local processes (default: every core).
    progress : callable, optional
        ``progress(done, total)``.

    Returns
    -------
    dict
        The summary (``summary.json``).
    """
    _check_run_arguments(sweep, out_dir, scheduler, workers, progress)
    workers = None if workers is None else int(workers)  # numpy's integers too
    # the cluster is reached and its workers checked before anything is written
    client = dask_client(scheduler) if scheduler is not None else None
    try:
        return _run_sweep(sweep, out_dir, client, scheduler, workers, progress)
    finally:
        if client is not None:
            client.close()


def _check_run_arguments(sweep, out_dir, scheduler, workers, progress) -> None:
    """:func:`run_sweep`'s arguments, checked before anything is written."""
    if not isinstance(sweep, Sweep):
        raise ValueError(f"sweep = {sweep!r:.60} must be a Sweep (from load_sweep)")
    if not isinstance(out_dir, (str, os.PathLike)) or str(out_dir) == "":
        raise ValueError(f"out_dir = {out_dir!r:.60} must name a folder (a non-empty str or path)")
    check_parents(out_dir, "out_dir", include_self=True)
    if (problem := folder_problem(sweep, out_dir)) is not None:
        raise ValueError(f"out_dir {problem}")
    check_worker_count(workers)
    if scheduler is not None and not isinstance(scheduler, str):
        raise ValueError(f"scheduler = {scheduler!r:.60} must be {SCHEDULER_HINT} (a str), or None for local processes")
    if scheduler is not None and workers is not None:
        raise ValueError("workers sets the number of local processes; with a scheduler the cluster's workers run "
                         "the sweep: give one of the two")
    if progress is not None and not callable(progress):
        raise ValueError(f"progress = {progress!r:.60} must be a function progress(done, total), or None")


def _run_sweep(sweep, out_dir, client, scheduler, workers, progress) -> dict:
    from ..io import folder_lock, write_json, write_manifest

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    chunks_dir = out / "chunks"
    code = code_identity()
    spec = {"fingerprint": sweep.fingerprint(), **sweep.as_dict(), "code": code}
    with folder_lock(out):
        marker = out / "sweep.json"
        if (problem := folder_problem(sweep, out)) is not None:
            raise ValueError(problem)
        write_json(marker, spec)
        chunks_dir.mkdir(exist_ok=True)
        workers = workers or os.cpu_count() or 1
        remove_strays(chunks_dir)
        # the finished runs, whatever chunks made them; the missing ones are planned anew
        done = finished_runs(chunks_dir, sweep)
        plan = plan_chunks(sweep, 1 if scheduler else workers, [r for r in range(sweep.runs) if r not in done])
        todo = list(range(len(plan)))
        finished = len(done)
        if progress:
            progress(finished, sweep.runs)
        sd, bt = sweep.as_dict(), sweep.base_toml

        def chunk_file(i):
            return chunks_dir / chunk_name(plan[i])

        def save(i, rows, kept=False):  # a finished chunk: kept on disk at once, and counted
            nonlocal finished
            if not kept:
                write_parquet(chunk_file(i), frame(rows, sweep))
            for row in rows:
                done.setdefault(int(row["run"]), []).append(row)
            finished += len(plan[i])
            if progress:
                progress(finished, sweep.runs)

        if todo:
            try:
                if scheduler:
                    _run_dask(client, sd, bt, plan, todo, save, sweep.fingerprint(), code)
                else:
                    _run_local(workers, sd, bt, plan, todo, chunk_file, save, code,
                               tick=None if progress is None else (lambda: progress(finished, sweep.runs)))
            finally:  # the temporary files of workers that died, or that a broken pool ended while
                # they wrote (the pool is closed: none of this command's workers writes any more)
                remove_strays(chunks_dir)
        if client is not None:  # done with the cluster (its threads would keep the figures from forking)
            client.close()
        df = frame([row for r in range(sweep.runs) for row in done[r]], sweep)
        with figures(df, sweep, out, workers):  # forked workers draw while this process writes
            write_parquet(out / "runs.parquet", df)
            summary = summarize(df, sweep)
            write_json(out / "summary.json", summary)
        write_manifest(out, {"sweep": sweep.base}, only=own_files(sweep, out))
    return summary


def run_and_keep(sweep_dict: dict, base_toml: dict, runs: list[int], path: str, code: dict | None = None) -> list[dict]:
    """:func:`run_chunk`, its rows also written (atomically) to the chunk file ``path``: a local
    worker keeps its own results, so that the command's process, which shares the cores with
    the workers, only collects them.  In a local worker, Ctrl-C stops it only between its start
    and its return (see :func:`batchstill.interrupts.interruptible_task`)."""
    with interruptible_task():
        rows = run_chunk(sweep_dict, base_toml, runs, code)
        write_parquet(Path(path), frame(rows, sweep_from_dict(sweep_dict, base_toml)))
    return rows


#: How many times the local pool may lose a worker before the sweep gives up (Dask's chunks
#: have the same number of retries).
LOCAL_RESTARTS = 3


class WorkerLost(UserWarning):
    """A local worker died (a signal, the kernel's out-of-memory killer): its chunks are rerun."""


def _run_local(workers, sd, bt, plan, todo, chunk_file, save, code, tick=None):
    """Run the chunks ``todo`` on ``workers`` local processes (in this process for one; never
    more processes than chunks left: a forked pool starts all its processes at once).  A worker that dies breaks
    the pool (``concurrent.futures`` cannot tell which chunk it held): the chunks not yet
    finished go to a new pool, at most :data:`LOCAL_RESTARTS` times."""
    import warnings
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    if workers == 1:
        for i in todo:
            save(i, run_and_keep(sd, bt, plan[i], str(chunk_file(i)), code), kept=True)
        return
    left, losses = list(todo), 0
    while True:
        with local_pool(min(workers, len(left))) as pool:
            futures = {pool.submit(run_and_keep, sd, bt, plan[i], str(chunk_file(i)), code): i for i in left}
            pending, broken = set(futures), False
            try:
                while pending:  # waits of at most half a second: ``tick`` keeps a progress display alive
                    ready, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                    for fut in ready:
                        try:
                            rows = fut.result()
                        except BrokenProcessPool:
                            broken = True
                            continue
                        save(futures[fut], rows, kept=True)
                        left.remove(futures[fut])
                    if tick is not None:
                        tick()
                # the pool's processes, read after it has closed (a worker whose end the pool has
                # seen may not have been collected yet)
                procs = list((getattr(pool, "_processes", None) or {}).values()) if broken else []
            except BaseException:
                # the chunks not started are cancelled by the pool's own thread: cancelled here,
                # a chunk that the pool then found orphaned by a worker's death (SIGTERM reaches
                # the workers too) raised InvalidStateError in that thread, printed as a
                # traceback (Python 3.11's concurrent.futures; found by the random-signal test)
                pool.shutdown(wait=True, cancel_futures=True)
                raise
        if not left:
            return
        how = how_workers_ended(procs)
        losses += 1
        if losses > LOCAL_RESTARTS:
            raise RuntimeError(f"a local worker died {losses} times ({how}); the sweep stops. The finished "
                               "chunks are kept: the same command resumes")
        warnings.warn(f"a local worker died ({how}); its unfinished chunks are run again "
                      f"({losses} of {LOCAL_RESTARTS} restarts)", WorkerLost, stacklevel=2)


def _run_dask(client, sd, bt, plan, todo, save, fingerprint, code):
    from distributed import as_completed

    futures = {client.submit(run_chunk, sd, bt, plan[i], code, pure=False, retries=3,
                             key=f"batchstill-chunk-{plan[i][0]}-{plan[i][-1]}-{fingerprint}"): i for i in todo}
    for fut in as_completed(futures):  # a chunk lost with a worker is rerun by the scheduler
        save(futures[fut], fut.result())
