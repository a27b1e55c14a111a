"""``make lab`` works: JupyterLab starts on ``exercises/`` and its kernel runs a homework check.

The test starts the same server that ``make lab`` starts (``jupyter lab`` of this environment, on the folder
``exercises/``, ``--allow-root`` when run as root), headless on a free localhost port with a token, and then
talks to it as JupyterLab's front end does: the REST API starts a kernel of the server, and the kernel's
websocket channel runs the setup cell, the first answer cell (the stub) and the first check cell of
``hw2_mdp.ipynb``, whose output must be the check's "not attempted yet" feedback.  The kernel must be this
environment's Python (where ``rlcourse`` is installed), and the widget extension must be installed for the
sliders of the chapters.  Then the kernel and the server are shut down.  A few seconds.
"""

from __future__ import annotations

import asyncio
import json
import os
import secrets
import socket
import subprocess
import sys
import time
import urllib.request
import uuid
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
JUPYTER = BIN / "jupyter"
HOMEWORK = ROOT / "exercises" / "hw2_mdp.ipynb"

pytestmark = pytest.mark.slow  # starts JupyterLab and a kernel: about 15 s


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _first_check_cells(path: Path) -> list[str]:
    """The setup cell, then the answer cell and the check cell of the first question (demos skipped)."""
    cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
    kinds = [(c.get("metadata", {}).get("rlcourse", {}).get("kind"), "".join(c["source"])) for c in cells]
    first_check = next(i for i, (kind, _) in enumerate(kinds) if kind == "check")
    return [src for kind, src in kinds[: first_check + 1] if kind in ("setup", "solution", "check")]


def _api(base: str, token: str, path: str, method: str = "GET", body: dict | None = None) -> dict:
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(
        f"{base}{path}",
        data=data,
        method=method,
        headers={"Authorization": f"token {token}", "Content-Type": "application/json"},
    )
    with urllib.request.urlopen(request, timeout=30) as response:
        text = response.read().decode()
    return json.loads(text) if text else {}


def _wait_for_server(base: str, token: str, proc: subprocess.Popen, log: Path, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"jupyter lab exited with status {proc.returncode}:\n{log.read_text()[-3000:]}")
        try:
            _api(base, token, "/api/status")
            return
        except OSError:
            time.sleep(0.2)
    pytest.fail(f"jupyter lab did not answer within {timeout:.0f} s:\n{log.read_text()[-3000:]}")


async def _execute(ws_url: str, code: str, timeout: float = 60.0) -> tuple[str, list[str]]:
    """Run ``code`` on the kernel's websocket; its printed text and the names of any errors."""
    from tornado.websocket import websocket_connect

    conn = await websocket_connect(ws_url)
    try:
        msg_id = uuid.uuid4().hex
        await conn.write_message(
            json.dumps(
                {
                    "header": {
                        "msg_id": msg_id,
                        "msg_type": "execute_request",
                        "username": "test",
                        "session": uuid.uuid4().hex,
                        "version": "5.3",
                        "date": "",
                    },
                    "parent_header": {},
                    "metadata": {},
                    "channel": "shell",
                    "buffers": [],
                    "content": {
                        "code": code,
                        "silent": False,
                        "store_history": True,
                        "user_expressions": {},
                        "allow_stdin": False,
                        "stop_on_error": True,
                    },
                }
            )
        )
        text, errors = [], []
        deadline = time.monotonic() + timeout
        while True:
            raw = await asyncio.wait_for(conn.read_message(), timeout=max(0.1, deadline - time.monotonic()))
            if raw is None:
                raise ConnectionError("the kernel's websocket closed")
            if isinstance(raw, bytes):  # a binary frame: not used by these cells
                continue
            msg = json.loads(raw)
            if msg.get("parent_header", {}).get("msg_id") != msg_id:
                continue
            kind, content = msg["msg_type"], msg["content"]
            if kind == "stream":
                text.append(content["text"])
            elif kind in ("execute_result", "display_data"):
                text.append(content["data"].get("text/plain", ""))
            elif kind == "error":
                errors.append(f"{content['ename']}: {content['evalue']}")
            elif kind == "status" and content["execution_state"] == "idle":
                return "".join(text), errors
    finally:
        conn.close()


@pytest.mark.skipif(not JUPYTER.is_file(), reason="no jupyter in this environment")
def test_lab_runs_a_homework_check_on_its_own_kernel(tmp_path: Path) -> None:
    try:
        import jupyterlab  # noqa: F401
    except ImportError:
        pytest.fail("JupyterLab is not installed: `make lab` (or pip install -e '.[student]') installs it")
    extension = Path(sys.prefix) / "share" / "jupyter" / "labextensions" / "@jupyter-widgets" / "jupyterlab-manager"
    assert extension.is_dir(), f"the widget extension of JupyterLab is missing ({extension})"

    port, token = _free_port(), secrets.token_hex(16)
    base = f"http://127.0.0.1:{port}"
    allow_root = ["--allow-root"] if hasattr(os, "geteuid") and os.geteuid() == 0 else []
    log = tmp_path / "lab.log"
    env = {
        **os.environ,
        "JUPYTER_RUNTIME_DIR": str(tmp_path / "runtime"),
        "JUPYTER_CONFIG_DIR": str(tmp_path / "config"),
    }
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [
                str(JUPYTER),
                "lab",
                "--notebook-dir=exercises",
                *allow_root,
                "--no-browser",
                "--ServerApp.ip=127.0.0.1",
                f"--ServerApp.port={port}",
                "--ServerApp.port_retries=0",
                f"--IdentityProvider.token={token}",
                "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
                "--LabApp.news_url=None",
            ],
            cwd=ROOT,
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
        )
    try:
        _wait_for_server(base, token, proc, log)
        listing = _api(base, token, "/api/contents/")
        assert "hw2_mdp.ipynb" in {item["name"] for item in listing["content"]}, "the server is not on exercises/"
        kernel = _api(base, token, "/api/kernels", "POST", {"name": "python3"})
        ws_url = f"ws://127.0.0.1:{port}/api/kernels/{kernel['id']}/channels?token={token}"

        async def session() -> list[tuple[str, list[str]]]:
            results = [await _execute(ws_url, "import sys, rlcourse; print(sys.prefix)")]
            for code in _first_check_cells(HOMEWORK):
                results.append(await _execute(ws_url, code))
            return results

        results = asyncio.run(session())
        for _, errors in results:
            assert not errors, f"a cell raised in the lab's kernel: {errors}"
        assert Path(results[0][0].strip()).resolve() == Path(sys.prefix).resolve(), (
            f"the lab's kernel runs {results[0][0].strip()}, not this environment ({sys.prefix})"
        )
        check_output = results[-1][0]
        assert "hw2.transition_model" in check_output and "not attempted yet" in check_output, check_output
        _api(base, token, f"/api/kernels/{kernel['id']}", "DELETE")
        _api(base, token, "/api/shutdown", "POST")
        proc.wait(timeout=20)
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
