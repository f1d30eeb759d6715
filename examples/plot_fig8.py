"""
GMC-ASE against PI, servo (Fig. 8)
==================================

Set point 0.87 -> 0.85 (155 min) -> 0.83 (170 min). On the mass-consistent plant the paper's GMC law drives the reflux to zero (docs/deviations.md).

Run it alone with ``python examples/plot_fig8.py``; ``batchstill run fig8 --out DIR`` writes the
same figure with the time series and metrics.
"""

import matplotlib.pyplot as plt

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario

outcome = run_scenario(get_scenario("fig8"))  # builds the figure too (outcome.figures)
for name, run in outcome.metrics["runs"].items():
    print(f"{name:>9}: ISE {run['ise']:.3g} min, reflux at a bound {run['time_at_reflux_bound_min']:.1f} min, "
          f"drum range {run['drum_holdup_range_pct']:.2f} %")
plt.show()
