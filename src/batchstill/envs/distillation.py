"""The batch rectifier's production phase as a Gymnasium environment.

One episode is one production phase of a scenario (default ``fig8``: the set points 0.87 ->
0.85 -> 0.83): :meth:`BatchDistillationEnv.reset` runs (or reuses) the total-reflux startup to
t_p and returns the first reading; each :meth:`~BatchDistillationEnv.step` applies the action
over one control interval of the scenario (0.05 min) through :class:`batchstill.Simulator`.

Observation (``Box``, float64, in this order; :data:`OBSERVATION_FIELDS`):

======  ===================================================  ============  ==============
index   reading                                              unit          bounds
======  ===================================================  ============  ==============
0-3     T_D, T_B, T_1, T_NT: drum, still, tray 1, top tray   K             [200, 700]
4-7     x_D, x_B, x_1, x_NT from the sensor model            mol/mol       [0, 1]
8, 9    m_D, m_B: drum and still holdups                     mol           [0, 1e7]
10-12   R, D, V_NT: reflux, distillate, condensate           mol/min       [0, 1e6]
13      x_Dsp: the set point in force                        mol/mol       [0, 1]
14      time left in the batch                               min           [0, 5000]
======  ===================================================  ============  ==============

A reading that is missing (a sensor fault) is observed as its last valid value
(``info["missing"]`` names it); values are clipped into the bounds.  ``info["measurement"]``
is the full :class:`~batchstill.signals.Measurement` (what a controller written for the
library takes), ``info["setpoint"]`` the set point, ``info["distillate_demand"]`` the level
loop's distillate for the next interval.

Action (``Box``, float64): the reflux R [mol/min] in [0, ``operation.reflux_max``]; with
``action="reflux_distillate"`` also the distillate D in [0, ``controller.distillate_max``]
(the level loop is then off: the agent holds the drum itself).  An action outside the box is
clipped (and penalised).

Reward per step: ``-(x_D - x_Dsp)**2`` on the *true* drum composition at the end of the step,
minus ``bound_penalty`` when the action was clipped or sits on a bound of its box (the reflux
at 0 or at its maximum), minus ``drum_penalty`` when the drum is at its minimum holdup (the
outflows are limited there).  The episode terminates at the end of production or at a
physical stop event (a tray dries out, the still runs dry; ``info["message"]``); it is never
truncated by the environment.

With ``normalize=True`` observations and actions are scaled to [-1, 1] (values outside
clipped): ``2 (v - low) / (high - low) - 1`` on the operating scales of :func:`scales`
(temperatures [340, 380] K, compositions [0, 1], the drum holdup [0, 2 drum_holdup], the
still holdup [0, charge.total], flows [0, reflux_max], the set point [0, 1], the time left
[0, production]), and the action -1 ... 1 is the reflux (and distillate) 0 ... its maximum.

Seeding: ``reset(seed=s)`` seeds the measurement noise with ``s`` (the scenario's seed
otherwise), so one seed gives one trajectory.  ``render_mode="rgb_array"`` draws x_D, its set
point and the reflux so far (one figure per environment, its lines updated each frame).

An environment pickles at any point of an episode: the scenario, the settings, the seed and
the actions taken so far, which :meth:`~BatchDistillationEnv.__setstate__` replays (the
episode is deterministic given its seed).
"""

from __future__ import annotations

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as err:  # pragma: no cover
    raise ImportError("batchstill.envs needs gymnasium: pip install 'batchstill[gym]'") from err

from ..scenarios import get_scenario
from ..simulation.simulator import Simulator, check_scenario
from ..validation import is_finite, is_integer

#: Steps of an episode of the default scenario (fig8: 45 min of 0.05 min), the registration's
#: ``max_episode_steps``.
DEFAULT_EPISODE_STEPS = 900

#: The observation vector's readings, in order (units in the module docstring).
OBSERVATION_FIELDS = ("T_D", "T_B", "T_1", "T_NT", "x_D", "x_B", "x_1", "x_NT", "m_D", "m_B", "R", "D", "V_NT",
                      "x_Dsp", "t_left")
_LOW = np.array([200.0] * 4 + [0.0] * 4 + [0.0, 0.0] + [0.0] * 3 + [0.0, 0.0])
_HIGH = np.array([700.0] * 4 + [1.0] * 4 + [1e7, 1e7] + [1e6] * 3 + [1.0, 5000.0])
ACTIONS = ("reflux", "reflux_distillate")


def scales(scenario) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` of each observation that ``normalize=True`` maps to -1 and 1: the
    operating ranges of ``scenario``'s column (module docstring)."""
    op, ch, col = scenario.operation, scenario.charge, scenario.column
    span = scenario.t_end - op.production_start
    low = np.array([340.0] * 4 + [0.0] * 4 + [0.0, 0.0] + [0.0] * 3 + [0.0, 0.0])
    high = np.array([380.0] * 4 + [1.0] * 4 + [2.0 * col.drum_holdup, ch.total] + [op.reflux_max] * 3 + [1.0, span])
    return low, high


class BatchDistillationEnv(gym.Env):
    """The production phase of a batch-distillation scenario (module docstring).

    Parameters
    ----------
    scenario : str or Scenario
        A production scenario (``kind`` "control" or "estimator"), built-in id or object.
    action : {"reflux", "reflux_distillate"}
        What the agent sets.
    bound_penalty, drum_penalty : float
        Penalties per step (see the module docstring).
    render_mode : None or "rgb_array"
    integrator : {"cvode", "scipy"}
    normalize : bool
        Observations and actions scaled to [-1, 1] (module docstring).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, scenario="fig8", *, action: str = "reflux", bound_penalty: float = 1e-4,
                 drum_penalty: float = 1e-3, render_mode: str | None = None, integrator: str = "cvode",
                 normalize: bool = False):
        scn = get_scenario(scenario) if isinstance(scenario, str) else scenario
        check_scenario(scn)
        if scn.kind == "startup":
            raise ValueError(f"scenario {scn.id!r} is a startup; the environment needs a production scenario")
        if action not in ACTIONS:
            raise ValueError(f"action = {action!r} is not one of {ACTIONS}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r} is not one of (None, 'rgb_array')")
        for label, v in (("bound_penalty", bound_penalty), ("drum_penalty", drum_penalty)):
            if not (is_finite(v) and v >= 0):
                raise ValueError(f"{label} = {v!r} must be a non-negative number")
        if not isinstance(normalize, (bool, np.bool_)):
            raise ValueError(f"normalize = {normalize!r} must be True or False")
        self.scenario, self.action_kind, self.render_mode = scn, action, render_mode
        self.bound_penalty, self.drum_penalty = float(bound_penalty), float(drum_penalty)
        self.integrator, self.normalize = integrator, bool(normalize)
        self.sim = Simulator(scn, integrator=integrator)
        hi = [scn.operation.reflux_max] + ([scn.control.distillate_max] if action == "reflux_distillate" else [])
        self._act_high = np.array(hi, dtype=float)  # the physical action's upper bounds
        self._scale = scales(scn)
        if self.normalize:
            n = len(OBSERVATION_FIELDS)
            self.observation_space = spaces.Box(-np.ones(n), np.ones(n), dtype=np.float64)
            self.action_space = spaces.Box(-np.ones(len(hi)), np.ones(len(hi)), dtype=np.float64)
        else:
            self.observation_space = spaces.Box(_LOW, _HIGH, dtype=np.float64)
            self.action_space = spaces.Box(np.zeros(len(hi)), self._act_high.copy(), dtype=np.float64)
        self._last = None
        self._episode: tuple | None = None  # (seed, [actions]) of the episode so far, for pickling
        self._canvas = None

    # -- gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None and not (is_integer(seed) and seed >= 0):  # the Simulator's rule, before gymnasium's
            raise ValueError(f"seed = {seed!r} must be a non-negative integer")
        seed = None if seed is None else int(seed)
        super().reset(seed=seed)
        meas = self.sim.reset(seed=seed)
        self._last = np.full(len(OBSERVATION_FIELDS), np.nan)
        self._episode = (seed, [])
        self._demand = self.scenario.operation.distillate_flow
        self._trace = ([meas.t], [meas.x_D], [self.sim.setpoint], [])  # what render() draws
        obs, missing = self._observe(meas)
        return obs, self._info(meas, missing)

    def step(self, action):
        if self._last is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action {action!r} must have shape {self.action_space.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action {action!r} must be finite")
        self._episode[1].append(a.copy())
        clipped = np.clip(a, self.action_space.low, self.action_space.high)
        at_bound = bool(np.any(clipped != a) or clipped[0] <= self.action_space.low[0]
                        or clipped[0] >= self.action_space.high[0])
        if self.normalize:  # -1 ... 1 is 0 ... the maximum
            clipped = 0.5 * (clipped + 1.0) * self._act_high
        distillate = float(clipped[1]) if self.action_kind == "reflux_distillate" else None
        meas = self.sim.step(float(clipped[0]), distillate)
        for column, v in zip(self._trace, (meas.t, meas.x_D, self.sim._sp.at(meas.t), float(clipped[0]))):
            column.append(v)
        true = self.sim.true_state()
        err = true["x_D"] - self.sim._sp.at(meas.t)
        drum_limited = true["drum_limit"] < 1.0
        reward = -(err * err) - (self.bound_penalty if at_bound else 0.0) - (self.drum_penalty if drum_limited else 0.0)
        obs, missing = self._observe(meas)
        info = self._info(meas, missing)
        info.update(at_bound=at_bound, drum_limited=drum_limited, x_D_true=true["x_D"])
        return obs, float(reward), bool(self.sim.done), False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._last is None:
            raise RuntimeError("call reset() before render()")
        if self._canvas is None:
            self._canvas = self._figure()
        canvas, background, (x_line, sp_line, r_line) = self._canvas
        t, x, sp, R = (np.asarray(v, dtype=float) for v in self._trace)
        x_line.set_data(t, x)
        sp_line.set_data(t, sp)
        r_line.set_data(t[1:], R)  # the reflux set over each interval, drawn at its end
        # the axes are drawn once; a frame restores them and draws the three lines over them
        canvas.restore_region(background)
        for line in (x_line, sp_line, r_line):
            line.axes.draw_artist(line)
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def _figure(self):
        """The render's canvas, its drawn background and its lines, made once: the axes are
        fixed (the production's time, the reflux's box, x_D about the set points), so that a
        frame only draws the lines."""
        # matplotlib's object API: the caller's backend and pyplot's figures are left alone
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(4.8, 3.6), dpi=80)
        canvas = FigureCanvasAgg(fig)
        a1, a2 = fig.subplots(2, 1, sharex=True)
        fig.subplots_adjust(left=0.17, right=0.97, top=0.97, bottom=0.13, hspace=0.12)  # no layout pass a frame
        x_line, = a1.plot([], [], lw=0.8, label="x_D (sensor)", animated=True)
        sp_line, = a1.plot([], [], color="k", lw=0.8, drawstyle="steps-post", label="set point", animated=True)
        a1.set_ylabel("x_D [-]")
        a1.legend(fontsize=7, loc="lower left")
        r_line, = a2.plot([], [], lw=0.8, animated=True)
        a2.set_ylabel("R [mol/min]")
        a2.set_xlabel("t [min]")
        t_p = self.scenario.operation.production_start
        a2.set_xlim(t_p, self.scenario.t_end)
        a2.set_ylim(0.0, self.scenario.operation.reflux_max * 1.02)
        sps = [v for _, v in self.scenario.schedule.setpoint] or [0.85]
        a1.set_ylim(max(min(sps) - 0.05, 0.0), min(max(sps) + 0.02, 1.0))
        canvas.draw()
        return canvas, canvas.copy_from_bbox(fig.bbox), (x_line, sp_line, r_line)

    # -- pickling: the episode replayed ------------------------------------------------------------
    def __getstate__(self):
        return {"args": (self.scenario, self.action_kind, self.bound_penalty, self.drum_penalty, self.render_mode,
                         self.integrator, self.normalize),
                "episode": None if self._episode is None else (self._episode[0], list(self._episode[1])),
                "np_random": getattr(self, "_np_random", None)}

    def __setstate__(self, state):
        scn, action, bp, dp, mode, integrator, normalize = state["args"]
        self.__init__(scn, action=action, bound_penalty=bp, drum_penalty=dp, render_mode=mode,
                      integrator=integrator, normalize=normalize)
        if state["episode"] is not None:
            seed, actions = state["episode"]
            self.reset(seed=seed)
            for a in actions:
                self.step(a)
        self._np_random = state["np_random"]

    # -- helpers ----------------------------------------------------------------------------------
    def _observe(self, meas):
        raw = np.array([meas.T_D, meas.T_B, meas.T_1, meas.T_NT, meas.x_D, meas.x_B, meas.x_1, meas.x_NT, meas.m_D,
                        meas.m_B, meas.R, meas.D, meas.V_NT, self.sim._sp.at(meas.t),
                        max(self.sim.t_end - meas.t, 0.0)], dtype=float)
        bad = ~np.isfinite(raw)
        missing = [OBSERVATION_FIELDS[i] for i in np.flatnonzero(bad)]
        held = np.where(bad, self._last, raw)
        held = np.where(np.isfinite(held), held, 0.5 * (_LOW + _HIGH))  # never seen: the middle of the box
        obs = np.clip(held, _LOW, _HIGH)
        self._last = obs.copy()
        if self.normalize:
            low, high = self._scale
            obs = np.clip(2.0 * (obs - low) / (high - low) - 1.0, -1.0, 1.0)
        return obs, missing

    def _info(self, meas, missing) -> dict:
        # the level loop's distillate for the next interval; at the end, the last one it set
        if not self.sim.done:
            self._demand = self.sim.level_demand()
        return {"measurement": meas, "setpoint": self.sim._sp.at(meas.t), "t": meas.t, "missing": missing,
                "distillate_demand": self._demand, "message": self.sim.message}
