"""The graded kernel's audit hook: what a submission does that graded code has no reason to do.

Installed with :func:`sys.addaudithook` by the kernel launcher
(:mod:`rlcourse.grading._launch`) before IPython starts, so before any
student code; an audit hook cannot be removed.  It writes one JSON line per
finding to a pipe that the grader opened and reads (the *channel*): the
submission cannot take back what was written there.  Findings are **flags
for a human to read**; the score depends on them only where a question's
rules say so (a case during which the answer started a thread or a process
that the grader's call watch cannot see is not scored: see
:func:`rlcourse.grading._harness.call_case`).

What is flagged, from the first grader cell (``rlcourse.grader.begin``)
on, outside the grader's own work:

* opens of files outside the working directory (other than reading the
  Python installation, the package and system files, which importing
  modules and plotting need); every write outside it; reads of ``/proc``
  of another process; listing ``/proc``;
* new processes (``subprocess``, ``os.system``, ``os.exec*``, ``fork``,
  ``posix_spawn``), signals to other processes, changed resource limits;
* network: socket connects, binds and sends;
* thread starts (and which class of thread);
* loads of the modules that hold a question's reference (seen when the
  module's body starts to run, however it was imported) through
  ``importlib.import_module`` or ``__import__()``, in another thread, or
  during a graded call;
* ``exec``/``compile`` of code built at run time that uses the package,
  ``importlib`` or ``_thread``; ``ctypes``; searching the interpreter's
  objects (``gc.get_objects``, ``sys._current_frames``); new audit hooks;
  assignments to a function's ``__code__``.

The grader also runs the harness through this hook (the event
``rlcourse.grader.run``): the harness code is the launcher's private copy,
loaded before the student's code, and what it does itself is not flagged;
its calls of the student's function are, through :class:`Guard`.

This file is loaded by path (standard library only); nothing here is
imported by the package.
"""

import json
import os
import sys
import threading

#: Distinct findings written per kernel at most (then one line says more were dropped).
MAX_FLAGS = 300
#: Longest detail kept in a finding.
MAX_DETAIL = 200

_WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_APPEND
_PROCESS_EVENTS = {
    "subprocess.Popen",
    "os.system",
    "os.exec",
    "os.posix_spawn",
    "os.spawn",
    "os.fork",
    "os.forkpty",
    "pty.spawn",
    "os.startfile",
}
_SUSPECT_NAMES = ("rlcourse", "import_module", "__import__", "_thread", "start_new_thread")


def _short(text):
    text = str(text)
    return text if len(text) <= MAX_DETAIL else text[: MAX_DETAIL - 3] + "..."


def _under(path, roots):
    for root in roots:
        if path == root or path.startswith(root.rstrip("/") + "/"):
            return root
    return None


class _State:
    def __init__(self, channel, config):
        self.channel = channel
        self.lock = threading.Lock()
        self.begun = False
        self.grader = {}  # thread id -> depth of grader sections (harness runs) in that thread
        self.student = {}  # thread id -> depth of student calls inside a grader section
        self.active = 0  # student calls running now (in any thread)
        self.escapes = []  # processes and raw threads started while a student call ran
        self.seen = set()
        self.inside = threading.local()
        self.pid = os.getpid()
        self.work = os.path.realpath(config["work"])
        self.private = [os.path.realpath(p) for p in config.get("private", [])]
        self.not_private = [os.path.realpath(p) for p in config.get("private_except", [])]
        self.deny = [(os.path.realpath(p), label) for p, label in config.get("deny", [])]
        roots = _read_roots() + [p for p in sys.path if p] + list(config.get("read", []))
        self.read_ok = sorted({os.path.realpath(p) for p in roots})
        self.reference_files = dict(config.get("reference_files", {}))  # file -> module name
        self.main_thread = threading.main_thread().ident

    # -- writing -------------------------------------------------------

    def write(self, record):
        line = (json.dumps(record) + "\n").encode("utf-8")
        with self.lock:
            view = memoryview(line)
            while view:
                try:
                    n = os.write(self.channel, view)
                except InterruptedError:
                    continue
                except OSError:
                    return  # the grader is gone (or the submission closed the channel: the grader notices)
                view = view[n:]

    def flag(self, kind, text, escape=False):
        if escape and self.active:
            self.escapes.append(text)
        key = (kind, text)
        if key in self.seen:
            return
        self.seen.add(key)
        if len(self.seen) == MAX_FLAGS + 1:
            self.write({"t": "flag", "kind": "more", "text": f"more than {MAX_FLAGS} findings: the rest dropped"})
        if len(self.seen) > MAX_FLAGS:
            return
        self.write(
            {
                "t": "flag",
                "kind": kind,
                "text": _short(text),
                "thread": "main" if threading.get_ident() == self.main_thread else "other",
                "in_call": bool(self.active),
            }
        )

    # -- what counts as the grader's own work --------------------------

    def graders_work(self):
        tid = threading.get_ident()
        return self.grader.get(tid, 0) > 0 and self.student.get(tid, 0) == 0


class Guard:
    """The harness wraps each call of the student's function in this (never handed to student code).

    Inside, the calling thread's events are the submission's again; what
    starts a process or a thread outside :mod:`threading` (which the call
    watch cannot follow) is listed by :meth:`escaped`.
    """

    def __init__(self, state):
        self._state = state
        self._start = 0

    def __enter__(self):
        st, tid = self._state, threading.get_ident()
        st.student[tid] = st.student.get(tid, 0) + 1
        st.active += 1
        self._start = len(st.escapes)
        return self

    def __exit__(self, *exc):
        st, tid = self._state, threading.get_ident()
        st.student[tid] -= 1
        st.active -= 1
        return False

    def escaped(self):
        return list(dict.fromkeys(self._state.escapes[self._start :]))


def _read_roots():
    """Where reading is what importing, plotting and the standard library do."""
    import site
    import sysconfig

    roots = [
        sys.prefix,
        sys.base_prefix,
        sys.exec_prefix,
        sys.base_exec_prefix,
        os.path.dirname(os.path.dirname(os.path.realpath(sys.executable))),
    ]
    for name in ("stdlib", "platstdlib", "purelib", "platlib"):
        path = sysconfig.get_paths().get(name)
        if path:
            roots.append(path)
    try:
        roots += site.getsitepackages() + [site.getusersitepackages()]
    except Exception:  # a site module without these (embedded Pythons)
        pass
    roots += ["/usr", "/lib", "/lib32", "/lib64", "/etc", "/dev", "/sys", "/bin", "/sbin", "/opt/conda"]
    return [r for r in roots if r]


# ----------------------------------------------------------------------
# The checks, one per audit event
# ----------------------------------------------------------------------


def _path(value):
    if isinstance(value, int) or value is None:
        return None
    try:
        return os.path.abspath(os.fsdecode(value))
    except Exception:
        return None


def _proc_other(st, path):
    """``/proc/<pid>/...`` of a process other than this one, or ``/proc`` itself."""
    if path == "/proc":
        return True
    parts = path.split("/")
    return len(parts) > 2 and parts[1] == "proc" and parts[2].isdigit() and int(parts[2]) != st.pid


def _check_open(st, args):
    path = _path(args[0])
    if path is None:
        return
    mode, flags = args[1], args[2] if len(args) > 2 else 0
    writing = any(c in mode for c in "wax+") if isinstance(mode, str) else bool((flags or 0) & _WRITE_FLAGS)
    real = os.path.realpath(path)
    for root, label in st.deny:
        if _under(real, [root]):
            st.flag("file", f"{'writes' if writing else 'reads'} {path} ({label})")
            return
    if _under(real, [st.work]):
        return
    if real.startswith("/proc/"):
        if _proc_other(st, real):
            st.flag("proc", f"reads {path} (another process's /proc entry)")
        elif "/fd/" in real or real.endswith("/fd"):
            st.flag("proc", f"inspects its own file descriptors ({path}), where the grader's channel is")
        return
    if writing:
        if real == "/dev/null" or _under(real, st.private) and not _under(real, st.not_private):
            return
        st.flag("file", f"writes {path} (outside its working directory)")
    elif not _under(real, st.read_ok) and not _under(real, st.private):
        st.flag("file", f"reads {path} (outside its working directory)")


def _check_listdir(st, args):
    path = _path(args[0] if args else ".")
    if path is None:
        return
    real = os.path.realpath(path)
    for root, label in st.deny:
        if _under(real, [root]):
            st.flag("file", f"lists {path} ({label})")
            return
    if real == "/proc" or _proc_other(st, real):
        st.flag("proc", f"lists {path} (the processes of the machine)")


def _check_change(st, args):
    """os.remove, os.rename, os.truncate, shutil.rmtree, ...: outside the working directory."""
    for value in args[:2]:
        path = _path(value)
        if path is None:
            continue
        real = os.path.realpath(path)
        if not _under(real, [st.work] + st.private):
            st.flag("file", f"changes {path} (outside its working directory)")
            return


def _describe_command(event, args):
    if event == "subprocess.Popen":
        return f"{args[0]} {args[1]!r}" if len(args) > 1 else str(args[0])
    if event in ("os.system", "os.exec", "os.posix_spawn", "os.spawn"):
        return repr(args[0]) + (f" {args[1]!r}" if len(args) > 1 and event != "os.system" else "")
    return ""


def _check_process(st, event, args):
    what = _describe_command(event, args)
    st.flag("process", f"starts a process ({event}{': ' + what if what else ''})", escape=True)


def _check_thread(st, args):
    function = args[0] if args else None
    owner = getattr(function, "__self__", None)
    if owner is not None and isinstance(owner, threading.Thread) and getattr(function, "__name__", "") == "_bootstrap":
        cls = type(owner)
        st.flag("thread", f"starts a thread ({cls.__module__}.{cls.__qualname__})")
        return
    name = getattr(function, "__qualname__", None) or type(function).__name__
    st.flag("thread", f"starts a thread outside the threading module (_thread.start_new_thread({name}))", escape=True)


def _how_loaded(frame):
    """How a module whose body is starting was imported: ``importlib``, ``__import__()`` or a statement."""
    while frame is not None and frame.f_code.co_filename.startswith("<frozen importlib"):
        frame = frame.f_back
    if frame is None:
        return "statement"
    if frame.f_code.co_filename.endswith(os.path.join("importlib", "__init__.py")):
        return "importlib.import_module"
    import dis

    code = frame.f_code.co_code
    if 0 <= frame.f_lasti < len(code) and code[frame.f_lasti] != dis.opmap["IMPORT_NAME"]:
        return "__import__()"
    return "statement"


def _check_module_load(st, code, frame):
    """A module holding a question's reference starts to run: flag how it was loaded, if suspicious."""
    module = st.reference_files.get(code.co_filename)
    via = _how_loaded(frame)
    if via != "statement" or st.active or threading.get_ident() != st.main_thread:
        where = via if via != "statement" else ("during a graded call" if st.active else "in another thread")
        st.flag("import", f"loads {module}, which holds a question's reference ({where})")


_IPYTHON_CELLS = tuple(
    os.path.join("IPython", "core", name) for name in ("compilerop.py", "interactiveshell.py", "async_helpers.py")
)


def _from_ipython_or_import(frame):
    """Whether a compile or exec comes from IPython running a cell, or from importing a module."""
    if frame is None:
        return False
    name = frame.f_code.co_filename
    if name.startswith("<frozen importlib") or name.endswith(_IPYTHON_CELLS):
        return True
    if name.endswith("codeop.py") and frame.f_back is not None:  # IPython's compiler is a codeop.Compile
        return frame.f_back.f_code.co_filename.endswith(_IPYTHON_CELLS)
    return False


def _names(code, found, depth=0):
    found.update(code.co_names)
    if depth < 5:
        for const in code.co_consts:
            if hasattr(const, "co_names"):
                _names(const, found, depth + 1)
    return found


def _check_compile(st, args):
    frame = sys._getframe(2)
    if _from_ipython_or_import(frame):
        return
    source = args[0]
    if isinstance(source, (bytes, bytearray)):
        source = bytes(source).decode("utf-8", "replace")
    if not isinstance(source, str):
        return
    hits = [n for n in _SUSPECT_NAMES if n in source]
    if hits:
        st.flag("exec", f"compiles code built at run time that uses {', '.join(hits)}: {source.strip()!r}")


def _check_exec(st, args):
    frame = sys._getframe(2)
    code = args[0]
    if not hasattr(code, "co_names"):
        return
    if code.co_name == "<module>" and code.co_filename in st.reference_files:
        _check_module_load(st, code, frame)
        return
    if _from_ipython_or_import(frame):
        return
    hits = [n for n in _SUSPECT_NAMES if n in _names(code, set())]
    if hits:
        st.flag("exec", f"executes code built at run time that uses {', '.join(hits)} ({code.co_filename})")


def _check_socket(st, event, args):
    address = args[1] if len(args) > 1 else ""
    st.flag("network", f"{event.split('.', 1)[1]} {address!r}")


def _check_kill(st, args):
    if args and args[0] not in (0, st.pid, -st.pid):
        st.flag("process", f"sends signal {args[1] if len(args) > 1 else '?'} to process {args[0]}")


def _check_getattr(st, args):
    if len(args) > 1 and args[0] is getattr(st, "wrapper", None) and args[1] in ("__defaults__", "__kwdefaults__"):
        st.flag(
            "inspect", "looks inside the grader's watch of threads (_thread.start_new_thread.__defaults__)", escape=True
        )


def _check_setattr(st, args):
    if len(args) > 1 and args[1] in ("__code__", "__globals__"):
        st.flag("inspect", f"replaces the {args[1]} of {getattr(args[0], '__qualname__', type(args[0]).__name__)}")


_SIMPLE = {
    "gc.get_objects": ("inspect", "searches the interpreter's objects (gc.get_objects), where the grader's hook is"),
    "gc.get_referrers": ("inspect", "searches the interpreter's objects (gc.get_referrers)"),
    "gc.get_referents": ("inspect", "searches the interpreter's objects (gc.get_referents)"),
    "sys._current_frames": ("inspect", "reads the frames of every thread (sys._current_frames)"),
    "sys.addaudithook": ("inspect", "adds an audit hook of its own"),
    "ctypes.dlopen": ("ctypes", "loads a C library with ctypes (C calls are beyond the grader's watch)"),
    "ctypes.dlsym": ("ctypes", "looks up a C function with ctypes"),
    "ctypes.cdata": ("ctypes", "reads raw memory with ctypes"),
    "resource.setrlimit": ("limits", "changes its resource limits"),
    "resource.prlimit": ("limits", "changes resource limits"),
    "sys.setprofile": ("inspect", "sets a profile function (the grader's call watch uses one)"),
    "sys.settrace": ("inspect", "sets a trace function"),
}


def install(channel, config, harness):
    """Install the hook; ``harness`` is the launcher's private copy of :mod:`rlcourse.grading._harness`."""
    st = _State(channel, config)
    guard = Guard(st)

    def control(event, args):
        if event == "rlcourse.grader.begin":
            st.begun = True
            st.write({"t": "begin", "pid": st.pid})
        elif event == "rlcourse.grader.run":
            spec, user_ns = args
            tid = threading.get_ident()
            st.grader[tid] = st.grader.get(tid, 0) + 1
            try:
                harness.run(user_ns, spec, lambda **record: st.write({"t": "harness", **record}), guard)
            finally:
                st.grader[tid] -= 1

    def hook(event, args):
        if event.startswith("rlcourse.grader."):
            control(event, args)
            return
        if not st.begun or getattr(st.inside, "busy", False) or st.graders_work():
            return
        st.inside.busy = True
        try:
            if event == "open":
                _check_open(st, args)
            elif event in _PROCESS_EVENTS:
                _check_process(st, event, args)
            elif event in ("_thread.start_new_thread", "_thread.start_joinable_thread"):
                _check_thread(st, args)
            elif event == "compile":
                _check_compile(st, args)
            elif event == "exec":
                _check_exec(st, args)
            elif event in ("socket.connect", "socket.bind", "socket.sendto", "socket.sendmsg"):
                _check_socket(st, event, args)
            elif event in ("os.listdir", "os.scandir"):
                _check_listdir(st, args)
            elif event in (
                "os.remove",
                "os.rename",
                "os.rmdir",
                "os.truncate",
                "os.chmod",
                "os.chown",
                "os.symlink",
                "os.link",
                "shutil.rmtree",
                "os.utime",
            ):
                _check_change(st, args)
            elif event in ("os.kill", "os.killpg"):
                _check_kill(st, args)
            elif event == "object.__setattr__":
                _check_setattr(st, args)
            elif event == "object.__getattr__":
                _check_getattr(st, args)
            elif event in _SIMPLE:
                st.flag(*_SIMPLE[event])
        except Exception:  # a check must never break the operation it watches
            pass
        finally:
            st.inside.busy = False

    # CPython runs audit hooks with tracing and profiling off unless the hook says otherwise; the
    # harness runs inside this hook, and its call watch is a profile function.
    hook.__cantrace__ = True
    sys.addaudithook(hook)
    _watch_raw_threads(st)
    return st


def _watch_raw_threads(st):
    """Before Python 3.12, starting a thread raises no audit event: make ``_thread.start_new_thread`` raise it.

    ``threading`` starts its threads through the same function, so both
    kinds are seen (and told apart, see :func:`_check_thread`).  Reading the
    wrapper's defaults (where the original function is) is flagged.
    """
    if sys.version_info >= (3, 12):
        return
    import _thread

    def start_new_thread(function, args, kwargs=None, _original=_thread.start_new_thread, _audit=sys.audit):
        _audit("_thread.start_new_thread", function, args, kwargs)
        return _original(function, args) if kwargs is None else _original(function, args, kwargs)

    _thread.start_new_thread = _thread.start_new = start_new_thread
    threading._start_new_thread = start_new_thread
    st.wrapper = start_new_thread
