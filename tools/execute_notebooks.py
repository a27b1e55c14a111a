"""Execute notebooks in place so that their stored outputs are fresh and reproducible.

The chapters' outputs are committed and checked by nbval, so after editing a
chapter (or the package it imports) run::

    .venv/bin/python tools/execute_notebooks.py book/some_chapter.ipynb [...]
    make execute                      # every notebook under book/

Each notebook runs top to bottom in a fresh kernel of this environment, from
its own folder, with the nbclient stall fix installed; cell timing metadata
is not recorded, so re-running an unchanged notebook gives an identical file.
A notebook whose execution fails is left untouched on disk and the error
names the notebook and the cell.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from rlcourse.grading._kernel import install_nbclient_stall_fix, retry_kernel_start, stabilise_widget_ids  # noqa: E402
from rlcourse.grading.assign import merge_streams  # noqa: E402


def execute(path: Path, timeout: int) -> float:
    """Execute one notebook in place; return the wall time in seconds."""

    def run() -> nbformat.NotebookNode:
        nb = nbformat.read(path, as_version=4)
        client = NotebookClient(
            nb,
            timeout=timeout,
            kernel_name="python3",
            resources={"metadata": {"path": str(path.parent)}},
            record_timing=False,
            shutdown_kernel="immediate",
        )
        return client.execute()

    start = time.perf_counter()
    try:
        # A kernel that loses a port race dies before any cell ran: start again.
        nb = retry_kernel_start(run)()
    except CellExecutionError as exc:
        raise SystemExit(f"{path}: a cell failed; the notebook was not written.\n{exc}") from None
    elapsed = time.perf_counter() - start
    for cell in nb.cells:  # keep ids and metadata stable between runs
        cell.metadata.pop("execution", None)
        if "outputs" in cell:
            cell.outputs = merge_streams(cell.outputs)
    stabilise_widget_ids(nb)
    nbformat.write(nb, path)
    return elapsed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Execute notebooks in place.")
    parser.add_argument("notebooks", nargs="+", type=Path)
    parser.add_argument("--timeout", type=int, default=600, help="per-cell timeout in seconds")
    args = parser.parse_args(argv)
    install_nbclient_stall_fix()
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")  # as the Makefile: kernels inherit it
    for path in args.notebooks:
        if not path.is_file():
            raise SystemExit(f"{path}: no such notebook")
        print(f"{path}: executed in {execute(path, args.timeout):.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
