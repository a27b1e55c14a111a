"""Run a command with numpy's SIMD code paths switched off: do the stored outputs survive another CPU?

Students run ``make test`` on Intel, AMD and ARM laptops, and numpy picks its SIMD loops (and OpenBLAS its
kernels) for the CPU it runs on, so sums, products and some transcendental functions differ in their last
bits from one machine to the next.  A stored notebook output that shows such bits passes on the machine that
wrote it and fails elsewhere.  ``make portable`` finds those outputs on one machine: it runs the notebook
validation again with every SIMD target that numpy dispatches to at run time switched off
(``NPY_DISABLE_CPU_FEATURES``), so numpy runs its baseline loops, as on a CPU without them::

    python tools/portable.py -- pytest --nbval ... book exercises

It first checks, in a child process, that numpy really did switch them off (the names changed between numpy
versions: ``AVX2 FMA3 AVX512F ...`` before 2.4, ``X86_V3 X86_V4 ...`` after), and fails otherwise.

``--openblas-core NAME`` also puts OpenBLAS on another kernel family for the run (``Prescott``: generic x86-64
kernels without FMA), a check to make by hand once in a while (``make portable-blas``), not in CI.  It is
refused where the machine has set ``OPENBLAS_CORETYPE`` itself.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

PROBE = """
import json
from numpy._core import _multiarray_umath as m
print(json.dumps({"dispatch": list(m.__cpu_dispatch__), "baseline": list(m.__cpu_baseline__),
                  "on": [f for f, v in m.__cpu_features__.items() if v]}))
"""


def numpy_features(env: dict[str, str]) -> dict[str, list[str]]:
    """numpy's dispatch targets, baseline and the features it sees as available, under ``env``."""
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def portable_env(openblas_core: str | None) -> tuple[dict[str, str], list[str]]:
    """The environment of a run without numpy's SIMD dispatch, and the targets this CPU would have used."""
    env = dict(os.environ)
    found = numpy_features(env)
    dispatch = found["dispatch"]
    used = [f for f in dispatch if f in found["on"]]
    env["NPY_DISABLE_CPU_FEATURES"] = " ".join(dispatch)
    after = numpy_features(env)
    still_on = [f for f in dispatch if f in after["on"]]
    if still_on:
        raise SystemExit(
            f"portable: numpy did not switch off {still_on} (NPY_DISABLE_CPU_FEATURES={' '.join(dispatch)})"
        )
    if openblas_core:
        if "OPENBLAS_CORETYPE" in os.environ:
            raise SystemExit(
                f"portable: this machine sets OPENBLAS_CORETYPE={os.environ['OPENBLAS_CORETYPE']} itself; "
                "not overriding it"
            )
        env["OPENBLAS_CORETYPE"] = openblas_core
    return env, used


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--openblas-core", metavar="NAME", help="also run OpenBLAS on this kernel family (Prescott)")
    parser.add_argument("command", nargs=argparse.REMAINDER, help="the command to run, after --")
    args = parser.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        parser.error("give the command to run after --")
    env, used = portable_env(args.openblas_core)
    if used:
        print(f"portable: numpy's SIMD targets {' '.join(used)} switched off (numpy runs its baseline loops)")
    else:
        print("portable: this CPU has no SIMD target above numpy's baseline: the run below is a plain re-run")
    if args.openblas_core:
        print(f"portable: OpenBLAS on its {args.openblas_core} kernels")
    sys.stdout.flush()
    return subprocess.run(command, env=env).returncode


if __name__ == "__main__":
    sys.exit(main())
