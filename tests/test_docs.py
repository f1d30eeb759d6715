"""The documentation builds with warnings as errors, executing every example of the gallery
(the command named in the README)."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from support import patience

pytestmark = pytest.mark.system  # a Sphinx build

ROOT = Path(__file__).resolve().parents[1]

pytest.importorskip("sphinx_gallery")
pytest.importorskip("myst_parser")


def test_the_docs_build_with_warnings_as_errors(tmp_path):
    out = tmp_path / "html"
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(ROOT / "docs"),
                        str(out)], capture_output=True, text=True, timeout=patience(900), cwd=ROOT)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    examples = sorted(p.relative_to(ROOT / "examples").with_suffix("") for p in (ROOT / "examples").rglob("*.py"))
    assert len(examples) >= 20
    assert {e.parts[0] for e in examples if len(e.parts) > 1} >= {"plant", "column", "control", "sweep"}  # by topic
    for name in examples:
        page = (out / "auto_examples" / name.with_suffix(".html")).read_text()
        assert "Traceback" not in page, name
        if name.name.startswith("plot_"):  # every example that draws a figure shows it
            assert "sphx-glr-single-img" in page or "sphx-glr-multi-img" in page, name
    assert (out / "api.html").exists() and "BatchDistillationEnv" in (out / "api.html").read_text()
    # the generated references: every command, every table of a scenario file, the measured speed
    cli, config = (out / "cli.html").read_text(), (out / "configuration.html").read_text()
    for name in ("list", "run", "config", "vle", "fit-wilson", "tune-pi", "tune", "sweep", "bench", "reproduce"):
        assert f"batchstill {name}" in cli, name
    for table in ("[scenario]", "[column.trays]", "[controller.cgmc]", "[measurement.noise]", "[schedule]"):
        assert table in config, table
    assert "startup_reference_ms" in (out / "performance.html").read_text()
    # equations are maths, rendered by the MathJax shipped with the site (no network needed)
    cgmc = (out / "cgmc.html").read_text()
    assert 'id="equation-eq-reflux"' in cgmc and "_static/mathjax/tex-chtml.js" in cgmc
    assert (out / "_static" / "mathjax" / "tex-chtml.js").exists()
    shutil.rmtree(out)
