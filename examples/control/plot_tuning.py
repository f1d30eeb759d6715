"""
Tuning a controller on the benchmark
====================================

``batchstill tune`` searches a controller's constants on the benchmark scenarios with one
optimiser, budget and objective for every controller (docs/cgmc.md), so that comparisons are
fair. Here a short search tunes ``pi_tuned`` on the servo scenario alone; the full command
uses the four benchmark scenarios and 400 evaluations.

Run it alone with ``python examples/control/plot_tuning.py``.
"""

import matplotlib.pyplot as plt

from batchstill.tuning import tune

result = tune("pi_tuned", scenarios=["servo"], max_evals=16, workers=1)
print(f"objective {result.objective_start:.4g} -> {result.objective_best:.4g} in {result.evaluations} evaluations")
print(result.toml())

objective = [h["objective"] for h in result.history]
best = [min(objective[: i + 1]) for i in range(len(objective))]
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.semilogy(objective, ".", label="each evaluation")
ax.semilogy(best, "-", label="best so far")
ax.set_xlabel("evaluation")
ax.set_ylabel("objective")
ax.legend()
ax.set_title("tuning pi_tuned on the servo scenario")
plt.show()
