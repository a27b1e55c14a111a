"""The built book reads offline: math is typeset and widgets render, with no CDN.

These tests load the pages of a built book in one headless Chromium (Debian's
``chromium``, started once for all pages and driven over the DevTools protocol,
``tests/cdp.py``) with its networking features off, from a server on localhost,
and inspect the DOM after the page's JavaScript has run.  They run after the
strict build in ``make test`` (``make browser``), which sets
``RLCOURSE_BOOK_HTML`` to the built HTML folder.  A screenshot of each page
is saved under ``_build/screenshots/`` for people to look at.

Without Chromium they are skipped with a message saying how to install it,
except in CI (``CI=true``), where a missing Chromium is a failure; ``.ci/run``
installs it.
"""

from __future__ import annotations

import functools
import http.server
import os
import re
import shutil
import socketserver
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from cdp import Chromium  # noqa: E402

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[1]
HTML = Path(os.environ.get("RLCOURSE_BOOK_HTML", ROOT / "_build" / "html"))
SCREENSHOTS = ROOT / "_build" / "screenshots"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

# Flags that keep Chromium from reaching for the network (it otherwise tries
# Google's hosts at start and its connections are refused here).
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-default-apps",
    "--disable-extensions",
    "--hide-scrollbars",
)

if CHROMIUM is None and os.environ.get("CI") == "true":
    raise RuntimeError(
        "Chromium is not installed, and in CI (CI=true) the browser check must run: "
        "`apt-get install chromium` (.ci/run does)"
    )
if CHROMIUM is None:
    pytest.skip(
        "Chromium is not installed: `apt-get install chromium` (Debian) to check offline "
        "rendering; .ci/run installs it so CI always runs these tests",
        allow_module_level=True,
    )


def chapter_pages() -> list[Path]:
    """Every page built from book/ (the chapters and the introduction)."""
    return sorted((HTML / "book").rglob("*.html"))


def test_book_was_built() -> None:
    assert chapter_pages(), f"no built book pages under {HTML / 'book'}: run `make book-strict` (or `make test`) first"


@pytest.fixture(scope="module")
def server() -> Iterator[str]:
    """Serve the built HTML folder on an ephemeral localhost port."""
    handler = functools.partial(QuietHandler, directory=str(HTML))
    with socketserver.ThreadingTCPServer(("127.0.0.1", 0), handler) as httpd:
        thread = threading.Thread(target=httpd.serve_forever, daemon=True)
        thread.start()
        yield f"http://127.0.0.1:{httpd.server_address[1]}"
        httpd.shutdown()


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:  # noqa: A002
        pass


@pytest.fixture(scope="module")
def browser() -> Iterator[Chromium]:
    """One Chromium for every page of the module."""
    chromium = Chromium(CHROMIUM, CHROMIUM_FLAGS)
    yield chromium
    chromium.close()


#: Resolves when MathJax has typeset the page (its startup promise), or at once on a page without it.
MATHJAX_DONE = """
new Promise((resolve) => {
  const start = Date.now();
  (function poll() {
    const mj = window.MathJax;
    if (mj && mj.startup && mj.startup.promise) { mj.startup.promise.then(() => resolve(true)); return; }
    if (Date.now() - start > 20000) { resolve(false); return; }
    setTimeout(poll, 50);
  })();
})
"""


WIDGET_CLASSES = ("tab", "box", "hbox", "vbox", "slider", "image", "html", "label", "accordion")
WIDGET_SELECTOR = ", ".join(f".widget-{name}" for name in WIDGET_CLASSES)


def rendered(browser: Chromium, url: str, *, math: bool, widgets: bool):
    """The page at ``url`` after MathJax (and, if asked, the widget manager) has run."""
    page = browser.open(url)
    if math:
        assert page.evaluate(MATHJAX_DONE, await_promise=True), f"{url}: MathJax never finished typesetting"
    if widgets:
        page.wait_for(f"document.querySelectorAll({WIDGET_SELECTOR!r}).length > 0", timeout=20)
    return page


def visible_text(html: str) -> str:
    html = re.sub(r"<(script|style)\b.*?</\1>", " ", html, flags=re.S | re.I)
    return re.sub(r"<[^>]+>", " ", html)


def page_id(page: Path) -> str:
    return page.relative_to(HTML).with_suffix("").as_posix().replace("/", "__")


@pytest.mark.parametrize("page", chapter_pages(), ids=page_id)
def test_page_reads_offline(page: Path, server: str, browser: Chromium) -> None:
    source = page.read_text(encoding="utf-8")

    # 1. Nothing the page loads comes from another host.
    external = re.findall(r"""<(?:script|link)\b[^>]*(?:src|href)=["'](https?://[^"']+)""", source)
    assert not external, f"{page.name} loads from the network: {external}"

    url = f"{server}/{page.relative_to(HTML).as_posix()}"
    has_math = 'class="math' in source or "\\(" in source
    n_views = source.count("application/vnd.jupyter.widget-view+json")
    tab = rendered(browser, url, math=has_math, widgets=bool(n_views))
    dom = tab.dom()

    # 2. Math was typeset by the local MathJax: no raw TeX delimiters remain.
    if has_math:
        assert "<mjx-container" in dom, f"{page.name}: MathJax did not typeset the math"
        text = visible_text(dom)
        raw = [m for m in ("\\[", "\\(", "$$") if m in text]
        assert not raw, f"{page.name}: raw TeX delimiters {raw} left in the rendered page"

    # 3. Saved widget state was rendered by the local HTML manager.
    if n_views:
        rendered_views = tab.evaluate(f"document.querySelectorAll({WIDGET_SELECTOR!r}).length")
        assert rendered_views > 0, f"{page.name}: {n_views} widget views saved but none rendered"
        assert "jupyter-widgets-error" not in dom and "Error rendering" not in dom, f"{page.name}: widget error"

    # 4. A picture for people to look at.
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    shot = SCREENSHOTS / f"{page_id(page)}.png"
    tab.screenshot(shot)
    tab.close()
    assert shot.is_file() and shot.stat().st_size > 10_000, f"no screenshot written for {page.name}"
