"""
GMC-ASE against PI, efficiency disturbance (Fig. 10)
====================================================

Tray efficiency 0.8 -> 0.3 at 160.3 min, back at 165 min.

Run it alone with ``python examples/plot_fig10.py``; ``batchstill run fig10 --out DIR`` writes the
same figure with the time series and metrics.
"""

import matplotlib.pyplot as plt

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario

outcome = run_scenario(get_scenario("fig10"))  # builds the figure too (outcome.figures)
for name, run in outcome.metrics["runs"].items():
    print(f"{name:>9}: ISE {run['ise']:.3g} min, reflux at a bound {run['time_at_reflux_bound_min']:.1f} min, "
          f"drum range {run['drum_holdup_range_pct']:.2f} %")
plt.show()
