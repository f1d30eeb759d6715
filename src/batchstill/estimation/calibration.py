"""Calibration of the thermometers against the model at total reflux, before production.

Near the ethanol/water azeotrope a temperature says little about a composition: the bubble
temperature spans 0.12 K between x = 0.80 and 0.894, so that an offset of a class-A Pt100
(±0.31 K at 80 °C) reads a top-tray or drum composition anywhere in that range.  The model
says much more there: at total reflux the top of the column pinches against the azeotrope,
and the bubble temperature of its liquid, flat in the composition, is insensitive to what the
model gets wrong.  So over the last ``calibration_time`` minutes of the total-reflux startup
each thermometer is compared with the design model's temperature of the same stage, and the
mean difference is the thermometer's offset (a standard calibration against a reference;
the "calibrate against the model at total reflux" of docs/cgmc.md).

The design model is the column the scenario declares, started up at the nominal heat input:
what the plant does in its startup by construction (disturbances act in production only), so
that the calibration is exact on a noise-free plant built to its design.  Under noise the mean
of ``n`` readings carries a standard error ``s``; an offset is corrected only where it stands
out of the noise (``|b| > 3 s``), so that an unbiased noisy thermometer is not shifted by the
noise of its own calibration.  The same readings give the observers their start: the filtered
temperature at t_p (the model's temperature at t_p plus the readings' mean residual, less the
corrected offset) and the noise variance, instead of one noisy reading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..simulation.schedule import SENSORS, Noise, SensorFault

#: An offset is corrected only where it exceeds this many standard errors of its estimate.
SIGNIFICANCE = 3.0


@dataclass(frozen=True)
class Calibration:
    """The instruments' calibration at total reflux (one entry per sensor of
    :data:`~batchstill.simulation.schedule.SENSORS`; [K] for a thermometer, [Pa] for the
    pressure gauge, which is calibrated against the nominal pressure of the startup).

    Attributes
    ----------
    t_start, t_end : float
        The window of readings [min] (``t_end`` is t_p).
    readings : int
        Number of reading times in the window (a missing reading is left out of its sensor's
        numbers).
    offset : tuple of float
        Mean reading minus the model's value.
    standard_error : tuple of float
        Standard error of that mean (0 without noise).
    corrected : tuple of float
        The offset subtracted from every later reading (0 where it does not stand out of the
        noise).
    start : tuple of float
        The filtered reading at t_p, with the corrected offset taken out: the model's value.
    noise : tuple of float
        Standard deviation of the readings about the model.
    """

    t_start: float
    t_end: float
    readings: int
    offset: tuple
    standard_error: tuple
    corrected: tuple
    start: tuple
    noise: tuple

    def of(self, sensor: str) -> dict:
        """The numbers of one sensor (``"T_D"``, ``"T_NT"``, ..., ``"P"``)."""
        i = SENSORS.index(sensor)
        return {"offset": self.offset[i], "standard_error": self.standard_error[i],
                "corrected": self.corrected[i], "start": self.start[i], "noise": self.noise[i]}

    def summary(self) -> dict:
        """What ``metrics.json`` records (``meta.at_t_p.calibration``)."""
        return {"window_min": [self.t_start, self.t_end], "readings": self.readings,
                **{s: self.of(s) for s in SENSORS}}


def calibrate(column, startup_t: np.ndarray, startup_y: np.ndarray, *, window: float, noise: Noise,
              faults: tuple[SensorFault, ...] = ()) -> Calibration | None:
    """The :class:`Calibration` from the startup's recorded states over its last ``window``
    minutes, or None if ``window`` is 0 or the window holds fewer than 2 records.

    Parameters
    ----------
    column : Column
        The column (the design model and the sensors' stages).
    startup_t, startup_y : numpy.ndarray
        The startup's record times [min] and states (rows), ending at t_p.
    window : float
        Length of the calibration window [min].
    noise : Noise
        The instruments' noise; the calibration's readings draw from streams of their own
        (seed ``[noise.seed, 2, i]`` for sensor i), so that production's noise is unchanged.
    faults : tuple of SensorFault
        The sensor faults; those in force during the window act on its readings.

    Returns
    -------
    Calibration or None
    """
    from ..simulation.sensors import model_temperatures, read_instruments_at

    if window <= 0.0:
        return None
    t = np.asarray(startup_t, dtype=float)
    t_p = float(t[-1])
    keep = t >= t_p - window - 1e-9
    t, y = t[keep], np.asarray(startup_y, dtype=float)[keep]
    if t.size < 2:
        return None
    draws = np.column_stack([getattr(noise, s) * np.random.default_rng([noise.seed, 2, i]).standard_normal(t.size)
                             for i, s in enumerate(SENSORS)])
    measured = read_instruments_at(column, t, y, draws, faults)
    model = model_temperatures(column, y)
    resid = measured - model
    offset, se, corr, start, spread = [], [], [], [], []
    for i in range(len(SENSORS)):
        r = resid[np.isfinite(resid[:, i]), i]
        if r.size < 2:
            offset.append(math.nan), se.append(math.nan), corr.append(0.0), start.append(math.nan)
            spread.append(math.nan)
            continue
        b, sd_i = float(np.mean(r)), float(np.std(r, ddof=1))
        s = sd_i / math.sqrt(r.size)
        c = b if abs(b) > SIGNIFICANCE * s else 0.0
        offset.append(b), se.append(s), corr.append(c), spread.append(sd_i)
        start.append(float(model[-1, i]))
    return Calibration(float(t[0]), t_p, int(t.size), tuple(offset), tuple(se), tuple(corr), tuple(start),
                       tuple(spread))
