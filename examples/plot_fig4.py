"""
The estimator from a wrong start (Fig. 4)
=========================================

The same open loop with initial estimates [80, 1] against the true [118.12, 2.395]: the estimates converge within minutes.

Run it alone with ``python examples/plot_fig4.py``; ``batchstill run fig4 --out DIR`` writes the
same figure with the time series and metrics.
"""

import matplotlib.pyplot as plt

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario

outcome = run_scenario(get_scenario("fig4"))  # builds the figure too (outcome.figures)
est = outcome.metrics["runs"]["open_loop"]["estimator"]
print(f"V_NT*y_NT RMSE {est['Vy_rmse']:.3f} mol/min, settles in {est['Vy_settle_min']} min")
print(f"k_B RMSE {est['kB_rmse']:.4f}, settles in {est['kB_settle_min']} min")
plt.show()
