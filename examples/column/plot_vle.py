"""
The mixture: ethanol and water at one atmosphere
================================================

The column's thermodynamics: Antoine vapour pressures, Wilson activity coefficients fitted to
Perry's table, and the bubble point that every stage of the column solves. The diagram shows
the fitted model against the data, and the azeotrope that bounds what a rectifier can reach.

Run it alone with ``python examples/column/plot_vle.py``; ``batchstill vle --plot txy.png`` draws
the same figure.
"""

import matplotlib.pyplot as plt
import numpy as np

from batchstill.plots import txy_figure
from batchstill.thermo.fit import perry_ethanol_water
from batchstill.thermo.mixture import ethanol_water
from batchstill.thermo.vle import azeotrope, bubble_point

mix = ethanol_water()  # the fitted Wilson set ("chemsep": the ChemSep one)
P = 101325.0
x_az, T_az = azeotrope(mix, P)
print(f"azeotrope: x = {x_az:.4f} at {T_az - 273.15:.2f} degC")
bp = bubble_point(mix, np.array([0.1, 0.5, 0.87]), P)
for x, T, y in zip([0.1, 0.5, 0.87], bp.T, bp.y):
    print(f"x = {x:.2f}: bubble point {T - 273.15:.2f} degC, vapour y = {y:.4f}")

fig = txy_figure(mix, P, perry_ethanol_water(), label="fitted Wilson")
plt.show()
