"""The simulation engine: the plant advanced between events with piecewise-constant inputs.

:class:`Plant` owns the state of one batch (time, state vector, inputs in force) and records
every output row.  Phases (total-reflux startup, production) and control samples are
successive calls of :meth:`Plant.advance`; the integrator is re-initialised at each call, so
an input change or a phase switch is never smoothed over.  A stop event (a tray dries out, the
still runs dry) ends the batch: :attr:`Plant.stopped` tells why and when, and everything up to
the event is kept.
"""

from __future__ import annotations


import numpy as np

from ..column.config import Charge, Column, Operation
from ..column.layout import N_INPUTS, make_inputs, pack_parameters
from ..column.startup import initial_state
from ..validation import is_finite
from .integrators import STOP_REASONS, IntegrationError, Tolerances, make_integrator
from .result import SimulationResult, algebraic_block, conservation_errors, table_names


#: Most output rows one call may record (a guard against asking for terabytes).
MAX_ROWS = 2_000_000
#: Longest simulated time [min].
MAX_TIME = 1e5


def _check_time(label: str, t) -> None:
    if not (is_finite(t) and 0 <= t <= MAX_TIME):
        raise ValueError(f"{label} = {t!r} min is outside the allowed range [0, {MAX_TIME:g}] min")


class BatchStopped(Exception):
    """Raised by :meth:`Plant.advance` after a physical stop event; the plant keeps its data."""


class Plant:
    """One batch of one column, advanced in segments of constant inputs.

    Parameters
    ----------
    column, charge : Column, Charge
        The column and its charge (the state at t = 0: the charge at its bubble point).
    integrator : {"cvode", "scipy"}
        The fast path or the reference.
    tolerances : Tolerances
        Integration accuracy.

    Attributes
    ----------
    integrator_name : str
        The ``integrator`` it was made with (``integrator`` is the integrator itself).
    tolerances : Tolerances
        As given.
    """

    def __init__(self, column: Column, charge: Charge, *, integrator: str = "cvode",
                 tolerances: Tolerances = Tolerances()):
        self.column = column
        self.charge = charge
        self.integrator = make_integrator(integrator, column, tolerances)
        self.integrator_name, self.tolerances = integrator, tolerances
        self._params = pack_parameters(column)
        self.t = 0.0
        self.y = initial_state(column, charge)
        self._t = [np.array([0.0])]
        self._y = [self.y[None, :].copy()]
        self._u: list[np.ndarray] = []
        # per recorded chunk: the internals (out, scal) of its rows if the compiled loop made
        # them while running, else None (computed when the table is made)
        self._int: list = [None]
        self.stop_time: float | None = None
        self.stop_reason: str | None = None

    @property
    def stopped(self) -> bool:
        return self.stop_reason is not None

    def advance(self, t_next: float, u: np.ndarray, output_interval: float, *,
                continuous: bool = False) -> np.ndarray:
        """Integrate to ``t_next`` with inputs ``u``, recording every ``output_interval`` [min].

        ``continuous``: ``u`` joins the previous inputs without a jump (the integrator may carry
        its history on).  Returns the state at ``t_next``.  Raises :class:`BatchStopped` at a stop event and
        re-raises :class:`IntegrationError` (with time and state) if the solver fails.
        """
        if self.stopped:
            raise BatchStopped(self.stop_reason)
        _check_time("t_next", t_next)
        if not t_next > self.t:
            raise ValueError(f"t_next = {t_next} must be after the current time {self.t}")
        if not (is_finite(output_interval) and output_interval > 0):
            raise ValueError(f"output_interval = {output_interval!r} min must be a positive number")
        rows = (t_next - self.t) / output_interval
        if rows > MAX_ROWS:
            raise ValueError(f"{rows:.3g} output rows of {output_interval} min from {self.t} to {t_next} min are more "
                             f"than the {MAX_ROWS:,} allowed; choose a larger output_interval")
        n = max(1, int(np.ceil(rows - 1e-9)))
        t_out = np.linspace(self.t, t_next, n + 1)[1:] if n > 1 else np.array([t_next])
        seg = self.integrator.segment(self.t, self.y, u, t_out, continuous=continuous)
        u_row = np.array(u, dtype=float)[None, :]
        u_rows = u_row if len(seg.t) == 1 else np.repeat(u_row, len(seg.t), axis=0)
        if not self._u:  # the inputs in force at t = 0 are the first segment's
            self._u.append(u_row)
        self._t.append(seg.t)
        self._y.append(seg.y)
        self._u.append(u_rows)
        self._int.append(None)
        self.t = float(seg.t[-1])
        self.y = seg.y[-1].copy()
        if seg.stop is not None:
            self.stop_time = self.t
            self.stop_reason = STOP_REASONS[seg.stop]
            raise BatchStopped(f"batch stopped at t = {self.t:.3f} min: {self.stop_reason}")
        return self.y

    @property
    def params(self) -> np.ndarray:
        """The packed column and mixture constants the kernels read (read-only by contract)."""
        return self._params

    @property
    def inputs(self) -> np.ndarray:
        """The input vector in force now (:mod:`batchstill.column.layout`)."""
        return self._u[-1][-1]

    def append_record(self, t: np.ndarray, y: np.ndarray, u: np.ndarray, internals=None) -> None:
        """Add rows computed elsewhere (the compiled loop) to the plant's record: times ``t``
        [min], states ``y``, inputs ``u`` and, if computed, the internal flows
        ``(rows, scalars)``; the plant is then at the last row."""
        self._t.append(t)
        self._y.append(y)
        self._u.append(u)
        self._int.append(internals)
        self.t, self.y = float(t[-1]), y[-1].copy()

    def clone(self) -> "Plant":
        """An independent copy (own integrator) at the same time and state, with the same record;
        used to run several controllers from one startup on identical conditions."""
        other = Plant.__new__(Plant)
        other.column, other.charge = self.column, self.charge
        other.integrator = make_integrator(self.integrator_name, self.column, self.tolerances)
        other.integrator_name, other.tolerances = self.integrator_name, self.tolerances
        other._params = self._params
        other.t, other.y = self.t, self.y.copy()
        other._t, other._y, other._u = list(self._t), list(self._y), list(self._u)
        other._int = list(self._int)
        other.stop_time, other.stop_reason = self.stop_time, self.stop_reason
        return other

    def last_flows(self) -> tuple[float, float, float]:
        """Reflux, distillate and condensate flows [mol/min] at the current time: R and D as
        delivered (after the drum limit; R = V_NT and D = 0 at total reflux), what the flow
        meters read, and the condensate V_NT = R + D + dm_D/dt (the drum balance)."""
        from ..column.layout import I_V, S_D, S_R

        if not self._u:
            raise RuntimeError("no segment has run yet")
        out, scal = self.internals_now()
        return float(scal[S_R]), float(scal[S_D]), float(out[I_V, self.column.n_trays])

    def internals_now(self, u: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(out, scal)`` of :func:`batchstill.column.kernel.internals` at the current time and
        state, with the inputs in force (the last segment's; ``u`` if given)."""
        from ..column import kernel
        from ..column.layout import N_INTERNAL_ROWS

        out = np.empty((N_INTERNAL_ROWS, self.column.n_stages))
        scal = np.empty(4)
        kernel.internals(self.t, self.y, self._u[-1][-1] if u is None else u, self._params, out, scal)
        return out, scal

    def conservation(self) -> dict:
        """Relative drift of total and ethanol moles over everything recorded (no table built)."""
        return conservation_errors(self.column, self.charge, np.vstack(self._y))

    def states(self) -> tuple[np.ndarray, np.ndarray]:
        """Every recorded time [min] and state (rows), without the table's algebraic values."""
        return np.concatenate(self._t), np.vstack(self._y)

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        """Everything recorded so far as ``(block, states)``: the values of the time series
        (rows x :func:`~batchstill.simulation.result.table_names`) and the states, without a
        table (:meth:`result` wraps them)."""
        t = np.concatenate(self._t)
        y = np.vstack(self._y)
        u = np.vstack(self._u) if self._u else np.zeros((len(t), N_INPUTS))
        from ..column import kernel
        from ..column.layout import N_INTERNAL_ROWS

        out, scal = np.empty((len(t), N_INTERNAL_ROWS, self.column.n_stages)), np.empty((len(t), 4))
        if any(i is not None for i in self._int):  # reuse what the compiled loop computed
            r = 0
            for tt, yy, uu, done in zip(self._t, self._y, self._u, self._int):
                k = len(tt)
                if done is None:
                    kernel.internals_rows(tt, yy, uu, self._params, out[r:r + k], scal[r:r + k])
                else:
                    out[r:r + k], scal[r:r + k] = done
                r += k
        else:
            kernel.internals_rows(np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(y, dtype=float),
                                  np.ascontiguousarray(u, dtype=float), self._params, out, scal)
        internals = (out, scal)
        return algebraic_block(self.column, t, y, u, internals), y

    def result(self, meta: dict | None = None) -> SimulationResult:
        """Everything recorded so far as a :class:`SimulationResult`."""
        import pandas as pd

        block, y = self.table()
        table = pd.DataFrame(block, columns=table_names(self.column))
        return SimulationResult(self.column, self.charge, table, y, self.stop_time,
                                self.stop_reason, dict(meta or {}))


def startup_inputs(column: Column, operation: Operation) -> np.ndarray:
    """Inputs of the conventional total-reflux startup (R = V_NT, D = 0)."""
    return make_inputs(heat_input=operation.heat_input, pressure=column.pressure,
                       efficiency=column.murphree_efficiency, production=False)


def simulate_startup(column: Column = Column(), charge: Charge = Charge(),
                     operation: Operation = Operation(), *, t_end: float | None = None,
                     output_interval: float = 1.0, integrator: str = "cvode",
                     tolerances: Tolerances = Tolerances()) -> SimulationResult:
    """Total-reflux startup from the charge at its bubble point to ``t_end`` (default t_p).

    A stop event ends the run early; the result then says why (``stop_reason``).

    Parameters
    ----------
    column, charge, operation : Column, Charge, Operation
        The column, what is charged and how it is heated.
    t_end : float, optional
        End of the simulation [min] (default: ``operation.production_start``).
    output_interval : float
        Time between rows of the time series [min].
    integrator : {"cvode", "scipy"}
        The fast path or the reference.
    tolerances : Tolerances
        Integration accuracy.

    Returns
    -------
    SimulationResult
        The time series, and where and why the run ended.
    """
    t_end = operation.production_start if t_end is None else t_end
    _check_time("t_end", t_end)
    if not t_end > 0:
        raise ValueError(f"t_end = {t_end} min must be positive")
    for name, obj, cls in (("column", column, Column), ("charge", charge, Charge), ("operation", operation, Operation),
                           ("tolerances", tolerances, Tolerances)):
        if not isinstance(obj, cls):
            raise ValueError(f"{name} = {obj!r:.60} must be a {cls.__name__}")
    charge.check_fits(column)
    plant = Plant(column, charge, integrator=integrator, tolerances=tolerances)
    try:
        plant.advance(t_end, startup_inputs(column, operation), output_interval)
    except BatchStopped:
        pass
    except IntegrationError as err:
        plant.stop_time, plant.stop_reason = err.t, str(err)
    return plant.result({"integrator": integrator, "rtol": tolerances.rtol, "atol": tolerances.atol})
