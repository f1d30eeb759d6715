"""Atomic output: a file is written whole or not at all, and a run's folder appears whole or not
at all.

The folder contract (:func:`output_folder`): a run builds its files in a hidden sibling
``.<name>.batchstill-<random>`` and, once every file is written, adds ``manifest.json`` (every
file with its size and SHA-256) and swaps the folder in.  A run that fails or is interrupted
leaves the earlier contents of the folder untouched (and removes its staging folder; one left by
a killed process is removed by the next run into the folder).  A folder is only replaced if it
is empty or holds an earlier batchstill run and nothing else: every file listed in its
``manifest.json`` with the size and SHA-256 it has there; a folder with other files, or with
a file that was edited, is refused.  Two runs into one folder at once: the second is refused
(:class:`FolderBusy`) before it computes anything.  Files and folders are created with the
permissions the umask allows (as ``open`` would), not private ones.
"""

from __future__ import annotations

import errno
import glob
import hashlib
import json
import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .interrupts import critical

#: What a run's file names may contain (a user string never chooses where a file goes).
_SAFE = re.compile(r"[^A-Za-z0-9_.\-]")
MANIFEST = "manifest.json"
_STAGING = ".batchstill-"

#: The longest file or folder name (bytes) that Linux's file systems take.
NAME_MAX = 255


def _umask() -> int:
    m = os.umask(0o022)
    os.umask(m)
    return m


def safe_name(name: str) -> str:
    """``name`` as one harmless file name: characters other than letters, digits, ``_``, ``-``
    and ``.`` become ``_``, and it never starts with a dot (so it is never ``..``).

    >>> safe_name("../../x.png")
    '_.._.._x.png'
    """
    out = _SAFE.sub("_", str(name))[:200]
    if not out or out.startswith("."):
        out = "_" + out
    return out


def _hidden(name: str) -> str:
    """The stem of the hidden siblings of file or folder ``name`` (its temporary file, staging
    folder, lock): ``.name``, or for a name too long to take a suffix within the file system's
    255 bytes a name of the same start and a hash of the whole."""
    raw = os.fsencode(name)
    if len(raw) <= 200:
        return f".{name}"
    return "." + os.fsdecode(raw[:150]) + "~" + hashlib.sha256(raw).hexdigest()[:16]


def _atomic(path: Path, write) -> Path:
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with critical():  # the temporary file is always known to the clean-up below
            fd, tmp = tempfile.mkstemp(prefix=f"{_hidden(path.name)}.", suffix=".tmp", dir=path.parent)
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; honour the umask like open()
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as err:
        if tmp is not None:
            with critical():
                try:
                    os.unlink(tmp)
                except FileNotFoundError:
                    pass
        if isinstance(err, OSError) and not isinstance(err, OutputError):
            raise _output_error(path, err) from None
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


#: Figure formats by file suffix.
FIGURE_FORMATS = ("png", "svg", "pdf")


def save_figure(path, fig, *, close: bool = True) -> Path:
    """Save a matplotlib figure atomically in the format its suffix names (``.png``, ``.svg``,
    ``.pdf``) and close it (unless ``close`` is False)."""
    import io

    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    try:
        if fmt not in FIGURE_FORMATS:
            raise ValueError(f"{path}: a figure file must end in one of "
                             + ", ".join("." + f for f in FIGURE_FORMATS))
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=110, metadata={"CreationDate": None} if fmt == "pdf" else
                    ({"Date": None} if fmt == "svg" else None))
    finally:
        if close and getattr(fig.canvas, "manager", None) is not None:  # pyplot's figure (a bare Figure has none)
            import matplotlib.pyplot as plt

            plt.close(fig)
    return write_bytes(path, buf.getvalue())


# ------------------------------------------------------------------------------------------
# the output folder
# ------------------------------------------------------------------------------------------

class FolderBusy(ValueError):
    """Another batchstill run is writing into this folder."""


def check_output_folder(out, option: str = "--out") -> Path:
    """``out`` (the folder it links to, for a symbolic link) if a run may write there (see the
    module docstring), else ``ValueError``."""
    if str(out) == "":
        raise ValueError(f"{option} is empty: name the output folder")
    p = Path(out)
    for part in p.parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise ValueError(f"{option} {p}: the name {part[:40]!r}... is {len(os.fsencode(part))} bytes long, more "
                             f"than a file system allows ({NAME_MAX})")
    if p.is_symlink():  # the link's folder is the run's: replaced inside, the link kept
        try:
            p = Path(os.path.realpath(p, strict=True))
        except FileNotFoundError:  # a dangling link: its target is made
            p = Path(os.path.realpath(p))
        except OSError as err:
            raise ValueError(f"{option} {p}: a symbolic link that leads nowhere ({err.strerror})") from None
    check_parents(p, option, include_self=True)
    if p.is_dir() and (why := foreign_entry(p)) is not None:
        raise ValueError(f"{option} {p}: the folder holds files that are not a batchstill run's ({why}); "
                         "choose a new or empty folder")
    return p


def check_parents(path, option: str, *, include_self: bool = False) -> None:
    """``ValueError`` if the nearest existing one of ``path``'s folders (and ``path`` itself with
    ``include_self``) is not a folder, or if that nearest existing parent of ``path`` cannot be
    written (permissions, a read-only file system): nothing could be written there."""
    p = Path(path)
    for q in ([p] if include_self else []) + list(p.parents):
        if q.exists():
            if not q.is_dir():
                raise ValueError(f"{option} {p}: {q} exists and is not a directory")
            break
    for q in p.parents:  # a file, or a folder's hidden staging sibling, is made in the parent
        if q.exists():
            if not os.access(q, os.W_OK | os.X_OK):
                raise ValueError(f"{option} {p}: cannot write in {q} (no permission, or a read-only file system)")
            break


class OutputError(OSError):
    """A file or folder of the output could not be written (the disk is full, the file system
    went read-only): the message names the file or folder the user asked for, not a hidden
    temporary one."""


def _output_error(path: Path, err: OSError) -> OutputError:
    why = getattr(err, "reason", None) or err.strerror or type(err).__name__
    out = OutputError(err.errno, f"cannot write {path}: {why}")
    out.path, out.reason = Path(path), why
    return out


def foreign_entry(p: Path) -> str | None:
    """What in folder ``p`` keeps it from being replaced (None: it is empty, or holds an earlier
    batchstill run and nothing else): no manifest of ours, or a file or folder not in it, or a
    file that differs from it (a user's edit).  A file of the manifest that is gone is no loss."""
    try:
        if not any(os.scandir(p)):
            return None
        man = json.loads((p / MANIFEST).read_text(encoding="utf-8"))
        files = man["files"] if "batchstill" in man else None
        listed = {name: (int(info["bytes"]), str(info["sha256"])) for name, info in files.items()}
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return "no manifest.json of a batchstill run"
    folders = {q.as_posix() for name in listed for q in Path(name).parents} - {"."}
    for root, dirs, names in os.walk(p):
        rel = Path(root).relative_to(p)
        for d in dirs:
            if (rel / d).as_posix() not in folders:
                return f"{(rel / d).as_posix()}/: not in the manifest"
        for name in names:
            key = (rel / name).as_posix()
            if key == MANIFEST:
                continue
            if key not in listed:
                return f"{key}: not in the manifest"
            f = Path(root) / name
            if f.is_symlink() or f.stat().st_size != listed[key][0] or _sha256(f) != listed[key][1]:
                return f"{key}: differs from the manifest"
    return None


def _tidy(p: Path) -> None:
    """Remove staging folders left by a killed run into ``p``."""
    for e in p.parent.glob(f"{glob.escape(_hidden(p.name))}{_STAGING}*"):
        shutil.rmtree(e, ignore_errors=True)


#: Descriptors of the folder locks this process holds (a forked child closes its copies: see
#: :func:`_forget_locks_in_child`).
_HELD_LOCKS: set[int] = set()


def _forget_locks_in_child() -> None:
    """In a forked child (a sweep's local worker): close the inherited descriptors of the
    parent's folder locks.  The parent keeps its locks, and a parent killed while the child
    finishes its chunk leaves its folder free for the resume at once."""
    for fd in list(_HELD_LOCKS):
        try:
            os.close(fd)
        except OSError:
            pass
    _HELD_LOCKS.clear()


os.register_at_fork(after_in_child=_forget_locks_in_child)


@contextmanager
def folder_lock(out):
    """Hold the lock of output folder ``out`` (:class:`FolderBusy` at once if another run holds
    it).  The lock file, a hidden sibling, is removed when the lock is released."""
    import fcntl

    p = Path(out)
    p.parent.mkdir(parents=True, exist_ok=True)
    lock = p.parent / f"{_hidden(p.name)}.batchstill-lock"
    with critical():  # an interrupt here would leave the lock file behind
        while True:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as err:
                os.close(fd)
                if err.errno in (errno.EAGAIN, errno.EACCES):
                    raise FolderBusy(f"--out {p}: another batchstill run is writing into this folder") from None
                raise
            try:  # the file may have been removed by the previous holder between open and lock
                same = os.fstat(fd).st_ino == os.stat(lock).st_ino
            except FileNotFoundError:
                same = False
            if same:
                _HELD_LOCKS.add(fd)
                break
            os.close(fd)
    try:
        yield p
    finally:
        with critical():
            try:
                os.unlink(lock)
            except FileNotFoundError:
                pass
            _HELD_LOCKS.discard(fd)
            os.close(fd)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_manifest(folder: Path, extra: dict | None = None, only=None) -> Path:
    """``folder/manifest.json``: every file below ``folder`` (or the files ``only``, paths
    relative to it, that exist) with its size and SHA-256."""
    from . import __version__

    folder = Path(folder)
    paths = sorted(folder.rglob("*")) if only is None else sorted(folder / name for name in only)
    files = {}
    for f in paths:
        if f.is_file() and f != folder / MANIFEST:
            files[f.relative_to(folder).as_posix()] = {"bytes": f.stat().st_size, "sha256": _sha256(f)}
    return write_json(folder / MANIFEST, {"batchstill": __version__, "complete": True, **(extra or {}),
                                          "files": files})


def verify_folder(folder) -> list[str]:
    """Problems of a finished output folder (empty list: complete and intact).

    Parameters
    ----------
    folder : str or path-like
        A folder written by ``run``, ``reproduce`` or ``sweep``.

    Returns
    -------
    list of str
        Its problems: a file missing, changed or not in the manifest.
    """
    folder = Path(folder)
    try:
        man = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        return [f"{folder / MANIFEST}: {err}"]
    problems = []
    for name, info in man.get("files", {}).items():
        f = folder / name
        if not f.is_file():
            problems.append(f"{name}: missing")
        elif f.stat().st_size != info["bytes"] or _sha256(f) != info["sha256"]:
            problems.append(f"{name}: differs from the manifest")
    listed = set(man.get("files", {})) | {MANIFEST}
    problems += [f"{f.relative_to(folder).as_posix()}: not in the manifest"
                 for f in folder.rglob("*") if f.is_file() and f.relative_to(folder).as_posix() not in listed]
    return problems


@contextmanager
def output_folder(out, *, lock: bool = True, extra: dict | None = None):
    """Build a run's files in a staging folder (yielded) and swap it in as ``out`` on success,
    with a manifest (see the module docstring).  On an exception (an interrupt included) the
    staging folder is removed and ``out`` keeps its earlier contents.

    Parameters
    ----------
    out : str or path-like
        The output folder.
    lock : bool
        Hold the folder's lock meanwhile (False when the caller holds it).
    extra : dict, optional
        Added to the manifest.

    Yields
    ------
    pathlib.Path
        The staging folder to write into.
    """
    p = check_output_folder(out)
    cm = folder_lock(p) if lock else _nolock(p)
    with cm:
        staging = p.parent / f"{_hidden(p.name)}{_STAGING}{os.getpid()}-{os.urandom(4).hex()}"
        ours = True  # an OSError of the staging or the swap is a write failure of the output
        try:
            with critical():
                _tidy(p)
                p.parent.mkdir(parents=True, exist_ok=True)
                os.mkdir(staging, 0o777 & ~_umask())
            ours = False
            yield staging
            ours = True
            with critical():  # the swap is never cut in half
                write_manifest(staging, extra)
                check_output_folder(p)  # still ours to replace
                if p.exists():
                    old = p.parent / f"{_hidden(p.name)}{_STAGING}old-{os.getpid()}-{os.urandom(4).hex()}"
                    os.replace(p, old)
                    os.replace(staging, p)
                    shutil.rmtree(old, ignore_errors=True)
                else:
                    os.replace(staging, p)
        except BaseException as err:
            with critical():
                shutil.rmtree(staging, ignore_errors=True)
            if isinstance(err, OutputError) and staging in err.path.parents:  # named as it would have been
                raise _output_error(p / err.path.relative_to(staging), err) from None
            if ours and isinstance(err, OSError) and not isinstance(err, OutputError):
                raise _output_error(p, err) from None
            raise


@contextmanager
def _nolock(p):
    yield p
