"""
Beyond the paper: the servo with noisy thermometers
===================================================

The servo benchmark with Gaussian noise (0.05 K) on T_D and T_NT.

Run it alone with ``python examples/plot_noisy_servo.py``; ``batchstill run noisy-servo --out DIR`` writes the
same figure with the time series and metrics.
"""

import matplotlib.pyplot as plt

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario

outcome = run_scenario(get_scenario("noisy-servo"))  # builds the figure too (outcome.figures)
for name, run in outcome.metrics["runs"].items():
    print(f"{name:>9}: ISE {run['ise']:.3g} min, reflux at a bound {run['time_at_reflux_bound_min']:.1f} min, "
          f"drum range {run['drum_holdup_range_pct']:.2f} %")
plt.show()
