"""The built-in closed loop over a :class:`~batchstill.simulation.simulator.Simulator`: the
compiled lane where it stands in for the controller and estimator
(:mod:`batchstill.simulation.compiled`), the Python lane for any other.  Both loop over the
same compiled per-sample steps (:mod:`batchstill.simulation.steps`) and the Simulator's loop
record; the Python lane calls the user's estimator and controller between them."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..signals import Measurement
from ..validation import is_real
from .events import EV_LEVEL_NAN, EV_REFLUX_NAN, EVENT_KIND, Event, RunStatus, event_source, loop_event
from .integrators import IntegrationError
from .outcome import ProductionOutcome
from .steps import fallback_event, held_distillate, held_reflux, validity_event

if TYPE_CHECKING:
    from .simulator import Simulator


def _guard(value, fallback: float, code: int, controller: str, t: float, events: list) -> float:
    """A flow demand that is a finite number (numpy's scalars and 0-d arrays too; not a bool
    or a string, which ``float()`` would take), else ``fallback`` (event ``code`` noted in
    ``events``)."""
    v = math.nan
    if is_real(value) or (isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"):
        v = float(value)
    if math.isfinite(v):
        return v
    events.append(loop_event(t, EVENT_KIND[code], event_source(code, controller), value, fallback))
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
    """:func:`run_closed_loop`'s samples in Python (any controller and estimator) between the
    compiled steps of :mod:`batchstill.simulation.steps`; a failure of either ends the run with
    its data kept and a ``failed`` event."""
    events, rec = sim.events, sim.loop_record
    meas = sim.measurement
    name = getattr(controller, "name", "controller")
    open_R = float(open_loop_reflux) if open_loop_reflux is not None else 0.0
    try:
        while not sim.done:
            k = sim.k
            if progress is not None and k % 200 == 0:
                progress(k / sim.n_samples)
            t0 = meas.t
            if k > 0 and estimator is not None:
                est = estimator.update(meas)
            if est is not None and (code := validity_event(rec, bool(est.valid))) >= 0:
                events.append(loop_event(t0, EVENT_KIND[code], event_source(code, name)))
            D = _guard(sim.level_demand(), held_distillate(rec, float(sim.operation.distillate_flow)),
                       EV_LEVEL_NAN, name, t0, events)
            sim.hold_level_demand(D)
            if controller is None:
                R = open_loop_reflux
            else:
                R = _reflux_demand(sim, controller, meas.with_flows(meas.R, D), est, open_R, name)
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


def _reflux_demand(sim: Simulator, controller, meas: Measurement, est, open_R: float, name: str) -> float:
    """The controller's reflux [mol/min] at this sample (a demand that is not a number held),
    and the event of its falling back or recovering."""
    t0 = meas.t
    before = getattr(controller, "fallbacks", 0)
    R = _guard(controller.update(meas, est, sim.setpoint, sim.dt), held_reflux(sim.loop_record, open_R),
               EV_REFLUX_NAN, name, t0, sim.events)
    if (code := fallback_event(sim.loop_record, getattr(controller, "fallbacks", 0) > before)) >= 0:
        sim.events.append(loop_event(t0, EVENT_KIND[code], name, R))
    return R
