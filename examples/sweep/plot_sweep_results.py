"""
Reading a sweep's results
=========================

``runs.parquet`` has one row per run and controller (keyed by ``run`` and ``controller``): the
varied parameters, every metric, the status and the error.  This script plots the ISE of each
controller against the tray efficiency (or, if the sweep did not vary it, its first varied
parameter) and prints who beats whom.

``python examples/sweep/plot_sweep_results.py DIR [FIGURE.png]`` reads the sweep in ``DIR`` and
writes the figure to ``FIGURE.png`` (default ``sweep_ise.png`` in the current folder; the sweep's
own folder is left as the sweep wrote it), then shows it where a window can open.  Without an
argument it first runs a small version of ``paper_robustness.toml`` (8 runs) in a temporary
folder.
"""

import json
import re
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

from batchstill.sweep import load_sweep, run_sweep

args = [a for a in sys.argv[1:] if not a.startswith("-")]
figure_file = Path(args[1]) if len(args) > 1 else Path("sweep_ise.png")
if args:
    folder = Path(args[0])
else:  # a small sweep, so that the example runs on its own (and in the docs build)
    candidates = [Path(__file__).resolve().parent] if "__file__" in globals() else []
    here = next(d for d in candidates + [Path("."), Path("examples/sweep")] if (d / "paper_robustness.toml").exists())
    tmp = Path(tempfile.mkdtemp())
    text = (here / "paper_robustness.toml").read_text()
    (tmp / "small.toml").write_text(re.sub(r"^runs = .*$", "runs = 8", text, flags=re.M))
    folder = tmp / "out"
    run_sweep(load_sweep(tmp / "small.toml"), folder, workers=1)

if not (folder / "runs.parquet").is_file():
    sys.exit(f"{folder}: no runs.parquet here; run `batchstill sweep SPEC.toml --out {folder}` first")
runs = pd.read_parquet(folder / "runs.parquet")
sweep = json.loads((folder / "sweep.json").read_text())
# the tray efficiency if the sweep varied it, else its first varied parameter
x = "column.murphree_efficiency" if "column.murphree_efficiency" in sweep["parameters"] else next(iter(sweep["parameters"]))
ok = runs[runs.status == "ok"]
fig, ax = plt.subplots(figsize=(7, 4))
for controller, rows in ok.groupby("controller"):
    ax.semilogy(rows[x], rows["ise"], "o", ms=4, label=controller)
ax.set_xlabel("tray Murphree efficiency [-]" if x == "column.murphree_efficiency" else x)
ax.set_ylabel("ISE of x_D [min]")
ax.set_title(f"{runs.run.nunique()} batches of {sweep['base']}")
ax.grid(alpha=0.3)
ax.legend()
fig.tight_layout()
if args:  # the gallery of the documentation keeps its own copy
    fig.savefig(figure_file, dpi=110)
    print(f"wrote {figure_file}")

summary = json.loads((folder / "summary.json").read_text())
for pair, fraction in summary["beats"]["ise"].items():
    print(f"{pair:>22}: lower ISE in {fraction:.0%} of the runs")
if plt.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo", "template"):
    plt.show()
