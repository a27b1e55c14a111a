"""Sphinx extension for this book: offline JavaScript and reliable execution.

1. Offline assets.
``_config.yml`` serves MathJax, RequireJS and the ipywidgets HTML manager from
``_assets/static/vendor``. This extension fetches them (once) when the build
starts, so that ``jupyter-book build .`` works on its own, and fails the build
with a clear message when they cannot be had, rather than producing pages
whose math silently stays raw.

2. Execution. The book renders the notebooks' stored outputs
(``execute_notebooks: "off"`` in ``_config.yml``): CI proves with nbval that
they are what the code produces, so a reader's build needs no kernel.
``RLCOURSE_BOOK_EXECUTE=force`` (``make book-execute``) or ``=cache``
executes them instead, with myst-nb and nbclient in this process; the fix in
:mod:`rlcourse.grading._kernel` keeps notebooks with Output widgets from
stalling for a whole cell timeout.

3. Homework pages. The "Homework" part renders the student notebooks of
``exercises/`` as they are. When Sphinx reads one, a note is put under its
title (in the text Sphinx parses, not in the file): a download link for the
notebook (Sphinx's ``{download}`` role, which copies the file into the
build's ``_downloads``) and how to submit it. The notebooks themselves are
generated from the instructor's sources by ``rlcourse assign`` and are not
edited; the sources are never part of the build (``_config.yml``).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from sphinx.application import Sphinx

sys.path.insert(0, str(Path(__file__).parent))
import fetch_assets  # noqa: E402  (the sibling script)

REQUIRED = (
    "vendor/mathjax/tex-mml-chtml.js",
    "vendor/requirejs/require.js",
    "vendor/html-manager/embed-amd.js",
)


def _ensure_assets(app: Sphinx, config: object = None) -> None:
    static = Path(app.confdir) / "_assets" / "static"
    fetch_assets.main(["--dest", str(static / "vendor")])
    missing = [name for name in REQUIRED if not (static / name).is_file()]
    if missing:
        raise RuntimeError(f"offline assets missing after fetch: {missing}")


EXECUTION_MODES = ("off", "force", "cache", "auto", "inline")


def _execution_mode(app: Sphinx, config: object = None) -> None:
    """``RLCOURSE_BOOK_EXECUTE`` overrides ``execute_notebooks`` of ``_config.yml`` for one build."""
    mode = os.environ.get("RLCOURSE_BOOK_EXECUTE", "").strip()
    if not mode:
        return
    if mode not in EXECUTION_MODES:
        raise RuntimeError(f"RLCOURSE_BOOK_EXECUTE must be one of {', '.join(EXECUTION_MODES)}; got {mode!r}")
    app.config.nb_execution_mode = mode


#: The note under the title of every homework page ({name}: the notebook's file name).
HOMEWORK_NOTE = """\
:::{{admonition}} Download and submit
:class: note
{{download}}`Download {name} <{name}>` and open it in JupyterLab (`make lab` in a clone of the
repository), with `pip` alone, or in VS Code: see [Homework](../book/homework.md). Work in the cells
marked `# YOUR CODE HERE` and run each check cell. To submit, restart the kernel and run all cells,
save, and hand in `{name}` itself, with its check cells where they are.
:::
"""


def _homework_note(app: Sphinx, docname: str, source: list[str]) -> None:
    """Put the download-and-submit note under the title of a homework notebook (``exercises/*``)."""
    if not docname.startswith("exercises/") or docname.count("/") != 1:
        return
    nb = json.loads(source[0])
    name = Path(docname).name + ".ipynb"
    note = {
        "cell_type": "markdown",
        "id": "rlcourse-homework-note",
        "metadata": {},
        "source": HOMEWORK_NOTE.format(name=name),
    }
    nb["cells"].insert(1, note)
    source[0] = json.dumps(nb)


def setup(app: Sphinx) -> dict:
    from rlcourse.grading._kernel import install_nbclient_stall_fix

    install_nbclient_stall_fix()
    # Before Sphinx validates html_static_path (a config-inited handler at priority 800).
    app.connect("config-inited", _ensure_assets, priority=100)
    app.connect("config-inited", _execution_mode, priority=100)
    app.connect("source-read", _homework_note)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
