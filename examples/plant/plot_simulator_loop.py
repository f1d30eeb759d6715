"""
The simulator in a loop of your own
===================================

:class:`batchstill.Simulator` is a scenario's production phase as a plant: ``reset()`` runs
the total-reflux startup and returns the first reading, ``step()`` applies a reflux over one
control interval and returns the next. Here the paper's PI closes the loop sample by sample,
and the result is the built-in run's (``run_closed_loop`` does the same in compiled code).

Run it alone with ``python examples/plant/plot_simulator_loop.py``.
"""

import matplotlib.pyplot as plt

import batchstill
from batchstill.control import OutputLimits, PIController
from batchstill.scenarios import get_scenario

scn = get_scenario("fig8")
sim = batchstill.Simulator(scn)
meas = sim.reset(seed=0)  # the startup to t_p, then the first reading (a Measurement)
pi = PIController(gain=scn.control.pi_gain, integral_time=scn.control.pi_integral_time,
                  limits=OutputLimits(0.0, scn.operation.reflux_max))
pi.start(meas, None, sim.setpoint, meas.V_NT - scn.operation.distillate_flow)  # bumpless: the reflux in force
while not sim.done:
    meas = sim.step(reflux=pi.update(meas, None, sim.setpoint, sim.dt))  # the distillate: the level loop's

data = sim.data  # everything so far, one row per plant output time
print(f"{len(data)} rows; x_D at the end {data.x_D.iloc[-1]:.4f} for a set point of {sim.setpoint}")

fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
top.plot(data.t_min, data.x_D, label="x_D (true)")
top.plot(data.t_min, data.x_D_sp, "k--", label="set point")
top.plot(data.t_min, data.x_D_meas, ".", ms=2, label="x_D from the drum thermometer")
top.set_ylabel("x_D [-]")
top.legend()
bottom.plot(data.t_min, data.R, label="reflux R")
bottom.plot(data.t_min, data.D, label="distillate D")
bottom.set_xlabel("time [min]")
bottom.set_ylabel("flow [mol/min]")
bottom.legend()
fig.suptitle("fig8's servo with the paper's PI, in a loop of your own")
plt.show()
