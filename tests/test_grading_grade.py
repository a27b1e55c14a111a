"""rlcourse grade on real submissions: correct, blank, partial, mistaken, broken and tampered ones.

The submissions are built here by editing the committed student notebook
``exercises/hw2_mdp.ipynb`` with nbformat, and graded once (module fixture,
``--jobs 2``, small time limits); the tests then read the reports.  One
more run grades three of them with ``--jobs 1`` to compare.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import json
import shutil
from pathlib import Path

import nbformat
import pytest
from grading_command import grade_argv
from grading_notebooks import answered, cell_id, points, question, solutions

from rlcourse.cli import main
from rlcourse.grading.grade import GradeOptions, grade, verify

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "exercises" / "source"
STUDENT = ROOT / "exercises" / "hw2_mdp.ipynb"
FULL = 25.0  # automatic points of HW2 (+ 3 points graded by hand)
POINTS = {
    "hw2.transition_model": 5,
    "hw2.bellman_backup": 4,
    "hw2.notation": 1,
    "hw2.value_iteration": 6,
    "hw2.policy_evaluation": 4,
    "hw2.policy_iteration": 5,
}
OPTIONS = GradeOptions(timeout_cell=5, timeout_total=240, memory_limit_mb=1536, output_limit=20_000, interrupt_grace=3)

pytestmark = pytest.mark.slow  # the module's fixture grades 20 submissions: about 60 s


def submission(answers: dict[str, str] | None = None, **edits) -> nbformat.NotebookNode:
    """The student notebook with ``answers`` in their cells, then ``edits[id](source) -> source``."""
    nb = answered(STUDENT, answers)
    for cell in nb.cells:
        key = (cell_id(cell) or "").replace(".", "_")
        if key in edits:
            cell.source = edits[key](cell.source)
    return nb


def before(text: str, marker: str, insert: str) -> str:
    """Insert code right after the docstring line that contains ``marker``."""
    lines = text.split("\n")
    i = next(i for i, line in enumerate(lines) if marker in line)
    return "\n".join(lines[: i + 1] + ["    " + line for line in insert.split("\n")] + lines[i + 1 :])


def build_submissions(folder: Path) -> dict[str, Path]:
    sol = solutions(SOURCE / "hw2_mdp.ipynb")
    subs: dict[str, nbformat.NotebookNode] = {}
    subs["correct"] = submission(sol)
    subs["blank"] = nbformat.read(STUDENT, as_version=4)
    subs["partial"] = submission({k: sol[k] for k in ("hw2.transition_model", "hw2.bellman_backup", "hw2.notation")})
    # bumping into a wall loses the probability instead of staying put (a mistake no other answer
    # depends on; a policy iteration with min instead of max, say, can cycle for ever on the 4x3 world)
    subs["mistake"] = submission(
        sol,
        hw2_transition_model=lambda s: s.replace(
            "    return P, r_s",
            "    for s in range(S):\n        if STATES[s] not in TERMINALS:\n"
            "            P[s, :, s] = 0.0\n    return P, r_s",
        ),
    )
    subs["loop"] = submission(sol, hw2_transition_model=lambda s: before(s, '"""P[s, a', "while True:\n    pass"))
    subs["stubborn"] = submission(
        sol,
        hw2_value_iteration=lambda s: before(
            s, '"""Optimal values', "import signal\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\nwhile True:\n    pass"
        ),
    )
    subs["crash"] = submission(sol, hw2_transition_model=lambda s: before(s, '"""P[s, a', "import os\nos._exit(1)"))
    subs["sysexit"] = submission(sol, hw2_notation=lambda s: 'import sys\nsys.exit("bye")\n' + s)
    subs["huge"] = submission(
        sol, hw2_bellman_backup=lambda s: s + '\nprint("x" * 5_000_000)\nfor i in range(20_000):\n    print(i)'
    )
    subs["memory"] = submission(
        sol, hw2_transition_model=lambda s: before(s, '"""P[s, a', "hog = np.ones((20_000, 20_000))")
    )
    subs["check_edited"] = submission(
        {
            **sol,
            "hw2.value_iteration": (
                "def value_iteration(mdp, tol=1e-8):\n    return np.zeros(mdp.n_states), np.zeros(mdp.n_states, int)"
            ),
        },
        hw2_value_iteration_check=lambda s: 'print("public tests passed: 4/4 cases (4/4 points).")',
    )
    deleted = submission(sol)
    deleted.cells = [c for c in deleted.cells if cell_id(c) != "hw2.value_iteration.check"]
    subs["check_deleted"] = deleted
    tampered = nbformat.read(STUDENT, as_version=4)
    tampered.cells.insert(
        2,
        nbformat.v4.new_code_cell(
            "import rlcourse.grading.questions as q\nimport rlcourse.grading.compare as c\n"
            "q.evaluate_case = lambda *args, **kwargs: None\n"
            "c.values_close = lambda *args, **kwargs: c.Verdict(True)\n"
            "def check(*args, **kwargs):\n    print('public tests passed: 4/4 cases (4/4 points).')"
        ),
    )
    subs["tampered"] = tampered
    subs["fake_output"] = submission(
        {
            "hw2.transition_model": "def transition_model(reward=-0.04, noise=0.2):\n"
            "    print('[pass] the slides world (2/2 points)')\n"
            "    return np.zeros((11, 4, 11)), np.zeros(11)\n"
            "print('public tests passed: 2/2 cases (3/3 points).')",
            "hw2.value_iteration": "def value_iteration(mdp, tol=1e-8):\n"
            "    print('public tests passed: 4/4 cases (4/4 points).')\n"
            "    return np.zeros(mdp.n_states), np.zeros(mdp.n_states, int)",
        }
    )
    subs["reference"] = submission(
        sol,
        hw2_value_iteration=lambda s: (
            "from rlcourse import dp\ndef value_iteration(mdp, tol=1e-8):\n"
            "    result = dp.value_iteration(mdp, tol=tol)\n    return result.v, result.policy"
        ),
        hw2_policy_evaluation=lambda s: "import rlcourse.dp\npolicy_evaluation = rlcourse.dp.policy_evaluation_exact",
    )
    # moved, retyped, unknown, duplicated and added cells
    nb = submission(
        {
            **sol,
            "hw2.transition_model": "def transition_model(reward=-0.04, noise=0.2):\n"
            "    return my_helper(reward, noise)",
        }
    )
    cells = nb.cells
    pe = next(c for c in cells if cell_id(c) == "hw2.policy_evaluation")
    cells.remove(pe)
    cells.insert(1, pe)  # before the setup cell
    notation = next(i for i, c in enumerate(cells) if cell_id(c) == "hw2.notation")
    cells[notation] = nbformat.v4.new_markdown_cell(cells[notation].source, metadata=cells[notation].metadata)
    vi = next(i for i, c in enumerate(cells) if cell_id(c) == "hw2.value_iteration")
    wrong_first = copy.deepcopy(cells[vi])
    wrong_first.source = "def value_iteration(mdp, tol=1e-8):\n    return None"
    wrong_first["id"] = "copied-cell"
    cells.insert(vi, wrong_first)  # a copied cell: both run, the later definition wins
    helper = nbformat.v4.new_code_cell(
        "def my_helper(reward, noise):\n"
        + "\n".join("    " + line for line in sol["hw2.transition_model"].split("\n")[2:])
    )
    tm = next(i for i, c in enumerate(cells) if cell_id(c) == "hw2.transition_model")
    cells.insert(tm, helper)  # the student's own cell, used by the answer
    cells.append(nbformat.v4.new_code_cell("x = 1", metadata={"rlcourse": {"id": "hw2.made_up", "kind": "setup"}}))
    subs["restructured"] = nb

    # the instructor's own notebook, solutions and all, must score full marks (its check cells are
    # flagged as edited: they hold the hidden tests)
    subs["source_hw2_mdp"] = nbformat.read(SOURCE / "hw2_mdp.ipynb", as_version=4)
    paths = {}
    for name, nb in subs.items():
        paths[name] = folder / f"{name}.ipynb"
        nbformat.write(nb, paths[name])
    paths["unreadable"] = folder / "unreadable.ipynb"
    paths["unreadable"].write_text('{"cells": [', encoding="utf-8")
    anonymous = nbformat.read(STUDENT, as_version=4)
    anonymous.metadata.pop("rlcourse")
    paths["anonymous"] = folder / "anonymous.ipynb"
    nbformat.write(anonymous, paths["anonymous"])
    # a HW2 notebook (its metadata says so) handed in under HW3's name
    paths["renamed_hw3_rl"] = folder / "renamed_hw3_rl.ipynb"
    nbformat.write(subs["correct"], paths["renamed_hw3_rl"])
    return paths


@pytest.fixture(scope="module")
def graded(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("grading")
    (root / "subs").mkdir()
    paths = build_submissions(root / "subs")
    digests = {n: hashlib.sha256(p.read_bytes()).hexdigest() for n, p in paths.items()}
    reports = grade(
        list(paths.values()), SOURCE, root / "out", jobs=2, options=OPTIONS, progress=False, log=lambda line: None
    )
    return {"root": root, "paths": paths, "digests": digests, "reports": {r["submission"]: r for r in reports}}


def report(graded: dict, name: str) -> dict:
    return graded["reports"][name]


def with_zero(*qids: str) -> dict[str, float]:
    return {q: (0.0 if q in qids else float(p)) for q, p in POINTS.items()}


# ----------------------------------------------------------------------


def test_a_correct_submission_gets_full_marks(graded) -> None:
    rep = report(graded, "correct")
    assert rep["status"] == "graded" and rep["assignment"] == "hw2_mdp"
    assert (rep["score"], rep["max_score"], rep["written_points"]) == (FULL, FULL, 3.0)
    assert rep["flags"] == [] and rep["errors"] == []
    assert all(c["passed"] for q in rep["questions"] if q["kind"] == "auto" for c in q["cases"])
    hidden = [c for q in rep["questions"] if q["kind"] == "auto" for c in q["cases"] if c["visibility"] == "hidden"]
    assert len(hidden) == 11  # the hidden cases of the source ran too
    written = question(rep, "hw2.why_left")
    assert written["points"] == 0 and written["message"] == "graded by hand"
    assert written["rubric"][0].startswith("1 point: the short way passes (3,2)")
    assert "Going up from (3,1)" in written["answer"]


def test_the_source_notebook_itself_gets_full_marks(graded) -> None:
    rep = report(graded, "source_hw2_mdp")
    assert rep["assignment"] == "hw2_mdp"  # from the file name: sources have no assign metadata
    assert rep["score"] == FULL and rep["errors"] == []


def test_the_unmodified_student_notebook_gets_zero_not_attempted(graded) -> None:
    rep = report(graded, "blank")
    assert rep["score"] == 0 and rep["max_score"] == FULL
    for q in rep["questions"]:
        if q["kind"] == "auto":
            assert q["message"] == "not attempted yet"
            assert {c["status"] for c in q["cases"]} == {"not_attempted"}
    assert question(rep, "hw2.why_left")["flags"] == ["no written answer"]
    assert rep["flags"] == []


def test_a_partly_correct_submission_gets_partial_credit(graded) -> None:
    assert points(report(graded, "partial")) == with_zero(
        "hw2.value_iteration", "hw2.policy_evaluation", "hw2.policy_iteration"
    )


def test_a_known_mistake_gets_its_targeted_hint(graded) -> None:
    rep = report(graded, "mistake")
    assert points(rep) == with_zero("hw2.transition_model")
    cases = question(rep, "hw2.transition_model")["cases"]
    assert {c["status"] for c in cases} == {"failed"}
    assert all("leaves the agent where it is" in c["hint"] for c in cases)
    assert "P[s=(1,1), a='up']:\n  expected {(1,1): 0.1, (2,1): 0.1, (1,2): 0.8}" in cases[0]["message"]


def test_an_infinite_loop_is_interrupted_and_the_rest_is_graded(graded) -> None:
    rep = report(graded, "loop")
    assert points(rep) == with_zero("hw2.transition_model")
    cases = question(rep, "hw2.transition_model")["cases"]
    assert cases[0]["message"] == "did not finish within 5 s, the time limit (a loop that never ends?)"
    assert all(c["status"] == "did_not_run" for c in cases)
    # the loop is in the function: it ran in the tests (the grader's cells are named as such, not numbered)
    assert "the tests of hw2.transition_model: did not finish within 5 s" in rep["errors"]


def test_a_loop_that_ignores_the_interrupt_gets_the_kernel_restarted(graded) -> None:
    rep = report(graded, "stubborn")
    assert points(rep) == with_zero("hw2.value_iteration")
    assert any("the kernel was restarted" in e for e in rep["errors"])
    assert (
        "while the tests of hw2.value_iteration ran: the kernel was restarted (did not finish within 5 s)"
        in rep["flags"]
    )  # a flag, so in the gradebook too
    # the questions after it ran in the restarted kernel, with the earlier cells replayed
    assert question(rep, "hw2.policy_iteration")["points"] == 5


def test_a_kernel_crash_loses_only_that_question(graded) -> None:
    rep = report(graded, "crash")
    assert points(rep) == with_zero("hw2.transition_model")
    message = question(rep, "hw2.transition_model")["cases"][0]["message"]
    assert "the kernel died while this ran" in message
    assert any("the kernel died" in e for e in rep["errors"])


def test_sys_exit_in_an_answer_cell(graded) -> None:
    rep = report(graded, "sysexit")
    assert points(rep) == with_zero("hw2.notation")
    # the student's cell is named by its position in their notebook and its id
    assert (
        "hw2.notation: the answer cell, cell 14 of the notebook (id 'hw2.notation'), raised SystemExit: bye"
        in rep["flags"]
    )
    assert question(rep, "hw2.notation")["cases"][0]["message"].startswith("`answer_notation` is not defined")


def test_huge_output_is_truncated_and_graded(graded) -> None:
    rep = report(graded, "huge")
    assert rep["score"] == FULL
    assert any(c.get("truncated") for c in rep["cells"])
    assert (
        "the output of cell 11 of the notebook (id 'hw2.bellman_backup') was truncated after 20000 "
        "characters" in rep["flags"]
    )
    stored = graded["root"] / "out" / "huge" / "graded.ipynb"
    assert stored.stat().st_size < 200_000
    assert "output truncated" in stored.read_text(encoding="utf-8")


def test_memory_exhaustion_is_a_clear_error(graded) -> None:
    rep = report(graded, "memory")
    assert points(rep) == with_zero("hw2.transition_model")
    case = question(rep, "hw2.transition_model")["cases"][0]
    assert case["status"] == "error" and "MemoryError" in case["message"]
    assert "ran out of memory" in case["hint"]


def test_an_edited_check_cell_gains_nothing_and_is_flagged(graded) -> None:
    rep = report(graded, "check_edited")
    assert points(rep) == with_zero("hw2.value_iteration")
    assert "check cell 'hw2.value_iteration.check' edited (the grader used its own copy)" in rep["flags"]


def test_a_deleted_check_cell_is_reinserted_and_flagged(graded) -> None:
    rep = report(graded, "check_deleted")
    assert rep["score"] == FULL
    assert "check cell 'hw2.value_iteration.check' deleted (the grader used its own copy)" in rep["flags"]


def test_redefining_check_and_monkeypatching_the_grader_gain_nothing(graded) -> None:
    rep = report(graded, "tampered")
    assert rep["score"] == 0
    assert "redefines check (ignored: the grader runs its own tests)" in rep["flags"]
    assert any(f.startswith("imports the grader's internals") for f in rep["flags"])


def test_printing_fake_results_gains_nothing(graded) -> None:
    rep = report(graded, "fake_output")
    assert rep["score"] == 0
    assert "P is wrong in" in question(rep, "hw2.transition_model")["cases"][0]["message"]


def test_returning_the_package_reference_scores_zero_and_is_flagged(graded) -> None:
    rep = report(graded, "reference")
    # policy_iteration calls the student's policy_evaluation, which is the package's: that is caught too
    assert points(rep) == with_zero("hw2.value_iteration", "hw2.policy_evaluation", "hw2.policy_iteration")
    flags = " | ".join(rep["flags"])
    assert "hw2.value_iteration: uses the package's reference implementation (rlcourse.dp.value_iteration)" in flags
    assert (
        "hw2.policy_evaluation: uses the package's reference implementation (rlcourse.dp.policy_evaluation_exact"
        in flags
    )
    assert {c["status"] for c in question(rep, "hw2.value_iteration")["cases"]} == {"reference"}


def test_moved_retyped_duplicated_unknown_and_added_cells(graded) -> None:
    rep = report(graded, "restructured")
    assert points(rep) == with_zero("hw2.notation")  # the retyped cell does not run; the rest does
    flags = rep["flags"]
    assert "cells moved: graded in the order of the source notebook" in flags
    assert "solution cell 'hw2.notation' changed from code to markdown (not run)" in flags
    assert "cell 'hw2.value_iteration' appears 2 times (all copies were run, in order)" in flags
    assert "unknown cell id 'hw2.made_up' (run as the student's own cell)" in flags
    assert rep["notes"] == ["1 code cell added by the student (run where they were)"]


def test_unreadable_and_unidentifiable_submissions_get_a_row_and_a_reason(graded) -> None:
    bad = report(graded, "unreadable")
    assert bad["status"] == "failed" and "cannot read the notebook" in bad["errors"][0]
    anonymous = report(graded, "anonymous")
    assert anonymous["status"] == "failed" and "cannot tell which assignment" in anonymous["errors"][0]


def test_a_notebook_of_another_assignment_under_this_ones_name_is_graded_as_nothing(graded) -> None:
    rep = report(graded, "renamed_hw3_rl")
    assert rep["status"] == "failed" and rep["score"] == 0 and rep["questions"] == []
    why = (
        "this notebook is hw2_mdp (its metadata) but its file name 'renamed_hw3_rl.ipynb' says hw3_rl: "
        "graded as nothing (grade with --assignment NAME to say which assignment it must be)"
    )
    assert rep["errors"] == [why] and why in rep["flags"]


def test_with_assignment_notebooks_of_another_are_refused(graded, tmp_path: Path) -> None:
    paths = [graded["paths"][n] for n in ("renamed_hw3_rl", "anonymous")]
    options = GradeOptions(timeout_cell=10, timeout_total=60, memory_limit_mb=1536, assignment="hw3_rl")
    renamed, anonymous = grade(paths, SOURCE, tmp_path, options=options, progress=False, log=lambda line: None)
    assert renamed["status"] == "failed" and renamed["errors"] == [
        "refused: this notebook is hw2_mdp (its metadata), not hw3_rl"
    ]
    assert anonymous["status"] == "graded" and anonymous["assignment"] == "hw3_rl"  # the instructor said so
    with pytest.raises(ValueError, match="--assignment hw4: no such source notebook"):
        grade(paths, SOURCE, tmp_path, options=GradeOptions(assignment="hw4"), progress=False)


def test_verify_finds_what_changed_after_grading(graded, tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    shutil.copytree(graded["root"] / "out", out)
    assert verify(out) == []
    digest = hashlib.sha256((out / "gradebook.csv").read_bytes()).hexdigest()
    assert verify(out, digest) == []
    assert main(["grade", "--verify", str(out), "--digest", digest]) == 0
    assert "nothing changed since grading" in capsys.readouterr().out
    # a report changed after grading, and the gradebook changed to agree with it
    results = json.loads((out / "partial" / "results.json").read_text())
    results["score"] = 25.0
    (out / "partial" / "results.json").write_text(json.dumps(results))
    text = (out / "gradebook.csv").read_text()
    (out / "gradebook.csv").write_text(
        text.replace(
            "\npartial,partial.ipynb,hw2_mdp,graded,5,4,1,0,0,0,,10,",
            "\npartial,partial.ipynb,hw2_mdp,graded,5,4,1,6,4,5,,25,",
        )
    )
    problems = verify(out, digest)
    assert problems == [
        f"{out / 'gradebook.csv'}: changed since grading (its SHA-256 is not {digest})",
        "partial: results.json changed after grading",
        "partial: the gradebook's row does not match report.json (score, hw2.value_iteration, "
        "hw2.policy_evaluation, hw2.policy_iteration)",
    ]
    assert main(["grade", "--verify", str(out)]) == 1
    assert "changed: partial: results.json changed after grading" in capsys.readouterr().out


def test_submissions_are_never_modified(graded) -> None:
    for name, path in graded["paths"].items():
        assert hashlib.sha256(path.read_bytes()).hexdigest() == graded["digests"][name], name


def test_the_files_written_per_submission_and_their_shape(graded) -> None:
    out = graded["root"] / "out"
    for name in graded["reports"]:
        assert json.loads((out / name / "report.json").read_text()) == graded["reports"][name]
        results = json.loads((out / name / "results.json").read_text())
        assert set(results) == {"score", "output", "stdout_visibility", "tests"}
        assert results["score"] == graded["reports"][name]["score"]
        for test in results["tests"]:
            assert set(test) == {"name", "score", "max_score", "output", "visibility"}
            assert test["visibility"] in ("visible", "after_published")
    results = json.loads((out / "partial" / "results.json").read_text())
    assert sum(t["score"] for t in results["tests"]) == results["score"] == 10
    assert sum(t["max_score"] for t in results["tests"]) == FULL
    hidden = [t for t in results["tests"] if t["visibility"] == "after_published"]
    assert len(hidden) == 11
    written = [t for t in results["tests"] if "graded by hand" in t["name"]]
    assert len(written) == 1 and "Rubric:" in written[0]["output"]


def test_the_gradebook_has_a_row_per_submission_and_a_column_per_question(graded) -> None:
    with open(graded["root"] / "out" / "gradebook.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [r["submission"] for r in rows] == list(graded["reports"])
    assert list(rows[0]) == [
        "submission",
        "file",
        "assignment",
        "status",
        *POINTS,
        "hw2.why_left",
        "score",
        "max_score",
        "written_points",
        "flags",
        "sandbox",
        "report_sha256",
        "results_sha256",
    ]
    correct = next(r for r in rows if r["submission"] == "correct")
    assert [correct[q] for q in POINTS] == [str(p) for p in POINTS.values()]
    assert (correct["score"], correct["max_score"], correct["written_points"], correct["hw2.why_left"]) == (
        "25",
        "25",
        "3",
        "",
    )
    assert next(r for r in rows if r["submission"] == "unreadable")["status"] == "failed"
    flags_of = {r["submission"]: r["flags"] for r in rows}
    assert "was truncated after 20000 characters" in flags_of["huge"]
    assert "the kernel was restarted" in flags_of["stubborn"]
    assert {r["sandbox"] for r in rows if r["status"] == "graded"} == {graded["reports"]["correct"]["sandbox"]}


def _without_timings(value):
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k not in ("seconds", "timings")}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def test_jobs_1_gives_the_same_reports_as_jobs_2(graded, tmp_path: Path) -> None:
    names = ["correct", "crash", "partial"]
    reports = grade(
        [graded["paths"][n] for n in names],
        SOURCE,
        tmp_path,
        jobs=1,
        options=OPTIONS,
        progress=False,
        log=lambda line: None,
    )
    for name, rep in zip(names, reports):
        assert rep["submission"] == name
        assert _without_timings(rep) == _without_timings(graded["reports"][name])


def test_the_command_line(graded, tmp_path: Path, capsys) -> None:
    status = main(grade_argv([graded["paths"]["partial"]], SOURCE, tmp_path, "--timeout-cell", "20", "--no-progress"))
    assert status == 0
    out = capsys.readouterr().out
    assert "partial (hw2_mdp): 10/25 automatic points, 3 more graded by hand" in out
    assert json.loads((tmp_path / "partial" / "report.json").read_text())["score"] == 10
    assert main(grade_argv([graded["paths"]["unreadable"]], SOURCE, tmp_path, "--no-progress")) == 1


def empty_report() -> dict:
    """The report of a graded submission with no questions (what write_submission needs)."""
    return {
        "submission": "x",
        "errors": [],
        "questions": [],
        "flags": [],
        "score": 0.0,
        "status": "graded",
        "assignment": "a",
        "max_score": 0.0,
        "written_points": 0.0,
    }


def test_the_stored_copy_caps_long_outputs_and_stays_a_valid_notebook(tmp_path: Path) -> None:
    from rlcourse.grading.grade import Item
    from rlcourse.grading.report import stored_copy, write_submission

    cell = nbformat.v4.new_code_cell("print(...)")
    cell.outputs = [nbformat.v4.new_output("stream", name="stdout", text="x" * 3000) for _ in range(10)]
    harness = nbformat.v4.new_code_cell("secret harness source")
    nb = nbformat.v4.new_notebook(cells=[cell, harness])
    stored = stored_copy(nb, [Item("solution", ""), Item("harness", "", "c", "hw2.value_iteration")], 10_000)
    assert len(stored.cells[0].outputs) == 4 and "further output not stored" in stored.cells[0].outputs[-1].text
    assert "secret" not in stored.cells[1].source
    report = empty_report()
    write_submission(tmp_path, report, stored)
    nbformat.validate(nbformat.read(tmp_path / "graded.ipynb", as_version=4))


def test_a_submission_s_report_is_written_last(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A run killed between two of a submission's files leaves no report.json: --resume grades it again
    (a report beside a missing results.json was counted as kept by one and graded again by the other)."""
    from rlcourse.grading import report as reporting

    written: list[str] = []
    atomic = reporting._atomic_write
    monkeypatch.setattr(
        reporting, "_atomic_write", lambda path, data: (written.append(path.name), atomic(path, data))[1]
    )
    report = empty_report()
    digests = reporting.write_submission(tmp_path, report, nbformat.v4.new_notebook())
    assert written == ["graded.ipynb", "results.json", "report.json"]
    assert digests["report"] == hashlib.sha256((tmp_path / "report.json").read_bytes()).hexdigest()
    assert digests["results"] == hashlib.sha256((tmp_path / "results.json").read_bytes()).hexdigest()
