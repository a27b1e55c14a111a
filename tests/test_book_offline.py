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
import json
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
    """Every page built from book/ and exercises/ (the introduction, the chapters and the homework)."""
    return sorted([*(HTML / "book").rglob("*.html"), *(HTML / "exercises").rglob("*.html")])


#: What only the instructor's sources contain (exercises/source/: solutions and hidden tests).
SOURCE_ONLY = (
    "BEGIN SOLUTION",
    "END SOLUTION",
    "BEGIN HIDDEN TESTS",
    "END HIDDEN TESTS",
    "hidden_cases(",
    "exercises/source",
)
HOMEWORK = ("hw2_mdp", "hw3_rl", "walker_project")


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


def test_no_instructor_material_in_the_book() -> None:
    """Nothing of exercises/source/ is built, copied or linked: no marker of its solutions or hidden tests."""
    leaks = []
    for path in HTML.rglob("*"):
        relative = path.relative_to(HTML).as_posix()
        if "exercises/source" in relative or "/source/" in relative and "exercises" in relative:
            leaks.append(f"{relative}: a file of the sources")
        if not path.is_file() or path.suffix not in (".html", ".js", ".ipynb", ".txt", ".json", ".md", ".py"):
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        leaks += [f"{relative}: {marker!r}" for marker in SOURCE_ONLY if marker in text]
    assert not leaks, "instructor material in the built book:\n" + "\n".join(leaks[:20])


def test_homework_downloads_are_the_student_notebooks() -> None:
    """Each homework page's download is the student notebook of exercises/, byte for byte."""
    for name in HOMEWORK:
        downloads = list((HTML / "_downloads").rglob(f"{name}.ipynb"))
        assert len(downloads) == 1, f"{name}.ipynb: {len(downloads)} downloads in the built book (1 wanted)"
        assert downloads[0].read_bytes() == (ROOT / "exercises" / f"{name}.ipynb").read_bytes()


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


#: Finds the first collapsed "Solution" of a page and reports whether its body is shown.
SOLUTION_STATE = """
(() => {
  const box = [...document.querySelectorAll('.admonition.dropdown')]
    .find((el) => (el.querySelector('.admonition-title') || {}).textContent.trim().startsWith('Solution'));
  if (!box) return null;
  const body = [...box.children].filter((el) => !el.classList.contains('admonition-title'));
  const shown = body.some((el) => el.getClientRects().length > 0 && el.getBoundingClientRect().height > 0);
  return {shown: shown, math: box.querySelectorAll('mjx-container').length,
          raw: ['\\\\(', '\\\\[', '$$'].some((m) => box.innerText.includes(m))};
})()
"""


def test_a_solution_is_hidden_until_clicked(server: str, browser: Chromium) -> None:
    """A chapter's worked solution is collapsed; one click opens it, and the math inside is typeset."""
    url = f"{server}/book/mdp_dynamic_programming.html"
    tab = rendered(browser, url, math=True, widgets=False)
    tab.wait_for("!!document.querySelector('.admonition.dropdown .toggle-button')")
    before = tab.evaluate(SOLUTION_STATE)
    assert before is not None, "no collapsed Solution on the DP chapter's page"
    assert not before["shown"], "the worked solution is visible before it is clicked"
    tab.evaluate("""
      [...document.querySelectorAll('.admonition.dropdown')]
        .find((el) => el.querySelector('.admonition-title').textContent.trim().startsWith('Solution'))
        .querySelector('.admonition-title').click()
    """)
    tab.evaluate("document.querySelector('.admonition.dropdown').scrollIntoView()")
    tab.wait_for(f"({SOLUTION_STATE}).shown", timeout=10)
    after = tab.evaluate(SOLUTION_STATE)
    assert after["math"] > 0 and not after["raw"], f"the math inside the opened solution is not typeset: {after}"
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    tab.screenshot(SCREENSHOTS / "solution_opened.png")
    tab.close()


def test_a_homework_page_renders_with_its_download_link(server: str, browser: Chromium) -> None:
    """The HW2 page shows the notebook, the download-and-submit note, and a link that downloads the .ipynb."""
    tab = rendered(browser, f"{server}/exercises/hw2_mdp.html", math=True, widgets=False)
    info = tab.evaluate("""
      (() => {
        const link = document.querySelector('a.download[href$="hw2_mdp.ipynb"]');
        return {href: link && link.getAttribute('href'), text: document.body.innerText,
                cells: document.querySelectorAll('.cell').length};
      })()
    """)
    assert info["href"], "no download link for hw2_mdp.ipynb on the HW2 page"
    assert "Download and submit" in info["text"] and "restart the kernel" in info["text"].lower()
    assert info["cells"] > 5 and "not attempted yet" in info["text"], "the homework's cells and outputs are missing"
    downloaded = tab.evaluate(f"fetch({info['href']!r}).then((r) => r.text())", await_promise=True)
    notebook = json.loads(downloaded)
    assert any("check(" in "".join(c["source"]) for c in notebook["cells"]), "the download is not the homework"
    tab.close()
