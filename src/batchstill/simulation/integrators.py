"""Stiff integrators for the column: SUNDIALS CVODE with the compiled kernel (fast path) and
:func:`scipy.integrate.solve_ivp` BDF with the numpy model (reference path).

Both follow one contract (:class:`Integrator`): the inputs ``u`` are held constant over a
segment; :meth:`~Integrator.segment` integrates from ``(t0, y0)`` through the output times and
stops early at a stop event (a tray dries out, the still runs dry).  The integrator is always
re-initialised at the start of a segment (phase switches, input changes), which keeps the
multistep history from straddling a discontinuity.
"""

from __future__ import annotations

import math

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..column.config import Column
from ..column.layout import pack_parameters
from ..twins import compiled_twin
from ..validation import is_finite, plain_number

STOP_REASONS = ("a tray dried out", "the still ran dry")


@dataclass(frozen=True)
class Tolerances:
    """Integration accuracy: relative tolerance [-] and absolute tolerance [mol].

    Attributes
    ----------
    rtol : float
        Relative tolerance [-], in [1e-14, 1e-2].
    atol : float
        Absolute tolerance [mol], in [1e-14, 1e-2].
    """

    rtol: float = 1e-6
    atol: float = 1e-6

    def __post_init__(self) -> None:
        for name in ("rtol", "atol"):
            v = plain_number(getattr(self, name))  # a numpy float is kept as the float it equals
            if not (is_finite(v) and 1e-14 <= v <= 1e-2):
                raise ValueError(f"Tolerances.{name} = {v!r} is outside the allowed range [1e-14, 1e-2]")
            object.__setattr__(self, name, float(v))


@dataclass
class SegmentResult:
    """Output of one segment: times ``t`` [min], states ``y`` (rows are times), and the stop.

    ``stop`` is ``None`` if the segment reached its last output time, otherwise the index into
    :data:`STOP_REASONS`; the last row of ``t``/``y`` is then the state at the event.
    """

    t: np.ndarray
    y: np.ndarray
    stop: int | None = None


class IntegrationError(RuntimeError):
    """The solver failed; ``t`` and ``y`` are the last good time and state.

    Parameters
    ----------
    message : str
        What failed, with the time.
    t : float
        The last good time [min].
    y : numpy.ndarray
        The last good state.
    """

    def __init__(self, message: str, t: float, y: np.ndarray):
        super().__init__(message)
        self.t = t
        self.y = y


class Integrator(Protocol):
    """What the simulation loop needs from an integrator."""

    def segment(self, t0: float, y0: np.ndarray, u: np.ndarray, t_out: np.ndarray, *,
                continuous: bool = False) -> SegmentResult:
        """Integrate with inputs ``u`` from ``(t0, y0)`` through ``t_out`` (increasing, > t0).

        ``continuous`` promises that ``u`` joins the previous segment's inputs without a jump
        (a ramp that starts where the last one ended) and that ``(t0, y0)`` is where the last
        segment ended; an integrator may then carry its history on instead of restarting.
        """
        ...


@compiled_twin("segment")
class CvodeIntegrator:
    """SUNDIALS CVODE (BDF, Newton iteration) with the compiled right-hand side, stop events,
    structured Jacobian and banded linear solver as C callbacks
    (:mod:`batchstill.simulation.sundials`, :mod:`batchstill.column.structured`).

    Re-initialised at every segment unless the segment is ``continuous``.
    """

    name = "cvode"

    def __init__(self, column: Column, tolerances: Tolerances = Tolerances(), max_step: float = 0.0):
        from .sundials import Solver

        self.params = pack_parameters(column)
        self.solver = Solver(self.params, 2 * column.n_stages + 2, rtol=tolerances.rtol, atol=tolerances.atol,
                             max_step=max_step)
        self._t_last: float | None = None
        self.restarts = 0

    @property
    def continues_from(self) -> float | None:
        """Where the solver's history ends [min] (a ``continuous`` segment from there carries it
        on), or None when the next segment restarts it."""
        return self._t_last

    def carried_on_to(self, t: float | None) -> None:
        """Record that the solver was advanced elsewhere (the compiled loop drives the same
        solver) and its history now ends at ``t`` [min] (None: at a restart or a stop)."""
        self._t_last = None if t is None or not math.isfinite(t) else float(t)

    def segment(self, t0, y0, u, t_out, *, continuous=False) -> SegmentResult:
        from .sundials import flag_message

        t_out = np.asarray(t_out, dtype=float)
        self.solver.set_inputs(np.asarray(u, dtype=float))
        reinit = not (continuous and self._t_last == t0)
        if reinit:
            self.restarts += 1
        t, y, stop, flag = self.solver.segment(t0, y0, t_out, reinit)
        if flag < 0:
            self._t_last = None
            tl = float(t[-1]) if len(t) else float(t0)
            yl = y[-1].copy() if len(t) else np.array(y0, dtype=float)
            raise IntegrationError(f"CVODE failed after t = {tl:.4f} min: {flag_message(flag)}", tl, yl)
        self._t_last = None if stop >= 0 else float(t[-1])
        return SegmentResult(t=t, y=y, stop=None if stop < 0 else stop)


class ScipyIntegrator:
    """:func:`scipy.integrate.solve_ivp` (BDF, finite-difference Jacobian) on the numpy model."""

    name = "scipy"

    def __init__(self, column: Column, tolerances: Tolerances = Tolerances(), max_step: float = np.inf):
        from ..column.model import ReferenceModel

        self.column = column
        self.model = ReferenceModel(column)
        self.tol = tolerances
        self.max_step = max_step if max_step > 0 else np.inf

    def segment(self, t0, y0, u, t_out, *, continuous=False) -> SegmentResult:
        from scipy.integrate import solve_ivp

        col = self.column
        u = np.array(u, dtype=float)
        t_out = np.asarray(t_out, dtype=float)

        def tray_dry(t, y, u):
            return np.min(y[1:col.n_trays + 1]) - col.tray_dry_holdup

        def still_dry(t, y, u):
            return y[0] - col.still_dry_holdup

        for ev in (tray_dry, still_dry):
            ev.terminal, ev.direction = True, -1
        try:
            sol = solve_ivp(self.model, (t0, t_out[-1]), np.asarray(y0, dtype=float), method="BDF",
                            t_eval=t_out, args=(u,), rtol=max(self.tol.rtol, 100 * np.finfo(float).eps), atol=self.tol.atol,
                            events=(tray_dry, still_dry), max_step=self.max_step)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
            # e.g. a right-hand side that is not finite makes the BDF Jacobian fail
            raise IntegrationError(f"solve_ivp failed after t = {float(t0):.4f} min: {err}", float(t0),
                                   np.array(y0, dtype=float)) from None
        # solve_ivp leaves t and y as empty lists when it fails before the first output time
        t, y = np.asarray(sol.t, dtype=float), np.asarray(sol.y, dtype=float).reshape(len(y0), -1).T
        if sol.status == -1:
            tl = float(t[-1]) if t.size else float(t0)
            yl = y[-1].copy() if t.size else np.array(y0, dtype=float)
            raise IntegrationError(f"solve_ivp failed after t = {tl:.4f} min: {sol.message}", tl, yl)
        stop = None
        if sol.status == 1:
            stop = next(i for i, te in enumerate(sol.t_events) if te.size)
            t = np.append(t, sol.t_events[stop][-1])
            y = np.vstack([y, sol.y_events[stop][-1]])
        return SegmentResult(t=t, y=y, stop=stop)


INTEGRATORS = {"cvode": CvodeIntegrator, "scipy": ScipyIntegrator}


def make_integrator(name: str, column: Column, tolerances: Tolerances = Tolerances()) -> Integrator:
    """The integrator called ``name`` (``"cvode"`` fast path, ``"scipy"`` reference path)."""
    try:
        cls = INTEGRATORS[name]
    except KeyError:
        raise ValueError(f"integrator = {name!r} is not one of {sorted(INTEGRATORS)}") from None
    return cls(column, tolerances)
