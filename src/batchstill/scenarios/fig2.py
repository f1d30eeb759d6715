"""Recreates Fig. 2 of Jana (2007): the conventional total-reflux startup.

Every stage starts with liquid of the charge composition (x = 0.30) at its bubble point, the
still is heated with 5000 kJ/min and all condensate returns as reflux.  The paper reports that
the column needs "almost 140 min" to reach steady state, with x_D = 0.87 then.
"""

from .base import Scenario

SCENARIO = Scenario(
    id="fig2",
    figure="Fig. 2",
    title="startup at total reflux: x_D and x_B to steady state",
    kind="startup",
)
