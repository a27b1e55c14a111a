"""One graded kernel: launched (in the sandbox or not), driven cell by cell, its channel read.

The kernel is started by :mod:`rlcourse.grading._launch` (limits, audit hook
and harness installed before IPython), over Unix sockets (``transport =
"ipc"``) in a folder shared with the grader, inside bubblewrap when the
sandbox is on (:mod:`rlcourse.grading._sandbox`).  What the kernel reports
(audit flags, the harness's raw answers) comes through the *channel*, a
pipe whose write end only the kernel holds; a thread of the grader reads it
into :class:`Channel`.
"""

from __future__ import annotations

import json
import logging
import math
import os
import secrets
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rlcourse.grading import _sandbox

__all__ = ["CellRun", "Channel", "KernelLaunch", "KernelSession"]

_log = logging.getLogger("rlcourse.grading.kernel")
_log.addHandler(logging.NullHandler())
_log.propagate = False

LAUNCHER = Path(__file__).with_name("_launch.py")
INJECTED = "# rlcourse grader"
#: Environment variable that marks every process of a graded kernel (to find those left behind).
MARK = "RLCOURSE_GRADED_KERNEL"


class Channel:
    """The lines the kernel writes to its channel, read by a thread of the grader.

    Reads happen under the lock, so :meth:`sync` (after a cell) can drain
    what the kernel wrote before it replied: nothing of a cell is left for
    the next one.
    """

    def __init__(self, fd: int) -> None:
        self.fd = fd
        os.set_blocking(fd, False)
        self.records: list[dict] = []
        self.eof = False
        self._buffer = b""
        self.cond = threading.Condition()
        self.thread = threading.Thread(target=self._read, name="rlcourse-channel", daemon=True)
        self.thread.start()

    def _read(self) -> None:
        import select

        while not self.eof:
            try:
                ready, _, _ = select.select([self.fd], [], [], 0.2)
            except (OSError, ValueError):
                ready = [self.fd]
            if ready:
                with self.cond:
                    self._drain()

    def _drain(self) -> None:
        """Read everything the pipe holds now (the lock held)."""
        while not self.eof:
            try:
                chunk = os.read(self.fd, 1 << 16)
            except BlockingIOError:
                return
            except OSError:
                chunk = b""
            if not chunk:
                self.eof = True
                try:
                    os.close(self.fd)
                except OSError:
                    pass
                self.cond.notify_all()
                return
            *lines, self._buffer = (self._buffer + chunk).split(b"\n")
            for line in lines:
                try:
                    record = json.loads(line)
                except ValueError:
                    record = {"t": "garbage", "text": line[:200].decode("utf-8", "replace")}
                self.records.append(record if isinstance(record, dict) else {"t": "garbage", "text": str(record)[:200]})
            self.cond.notify_all()

    def sync(self) -> None:
        """Take in everything written so far."""
        with self.cond:
            self._drain()

    def wait(self, predicate: Callable[[list[dict]], bool], timeout: float) -> bool:
        """Wait until ``predicate(records)`` holds (or the channel ends, or ``timeout`` passes)."""
        deadline = time.monotonic() + timeout
        with self.cond:
            self._drain()
            while not predicate(self.records):
                remaining = deadline - time.monotonic()
                if self.eof or remaining <= 0:
                    return predicate(self.records)
                self.cond.wait(remaining)
        return True

    def wait_eof(self, timeout: float) -> bool:
        with self.cond:
            self._drain()
            self.cond.wait_for(lambda: self.eof, timeout)
            return self.eof


@dataclass
class KernelLaunch:
    """How to start the kernels of one submission (each restart starts a new one)."""

    sandbox: str  # "bwrap" | "none"
    work: Path
    ipc: Path
    hidden: list[Path]
    audit: dict
    limits: dict
    mplconfig: Path | None = None
    mark: str = field(default_factory=lambda: secrets.token_hex(16))
    channel: Channel | None = None
    _child_fds: list[int] = field(default_factory=list)
    _args_fd: int | None = None

    def prepare(self) -> None:
        """New pipes for the next kernel: the channel, and bwrap's arguments."""
        self.release()
        read, write = os.pipe()
        self.channel = Channel(read)
        self._child_fds = [write]
        self._args_fd = None
        if self.sandbox == "bwrap":
            env = _sandbox.kernel_env(os.environ, home=_sandbox.HOME, extra=self._extra_env(_sandbox.HOME))
            text = "\0".join(_sandbox.bwrap_args(self.work, self.ipc, self.hidden, env)) + "\0"
            args_read, args_write = os.pipe()
            data = text.encode("utf-8")
            if len(data) > 60_000:  # a pipe holds 64 KiB; bwrap reads the arguments before anything else
                raise RuntimeError(f"the sandbox's arguments are too long ({len(data)} bytes)")
            os.write(args_write, data)
            os.close(args_write)
            self._args_fd = args_read
            self._child_fds.append(args_read)

    def release(self) -> None:
        for fd in self._child_fds:
            try:
                os.close(fd)
            except OSError:
                pass
        self._child_fds = []

    @property
    def pass_fds(self) -> tuple[int, ...]:
        return tuple(self._child_fds)

    def _extra_env(self, home: str) -> dict[str, str]:
        extra = {MARK: self.mark, "MPLCONFIGDIR": f"{home}/.config/matplotlib"}
        import site

        if site.ENABLE_USER_SITE and os.path.isdir(site.getusersitepackages()):
            extra["PYTHONUSERBASE"] = site.getuserbase()
        return extra

    def popen_env(self) -> dict[str, str]:
        """The environment of the process jupyter_client starts (bwrap, or the kernel itself)."""
        env = {k: v for k, v in os.environ.items() if not k.startswith("JPY_")}
        if self.sandbox == "none":
            env.update({"HOME": str(self.work), "PYTHONDONTWRITEBYTECODE": "1", **self._extra_env(str(self.work))})
        return env

    def command(self, connection: dict, extra_arguments: Sequence[str]) -> list[str]:
        """The kernel's command line (called by the kernel manager once the connection file exists)."""
        audit = dict(self.audit)
        if self.sandbox == "bwrap":
            inside = dict(connection, ip=f"{_sandbox.IPC}/{Path(connection['ip']).name}")
            inside = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in inside.items()}
            (self.ipc / "kernel.json").write_text(json.dumps(inside), encoding="utf-8")
            kept = [str(n) for n in _sandbox.needed_paths() if str(n).startswith("/tmp/")]
            audit.update(work=_sandbox.HOME, private=["/dev/shm", "/tmp"], private_except=kept)
            connection_file = f"{_sandbox.IPC}/kernel.json"
        else:
            audit.update(work=str(self.work))
            connection_file = connection["connection_file"]
        config = {"channel": self._child_fds[0], "limits": self.limits, "audit": audit}
        cmd = [sys.executable, str(LAUNCHER), json.dumps(config), "-f", connection_file, *extra_arguments]
        if self.sandbox == "bwrap":
            import shutil

            cmd = [shutil.which("bwrap") or "bwrap", "--args", str(self._args_fd), "--", *cmd]
        return cmd


def _ignore_sigint() -> None:  # pragma: no cover - runs in the child before exec
    # bwrap dies of SIGINT (and its sandbox with it): the grader's interrupts must reach only the
    # kernel, which the launcher lets take SIGINT again.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


_CLASSES: dict[str, Any] = {}


def _classes() -> tuple[Any, Any]:
    """The kernel manager that launches through :class:`KernelLaunch`, and a NotebookClient with an output cap."""
    if _CLASSES:
        return _CLASSES["manager"], _CLASSES["client"]
    import nbformat
    from jupyter_client.manager import AsyncKernelManager
    from nbclient import NotebookClient

    class GradedKernelManager(AsyncKernelManager):
        rlcourse_launch: KernelLaunch | None = None

        def format_kernel_cmd(self, extra_arguments: list[str] | None = None) -> list[str]:
            info = dict(self.get_connection_info(), connection_file=os.path.realpath(self.connection_file))
            return self.rlcourse_launch.command(info, extra_arguments or [])

    class CappedClient(NotebookClient):
        output_limit = 100_000

        def reset_output_count(self, index: int) -> None:
            if not hasattr(self, "_used"):
                self._used, self.truncated = {}, set()
            self._used[index] = 0
            self.truncated.discard(index)

        def output(self, outs, msg, display_id, cell_index):  # noqa: ANN001
            content = msg.get("content", {})
            size = (
                len(content.get("text", ""))
                + sum(len(str(v)) for v in content.get("data", {}).values())
                + sum(len(line) for line in content.get("traceback", []))
            )
            used = self._used.get(cell_index, 0) + size
            self._used[cell_index] = used
            if used > self.output_limit:
                if cell_index not in self.truncated:
                    self.truncated.add(cell_index)
                    outs.append(
                        nbformat.v4.new_output(
                            "stream",
                            name="stderr",
                            text=f"\n[{INJECTED}: output truncated after {self.output_limit} characters]\n",
                        )
                    )
                return None
            return super().output(outs, msg, display_id, cell_index)

    _CLASSES.update(manager=GradedKernelManager, client=CappedClient)
    return GradedKernelManager, CappedClient


@dataclass
class CellRun:
    status: str  # ok | error | timeout | dead | skipped
    seconds: float = 0.0
    error: str = ""
    restarted: bool = False
    truncated: bool = False


class KernelSession:
    """A kernel driven cell by cell through nbclient, with time and output limits."""

    def __init__(
        self,
        nb: Any,
        launch: KernelLaunch,
        *,
        timeout_cell: float,
        output_limit: int,
        interrupt_grace: float,
        log_path: Path,
    ) -> None:
        from rlcourse.grading._kernel import install_nbclient_stall_fix

        install_nbclient_stall_fix()
        self.nb, self.launch, self.log_path = nb, launch, log_path
        self.timeout_cell, self.output_limit, self.interrupt_grace = timeout_cell, output_limit, interrupt_grace
        self.client: Any = None
        self.restarts = 0
        self.reply: dict | None = None
        self.channels: list[Channel] = []

    @property
    def channel(self) -> Channel:
        return self.channels[-1]

    def _executed(self, cell: Any, cell_index: int, execute_reply: dict) -> None:
        self.reply = execute_reply.get("content", {})

    def start(self) -> None:
        from rlcourse.grading._kernel import retry_kernel_start

        manager, client_class = _classes()
        client = client_class(
            self.nb,
            timeout=int(math.ceil(self.timeout_cell)),
            kernel_name="python3",
            kernel_manager_class=manager,
            resources={"metadata": {"path": str(self.launch.work)}},
            allow_errors=True,
            record_timing=False,
            shutdown_kernel="immediate",
            interrupt_on_timeout=False,
            log=_log,
        )
        client.output_limit = self.output_limit
        client.on_cell_executed = self._executed
        launch = self.launch

        def boot() -> None:
            launch.prepare()
            try:
                with open(self.log_path, "ab") as log:
                    client.km = client.create_kernel_manager()
                    client.km.transport = "ipc"
                    client.km.ip = str(launch.ipc / "k")
                    client.km.connection_file = str(launch.ipc.parent / f"connection-{self.restarts}.json")
                    client.km.rlcourse_launch = launch
                    client.start_new_kernel(
                        stdout=log,
                        stderr=log,
                        env=launch.popen_env(),
                        pass_fds=launch.pass_fds,
                        preexec_fn=_ignore_sigint,
                    )
            finally:
                launch.release()  # the kernel holds the write end of the channel now; we must not
            try:
                client.start_new_kernel_client()
            except Exception:
                self._kill(client)
                raise

        retry_kernel_start(boot)()
        self.channels.append(launch.channel)
        self.client = client

    def _kill(self, client: Any) -> None:
        try:
            client._cleanup_kernel()
        except Exception:  # the kernel may be gone already
            pass

    def close(self) -> None:
        if self.client is not None:
            self._kill(self.client)
            self.client = None

    def restart(self) -> None:
        self.restarts += 1
        self.close()
        self.start()

    def run(self, index: int, timeout: float) -> CellRun:
        """Execute cell ``index`` of the notebook; never raises for the submission's faults."""
        from jupyter_core.utils import run_sync
        from nbclient.exceptions import CellTimeoutError, DeadKernelError

        client = self.client
        cell = self.nb.cells[index]
        client.timeout = max(1, int(math.ceil(timeout)))
        client.reset_output_count(index)
        self.reply = None
        start = time.perf_counter()
        try:
            client.execute_cell(cell, index)
        except CellTimeoutError:
            run = CellRun("timeout", error=f"did not finish within {client.timeout} s")
            try:
                run_sync(client.km.interrupt_kernel)()
                stopped = run_sync(self._wait_for_reply)(self.interrupt_grace)
            except Exception:
                stopped = False
            if not stopped:
                self.restart()
                run.restarted = True
        except DeadKernelError:
            run = CellRun("dead", error="the kernel died", restarted=True)
            self.restart()
        except Exception as err:  # the connection to the kernel broke some other way: start afresh
            run = CellRun("dead", error=f"the kernel stopped answering ({type(err).__name__})", restarted=True)
            self.restart()
        else:
            reply = self.reply or {}
            if reply.get("status") == "error":
                run = CellRun("error", error=f"{reply.get('ename', '?')}: {reply.get('evalue', '')}"[:300])
            else:
                run = CellRun("ok")
        run.seconds = time.perf_counter() - start
        run.truncated = index in client.truncated
        return run

    async def _wait_for_reply(self, grace: float) -> bool:
        """After an interrupt: wait for the interrupted cell's reply (the kernel is responsive again)."""
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline:
            try:
                msg = await self.client.kc.shell_channel.get_msg(timeout=max(0.05, deadline - time.monotonic()))
            except Exception:
                return False
            if msg.get("msg_type") == "execute_reply":
                return True
        return False


def survivors(mark: str) -> list[int]:
    """Processes (of this user) whose environment carries ``mark``: left behind by a graded kernel."""
    found = []
    me = os.getpid()
    needle = f"{MARK}={mark}".encode()
    for entry in os.scandir("/proc") if os.path.isdir("/proc") else []:
        if not entry.name.isdigit() or int(entry.name) == me:
            continue
        try:
            with open(f"/proc/{entry.name}/environ", "rb") as f:
                if needle in f.read().split(b"\0"):
                    found.append(int(entry.name))
        except OSError:
            continue
    return found
