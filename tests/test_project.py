"""The project's public promises: README set-up commands, CI script, documented interfaces."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _setup_commands():
    lines = (ROOT / "README.md").read_text().splitlines()
    return [ln.strip() for ln in lines[:12] if ln.strip().startswith("python3 -m venv")]


def test_readme_opens_with_two_setup_commands():
    cmds = _setup_commands()
    assert len(cmds) == 2
    assert "batchstill reproduce" in cmds[0]
    assert "pytest" in cmds[1] and "[test]" in cmds[1]


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    test_cmd = _setup_commands()[1]
    # .ci/run may upgrade pip quietly, but must install the test extras and run pytest the same way
    for part in ('pip install -q -e ".[test]"', ".venv/bin/python -m pytest", "python3 -m venv .venv"):
        assert part.replace(" -q", "") in test_cmd.replace(" -q", "") and part in ci


def test_readme_documents_every_cli_command():
    from batchstill.cli import app

    readme = (ROOT / "README.md").read_text()
    names = [c.name or c.callback.__name__ for c in app.registered_commands]
    assert set(names) == {"list", "run", "vle", "fit-wilson", "bench", "reproduce", "tune-pi", "tune", "config",
                          "sweep"}
    for n in names:
        assert f"batchstill {n}" in readme


def test_deviations_document_is_shipped_and_linked():
    from batchstill.report import deviations_text

    text = deviations_text()
    assert text.startswith("# Deviations from the paper")
    assert (ROOT / "docs" / "deviations.md").read_text() == text


def _python_snippets():
    import re

    text = (ROOT / "README.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_the_readme_python_snippets_run_as_written(tmp_path, monkeypatch, capsys):
    snippets = _python_snippets()
    assert len(snippets) >= 5
    monkeypatch.chdir(tmp_path)
    for code in snippets:
        exec(compile(code, "README.md", "exec"), {"__name__": "__readme__"})  # each one alone, as a user pastes it
    out = capsys.readouterr().out
    assert "random policy: return" in out and "x_D_sp" in out
    assert (tmp_path / "out" / "my_servo" / "manifest.json").exists()
