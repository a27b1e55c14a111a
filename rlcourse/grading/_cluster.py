"""``rlcourse grade --dask``: grading on a Dask distributed cluster (the optional ``cluster`` extra).

``--dask tcp://host:8786`` sends each submission to a worker of a running
scheduler (``dask scheduler`` on one machine, ``dask worker tcp://host:8786
--nthreads 1 --nworkers N`` on each of the others, or ``dask-jobqueue`` on
SLURM: see ``exercises/README.md``); ``--dask local:N`` starts a
``LocalCluster`` of N worker processes on this machine (its scheduler
listens on 127.0.0.1 only).

What travels, and what stays:

* each task is :func:`rlcourse.grading.grade.grade_task` applied to a
  :class:`~rlcourse.grading.grade.Task` (the submission's bytes, its name,
  the options) and the :class:`~rlcourse.grading.grade.Sources` (the source
  notebooks' bytes, hidden tests included, sent once to every worker with
  ``Client.scatter``): a worker reads no shared folder, and grades in its own
  sandbox exactly as a local run does (the same function);
* the worker returns the report and the executed copy; the client (this
  process) writes every file, as each submission finishes;
* at most twice as many tasks as the cluster has threads are handed to the
  scheduler at a time, so that a class of thousands is not held in its
  memory at once, and a stopped run has little in flight.

A worker that dies while grading (killed, out of memory, its machine gone)
costs a retry on another worker: the scheduler runs the task again, up to
its ``distributed.scheduler.allowed-failures`` (3 by default) deaths, and
then the submission is reported as failed with the reason (Dask's
``KilledWorker``).  Every submission gets exactly one report.

Before grading, every worker is asked (``Client.run``) which rlcourse it
has: a worker without it, or with another version, is refused (nothing is
graded) with a message that names the worker and the version found.  A
worker that joins later and has another version is caught by the task
itself (:func:`~rlcourse.grading.grade.grade_task` compares the versions),
and its submission is graded again by ``--resume``.

Security: anyone who can reach a Dask scheduler can run code on its
workers.  Run it on a private network, or with Dask's TLS configuration.
"""

from __future__ import annotations

import importlib.util
import secrets
import socket
import time
from collections.abc import Callable
from contextlib import contextmanager
from typing import Any
from urllib.parse import urlsplit

__all__ = ["ClusterError", "grade_on", "need_dask", "parse"]

INSTALL = 'pip install "rlcourse[cluster]"'


class ClusterError(RuntimeError):
    """The cluster cannot grade: unreachable, no workers, or workers without the right rlcourse."""


def need_dask() -> None:
    """Import Dask distributed, or fail with the command that installs it."""
    try:
        import distributed  # noqa: F401
    except ImportError as err:
        raise ClusterError(
            f'--dask needs Dask distributed ({err.name} is missing): {INSTALL} (or pip install "dask[distributed]")'
        ) from None


def parse(spec: str) -> tuple[str, int | str]:
    """``("local", N)`` or ``("address", ADDRESS)`` for a ``--dask`` value; a clear error for a bad one.

    Examples
    --------
    >>> parse("local:4")
    ('local', 4)
    >>> parse("tcp://10.0.0.5:8786")
    ('address', 'tcp://10.0.0.5:8786')
    >>> parse("local:0")
    Traceback (most recent call last):
    ...
    ValueError: --dask local:N needs N >= 1 worker processes; got 'local:0'
    """
    spec = str(spec).strip()
    if spec.startswith("local:") or spec == "local":
        try:
            n = int(spec.partition(":")[2])
        except ValueError:
            n = 0
        if n < 1:
            raise ValueError(f"--dask local:N needs N >= 1 worker processes; got {spec!r}")
        need_dask()
        return "local", n
    parts = urlsplit(spec if "://" in spec else f"tcp://{spec}")
    if (
        parts.scheme not in ("tcp", "tls", "ws", "wss", "inproc", "ucx")
        or not parts.hostname
        and parts.scheme != "inproc"
    ):
        raise ValueError(f"--dask takes a scheduler's address (tcp://host:8786) or local:N; got {spec!r}")
    need_dask()
    return "address", spec if "://" in spec else f"tcp://{spec}"


def _reachable(address: str, timeout: float) -> None:
    """Fail at once, with a clear message, when nothing listens at a tcp:// address."""
    parts = urlsplit(address)
    if parts.scheme != "tcp":
        return
    try:
        port = parts.port or 8786
        with socket.create_connection((parts.hostname, port), timeout=min(timeout, 10.0)):
            pass
    except (OSError, ValueError) as err:
        raise ClusterError(
            f"cannot reach the Dask scheduler at {address} ({type(err).__name__}: {err}); is "
            "`dask scheduler` running there, and is its port open to this machine? "
            "Nothing was graded"
        ) from None


@contextmanager
def connect(spec: str, *, timeout: float, log: Callable[[str], None]):
    """A ``distributed.Client`` on the cluster of ``spec`` (a LocalCluster is started, and closed after)."""
    import logging

    from distributed import Client, LocalCluster

    kind, value = parse(spec)
    bokeh = importlib.util.find_spec("bokeh") is not None
    cluster = None
    try:
        if kind == "local":
            import dask

            # one submission per worker process at a time, none queued on a worker (a worker that dies
            # loses only the one it was grading)
            with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}):
                cluster = LocalCluster(
                    n_workers=int(value),
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address="127.0.0.1:8787" if bokeh else None,
                    silence_logs=logging.ERROR,
                )
            client = Client(cluster, timeout=timeout)
        else:
            _reachable(str(value), timeout)
            try:
                client = Client(str(value), timeout=timeout)
            except (OSError, TimeoutError) as err:
                raise ClusterError(
                    f"cannot connect to the Dask scheduler at {value} within {timeout:g} s "
                    f"({type(err).__name__}: {err}); nothing was graded"
                ) from None
        try:
            yield client
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


#: Run on every worker by :func:`check_workers`.  It is shipped as code (defined here from source, in no
#: importable module, so that cloudpickle sends it by value): a worker without rlcourse can still run it.
_PROBE = """
def rlcourse_probe():
    import importlib.util, platform, sys
    info = {"python": platform.python_version(), "host": platform.node()}
    try:
        import rlcourse
    except Exception as err:
        info["rlcourse"] = None
        info["error"] = f"{type(err).__name__}: {err}"
        return info
    info["rlcourse"] = rlcourse.__version__
    info["grade"] = all(importlib.util.find_spec(m) is not None for m in ("nbformat", "nbclient", "ipykernel"))
    from rlcourse.grading import _sandbox
    info["bwrap"] = _sandbox.bwrap_problem()
    return info
"""


def _probe() -> Callable[[], dict]:
    namespace: dict[str, Any] = {"__name__": "rlcourse_worker_probe"}
    exec(compile(_PROBE, "<rlcourse worker probe>", "exec"), namespace)
    return namespace["rlcourse_probe"]


def check_workers(client: Any, *, sandbox: str, timeout: float, log: Callable[[str], None]) -> int:
    """Refuse a cluster whose workers lack this rlcourse (or the grade extra, or a required sandbox).

    Returns the number of worker threads.  Waits up to ``timeout`` seconds
    for a first worker.
    """
    import rlcourse
    from rlcourse.grading._sandbox import SandboxUnavailable

    try:
        client.wait_for_workers(1, timeout=timeout)
    except (TimeoutError, OSError):
        raise ClusterError(
            f"the Dask scheduler has no workers (waited {timeout:g} s): start some with "
            "`dask worker SCHEDULER_ADDRESS --nthreads 1`; nothing was graded"
        ) from None
    found = client.run(_probe(), on_error="return")
    problems, no_sandbox = [], []
    for worker, info in sorted(found.items()):
        if isinstance(info, BaseException):
            problems.append(f"worker {worker}: the version check failed ({type(info).__name__}: {info})")
        elif info.get("rlcourse") is None:
            problems.append(
                f"worker {worker} ({info.get('host')}): rlcourse is not installed or cannot be "
                f"imported ({info.get('error')}); install rlcourse=={rlcourse.__version__} there"
            )
        elif info["rlcourse"] != rlcourse.__version__:
            problems.append(
                f"worker {worker} ({info.get('host')}): rlcourse {info['rlcourse']} found, this "
                f"grader has {rlcourse.__version__}; install rlcourse=={rlcourse.__version__} there"
            )
        elif not info.get("grade"):
            problems.append(
                f"worker {worker} ({info.get('host')}): the grade extra is missing "
                '(nbformat, nbclient, ipykernel): pip install "rlcourse[grade]" there'
            )
        elif info.get("bwrap"):
            no_sandbox.append(f"{worker}: {info['bwrap']}")
    if problems:
        raise ClusterError("refused: " + "; ".join(problems) + "; nothing was graded")
    if no_sandbox and sandbox in ("bwrap", "required"):
        raise SandboxUnavailable(
            f"--sandbox {sandbox}: no sandbox on worker(s) " + "; ".join(no_sandbox) + "; nothing was graded"
        )
    if no_sandbox and sandbox == "auto":
        log(
            f"WARNING: {len(no_sandbox)} worker(s) grade WITHOUT a sandbox ({'; '.join(no_sandbox[:3])}): their "
            'submissions run with the worker\'s rights; their reports say "sandbox": "none".'
        )
    return sum(client.nthreads().values())


def _dashboard(client: Any, local: bool, log: Callable[[str], None]) -> None:
    """Say where the dashboard is, or in one line why there is none."""
    if local:
        if importlib.util.find_spec("bokeh") is None:
            log("Dask dashboard: none (it needs bokeh, which is not installed: pip install bokeh)")
            return
    else:
        try:
            has_bokeh = client.run_on_scheduler(
                eval, "__import__('importlib.util').util.find_spec('bokeh') is not None"
            )
        except Exception:  # a scheduler that refuses to run code: say where it should be
            has_bokeh = True
        if not has_bokeh:
            log("Dask dashboard: none (the scheduler's machine has no bokeh: pip install bokeh there)")
            return
    log(f"Dask dashboard: {client.dashboard_link}")


def grade_on(
    spec: str,
    todo: list[int],
    task: Callable[[int], Any],
    sources: Any,
    book: Any,
    *,
    options: Any,
    log: Callable[[str], None],
    timeout: float,
    start: Callable[[], None],
) -> None:
    """Grade the submissions ``todo`` on the cluster of ``spec``; ``book.add(i, graded)`` as each finishes.

    ``task(i)`` makes the task of submission ``i``; ``start()`` is called
    once the cluster has been checked, before anything is written.
    """
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    from rlcourse.grading.grade import _failed, grade_task

    kind, _ = parse(spec)
    with connect(spec, timeout=timeout, log=log) as client:
        threads = check_workers(client, sandbox=options.sandbox, timeout=timeout, log=log)
        _dashboard(client, kind == "local", log)
        start()
        shared = client.scatter(sources, broadcast=True, hash=False)
        run = secrets.token_hex(4)
        waiting = list(reversed(todo))
        futures: dict[Any, int] = {}
        finished = as_completed()

        def hand_out() -> None:
            while waiting and len(futures) < 2 * max(threads, 1):
                i = waiting.pop()
                future = client.submit(grade_task, task(i), shared, key=f"rlcourse-grade-{run}-{i}", pure=False)
                futures[future] = i
                finished.add(future)

        hand_out()
        book.running = min(threads, len(futures))
        book.show()
        last = time.monotonic()
        for future in finished:
            i = futures.pop(future)
            try:
                graded = future.result()
            except KilledWorker as err:
                graded = _lost(
                    task,
                    i,
                    f"the Dask workers grading it died {err.allowed_failures + 1} times "
                    f"(the last: {err.last_worker.address}): not graded",
                    _failed,
                )
            except Exception as err:  # a worker that could not even unpickle the task, say
                graded = _lost(task, i, f"the Dask task failed: {type(err).__name__}: {err}", _failed)
            future.release()
            if time.monotonic() - last > 5.0:  # workers come and go
                threads, last = sum(client.nthreads().values()), time.monotonic()
            hand_out()
            book.running = min(threads, len(futures))
            book.add(i, graded)


def _lost(task: Callable[[int], Any], i: int, message: str, failed: Callable) -> Any:
    t = task(i)
    return failed({"submission": t.name, "file": t.file, "sandbox": t.options.sandbox}, message, final=False)
