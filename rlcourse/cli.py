"""The ``rlcourse`` command: ``rlcourse assign``, ``rlcourse grade`` and ``rlcourse gradescope``.

::

    rlcourse assign SOURCE_DIR --out DIR
    rlcourse grade SUBMISSION.ipynb... --source SOURCE_DIR --out DIR [--jobs N | --dask ADDRESS|local:N]
                   [--resume] [--sandbox auto|bwrap|none|required] [--assignment NAME]
                   [--timeout-cell S] [--timeout-total S] [--memory-limit MB]
    rlcourse grade --verify DIR [--digest SHA256]
    rlcourse gradescope SOURCE.ipynb --out autograder.zip

``assign`` first grades the source notebooks in ``SOURCE_DIR`` (their
solutions must score full marks on every public and hidden case, or it
refuses with exit status 2), then writes their student versions (solutions
stubbed, hidden tests removed, executed) into ``DIR``; a notebook there that has been edited since assign wrote it is
kept, and the new version is written beside it as ``<name>.new.ipynb``.
``grade`` grades submissions against the sources and writes
``DIR/<submission>/report.json``, ``results.json`` (Gradescope),
``graded.ipynb`` and ``DIR/gradebook.csv``, each kernel in a sandbox
(bubblewrap) unless ``--sandbox none``; ``--verify DIR`` says which reports
changed after grading; ``--dask`` grades on a Dask cluster
(:mod:`rlcourse.grading._cluster`), ``--resume`` keeps the reports of an
earlier run whose submission and source are unchanged.  See :mod:`rlcourse.grading`.

``gradescope`` writes a Gradescope autograder bundle
(:mod:`rlcourse.grading.gradescope`).  All three need the ``grade`` extra: ``pip install "rlcourse[grade]"``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rlcourse", description="Course companion tools: homework generation and grading."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser(
        "assign",
        help="generate the student notebooks from the source notebooks",
        description="Generate student notebooks (solutions stubbed, hidden tests removed, executed) "
        "from the source notebooks in SOURCE_DIR. Never overwrites a notebook that has "
        "been edited since it was generated: writes <name>.new.ipynb beside it instead.",
    )
    p.add_argument("source_dir", type=Path, metavar="SOURCE_DIR", help="folder of source notebooks (with solutions)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="folder for the student notebooks")
    p.add_argument("--timeout", type=int, default=600, metavar="S", help="per-cell timeout while executing (600)")
    p.add_argument(
        "--sandbox",
        choices=("auto", "bwrap", "none", "required"),
        default="auto",
        help="sandbox of the kernels that grade the solutions first (default: auto)",
    )

    z = sub.add_parser(
        "gradescope",
        help="write a Gradescope autograder (zip) for a source notebook",
        description="Write the bundle Gradescope's autograder expects: setup.sh (installs this "
        "rlcourse with its grade extra), run_autograder (grades the submitted notebook "
        "and writes results.json) and the source notebook. Its solutions are graded "
        "first and must score full marks.",
    )
    z.add_argument("source", type=Path, metavar="SOURCE.ipynb", help="the source notebook (with solutions)")
    z.add_argument("--out", type=Path, required=True, metavar="ZIP", help="the bundle to write (autograder.zip)")
    z.add_argument("--timeout-cell", type=float, default=60.0, metavar="S", help="seconds per cell (60)")
    z.add_argument(
        "--timeout-total",
        type=float,
        default=480.0,
        metavar="S",
        help="seconds per submission (480; keep it below the autograder timeout set on Gradescope)",
    )
    z.add_argument(
        "--memory-limit", type=int, default=2048, metavar="MB", help="address-space limit of the kernel in MiB (2048)"
    )

    g = sub.add_parser(
        "grade",
        help="grade submitted notebooks",
        description="Grade submitted notebooks in fresh kernels against the source notebooks' "
        "public and hidden tests. Writes DIR/<submission>/report.json, results.json "
        "(Gradescope), graded.ipynb and DIR/gradebook.csv. Submissions are never modified.",
    )
    g.add_argument("submissions", type=Path, nargs="*", metavar="SUBMISSION", help="submitted notebooks (.ipynb)")
    g.add_argument(
        "--source",
        type=Path,
        metavar="SOURCE_DIR",
        help="folder of the source notebooks (hidden tests are read from there)",
    )
    g.add_argument("--out", type=Path, metavar="DIR", help="folder for the reports")
    g.add_argument(
        "--sandbox",
        choices=("auto", "bwrap", "none", "required"),
        default="auto",
        help="run each kernel in a bubblewrap sandbox: auto (where bwrap works, else without, with a "
        "warning), bwrap or required (refuse without), none (default: auto)",
    )
    g.add_argument(
        "--assignment",
        metavar="NAME",
        help="grade only this assignment (a source notebook's name); refuse other notebooks",
    )
    g.add_argument(
        "--verify",
        type=Path,
        metavar="DIR",
        help="check an output folder: which reports changed after grading (no grading)",
    )
    g.add_argument("--digest", metavar="SHA256", help="with --verify: the gradebook's SHA-256 the grader printed")
    g.add_argument("--jobs", type=int, default=1, metavar="N", help="submissions graded in parallel (1)")
    g.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="grade on a Dask cluster: its scheduler's address (tcp://host:8786), or local:N for N "
        'worker processes here (needs "rlcourse[cluster]")',
    )
    g.add_argument(
        "--resume",
        action="store_true",
        help="keep the reports of submissions graded before whose file and source are unchanged; "
        "grade the others, and write the gradebook of all",
    )
    g.add_argument("--timeout-cell", type=float, default=60.0, metavar="S", help="seconds per cell (60)")
    g.add_argument("--timeout-total", type=float, default=600.0, metavar="S", help="seconds per submission (600)")
    g.add_argument(
        "--memory-limit", type=int, default=2048, metavar="MB", help="address-space limit of each kernel in MiB (2048)"
    )
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``rlcourse`` console script; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command == "grade" and args.verify is not None:
        from rlcourse.grading.report import verify

        problems = verify(args.verify, args.digest)
        for line in problems:
            print(f"changed: {line}")
        print(
            f"{args.verify}: {'nothing changed since grading' if not problems else f'{len(problems)} problem(s)'}"
            + ("" if args.digest or problems else " (the gradebook itself is checked with --digest)")
        )
        return 1 if problems else 0
    if args.command == "grade" and (not args.submissions or args.source is None or args.out is None):
        parser.error("grade needs SUBMISSION..., --source and --out (or --verify DIR)")
    try:
        import nbclient  # noqa: F401
        import nbformat  # noqa: F401
    except ImportError as err:
        print(
            f"rlcourse {args.command} needs nbformat, nbclient and ipykernel ({err.name} is missing): "
            'pip install "rlcourse[grade]"',
            file=sys.stderr,
        )
        return 2
    from rlcourse.grading._sandbox import SandboxUnavailable
    from rlcourse.grading.markers import MarkerError

    try:
        if args.command == "gradescope":
            from rlcourse.grading.gradescope import build

            build(
                args.source,
                args.out,
                timeout_cell=args.timeout_cell,
                timeout_total=args.timeout_total,
                memory_limit_mb=args.memory_limit,
            )
            return 0
        if args.command == "assign":
            from rlcourse.grading.assign import assign

            results = assign(args.source_dir, args.out, timeout=args.timeout, sandbox=args.sandbox)
            return 1 if any(r.status == "kept-edited" for r in results) else 0
        from rlcourse.grading.grade import GradeOptions, grade

        options = GradeOptions(
            timeout_cell=args.timeout_cell,
            timeout_total=args.timeout_total,
            memory_limit_mb=args.memory_limit,
            sandbox=args.sandbox,
            assignment=args.assignment,
        )
        reports = grade(
            args.submissions,
            args.source,
            args.out,
            jobs=args.jobs,
            dask=args.dask,
            resume=args.resume,
            options=options,
            progress=not args.no_progress,
        )
        print(f"reports in {args.out}; gradebook: {args.out / 'gradebook.csv'}")
        return 1 if any(r["status"] == "failed" for r in reports) else 0
    except (MarkerError, OSError, ValueError, RuntimeError, SandboxUnavailable) as err:
        print(f"rlcourse {args.command}: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if args.command != "grade":
            raise
        print(
            f"rlcourse grade: interrupted; the reports written so far are in {args.out} (the gradebook lists "
            "them): run the same command with --resume to grade the rest",
            file=sys.stderr,
        )
        return 130


if __name__ == "__main__":
    sys.exit(main())
