"""Recreates Figs. 8-11 of Jana (2007): GMC-ASE against PI on identical conditions.

Production starts at t_p = 140 min; both controllers manipulate the reflux (0-225 mol/min)
with the level PI on the distillate.  The servo set-point times are ours (the paper gives
none): 0.87 at t_p, 0.85 from 155 min, 0.83 from 170 min, to 185 min (the charge's ethanol
runs out soon after at D = 60 mol/min).
"""

from ..simulation.schedule import Noise, Schedule
from .base import SERVO, Scenario

_BOTH = ("gmc_ase", "pi")

FIG8 = Scenario(
    id="fig8", figure="Fig. 8", kind="control", controllers=_BOTH,
    title="servo: x_Dsp 0.87 -> 0.85 (155 min) -> 0.83 (170 min), GMC-ASE vs PI",
    schedule=Schedule(setpoint=SERVO))

FIG9 = Scenario(
    id="fig9", figure="Fig. 9", kind="control", controllers=_BOTH,
    title="unmeasured Q_R 5000 -> 4000 kJ/min at 160.3 min, back at 165, GMC-ASE vs PI",
    schedule=Schedule(setpoint=((140.0, 0.87),), heat_input=((160.3, 4000.0), (165.0, 5000.0))))

FIG10 = Scenario(
    id="fig10", figure="Fig. 10", kind="control", controllers=_BOTH,
    title="tray efficiency 80 % -> 30 % at 160.3 min, back at 165, GMC-ASE vs PI",
    schedule=Schedule(setpoint=((140.0, 0.87),), efficiency=((160.3, 0.3), (165.0, 0.8))))

FIG11 = Scenario(
    id="fig11", figure="Fig. 11", kind="control", controllers=_BOTH,
    title="servo as fig8 with Gaussian noise on T_D (0.05 K), GMC-ASE vs PI",
    schedule=Schedule(setpoint=SERVO, noise=Noise(T_D=0.05, seed=2007)))
