"""``batchstill reproduce`` on several processes: the same files as on one, and the folder
contract kept when a worker fails or dies.  What forks runs in a new interpreter
(``in_new_process``): a process with another thread runs everything itself."""

from __future__ import annotations

import json
import re

import pytest

from batchstill import report
from batchstill.io import verify_folder

# fig2 runs in the command's process (startup only), fig3 too (the first with production runs:
# it loads the closed loop), then fig4 and fig8 on the forked workers
IDS = ["fig2", "fig3", "fig4", "fig8"]


def _files(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _without_times(md: str) -> str:
    return re.sub(r"Run time [0-9.]+ s", "Run time", md)


@pytest.mark.system
def test_reproduce_on_two_processes_writes_the_same_files_as_on_one(tmp_path, in_new_process):
    pooled = json.loads(in_new_process(f"""
        import json, sys
        from batchstill import report
        pooled, real = [], report._run_in_pool
        report._run_in_pool = lambda left, *a, **k: (pooled.append(list(left)), real(left, *a, **k))
        report.reproduce_all(sys.argv[1] + "/one", scenario_ids={IDS!r}, supplements=False, workers=1)
        assert pooled == []
        report.reproduce_all(sys.argv[1] + "/two", scenario_ids={IDS!r}, supplements=False, workers=2)
        print(json.dumps(pooled))
        """, tmp_path))
    assert pooled == [[2, 3]], pooled  # fig4 and fig8 ran on the workers
    one, two = tmp_path / "one", tmp_path / "two"
    a, b = _files(one), _files(two)
    assert set(a) == set(b)
    for name in a:
        if name.endswith((".csv", "metrics.json")):  # every number, to the last digit
            assert a[name] == b[name], name
    assert _without_times((one / "report.md").read_text()) == _without_times((two / "report.md").read_text())
    assert verify_folder(two) == []


@pytest.mark.parametrize("workers", [0, -1, 1.5, True, "2", 1025])
def test_reproduces_workers_must_be_a_count_of_processes(tmp_path, workers):
    out = tmp_path / "o"
    with pytest.raises(ValueError, match=r"workers = .* must be an integer in \[1, 1024\]"):
        report.reproduce_all(out, scenario_ids=["fig2"], workers=workers)
    assert not out.exists()


@pytest.mark.system
@pytest.mark.parametrize("kind", ["raises", "dies"])
def test_a_worker_that_fails_or_dies_leaves_nothing(tmp_path, in_new_process, kind):
    said = in_new_process(f"""
        import os, signal, sys
        from batchstill import report
        real, command = report._run_entry, os.getpid()

        def run(entry, *a):  # the forked workers inherit it
            if entry[1].id == "fig8":
                assert os.getpid() != command, "fig8 ran in the command's process"
                if {kind!r} == "dies":
                    os.kill(os.getpid(), signal.SIGKILL)
                raise ArithmeticError("fig8 could not be computed")
            return real(entry, *a)

        report._run_entry = run
        try:
            report.reproduce_all(sys.argv[1] + "/o", scenario_ids={IDS!r}, supplements=False, workers=2)
        except Exception as err:
            print(type(err).__name__ + ": " + str(err))
        """, tmp_path)
    if kind == "raises":  # the worker's error, as one process would raise it
        assert said.strip() == "ArithmeticError: fig8 could not be computed"
    else:
        assert said.strip() == ("RuntimeError: a worker process died (killed by SIGKILL); the reproduction stops "
                                "and nothing was written")
    assert [p.name for p in tmp_path.iterdir()] == []  # no output, no staging folder, no lock


def test_a_reproduction_beside_another_thread_runs_on_one_process(tmp_path, monkeypatch):
    import threading

    pooled = []
    monkeypatch.setattr(report, "_run_in_pool", lambda *a, **k: pooled.append(a))
    out, errors = tmp_path / "o", []

    def work():
        try:
            report.reproduce_all(out, scenario_ids=["fig2", "fig3", "fig4"], supplements=False, workers=2)
        except BaseException as err:  # noqa: BLE001 - reported below
            errors.append(err)

    t = threading.Thread(target=work)  # this thread and the main one: a process that is not forked
    t.start()
    t.join()
    assert errors == [] and pooled == []
    assert verify_folder(out) == [] and (out / "fig4" / "metrics.json").exists()
