"""A sweep's folder: its chunk files, the table of runs, and what may resume there."""

from __future__ import annotations

import json
import math
import re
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


def write_parquet(path: Path, df) -> None:
    import io as _io

    from ..io import write_bytes

    buf = _io.BytesIO()
    df.to_parquet(buf, index=False, engine="pyarrow", compression="zstd")
    write_bytes(path, buf.getvalue())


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
    made them (another number of workers, a cluster, another ``runs``).  A file that cannot be
    read, or that does not hold its runs with one row per controller each, is removed (its
    runs are computed again)."""
    import pandas as pd

    done: dict[int, list[dict]] = {}
    for f in chunk_files(chunks_dir):
        m = _CHUNK.match(f.name)
        first, last = int(m.group(1)), int(m.group(2))
        try:
            rows = pd.read_parquet(f).to_dict("records")
        except Exception:  # noqa: BLE001 - a damaged chunk is recomputed
            f.unlink()
            continue
        by_run: dict[int, list[dict]] = {}
        for row in rows:
            by_run.setdefault(int(row["run"]), []).append(row)
        if (sorted(by_run) != list(range(first, last + 1))
                or any(sorted(r["controller"] for r in v) != sorted(sweep.controllers) for v in by_run.values())):
            f.unlink()
            continue
        for run, v in by_run.items():
            if run < sweep.runs:
                done.setdefault(run, v)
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
