"""What a production run leaves: the plant's record joined with the per-sample records."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from .events import SAMPLE_COLUMNS, RunStatus

if TYPE_CHECKING:
    from .engine import Plant

#: the columns of :meth:`Simulator.samples <batchstill.simulation.simulator.Simulator.samples>`
SAMPLES_FRAME = ("t_min",) + SAMPLE_COLUMNS


def sample_block(t_rows: np.ndarray, samples: pd.DataFrame) -> np.ndarray:
    """The sample columns (:data:`SAMPLE_COLUMNS`) for plant rows at times ``t_rows``: each row
    takes the sample at its time (NaN where there is none; rows between samples take the set
    point and demands in force).  One float array, rows x :data:`SAMPLE_COLUMNS`."""
    key = np.round(np.asarray(t_rows, dtype=float), 9)
    block = np.full((len(key), len(SAMPLE_COLUMNS)), np.nan)
    if len(samples) == 0:
        return block
    # each plant row takes the sample at its time (rounded to 1e-9 min; the last sample of a
    # time wins), vectorised: a sorted search instead of a per-column map
    if tuple(samples.columns) == SAMPLES_FRAME:  # the simulator's own records: one block, read once
        whole = samples.to_numpy(dtype=float)
        st, values = whole[:, 0], whole[:, 1:]
    else:
        st, values = samples["t_min"].to_numpy(dtype=float), samples[list(SAMPLE_COLUMNS)].to_numpy(dtype=float)
    st = np.round(st, 9)
    keep = np.r_[st[1:] != st[:-1], True] if len(st) > 1 else np.ones(len(st), dtype=bool)
    st = st[keep]
    order = np.argsort(st, kind="stable")
    st_sorted = st[order]
    pos = np.clip(np.searchsorted(st_sorted, key), 0, len(st_sorted) - 1)
    hit = st_sorted[pos] == key
    rows = order[pos]
    values = values[keep]
    block[hit] = values[rows[hit]]
    # rows between samples (a disturbance off the sample grid splits an interval): the set point
    # and the demands in force are the last sample's; readings and estimates were not taken
    between = (key >= st_sorted[0] - 1e-9) & ~hit
    if between.any():
        for c in ("x_D_sp", "R_cmd", "D_cmd"):
            j = SAMPLE_COLUMNS.index(c)
            src = block[:, j]
            last = np.maximum.accumulate(np.where(np.isfinite(src), np.arange(len(src)), -1))  # a forward fill
            filled = np.where(last >= 0, src[np.maximum(last, 0)], np.nan)
            src[between] = filled[between]
    return block


def join_samples(ts: pd.DataFrame, samples: pd.DataFrame) -> pd.DataFrame:
    """Plant rows with the sample columns joined on time (NaN where there is no sample)."""
    new = pd.DataFrame(sample_block(ts["t_min"].to_numpy(dtype=float), samples), columns=list(SAMPLE_COLUMNS),
                       index=ts.index)
    return pd.concat([ts.drop(columns=[c for c in SAMPLE_COLUMNS if c in ts.columns]), new], axis=1)


# -- the built-in loop -----------------------------------------------------------------------------------

@dataclass
class ProductionOutcome:
    """A production run: the plant (with every recorded row), the per-sample records and how
    it ended.

    Attributes
    ----------
    plant : Plant
        The batch, with every row recorded from t = 0.
    samples : pandas.DataFrame
        One row per control sample (:data:`~batchstill.simulation.events.SAMPLE_COLUMNS`).
    message : str or None
        Why the batch ended early (a stop event, a failure); None if it reached its end.
    controller_fallbacks : int
        Samples at which the controller held a safe output, and demands that were not numbers.
    events : list of Event
        What happened, in time order.
    meta : dict
        Extra information about the run.
    status : RunStatus
        How it ended.
    """

    plant: Plant
    samples: pd.DataFrame
    message: str | None = None
    controller_fallbacks: int = 0
    events: list = field(default_factory=list)
    meta: dict = field(default_factory=dict)
    status: RunStatus = RunStatus.OK

    def timeseries(self) -> pd.DataFrame:
        """Plant rows with the sample columns joined on time (NaN before production).

        Returns
        -------
        pandas.DataFrame
            The columns of ``docs/output.md``, one row per plant output time.
        """
        return join_samples(self.plant.result().timeseries, self.samples)

    def columns(self) -> dict[str, np.ndarray]:
        """The columns of :meth:`timeseries` as arrays (name -> values, the same numbers),
        without building the table: for a caller that only computes metrics (a sweep's runs).

        Returns
        -------
        dict of str to numpy.ndarray
            Column name -> values.
        """
        from .result import table_names

        block, _ = self.plant.table()
        out = {name: block[:, j] for j, name in enumerate(table_names(self.plant.column))}
        sb = sample_block(block[:, 0], self.samples)
        out.update((name, sb[:, j]) for j, name in enumerate(SAMPLE_COLUMNS))
        return out
