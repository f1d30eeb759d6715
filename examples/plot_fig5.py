"""
The estimator through an unmeasured heat-input step (Fig. 5)
============================================================

Q_R drops from 5000 to 4000 kJ/min at 165 min and returns at 175 min, without telling the estimator.

Run it alone with ``python examples/plot_fig5.py``; ``batchstill run fig5 --out DIR`` writes the
same figure with the time series and metrics.
"""

import matplotlib.pyplot as plt

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario

outcome = run_scenario(get_scenario("fig5"))  # builds the figure too (outcome.figures)
est = outcome.metrics["runs"]["open_loop"]["estimator"]
print(f"V_NT*y_NT RMSE {est['Vy_rmse']:.3f} mol/min, settles in {est['Vy_settle_min']} min")
print(f"k_B RMSE {est['kB_rmse']:.4f}, settles in {est['kB_settle_min']} min")
plt.show()
