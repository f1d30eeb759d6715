"""
A column of your own from a TOML file
=====================================

``batchstill config fig8`` prints a scenario's complete TOML, every parameter with its unit;
edit it and ``batchstill run --config FILE`` runs your column. The same from Python: a taller
column with poorer trays, written to a file, read back (every value checked, every problem
named at once) and run beside the paper's.

Run it alone with ``python examples/column/plot_toml_column.py``.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from batchstill.configfile import load_scenario, scenario_to_toml
from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario

text = scenario_to_toml(get_scenario("fig8"))
print("\n".join(line for line in text.splitlines() if line.startswith(("n_trays", "murphree_efficiency"))))
mine = (text.replace('id = "fig8"', 'id = "tall"')
            .replace("n_trays = 14 ", "n_trays = 20 ")
            .replace("murphree_efficiency = 0.8 ", "murphree_efficiency = 0.6 "))
with tempfile.TemporaryDirectory() as d:
    path = Path(d) / "tall.toml"
    path.write_text(mine)
    scn = load_scenario(path)  # a ConfigError lists every bad key, with its path and what is allowed
print(f"read back: {scn.column.n_trays} trays at efficiency {scn.column.murphree_efficiency}")

fig, ax = plt.subplots(figsize=(7, 3.5))
for s in (get_scenario("fig8"), scn):
    ts = run_scenario(s, figures=False).timeseries["timeseries_pi.csv"]
    ax.plot(ts.t_min, ts.x_15 if s.column.n_trays == 14 else ts[f"x_{s.column.n_trays + 1}"],
            label=f"{s.column.n_trays} trays, efficiency {s.column.murphree_efficiency} (PI)")
ax.plot(ts.t_min, ts.x_D_sp, "k--", label="set point")
ax.set_xlabel("time [min]")
ax.set_ylabel("x_D [-]")
ax.legend()
ax.set_title("the paper's column and a column of your own")
plt.show()
