"""Recreates Figs. 3-7 of Jana (2007): the adaptive state estimator in open loop.

Production starts at t_p = 140 min with the reflux held at its value at t_p minus the
distillate (R = V_NT(t_p) - D_s) and the level controller on; the ASE estimates V_NT·y_NT and
k_B from the drum, still and tray-1 temperatures.  The paper shows the estimates against the
true values, and x_D and x_B.
"""

from ..simulation.schedule import Schedule
from .base import Scenario
from ..thermo.mixture import MMHG

_SP = ((140.0, 0.87),)  # nominal set point, used only for the error metrics in open loop

FIG3 = Scenario(
    id="fig3", figure="Fig. 3", kind="estimator", controllers=("open_loop",),
    title="ASE in open loop at nominal conditions (estimates start at the true values)",
    schedule=Schedule(setpoint=_SP))

FIG4 = Scenario(
    id="fig4", figure="Fig. 4", kind="estimator", controllers=("open_loop",),
    title="ASE in open loop, initial estimates [80, 1] against true [118.12, 2.395]",
    schedule=Schedule(setpoint=_SP), estimator_initial=(80.0, 1.0))

FIG5 = Scenario(
    id="fig5", figure="Fig. 5", kind="estimator", controllers=("open_loop",),
    title="ASE in open loop, unmeasured Q_R 5000 -> 4000 kJ/min at 165 min, back at 175",
    schedule=Schedule(setpoint=_SP, heat_input=((165.0, 4000.0), (175.0, 5000.0))))

FIG6 = Scenario(
    id="fig6", figure="Fig. 6", kind="estimator", controllers=("open_loop",),
    title="ASE in open loop, tray efficiency 80 % -> 50 % at 165 min, back at 175",
    schedule=Schedule(setpoint=_SP, efficiency=((165.0, 0.5), (175.0, 0.8))))

FIG7 = Scenario(
    id="fig7", figure="Fig. 7", kind="estimator", controllers=("open_loop",),
    title="ASE in open loop, column pressure 760 -> 780 mmHg at 165 min, back at 175",
    schedule=Schedule(setpoint=_SP, pressure=((165.0, 780.0 * MMHG), (175.0, 760.0 * MMHG))))
