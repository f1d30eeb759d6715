"""Figures laid out like the paper's.  The only module that imports matplotlib; functions
return figures and never show them."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def startup_figure(ts, *, n_stages: int, t_p: float, steady_state_min: float | None, title: str):
    """Paper Fig. 2: x_D and x_B against time at total reflux, and the stage profile at t_p."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), gridspec_kw=dict(width_ratios=[1.2, 1.2, 1]))
    t = ts["t_min"].to_numpy()
    drum = n_stages - 1
    ax = axes[0]
    ax.plot(t, ts[f"x_{drum}"], color="C0", label="$x_D$ (reflux drum)")
    ax.set_xlabel("time [min]")
    ax.set_ylabel("distillate composition $x_D$ [mol frac ethanol]")
    ax2 = axes[1]
    ax2.plot(t, ts["x_0"], color="C1", label="$x_B$ (still pot)")
    ax2.set_xlabel("time [min]")
    ax2.set_ylabel("still composition $x_B$ [mol frac ethanol]")
    for a in (ax, ax2):
        if steady_state_min is not None:
            a.axvline(steady_state_min, color="0.5", ls="--", lw=0.8, label=f"steady state ({steady_state_min:.0f} min)")
        a.axvline(t_p, color="k", ls=":", lw=0.8, label=f"$t_p$ = {t_p:.0f} min")
        a.grid(alpha=0.3)
        a.legend(loc="best", fontsize=8)
    i = int(np.argmin(np.abs(t - t_p)))
    xs = [ts[f"x_{k}"].iloc[i] for k in range(n_stages)]
    ax3 = axes[2]
    ax3.plot(xs, range(n_stages), "o-", color="C2")
    ax3.set_yticks(range(n_stages))
    ax3.set_yticklabels(["still"] + [str(k) for k in range(1, n_stages - 1)] + ["drum"], fontsize=7)
    ax3.set_xlabel("liquid composition x [mol frac ethanol]")
    ax3.set_ylabel("stage")
    ax3.set_title(f"profile at t = {t[i]:.0f} min", fontsize=9)
    ax3.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def txy_figure(mixture, P: float, data=None, *, label: str = ""):
    """T-x-y diagram of ``mixture`` at ``P`` [Pa], with measured points ``data`` (VLEData)."""
    from .thermo.vle import azeotrope, bubble_point

    x = np.linspace(0.0, 1.0, 401)
    bp = bubble_point(mixture, x, P)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(x, bp.T - 273.15, color="C0", label="bubble line T(x)")
    ax.plot(bp.y, bp.T - 273.15, color="C3", label="dew line T(y)")
    if data is not None:
        ax.plot(data.x, data.T - 273.15, "o", mfc="none", color="C0", label="data, liquid")
        ax.plot(data.y, data.T - 273.15, "s", mfc="none", color="C3", label="data, vapour")
    az = azeotrope(mixture, P)
    if az is not None:
        ax.plot([az[0]], [az[1] - 273.15], "k*", label=f"azeotrope x = {az[0]:.4f}")
    ax.set_xlabel("mole fraction of " + mixture.light.name)
    ax.set_ylabel("temperature [°C]")
    ax.set_title(f"{mixture.light.name}/{mixture.heavy.name} at {P:.0f} Pa {label}".strip(), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
