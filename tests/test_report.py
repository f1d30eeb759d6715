"""Reproducing the paper (batchstill.report): every file, the same numbers as stored, on one or two processes."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
from support import one_message

from batchstill import report
from batchstill.cli import main
from batchstill.io import verify_folder
from batchstill.scenarios import SCENARIOS


def test_reproduce_exits_1_when_a_scenario_ends_early(tmp_path, monkeypatch, capsys):
    from batchstill import report

    monkeypatch.setattr(report, "reproduce_all", lambda out, **kw: {
        "markdown": Path(out) / "report.md", "html": Path(out) / "report.html", "failed": ["fig9"], "claims": []})
    assert main(["reproduce", "--out", str(tmp_path / "r")]) == 1
    assert "fig9" in one_message(capsys.readouterr().err)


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


@pytest.mark.system
def test_reproduce_writes_every_file(tmp_path):
    from batchstill.cli import main

    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    for sid, scn in SCENARIOS.items():
        d = tmp_path / sid
        assert (d / f"{sid}.png").exists()
        m = json.loads((d / "metrics.json").read_text())
        if scn.kind == "control":
            for run in scn.controllers:
                assert (d / f"timeseries_{run}.csv").exists()
            assert set(m["runs"]) == set(scn.controllers)
        elif scn.kind == "estimator":
            assert (d / "timeseries.csv").exists()
            keys = {"ise", "iae", "max_abs_error", "reflux_total_variation", "time_at_reflux_bound_min",
                    "drum_holdup_range_pct", "distillate_mol", "distillate_purity",
                    "conservation_total_rel_error", "conservation_ethanol_rel_error", "estimator"}
            assert keys <= set(m["runs"]["open_loop"])
            assert {"Vy_rmse", "kB_rmse", "Vy_settle_min", "kB_settle_min"} <= set(m["runs"]["open_loop"]["estimator"])
    for variant in ("fig8_paper_drum", "fig3_ase_corrected", "fig8_level_retuned"):
        assert (tmp_path / variant / "metrics.json").exists()
    md = (tmp_path / "report.md").read_text()
    html = (tmp_path / "report.html").read_text()
    for text in (md, html):
        # both verdicts appear, as verdicts (a bare "reproduced" would match inside "not reproduced")
        assert "**not reproduced**" in text or "<strong>not reproduced</strong>" in text
        assert re.search(r"(?<!not )(\*\*|<strong>)reproduced(\*\*|</strong>)", text)
        assert "Deviations from the paper" in text and "numpy" in text
        for section in ("Headline", "Glossary", "Our self-checks", "On the paper's own drum model",
                        "Beyond the paper"):
            assert section in text
    for i in range(2, 12):
        assert f"fig{i}/fig{i}.png" in md
    assert "data:image/png;base64," in html and "<img src='fig" not in html  # figures embedded
    _same_numbers_as_stored(tmp_path)


REFERENCE = Path(__file__).parent / "data" / "reproduce_metrics"


def _numbers_differ(ours, ref, path=""):
    """The first place where ``ours`` and the stored ``ref`` differ: a number by more than 1e-9
    relative (1e-12 absolute near zero), any other value, a key or a length at all."""
    if isinstance(ref, dict):
        if not isinstance(ours, dict) or set(ours) != set(ref):
            return f"{path}: keys {sorted(ours) if isinstance(ours, dict) else ours!r} != {sorted(ref)}"
        return next((d for k in ref if (d := _numbers_differ(ours[k], ref[k], f"{path}.{k}"))), None)
    if isinstance(ref, list):
        if not isinstance(ours, list) or len(ours) != len(ref):
            return f"{path}: {ours!r} != {ref!r}"
        return next((d for i, (a, b) in enumerate(zip(ours, ref)) if (d := _numbers_differ(a, b, f"{path}[{i}]"))), None)
    if isinstance(ref, float) and not isinstance(ours, bool) and isinstance(ours, (int, float)):
        if not math.isclose(ours, ref, rel_tol=1e-9, abs_tol=1e-12) and not (math.isnan(ours) and math.isnan(ref)):
            return f"{path}: {ours!r} != {ref!r}"
        return None
    return None if ours == ref else f"{path}: {ours!r} != {ref!r}"


def _same_numbers_as_stored(out):
    """Every ``metrics.json`` of a reproduction equals the stored copy of main's outputs
    (``tests/data/reproduce_metrics``, written by ``batchstill reproduce``; the folder's git log
    names each deliberate change of a result): a restructuring of the code changes no number."""
    stored = sorted(p.stem for p in REFERENCE.glob("*.json"))
    written = sorted(p.parent.name for p in out.glob("*/metrics.json"))
    assert written == stored
    for sid in stored:
        ours = json.loads((out / sid / "metrics.json").read_text())
        ours["meta"].pop("versions")
        diff = _numbers_differ(ours, json.loads((REFERENCE / f"{sid}.json").read_text()))
        assert diff is None, f"{sid}{diff}"
