"""The production phase: sampled-data loop of sensors, estimator, controllers and plant.

At every sample ``t_k = t_p + k dt`` (paper section 5: controllers and estimator switched on at
t_p)::

    measurement = sensors.read(plant)                 # temperatures -> sensor model; metered R, D
    estimate = estimator.update(measurement)          # observer from t_(k-1) to t_k
    D = level.update(measurement)                     # drum level PI (paper eq. 27)
    R = controller.update(measurement', estimate)     # GMC, PI, a user's, or fixed (open loop);
                                                      # measurement' carries the new D
    plant.advance(t_k + dt, inputs)

Actuation: ``"ramp"`` (default) moves each demanded flow linearly from its previous value to
the new one over the sample (a valve or pump stroking over the sample time), so the inputs are
continuous and the integrator carries its history from sample to sample; ``"hold"`` applies
the new value at once and holds it (zero-order hold), re-initialising the integrator at every
sample.  Both converge to the continuous-time controller as ``dt`` -> 0; "hold" is about four
times slower (every jump excites the fast tray hydraulics).  The switch to production at t_p is
always a jump.

Disturbances (heat input, efficiency, pressure) take effect at their own times: the plant
segment is split there, the controllers still act only at the samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..column.config import Operation
from ..column.layout import make_inputs
from ..control.base import Controller
from ..control.pi import PIController
from ..estimation.base import Estimator
from ..signals import Estimate
from .engine import BatchStopped, Plant
from .integrators import IntegrationError
from .schedule import Schedule, value_at
from .sensors import Sensors

SAMPLE_COLUMNS = ("x_D_sp", "x_D_meas", "x_B_meas", "x_1_meas", "x_NT_meas", "T_D_meas_K", "T_B_meas_K",
                  "T_1_meas_K", "T_NT_meas_K", "Vy_hat", "kB_hat", "x_D_hat", "x_B_hat", "estimate_valid", "R_cmd", "D_cmd")


@dataclass
class ProductionOutcome:
    """A production run: the plant (with every recorded row), the per-sample records and how
    it ended."""

    plant: Plant
    samples: pd.DataFrame
    message: str | None = None
    controller_fallbacks: int = 0
    events: list = field(default_factory=list)
    meta: dict = field(default_factory=dict)

    def timeseries(self) -> pd.DataFrame:
        """Plant rows with the sample columns joined on time (NaN before production)."""
        ts = self.plant.result().timeseries
        if len(self.samples) == 0:
            for c in SAMPLE_COLUMNS:
                ts[c] = np.nan
            return ts
        s = self.samples.set_index("t_min")
        key = ts["t_min"].round(9)
        s.index = s.index.round(9)
        s = s[~s.index.duplicated(keep="last")]
        for c in SAMPLE_COLUMNS:
            ts[c] = key.map(s[c]).to_numpy(dtype=float)
        return ts


def _grid(t_p: float, t_end: float, dt: float) -> np.ndarray:
    n = int(round((t_end - t_p) / dt))
    if not math.isclose(t_p + n * dt, t_end, rel_tol=0, abs_tol=1e-9):
        raise ValueError(f"production from {t_p} to {t_end} min is not a whole number of samples of {dt} min")
    return t_p + dt * np.arange(n + 1)


ACTUATIONS = ("ramp", "hold")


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
    if actuation not in ACTUATIONS:
        raise ValueError(f"actuation = {actuation!r} is not one of {ACTUATIONS}")
    col = plant.column
    t_p = plant.t
    grid = _grid(t_p, t_end, dt)
    changes = [t for t in schedule.change_times() if t_p < t < t_end]  # input jumps: restart there
    sensors = Sensors(col, schedule.noise, schedule.faults)

    def inputs_at(t, start, end, ramp):
        return make_inputs(heat_input=value_at(schedule.heat_input, t, operation.heat_input),
                           pressure=value_at(schedule.pressure, t, col.pressure),
                           efficiency=value_at(schedule.efficiency, t, col.murphree_efficiency),
                           reflux=start[0], distillate=start[1], reflux_end=end[0],
                           distillate_end=end[1], ramp=ramp, production=True)

    def read(t):
        q_true = value_at(schedule.heat_input, t, operation.heat_input)
        return sensors.read(t, plant.y, value_at(schedule.pressure, t, col.pressure),
                            q_true if schedule.heat_input_told else operation.heat_input)

    rows = []

    def record(meas, sp, est: Estimate | None, cmd=(math.nan, math.nan)):
        rows.append((meas.t, sp, meas.x_D, meas.x_B, meas.x_1, meas.x_NT, meas.T_D, meas.T_B, meas.T_1, meas.T_NT,
                     *((est.Vy, est.k_B, est.x_D, est.x_B, float(est.valid)) if est is not None
                       else (np.nan,) * 5), *cmd))

    R0 = open_loop_reflux if controller is None else None
    R_prev, D_prev, V_prev = plant.last_flows()
    demand = None  # flows demanded at the end of the previous sample
    events: list[str] = []
    est_valid = True
    in_fallback = False
    message = None
    for k in range(len(grid)):
        t0 = grid[k]
        if progress is not None and k % 200 == 0:
            progress(k / (len(grid) - 1))
        sp = value_at(schedule.setpoint, t0, math.nan)
        meas = read(t0).with_flows(R_prev, D_prev)._replace(V_NT=V_prev)
        if k == 0:
            est = estimator.start(meas) if estimator is not None else None
            level.start(meas, est, meas.m_D, operation.distillate_flow)
            level_sp = meas.m_D
            if controller is not None:
                controller.start(meas, est, sp, open_loop_reflux if open_loop_reflux is not None else 0.0)
        elif estimator is not None:
            est = estimator.update(meas)
        if k == len(grid) - 1:
            record(meas, sp, est)
            break
        if est is not None and est.valid != est_valid:
            est_valid = est.valid
            events.append(f"t = {t0:.2f} min: estimate {'valid again' if est_valid else 'invalid (missing reading or diverged)'}")
        D = _guard(level.update(meas, est, level_sp, dt), demand[1] if demand else operation.distillate_flow,
                   "level controller", t0, events)
        if controller is None:
            R = R0
        else:
            before = getattr(controller, "fallbacks", 0)
            R = _guard(controller.update(meas.with_flows(R_prev, D), est, sp, dt),
                       demand[0] if demand else open_loop_reflux, "reflux controller", t0, events)
            fell_back = getattr(controller, "fallbacks", 0) > before
            if fell_back and not in_fallback:
                events.append(f"t = {t0:.2f} min: {getattr(controller, 'name', 'controller')} fell back to a safe "
                              f"reflux of {R:.2f} mol/min (estimate or reading not usable)")
            elif in_fallback and not fell_back:
                events.append(f"t = {t0:.2f} min: {getattr(controller, 'name', 'controller')} back on its law")
            in_fallback = fell_back
        if reflux_ceiling and R > meas.V_NT:
            R = meas.V_NT
        if level_feedforward and math.isfinite(meas.V_NT):
            D = min(max(D - operation.distillate_flow + meas.V_NT - R, level.limits.low), level.limits.high)
        record(meas, sp, est, (R, D))
        t1 = grid[k + 1]
        ramped = actuation == "ramp" and demand is not None
        start = demand if ramped else (R, D)
        demand = (R, D)
        jump_at_t0 = any(abs(c - t0) < 1e-9 for c in changes)  # a disturbance on the sample grid
        try:
            t, continuous = t0, ramped and not jump_at_t0
            for tc in [c for c in changes if t0 < c < t1] + [t1]:
                plant.advance(tc, inputs_at(t, start, (R, D), (t0, t1)), tc - t, continuous=continuous)
                t, continuous = tc, False  # a disturbance is a jump: restart after it
        except (BatchStopped, IntegrationError) as err:
            if isinstance(err, IntegrationError):
                plant.stop_time, plant.stop_reason = err.t, str(err)
            message = str(err)
            break
        R_prev, D_prev, V_prev = plant.last_flows()
    samples = pd.DataFrame(rows, columns=("t_min",) + SAMPLE_COLUMNS)
    fallbacks = getattr(controller, "fallbacks", 0) if controller is not None else 0
    fallbacks += sum("not a finite number" in e for e in events)
    return ProductionOutcome(plant, samples, message, fallbacks, events)


def _guard(value, fallback: float, who: str, t: float, events: list) -> float:
    """A flow demand that is a finite number, else ``fallback`` (noted in ``events``)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if math.isfinite(v):
        return v
    events.append(f"t = {t:.2f} min: {who} output {value!r} is not a finite number; held {fallback:.2f} mol/min")
    return fallback
