import os

os.environ.setdefault("MPLBACKEND", "Agg")  # the tests' figures never need a screen, wherever they run

import numpy as np
import pytest
from support import patience

from batchstill.column import Charge, Column, Operation
from batchstill.thermo.mixture import ethanol_water


def pytest_collection_modifyitems(config, items):
    """The fuzz runs take an hour: they run only when the marker expression names them
    (``-m fuzz``), whatever else ``-m`` selects (``-m "not system"`` leaves them out too)."""
    if "fuzz" in (config.getoption("markexpr") or ""):
        return
    fuzz = [item for item in items if item.get_closest_marker("fuzz")]
    if fuzz:
        config.hook.pytest_deselected(items=fuzz)
        items[:] = [item for item in items if not item.get_closest_marker("fuzz")]


@pytest.fixture(scope="session")
def shared_path(tmp_path_factory):
    """``shared_path(name, make)``: a folder that ``make(folder)`` fills once for the whole test
    session: the test processes of ``pytest -n`` share it (the first to ask makes it while the
    others wait on a lock; a folder whose making failed is made again)."""
    import fcntl
    from pathlib import Path

    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the session's folder, above each test process's own

    def get(name: str, make) -> Path:
        folder, done = root / name, root / f"{name}.done"
        with open(root / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not done.exists():
                import shutil

                shutil.rmtree(folder, ignore_errors=True)
                folder.mkdir()
                make(folder)
                done.touch()
        return folder

    return get


@pytest.fixture(scope="session")
def mixture():
    return ethanol_water()


@pytest.fixture(scope="session")
def column():
    return Column()


@pytest.fixture(scope="session")
def startup_fast():
    """The default total-reflux startup to t_p on the fast path (shared, read-only)."""
    from batchstill.simulation.engine import simulate_startup

    return simulate_startup(Column(), Charge(), Operation())


@pytest.fixture
def rng():
    return np.random.default_rng(20070101)


def _random_state(column, rng):
    """A random state of ``column`` within the physical ranges (still, trays, drum, receiver)."""
    ns = column.n_stages
    y = np.zeros(2 * ns + 2)
    y[0] = rng.uniform(3000, 9000)
    y[1:ns - 1] = rng.uniform(20, 45, ns - 2)
    y[ns - 1] = rng.uniform(100, 1000)
    x = np.sort(rng.uniform(0.05, 0.89, ns))
    y[ns:2 * ns] = y[:ns] * x
    y[2 * ns] = rng.uniform(0, 500)
    y[2 * ns + 1] = y[2 * ns] * 0.8
    return y


def _random_inputs(production, rng):
    """Random inputs: heat, pressure, efficiency, reflux and distillate over their ranges."""
    from batchstill.column.layout import make_inputs

    return make_inputs(heat_input=rng.uniform(3000, 6000), pressure=rng.uniform(90e3, 110e3),
                       efficiency=rng.uniform(0.3, 1.0), reflux=rng.uniform(0, 225),
                       distillate=rng.uniform(0, 80), production=production)


@pytest.fixture(scope="session")
def random_state():
    """``random_state(column, rng)``: a random state of the column in its physical ranges."""
    return _random_state


@pytest.fixture(scope="session")
def random_inputs():
    """``random_inputs(production, rng)``: random inputs over their ranges."""
    return _random_inputs


@pytest.fixture
def in_new_process(tmp_path):
    """``run(code, *args)``: ``code`` in a new interpreter (``sys.argv[1:]`` = ``args``), its
    standard output returned; it must exit 0.  For what needs a process that can fork its
    workers: one with no other thread (the suite's own process may hold threads of earlier
    tests, a Dask client's, and then runs everything in one process), and that a worker killed
    on purpose cannot take down if the work ran in it after all."""
    import subprocess
    import sys
    import textwrap

    def run(code: str, *args) -> str:
        r = subprocess.run([sys.executable, "-c", textwrap.dedent(code), *map(str, args)], capture_output=True,
                           text=True, cwd=tmp_path, timeout=patience(600))
        assert r.returncode == 0, (r.returncode, r.stderr[-3000:])
        return r.stdout

    return run
