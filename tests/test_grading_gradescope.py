"""rlcourse gradescope: the autograder bundle, installed and run in a Gradescope-like layout.

The bundle of the tiny homework (``grading_tiny.py``) is unpacked into ``TMP/autograder/source`` as
Gradescope unpacks it into ``/autograder/source``, and its own ``setup.sh`` runs there.  To keep the
install cheap and offline, the virtual environment it installs into (``RLCOURSE_VENV``) is made by the test
beforehand, layered over the project's: a ``.pth`` file puts the project's installed packages on its path,
all but rlcourse itself (its wheel, from the bundle, is what ``setup.sh`` installs, with ``pip`` and the
``grade`` extra; ``PIP_NO_INDEX`` makes pip find the dependencies installed already instead of downloading
them).  What this does not run is the part of ``setup.sh`` that makes that environment on a fresh image.
Then ``run_autograder`` grades a solved submission as Gradescope runs it (the script, in that environment:
full marks), and a blank one, with a fresh ``submission/`` and ``results/``, through the function the script
calls, in the test's process (0 points), to spare a second start of the grader.
"""

from __future__ import annotations

import base64
import hashlib
import io
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import grading_tiny as tiny
import nbformat
import pytest

from rlcourse.cli import main
from rlcourse.grading import gradescope

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def bundle(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("gradescope")
    source = tiny.write_sources(root / "source")
    out = root / "autograder.zip"
    assert main(["gradescope", str(source / "tiny.ipynb"), "--out", str(out), "--timeout-total", "120"]) == 0
    return out


def unpack(bundle: Path, folder: Path) -> None:
    """As Gradescope does (``unzip``: the modes stored in the zip are kept)."""
    with zipfile.ZipFile(bundle) as zf:
        for info in zf.infolist():
            path = Path(zf.extract(info, folder))
            path.chmod((info.external_attr >> 16) & 0o777)


def layered_venv(folder: Path) -> Path:
    """A virtual environment that sees the project's packages but rlcourse (see the module docstring)."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(folder)], check=True)
    site = folder / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
    layer = site / "_project_packages"  # inside the venv: the sandbox shows the kernel what the venv holds
    layer.mkdir()
    here = Path(sysconfig.get_paths()["purelib"])
    for entry in here.iterdir():
        if not entry.name.startswith(("rlcourse", "__editable__.rlcourse", "__editable___rlcourse")):
            (layer / entry.name).symlink_to(entry)
    (site / "_project_packages.pth").write_text(f"import site; site.addsitedir({str(layer)!r})\n")
    return folder


def test_the_bundle_holds_the_scripts_the_source_and_this_rlcourse(bundle: Path, tmp_path: Path) -> None:
    import rlcourse

    with zipfile.ZipFile(bundle) as zf:
        names = zf.namelist()
        modes = {i.filename: (i.external_attr >> 16) & 0o777 for i in zf.infolist()}
        setup = zf.read("setup.sh").decode()
        config = json.loads(zf.read(gradescope.CONFIG))
        wheel = zf.read(f"rlcourse-{rlcourse.__version__}-py3-none-any.whl")
        source = zf.read("tiny.ipynb")
    assert names == [
        "setup.sh",
        "run_autograder",
        "tiny.ipynb",
        f"rlcourse-{rlcourse.__version__}-py3-none-any.whl",
        gradescope.CONFIG,
    ]
    assert modes["setup.sh"] == modes["run_autograder"] == 0o755
    assert f'pip install "$HERE/rlcourse-{rlcourse.__version__}-py3-none-any.whl[grade]"' in setup
    assert config == {
        "assignment": "tiny",
        "rlcourse": rlcourse.__version__,
        "options": {"timeout_cell": 60.0, "timeout_total": 120.0, "memory_limit_mb": 2048, "assignment": "tiny"},
    }
    assert "### BEGIN HIDDEN TESTS" in source.decode()  # the source notebook, hidden tests and all
    # the wheel: every file of the installed package, with a RECORD that pip checks
    package = Path(rlcourse.__file__).parent
    with zipfile.ZipFile(io.BytesIO(wheel)) as whl:
        inside = whl.namelist()
        record = whl.read(f"rlcourse-{rlcourse.__version__}.dist-info/RECORD").decode().splitlines()
        assert whl.read("rlcourse/grading/grade.py") == (package / "grading" / "grade.py").read_bytes()
        for line in record:
            name, digest, size = line.rsplit(",", 2)
            if digest:
                data = whl.read(name)
                assert digest == "sha256=" + base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(
                    b"="
                ).decode() and int(size) == len(data)
        metadata = whl.read(f"rlcourse-{rlcourse.__version__}.dist-info/METADATA").decode()
    assert {p.relative_to(package).as_posix() for p in package.rglob("*") if p.suffix in (".py", ".typed")} == {
        n.removeprefix("rlcourse/") for n in inside if n.startswith("rlcourse/")
    }
    assert f"Version: {rlcourse.__version__}" in metadata and "Provides-Extra: grade" in metadata
    # the same inputs give the same bundle, byte for byte
    again = gradescope.build(
        bundle.parent / "source" / "tiny.ipynb",
        tmp_path / "again.zip",
        timeout_total=120,
        check=False,
        log=lambda line: None,
    )
    assert again.read_bytes() == bundle.read_bytes()


def test_setup_installs_the_bundled_rlcourse_and_run_autograder_grades(bundle: Path, tmp_path: Path) -> None:
    import rlcourse

    root = tmp_path / "autograder"
    unpack(bundle, root / "source")
    venv = layered_venv(tmp_path / "venv")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PIP_")}
    env.update(
        RLCOURSE_VENV=str(venv),
        AUTOGRADER_ROOT=str(root),
        PIP_NO_INDEX="1",
        PIP_DISABLE_PIP_VERSION_CHECK="1",
        PIP_NO_COMPILE="1",
    )
    setup = subprocess.run(
        ["bash", str(root / "source" / "setup.sh")], env=env, cwd=root / "source", capture_output=True, text=True
    )
    assert setup.returncode == 0, setup.stdout + setup.stderr
    assert f"Successfully installed rlcourse-{rlcourse.__version__}" in setup.stdout
    where = subprocess.run(
        [str(venv / "bin" / "python"), "-c", "import rlcourse; print(rlcourse.__file__)"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert Path(where).is_relative_to(venv) and "_project_packages" not in where  # the wheel's, not the project's

    def run(notebook: nbformat.NotebookNode, file_name: str) -> dict:
        for folder in ("submission", "results"):
            shutil.rmtree(root / folder, ignore_errors=True)
            (root / folder).mkdir()
        nbformat.write(notebook, root / "submission" / file_name)
        done = subprocess.run(
            [str(root / "source" / "run_autograder")], env=env, cwd=root, capture_output=True, text=True
        )
        assert done.returncode == 0, done.stdout + done.stderr
        return json.loads((root / "results" / "results.json").read_text())

    solved = run(tiny.answered(backup=tiny.SOLVED_BACKUP, letter="b"), "tiny.ipynb")
    assert solved["score"] == tiny.FULL
    assert sum(t["max_score"] for t in solved["tests"]) == tiny.FULL
    assert all(t["score"] == t["max_score"] for t in solved["tests"])
    assert {t["visibility"] for t in solved["tests"]} == {"visible", "after_published"}
    # the blank one through the same function in this process (run_autograder runs it through
    # ``python -m rlcourse.grading.gradescope``): a second start of the installed grader would cost 5 s more
    for folder in ("submission", "results"):
        shutil.rmtree(root / folder)
        (root / folder).mkdir()
    nbformat.write(tiny.student(), root / "submission" / "my homework (1).ipynb")  # Gradescope keeps its name
    blank = gradescope.run_autograder(root, log=lambda line: None)
    assert blank == json.loads((root / "results" / "results.json").read_text())
    assert blank["score"] == 0.0 and len(blank["tests"]) == len(solved["tests"])
    assert "not attempted yet" in blank["tests"][0]["output"]


def test_run_autograder_without_the_notebook_says_what_to_upload(bundle: Path, tmp_path: Path) -> None:
    unpack(bundle, tmp_path / "source")
    (tmp_path / "submission").mkdir()
    (tmp_path / "submission" / "notes.txt").write_text("my answers are in my head")
    results = gradescope.run_autograder(tmp_path, log=lambda line: None)
    assert results == json.loads((tmp_path / "results" / "results.json").read_text())
    assert results["score"] == 0.0
    assert results["output"] == "Upload your tiny.ipynb: it is what is graded. Notebooks found in the submission: none."
    for name in ("a.ipynb", "b.ipynb"):
        nbformat.write(tiny.student(), tmp_path / "submission" / name)
    results = gradescope.run_autograder(tmp_path, log=lambda line: None)
    assert results["output"].endswith("Notebooks found in the submission: a.ipynb, b.ipynb.")


def test_gradescope_refuses_a_wrong_solution_a_missing_source_and_overwriting_a_file(tmp_path: Path, capsys) -> None:
    nb = tiny.source()
    nb.cells[2].source = nb.cells[2].source.replace("P[mdp.terminal] = 0", "P[mdp.terminal] = 1")
    (tmp_path / "src").mkdir()
    nbformat.write(nb, tmp_path / "src" / "tiny.ipynb")
    assert main(["gradescope", str(tmp_path / "src" / "tiny.ipynb"), "--out", str(tmp_path / "a.zip")]) == 2
    assert "the instructor's solutions do not score full marks" in capsys.readouterr().err
    assert not (tmp_path / "a.zip").exists()
    assert main(["gradescope", str(tmp_path / "nope.ipynb"), "--out", str(tmp_path / "a.zip")]) == 2
    assert "nope.ipynb: no such source notebook" in capsys.readouterr().err
    mine = tmp_path / "mine.zip"
    mine.write_bytes(b"my own file")
    assert main(["gradescope", str(tmp_path / "src" / "tiny.ipynb"), "--out", str(mine)]) == 2
    assert "is not an autograder bundle written by rlcourse gradescope: not overwritten" in capsys.readouterr().err
    assert mine.read_bytes() == b"my own file"


def test_the_wheel_has_the_package_metadata_even_when_the_checkout_is_on_sys_path(monkeypatch) -> None:
    """With the checkout first on sys.path (pytest's rootdir, ``python -m`` from the checkout), the editable
    install's metadata is found as ``rlcourse.egg-info``, which has a PKG-INFO and no METADATA: the wheel
    once got an empty METADATA there, and pip failed on its missing version."""
    import rlcourse

    monkeypatch.syspath_prepend(str(Path(rlcourse.__file__).resolve().parents[1]))
    name, data = gradescope.wheel()
    with zipfile.ZipFile(io.BytesIO(data)) as whl:
        metadata = whl.read(f"rlcourse-{rlcourse.__version__}.dist-info/METADATA").decode()
    assert name == f"rlcourse-{rlcourse.__version__}-py3-none-any.whl"
    assert "Name: rlcourse" in metadata and f"Version: {rlcourse.__version__}" in metadata
    assert "Provides-Extra: grade" in metadata
