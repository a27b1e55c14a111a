"""Every chapter of the book has its apparatus, and every exercise's worked solution passes its own check.

The chapters are the notebooks of ``book/`` listed in ``_toc.yml``; chapter ``N`` is the ``N``-th of them in
the table of contents, and its questions are ``ch<N>.*`` (:mod:`rlcourse.grading.chapters`).  Read from the
committed notebooks, without executing them:

* **apparatus**: a "Learning objectives" admonition (3-5 items) before the first section, a boxed pseudocode
  (``Algorithm: ...``, both notations) for each algorithm the issue lists for that chapter (:data:`PSEUDOCODE`),
  an ``## Exercises`` section with 3-5 exercises ``### Exercise N.k: ...`` numbered in order, at least two of
  them autograded function questions with at least one known-mistake hint each, and a ``## What to remember``
  summary of 4-8 points;
* **every exercise** has a worked solution in a collapsed drop-down (``:::{admonition} Solution`` with
  ``:class: dropdown``); an exercise with a check cell (``check("chN.name", answer)``) has the stub before it,
  and the check cell's stored output is the "not attempted yet" feedback;
* **solutions pass**: the python blocks of each solution are executed in a fresh namespace (a solution is
  complete: it imports what it uses), and the answer it defines is run through the question's public cases,
  which must all pass (full marks).

Chapters whose apparatus has not landed yet are listed in :data:`PENDING` and expected to fail (strictly: a
chapter that passes while listed makes the test fail, so that the list is kept up to date).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from rlcourse.grading.questions import get_question, run_cases, total

ROOT = Path(__file__).resolve().parents[1]


def _chapters() -> list[str]:
    """The chapter notebooks' stems (``book/<stem>.ipynb``), in the order of the table of contents."""
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text(encoding="utf-8"))
    files = [c["file"] for part in toc.get("parts", []) for c in part.get("chapters", [])]
    return [f.split("/", 1)[1] for f in files if f.startswith("book/") and (ROOT / f"{f}.ipynb").is_file()]


CHAPTERS = _chapters()
NUMBER = {stem: n for n, stem in enumerate(CHAPTERS, start=1)}

#: The algorithms whose pseudocode each chapter must box (issue 15: "value iteration, policy evaluation,
#: policy iteration, MC prediction, TD(0), Q-learning, SARSA, linear Q-learning, DQN"), as the titles
#: ``Algorithm: <name>`` of the admonitions (compared case-insensitively).
PSEUDOCODE = {
    "mdp_dynamic_programming": ("value iteration", "policy evaluation", "policy iteration"),
    "monte_carlo": ("MC prediction",),
    "td_learning": ("TD(0)",),
    "q_learning": ("Q-learning",),
    "sarsa_vs_q_learning": ("SARSA",),
    "feature_q_learning": ("linear Q-learning",),
    "dqn": ("DQN",),
    "trajectory_optimisation": ("sampled-gradient descent", "CEM", "MPPI"),
    "policy_gradient": ("REINFORCE", "actor-critic"),
}

#: Chapters whose exercises and apparatus are still being written (issue 15, editor B): remove a chapter
#: from this set in the commit that gives it its apparatus.
PENDING: set[str] = set()

EXERCISE = re.compile(r"^### Exercise (\d+)\.(\d+): \S", re.M)
CHECK = re.compile(r"""^\s*check\(\s*["'](?P<id>[\w.]+)["']\s*,\s*(?P<answer>\w+)\s*\)\s*$""", re.M)
SOLUTION = re.compile(r"^:::+\{admonition\} Solution\b.*?^:class: dropdown\s*$", re.M | re.S)
PYTHON = re.compile(r"^```python\n(.*?)^```", re.M | re.S)
OBJECTIVES = re.compile(r"^:::+\{admonition\} Learning objectives\s*\n:class: tip\s*\n(.*?)^:::", re.M | re.S)
ALGORITHM = re.compile(r"^:::+\{admonition\} Algorithm: (.+?)\s*\n:class: pseudocode\s*\n(.*?)^:::+\s*$", re.M | re.S)


def _cells(stem: str) -> list[dict]:
    nb = json.loads((ROOT / "book" / f"{stem}.ipynb").read_text(encoding="utf-8"))
    return [{**c, "text": "".join(c["source"])} for c in nb["cells"]]


def _bullets(text: str) -> list[str]:
    return [line for line in text.splitlines() if re.match(r"^- \S", line)]


def _section(cells: list[dict], heading: str) -> list[dict]:
    """The cells from the markdown cell that starts with ``heading`` to the next ``## `` heading."""
    start = next(
        (
            i
            for i, c in enumerate(cells)
            if c["cell_type"] == "markdown" and re.search(rf"^{re.escape(heading)}\s*$", c["text"], re.M)
        ),
        None,
    )
    if start is None:
        return []
    out = [cells[start]]
    for cell in cells[start + 1 :]:
        if cell["cell_type"] == "markdown" and re.search(r"^## ", cell["text"], re.M):
            break
        out.append(cell)
    return out


def exercises(stem: str) -> list[dict]:
    """The exercises of a chapter: number, heading cell, check (id, answer name), stub, solution code."""
    cells = _section(_cells(stem), "## Exercises")
    starts = [i for i, c in enumerate(cells) if c["cell_type"] == "markdown" and EXERCISE.search(c["text"])]
    found = []
    for j, i in enumerate(starts):
        block = cells[i : starts[j + 1] if j + 1 < len(starts) else len(cells)]
        number = tuple(int(x) for x in EXERCISE.search(block[0]["text"]).groups())
        checks = [
            (k, m) for k, c in enumerate(block) if c["cell_type"] == "code" for m in [CHECK.search(c["text"])] if m
        ]
        solutions = [c for c in block if c["cell_type"] == "markdown" and SOLUTION.search(c["text"])]
        entry = {"number": number, "title": block[0]["text"].splitlines()[0], "solutions": solutions, "check": None}
        if checks:
            k, m = checks[0]
            entry["check"] = {
                "id": m["id"],
                "answer": m["answer"],
                "cell": block[k],
                "stub": next((c for c in reversed(block[:k]) if c["cell_type"] == "code"), None),
                "after": block[k + 1] if k + 1 < len(block) else None,
            }
        found.append(entry)
    return found


def _pending(stem: str):
    return (
        pytest.param(stem, marks=pytest.mark.xfail(strict=True, reason="apparatus pending (issue 15)"))
        if stem in PENDING
        else stem
    )


def test_the_toc_lists_the_chapters() -> None:
    assert len(CHAPTERS) == 13, f"expected the 13 chapters of the course in _toc.yml; found {CHAPTERS}"
    assert set(PENDING) <= set(CHAPTERS) and set(PSEUDOCODE) <= set(CHAPTERS)


@pytest.mark.parametrize("stem", [_pending(s) for s in CHAPTERS])
def test_chapter_apparatus(stem: str) -> None:
    cells = _cells(stem)
    n = NUMBER[stem]
    markdown = [c["text"] for c in cells if c["cell_type"] == "markdown"]

    # Learning objectives, before the first section of the body.
    first_section = next((i for i, t in enumerate(markdown) if re.search(r"^## ", t, re.M)), len(markdown))
    objectives = [m for t in markdown[: first_section + 1] for m in OBJECTIVES.finditer(t)]
    assert objectives, f"{stem}: no ':::{{admonition}} Learning objectives' (':class: tip') before its first section"
    items = _bullets(objectives[0].group(1))
    assert 3 <= len(items) <= 5, f"{stem}: {len(items)} learning objectives (3-5 wanted)"

    # Pseudocode of each algorithm, in both notations.
    boxes = {m.group(1).strip().lower(): m.group(2) for t in markdown for m in ALGORITHM.finditer(t)}
    for name in PSEUDOCODE.get(stem, ()):
        assert name.lower() in boxes, f"{stem}: no pseudocode box 'Algorithm: {name}' (found: {sorted(boxes)})"
        body = boxes[name.lower()]
        assert "Reward notation" in body and "Cost notation" in body, (
            f"{stem}: the pseudocode of {name} must give both notations ('Reward notation', 'Cost notation')"
        )

    # Exercises.
    found = exercises(stem)
    assert 3 <= len(found) <= 5, f"{stem}: {len(found)} exercises under '## Exercises' (3-5 wanted)"
    numbers = [e["number"] for e in found]
    assert numbers == [(n, k) for k in range(1, len(found) + 1)], (
        f"{stem} is chapter {n}: its exercises must be numbered {n}.1, {n}.2, ...; found {numbers}"
    )
    autograded = 0
    for e in found:
        assert e["solutions"], f"{stem}: {e['title']!r} has no collapsed worked solution (Solution, dropdown)"
        check = e["check"]
        if check is None:
            continue
        assert check["id"].startswith(f"ch{n}."), f"{stem}: {e['title']!r} checks {check['id']!r}, not a ch{n} question"
        question = get_question(check["id"])
        assert question.function == check["answer"], (
            f"{stem}: the check cell passes {check['answer']!r}, the question expects {question.function!r}"
        )
        assert check["after"] is not None and SOLUTION.search(check["after"].get("text", "")), (
            f"{stem}: {e['title']!r}: the solution drop-down must come right after the check cell"
        )
        stored = "".join("".join(o.get("text", "")) for o in check["cell"].get("outputs", []))
        assert "not attempted yet" in stored, (
            f"{stem}: the stored output of the check of {check['id']} is not the 'not attempted yet' feedback"
        )
        stub = check["stub"]["text"] if check["stub"] else ""
        assert "raise NotImplementedError" in stub or re.search(rf"^{check['answer']} = None\b", stub, re.M), (
            f"{stem}: {e['title']!r}: the cell before the check must be the stub (NotImplementedError, or = None)"
        )
        if question.kind == "function" and question.mistakes:
            autograded += 1
    assert autograded >= 2, f"{stem}: {autograded} autograded code exercises with known-mistake hints (2 wanted)"

    # What to remember.
    summary = _section(cells, "## What to remember")
    assert summary, f"{stem}: no '## What to remember' section"
    points = _bullets(summary[0]["text"])
    assert 4 <= len(points) <= 8, f"{stem}: 'What to remember' has {len(points)} points (4-8 wanted)"


def _checked_exercises() -> list:
    params = []
    for stem in CHAPTERS:
        for e in exercises(stem):
            if e["check"] is not None:
                marks = [pytest.mark.xfail(strict=False, reason="pending")] if stem in PENDING else []
                params.append(pytest.param(stem, e, id=f"{stem}-{e['check']['id']}", marks=marks))
    return params


@pytest.mark.parametrize(("stem", "exercise"), _checked_exercises())
def test_solution_gets_full_marks(stem: str, exercise: dict) -> None:
    check = exercise["check"]
    code = "\n".join(block for cell in exercise["solutions"] for block in PYTHON.findall(cell["text"]))
    assert code.strip(), f"{stem}: the solution of {check['id']} has no ```python block"
    namespace: dict = {"__name__": "chapter_solution"}
    exec(compile(code, f"<solution of {check['id']} in {stem}>", "exec"), namespace)  # noqa: S102
    assert check["answer"] in namespace, f"{stem}: the solution of {check['id']} does not define {check['answer']}"
    question = get_question(check["id"])
    results = run_cases(question, namespace[check["answer"]], question.cases)
    failed = [f"{r.name}: {r.status} {r.message} {r.hint}" for r in results if not r.passed]
    scored, possible = total(results)
    assert not failed and scored == possible > 0, f"{stem}: the solution of {check['id']} fails its check: {failed}"
