"""
Startup at total reflux (paper Fig. 2)
======================================

The column starts from the charge at its bubble point and runs at total reflux until the drum composition x_D levels off near 0.87; production starts at t_p = 140 min.

Run it alone with ``python examples/plot_fig2.py``; ``batchstill run fig2 --out DIR`` writes the
same figure with the time series and metrics.
"""

import matplotlib.pyplot as plt

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario

outcome = run_scenario(get_scenario("fig2"))  # builds the figure too (outcome.figures)
metrics = outcome.metrics["startup"]
for key in ['x_D_end', 'steady_state_min', 'Vy_at_tp', 'kB_at_tp']:
    print(f"{key:>18}: {metrics[key]:.4g}   (paper: {metrics['paper'][key]})")
plt.show()
