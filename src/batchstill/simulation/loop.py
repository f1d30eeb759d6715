"""The built-in closed loop over a :class:`~batchstill.simulation.simulator.Simulator`: the
compiled lane where it stands in for the controller and estimator
(:mod:`batchstill.simulation.compiled`), the Python lane for any other."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..signals import Measurement
from ..validation import is_real
from .events import Event, RunStatus, loop_event
from .integrators import IntegrationError
from .outcome import ProductionOutcome

if TYPE_CHECKING:
    from .simulator import Simulator


def _guard(value, fallback: float, who: str, t: float, events: list) -> float:
    """A flow demand that is a finite number (numpy's scalars and 0-d arrays too; not a bool
    or a string, which ``float()`` would take), else ``fallback`` (noted in ``events``)."""
    v = math.nan
    if is_real(value) or (isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"):
        v = float(value)
    if math.isfinite(v):
        return v
    events.append(loop_event(t, "not_finite", who, value, fallback))
    return fallback


def run_closed_loop(sim: Simulator, *, controller=None, estimator=None, open_loop_reflux: float | None = None,
                    progress=None, lane: str = "auto") -> ProductionOutcome:
    """The built-in loop over ``sim`` (started with :meth:`Simulator.reset`) to its end.

    At every sample: the estimator advances to the reading, the level loop sets the
    distillate, the controller the reflux (``controller`` None: open loop at
    ``open_loop_reflux``); a demand that is not a number is held, a controller that falls
    back is reported (events).  ``progress(fraction)`` is called every 200 samples.

    Parameters
    ----------
    sim : Simulator
        At t_p, just after :meth:`Simulator.reset`.
    controller, estimator : objects with ``start`` and ``update``, or None
        The reflux controller and the estimator it reads (protocols of
        :mod:`batchstill.control.base` and :mod:`batchstill.estimation.base`).
    open_loop_reflux : float, optional
        The reflux [mol/min] without a controller, and the bias a controller starts from.
    progress : callable, optional
        ``progress(fraction)``, told how far the loop is.
    lane : {"auto", "python", "compiled"}
        ``"auto"``: the compiled loop where it stands in for the objects given
        (:func:`batchstill.simulation.compiled.supported`), else the Python loop.

    Returns
    -------
    ProductionOutcome
        The plant, the samples, the message that ended the batch early (None), the
        controller's fallbacks and the events.
    """
    meas = sim.measurement
    est = estimator.start(meas) if estimator is not None else None
    if controller is not None:
        controller.start(meas, est, sim.setpoint, open_loop_reflux if open_loop_reflux is not None else 0.0)
    if lane not in ("auto", "python", "compiled"):
        raise ValueError(f"lane = {lane!r} is not one of ('auto', 'python', 'compiled')")
    from . import compiled

    if lane != "python" and compiled.supported(sim, controller, estimator):
        if progress is not None:
            progress(0.0)
        compiled.run(sim, controller, estimator, open_loop_reflux, est)
    elif lane == "compiled":
        raise ValueError("the compiled lane runs the built-in controllers and estimators on CVODE only")
    else:
        _python_lane(sim, controller, estimator, open_loop_reflux, est, progress)
    fallbacks = getattr(controller, "fallbacks", 0) if controller is not None else 0
    fallbacks += sum(e.kind == "not_finite" for e in sim.events)
    return ProductionOutcome(sim.plant, sim.samples(), sim.message, fallbacks, list(sim.events), status=sim.status)


def _python_lane(sim: Simulator, controller, estimator, open_loop_reflux, est, progress) -> None:
    """:func:`run_closed_loop`'s samples in Python (any controller and estimator); a failure of
    either ends the run with its data kept and a ``failed`` event."""
    events = sim.events
    meas = sim.measurement
    est_valid, in_fallback = True, False
    name = getattr(controller, "name", "controller")
    try:
        while not sim.done:
            k = sim.k
            if progress is not None and k % 200 == 0:
                progress(k / sim.n_samples)
            t0 = meas.t
            if k > 0 and estimator is not None:
                est = estimator.update(meas)
            if est is not None and est.valid != est_valid:
                est_valid = est.valid
                events.append(loop_event(t0, "estimate_valid" if est_valid else "estimate_invalid", "estimator"))
            D = _guard(sim.level_demand(), sim.last_demand[1] if sim.last_demand else sim.operation.distillate_flow,
                       "level controller", t0, events)
            if sim._level_cache is not None:
                sim._level_cache = (sim._level_cache[0], D)
            if controller is None:
                R = open_loop_reflux
            else:
                R, in_fallback = _reflux_demand(sim, controller, meas.with_flows(meas.R, D), est, open_loop_reflux,
                                                in_fallback)
            meas = sim.step(R, estimate=est)
        if estimator is not None and sim.message is None:
            est = estimator.update(meas)
        sim.annotate(est if sim.message is None else None)
    except IntegrationError:
        pass
    except Exception as err:  # a failure in a controller or estimator: the run ends here, its data kept
        from ..interrupts import interrupt_in

        if (stop := interrupt_in(err)) is not None:  # an interrupt is not a failure of the run
            raise stop from None
        msg = f"run failed at t = {sim.t:.4f} min: {type(err).__name__}: {err}"
        sim.message, sim.status = msg, RunStatus.FAILED
        events.append(Event(sim.t, "failed", name if controller is not None else "loop", msg))


def _reflux_demand(sim: Simulator, controller, meas: Measurement, est, open_loop_reflux, in_fallback: bool):
    """``(R, in_fallback)``: the controller's reflux [mol/min] at this sample (a demand that is
    not a number held), and whether it is falling back now; a change of that is an event."""
    t0, name = meas.t, getattr(controller, "name", "controller")
    before = getattr(controller, "fallbacks", 0)
    R = _guard(controller.update(meas, est, sim.setpoint, sim.dt),
               sim.last_demand[0] if sim.last_demand else open_loop_reflux, "reflux controller", t0, sim.events)
    fell_back = getattr(controller, "fallbacks", 0) > before
    if fell_back and not in_fallback:
        sim.events.append(loop_event(t0, "fallback", name, R))
    elif in_fallback and not fell_back:
        sim.events.append(loop_event(t0, "recovered", name))
    return R, fell_back
