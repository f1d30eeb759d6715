import numpy as np
import pytest

from batchstill.column import Charge, Column, Operation
from batchstill.thermo.mixture import ethanol_water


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
