"""The production phase as a function: the built-in loop over a plant already at t_p.

Kept for code that drives a :class:`~batchstill.simulation.engine.Plant` directly; the loop
itself is :func:`batchstill.simulation.simulator.run_closed_loop` over a
:class:`~batchstill.simulation.simulator.Simulator` (see there for the order of operations at
each sample, the actuation and the disturbances).
"""

from __future__ import annotations

from ..column.config import Operation
from ..control.base import Controller
from ..control.pi import PIController
from ..estimation.base import Estimator
from .engine import Plant
from .schedule import Schedule
from .simulator import (ACTUATIONS, SAMPLE_COLUMNS, LoopSettings, ProductionOutcome, Simulator,
                        run_closed_loop)

__all__ = ["ACTUATIONS", "SAMPLE_COLUMNS", "ProductionOutcome", "run_production"]


def run_production(plant: Plant, *, operation: Operation, schedule: Schedule, t_end: float,
                   dt: float, level: PIController, controller: Controller | None = None,
                   estimator: Estimator | None = None, open_loop_reflux: float | None = None,
                   actuation: str = "ramp", reflux_ceiling: bool = False, level_feedforward: bool = False,
                   progress=None) -> ProductionOutcome:
    """Run production from the plant's current time (t_p) to ``t_end`` with samples ``dt``.

    ``controller`` None means open loop: R held at ``open_loop_reflux``.  The estimator (if
    any) runs in both cases; its output goes to the controller.  ``reflux_ceiling``: every
    reflux demand is also limited to the condensate V_NT at the sample (the drum is held).
    ``level_feedforward``: the distillate is the drum's material balance, V_NT - R, plus the
    level PI's correction (D - D_s), so that the drum holds while the reflux moves.
    ``progress(fraction)``, if given, is called every 200 samples.
    """
    settings = LoopSettings(t_end=t_end, dt=dt, level_gain=level.gain, level_integral_time=level.integral_time,
                            distillate_max=level.limits.high, reflux_max=0.0, reflux_ceiling=reflux_ceiling,
                            level_feedforward=level_feedforward, actuation=actuation)
    sim = Simulator.from_plant(plant, operation=operation, schedule=schedule, settings=settings, level=level)
    return run_closed_loop(sim, controller=controller, estimator=estimator, open_loop_reflux=open_loop_reflux,
                           progress=progress)
