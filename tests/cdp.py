"""One headless Chromium for many pages, driven over the DevTools protocol on a pipe.

``chromium --remote-debugging-pipe`` reads protocol commands (JSON, each ended by a NUL byte) from file
descriptor 3 and writes replies and events to descriptor 4, so no websocket library and no TCP port are
needed.  :class:`Chromium` starts the browser once; :meth:`Chromium.open` loads a page in a new tab and
returns a :class:`Page` whose JavaScript can be evaluated (promises awaited), whose DOM can be read and
which can be screenshotted.  Used by ``tests/test_book_offline.py``; starting the browser once for every
page instead of twice per page is most of that test's time.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import queue
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

#: Puts the pipe ends on descriptors 3 and 4, where --remote-debugging-pipe expects them, then runs Chromium.
_TRAMPOLINE = (
    "import os, sys; os.dup2(int(sys.argv[1]), 3); os.dup2(int(sys.argv[2]), 4); "
    "os.close(int(sys.argv[1])); os.close(int(sys.argv[2])); os.execv(sys.argv[3], sys.argv[3:])"
)


def _above_nine(fd: int) -> int:
    moved = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
    os.close(fd)
    return moved


class ProtocolError(RuntimeError):
    """Chromium answered a command with an error, or did not answer in time."""


class Chromium:
    def __init__(self, binary: str, flags: tuple[str, ...], timeout: float = 60.0) -> None:
        self.timeout = timeout
        self._profile = tempfile.TemporaryDirectory(prefix="rlcourse-chromium-", ignore_cleanup_errors=True)
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()
        # The child's ends go to descriptors 3 and 4; move them above 9 first, so that neither is 3 or 4
        # already (putting one in place would then overwrite the other).
        to_browser_r, from_browser_w = (_above_nine(fd) for fd in (to_browser_r, from_browser_w))
        command = [binary, *flags, "--remote-debugging-pipe", f"--user-data-dir={self._profile.name}", "about:blank"]
        self._proc = subprocess.Popen(
            [sys.executable, "-c", _TRAMPOLINE, str(to_browser_r), str(from_browser_w), *command],
            pass_fds=(to_browser_r, from_browser_w),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        os.close(to_browser_r)
        os.close(from_browser_w)
        self._next_id = 0
        self._lock = threading.Lock()
        self._replies: dict[int, queue.Queue] = {}
        self._events: dict[str, queue.Queue] = {}
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.send("Target.setDiscoverTargets", discover=False)  # a first round trip: the browser is up

    # -- the protocol ---------------------------------------------------------------------------------
    def _read(self) -> None:
        buffer = b""
        while True:
            try:
                chunk = os.read(self._from_browser, 1 << 16)
            except OSError:
                chunk = b""
            if not chunk:
                for q in list(self._replies.values()):
                    q.put({"error": {"message": "Chromium closed the pipe"}})
                return
            buffer += chunk
            *messages, buffer = buffer.split(b"\0")
            for raw in messages:
                message = json.loads(raw)
                if "id" in message:
                    with self._lock:
                        q = self._replies.get(message["id"])
                    if q is not None:
                        q.put(message)
                else:
                    self._event_queue(message.get("sessionId", ""), message["method"]).put(message.get("params", {}))

    def _event_queue(self, session: str, method: str) -> queue.Queue:
        with self._lock:
            return self._events.setdefault(f"{session}/{method}", queue.Queue())

    def send(self, method: str, session: str | None = None, **params: Any) -> dict:
        with self._lock:
            self._next_id += 1
            message_id = self._next_id
            reply: queue.Queue = queue.Queue()
            self._replies[message_id] = reply
        message: dict[str, Any] = {"id": message_id, "method": method, "params": params}
        if session:
            message["sessionId"] = session
        os.write(self._to_browser, json.dumps(message).encode() + b"\0")
        try:
            answer = reply.get(timeout=self.timeout)
        except queue.Empty:
            raise ProtocolError(f"Chromium did not answer {method} within {self.timeout} s") from None
        finally:
            with self._lock:
                self._replies.pop(message_id, None)
        if "error" in answer:
            raise ProtocolError(f"{method}: {answer['error'].get('message')}")
        return answer.get("result", {})

    def wait_event(self, session: str, method: str, timeout: float | None = None) -> dict:
        try:
            return self._event_queue(session, method).get(timeout=timeout or self.timeout)
        except queue.Empty:
            raise ProtocolError(f"no {method} event within {timeout or self.timeout} s") from None

    # -- pages ---------------------------------------------------------------------------------------
    def open(self, url: str, *, width: int = 1280, height: int = 2400) -> Page:
        target = self.send("Target.createTarget", url="about:blank")["targetId"]
        session = self.send("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        page = Page(self, target, session)
        self.send("Page.enable", session)
        self.send(
            "Emulation.setDeviceMetricsOverride", session, width=width, height=height, deviceScaleFactor=1, mobile=False
        )
        self.send("Page.navigate", session, url=url)
        self.wait_event(session, "Page.loadEventFired")
        return page

    def close(self) -> None:
        try:
            self.send("Browser.close")
        except (ProtocolError, OSError):
            pass
        try:
            self._proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        for fd in (self._to_browser, self._from_browser):
            try:
                os.close(fd)
            except OSError:
                pass
        self._profile.cleanup()


class Page:
    def __init__(self, browser: Chromium, target: str, session: str) -> None:
        self.browser, self.target, self.session = browser, target, session

    def evaluate(self, expression: str, *, await_promise: bool = False) -> Any:
        """The value of a JavaScript expression in the page (a promise awaited when asked)."""
        result = self.browser.send(
            "Runtime.evaluate", self.session, expression=expression, awaitPromise=await_promise, returnByValue=True
        )
        if "exceptionDetails" in result:
            details = result["exceptionDetails"]
            raise ProtocolError(
                f"{expression[:80]!r} raised: {details.get('exception', {}).get('description', details)}"
            )
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 20.0, interval: float = 0.1) -> Any:
        """Poll ``expression`` until it is truthy; its value, or ProtocolError after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while True:
            value = self.evaluate(expression)
            if value:
                return value
            if time.monotonic() > deadline:
                raise ProtocolError(f"{expression!r} still false after {timeout} s")
            time.sleep(interval)

    def dom(self) -> str:
        return self.evaluate("document.documentElement.outerHTML")

    def screenshot(self, path: Path) -> None:
        data = self.browser.send("Page.captureScreenshot", self.session, format="png")["data"]
        path.write_bytes(base64.b64decode(data))

    def close(self) -> None:
        self.browser.send("Target.closeTarget", targetId=self.target)
