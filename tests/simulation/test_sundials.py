"""The CVODE binding (batchstill.simulation.sundials): a failure says only batchstill's words."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest
from support import patience


@pytest.mark.system
def test_a_solver_failure_prints_nothing_of_sundials_own():
    # SUNDIALS' logger wrote its warnings to stdout ("[WARNING][rank 0][.../cvode.c:1516][CVode]
    # Internal t = 140 and h = 2.9e-160 are such that t + h = t on the next step"), into a
    # command's output; the failure is reported by batchstill, with its time and cause
    code = textwrap.dedent("""
        from batchstill.column.layout import make_inputs
        from batchstill.scenarios import get_scenario
        from batchstill.simulation.engine import Plant, startup_inputs
        from batchstill.simulation.integrators import IntegrationError
        scn = get_scenario("fig8")
        plant = Plant(scn.column, scn.charge)
        plant.advance(140.0, startup_inputs(scn.column, scn.operation), 1.0)
        try:  # a reflux no drum gives (the Simulator refuses it): the solver fails
            plant.advance(140.1, make_inputs(heat_input=5000.0, pressure=101325.0, efficiency=0.75, reflux=1e308,
                                             distillate=60.0, production=True), 0.1)
        except IntegrationError as e:
            print("failed:", e)
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=patience(300))
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("failed: CVODE failed after t = 140.0000 min: "), p.stdout
    assert p.stdout.count("\n") == 1 and "WARNING" not in p.stdout + p.stderr, (p.stdout, p.stderr)
