"""Measure batchstill's speed and store it for the documentation's performance page.

Run from the repository (several minutes; ``--quick``: the startups and the bubble point only)::

    python docs/make_performance.py [--quick] [--repeat N]

It runs ``batchstill bench --json`` in a new process and writes ``docs/performance.json``: the
figures as measured, and what they were measured on (date, command, versions, cores). The
documentation build turns it into the table of ``docs/performance.md``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

OUT = Path(__file__).resolve().parent / "performance.json"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the startups and the bubble point only")
    parser.add_argument("--repeat", type=int, default=None, help="repetitions of each timing (bench's default)")
    args = parser.parse_args(argv)
    cmd = ["batchstill", "bench", "--json"] + (["--quick"] if args.quick else []) + (
        ["--repeat", str(args.repeat)] if args.repeat else [])
    run = subprocess.run([sys.executable, "-m", "batchstill", *cmd[1:]], capture_output=True, text=True, check=True)
    import batchstill

    doc = {"meta": {"date": datetime.date.today().isoformat(), "command": " ".join(cmd),
                    "batchstill": batchstill.__version__, "python": platform.python_version(),
                    "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
                    "machine": platform.machine()},
           "bench": json.loads(run.stdout)}
    OUT.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
