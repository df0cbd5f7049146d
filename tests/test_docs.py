"""The documentation site: `mkdocs build --strict` passes, the site needs nothing from the network, and a real
headless browser (Debian's chromium through selenium) renders its pages with their headings, pictures and
equations and no console errors."""

from __future__ import annotations

import functools
import http.server
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import pytest


ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "docs" / "mkdocs.yml"

# pages every build must have (folders, as the site uses directory URLs)
PAGES = ("", "getting-started", "model", "gait-rules", "planners", "learning", "workflows", "dask", "results",
         "file-formats", "api", "api/walker", "api/gait_search", "citing", "changelog")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site built strictly into a temporary folder, from another working directory than the repository's
    (the configuration must not depend on where mkdocs is started)."""
    out = tmp_path_factory.mktemp("site")
    run = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file", str(CONFIG),
                          "--site-dir", str(out)], cwd=out.parent, capture_output=True, text=True, timeout=900,
                         env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert run.returncode == 0, run.stdout + run.stderr
    return out


@pytest.mark.slow
def test_site_builds_strictly_with_every_page_and_picture(site):
    for page in PAGES:
        assert (site / page / "index.html").is_file(), page
    for picture in sorted((ROOT / "docs").glob("*.png")) + sorted((ROOT / "docs").glob("*.gif")):
        assert (site / "img" / picture.name).read_bytes() == picture.read_bytes(), picture.name
    version = re.search(r'^__version__\s*=\s*"([^"]+)"', (ROOT / "walker" / "__init__.py").read_text(encoding="utf-8"),
                        re.M).group(1)
    assert f"<title>walker {version}</title>" in (site / "index.html").read_text(encoding="utf-8"), "the version shows"
    model = (site / "model" / "index.html").read_text(encoding="utf-8")
    assert model.count("<math") >= 10, "the model's equations are rendered as MathML at build time"
    assert "arithmatex" in model and "\\(" not in model and "\\[" not in model
    api = (site / "api" / "walker" / "index.html").read_text(encoding="utf-8")
    for module in ("walker.geometry", "walker.physics", "walker.model"):  # submodules are documented too
        assert f'id="{module}"' in api, module
    assert 'id="gait_search.cli"' in (site / "api" / "gait_search" / "index.html").read_text(encoding="utf-8")


@pytest.mark.slow
def test_site_loads_nothing_from_the_network(site):
    remote = re.compile(r"""<(?:script|link|img|iframe)\b[^>]*\b(?:src|href)=["']?(?:https?:)?//""", re.I)
    for page in site.rglob("*.html"):
        hits = remote.findall(page.read_text(encoding="utf-8"))
        assert not hits, (page.relative_to(site), hits[:3])
    for sheet in site.rglob("*.css"):
        assert not re.search(r"@import\s+url\(\s*['\"]?(?:https?:)?//", sheet.read_text(encoding="utf-8")), sheet


@pytest.fixture(scope="module")
def server(site):
    """The built site over HTTP on 127.0.0.1 (as a reader's browser gets it; file:// would block its search)."""
    handler = functools.partial(_QuietHandler, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # no request log on stderr
        pass


def _open(browser, url: str) -> list[dict]:
    """Load ``url``, wait for it and its pictures, and return the browser console's entries for it."""
    from selenium.webdriver.support.ui import WebDriverWait

    browser.get_log("browser")  # drop entries of an earlier page
    browser.get(url)
    WebDriverWait(browser, 60).until(lambda d: d.execute_script(
        "return document.readyState === 'complete' && Array.from(document.images).every(i => i.complete)"))
    return browser.get_log("browser")


def _headings(browser, tag: str) -> list[str]:
    return [e.text.strip() for e in browser.find_elements("css selector", f"article {tag}") if e.text.strip()]


def _broken_images(browser) -> list[str]:
    return browser.execute_script(
        "return Array.from(document.querySelectorAll('article img'))"
        ".filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src)")


def _problems(entries: list[dict]) -> list[str]:
    return [e["message"] for e in entries if e.get("level") in ("SEVERE", "WARNING")]


@pytest.mark.slow
@pytest.mark.browser
def test_home_page_renders(browser, server):
    log = _open(browser, server + "/")
    assert _problems(log) == []
    assert _headings(browser, "h1") == ["walker"]
    links = browser.find_elements("css selector", ".md-sidebar--primary a.md-nav__link")
    assert any(a.text.strip() == "Getting started" and a.is_displayed() for a in links), "the navigation shows"
    assert browser.find_elements("css selector", "article img"), "the home page shows the animation"
    assert _broken_images(browser) == []


@pytest.mark.slow
@pytest.mark.browser
def test_model_page_renders_with_equations_and_picture(browser, server):
    log = _open(browser, server + "/model/")
    assert _problems(log) == []
    assert _headings(browser, "h1") == ["The model"]
    h2 = _headings(browser, "h2")
    for heading in ("Geometry", "State", "Forces", "One step"):
        assert any(h.startswith(heading) for h in h2), (heading, h2)
    assert browser.find_elements("css selector", "article img") and _broken_images(browser) == []
    # MathML drawn by the browser itself: every equation has a laid-out box
    sizes = browser.execute_script(
        "return Array.from(document.querySelectorAll('article math')).map(m => m.getBoundingClientRect().width)")
    assert len(sizes) >= 10 and all(w > 0 for w in sizes), sizes


@pytest.mark.slow
@pytest.mark.browser
def test_api_page_renders(browser, server):
    log = _open(browser, server + "/api/walker/")
    assert _problems(log) == []
    assert _headings(browser, "h1") == ["The walker package"]
    documented = browser.execute_script(
        "return Array.from(document.querySelectorAll('article [id]')).map(e => e.id)")
    assert "walker" in documented and "walker.model" in documented and "walker.model.simulate" in documented
    assert _broken_images(browser) == []
