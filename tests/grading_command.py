"""The ``rlcourse grade`` command line, as the grading tests write it for ``main`` or a subprocess."""

from __future__ import annotations

import sys
from collections.abc import Iterable
from pathlib import Path

#: How a subprocess starts the command line: the tests' interpreter, so the package under test.
CLI = [sys.executable, "-m", "rlcourse.cli"]


def grade_argv(paths: Iterable[Path], source: Path, out: Path, *options: str) -> list[str]:
    """``grade PATHS... --source SOURCE --out OUT OPTIONS...``: the arguments of ``rlcourse.cli.main``."""
    return ["grade", *map(str, paths), "--source", str(source), "--out", str(out), *options]
