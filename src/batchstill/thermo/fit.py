"""Reading isobaric VLE data and fitting Wilson parameters to it."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .mixture import T0_C, Mixture, WilsonParameters
from .vle import azeotrope, bubble_point


@dataclass(frozen=True)
class VLEData:
    """Isobaric T-x-y data.

    Attributes
    ----------
    T : ndarray
        Bubble temperature [K].
    x, y : ndarray
        Liquid and vapour mole fractions of the light component [-].
    P : float
        Pressure [Pa].
    source : str
        Where the data come from (the file's comment lines).
    """

    T: np.ndarray
    x: np.ndarray
    y: np.ndarray
    P: float
    source: str = ""


def read_vle_csv(path, P: float = 101325.0) -> VLEData:
    """Read a CSV with columns ``T_C`` (or ``T_K``), ``x``, ``y``; ``#`` lines are the source.

    Raises ``ValueError`` naming the line and the problem on malformed input.

    Parameters
    ----------
    path : str or path-like
        The CSV file.
    P : float
        The data's pressure [Pa].

    Returns
    -------
    VLEData
        The points and their source.
    """
    if isinstance(path, (str, Path)):
        p = Path(path)
        if not p.is_file():
            what = "is a directory, not a file" if p.is_dir() else "does not exist"
            raise ValueError(f"VLE data file {str(p)!r} {what}")
        text = p.read_text(encoding="utf-8", errors="replace")
        name = str(p)
    else:  # a file-like object
        text = path.read()
        name = getattr(path, "name", "<data>")
    comments = [ln[1:].strip() for ln in text.splitlines() if ln.startswith("#")]
    body = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    if not body:
        raise ValueError(f"{name}: no header line (expected columns T_C or T_K, x, y)")
    reader = csv.DictReader(io.StringIO("\n".join(body)))
    cols = [c.strip() for c in (reader.fieldnames or [])]
    reader.fieldnames = cols
    tcol = "T_K" if "T_K" in cols else ("T_C" if "T_C" in cols else None)
    if tcol is None or "x" not in cols or "y" not in cols:
        shown = ascii(",".join(cols))[:80]
        raise ValueError(f"{name}: header {shown} must have columns T_C (or T_K), x and y")
    T, x, y = [], [], []
    for lineno, row in enumerate(reader, start=2):
        try:
            t, xi, yi = float(row[tcol]), float(row["x"]), float(row["y"])
        except (TypeError, ValueError):
            raise ValueError(f"{name}: data row {lineno - 1} is not numeric: {dict(row)}") from None
        for label, v in (("x", xi), ("y", yi)):
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name}: data row {lineno - 1}: {label} = {v} outside [0, 1]")
        tk = t + T0_C if tcol == "T_C" else t
        if not 100.0 < tk < 1500.0:
            raise ValueError(f"{name}: data row {lineno - 1}: temperature {tk} K outside (100, 1500) K")
        T.append(tk)
        x.append(xi)
        y.append(yi)
    if len(T) < 3:
        raise ValueError(f"{name}: at least 3 data rows are needed, got {len(T)}")
    source = comments[1] if len(comments) > 1 and comments[1].lower().startswith("source") else (
        comments[0] if comments else name)
    return VLEData(np.array(T), np.array(x), np.array(y), P, source)


def perry_ethanol_water() -> VLEData:
    """The ethanol/water 1 atm table of Perry's Handbook (1963), shipped with the package.

    Returns
    -------
    VLEData
        The table's points at 101 325 Pa and their source.
    """
    ref = resources.files("batchstill.thermo") / "data" / "ethanol_water_vle_1atm_perry.csv"
    with ref.open("r", encoding="utf-8") as fh:
        return read_vle_csv(fh)


@dataclass(frozen=True)
class FitStatistics:
    """Agreement of a mixture with VLE data [K and mole fraction]."""

    mean_abs_dT: float
    max_abs_dT: float
    mean_abs_dy: float
    max_abs_dy: float
    azeotrope_x: float | None
    azeotrope_T: float | None
    n_points: int

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def fit_statistics(mixture: Mixture, data: VLEData) -> FitStatistics:
    """Bubble-T and y deviations of ``mixture`` from ``data``, and its azeotrope."""
    bp = bubble_point(mixture, data.x, data.P)
    dT = np.abs(bp.T - data.T)
    dy = np.abs(bp.y - data.y)
    az = azeotrope(mixture, data.P)
    return FitStatistics(float(dT.mean()), float(dT.max()), float(dy.mean()), float(dy.max()),
                         None if az is None else float(az[0]), None if az is None else float(az[1]),
                         len(data.x))


def fit_wilson(mixture: Mixture, data: VLEData, *, scale_T: float = 1.0, scale_y: float = 0.01,
               fit_pure_points: bool = False) -> tuple[WilsonParameters, FitStatistics]:
    """Least-squares Wilson ``a12, a21`` [cal/mol] on bubble T and y.

    Residuals are ``(T_calc - T_exp)/scale_T`` [K] and ``(y_calc - y_exp)/scale_y``; the pure
    component points (x = 0 or 1) carry no information on the binary parameters and are left
    out unless ``fit_pure_points``.  Returns the parameters and the fit statistics on all points.

    Parameters
    ----------
    mixture : Mixture
        The components (their Wilson parameters are the starting point).
    data : VLEData
        Isobaric T-x-y points.
    scale_T, scale_y : float
        Weights of the residuals [K] and [-].
    fit_pure_points : bool
        Whether the points at x = 0 and 1 count.

    Returns
    -------
    tuple
        The fitted :class:`~batchstill.thermo.mixture.WilsonParameters` and the fit statistics.
    """
    from scipy.optimize import least_squares

    check_data(mixture, data)
    keep = np.ones_like(data.x, dtype=bool) if fit_pure_points else (data.x > 0) & (data.x < 1)
    x, T, y = data.x[keep], data.T[keep], data.y[keep]
    penalty = np.full(2 * len(x), 1e3)

    def residuals(a):
        try:
            m = mixture.with_wilson(WilsonParameters(a[0], a[1], mixture.wilson.volume_ratio))
            with np.errstate(all="ignore"):
                bp = bubble_point(m, x, data.P)
            r = np.concatenate([(bp.T - T) / scale_T, (bp.y - y) / scale_y])
        except (RuntimeError, ValueError, FloatingPointError, OverflowError):
            return penalty  # parameters where the bubble point has no solution
        return r if np.all(np.isfinite(r)) else penalty

    a0 = np.array([mixture.wilson.a12, mixture.wilson.a21])
    sol = least_squares(residuals, a0, x_scale=np.array([100.0, 100.0]), xtol=1e-12, ftol=1e-12,
                        bounds=([-5e4, -5e4], [5e4, 5e4]))
    if not sol.success or np.all(sol.fun == penalty):
        raise ValueError(f"{data.source or 'the data'}: the Wilson fit did not converge ({sol.message}); "
                         "check the data and the pressure")
    params = WilsonParameters(float(sol.x[0]), float(sol.x[1]), mixture.wilson.volume_ratio,
                              source=f"fitted to {data.source or 'user data'}")
    try:
        stats = fit_statistics(mixture.with_wilson(params), data)
    except (RuntimeError, ValueError) as err:
        raise ValueError(f"the fitted parameters a12 = {params.a12:.1f}, a21 = {params.a21:.1f} cal/mol do not give "
                         f"a bubble point at every data point ({err}); check the data") from None
    return params, stats


#: A fit worse than this is reported as poor (mean ``|dT|`` [K], mean ``|dy|`` [-]).
POOR_FIT = (2.0, 0.03)


def fit_warnings(stats: "FitStatistics", *, at_bound: bool = False) -> list[str]:
    """What a user must be told about a fit's quality (empty when it is good)."""
    out = []
    if stats.mean_abs_dT > POOR_FIT[0] or stats.mean_abs_dy > POOR_FIT[1]:
        out.append(f"the fit is poor: mean |dT| = {stats.mean_abs_dT:.3g} K (max {stats.max_abs_dT:.3g} K), "
                   f"mean |dy| = {stats.mean_abs_dy:.3g} (max {stats.max_abs_dy:.3g}); good VLE data fit within "
                   f"{POOR_FIT[0]} K and {POOR_FIT[1]}: check the data and --pressure")
    if at_bound:
        out.append("a parameter reached the search bound (|a| = 50 000 cal/mol): the data do not determine it")
    return out


def check_data(mixture: Mixture, data: VLEData) -> None:
    """Raise ``ValueError`` unless ``data`` can be fitted: binary points, the light component's
    compositions, and temperatures that belong to the stated pressure."""
    from .vle import saturation_temperature

    binary = (data.x > 0) & (data.x < 1)
    name = data.source or "the data"
    if int(binary.sum()) < 2:
        raise ValueError(f"{name}: {int(binary.sum())} point(s) with 0 < x < 1; at least 2 are needed to fit the "
                         "two Wilson parameters (pure-component points carry no information on them)")
    if np.all(data.y[binary] < data.x[binary]):
        raise ValueError(f"{name}: y < x at every point: the vapour is leaner than the liquid, so x and y are not "
                         f"mole fractions of the light component ({mixture.light.name}); swap the columns or "
                         "use 1 - x, 1 - y")
    with np.errstate(all="ignore"):
        t1 = float(saturation_temperature(mixture.light, data.P))
        t2 = float(saturation_temperature(mixture.heavy, data.P))
    lo, hi = min(t1, t2) - 25.0, max(t1, t2) + 25.0
    out = (data.T < lo) | (data.T > hi)
    if not (np.isfinite(t1) and np.isfinite(t2)) or np.any(out):
        i = int(np.argmax(out)) if np.any(out) else 0
        raise ValueError(f"{name}: the temperature {data.T[i]:.2f} K (row {i + 1}) cannot belong to {data.P:.6g} Pa: "
                         f"{mixture.light.name} and {mixture.heavy.name} boil at {t1:.2f} K and {t2:.2f} K there, "
                         "so the data should lie within 25 K of that range; is --pressure right?")
