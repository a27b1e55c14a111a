"""Two fixes for running notebooks reliably: kernel-start retries and the nbclient stall (and stable widget ids).

Everything that executes notebooks in this project (nbval in ``make test``
through ``pytest -p rlcourse.grading._kernel``, the book build through
myst-nb/nbclient and ``tools/book_ext.py``, ``tools/execute_notebooks.py``,
``rlcourse assign`` and the homework grader) goes through the helpers
here; they live with the grader, apart from the modules that chapters and
students import (``import rlcourse`` does not import jupyter_client).  Neither problem is ours, but both make runs flaky, and a
flaky test is not accepted in this project.

1. **Port clash on parallel kernel starts.**  jupyter_client picks free TCP
   ports by binding to port 0 and releasing them; two kernels started at the
   same moment (pytest-xdist workers, a grader with ``--jobs``) can be handed
   the same port, and one dies with "Kernel died before replying to
   kernel_info" (seen in 2 of 300 parallel starts).  :func:`retry_kernel_start`
   retries the start a few times.

2. **nbclient stalls for a whole cell timeout with Output widgets.**  While
   nbclient waits for ``execute_reply`` on the shell channel, it mimics the
   Output widget by sending ``comm_msg`` updates on that same socket.
   ``jupyter_client.Session.send`` writes through a *blocking shadow* of the
   asyncio socket; that consumes the socket's edge-triggered wake-up, and if
   the reply arrived during the send, the pending asyncio receive is not woken
   until its timeout fires.  :func:`install_nbclient_stall_fix` makes every
   send on ``AsyncZMQSocketChannel`` ask pyzmq to re-check the pending events
   (``zmq.asyncio.Socket._schedule_remaining_events``), which wakes the
   waiting receive.  It touches private pyzmq API, so it checks that the
   method exists and the versions are the ones it was verified with.

Not a fix but a saving: the kernels nbval starts, like the grader's
(``_launch.py``), run without debugpy (:func:`without_debugger`).
"""

from __future__ import annotations

import functools
import logging
import time
import warnings
from collections.abc import Callable
from typing import Any, TypeVar

logger = logging.getLogger(__name__)

T = TypeVar("T")

#: pyzmq / jupyter_client major versions the stall fix was checked with.
VERIFIED_PYZMQ_MAJOR = (26, 27)
VERIFIED_JUPYTER_CLIENT_MAJOR = (8,)

KERNEL_START_ATTEMPTS = 4


def retry_kernel_start(start: Callable[..., T], attempts: int = KERNEL_START_ATTEMPTS) -> Callable[..., T]:
    """Wrap a kernel-starting function so that a failed start is retried.

    Parameters
    ----------
    start
        A callable that starts a kernel and raises ``RuntimeError`` (what
        ``wait_for_ready`` raises when the kernel dies) on failure.
    attempts
        How many times to try before giving up with the last error.

    Examples
    --------
    >>> calls = []
    >>> def flaky():
    ...     calls.append(1)
    ...     if len(calls) < 2:
    ...         raise RuntimeError("Kernel died before replying to kernel_info")
    ...     return "kernel"
    >>> retry_kernel_start(flaky)()
    'kernel'
    >>> len(calls)
    2
    """
    if attempts < 1:
        raise ValueError(f"attempts must be >= 1, got {attempts}")

    @functools.wraps(start)
    def wrapper(*args: Any, **kwargs: Any) -> T:
        for attempt in range(1, attempts + 1):
            try:
                return start(*args, **kwargs)
            except RuntimeError as exc:
                if attempt == attempts:
                    raise
                logger.warning("kernel start failed (%s); retry %d of %d", exc, attempt, attempts - 1)
                time.sleep(0.2 * attempt)
        raise AssertionError("unreachable")

    wrapper.__rlcourse_retry__ = True  # type: ignore[attr-defined]
    return wrapper


def _major(version: str) -> int:
    return int(version.split(".", 1)[0])


def install_nbclient_stall_fix() -> bool:
    """Patch ``AsyncZMQSocketChannel.send`` so a send cannot swallow a wake-up.

    Idempotent.  Returns True when the patch is (now) installed.  Warns and
    returns False, leaving everything untouched, when the pyzmq or
    jupyter_client in use is not a version the fix was checked with or the
    private method it relies on is gone; the cure then is to re-verify and
    update :data:`VERIFIED_PYZMQ_MAJOR` / :data:`VERIFIED_JUPYTER_CLIENT_MAJOR`.
    """
    import jupyter_client
    import zmq
    import zmq.asyncio
    from jupyter_client.channels import AsyncZMQSocketChannel

    if getattr(AsyncZMQSocketChannel.send, "__rlcourse_fix__", False):
        return True
    problems = []
    if _major(zmq.__version__) not in VERIFIED_PYZMQ_MAJOR:
        problems.append(f"pyzmq {zmq.__version__} (verified: {VERIFIED_PYZMQ_MAJOR})")
    if _major(jupyter_client.__version__) not in VERIFIED_JUPYTER_CLIENT_MAJOR:
        problems.append(f"jupyter_client {jupyter_client.__version__} (verified: {VERIFIED_JUPYTER_CLIENT_MAJOR})")
    if not hasattr(zmq.asyncio.Socket, "_schedule_remaining_events"):
        problems.append("zmq.asyncio.Socket._schedule_remaining_events is gone")
    if problems:
        warnings.warn(
            "rlcourse: not installing the nbclient stall fix: " + "; ".join(problems),
            RuntimeWarning,
            stacklevel=2,
        )
        return False

    original = AsyncZMQSocketChannel.send

    @functools.wraps(original)
    def send(self: AsyncZMQSocketChannel, msg: dict[str, Any]) -> None:
        original(self, msg)
        # The blocking send above may have consumed the edge-triggered event
        # that a pending recv was waiting for: re-check and wake it.
        self.socket._schedule_remaining_events()

    send.__rlcourse_fix__ = True  # type: ignore[attr-defined]
    AsyncZMQSocketChannel.send = send  # type: ignore[method-assign]
    return True


# -- pytest plugin ---------------------------------------------------------
# Loaded with ``pytest -p rlcourse.grading._kernel`` for nbval runs (see the Makefile).


#: What ``python -m ipykernel_launcher`` does, except that debugpy cannot be imported: ipykernel then
#: starts without its debugger, which nothing here uses, and importing debugpy is 0.7 s of CPU out of
#: the 2 s a kernel takes to start (every notebook nbval checks starts one).
LAUNCH_WITHOUT_DEBUGGER = (
    "import sys; del sys.path[0]; sys.modules['debugpy'] = None; "
    "from ipykernel import kernelapp; kernelapp.launch_new_instance()"
)


def without_debugger(argv: list[str]) -> list[str]:
    """A kernel command with ``-m ipykernel_launcher`` replaced by :data:`LAUNCH_WITHOUT_DEBUGGER`.

    Any other command is returned unchanged.

    Examples
    --------
    >>> without_debugger(["python", "-m", "ipykernel_launcher", "-f", "{connection_file}"])[1]
    '-c'
    >>> without_debugger(["julia", "kernel.jl", "{connection_file}"])
    ['julia', 'kernel.jl', '{connection_file}']
    """
    for i in range(len(argv) - 1):
        if argv[i : i + 2] == ["-m", "ipykernel_launcher"]:
            return [*argv[:i], "-c", LAUNCH_WITHOUT_DEBUGGER, *argv[i + 2 :]]
    return list(argv)


def pytest_configure(config: Any) -> None:  # pragma: no cover - exercised by make test
    """Make nbval retry a kernel start that lost a port race, and start its kernels without debugpy."""
    try:
        import nbval.kernel
    except ImportError:
        return
    if not getattr(nbval.kernel.start_new_kernel, "__rlcourse_retry__", False):
        nbval.kernel.start_new_kernel = retry_kernel_start(nbval.kernel.start_new_kernel)
    manager = nbval.kernel.NbvalKernelspecManager
    if not getattr(manager.get_kernel_spec, "__rlcourse_fix__", False):
        original = manager.get_kernel_spec

        @functools.wraps(original)
        def get_kernel_spec(self: Any, kernel_name: str) -> Any:
            spec = original(self, kernel_name)
            spec.argv = without_debugger(spec.argv)
            return spec

        get_kernel_spec.__rlcourse_fix__ = True  # type: ignore[attr-defined]
        manager.get_kernel_spec = get_kernel_spec


def stabilise_widget_ids(nb: Any) -> Any:
    """Replace the random widget model ids of an executed notebook by stable ones.

    ipywidgets gives every model a random UUID, so executing the same notebook
    twice gives different files.  This renames the ids to a counter written
    as 32 hex digits, in a canonical order (the views as the cells show them,
    each followed by the models it references), everywhere they occur (the
    saved widget state in the notebook metadata, and the widget views in cell
    outputs), making executed notebooks byte-for-byte reproducible.  Works in
    place on an ``nbformat`` notebook and returns it.
    """
    import json
    import re

    import nbformat

    state = nb.metadata.get("widgets", {}).get("application/vnd.jupyter.widget-state+json", {})
    ids = set(state.get("state", {}))
    if not ids:
        return nb
    # A canonical order: the views in the order the cells show them, each
    # followed depth-first by the models it references; then any leftovers.
    order: dict[str, str] = {}

    def visit(model_id: str) -> None:
        if model_id in order or model_id not in ids:
            return
        order[model_id] = f"{len(order):032x}"
        refs = re.findall(r"IPY_MODEL_([0-9a-f]{32})", json.dumps(state["state"][model_id], sort_keys=False))
        for ref in refs:
            visit(ref)

    for cell in nb.cells:
        for output in cell.get("outputs", []):
            view = output.get("data", {}).get("application/vnd.jupyter.widget-view+json")
            if view:
                visit(view["model_id"])
    # Models no view references (e.g. jslink's links) are ordered by their content, with the ids
    # they reference written as the stable names already given (links that differ only in which
    # sliders they join are told apart by those), one at a time, since each visit names more.
    leftovers = ids - set(order)
    contents = {m: json.dumps(state["state"][m], sort_keys=True) for m in leftovers}

    def key(model_id: str) -> str:
        return re.sub(r"[0-9a-f]{32}", lambda m: order.get(m.group(0), ""), contents[model_id])

    while leftovers:
        visit(min(leftovers, key=key))
        leftovers -= set(order)
    text = re.sub(r"[0-9a-f]{32}", lambda m: order.get(m.group(0), m.group(0)), nbformat.writes(nb))
    fresh = nbformat.reads(text, as_version=4)
    nb.clear()
    nb.update(fresh)
    return nb
