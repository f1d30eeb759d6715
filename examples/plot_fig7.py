"""
The estimator through a pressure step (Fig. 7)
==============================================

The column pressure rises from 760 to 780 mmHg at 165 min; the sensor model keeps the nominal pressure, so the compositions it infers are biased.

Run it alone with ``python examples/plot_fig7.py``; ``batchstill run fig7 --out DIR`` writes the
same figure with the time series and metrics.
"""

import matplotlib.pyplot as plt

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario

outcome = run_scenario(get_scenario("fig7"))  # builds the figure too (outcome.figures)
est = outcome.metrics["runs"]["open_loop"]["estimator"]
print(f"V_NT*y_NT RMSE {est['Vy_rmse']:.3f} mol/min, settles in {est['Vy_settle_min']} min")
print(f"k_B RMSE {est['kB_rmse']:.4f}, settles in {est['kB_settle_min']} min")
plt.show()
