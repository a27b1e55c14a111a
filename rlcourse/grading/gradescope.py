"""``rlcourse gradescope SOURCE.ipynb --out autograder.zip``: a Gradescope autograder that grades with rlcourse.

Gradescope builds an image from the bundle (unpacked into ``/autograder/source``, ``setup.sh`` run once
as root), then for each submission puts the student's files into ``/autograder/submission``, runs
``/autograder/run_autograder`` and reads ``/autograder/results/results.json``.  The bundle holds:

``setup.sh``
    Makes a virtual environment (``/opt/rlcourse``; a Python >= 3.11 from the image, or Ubuntu's
    ``python3.11``), installs into it **this** rlcourse, with its ``grade`` extra, from the wheel in the
    bundle, and bubblewrap (the sandbox) where ``apt-get`` can.
``run_autograder``
    ``python -m rlcourse.grading.gradescope --root /autograder``: :func:`run_autograder`, which grades the
    submitted notebook with :func:`rlcourse.grading.grade.grade` (as ``rlcourse grade --assignment NAME``
    does) and writes its ``results.json`` (:func:`rlcourse.grading.report.gradescope`).
``NAME.ipynb``
    The source notebook (solutions and hidden tests).  The graded kernel does not see it where the
    sandbox works; where it does not (a container without user namespaces), the audit flags say whether
    the submission read it.
``rlcourse-VERSION-py3-none-any.whl``
    The rlcourse that wrote the bundle, as a wheel made from the installed package (rlcourse is not on a
    package index: the version that grades is the one in the bundle, and no other).
``rlcourse-autograder.json``
    The assignment's name and the grading options.

``AUTOGRADER_ROOT`` (for ``run_autograder``) and ``RLCOURSE_VENV`` (for both scripts) move the folders,
for a test or a grading machine of one's own.
"""

from __future__ import annotations

import base64
import hashlib
import importlib.metadata
import io
import json
import os
import sys
import tempfile
import zipfile
from pathlib import Path

__all__ = ["CONFIG", "build", "run_autograder", "wheel"]

#: The bundle's configuration file.
CONFIG = "rlcourse-autograder.json"
#: Zip entries get this date, so that the same inputs give the same bundle, byte for byte.
_EPOCH = (1980, 1, 1, 0, 0, 0)

SETUP = r"""#!/usr/bin/env bash
# Gradescope runs this once, as root, when it builds the autograder's image; the bundle is in
# /autograder/source.  It installs rlcourse __VERSION__ (the wheel beside this script) with its grade
# extra into a virtual environment, and bubblewrap, the sandbox of the graded kernels.
# Written by `rlcourse gradescope`.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${RLCOURSE_VENV:-/opt/rlcourse}"

find_python() {  # a Python >= 3.11 of the image
    for py in python3.13 python3.12 python3.11 python3; do
        if command -v "$py" >/dev/null 2>&1 && "$py" -c 'import sys; sys.exit(sys.version_info < (3, 11))'; then
            echo "$py"
            return 0
        fi
    done
    return 1
}

if [ ! -x "$VENV/bin/python" ]; then
    if ! PY="$(find_python)"; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3.11 python3.11-venv
        PY=python3.11
    fi
    "$PY" -m venv "$VENV"
fi
if ! command -v bwrap >/dev/null 2>&1; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq bubblewrap \
        || echo "setup.sh: bubblewrap could not be installed: submissions are graded without a sandbox"
fi

install_rlcourse() {
    "$VENV/bin/python" -m pip install "$HERE/__WHEEL__[grade]"
}
install_rlcourse
cd / && "$VENV/bin/python" -c "import rlcourse; assert rlcourse.__version__ == '__VERSION__', rlcourse.__version__"
"""

RUN = r"""#!/usr/bin/env bash
# Gradescope runs this for each submission (in /autograder): it grades /autograder/submission/*.ipynb
# with rlcourse and writes /autograder/results/results.json.  Written by `rlcourse gradescope`.
set -uo pipefail
ROOT="${AUTOGRADER_ROOT:-/autograder}"
VENV="${RLCOURSE_VENV:-/opt/rlcourse}"
exec "$VENV/bin/python" -m rlcourse.grading.gradescope --root "$ROOT"
"""


def _record_hash(data: bytes) -> str:
    return "sha256=" + base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()


def _entry(name: str, mode: int = 0o644) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=_EPOCH)
    info.external_attr = (0o100000 | mode) << 16
    info.compress_type = zipfile.ZIP_DEFLATED
    return info


def wheel() -> tuple[str, bytes]:
    """The installed rlcourse as a wheel (file name, bytes): its package files and its metadata.

    rlcourse is pure Python, so its wheel is the package folder and the
    distribution's metadata (``METADATA``, entry points), with a ``RECORD``
    of hashes; made from what is installed, it is exactly the version that
    runs here.
    """
    import rlcourse

    dist = importlib.metadata.distribution("rlcourse")
    version = dist.version
    info = f"rlcourse-{version}.dist-info"
    package = Path(rlcourse.__file__).resolve().parent
    files: list[tuple[str, bytes]] = []
    for path in sorted(package.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts and path.suffix not in (".pyc", ".pyo"):
            files.append((f"rlcourse/{path.relative_to(package).as_posix()}", path.read_bytes()))
    # An editable install's metadata may be found as the source tree's rlcourse.egg-info (when the
    # checkout is on sys.path), whose PKG-INFO holds the same core metadata as a wheel's METADATA.
    metadata = dist.read_text("METADATA") or dist.read_text("PKG-INFO")
    if not metadata:
        raise RuntimeError(f"the installed rlcourse {version} has no metadata (METADATA or PKG-INFO): reinstall it")
    files.append((f"{info}/METADATA", metadata.encode("utf-8")))
    files.append(
        (
            f"{info}/WHEEL",
            b"Wheel-Version: 1.0\nGenerator: rlcourse gradescope\nRoot-Is-Purelib: true\nTag: py3-none-any\n",
        )
    )
    entry_points = dist.read_text("entry_points.txt")
    if entry_points:
        files.append((f"{info}/entry_points.txt", entry_points.encode("utf-8")))
    files.append((f"{info}/top_level.txt", b"rlcourse\n"))
    record = "".join(f"{name},{_record_hash(data)},{len(data)}\n" for name, data in files) + f"{info}/RECORD,,\n"
    files.append((f"{info}/RECORD", record.encode("utf-8")))
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as zf:
        for name, data in files:
            zf.writestr(_entry(name), data)
    return f"rlcourse-{version}-py3-none-any.whl", buffer.getvalue()


def build(
    source: Path,
    out: Path,
    *,
    timeout_cell: float = 60.0,
    timeout_total: float = 480.0,
    memory_limit_mb: int = 2048,
    check: bool = True,
    log=print,
) -> Path:
    """Write the autograder bundle of the source notebook ``source`` to ``out`` (a zip); return ``out``.

    The source is validated, and (with ``check``) its solutions must score
    full marks on their own public and hidden cases, as for
    ``rlcourse assign``.  ``timeout_total`` should stay below the
    autograder timeout set on Gradescope (10 minutes by default), so that
    a submission that runs out of time still gets its results.  An
    existing ``out`` is replaced only if it is a bundle written by this
    command.
    """
    import nbformat

    from rlcourse.grading.assign import check_solutions
    from rlcourse.grading.grade import GradeOptions
    from rlcourse.grading.markers import parse_source

    source, out = Path(source), Path(out)
    if source.suffix != ".ipynb" or not source.is_file():
        raise FileNotFoundError(f"{source}: no such source notebook (.ipynb)")
    if out.exists():
        try:
            with zipfile.ZipFile(out) as zf:
                ours = CONFIG in zf.namelist()
        except (OSError, zipfile.BadZipFile):
            ours = False
        if not ours:
            raise FileExistsError(
                f"{out} exists and is not an autograder bundle written by rlcourse gradescope: "
                "not overwritten (choose another --out)"
            )
    data = source.read_bytes()
    parsed = parse_source(nbformat.reads(data.decode("utf-8"), as_version=4), str(source))
    options = GradeOptions(
        timeout_cell=timeout_cell, timeout_total=timeout_total, memory_limit_mb=memory_limit_mb, assignment=parsed.name
    )  # validates the options
    if check:
        check_solutions([parsed], timeout=int(timeout_cell), log=log)
    import rlcourse

    wheel_name, wheel_bytes = wheel()
    config = {
        "assignment": parsed.name,
        "rlcourse": rlcourse.__version__,
        "options": {
            "timeout_cell": float(options.timeout_cell),
            "timeout_total": float(options.timeout_total),
            "memory_limit_mb": int(options.memory_limit_mb),
            "assignment": parsed.name,
        },
    }
    entries = [
        ("setup.sh", SETUP.replace("__VERSION__", rlcourse.__version__).replace("__WHEEL__", wheel_name), 0o755),
        ("run_autograder", RUN, 0o755),
        (source.name, data, 0o644),
        (wheel_name, wheel_bytes, 0o644),
        (CONFIG, json.dumps(config, indent=1) + "\n", 0o644),
    ]
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
    try:
        with os.fdopen(fd, "wb") as f, zipfile.ZipFile(f, "w") as zf:
            for name, content, mode in entries:
                zf.writestr(_entry(name, mode), content)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    log(
        f"{out}: Gradescope autograder for {parsed.name} (rlcourse {rlcourse.__version__}); upload it as the "
        f"assignment's autograder (zip)"
    )
    return out


def _results(score: float, output: str) -> dict:
    return {"score": score, "output": output, "stdout_visibility": "hidden", "tests": []}


def run_autograder(root: Path = Path("/autograder"), log=print) -> dict:
    """Grade the submission in ``root/submission`` and write ``root/results/results.json``; return it.

    The notebook graded is the one ``.ipynb`` of the submission (or, if
    there are several, the one named like the assignment).  It is graded
    with :func:`rlcourse.grading.grade.grade`, with the bundle's options
    and ``--assignment`` set to its source.
    """
    from rlcourse.grading import report as reporting
    from rlcourse.grading.grade import GradeOptions, grade

    root = Path(root)
    config = json.loads((root / "source" / CONFIG).read_text(encoding="utf-8"))
    name = config["assignment"]
    notebooks = sorted(p for p in (root / "submission").rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts)
    chosen = notebooks[0] if len(notebooks) == 1 else next((p for p in notebooks if p.name == f"{name}.ipynb"), None)
    if chosen is None:
        found = ", ".join(p.name for p in notebooks) or "none"
        results = _results(
            0.0, f"Upload your {name}.ipynb: it is what is graded. Notebooks found in the submission: {found}."
        )
    else:
        with tempfile.TemporaryDirectory(prefix="rlcourse-gradescope-") as tmp:
            (report,) = grade(
                [chosen],
                root / "source",
                Path(tmp) / "out",
                options=GradeOptions(**config["options"]),
                progress=False,
                log=log,
            )
            results = reporting.gradescope(report)
    (root / "results").mkdir(parents=True, exist_ok=True)
    reporting._atomic_write(root / "results" / "results.json", reporting._json_bytes(results))
    return results


def _main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m rlcourse.grading.gradescope",
        description="Grade a Gradescope submission (what run_autograder runs).",
    )
    parser.add_argument("--root", type=Path, default=Path("/autograder"), help="the autograder folder (/autograder)")
    args = parser.parse_args(argv)
    results = run_autograder(args.root)
    print(f"score: {results['score']:g}")
    return 0


if __name__ == "__main__":
    sys.exit(_main())
