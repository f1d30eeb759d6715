"""
Beyond the paper: heat-input disturbance rejection
==================================================

Fig. 9's heat-input steps at x_Dsp = 0.83 with the drum held; errors are judged from 155 min.

Run it alone with ``python examples/plot_heat_step.py``; ``batchstill run heat-step --out DIR`` writes the
same figure with the time series and metrics.
"""

import matplotlib.pyplot as plt

from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario

outcome = run_scenario(get_scenario("heat-step"))  # builds the figure too (outcome.figures)
for name, run in outcome.metrics["runs"].items():
    print(f"{name:>9}: ISE {run['ise']:.3g} min, reflux at a bound {run['time_at_reflux_bound_min']:.1f} min, "
          f"drum range {run['drum_holdup_range_pct']:.2f} %")
plt.show()
