"""
The estimator through a tray-efficiency step (Fig. 6)
=====================================================

The trays' Murphree efficiency drops from 0.8 to 0.5 at 165 min and returns at 175 min.

Run it alone with ``python examples/plot_fig6.py``; ``batchstill run fig6 --out DIR`` writes the
same figure with the time series and metrics.
"""

import matplotlib.pyplot as plt

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario

outcome = run_scenario(get_scenario("fig6"))  # builds the figure too (outcome.figures)
est = outcome.metrics["runs"]["open_loop"]["estimator"]
print(f"V_NT*y_NT RMSE {est['Vy_rmse']:.3f} mol/min, settles in {est['Vy_settle_min']} min")
print(f"k_B RMSE {est['kB_rmse']:.4f}, settles in {est['kB_settle_min']} min")
plt.show()
