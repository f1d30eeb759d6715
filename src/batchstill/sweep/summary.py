"""A sweep's summary statistics and figures."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..io import safe_name, save_figure
from ..parallel import local_pool, pool_context
from .spec import METRICS, Sweep


def summarize(df, sweep: Sweep) -> dict:
    """Statistics per metric and controller, and who beats whom (see the module docstring).

    Parameters
    ----------
    df : pandas.DataFrame
        The rows of ``runs.parquet``.
    sweep : Sweep
        The sweep they belong to.

    Returns
    -------
    dict
        ``summary.json``: counts, per-metric statistics, and ``beats``.
    """
    ok = df[df.status == "ok"]
    out = {"runs": sweep.runs, "controllers": list(sweep.controllers),
           "status": {c: {s: int(n) for s, n in df[df.controller == c].status.value_counts().items()}
                      for c in sweep.controllers},
           "metrics": {}, "beats": {"ise": {}, "distillate_on_spec_mol": {}}}
    for m in METRICS:
        out["metrics"][m] = {}
        for c in sweep.controllers:
            v = ok.loc[ok.controller == c, m].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            if v.size == 0:
                out["metrics"][m][c] = {"n": 0}
                continue
            q = np.quantile(v, [0.05, 0.25, 0.5, 0.75, 0.95])
            out["metrics"][m][c] = {"n": int(v.size), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1
                                    else 0.0, "min": float(v.min()), "q05": float(q[0]), "q25": float(q[1]),
                                    "median": float(q[2]), "q75": float(q[3]), "q95": float(q[4]), "max": float(v.max())}
    wide = {m: ok.pivot(index="run", columns="controller", values=m) for m in ("ise", "distillate_on_spec_mol")}
    for m, better in (("ise", np.less), ("distillate_on_spec_mol", np.greater)):
        w = wide[m]
        for a in sweep.controllers:
            for b in sweep.controllers:
                if a == b or a not in w or b not in w:
                    continue
                both = w[[a, b]].dropna()
                out["beats"][m][f"{a} over {b}"] = (float(np.mean(better(both[a], both[b]))) if len(both) else None)
    return out


_GRID = dict(left=0.035, right=0.99, bottom=0.07, top=0.92, wspace=0.32, hspace=0.45)


def figure_name(path: str | None) -> str:
    """The file of the figure of every metric per controller (``path`` None) or against the
    varied parameter at key ``path``."""
    return "distributions.png" if path is None else f"vs_{safe_name(path)}.png"


@contextmanager
def figures(df, sweep: Sweep, out: Path, workers: int = 1):
    """``distributions.png`` and ``vs_<parameter>.png`` (one figure per varied parameter), all
    drawn when the ``with`` block ends.  Where the local pool forks and ``workers`` > 1, forked
    processes draw them side by side, one per figure, up to twice ``workers`` (three figures on
    two cores take the time of one and a half, not of two), while the block runs in this
    process (the tables and the summary, a small part of the time); otherwise this process
    draws them after the block."""
    jobs = [None] + [p.path for p in sweep.parameters]
    if not (workers > 1 and len(jobs) > 1 and pool_context().get_start_method() == "fork"):
        yield
        for job in jobs:
            _figure(df, sweep, out, job)
        return
    _warm_matplotlib()  # once here rather than once in each forked worker
    with local_pool(min(2 * workers, len(jobs)), ignore_interrupts=True) as pool:
        drawn = [pool.submit(_figure, df, sweep, out, job) for job in jobs]
        yield
        for fut in drawn:
            fut.result()  # a figure's error is raised here


def _warm_matplotlib() -> None:
    """Import matplotlib and load its font (a text drawn once) in this process, so that the
    figures' forked workers inherit both rather than each importing them again.  Without
    pyplot, as :func:`sweep_figure`."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(1, 1))
    fig.text(0.5, 0.5, "0")
    FigureCanvasAgg(fig).draw()


def _figure(df, sweep: Sweep, out: Path, path: str | None) -> None:
    """Draw and save one figure of the sweep (see :func:`sweep_figure`)."""
    save_figure(out / figure_name(path), sweep_figure(df, sweep, path))


#: Panels a row in a sweep figure (one panel per metric of :data:`METRICS`).
_PANEL_COLUMNS = 6


def sweep_figure(df, sweep: Sweep, path: str | None = None):
    """A figure of a sweep's results ``df`` (the rows of ``runs.parquet``), one panel per metric
    of :data:`METRICS`, titled by the metric's column name: with ``path`` None, each metric's
    distribution per controller (box plots of the runs whose status is ``ok``); otherwise each
    metric against the varied parameter ``path`` (a point per run and controller).  A panel
    whose metric has no finite value says so.  ISE and IAE are on a log scale when every value
    is positive.

    The figure is made without pyplot (a ``matplotlib.figure.Figure``, saved with
    ``savefig``): it leaves the caller's backend and pyplot's figures alone, and the sweep's
    forked workers never start a window system that their parent may hold.

    Parameters
    ----------
    df : pandas.DataFrame
        The rows of ``runs.parquet``.
    sweep : Sweep
        The sweep they belong to.
    path : str, optional
        A varied parameter's key path.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    ok = df[df.status == "ok"]
    rows = -(-len(METRICS) // _PANEL_COLUMNS)
    fig = Figure(figsize=(3 * _PANEL_COLUMNS, 2.87 * rows))
    axes = fig.subplots(rows, _PANEL_COLUMNS, squeeze=False)
    for ax in axes.flat[len(METRICS):]:
        ax.set_visible(False)
    for ax, m in zip(axes.flat, METRICS):
        _panel(ax, ok, m, sweep, path)
    handles, labels = next((h for ax in axes.flat if (h := ax.get_legend_handles_labels())[1]), ([], []))
    if path is not None and labels:  # one legend for every panel, beside the title: no points hidden
        fig.legend(handles, labels, loc="upper right", ncol=len(labels), fontsize=8, frameon=False,
                   markerscale=2)
    about = "each metric per controller" if path is None else f"each metric against {path}"
    fig.suptitle(f"batchstill sweep of {sweep.base}: {about}; {sweep.runs} runs, {len(ok)} results ok",
                 fontsize=10)
    fig.subplots_adjust(**_GRID)  # fixed margins: tight_layout searches every text's bounding box
    return fig


def _panel(ax, ok, m: str, sweep: Sweep, path: str | None) -> None:
    """One panel of :func:`sweep_figure`: metric ``m`` of the results ``ok`` per controller, or
    against the parameter ``path``."""
    from matplotlib.ticker import FormatStrFormatter, MaxNLocator

    plain = FormatStrFormatter("%g")  # each label whole: no offset or multiplier over the title
    ax.set_title(m, fontsize=8, y=1.0)  # a fixed position: no bounding-box search per title
    ax.tick_params(labelsize=7)
    v = ok[m].to_numpy(dtype=float) if m in ok else np.array([])
    if not np.isfinite(v).any():
        ax.text(0.5, 0.5, "no finite value", ha="center", va="center", fontsize=8, color="0.4",
                transform=ax.transAxes)
        ax.set_xticks([])
        ax.set_yticks([])
        return
    if path is None:
        data = [ok.loc[ok.controller == c, m].to_numpy(dtype=float) for c in sweep.controllers]
        data = [d[np.isfinite(d)] for d in data]
        ax.boxplot([d if len(d) else [np.nan] for d in data], showfliers=True)
        ax.set_xticks(range(1, len(sweep.controllers) + 1), sweep.controllers, fontsize=7)
    else:
        for c in sweep.controllers:
            s = ok[ok.controller == c]
            ax.plot(s[path], s[m], ".", ms=3, label=c)
        ax.xaxis.set_major_locator(MaxNLocator(4))
        ax.xaxis.set_major_formatter(plain)
        ax.set_xlabel(path, fontsize=7, labelpad=1)
    if m in ("ise", "iae") and (v[np.isfinite(v)] > 0).all():
        ax.set_yscale("log")
    else:
        ax.yaxis.set_major_locator(MaxNLocator(5, integer=m == "controller_fallbacks"))
        ax.yaxis.set_major_formatter(plain)
        finite = v[np.isfinite(v)]
        if m == "controller_fallbacks" and finite.min() == finite.max():  # one count: ticks a count apart
            ax.set_ylim(finite.min() - 1, finite.max() + 1)
    ax.grid(alpha=0.3)
