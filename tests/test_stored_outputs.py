"""Stored notebook outputs show only what the mathematics guarantees, on every machine.

nbval compares every stored text output with a fresh execution, byte for byte.  A number printed at
rounding level (``2.7e-15``, or a raw float with 15 or more significant digits) depends on the CPU's SIMD
width, FMA and BLAS kernel, so the same notebook passes on the machine that wrote it and fails on a
student's laptop.  This static check finds such numbers in the committed outputs, without executing
anything, and names the notebook and the cell.

The rule (README, "Working on the book"): print an error at rounding level as a bound ("below 1e-12"),
a value to the digits its tolerance guarantees.  A small number printed as a bound or a tolerance (right
after "below", "under", "<", "<=", "tol =", "tolerance", "threshold") is what the cell chose, not a
rounding-level result, and passes.  A cell that prints another number of this form which is exact on every
machine carries the cell tag ``portable-exact`` and says why in a comment.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted(
    [*ROOT.glob("book/*.ipynb"), *ROOT.glob("exercises/*.ipynb"), *ROOT.glob("exercises/source/*.ipynb")]
)
EXACT_TAG = "portable-exact"
TEXT_TYPES = ("text/plain", "text/markdown", "text/latex", "text/html")

#: Scientific notation with an exponent of -10 or below: rounding-level figures of double precision.
TINY = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d*)?[eE]-(?:1\d|[2-9]\d|\d{3,})(?!\d)")
#: What a bound or a tolerance is printed after: the number that follows is a choice, not a result.
BOUND = re.compile(r"(?:below|under|<=?|≤|tol(?:erance)?\s*=?|threshold)\s*$", re.IGNORECASE)
#: A decimal number with at least 15 significant digits (leading zeros do not count).
DIGITS = re.compile(r"(?<![\w.])[-+]?(\d+)\.(\d+)")


def rounding_level_numbers(text: str) -> list[str]:
    """The numbers in ``text`` that are at rounding level or carry more digits than a double guarantees.

    >>> rounding_level_numbers("error 2.7e-15, tol 1e-8, v = 0.3120000000000001, n = 1234567890123456")
    ['2.7e-15', '0.3120000000000001']
    >>> rounding_level_numbers("below 1e-12; 0.812 and 1.0e-09; width 2.5E-10; tol = 1e-10; < 1e-11")
    ['2.5E-10']
    """
    found = [m.group(0) for m in TINY.finditer(text) if not BOUND.search(text[max(0, m.start() - 20) : m.start()])]
    for m in DIGITS.finditer(text):
        significant = (m.group(1) + m.group(2)).lstrip("0")
        if len(significant) >= 15:
            found.append(m.group(0))
    return sorted(found, key=text.find)


def output_text(output: dict) -> str:
    if output.get("output_type") == "stream":
        text = output.get("text", "")
    else:
        data = output.get("data", {})
        text = "".join("".join(data[t]) if isinstance(data[t], list) else data[t] for t in TEXT_TYPES if t in data)
    return "".join(text) if isinstance(text, list) else text


def violations(path: Path, root: Path = ROOT) -> list[str]:
    """One line per cell of ``path`` whose stored text output has a rounding-level number."""
    nb = json.loads(path.read_text(encoding="utf-8"))
    found = []
    code_index = 0
    for index, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "code":
            continue
        code_index += 1
        if EXACT_TAG in cell.get("metadata", {}).get("tags", []):
            continue
        numbers = [n for out in cell.get("outputs", []) for n in rounding_level_numbers(output_text(out))]
        if numbers:
            shown = ", ".join(numbers[:5]) + (f" and {len(numbers) - 5} more" if len(numbers) > 5 else "")
            found.append(
                f"{path.relative_to(root)}: cell {index} (nbval's 'Cell {code_index - 1}', id "
                f"{cell.get('id', '?')!r}) prints {shown}"
            )
    return found


def test_notebooks_are_found() -> None:
    assert len([p for p in NOTEBOOKS if p.parent.name == "book"]) >= 11


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_rounding_level_numbers_in_stored_outputs(path: Path) -> None:
    found = violations(path)
    assert not found, (
        "stored outputs print numbers at rounding level, which differ from one CPU to the next; print a bound "
        "(f'below {bound:.0e}') or the digits the tolerance guarantees, or tag the cell "
        f"'{EXACT_TAG}' if the value is exact on every machine:\n  " + "\n  ".join(found)
    )


def test_the_check_finds_rounding_digits_and_respects_the_tag(tmp_path: Path) -> None:
    def cell(text: str, tags: list[str]) -> dict:
        return {
            "cell_type": "code",
            "id": "c",
            "metadata": {"tags": tags},
            "source": "",
            "outputs": [{"output_type": "stream", "name": "stdout", "text": [text]}],
        }

    nb = {"cells": [cell("max error 4.7e-15\n", []), cell("tol = 1e-10\n", [EXACT_TAG])], "metadata": {}}
    path = tmp_path / "x.ipynb"
    path.write_text(json.dumps(nb), encoding="utf-8")
    found = violations(path, root=tmp_path)
    assert len(found) == 1 and "cell 0" in found[0] and "4.7e-15" in found[0]
