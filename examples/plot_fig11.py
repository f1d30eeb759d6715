"""
GMC-ASE against PI with measurement noise (Fig. 11)
===================================================

The servo of Fig. 8 with Gaussian noise (0.05 K) on the drum temperature; the figure shows the measured x_D the controllers see and a moving average of the reflux.

Run it alone with ``python examples/plot_fig11.py``; ``batchstill run fig11 --out DIR`` writes the
same figure with the time series and metrics.
"""

import matplotlib.pyplot as plt

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario

outcome = run_scenario(get_scenario("fig11"))  # builds the figure too (outcome.figures)
for name, run in outcome.metrics["runs"].items():
    print(f"{name:>9}: ISE {run['ise']:.3g} min, reflux at a bound {run['time_at_reflux_bound_min']:.1f} min, "
          f"drum range {run['drum_holdup_range_pct']:.2f} %")
plt.show()
