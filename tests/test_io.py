"""Output folders (batchstill.io): written whole or not at all, atomic, safe names, the umask."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import time

import pytest
from support import PY, listing, one_message, patience, short, sub, toml_of

from batchstill.cli import main
from batchstill.io import verify_folder
from batchstill.scenarios.runner import run_scenario


def test_a_run_into_an_earlier_runs_folder_replaces_it_whole(tmp_path):
    out = tmp_path / "o"
    assert main(["run", "fig2", "--out", str(out)]) == 0
    first = listing(out)
    f = toml_of(short("fig3"), tmp_path)
    assert main(["run", "--config", str(f), "--out", str(out)]) == 0
    second = listing(out)
    assert "fig2.png" in first and "fig2.png" not in second  # nothing stale is left beside
    assert verify_folder(out) == []
    assert json.loads((out / "manifest.json").read_text())["scenario"] == "fig3"


def test_a_folder_with_foreign_files_is_refused_before_computing(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    assert main(["run", "fig2", "--out", str(out)]) == 2
    assert "not a batchstill run" in one_message(capsys.readouterr().err)
    assert (out / "thesis.tex").read_text() == "precious"


@pytest.mark.parametrize("change, why", [
    (lambda out: (out / "thesis.tex").write_text("precious"), "thesis.tex: not in the manifest"),
    (lambda out: (out / "notes").mkdir(), "notes/: not in the manifest"),
    (lambda out: (out / "metrics.json").write_text('{"mine": 1}'), "metrics.json: differs from the manifest"),
])
def test_an_earlier_run_to_which_the_user_added_or_edited_is_kept(tmp_path, capsys, change, why):
    out = tmp_path / "o"
    assert main(["run", "fig2", "--out", str(out)]) == 0
    change(out)
    before = listing(out)
    capsys.readouterr()
    assert main(["run", "fig2", "--out", str(out)]) == 2
    assert why in one_message(capsys.readouterr().err)
    assert listing(out) == before


def test_an_earlier_run_missing_one_of_its_files_is_replaced(tmp_path):
    out = tmp_path / "o"
    assert main(["run", "fig2", "--out", str(out)]) == 0
    (out / "fig2.png").unlink()  # nothing of the user's is lost
    assert main(["run", "fig2", "--out", str(out)]) == 0
    assert verify_folder(out) == []


def test_a_link_to_a_folder_keeps_its_link_and_the_run_replaces_the_folder_it_names(tmp_path):
    target, link = tmp_path / "runs" / "today", tmp_path / "latest"
    assert main(["run", "fig2", "--out", str(target)]) == 0
    link.symlink_to(target, target_is_directory=True)
    assert main(["run", "--config", str(toml_of(short("fig3"), tmp_path)), "--out", str(link)]) == 0
    assert link.is_symlink() and json.loads((target / "manifest.json").read_text())["scenario"] == "fig3"
    assert verify_folder(target) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["latest", "runs", "s.toml"]  # no hidden sibling left
    assert sorted(p.name for p in target.parent.iterdir()) == ["today"]
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    assert main(["run", "fig2", "--out", str(loop)]) == 2  # refused, the link left as it was
    assert loop.is_symlink() and os.readlink(loop) == str(loop)
    dangling = tmp_path / "next"
    dangling.symlink_to(tmp_path / "runs" / "tomorrow")
    assert main(["run", "fig2", "--out", str(dangling)]) == 0
    assert dangling.is_symlink() and verify_folder(tmp_path / "runs" / "tomorrow") == []


@pytest.mark.parametrize("length", [200, 226, 240, 255])
def test_a_folder_name_of_any_legal_length_is_written_and_replaced(tmp_path, length):
    out = tmp_path / ("r" * (length - 2) + "é")  # 2 bytes: the limit is in bytes
    for _ in range(2):  # new, then over the earlier run
        assert main(["--quiet", "run", "fig2", "--out", str(out)]) == 0
        assert verify_folder(out) == [] and [p.name for p in tmp_path.iterdir()] == [out.name]


def test_a_folder_name_longer_than_the_file_system_allows_is_refused_before_computing(tmp_path, capsys):
    out = tmp_path / ("r" * 256)
    assert main(["run", "fig2", "--out", str(out)]) == 2
    assert "is 256 bytes long, more than a file system allows (255)" in one_message(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.system
def test_a_killed_run_leaves_the_earlier_outputs_intact_and_the_next_run_tidies_up(tmp_path):
    out = tmp_path / "o"
    assert main(["run", "fig2", "--out", str(out)]) == 0
    before = {n: (out / n).read_bytes() for n in listing(out)}
    p = subprocess.Popen([PY, "-m", "batchstill", "run", "fig8", "--out", str(out)], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    time.sleep(2.0)
    p.kill()
    p.wait(timeout=patience(30))
    if not (out / "fig8.png").exists():  # killed before the swap: the old run is intact
        assert {n: (out / n).read_bytes() for n in listing(out)} == before
    assert verify_folder(out) == []
    assert main(["run", "fig2", "--out", str(out)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no staging folder or lock left


@pytest.mark.system
def test_two_runs_into_one_folder_at_once_never_mix(tmp_path):
    out = tmp_path / "o"
    procs = [subprocess.Popen([PY, "-m", "batchstill", "run", sid, "--out", str(out)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for sid in ("fig8", "fig3")]
    res = [(p.wait(timeout=patience(120)), p.stderr.read()) for p in procs]
    codes = sorted(c for c, _ in res)
    assert codes in ([0, 0], [0, 2]), res
    for c, err in res:
        if c == 2:
            assert "another batchstill run" in one_message(err)
    assert verify_folder(out) == []
    sid = json.loads((out / "manifest.json").read_text())["scenario"]
    assert sid in ("fig8", "fig3") and f"{sid}.png" in listing(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


@pytest.mark.parametrize("bad_id", ["../../x", "/tmp/evil", "a/b", "..", ".hidden", "x" * 65, "", "a b"])
def test_a_scenario_id_never_chooses_where_a_file_goes(tmp_path, bad_id, capsys):
    f = toml_of(short("fig3"), tmp_path, edit=sub(r'^id = .*$', f'id = {json.dumps(bad_id)}'))
    assert main(["run", "--config", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "scenario.id" in one_message(capsys.readouterr().err)
    assert not (tmp_path / "o").exists()


def test_run_names_from_the_library_become_safe_file_names(tmp_path):
    from batchstill.scenarios.runner import builtin_run

    scn = short("fig8", controllers=("pi",))
    oc = run_scenario(scn, figures=False, controllers={"../../escape": lambda ctx: builtin_run("pi", ctx)})
    out = tmp_path / "deep" / "o"
    paths = oc.write(out)
    assert all(p.resolve().parent == out.resolve() for p in paths)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["deep"]
    assert sorted(p.name for p in (tmp_path / "deep").iterdir()) == ["o"]


def test_an_empty_out_is_refused(tmp_path, capsys):
    assert main(["run", "fig2", "--out", ""]) == 2
    assert "--out is empty" in one_message(capsys.readouterr().err)


@pytest.mark.system
@pytest.mark.parametrize("umask,file_mode,dir_mode", [(0o022, 0o644, 0o755), (0o002, 0o664, 0o775)])
def test_outputs_honour_the_umask(tmp_path, umask, file_mode, dir_mode):
    out = tmp_path / "o"
    r = subprocess.run([PY, "-c", f"import os, sys; os.umask({umask}); from batchstill.cli import main; "
                                  f"sys.exit(main(['run', 'fig2', '--out', {str(out)!r}]))"],
                       capture_output=True, text=True, timeout=patience(120))
    assert r.returncode == 0, r.stderr
    assert stat.S_IMODE(out.stat().st_mode) == dir_mode
    for f in out.iterdir():
        assert stat.S_IMODE(f.stat().st_mode) == file_mode, f


def test_files_are_written_atomically(tmp_path, monkeypatch):
    import batchstill.io as bio

    f = tmp_path / "metrics.json"
    bio.write_text(f, '{"old": true}\n')

    def crash(src, dst):  # the machine dies between writing the data and renaming it
        raise OSError("disk gone")

    monkeypatch.setattr(bio.os, "replace", crash)
    with pytest.raises(OSError):
        bio.write_json(f, {"new": list(range(100000))})
    assert f.read_text() == '{"old": true}\n'  # never half a file
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]  # no temporary left behind
