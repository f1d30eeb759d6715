"""What the closed loop records at each sample and reports as it happens, the same in the
Python lane and the compiled one."""

from __future__ import annotations

import enum
from dataclasses import dataclass


class RunStatus(str, enum.Enum):
    """How a run ended: ``ok`` (to its end), ``stopped`` (a physical stop event ended the batch:
    a tray dried out, the still ran dry; a result) or ``failed`` (the solver, an estimator or a
    controller failed, or the startup reached t_p with no vapour at the top)."""

    OK = "ok"
    STOPPED = "stopped"
    FAILED = "failed"

    @staticmethod
    def worst(statuses) -> "RunStatus":
        """``failed`` over ``stopped`` over ``ok`` (``ok`` for none).

        Parameters
        ----------
        statuses : iterable of RunStatus
            The runs' statuses.

        Returns
        -------
        RunStatus
            The worst of them.
        """
        order = (RunStatus.OK, RunStatus.STOPPED, RunStatus.FAILED)
        return max(statuses, key=order.index, default=RunStatus.OK)

#: The per-sample columns of the time series (besides the plant's).
SAMPLE_COLUMNS = ("x_D_sp", "x_D_meas", "x_B_meas", "x_1_meas", "x_NT_meas", "T_D_meas_K", "T_B_meas_K",
                  "T_1_meas_K", "T_NT_meas_K", "P_meas_Pa", "Vy_hat", "kB_hat", "x_D_hat", "x_B_hat", "estimate_valid",
                  "R_cmd", "D_cmd")


@dataclass(frozen=True)
class Event:
    """Something that happened during production, at time ``t`` [min].

    ``kind``: ``"estimate_invalid"``, ``"estimate_valid"``, ``"fallback"`` (a controller holds a
    safe output), ``"recovered"`` (it is back on its law), ``"not_finite"`` (a demand that is
    not a number was held), ``"stopped"`` (a physical stop event ended the batch) or
    ``"failed"`` (the solver failed).

    Attributes
    ----------
    t : float
        When [min].
    kind : str
        What (above).
    source : str
        Who: ``"estimator"``, the controller's name, ``"plant"``, ``"solver"``.
    message : str
        In words.
    """

    t: float
    kind: str
    source: str
    message: str

    def __str__(self) -> str:
        return f"t = {self.t:.2f} min: {self.message}"


_EVENT_TEXT = {
    "estimate_invalid": "estimate invalid (missing reading or diverged)",
    "estimate_valid": "estimate valid again",
    "fallback": "{who} fell back to a safe reflux of {value:.2f} mol/min (estimate or reading not usable)",
    "recovered": "{who} back on its law",
    "not_finite": "{who} output {value!r} is not a finite number; held {fallback:.2f} mol/min",
}


#: The codes of the loop's events, as the compiled steps return them
#: (:mod:`batchstill.simulation.steps`), and their kinds.
EV_INVALID, EV_VALID, EV_FALLBACK, EV_RECOVERED, EV_LEVEL_NAN, EV_REFLUX_NAN = range(6)
EVENT_KIND = {EV_INVALID: "estimate_invalid", EV_VALID: "estimate_valid", EV_FALLBACK: "fallback",
              EV_RECOVERED: "recovered", EV_LEVEL_NAN: "not_finite", EV_REFLUX_NAN: "not_finite"}


def event_source(code: int, controller: str) -> str:
    """Who an event of code ``code`` comes from (``controller``: the reflux controller's name)."""
    return {EV_INVALID: "estimator", EV_VALID: "estimator", EV_LEVEL_NAN: "level controller",
            EV_REFLUX_NAN: "reflux controller"}.get(code, controller)


def loop_event(t: float, kind: str, who: str, value=None, fallback=None) -> Event:
    """An event of the built-in loop, worded the same by both lanes (Python and compiled)."""
    return Event(t, kind, who, _EVENT_TEXT[kind].format(who=who, value=value, fallback=fallback))
