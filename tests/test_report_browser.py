"""The report opened in a real headless browser (Debian's chromium; `.ci/run` installs it):
every image decodes, no link is broken, no console error, also when the file is moved alone."""

import shutil
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = [pytest.mark.system,
              pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (.ci/run installs it)")]

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    from batchstill.report import reproduce_all

    out = tmp_path_factory.mktemp("rep") / "r"
    reproduce_all(out, scenario_ids=["fig2", "fig4", "fig8"], supplements=False)
    return out / "report.html"


def _open(path: Path):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page()
        problems = []
        page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
        page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
        page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url[:80]}"))
        page.goto(path.resolve().as_uri(), wait_until="load")
        images = page.evaluate("Array.from(document.images).map(i => [i.src.slice(0, 30), i.complete, i.naturalWidth])")
        links = page.evaluate("Array.from(document.links).map(a => a.href)")
        ids = set(page.evaluate("Array.from(document.querySelectorAll('[id]')).map(e => e.id)"))
        text = page.inner_text("body")
        browser.close()
    return problems, images, links, ids, text


def test_the_report_renders_with_every_image_and_link_and_no_console_error(report):
    problems, images, links, ids, text = _open(report)
    assert problems == []
    assert len(images) >= 3 and all(ok and w > 100 for _, ok, w in images), images
    for href in links:
        u = urlparse(href)
        if u.scheme == "file":
            target = Path(unquote(u.path))
            assert target.exists(), href
            if u.fragment:
                assert target != report.resolve() or u.fragment in ids, href
        else:
            assert u.scheme in ("http", "https"), href
    for heading in ("Headline", "Glossary", "Contents", "Deviations from the paper", "Software versions"):
        assert heading in text
    assert "ISE" in text and "GMC" in text


def test_the_report_moved_alone_still_shows_every_figure(report, tmp_path):
    alone = tmp_path / "mailed.html"
    shutil.copy(report, alone)
    problems, images, *_ = _open(alone)
    assert len(images) >= 3 and all(ok and w > 100 for _, ok, w in images), images
    assert not [p for p in problems if "image" in p.lower()]
