"""rlcourse assign: student notebooks generated, executed, reproducible, and never over a student's work."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import grading_tiny as tiny
import nbformat
import pytest
from nbformat.v4 import new_code_cell, new_notebook

from rlcourse.cli import main
from rlcourse.grading.assign import assign, is_unmodified

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow  # assign executes the committed homework: about 40 s


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    root = tmp_path_factory.mktemp("assign")
    source, out = root / "source", root / "out"
    source.mkdir()
    nbformat.write(tiny.source(notation=False), source / "tiny.ipynb")
    (result,) = assign(source, out, log=lambda message: None)
    assert result.status == "written"
    return source, out, (out / "tiny.ipynb").read_text(encoding="utf-8")


def test_the_student_notebook_is_stubbed_executed_and_hashed(generated) -> None:
    _, out, text = generated
    nb = nbformat.reads(text, as_version=4)
    assert "mdp.R + mdp.gamma" not in text and "secret" not in text and "HIDDEN" not in text
    assert 'raise NotImplementedError("R + gamma P v")' in nb.cells[2].source
    outputs = "".join(o.get("text", "") for o in nb.cells[3].outputs)
    assert "not attempted yet: `bellman_backup` raises NotImplementedError (0/3 points)" in outputs
    assert "public tests passed: 0/3 cases (0/3 points). Hidden tests run when your work is graded." in outputs
    assert nb.metadata["rlcourse"]["assignment"] == "tiny"
    assert len(nb.metadata["rlcourse"]["generated_sha256"]) == 64
    assert all("execution" not in c.metadata for c in nb.cells)  # no timings: reproducible
    assert is_unmodified(out / "tiny.ipynb")


def test_assign_again_is_byte_identical_and_says_unchanged(generated) -> None:
    source, out, text = generated
    (result,) = assign(source, out, log=lambda message: None, verify=False)
    assert result.status == "unchanged"
    assert (out / "tiny.ipynb").read_text(encoding="utf-8") == text


def test_assign_refuses_to_overwrite_an_edited_notebook(generated, tmp_path: Path) -> None:
    source, _, text = generated
    out = tmp_path / "out"
    out.mkdir()
    nb = nbformat.reads(text, as_version=4)
    nb.cells[2].source = "def bellman_backup(mdp, v):\n    return 42  # my work"
    nbformat.write(nb, out / "tiny.ipynb")
    edited = (out / "tiny.ipynb").read_bytes()
    assert not is_unmodified(out / "tiny.ipynb")
    messages: list[str] = []
    (result,) = assign(source, out, log=messages.append, verify=False)
    assert result.status == "kept-edited"
    assert (out / "tiny.ipynb").read_bytes() == edited  # the student's work is untouched
    assert (out / "tiny.new.ipynb").read_text(encoding="utf-8") == text  # the new version, beside it
    assert "NOT overwritten" in messages[0] and "tiny.new.ipynb" in messages[0]


def test_a_notebook_assign_did_not_write_is_not_overwritten(generated, tmp_path: Path, capsys) -> None:
    source, _, _ = generated
    out = tmp_path / "out"
    out.mkdir()
    nbformat.write(new_notebook(cells=[new_code_cell("print('mine')")]), out / "tiny.ipynb")
    assert main(["assign", str(source), "--out", str(out)]) == 1  # the command tells CI
    assert "print('mine')" in (out / "tiny.ipynb").read_text(encoding="utf-8")
    assert (out / "tiny.new.ipynb").exists()
    assert "NOT overwritten" in capsys.readouterr().out


def assign_command(tmp_path: Path, nb) -> int:
    """``rlcourse assign`` on a source folder holding ``nb`` alone (as tiny.ipynb); its exit status."""
    (tmp_path / "source").mkdir()
    nbformat.write(nb, tmp_path / "source" / "tiny.ipynb")
    return main(["assign", str(tmp_path / "source"), "--out", str(tmp_path / "out")])


def test_bad_markers_fail_before_anything_is_written(tmp_path: Path, capsys) -> None:
    nb = tiny.source(notation=False)
    nb.cells[2].source = nb.cells[2].source.replace("    ### END SOLUTION", "")
    assert assign_command(tmp_path, nb) == 2
    err = capsys.readouterr().err
    assert "tiny.ipynb, cell 2 (id 'hw2.bellman_backup'), line 2: ### BEGIN SOLUTION is never closed" in err
    assert not (tmp_path / "out").exists()


def test_a_wrong_instructor_solution_is_refused_naming_the_question_and_the_case(tmp_path: Path, capsys) -> None:
    nb = tiny.source(notation=False)
    # the terminal rows of P used: the public two-state case has no terminal state and passes, the 4x3 one fails
    nb.cells[2].source = nb.cells[2].source.replace("    P[mdp.terminal] = 0\n", "")
    assert assign_command(tmp_path, nb) == 2
    err = capsys.readouterr().err
    assert "the instructor's solutions do not score full marks on their own cases, so nothing was written" in err
    assert (
        "tiny: hw2.bellman_backup, public case '4x3 world, gamma 0.9, random values': q is wrong in 8 of 44 entries"
        in err
    )
    assert "two-state" not in err  # only the cases that fail are named
    assert not (tmp_path / "out").exists()


def test_a_hidden_case_no_solution_passes_is_refused(tmp_path: Path) -> None:
    from rlcourse.grading.assign import SolutionsFail

    nb = tiny.source(notation=False)
    # a multiple-choice question whose hidden answer is not the solution's letter
    nb.cells.append(new_code_cell('### BEGIN SOLUTION\nanswer_notation = "a"\n### END SOLUTION'))
    nb.cells.append(
        new_code_cell(
            'check("hw2.notation", answer_notation)\n### BEGIN HIDDEN TESTS\n'
            'hidden_cases("hw2.notation", answer_notation, [Case("the right letter", {}, '
            'options={"answer": "b"})])\n### END HIDDEN TESTS'
        )
    )
    nb.cells[-2].metadata["rlcourse"] = {"id": "hw2.notation", "kind": "solution"}
    nb.cells[-1].metadata["rlcourse"] = {"id": "hw2.notation.check", "kind": "check", "points": 1}
    (tmp_path / "source").mkdir()
    nbformat.write(nb, tmp_path / "source" / "tiny.ipynb")
    with pytest.raises(
        SolutionsFail,
        match=r"tiny: hw2.notation, hidden case 'the right letter': "
        r"answer_notation 'a' is not correct",
    ):
        assign(tmp_path / "source", tmp_path / "out", log=lambda message: None)
    assert not (tmp_path / "out").exists()


def test_importing_the_package_does_not_need_the_grade_extra() -> None:
    code = (
        "import sys, rlcourse, rlcourse.grading, rlcourse.grading.hw2, rlcourse.cli; "
        "print(sorted(m for m in ('nbformat', 'nbclient', 'jupyter_client') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_without_the_grade_extra_the_command_says_what_to_install(monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "nbclient", None)  # import nbclient now raises ImportError
    assert main(["grade", "x.ipynb", "--source", "s", "--out", "o"]) == 2
    assert 'pip install "rlcourse[grade]"' in capsys.readouterr().err
    from rlcourse.grading.assign import need_grade_extra

    with pytest.raises(SystemExit, match=r'pip install "rlcourse\[grade\]"'):
        need_grade_extra()


def test_the_committed_student_notebooks_are_what_assign_produces(tmp_path: Path) -> None:
    """Regenerate every student notebook from exercises/source and compare byte for byte."""
    # (the sources' solutions are graded by the grading tests of each homework: not again here)
    results = assign(ROOT / "exercises" / "source", tmp_path, log=lambda message: None, verify=False)
    assert results
    for result in results:
        committed = ROOT / "exercises" / result.target.name
        assert committed.exists(), f"{committed} is missing: run rlcourse assign exercises/source --out exercises"
        assert committed.read_bytes() == result.written.read_bytes(), (
            f"{committed} differs from what `rlcourse assign exercises/source --out exercises` produces"
        )
