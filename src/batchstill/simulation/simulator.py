"""A batch you can step: the production phase of a scenario, one control sample at a time.

In the spirit of do-mpc's simulator::

    sim = Simulator(get_scenario("fig8"))
    meas = sim.reset()                       # the total-reflux startup to t_p
    while not sim.done:
        R = my_controller(meas)              # anything: a PI, an MPC, an RL policy ...
        meas = sim.step(reflux=R)            # the level loop sets the distillate

:meth:`Simulator.step` applies the demanded flows over one sample (a ramp from the previous
demand or a hold, as the scenario says; the scenario's disturbances at their own times),
and returns what the instruments read at its end (:class:`~batchstill.signals.Measurement`).
The scenario's basic layer stays in the plant: the drum level loop sets the distillate unless
the caller does, and, where the scenario holds the drum, no reflux above the condensate is
applied.  :attr:`Simulator.data` is everything so far as one table; :meth:`true_state` is
the plant's true state, for analysis only.

:func:`run_closed_loop` is the built-in loop over a simulator (estimator, level loop,
controller with safe fallbacks, events); for the built-in controllers and estimators on CVODE
it runs in compiled code (:mod:`batchstill.simulation.compiled`, the same results to the last
bit), a user's own at Python speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from ..column.layout import I_V, I_X, I_Y, S_D, S_DRUM_LIMIT, S_KB, S_R, make_inputs
from ..signals import Estimate, Measurement
from ..validation import is_finite, is_integer
from .engine import BatchStopped, Plant, startup_inputs
from .events import SAMPLE_COLUMNS, Event, RunStatus
from .integrators import IntegrationError, Tolerances
from .outcome import ProductionOutcome, join_samples  # noqa: F401 - ProductionOutcome: importable from here
from .schedule import ACTUATIONS, StepSignal
from .sensors import Sensors
from .steps import L_D, L_HAVE, L_R, actuate, interval_end, new_record, segment_ends, take_demand



@dataclass(frozen=True)
class LoopSettings:
    """What the production phase needs besides the plant (all from a scenario)."""

    t_end: float
    dt: float
    level_gain: float
    level_integral_time: float
    distillate_max: float
    reflux_max: float
    reflux_ceiling: bool = False
    level_feedforward: bool = False
    actuation: str = "ramp"

    @classmethod
    def of(cls, scenario) -> "LoopSettings":
        c = scenario.control
        K, tau = c.level_pi
        return cls(t_end=scenario.t_end, dt=scenario.control_interval, level_gain=K, level_integral_time=tau,
                   distillate_max=c.distillate_max, reflux_max=scenario.operation.reflux_max,
                   reflux_ceiling=c.reflux_ceiling == "condensate", level_feedforward=c.level_feedforward,
                   actuation=scenario.actuation)


#: The largest reflux or distillate demand [mol/min] a step takes: a hundred times the largest
#: ``Operation.reflux_max``; what the drum cannot give is limited by its holdup.
MAX_DEMAND = 1e9

#: What a scenario holds that the simulator reads.
_SCENARIO_PARTS = ("column", "charge", "operation", "schedule", "control", "t_end", "control_interval")


def check_scenario(scenario, name: str = "scenario") -> None:
    """Refuse, naming the argument, what is not a scenario.

    Parameters
    ----------
    scenario : object
        The argument.
    name : str
        Its name, for the message.

    Raises
    ------
    TypeError
        ``scenario`` lacks a part of a :class:`~batchstill.scenarios.Scenario`.
    """
    if isinstance(scenario, type) or not all(hasattr(scenario, part) for part in _SCENARIO_PARTS):
        raise TypeError(f"{name} = {scenario!r} must be a Scenario (batchstill.scenarios.get_scenario('fig8') "
                        "gives a built-in one, batchstill.configfile.load_scenario(path) one of a TOML file)")


class Simulator:
    """The production phase of ``scenario`` as a plant you can step (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        A production scenario (``kind`` "estimator" or "control"); its startup runs at
        :meth:`reset`.
    integrator : {"cvode", "scipy"}
        The fast path or the reference path.
    tolerances : Tolerances
    """

    def __init__(self, scenario, *, integrator: str = "cvode", tolerances: Tolerances = Tolerances()):
        from ..control import OutputLimits, level_controller

        check_scenario(scenario)
        if not isinstance(tolerances, Tolerances):
            raise TypeError(f"tolerances = {tolerances!r} must be a Tolerances (such as Tolerances(rtol=1e-6, "
                            "atol=1e-6))")
        self.scenario = scenario
        self.column, self.charge, self.operation = scenario.column, scenario.charge, scenario.operation
        self.schedule = scenario.schedule
        self.settings = LoopSettings.of(scenario)
        self.integrator, self.tolerances = integrator, tolerances
        self._level_factory = lambda: level_controller(
            gain=self.settings.level_gain, integral_time=self.settings.level_integral_time,
            limits=OutputLimits(0.0, self.settings.distillate_max))
        self._startup: Plant | None = None
        self.startup_record: Plant | None = None
        self.plant: Plant | None = None
        self._init_schedule()

    @classmethod
    def from_plant(cls, plant: Plant, *, operation, schedule, settings: LoopSettings, level) -> "Simulator":
        """A simulator that continues ``plant`` (already at t_p) with these settings."""
        sim = cls.__new__(cls)
        sim.scenario = None
        sim.column, sim.charge, sim.operation, sim.schedule = plant.column, plant.charge, operation, schedule
        sim.settings = settings
        sim.integrator, sim.tolerances = plant.integrator_name, plant.tolerances
        sim._level_factory = lambda: level
        sim._startup = None
        sim.startup_record = None
        sim._init_schedule()
        sim._begin(plant, schedule.noise.seed)
        return sim

    def _started(self, what: str) -> None:
        if self.plant is None:
            raise RuntimeError(f"call reset() before {what}")

    def _init_schedule(self) -> None:
        s, op, col = self.schedule, self.operation, self.column
        if self.settings.actuation not in ACTUATIONS:
            raise ValueError(f"actuation = {self.settings.actuation!r} is not one of {ACTUATIONS}")
        self._sp = StepSignal(s.setpoint, math.nan)
        self._heat = StepSignal(s.heat_input, op.heat_input)
        self._eff = StepSignal(s.efficiency, col.murphree_efficiency)
        self._press = StepSignal(s.pressure, col.pressure)
        self._change_array = np.array(s.change_times(), dtype=float)

    # -- the startup and the start of production ---------------------------------------------------
    def startup(self) -> Plant:
        """The plant at t_p after the total-reflux startup (computed once).

        Returns
        -------
        Plant
            The startup's plant, at t_p (shared by every :meth:`reset`; do not advance it).
        """
        if self._startup is None:
            plant = Plant(self.column, self.charge, integrator=self.integrator, tolerances=self.tolerances)
            self.startup_record = plant  # kept when the startup ends early (its rows up to the event)
            interval = self.scenario.output_interval if self.scenario is not None else 1.0
            plant.advance(self.operation.production_start, startup_inputs(self.column, self.operation), interval)
            self._startup = plant
        return self._startup

    def use_startup(self, plant: Plant) -> None:
        """Take ``plant`` (a startup of the same column, charge and operation, at t_p; computed
        earlier) as this simulator's :meth:`startup`.

        Parameters
        ----------
        plant : Plant
            The startup's plant at t_p; not advanced by the simulator (each reset clones it).
        """
        self._startup = plant

    def reset(self, seed: int | None = None) -> Measurement:
        """Run (or reuse) the startup and start production at t_p; returns the first reading.

        ``seed`` replaces the scenario's noise seed (the same seed gives the same readings).
        Raises :class:`~batchstill.simulation.engine.BatchStopped` or
        :class:`~batchstill.simulation.integrators.IntegrationError` if the startup does not
        reach t_p.

        Parameters
        ----------
        seed : int, optional
            The noise's seed for this batch (default: the scenario's).

        Returns
        -------
        Measurement
            The first reading of production, at t_p.
        """
        if seed is not None and not (is_integer(seed) and seed >= 0):
            raise ValueError(f"seed = {seed!r} must be a non-negative integer")
        self._begin(self.startup().clone(), self.schedule.noise.seed if seed is None else int(seed))
        return self.measurement

    def _begin(self, plant: Plant, seed: int) -> None:
        self.plant = plant
        noise = replace(self.schedule.noise, seed=seed)
        self.sensors = Sensors(self.column, noise, self.schedule.faults)
        self.t_p = plant.t
        n = int(round((self.settings.t_end - self.t_p) / self.settings.dt))
        if not math.isclose(self.t_p + n * self.settings.dt, self.settings.t_end, rel_tol=0, abs_tol=1e-9) or n < 1:
            raise ValueError(f"production from {self.t_p} to {self.settings.t_end} min is not a whole number of "
                             f"samples of {self.settings.dt} min")
        self.n_samples = n
        self.k = 0
        self.level = self._level_factory()
        self.events: list[Event] = []
        self.message: str | None = None
        self.status = RunStatus.OK
        self.loop_record = new_record()
        self._rows: list[tuple] = []
        self._samples_cache = None
        self._level_cache: tuple | None = None
        R, D, V = plant.last_flows()
        self.measurement = self._read(self.t_p, R, D, V)
        self._level_sp = self.measurement.m_D
        self.level.start(self.measurement, None, self._level_sp, self.operation.distillate_flow)
        self._row = [self.measurement, None, (math.nan, math.nan)]

    # -- state -------------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Current time [min]."""
        self._started("t")
        return self.measurement.t

    @property
    def dt(self) -> float:
        """The scenario's control interval [min]."""
        return self.settings.dt

    @property
    def t_end(self) -> float:
        return self.settings.t_end

    @property
    def done(self) -> bool:
        """True at the end of production, or after a stop event or a solver failure."""
        return self.plant is None or self.message is not None or self.t >= self.settings.t_end - 1e-9

    @property
    def setpoint(self) -> float:
        """The distillate set point x_Dsp in force now [-]."""
        self._started("setpoint")
        return self._sp.at(self.t)

    @property
    def step_signals(self) -> tuple[StepSignal, StepSignal, StepSignal, StepSignal]:
        """The schedule's set point, heat input, efficiency and pressure as step signals (each
        with its value before its first step)."""
        return self._sp, self._heat, self._eff, self._press

    @property
    def at_start(self) -> bool:
        """True right after :meth:`reset`: at t_p, no sample taken yet."""
        return self.plant is not None and self.k == 0 and not self._rows

    @property
    def change_times(self) -> tuple[float, ...]:
        """The times [min] of the schedule's disturbances after t_p (the plant's record gets a
        row at each)."""
        return tuple(self._change_array.tolist())

    @property
    def level_setpoint(self) -> float:
        """The drum holdup the level loop holds [mol] (the holdup at t_p)."""
        return self._level_sp

    @property
    def last_demand(self) -> tuple[float, float] | None:
        """``(R, D)`` [mol/min] the last step applied, None before the first."""
        rec = self.loop_record
        return (float(rec[L_R]), float(rec[L_D])) if rec[L_HAVE] > 0.5 else None

    def hold_level_demand(self, distillate: float) -> None:
        """Make ``distillate`` [mol/min] the level loop's demand for this sample (what a loop
        holds in place of a demand that is not a number)."""
        self.level_demand()
        self._level_cache = (self._level_cache[0], float(distillate))

    def take_samples(self, last: tuple, earlier, samples) -> None:
        """Take the samples of a loop run elsewhere (the compiled lane, which updated
        :attr:`loop_record`) as this simulator's own: ``last`` the record ``(measurement,
        estimate, (R_cmd, D_cmd))`` of the current sample, ``earlier()`` the records before it
        (made when first asked for), ``samples`` the :meth:`samples` table."""
        self._rows = None
        self._lazy_rows = earlier
        self._row = list(last)
        self.measurement = last[0]
        self.k = len(samples) - 1
        self._samples_cache = (self.k, samples)

    def disturbances(self, t: float) -> tuple[float, float, float]:
        """(heat input [kJ/min], efficiency [-], pressure [Pa]) in force at ``t``.

        Parameters
        ----------
        t : float
            Time [min].

        Returns
        -------
        tuple of float
            The heat input [kJ/min], the efficiency [-] and the pressure [Pa].
        """
        return self._heat.at(t), self._eff.at(t), self._press.at(t)

    def _read(self, t: float, R: float, D: float, V: float) -> Measurement:
        q_true = self._heat.at(t)
        m = self.sensors.read(t, self.plant.y, self._press.at(t),
                              q_true if self.schedule.heat_input_told else self.operation.heat_input)
        return m._replace(R=R, D=D, V_NT=V)

    def level_demand(self, dt: float | None = None) -> float:
        """The distillate [mol/min] the level loop demands for the next interval (computed once
        per sample; what :meth:`step` applies when it is not given a distillate), before the
        material-balance feedforward of a held drum.

        Parameters
        ----------
        dt : float, optional
            The interval the demand is for [min] (default: the control interval).

        Returns
        -------
        float
            The distillate demanded [mol/min].
        """
        self._started("level_demand()")
        dt = self.settings.dt if dt is None else dt
        key = (self.k, dt)
        if self._level_cache is None or self._level_cache[0] != key:
            self._level_cache = (key, self.level.update(self.measurement, None, self._level_sp, dt))
        return self._level_cache[1]

    # -- stepping ------------------------------------------------------------------------------------
    def step(self, reflux: float, distillate: float | None = None, dt: float | None = None, *,
             estimate: Estimate | None = None) -> Measurement:
        """Apply ``reflux`` (and ``distillate``, else the level loop's) [mol/min] for ``dt``
        [min] (default: the scenario's control interval); returns the reading at its end.

        ``estimate`` is recorded with this sample (the estimate the demand was computed from).
        A physical stop event ends the batch (:attr:`done`, :attr:`message`); a solver failure
        ends it and raises :class:`~batchstill.simulation.integrators.IntegrationError`.

        Parameters
        ----------
        reflux : float
            The reflux over the interval [mol/min].
        distillate : float, optional
            The distillate [mol/min] (default: the level loop's demand).
        dt : float, optional
            The interval [min] (default: the control interval).
        estimate : Estimate, optional
            Recorded with this sample.

        Returns
        -------
        Measurement
            The reading at the end of the interval.
        """
        self._started("step()")
        if self.done:
            raise RuntimeError(f"the batch has ended at t = {self.t:.4f} min"
                               + (f" ({self.message})" if self.message else ""))
        dt = self.settings.dt if dt is None else dt
        if not (is_finite(dt) and dt > 0):
            raise ValueError(f"dt = {dt!r} min must be a positive number")
        if estimate is not None and not isinstance(estimate, Estimate):
            raise TypeError(f"estimate = {estimate!r} must be an Estimate (batchstill.signals.Estimate) or None")
        dt = min(float(dt), self.settings.t_end - self.t)
        if not self.t + dt > self.t:
            raise ValueError(f"dt = {dt!r} min is too short to advance the time from t = {self.t!r} min "
                             "(t + dt rounds to t)")
        for label, v in (("reflux", reflux), ("distillate", distillate)):
            if (v is not None or label == "reflux") and not is_finite(v):  # the distillate may be left out
                raise ValueError(f"{label} = {v!r} must be a finite number [mol/min]")
            if v is not None and abs(float(v)) > MAX_DEMAND:  # the drum's limit loses its digits beyond
                raise ValueError(f"{label} = {v!r} mol/min is beyond any column's flows (at most {MAX_DEMAND:g} "
                                 "in magnitude)")
        level_ff = bool(self.settings.level_feedforward and distillate is None)
        low, high = (self.level.limits.low, self.level.limits.high) if level_ff else (0.0, math.inf)
        R, D = actuate(float(reflux), float(self.level_demand(dt) if distillate is None else distillate),
                       float(self.measurement.V_NT), bool(self.settings.reflux_ceiling), level_ff,
                       float(self.operation.distillate_flow), float(low), float(high))
        self._row[1], self._row[2] = estimate, (R, D)
        self._records().append(tuple(self._row))
        self._advance(R, D, dt)
        return self.measurement

    def _records(self) -> list:
        """The per-sample records (made now if the compiled lane left them to be made)."""
        if self._rows is None:
            self._rows = self._lazy_rows()
        return self._rows

    def annotate(self, estimate: Estimate | None) -> None:
        """Record ``estimate`` with the current (last) reading.

        Parameters
        ----------
        estimate : Estimate or None
            The estimate to record.
        """
        self._started("annotate()")
        self._row[1] = estimate
        self._samples_cache = None

    def _advance(self, R: float, D: float, dt: float) -> None:
        t0 = self.t
        t1 = interval_end(t0, self.t_p, self.k, float(dt), self.settings.dt, self.settings.t_end)
        R0, D0, ramped = take_demand(self.loop_record, R, D, self.settings.actuation == "ramp")
        ends, jump_at_t0 = segment_ends(self._change_array, t0, t1)
        plant = self.plant
        try:
            t, continuous = t0, ramped and not jump_at_t0
            for tc in ends.tolist():
                heat, eff, press = self.disturbances(t)
                u = make_inputs(heat_input=heat, pressure=press, efficiency=eff, reflux=R0,
                                distillate=D0, reflux_end=R, distillate_end=D, ramp=(t0, t1), production=True)
                plant.advance(tc, u, tc - t, continuous=continuous)
                t, continuous = tc, False  # a disturbance is a jump: restart after it
        except BatchStopped as err:
            self.message, self.status = str(err), RunStatus.STOPPED
            self.events.append(Event(plant.t, "stopped", "plant", str(err)))
        except IntegrationError as err:
            plant.stop_time, plant.stop_reason = err.t, str(err)
            self.message, self.status = str(err), RunStatus.FAILED
            self.events.append(Event(err.t, "failed", "solver", str(err)))
            self.k += 1
            self.measurement = self._read(plant.t, *plant.last_flows())
            self._row = [self.measurement, None, (math.nan, math.nan)]
            raise
        self.k += 1
        self.measurement = self._read(plant.t, *plant.last_flows())
        self._row = [self.measurement, None, (math.nan, math.nan)]

    # -- results ----------------------------------------------------------------------------------------
    def samples(self) -> pd.DataFrame:
        """One row per control sample: the set point, the readings, the estimate recorded with
        it and the demands made from it (the last reading too, without demands).

        Returns
        -------
        pandas.DataFrame
            ``t_min`` and :data:`~batchstill.simulation.events.SAMPLE_COLUMNS`.
        """
        self._started("samples()")
        cache = getattr(self, "_samples_cache", None)
        if cache is not None and cache[0] == self.k:  # the compiled lane's table, already built
            return cache[1].copy()
        rows = []
        for meas, est, cmd in self._records() + [tuple(self._row)]:
            rows.append((meas.t, self._sp.at(meas.t), meas.x_D, meas.x_B, meas.x_1, meas.x_NT, meas.T_D, meas.T_B,
                         meas.T_1, meas.T_NT, meas.P,
                         *((_num(est.Vy), _num(est.k_B), _num(est.x_D), _num(est.x_B), float(est.valid))
                           if est is not None else (np.nan,) * 5), *cmd))
        return pd.DataFrame(rows, columns=("t_min",) + SAMPLE_COLUMNS)

    @property
    def data(self) -> pd.DataFrame:
        """Everything so far as one table: the plant's rows (startup included) with the sample
        columns joined on time, and named aliases of the drum and still (``x_D``, ``x_B``,
        ``m_D``, ``m_B``, ``T_D``, ``T_B``)."""
        self._started("data")
        ts = join_samples(self.plant.result().timeseries, self.samples())
        d = self.column.drum
        for alias, col in (("x_D", f"x_{d}"), ("x_B", "x_0"), ("m_D", f"m_{d}"), ("m_B", "m_0"),
                           ("T_D", f"T_{d}"), ("T_B", "T_0")):
            ts[alias] = ts[col]
        return ts

    def true_state(self) -> dict:
        """The plant's true state now (for analysis: a controller must use the readings).

        Keys: ``t`` [min], ``holdups`` and ``compositions`` per stage (0 still .. drum), ``x_D``,
        ``x_B``, ``m_D``, ``m_B``, ``R``, ``D``, ``V_NT`` [mol/min], ``Vy`` (V_NT·y_NT), ``k_B``,
        ``receiver_mol``, ``receiver_x``, ``drum_limit`` (1 = the outflows are not limited; below 1
        the drum is at its minimum holdup), ``state`` (the raw state vector).

        Returns
        -------
        dict
            The keys above.
        """
        self._started("true_state()")
        plant = self.plant
        col = self.column
        ns = col.n_stages
        out, scal = plant.internals_now(None if plant._u else startup_inputs(col, self.operation))
        y = plant.y
        rec = y[2 * ns]
        return {"t": plant.t, "holdups": y[:ns].copy(), "compositions": out[I_X].copy(),
                "x_D": float(out[I_X, col.drum]), "x_B": float(out[I_X, 0]), "m_D": float(y[col.drum]),
                "m_B": float(y[0]), "R": float(scal[S_R]), "D": float(scal[S_D]),
                "V_NT": float(out[I_V, col.n_trays]),
                "Vy": float(out[I_V, col.n_trays] * out[I_Y, col.n_trays]), "k_B": float(scal[S_KB]),
                "receiver_mol": float(rec), "receiver_x": float(y[2 * ns + 1] / rec) if rec > 0 else 0.0,
                "drum_limit": float(scal[S_DRUM_LIMIT]), "state": y.copy()}


def _num(v) -> float:
    return np.nan if v is None else float(v)


from .loop import run_closed_loop  # noqa: E402, F401 - the loop over a Simulator, importable from here
