"""Atomic file output: a file is either written whole or not at all."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np


def _atomic(path: Path, write) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return _atomic(path, lambda fh: fh.write(text.encode("utf-8")))


def write_bytes(path, data: bytes) -> Path:
    return _atomic(path, lambda fh: fh.write(data))


def _default(o):
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json(path, obj) -> Path:
    """Write ``obj`` as indented JSON atomically (NaN written as null)."""
    text = json.dumps(_clean(obj), indent=2, default=_default, allow_nan=False)
    return write_text(path, text + "\n")


def _clean(o):
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (float, np.floating)) and not np.isfinite(o):
        return None
    return o


def write_csv(path, frame) -> Path:
    """Write a DataFrame as CSV atomically: 12 significant digits, empty fields for NaN.

    All-numeric frames (every time series) go through numpy's formatter, several times faster
    than pandas' ``float_format``; others through pandas.
    """
    import io

    from pandas.api.types import is_numeric_dtype

    if all(is_numeric_dtype(dt) for dt in frame.dtypes):
        buf = io.StringIO()
        np.savetxt(buf, frame.to_numpy(dtype=float), delimiter=",", fmt="%.12g",
                   header=",".join(map(str, frame.columns)), comments="")
        text = buf.getvalue().replace(",nan", ",")
    else:
        text = frame.to_csv(index=False, float_format="%.12g")
    return write_text(path, text)


def save_figure(path, fig) -> Path:
    """Save a matplotlib figure as PNG atomically and close it."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return write_bytes(path, buf.getvalue())
