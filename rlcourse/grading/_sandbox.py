"""The sandbox around a graded kernel: bubblewrap (``bwrap``), as Flatpak uses it.

``rlcourse grade --sandbox auto|bwrap|none|required`` (default ``auto``):

``auto``
    bwrap where it is installed and can start a sandbox; otherwise no
    sandbox, with a warning on the terminal and ``"sandbox": "none"`` in
    every report.
``bwrap``, ``required``
    bwrap or nothing: where it is missing or cannot start, the command
    refuses (exit status 2) before grading anything.  (``required`` means
    "a sandbox that works"; bwrap is the only kind today.)
``none``
    no sandbox: the submission runs with the grader's rights, and only the
    audit flags (:mod:`rlcourse.grading._audit`) tell what it did.

Inside the sandbox the kernel sees:

* the whole file system **read-only**, except what is hidden: the source
  folder, the output folder, the folders of the submissions, the git
  repository that holds the source folder, the home folders (but for what
  the kernel's Python needs), ``/tmp``, ``/var/tmp`` and ``/run`` (host
  Unix sockets live there); hidden means an empty directory is mounted over
  it (an empty file over a file), so nothing of it can be read or listed;
* a private writable working directory and home, ``/home/student``,
  holding only the copy of the submission (the grader's temporary folder
  for that submission, mounted there), and a private ``/tmp`` of 256 MiB;
* its own PID namespace (``/proc`` shows only the sandbox's processes, the
  grader's command line and working directory are not there), its own
  network namespace (no network: the kernel talks to the grader over Unix
  sockets in ``/run/kernel``, a folder shared with the grader), and its
  own IPC, UTS and (where the system allows) user namespaces;
* ``--die-with-parent`` and the PID namespace: when the grader stops the
  kernel, or dies, every process the submission started dies with it.

Limits on memory (``RLIMIT_AS``), CPU time, written file size and (where
it is enforced: not when the grader runs as root) the number of processes
are set by the kernel launcher (:mod:`rlcourse.grading._launch`).
"""

from __future__ import annotations

import functools
import os
import shutil
import site
import subprocess
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path

__all__ = [
    "HOME",
    "IPC",
    "MODES",
    "SandboxUnavailable",
    "bwrap_args",
    "bwrap_problem",
    "choose",
    "hidden_paths",
    "masks",
    "needed_paths",
]

MODES = ("auto", "bwrap", "none", "required")
#: The kernel's working directory and home inside the sandbox.
HOME = "/home/student"
#: The folder shared with the grader (the kernel's Unix sockets and connection file).
IPC = "/run/kernel"
#: Size of the sandbox's private /tmp.
TMP_BYTES = 256 * 1024 * 1024

_BASE = ("--unshare-all", "--die-with-parent", "--hostname", "sandbox")
#: Environment variables passed into the sandbox (prefixes); everything else is cleared.
_ENV_KEPT = (
    "PATH",
    "LANG",
    "LC_",
    "TZ",
    "PYTHONPATH",
    "PYTHONHASHSEED",
    "PYTHONUSERBASE",
    "OPENBLAS_",
    "OMP_",
    "MKL_",
    "NPY_",
    "NUMBA_",
    "MPLBACKEND",
    "TERM",
)


class SandboxUnavailable(RuntimeError):
    """``--sandbox bwrap`` or ``required`` where bwrap is missing or cannot start a sandbox."""


@functools.cache
def bwrap_problem() -> str | None:
    """Why bwrap cannot sandbox a kernel here, or None when it can (tried once per process)."""
    exe = shutil.which("bwrap")
    if exe is None:
        return "bubblewrap (bwrap) is not installed (Debian/Ubuntu: apt-get install bubblewrap)"
    cmd = [
        exe,
        *_BASE,
        "--ro-bind",
        "/",
        "/",
        "--proc",
        "/proc",
        "--dev",
        "/dev",
        "--",
        sys.executable,
        "-c",
        "import os; os.getpid()",
    ]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as err:
        return f"bwrap cannot start a sandbox here ({type(err).__name__}: {err})"
    if done.returncode != 0:
        detail = (done.stderr or done.stdout).strip().splitlines()
        return f"bwrap cannot start a sandbox here ({detail[-1] if detail else f'exit status {done.returncode}'})"
    return None


def choose(mode: str) -> tuple[str, str | None]:
    """The sandbox to use for ``--sandbox mode``: ``("bwrap" | "none", warning or None)``.

    Raises :class:`SandboxUnavailable` for ``bwrap``/``required`` where
    bwrap does not work, and ValueError for an unknown mode.
    """
    if mode not in MODES:
        raise ValueError(f"sandbox must be one of {', '.join(MODES)}; got {mode!r}")
    if mode == "none":
        return "none", None
    problem = bwrap_problem()
    if problem is None:
        return "bwrap", None
    if mode == "auto":
        return "none", (
            f"WARNING: grading WITHOUT a sandbox: {problem}. Submissions run with your rights "
            '(files, network); every report says "sandbox": "none".'
        )
    raise SandboxUnavailable(f"--sandbox {mode}: {problem}; nothing was graded")


# ----------------------------------------------------------------------
# What to hide, what the kernel needs
# ----------------------------------------------------------------------


def _git_dirs(folder: Path) -> list[Path]:
    """The git directories of the repository that holds ``folder`` (its history holds the sources too)."""
    found = []
    for parent in [folder, *folder.parents]:
        dot = parent / ".git"
        if dot.is_dir():
            found.append(dot)
            break
        if dot.is_file():
            found.append(dot)
            text = dot.read_text(encoding="utf-8", errors="replace").strip()
            if text.startswith("gitdir:"):
                gitdir = (parent / text.split(":", 1)[1].strip()).resolve()
                found.append(gitdir)
                common = gitdir / "commondir"
                if common.is_file():
                    found.append((gitdir / common.read_text(encoding="utf-8").strip()).resolve())
            break
    return found


def hidden_paths(source_dir: Path, out_dir: Path, submission_dirs: Iterable[Path], tmp_root: Path) -> list[Path]:
    """Everything the sandbox hides (see the module docstring); ``submission_dirs`` are the submissions' folders.

    Paths that do not exist here (a Dask worker on another machine than
    the grader's client) are left out when the masks are made.
    """
    paths = [Path(source_dir), Path(out_dir), *map(Path, submission_dirs), Path(tmp_root)]
    paths += _git_dirs(Path(source_dir).resolve())
    paths += [Path.home(), Path("/home"), Path("/root"), Path("/tmp"), Path("/var/tmp"), Path("/run")]
    unique = []
    for p in paths:
        p = p.resolve() if p.exists() else p
        if p not in unique and p != Path("/"):
            unique.append(p)
    return unique


def needed_paths() -> list[Path]:
    """What the kernel's Python needs to see: the installations, site-packages, the package, PYTHONPATH.

    (Not the grader's own ``sys.path``: its first entry is the folder of
    whatever script runs the grader.)
    """
    import rlcourse

    paths = [
        sys.prefix,
        sys.base_prefix,
        sys.exec_prefix,
        sys.base_exec_prefix,
        Path(os.path.realpath(sys.executable)).parent.parent,
        Path(rlcourse.__file__).resolve().parent,
    ]
    paths += site.getsitepackages()
    user = site.getusersitepackages()
    if user and os.path.isdir(user):
        paths.append(user)
    paths += [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and os.path.isdir(p)]
    found = sorted({Path(p).resolve() for p in paths})
    return [p for p in found if not any(q != p and _is_within(p, q) for q in found)]  # the outermost only


def _is_within(path: Path, parent: Path) -> bool:
    return path == parent or parent in path.parents


def masks(hidden: Iterable[Path], needed: Iterable[Path]) -> list[tuple[str, Path]]:
    """How to hide each path: ``("dir", p)`` an empty folder over it, ``("file", p)`` an empty file, then
    ``("keep", n)`` for each path the kernel needs inside a hidden folder (mounted back, read-only).

    Paths inside a folder hidden already, or inside what the kernel needs, are left out.

    Examples
    --------
    >>> masks([Path("/home"), Path("/home/ann/.ssh")], [Path("/home/ann/venv"), Path("/usr")])
    [('dir', PosixPath('/home')), ('keep', PosixPath('/home/ann/venv'))]
    """
    needed = list(needed)
    out: list[tuple[str, Path]] = []
    for path in sorted({Path(p) for p in hidden}, key=lambda p: (len(p.parts), str(p))):
        if path == Path("/") or any(kind == "dir" and _is_within(path, done) for kind, done in out):
            continue
        if path.is_symlink() or not path.exists() or any(_is_within(path, n) for n in needed):
            continue
        if path.is_dir():
            out.append(("dir", path))
            out += [("keep", n) for n in needed if _is_within(n, path)]
        else:
            out.append(("file", path))
    return out


def kernel_env(base: Mapping[str, str], *, home: str, extra: Mapping[str, str]) -> dict[str, str]:
    """The environment inside the sandbox: a few variables of the grader's, then ours."""
    env = {k: v for k, v in base.items() if k.startswith(_ENV_KEPT)}
    env.update({"HOME": home, "USER": "student", "LOGNAME": "student", "PYTHONDONTWRITEBYTECODE": "1"})
    env.update(extra)
    return env


def bwrap_args(work: Path, ipc: Path, hidden: Iterable[Path], env: Mapping[str, str]) -> list[str]:
    """The arguments of bwrap (given to it through ``--args FD``) for one kernel.

    ``work`` (the submission's private folder) becomes :data:`HOME`,
    ``ipc`` (the folder shared with the grader) :data:`IPC`; ``/tmp`` is a
    private tmpfs (what the kernel needs under it is mounted back).
    """
    # /tmp is private; /home and /run must be tmpfs for the home and the shared folder to be mounted there
    hide = masks([*hidden, Path("/tmp"), Path(HOME).parent, Path(IPC).parent], needed_paths())
    args = [
        *_BASE,
        *(["--cap-drop", "ALL"] if os.geteuid() == 0 else []),
        "--ro-bind",
        "/",
        "/",
        "--dev",
        "/dev",
        "--proc",
        "/proc",
    ]
    for kind, path in hide:
        if kind == "dir":
            args += (["--size", str(TMP_BYTES)] if path == Path("/tmp") else []) + ["--tmpfs", str(path)]
        elif kind == "file":
            args += ["--ro-bind", "/dev/null", str(path)]
        else:
            args += ["--ro-bind", str(path), str(path)]
    args += ["--bind", str(work), HOME, "--bind", str(ipc), IPC]
    # the hiding folders are empty and read-only; the private /tmp and the two binds stay writable
    args += [a for kind, path in hide if kind == "dir" and path != Path("/tmp") for a in ("--remount-ro", str(path))]
    args += ["--chdir", HOME, "--clearenv"]
    for key, value in sorted(env.items()):
        args += ["--setenv", key, value]
    return args
