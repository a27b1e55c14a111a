"""The notebook-execution helpers in rlcourse.grading._kernel, and what importing the package pulls in."""

from __future__ import annotations

import asyncio
import copy
import subprocess
import sys
import time
from queue import Empty

import nbformat
import numpy as np
import pytest

from rlcourse.grading import _kernel


def test_retry_gives_up_after_the_last_attempt() -> None:
    calls = []

    def always_dies() -> None:
        calls.append(1)
        raise RuntimeError("Kernel died before replying to kernel_info")

    with pytest.raises(RuntimeError, match="kernel_info"):
        _kernel.retry_kernel_start(always_dies, attempts=3)()
    assert len(calls) == 3


def test_retry_does_not_swallow_other_errors() -> None:
    def broken() -> None:
        raise ValueError("not a kernel start problem")

    with pytest.raises(ValueError):
        _kernel.retry_kernel_start(broken)()


def test_retry_rejects_zero_attempts() -> None:
    with pytest.raises(ValueError, match="attempts"):
        _kernel.retry_kernel_start(lambda: None, attempts=0)


def test_stall_fix_wakes_pending_receives_after_each_send(monkeypatch: pytest.MonkeyPatch) -> None:
    from jupyter_client.channels import AsyncZMQSocketChannel

    monkeypatch.setattr(AsyncZMQSocketChannel, "send", AsyncZMQSocketChannel.send)  # restored after
    assert _kernel.install_nbclient_stall_fix()
    assert _kernel.install_nbclient_stall_fix()  # idempotent

    events = []

    class FakeSocket:
        def _schedule_remaining_events(self) -> None:
            events.append("rechecked")

    class FakeSession:
        def send(self, socket: object, msg: dict) -> None:
            events.append("sent")

    channel = AsyncZMQSocketChannel.__new__(AsyncZMQSocketChannel)
    channel.socket = FakeSocket()
    channel.session = FakeSession()
    channel.send({"header": {}})
    assert events == ["sent", "rechecked"]


def _forced_lost_wakeups(fixed: bool, trials: int, timeout: float) -> int:
    """How many of ``trials`` receives stall for the whole ``timeout`` when a send races the reply.

    The race of the module docstring, made to happen every time: a receive
    (``get_msg``, as nbclient waits for ``execute_reply``) is pending on an
    asyncio DEALER socket; the peer's reply arrives while the event loop is
    not running; then the channel sends on the same socket (as nbclient
    sends ``comm_msg`` for Output widgets), more than libzmq's command
    throttle (about 1 ms) after the last command it processed, so that the
    blocking send processes the socket's commands and drains its wake-up.
    """
    import zmq
    import zmq.asyncio
    from jupyter_client.channels import AsyncZMQSocketChannel
    from jupyter_client.session import Session

    send = AsyncZMQSocketChannel.send
    send = getattr(send, "__wrapped__", send)  # the unpatched send, whether or not the fix is installed

    async def run() -> int:
        ctx = zmq.asyncio.Context()
        ours = ctx.socket(zmq.DEALER)
        kernel = zmq.Context.shadow(ctx.underlying).socket(zmq.ROUTER)
        try:
            kernel.bind("inproc://rlcourse-stall")
            ours.connect("inproc://rlcourse-stall")
            session = Session(key=b"test")
            channel = AsyncZMQSocketChannel(ours, session)
            session.send(zmq.Socket.shadow(ours.underlying), "kernel_info_request", {})
            identity = kernel.recv_multipart()[0]
            stalls = 0
            for i in range(trials):
                waiting = asyncio.ensure_future(channel.get_msg(timeout=timeout))
                for _ in range(3):
                    await asyncio.sleep(0)  # the receive is pending and the loop watches the socket
                session.send(kernel, "execute_reply", {"i": i}, ident=[identity])
                time.sleep(0.005)  # no await: the loop does not see the reply arrive
                send(channel, session.msg("comm_msg", {}))
                if fixed:
                    ours._schedule_remaining_events()  # what install_nbclient_stall_fix adds after each send
                start = time.perf_counter()
                try:
                    reply = await waiting
                    assert reply["content"] == {"i": i}
                except Empty:
                    pass
                stalls += time.perf_counter() - start > 0.8 * timeout
                kernel.recv_multipart()  # the comm_msg
            return stalls
        finally:
            ours.close(0)
            kernel.close(0)

    return asyncio.run(run())


def test_the_lost_wakeup_is_real_and_the_fix_removes_it() -> None:
    """Without the fix every forced race stalls for the whole timeout; with it, none does.

    The day jupyter_client or pyzmq fix the lost wake-up themselves, the
    first count drops to zero and this test is skipped with a message
    saying so (the fix is then harmless but can go).
    """
    trials, timeout = 4, 0.3
    assert _forced_lost_wakeups(fixed=True, trials=trials, timeout=timeout) == 0
    stalls = _forced_lost_wakeups(fixed=False, trials=trials, timeout=timeout)
    if stalls == 0:
        import jupyter_client
        import zmq

        pytest.skip(
            f"no lost wake-up in {trials} forced races without the fix: jupyter_client "
            f"{jupyter_client.__version__} / pyzmq {zmq.__version__} may have fixed it upstream; "
            "check, and remove rlcourse.grading._kernel.install_nbclient_stall_fix"
        )
    assert stalls == trials


def test_the_fix_refuses_unverified_versions(monkeypatch: pytest.MonkeyPatch) -> None:
    import zmq
    from jupyter_client.channels import AsyncZMQSocketChannel

    monkeypatch.setattr(
        AsyncZMQSocketChannel, "send", getattr(AsyncZMQSocketChannel.send, "__wrapped__", AsyncZMQSocketChannel.send)
    )
    monkeypatch.setattr(zmq, "__version__", "99.0.0")
    with pytest.warns(RuntimeWarning, match=r"pyzmq 99\.0\.0 \(verified"):
        assert not _kernel.install_nbclient_stall_fix()
    assert not getattr(AsyncZMQSocketChannel.send, "__rlcourse_fix__", False)


def test_importing_the_package_and_its_chapters_modules_imports_no_grading_and_no_jupyter() -> None:
    code = (
        "import sys, rlcourse; import rlcourse.dp, rlcourse.control, rlcourse.envs; "
        "print(sorted(m for m in sys.modules if m.startswith(('rlcourse.grading', 'jupyter_client', 'zmq', "
        "'nbclient', 'nbformat'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_no_import_cycle_between_the_harness_and_the_question_bank() -> None:
    """The harness imports only the numpy-only case module of the package; the bank imports both."""
    import ast
    from pathlib import Path

    import rlcourse.grading

    folder = Path(rlcourse.grading.__file__).parent

    def imported(name: str) -> set[str]:
        tree = ast.parse((folder / f"{name}.py").read_text(encoding="utf-8"))
        found = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("rlcourse"):
                found.update(
                    f"{node.module}.{a.name}" if node.module == "rlcourse.grading" else node.module for a in node.names
                )
            elif isinstance(node, ast.Import):
                found.update(a.name for a in node.names if a.name.startswith("rlcourse"))
        return found

    assert imported("_harness") == {"rlcourse.grading._cases"}
    cases = imported("_cases")
    assert all(not m.startswith("rlcourse.grading") for m in cases), cases  # lazily: examples, envs, ...
    assert {"rlcourse.grading._harness", "rlcourse.grading._cases"} <= imported("questions")


def _widget_notebook(model_ids: list[str]) -> nbformat.NotebookNode:
    """A notebook whose one output shows model_ids[0], which references the rest."""
    root, *children = model_ids
    state = {
        root: {"model_name": "TabModel", "state": {"children": [f"IPY_MODEL_{c}" for c in children]}},
        **{c: {"model_name": "HTMLModel", "state": {"value": c[:4]}} for c in children},
    }
    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("t")
    cell.outputs = [
        nbformat.v4.new_output(
            "display_data",
            data={
                "application/vnd.jupyter.widget-view+json": {"model_id": root, "version_major": 2, "version_minor": 0}
            },
        )
    ]
    nb.cells = [cell]
    nb.metadata["widgets"] = {
        "application/vnd.jupyter.widget-state+json": {"state": state, "version_major": 2, "version_minor": 0}
    }
    return nb


def test_widget_ids_become_stable() -> None:
    ids_a = ["f" * 32, "1" * 32, "a" * 32]
    ids_b = ["0" * 31 + "9", "e" * 32, "b" * 32]
    a = _kernel.stabilise_widget_ids(_widget_notebook(ids_a))
    b = _kernel.stabilise_widget_ids(_widget_notebook(ids_b))
    view = a.cells[0].outputs[0].data["application/vnd.jupyter.widget-view+json"]["model_id"]
    assert view == "0" * 32
    state = a.metadata.widgets["application/vnd.jupyter.widget-state+json"]["state"]
    assert state[view]["state"]["children"] == [f"IPY_MODEL_{1:032x}", f"IPY_MODEL_{2:032x}"]
    # Same structure, different random ids -> the same stable ids.
    assert set(state) == set(b.metadata.widgets["application/vnd.jupyter.widget-state+json"]["state"])


def test_notebook_without_widgets_is_unchanged() -> None:
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1")])
    before = copy.deepcopy(nb)
    assert _kernel.stabilise_widget_ids(nb) == before


def _linked_sliders_notebook(ids: list[str], link_ids: list[str], rng: np.random.Generator) -> nbformat.NotebookNode:
    """Three shown sliders and three unshown links (jslink), slider k to slider (k + 1) % 3; the state in a random order."""
    state = {i: {"model_name": "IntSliderModel", "state": {"value": 0}} for i in ids}
    for k, link in enumerate(link_ids):
        state[link] = {
            "model_name": "LinkModel",
            "state": {"source": [f"IPY_MODEL_{ids[k]}", "value"], "target": [f"IPY_MODEL_{ids[(k + 1) % 3]}", "value"]},
        }
    order = rng.permutation(len(state))
    items = list(state.items())
    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("s", id="sliders")
    cell.outputs = [
        nbformat.v4.new_output(
            "display_data",
            data={"application/vnd.jupyter.widget-view+json": {"model_id": i, "version_major": 2, "version_minor": 0}},
        )
        for i in ids
    ]
    nb.cells = [cell]
    nb.metadata["widgets"] = {
        "application/vnd.jupyter.widget-state+json": {
            "state": dict(items[j] for j in order),
            "version_major": 2,
            "version_minor": 0,
        }
    }
    return nb


def test_unshown_models_alike_but_for_their_references_get_the_same_ids_every_time() -> None:
    # Links differ only in which sliders they join; whatever their random ids and their order in the
    # saved state, each gets the same stable id (a set's order used to decide, so re-executing a
    # notebook with jslinks changed its file).
    rng = np.random.default_rng(0)
    texts = set()
    for _ in range(6):
        hexes = [f"{x:032x}" for x in rng.choice(2**60, size=6, replace=False)]
        nb = _kernel.stabilise_widget_ids(_linked_sliders_notebook(hexes[:3], hexes[3:], rng))
        texts.add(nbformat.writes(nb))
    assert len(texts) == 1
    state = nbformat.reads(texts.pop(), as_version=4).metadata.widgets["application/vnd.jupyter.widget-state+json"][
        "state"
    ]
    links = {k: v["state"] for k, v in state.items() if v["model_name"] == "LinkModel"}
    assert sorted(links) == [f"{k:032x}" for k in (3, 4, 5)]
    assert links[f"{3:032x}"]["source"][0] == f"IPY_MODEL_{0:032x}"  # the link from the first slider comes first


AUDITED = r"""
import importlib, importlib.util, json, os, socket, sys
spec = importlib.util.spec_from_file_location("audit", sys.argv[1])
audit = importlib.util.module_from_spec(spec)
spec.loader.exec_module(audit)
read, write = os.pipe()
work = os.getcwd()
reference = importlib.util.find_spec("rlcourse.td").origin
audit.install(write, {"work": work, "deny": [[sys.argv[2], "the instructor's source folder"]], "read": [],
                      "reference_files": {os.path.realpath(reference): "rlcourse.td"}}, harness=None)
open(os.path.join(sys.argv[2], "x"), "w").write("before the first cell: not recorded")
sys.audit("rlcourse.grader.begin")
open("mine.txt", "w").write("in the working directory: fine")
open(os.__file__).read()  # the standard library: fine
open(os.path.join(sys.argv[2], "hw2_mdp.ipynb")).read()
try:
    open("/proc/1/cmdline").read()
except OSError:
    pass
os.listdir("/proc")
importlib.import_module("rlcourse.td")
exec(compile("import rlcourse.dp as d", "<string>", "exec"))
import subprocess
subprocess.run([sys.executable, "-c", "pass"])
s = socket.socket()
try:
    s.connect(("127.0.0.1", 9))
except OSError:
    pass
import threading
threading.Thread(target=lambda: None).start()
import _thread
_thread.start_new_thread(lambda: None, ())
import gc
gc.get_objects()
import ctypes
ctypes.CDLL(None)
os.close(write)
print(os.read(read, 1 << 20).decode())
"""


def test_the_audit_hook_flags_what_graded_code_has_no_reason_to_do(tmp_path) -> None:
    from pathlib import Path

    import rlcourse.grading

    source = tmp_path / "source"
    source.mkdir()
    (source / "hw2_mdp.ipynb").write_text("{}")
    work = tmp_path / "work"
    work.mkdir()
    hook = Path(rlcourse.grading.__file__).with_name("_audit.py")
    done = subprocess.run(
        [sys.executable, "-c", AUDITED, str(hook), str(source)], cwd=work, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    import json

    records = [json.loads(line) for line in done.stdout.splitlines() if line.strip()]
    assert records[0]["t"] == "begin"
    found = {(r["kind"], r["text"].split(" (")[0]) for r in records[1:]}
    texts = "\n".join(r["text"] for r in records[1:])
    assert ("file", f"reads {source / 'hw2_mdp.ipynb'}") in found
    assert "(the instructor's source folder)" in texts and "before the first cell" not in texts
    assert ("proc", "reads /proc/1/cmdline") in found and ("proc", "lists /proc") in found
    assert "loads rlcourse.td, which holds a question's reference (importlib.import_module)" in texts
    assert "compiles code built at run time that uses rlcourse" in texts
    assert "starts a process (subprocess.Popen" in texts
    assert "connect ('127.0.0.1', 9)" in texts
    assert "starts a thread (threading.Thread)" in texts
    assert "starts a thread outside the threading module (_thread.start_new_thread(<lambda>))" in texts
    assert "searches the interpreter's objects (gc.get_objects)" in texts
    assert "loads a C library with ctypes" in texts
    assert "mine.txt" not in texts and os_module_file() not in texts  # the working directory and the stdlib


def os_module_file() -> str:
    import os

    return os.__file__


def test_nbval_kernels_start_without_a_debugger(monkeypatch) -> None:
    import nbval.kernel

    opened: list = []  # nbval opens os.devnull for the kernel's stderr and never closes it: closed below

    def open_and_keep(*args, **kwargs):
        opened.append(open(*args, **kwargs))
        return opened[-1]

    monkeypatch.setattr(nbval.kernel, "open", open_and_keep, raising=False)
    _kernel.pytest_configure(None)  # what `pytest -p rlcourse.grading._kernel` does
    spec = nbval.kernel.NbvalKernelspecManager().get_kernel_spec(nbval.kernel.CURRENT_ENV_KERNEL_NAME)
    assert spec.argv[1:3] == ["-c", _kernel.LAUNCH_WITHOUT_DEBUGGER] and spec.argv[-2:] == ["-f", "{connection_file}"]
    kernel = nbval.kernel.RunningKernel(nbval.kernel.CURRENT_ENV_KERNEL_NAME)
    try:
        info = kernel.kc.kernel_info(reply=True, timeout=60)["content"]
        outputs: list[str] = []
        kernel.kc.execute_interactive(
            "import sys\nprint(sys.modules.get('debugpy', 'absent'))",
            timeout=60,
            output_hook=lambda msg: outputs.append(msg["content"].get("text", "")),
        )
    finally:
        kernel.stop()
        for f in opened:
            f.close()
    assert "debugger" not in info.get("supported_features", [])
    assert "".join(outputs) == "None\n"
