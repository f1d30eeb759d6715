"""Many tasks at once: local worker processes and Dask clusters, shared by ``reproduce``,
``tune`` and ``sweep``.

Local workers are forked where this process runs no other thread (they inherit every compiled
kernel), else spawned; each uses one BLAS and numba thread and dies with the command.  A Dask
cluster is checked before use: its workers must run the command's code (:func:`code_identity`).
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

from .interrupts import die_with_parent, worker_signals
from .validation import is_integer


#: Most local worker processes (``--workers``).
MAX_WORKERS = 1024


def check_worker_count(workers) -> None:
    """``workers`` (of a sweep, a reproduction, a tuning) is None (every core) or a count of
    local processes in [1, :data:`MAX_WORKERS`]; else ``ValueError`` naming it."""
    if workers is not None and not (is_integer(workers) and 1 <= workers <= MAX_WORKERS):
        raise ValueError(f"workers = {workers!r:.60} must be an integer in [1, {MAX_WORKERS}] (None: every core)")


def limit_threads() -> None:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, "1")


#: glibc's ``mallopt`` parameter for the mmap threshold, and the value it grows to by itself
#: on 64-bit Linux (``DEFAULT_MMAP_THRESHOLD_MAX``).
_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX = -3, 32 * 1024 * 1024


@functools.cache
def restore_mmap_threshold() -> bool:
    """Let large arrays come from the heap again where the process's environment pinned
    glibc's mmap threshold: Dask's nanny starts its workers with ``MALLOC_TRIM_THRESHOLD_``
    set, and setting it turns off glibc's dynamic mmap threshold, so that every array above
    128 KiB is mapped and unmapped (page faults at each use, a run's time up by a sixth).  The
    mmap threshold is set to the value glibc's dynamic threshold
    reaches by itself (the trim threshold, which returns memory to the system, is kept).  Left
    alone: a process whose environment sets ``MALLOC_MMAP_THRESHOLD_`` itself (a deliberate
    choice), or sets neither, and other C libraries.  Once a process; True if it acted."""
    if not (sys.platform.startswith("linux") and "MALLOC_TRIM_THRESHOLD_" in os.environ
            and "MALLOC_MMAP_THRESHOLD_" not in os.environ):
        return False
    import ctypes
    import platform

    if platform.libc_ver()[0] != "glibc":
        return False
    try:
        return bool(ctypes.CDLL(None).mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX))
    except (OSError, AttributeError):
        return False


def pool_context():
    """How the local workers start: forked on Linux when this process runs no other thread (in
    milliseconds, with every module and compiled kernel this process already holds), else
    spawned (a new interpreter that imports and loads the kernels: about a second each)."""
    import multiprocessing as mp

    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return mp.get_context("fork")
    return mp.get_context("spawn")


def worker_start(parent: int, ignore_interrupts: bool = False) -> None:
    """A local worker's start: it dies with the command (process ``parent``), uses one thread
    for BLAS and numba, and has the signal handling of a new interpreter (a forked worker
    inherits the command's handlers), but for Ctrl-C, which stops a task only inside it (see
    :func:`batchstill.interrupts.worker_signals`).  ``ignore_interrupts``: Ctrl-C is ignored (the figures'
    workers: the command, which Ctrl-C reaches too, stops, and its pool lets a figure being
    drawn finish, a second or so; interrupted while waiting for the pool to close, a
    worker would print a traceback)."""
    # a forked worker holds both ends of the pipes it reads: without this, the workers of a
    # command killed with SIGKILL would wait for work forever
    if not die_with_parent(parent):
        os._exit(1)
    limit_threads()
    worker_signals(ignore_interrupts)
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)  # a forked worker's BLAS was started with the parent's thread count


@contextmanager
def local_pool(workers: int, *, ignore_interrupts: bool = False):
    """A process pool of ``workers`` local workers (see :func:`pool_context` and, for
    ``ignore_interrupts``, :func:`worker_start`).  While it
    lives, this process's objects are frozen out of the garbage collector, so that the
    collections in forked workers do not touch, and copy, the pages they inherited, and its
    own BLAS runs one thread (idle BLAS threads spin, taking the workers' cores)."""
    import gc
    from concurrent.futures import ProcessPoolExecutor

    from threadpoolctl import threadpool_limits

    ctx = pool_context()
    frozen = ctx.get_start_method() == "fork"
    if frozen:
        gc.freeze()
    try:
        with threadpool_limits(1), ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                                       initializer=worker_start, initargs=(os.getpid(), ignore_interrupts)) as pool:
            yield pool
    finally:
        if frozen:
            gc.unfreeze()


def can_fork() -> bool:
    """Whether local workers would be forked here (see :func:`pool_context`)."""
    return pool_context().get_start_method() == "fork"


@contextmanager
def forked_pool(workers: int, stops: str):
    """A pool of ``workers`` local workers that ignore Ctrl-C (see :func:`local_pool`), for a
    command that waits on each result (``reproduce``, ``tune``): on an error or an interrupt in
    the ``with`` block the tasks under way finish and the others are not started; a worker that
    dies is ``RuntimeError("a worker process died (killed by SIGKILL); <stops>")``."""
    from concurrent.futures.process import BrokenProcessPool

    with local_pool(workers, ignore_interrupts=True) as pool:
        try:
            yield pool
        except BrokenProcessPool:
            procs = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=True, cancel_futures=True)
            raise RuntimeError(f"a worker process died ({how_workers_ended(procs)}); {stops}") from None
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def how_workers_ended(procs) -> str:
    """How the workers of a broken (and closed) pool ended: "killed by SIGKILL", "exit status 1"."""
    import signal

    ends = []
    for proc in procs:
        proc.join(timeout=5)
        code = getattr(proc, "exitcode", None)
        if code is None:
            continue
        if code < 0:
            try:
                ends.append(f"killed by {signal.Signals(-code).name}")
            except ValueError:
                ends.append(f"killed by signal {-code}")
        elif code:
            ends.append(f"exit status {code}")
    ends = set(ends)
    if len(ends) > 1:  # the pool ends the other workers with SIGTERM when one has died
        ends.discard("killed by SIGTERM")
    return ", ".join(sorted(ends)) or "its process ended"


#: Files of the package that only present results: an edit of them leaves every run's numbers
#: as they were, so :func:`code_identity` leaves them out.
_PRESENTATION = ("__main__.py", "bench.py", "cli", "plots.py", "report.py", "envs")


def code_identity() -> dict[str, str]:
    """What decides a run's numbers besides the sweep file: batchstill's version and a SHA-256 of
    its modules (``code``: every ``.py`` file of the package but the presentation ones), the
    versions of the numerical libraries (from :func:`~batchstill.scenarios.runner.software_versions`),
    Python's minor version and the machine's architecture.  ``sweep.json`` records it: a folder
    made by other code is refused on resume (its finished runs could differ from this code's),
    and every chunk checks it where it runs (a Dask worker with another install fails its chunk
    instead of mixing its numbers in)."""
    return dict(_code_identity())


@functools.cache
def _code_identity() -> tuple:
    import platform

    from .scenarios.runner import software_versions

    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root)
        if rel.parts[0] not in _PRESENTATION:
            h.update(rel.as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    v = software_versions()
    return (("batchstill", v["batchstill"]), ("code", h.hexdigest()[:16]),
            *((pkg, v[pkg]) for pkg in ("numpy", "scipy", "numba", "scikit-sundae")),
            ("python", ".".join(platform.python_version_tuple()[:2])), ("machine", platform.machine()))


def identity_difference(theirs, ours: dict | None = None) -> str:
    """``"key a -> b, ..."``: how the identity ``theirs`` differs from ``ours`` (this process's by
    default); empty if they are the same."""
    ours = code_identity() if ours is None else ours
    if not isinstance(theirs, dict):
        return f"an unreadable identity ({theirs!r:.60})"
    keys = list(ours) + [k for k in theirs if k not in ours]
    return ", ".join(f"{k} {theirs.get(k, 'none')} -> {ours.get(k, 'none')}" for k in keys
                     if theirs.get(k) != ours.get(k))


class OtherCode(RuntimeError):
    """A chunk sent to a process whose batchstill code or numerical libraries differ from the
    command's (:func:`code_identity`): its numbers would not be the sweep's."""


#: What ``--scheduler`` takes.
SCHEDULER_HINT = "a Dask scheduler's address, such as tcp://127.0.0.1:8786"


class SchedulerRefused(ValueError):
    """The Dask scheduler cannot be reached, or its workers cannot run this sweep (another
    code, batchstill missing): raised before anything is written (the command's exit 2)."""


def dask_client(address: str, timeout: str = "5s"):
    """A client of the Dask scheduler at ``address`` whose workers were checked
    (:func:`check_workers`); :class:`SchedulerRefused` otherwise."""
    from dask.utils import parse_timedelta
    from distributed import Client
    from distributed.comm.addressing import parse_address

    try:
        check_scheduler_address(address)
        if parse_address(address)[0] == "tcp":
            _await_a_handshake(address, parse_timedelta(timeout))
        failure = None
        with _half_made_clients_closed_quietly():
            try:
                client = Client(address, timeout=timeout)
            except (OSError, TimeoutError) as err:
                failure = f"cannot reach the Dask scheduler ({err})"
            except Exception as err:  # another protocol answered, or a TLS address without Dask's TLS settings
                tls = " (a TLS address needs Dask's TLS settings, distributed.comm.tls)" if address.startswith("tls") \
                    else ""
                failure = f"no Dask scheduler answered there{tls} ({type(err).__name__}: " \
                          f"{' '.join(str(err).split())[:200]})"
        if failure is not None:
            raise ValueError(f"--scheduler {address}: {failure}")
        try:
            check_workers(client, address)
        except BaseException:
            client.close()
            raise
    except SchedulerRefused:
        raise
    except ValueError as err:
        raise SchedulerRefused(str(err)) from None
    return client


@contextmanager
def _half_made_clients_closed_quietly():
    """Collect, inside the block, a Dask client whose making failed: its ``__del__`` then fails
    to close a connection that never was, which Python would print as "Exception ignored" with
    a traceback."""
    import gc

    previous = sys.unraisablehook

    def hook(unraisable):
        if getattr(unraisable.object, "__qualname__", "") != "Client.__del__":
            previous(unraisable)

    sys.unraisablehook = hook
    try:
        yield
        gc.collect()
    finally:
        sys.unraisablehook = previous


def _await_a_handshake(address: str, seconds: float) -> None:
    """Raise ``ValueError`` (naming ``--scheduler``) unless what listens at the TCP ``address``
    speaks first within ``seconds``, as a Dask scheduler does (its handshake): Dask's own client
    waits without end on a port that accepts and stays silent."""
    import socket

    from distributed.comm.addressing import parse_address, parse_host_port

    host, port = parse_host_port(parse_address(address)[1])
    try:
        with socket.create_connection((host, port), timeout=seconds) as conn:
            conn.settimeout(seconds)
            if not conn.recv(1):
                raise ValueError(f"--scheduler {address}: the connection was closed before a Dask handshake")
    except TimeoutError:
        raise ValueError(f"--scheduler {address}: nothing answered as a Dask scheduler within {seconds:g} s") from None
    except OSError as err:
        raise ValueError(f"--scheduler {address}: cannot reach the Dask scheduler ({err})") from None


def check_scheduler_address(address: str) -> None:
    """Raise ``ValueError`` (naming ``--scheduler``) unless ``address`` has the form of a Dask
    scheduler's address that another process can reach: ``[scheme://]host:port``, the scheme
    one of Dask's network ones (``tcp`` when omitted), the port in [1, 65535]."""
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import get_backend

    if not address.strip():
        raise ValueError(f"--scheduler is empty: give {SCHEDULER_HINT}")
    try:
        scheme, loc = parse_address(address)
        if scheme == "inproc":
            raise ValueError("an in-process address cannot be reached from this command")
        get_backend(scheme)  # a scheme Dask knows
        host, port = parse_host_port(loc)
    except (ValueError, TypeError) as err:
        raise ValueError(f"--scheduler {address}: not {SCHEDULER_HINT} ({err})") from None
    if not host:
        raise ValueError(f"--scheduler {address}: names no host; give {SCHEDULER_HINT}")
    if not 1 <= port <= 65535:
        raise ValueError(f"--scheduler {address}: port {port} must be in [1, 65535]")


def check_scheduler(address: str) -> None:
    """Raise :class:`SchedulerRefused` (a ``ValueError``) unless a Dask scheduler answers at
    ``address`` and its workers run this command's code (:func:`check_workers`).
    :func:`run_sweep` makes the same check before it writes anything.

    Parameters
    ----------
    address : str
        The scheduler's address, ``[scheme://]host:port``.
    """
    dask_client(address).close()


class NoWorkersYet(UserWarning):
    """The Dask scheduler has no workers: the sweep waits for them."""


class ThreadedWorkers(UserWarning):
    """Dask workers with more than one thread: much of a batchstill run is Python code that holds
    the GIL (the compiled kernels release it, the scenario's set-up, tables and metrics do not),
    so a worker's threads mostly take turns: two threads were no faster than one."""


def check_workers(client, address: str) -> None:
    """Raise ``ValueError`` if a worker of the cluster runs other code than this command
    (:func:`code_identity`), naming the worker and the difference; warn if the scheduler has no
    worker yet (:class:`NoWorkersYet`) or a worker runs more than one thread
    (:class:`ThreadedWorkers`).  A worker that joins later is
    checked by each chunk it runs (:class:`OtherCode`)."""
    import warnings

    ours = code_identity()
    theirs = client.run(code_identity, on_error="return")
    broken = {w: i for w, i in sorted(theirs.items()) if isinstance(i, BaseException)}
    if broken:
        w, e = next(iter(broken.items()))
        why = " ".join(str(e).split())[:200]
        raise ValueError(f"--scheduler {address}: {len(broken)} of {len(theirs)} workers cannot run batchstill "
                         f"({w}: {type(e).__name__}: {why}); install batchstill on every worker")
    threads = {w: n for w, n in sorted(client.nthreads().items()) if n > 1}
    if threads:
        w, n = next(iter(threads.items()))
        warnings.warn(ThreadedWorkers(
            f"{len(threads)} of the Dask scheduler's workers run more than one thread ({w}: {n} threads); "
            "much of a batchstill run holds Python's GIL, so the threads of a worker take turns: start the workers "
            "with --nthreads 1 and one process per core (dask worker ADDRESS --nworkers -1 --nthreads 1)"),
            stacklevel=2)
    if not theirs:
        warnings.warn(NoWorkersYet(f"the Dask scheduler at {address} has no workers: the sweep waits for them "
                                   f"(start one with: dask worker {address})"), stacklevel=2)
    bad = {w: d for w, i in sorted(theirs.items()) if (d := identity_difference(i, ours))}
    if bad:
        shown = "; ".join(f"{w}: {d}" for w, d in list(bad.items())[:3]) + ("; ..." if len(bad) > 3 else "")
        raise ValueError(f"--scheduler {address}: {len(bad)} of {len(theirs)} workers run other code than this "
                         f"command (worker -> command: {shown}); install the same batchstill and libraries on "
                         "every worker")
