"""
Beyond the paper: the servo benchmark with the drum held
========================================================

Fig. 8's set points on the physical plant with the drum held by a level loop with material-balance feedforward; the cascade GMC (cgmc_ase) against the paper's PI and a PI tuned with the same budget.

Run it alone with ``python examples/plot_servo.py``; ``batchstill run servo --out DIR`` writes the
same figure with the time series and metrics.
"""

import matplotlib.pyplot as plt

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario

outcome = run_scenario(get_scenario("servo"))  # builds the figure too (outcome.figures)
for name, run in outcome.metrics["runs"].items():
    print(f"{name:>9}: ISE {run['ise']:.3g} min, reflux at a bound {run['time_at_reflux_bound_min']:.1f} min, "
          f"drum range {run['drum_holdup_range_pct']:.2f} %")
plt.show()
