"""
The adaptive state estimator at nominal conditions (Fig. 3)
===========================================================

Open loop after t_p; the ASE estimates the top vapour's ethanol flow V_NT·y_NT and the still's k_B from the temperatures, starting at the true values.

Run it alone with ``python examples/plot_fig3.py``; ``batchstill run fig3 --out DIR`` writes the
same figure with the time series and metrics.
"""

import matplotlib.pyplot as plt

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario

outcome = run_scenario(get_scenario("fig3"))  # builds the figure too (outcome.figures)
est = outcome.metrics["runs"]["open_loop"]["estimator"]
print(f"V_NT*y_NT RMSE {est['Vy_rmse']:.3f} mol/min, settles in {est['Vy_settle_min']} min")
print(f"k_B RMSE {est['kB_rmse']:.4f}, settles in {est['kB_settle_min']} min")
plt.show()
