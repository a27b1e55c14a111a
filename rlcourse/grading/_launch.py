"""Start a graded kernel: resource limits, the audit hook and the harness, then IPython.

Run by the grader as a script (never imported), with the Python that runs
the grader, in place of ``python -m ipykernel_launcher``::

    python .../rlcourse/grading/_launch.py CONFIG_JSON -f CONNECTION_FILE ...

``CONFIG_JSON`` holds the limits (``RLIMIT_AS``, ``RLIMIT_FSIZE``,
``RLIMIT_CPU``, ``RLIMIT_NPROC``; no core files), the number of the file
descriptor of the grader's channel (a pipe the grader reads; see
:mod:`rlcourse.grading._audit`) and what the audit hook needs to know.
Before IPython or any student code runs, this script sets the limits, loads
private copies of ``_cases.py``, ``_harness.py`` and ``_audit.py`` (from
the files beside it, not as the package's modules, so that a submission
that monkeypatches ``rlcourse.grading`` does not change them), installs the
audit hook, and then starts ipykernel as ``ipykernel_launcher`` would.
"""

import importlib.util
import json
import os
import resource
import signal
import sys


def _load(name, path, **namespace):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    module.__dict__.update(namespace)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def _limit(which, value):
    if value is None:
        return
    soft, hard = (value, value) if not isinstance(value, (list, tuple)) else value
    try:
        resource.setrlimit(which, (int(soft), int(hard)))
    except (ValueError, OSError) as err:  # a limit above the current hard limit
        sys.stderr.write(f"rlcourse kernel: could not set resource limit {which}: {err}\n")


def main():
    config = json.loads(sys.argv.pop(1))
    here = os.path.dirname(os.path.abspath(__file__))
    if sys.path and os.path.abspath(sys.path[0] or ".") == here:
        del sys.path[0]  # this folder is not a place to import modules from; IPython adds the working dir
    sys.dont_write_bytecode = True
    limits = config.get("limits", {})
    _limit(resource.RLIMIT_AS, limits.get("as"))
    _limit(resource.RLIMIT_FSIZE, limits.get("fsize"))
    _limit(resource.RLIMIT_CPU, limits.get("cpu"))
    _limit(resource.RLIMIT_NPROC, limits.get("nproc"))
    _limit(resource.RLIMIT_CORE, 0)
    # The grader starts the kernel with SIGINT ignored (so that the sandbox around it survives an
    # interrupt); the kernel itself takes SIGINT as KeyboardInterrupt, as any Python does.
    signal.signal(signal.SIGINT, signal.default_int_handler)

    channel = int(config["channel"])
    moved = os.dup2(channel, 1000 + channel) if channel < 1000 else channel
    if moved != channel:
        os.close(channel)
    os.set_inheritable(moved, False)  # children started with exec do not get it; forked ones do

    cases = _load("_rlcourse_grader_cases", os.path.join(here, "_cases.py"))
    harness = _load("_rlcourse_grader_harness", os.path.join(here, "_harness.py"), _cases=cases)
    audit = _load("_rlcourse_grader_audit", os.path.join(here, "_audit.py"))
    audit.install(moved, config["audit"], harness)
    del sys.modules["_rlcourse_grader_harness"], sys.modules["_rlcourse_grader_audit"]

    # No debugger in a graded kernel: debugpy would listen on a TCP port inside the submission's
    # process, and importing it is 0.7 s of the kernel's 2 s start (ipykernel runs without it when
    # the import fails, and its kernel_info then leaves "debugger" out of supported_features).
    sys.modules["debugpy"] = None

    from ipykernel import kernelapp

    kernelapp.launch_new_instance()


if __name__ == "__main__":
    main()
