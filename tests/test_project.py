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
    assert set(names) == {"list", "run", "vle", "fit-wilson", "bench", "reproduce", "tune-pi", "tune", "config"}
    for n in names:
        assert f"batchstill {n}" in readme


def test_deviations_document_is_shipped_and_linked():
    from batchstill.report import deviations_text

    text = deviations_text()
    assert text.startswith("# Deviations from the paper")
    assert (ROOT / "docs" / "deviations.md").read_text() == text
