"""A sweep's folder: its chunk files, the table of runs, and what may resume there."""

from __future__ import annotations

import hashlib
import json
import math
import re
import warnings
from pathlib import Path

from ..parallel import identity_difference
from .spec import METRICS, Sweep


def columns(sweep: Sweep) -> list[str]:
    return ["run", "controller", *[p.path for p in sweep.parameters], *METRICS, "status", "error", "wall_s"]


def frame(rows: list[dict], sweep: Sweep):
    import pandas as pd

    cols = columns(sweep)
    df = pd.DataFrame(rows, columns=cols)
    df["run"] = df["run"].astype("int64")
    integers = {p.path for p in sweep.parameters if p.integer}
    for c in cols:
        if c not in ("run", "controller", "status", "error"):
            df[c] = df[c].astype("int64" if c in integers else "float64")
    for c in ("controller", "status", "error"):
        df[c] = df[c].astype(str)
    order = {c: i for i, c in enumerate(sweep.controllers)}
    df["_o"] = df["controller"].map(order)
    return df.sort_values(["run", "_o"]).drop(columns="_o").reset_index(drop=True)


#: The key of a table's checksum in its parquet file's metadata.
CHECKSUM_KEY = b"batchstill.sha256"


def checksum(df) -> str:
    """SHA-256 of a table's columns, types and values (what a chunk file records of itself)."""
    import pandas as pd

    h = hashlib.sha256(json.dumps([list(map(str, df.columns)), [str(t) for t in df.dtypes]]).encode())
    h.update(pd.util.hash_pandas_object(df, index=False).to_numpy().tobytes())
    return h.hexdigest()


def write_parquet(path: Path, df) -> None:
    """``df`` as a parquet file (written atomically) that records its own :func:`checksum`."""
    import io as _io

    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..io import write_bytes

    table = pa.Table.from_pandas(df, preserve_index=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), CHECKSUM_KEY: checksum(df).encode()})
    buf = _io.BytesIO()
    pq.write_table(table, buf, compression="zstd")
    write_bytes(path, buf.getvalue())


def read_chunk(f: Path, sweep: Sweep, first: int, last: int) -> tuple[list[dict] | None, str]:
    """The rows of chunk file ``f`` of runs ``first`` to ``last``, or None and why it is not one
    of ``sweep``'s: not parquet, other columns, values that differ from its checksum, or not
    each of its runs with one row per controller."""
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(f)
        df = table.to_pandas()
    except Exception as err:  # noqa: BLE001 - whatever the file holds, it is recomputed
        return None, f"not a readable parquet file ({type(err).__name__})"
    if list(df.columns) != columns(sweep):
        return None, "its columns are not this sweep's"
    recorded = (table.schema.metadata or {}).get(CHECKSUM_KEY)
    if recorded is None or recorded.decode(errors="replace") != checksum(df):
        return None, "its values differ from the checksum it was written with"
    rows = df.to_dict("records")
    by_run: dict[int, list[dict]] = {}
    for row in rows:
        by_run.setdefault(int(row["run"]), []).append(row)
    if (sorted(by_run) != list(range(first, last + 1))
            or any(sorted(r["controller"] for r in v) != sorted(sweep.controllers) for v in by_run.values())):
        return None, f"it does not hold runs {first}-{last} with one row per controller"
    return rows, ""


def folder_fingerprint(folder) -> str | None:
    """The fingerprint in ``folder/sweep.json`` (None if it has none, or it is not a sweep's)."""
    try:
        doc = json.loads((Path(folder) / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    fp = doc.get("fingerprint") if isinstance(doc, dict) else None
    return fp if isinstance(fp, str) else None


def folder_problem(sweep: Sweep, folder) -> str | None:
    """Why ``sweep`` cannot run or resume in ``folder`` (None if it can: the folder is new,
    empty or ``sweep``'s): the folder holds files of no sweep, another sweep, or runs made by
    other code."""
    out = Path(folder)
    if not (out / "sweep.json").exists():
        if out.is_dir() and any(out.iterdir()):
            return f"{out}: the folder holds files that are not a batchstill sweep's; choose a new or empty folder"
        return None
    if not sweep.matches(folder_fingerprint(out)):
        return f"{out} holds the results of another sweep (its sweep.json differs); choose another folder or remove it"
    try:
        doc = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        doc = {}
    if "code" in doc and (diff := identity_difference(doc["code"])):
        return (f"{out} holds runs made by other code than this command's (the folder's -> this command's: "
                f"{diff}): their numbers may differ from this code's; choose another folder, or remove it "
                "to start again")
    return None


def plan_chunks(sweep: Sweep, workers: int, runs: list[int] | None = None) -> list[list[int]]:
    """The chunks (lists of consecutive runs) that compute ``runs`` (default: every run) on
    ``workers`` workers: ``sweep.chunk`` runs each, or about 16 chunks a worker (1 to 50 runs)."""
    runs = list(range(sweep.runs)) if runs is None else sorted(runs)
    size = sweep.chunk or max(1, min(50, math.ceil(len(runs) / max(1, 16 * workers))))
    plan: list[list[int]] = []
    for r in runs:
        if plan and len(plan[-1]) < size and plan[-1][-1] == r - 1:
            plan[-1].append(r)
        else:
            plan.append([r])
    return plan


#: A chunk file's name: its first and last run (``chunk-0000004-0000005.parquet``; the files of
#: batchstill <= 0.1.x also had the chunk's index first: ``chunk-00002-4-5.parquet``).
_CHUNK = re.compile(r"^chunk-(?:\d+-)?(\d+)-(\d+)\.parquet$")


def chunk_name(runs: list[int]) -> str:
    return f"chunk-{runs[0]:07d}-{runs[-1]:07d}.parquet"


def finished_runs(chunks_dir: Path, sweep: Sweep) -> dict[int, list[dict]]:
    """The rows of every run below ``sweep.runs`` that a chunk file holds, whatever chunks
    made them (another number of workers, a cluster, another ``runs``).  A file that is not a
    chunk of ``sweep``'s (:func:`read_chunk`) is removed with a warning: its runs are computed
    again."""
    done: dict[int, list[dict]] = {}
    for f in chunk_files(chunks_dir):
        m = _CHUNK.match(f.name)
        rows, why = read_chunk(f, sweep, int(m.group(1)), int(m.group(2)))
        if rows is None:
            warnings.warn(f"{f}: {why}; removed, its runs are computed again", stacklevel=2)
            f.unlink()
            continue
        by_run: dict[int, list[dict]] = {}
        for row in rows:
            by_run.setdefault(int(row["run"]), []).append(row)
        for run, v in by_run.items():
            if run < sweep.runs:
                done.setdefault(run, v)  # a run two chunk plans both hold: the first file's
    return done


def chunk_files(chunks_dir: Path) -> list[Path]:
    """The chunk files in ``chunks_dir`` (by their names), in order."""
    return sorted(f for f in chunks_dir.glob("chunk-*.parquet") if _CHUNK.match(f.name))


def own_files(sweep: Sweep, folder: Path) -> list[str]:
    """The files of ``sweep``'s folder that the sweep writes (paths relative to it): what its
    manifest lists, so that a file a user added there is never taken for the sweep's."""
    from .summary import figure_name

    return (["sweep.json", "runs.parquet", "summary.json"]
            + [figure_name(path) for path in [None] + [p.path for p in sweep.parameters]]
            + [f"chunks/{f.name}" for f in chunk_files(folder / "chunks")])


def remove_strays(chunks_dir: Path) -> None:
    """Remove the temporary files of chunk files that a process was writing when it died (the
    folder's lock is held, and no worker of this command is running)."""
    for stray in chunks_dir.glob(".chunk-*.tmp"):
        stray.unlink(missing_ok=True)
