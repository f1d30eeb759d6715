"""Figures laid out like the paper's.  Functions return figures (made with pyplot, so that a
script's ``plt.show()`` and the documentation's gallery find them) and never show them.

The backend: one the user chose is kept — pyplot already imported (a script that shows
figures, a notebook) or ``MPLBACKEND`` set; otherwise Agg, as batchstill's figures go to files
(the command line, a process without a screen).  Importing this module never switches the
backend of a process that chose one: ``plt.show()`` in a script still shows, and a notebook's
figures stay open."""

from __future__ import annotations

import os
import sys

import matplotlib

if "matplotlib.pyplot" not in sys.modules and not os.environ.get("MPLBACKEND"):
    matplotlib.use("Agg")
matplotlib.rcParams["svg.hashsalt"] = "batchstill"  # deterministic SVG ids

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plain(text) -> str:
    """A user's string shown as typed: matplotlib would read ``$...$`` as mathtext (and fail on
    bad TeX after the whole run has computed), so dollar signs are escaped."""
    return str(text).replace("$", r"\$")


def startup_figure(ts, *, n_stages: int, t_p: float, steady_state_min: float | None, title: str):
    """Paper Fig. 2: x_D and x_B against time at total reflux, and the stage profile at t_p.

    Parameters
    ----------
    ts : pandas.DataFrame
        The startup's time series.
    n_stages : int
        Stages of the column.
    t_p : float
        Start of production [min].
    steady_state_min : float or None
        When x_D settled [min], marked if given.
    title : str
        The figure's title.

    Returns
    -------
    matplotlib.figure.Figure
    """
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
    fig.suptitle(plain(title), fontsize=10)
    fig.tight_layout()
    return fig


def txy_figure(mixture, P: float, data=None, *, label: str = ""):
    """T-x-y diagram of ``mixture`` at ``P`` [Pa], with measured points ``data`` (VLEData).

    Parameters
    ----------
    mixture : Mixture
        The binary.
    P : float
        Pressure [Pa].
    data : VLEData, optional
        Measured points.
    label : str
        The model's label.

    Returns
    -------
    matplotlib.figure.Figure
    """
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
    ax.set_title(plain(f"{mixture.light.name}/{mixture.heavy.name} at {P:.0f} Pa {label}".strip()), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _mark_changes(ax, schedule):
    if schedule is None:
        return
    for steps in (schedule.heat_input, schedule.efficiency, schedule.pressure):
        for t, _ in steps:
            ax.axvline(t, color="0.6", ls=":", lw=0.8)


def estimator_figure(ts, *, drum: int, t_p: float, title: str, schedule=None):
    """Paper Figs. 3-7: estimated against true V_NT·y_NT and k_B, and x_D, x_B (production).

    Parameters
    ----------
    ts : pandas.DataFrame
        The run's time series.
    drum : int
        The drum's stage index.
    t_p : float
        Start of production [min].
    title : str
        The figure's title.
    schedule : Schedule, optional
        Its changes are marked.

    Returns
    -------
    matplotlib.figure.Figure
    """
    pr = ts[ts["t_min"] >= t_p - 1e-9]
    t = pr["t_min"].to_numpy()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    ax = axes[0, 0]
    ax.plot(t, pr["Vy"], color="k", label="true")
    ax.plot(t, pr["Vy_hat"], color="C3", ls="--", label="ASE estimate")
    ax.set_ylabel(r"$V_{NT}\,y_{NT}$ [mol/min]")
    ax = axes[0, 1]
    ax.plot(t, pr["k_B"], color="k", label="true")
    ax.plot(t, pr["kB_hat"], color="C3", ls="--", label="ASE estimate")
    ax.set_ylabel(r"$k_B$ [-]")
    ax = axes[1, 0]
    # the sensor model's reading as a wide pale band under the true value: visible even where
    # the two agree to the line width
    ax.plot(t, pr["x_D_meas"], color="C0", lw=4, alpha=0.3, label="sensor model (what the ASE reads)")
    ax.plot(t, pr[f"x_{drum}"], color="C0", lw=1.1, label="true $x_D$")
    ax.set_ylabel("$x_D$ [mol frac ethanol]")
    ax = axes[1, 1]
    ax.plot(t, pr["x_B_meas"], color="C1", lw=4, alpha=0.3, label="sensor model (what the ASE reads)")
    ax.plot(t, pr["x_0"], color="C1", lw=1.1, label="true $x_B$")
    ax.set_ylabel("$x_B$ [mol frac ethanol]")
    for a in axes.flat:
        _mark_changes(a, schedule)
    return _finish_time_grid(fig, axes, title)


def _finish_time_grid(fig, axes, title):
    """Grid, legends, time labels on the bottom row, title, layout of a 2 x 2 time figure."""
    for a in axes.flat:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    for a in axes[1]:
        a.set_xlabel("time [min]")
    fig.suptitle(plain(title), fontsize=10)
    fig.tight_layout()
    return fig


_RUN_STYLE = {"gmc_ase": ("C3", "-", "GMC-ASE (paper)"), "cgmc_ase": ("C2", "-", "cascade GMC"),
              "pi": ("C0", "--", "PI (paper gains)"), "pi_tuned": ("C1", "-.", "PI, tuned"),
              "pi_physical_sign": ("C4", ":", "PI, physical sign"), "open_loop": ("0.4", ":", "open loop")}


def _moving_average(t, u, window: float):
    """Trailing moving average of a sampled signal over ``window`` [min] (NaN ignored)."""
    u = np.asarray(u, dtype=float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    n = max(1, int(round(window / dt)))
    ok = np.isfinite(u)
    c = np.concatenate([[0.0], np.cumsum(np.where(ok, u, 0.0))])
    k = np.concatenate([[0], np.cumsum(ok)])
    idx = np.arange(1, len(u) + 1)
    lo = np.maximum(idx - n, 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (c[idx] - c[lo]) / (k[idx] - k[lo])


def comparison_figure(series: dict, *, drum: int, t_p: float, title: str, reflux_max: float,
                      noisy: bool = False, average_window: float = 1.0):
    """Paper Figs. 8-11: x_D and R of each controller; also the drum holdup and the distillate.

    ``noisy``: the measured x_D the controllers see is drawn under the true one, and the reflux
    panel shows each raw command pale with its ``average_window`` [min] moving average.

    Parameters
    ----------
    series : dict of str to pandas.DataFrame
        Each run's time series.
    drum : int
        The drum's stage index.
    t_p : float
        Start of production [min].
    title : str
        The figure's title.
    reflux_max : float
        The reflux's bound [mol/min], drawn.
    noisy : bool
        Draw the reflux's moving average too.
    average_window : float
        Its window [min].

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    first = True
    for i, (name, ts) in enumerate(series.items()):
        color, ls, label = _RUN_STYLE.get(name, (f"C{i + 4}", "-.", plain(name)))
        pr = ts[ts["t_min"] >= t_p - 1e-9]
        t = pr["t_min"].to_numpy()
        if first:
            axes[0, 0].step(t, pr["x_D_sp"], where="post", color="k", lw=0.8, label="set point")
            if noisy:
                axes[0, 0].plot(t, pr["x_D_meas"], color="0.6", lw=0.5, alpha=0.6,
                                label="$x_D$ measured (sensor model, noisy)")
            first = False
        axes[0, 0].plot(t, pr[f"x_{drum}"], color=color, ls=ls, label=label)
        if noisy:
            axes[0, 1].plot(t, pr["R_cmd"], color=color, lw=0.4, alpha=0.25)
            axes[0, 1].plot(t, _moving_average(t, pr["R_cmd"], average_window), color=color, ls=ls, lw=1.1,
                            label=f"{label} ({average_window:g}-min average)")
        else:
            axes[0, 1].plot(t, pr["R_cmd"], color=color, ls=ls, label=label, lw=0.9)
        axes[1, 0].plot(t, pr[f"m_{drum}"], color=color, ls=ls, label=label)
        axes[1, 1].plot(t, pr["D"], color=color, ls=ls, label=label)
    axes[0, 1].axhline(reflux_max, color="0.5", lw=0.8, ls=":", label=f"reflux bound {reflux_max:g} mol/min")
    axes[0, 0].set_ylabel("$x_D$ [mol frac ethanol]")
    axes[0, 1].set_ylabel("reflux command R [mol/min]")
    axes[1, 0].set_ylabel("drum holdup $m_D$ [mol]")
    axes[1, 1].set_ylabel("distillate D [mol/min]")
    return _finish_time_grid(fig, axes, title)
