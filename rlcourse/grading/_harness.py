"""What runs inside the student's kernel: call the answer, watch for the reference, encode the result.

Used in two ways:

* by :func:`rlcourse.grading.check` (the student's own check cells), as an
  ordinary module;
* by the grader: the kernel launcher (:mod:`rlcourse.grading._launch`)
  loads a private copy of this file before any student code runs, and the
  kernel's audit hook (:mod:`rlcourse.grading._audit`) calls its
  :func:`run` when an injected cell asks for it, so that a submission that
  monkeypatches ``rlcourse.grading`` in its kernel does not change the
  harness.  Keep this module self-contained: standard library, numpy and
  :mod:`rlcourse.grading._cases` only.

The harness only *produces raw answers*: numbers and arrays, encoded as
JSON (never pickle, so reading them cannot run code in the grader).  The
comparison with the expected answers happens in the grader's process.
The cases it receives hold the arguments and seeds only: what a hidden case
expects (a multiple-choice answer) never enters the kernel.

Reference detection.  A student's function that *is* a package function
(identity, ``functools.partial``/``__wrapped__`` chains, ``__code__``, or a
``__module__`` inside ``rlcourse``), or that *calls* a forbidden package
function while it runs, is reported.  The calls are watched with
``sys.setprofile`` (and ``threading.setprofile``) on the code objects of
the forbidden functions, which catches aliases, wrappers and copies made
with ``types.FunctionType``; the call stops at the first such call (no
progress bars of the reference, no time spent); a function that switches
the profiler off is reported too.  What the profiler cannot follow, a
process or a thread started outside :mod:`threading`, the kernel's audit
hook reports through the ``guard`` of :func:`call_case`: such a case is
not scored.  This is a check against taking a shortcut, not a sandbox:
code in the student's kernel can always be written to defeat checks that
run in that kernel, which is why the grader never trusts the kernel with
the comparison or the score, and runs it in a sandbox.

The inputs of a case are built with :mod:`rlcourse.grading._cases` (numpy
only), the one module this one imports: as an ordinary import here, or as
the private copy that the launcher puts in the namespace before it runs
this file.
"""

import functools
import importlib
import json
import sys
import threading
import time

if "_cases" not in globals():  # the grader's kernel launcher provides its own copy (see _launch.py)
    from rlcourse.grading import _cases

#: Arrays with more elements than this are not encoded (the answer is wrong anyway).
MAX_ELEMENTS = 2_000_000
#: Longest text kept from a ``repr`` or an error message.
MAX_TEXT = 300


def _short(text):
    text = str(text)
    return text if len(text) <= MAX_TEXT else text[: MAX_TEXT - 3] + "..."


def _type_name(x):
    t = type(x)
    return t.__name__ if t.__module__ == "builtins" else f"{t.__module__}.{t.__qualname__}"


def encode_item(x):
    """One returned item as JSON-able data: an array, a scalar, a string, None or 'other'."""
    import numpy as np

    if x is None:
        return {"kind": "none"}
    if isinstance(x, str):
        return {"kind": "str", "value": _short(x)}
    if isinstance(x, (bool, np.bool_)):
        return {"kind": "scalar", "dtype": "bool", "value": bool(x)}
    if isinstance(x, (int, float, np.integer, np.floating)):
        dtype = np.asarray(x).dtype
        if dtype.kind in "iu" and isinstance(x, int) and not (-(2**63) <= x < 2**63):
            return {"kind": "other", "type": "int", "repr": "an integer too large for int64"}
        return {"kind": "scalar", "dtype": dtype.name, "value": x.item() if hasattr(x, "item") else x}
    module = type(x).__module__ or ""
    if module.startswith("scipy.sparse") and hasattr(x, "toarray"):
        if getattr(x, "size", 0) <= MAX_ELEMENTS and int(np.prod(x.shape)) <= MAX_ELEMENTS:
            x = x.toarray()
    if isinstance(x, (np.ndarray, list, tuple)):
        try:
            arr = np.asarray(x)
        except (ValueError, TypeError) as err:
            return {"kind": "other", "type": _type_name(x), "repr": _short(f"not a rectangular array ({err})")}
        if arr.dtype.kind not in "biuf":
            return {"kind": "other", "type": _type_name(x), "repr": _short(f"an array of dtype {arr.dtype}")}
        if arr.size > MAX_ELEMENTS:
            return {"kind": "other", "type": _type_name(x), "repr": f"an array of shape {arr.shape}, too large"}
        return {"kind": "array", "dtype": arr.dtype.name, "shape": list(arr.shape), "data": arr.ravel().tolist()}
    try:
        text = repr(x)
    except Exception as err:  # a broken __repr__
        text = f"<repr failed: {type(err).__name__}>"
    return {"kind": "other", "type": _type_name(x), "repr": _short(text)}


def encode(value, arity):
    """The answer as JSON-able data; a function with ``arity > 1`` must return a tuple of that length."""
    if arity == 1:
        return encode_item(value)
    if not isinstance(value, (tuple, list)) or len(value) != arity:
        length = len(value) if isinstance(value, (tuple, list)) else None
        return {
            "kind": "wrong_arity",
            "type": _type_name(value),
            "length": length,
            "arity": arity,
            "item": encode_item(value) if length is None else None,
        }
    return {"kind": "tuple", "items": [encode_item(x) for x in value]}


# ----------------------------------------------------------------------
# The reference watch
# ----------------------------------------------------------------------


def _resolve(dotted):
    """The object called ``dotted`` (``package.module.attr.attr``), or None."""
    parts = dotted.split(".")
    for cut in range(len(parts) - 1, 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for attr in parts[cut:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        return obj
    return None


def _function_of(obj):
    """The plain function behind a function, method, classmethod or class (its ``__init__``)."""
    if isinstance(obj, type):
        obj = obj.__dict__.get("__init__")
    obj = getattr(obj, "__func__", obj)
    return obj if hasattr(obj, "__code__") else None


def resolve_forbidden(names):
    """Map the forbidden dotted names to what the watch looks for: function and code-object ids."""
    funcs, codes, keep = {}, {}, []
    for name in names:
        func = _function_of(_resolve(name))
        if func is None:
            continue  # not in this version of the package
        seen = set()
        while func is not None and id(func) not in seen:  # also the functions it wraps
            seen.add(id(func))
            keep.append(func)
            funcs[id(func)] = name
            codes[id(func.__code__)] = name
            func = _function_of(getattr(func, "__wrapped__", None))
    return {"funcs": funcs, "codes": codes, "keep": keep}


def inspect_answer(answer, watch, kind):
    """Names of forbidden package functions that ``answer`` *is*, without calling it."""
    if kind == "value":
        return []
    hits = []
    obj, depth = answer, 0
    while obj is not None and depth < 20:
        depth += 1
        func = getattr(obj, "__func__", obj)
        name = watch["funcs"].get(id(func))
        code = getattr(func, "__code__", None)
        if name is None and code is not None:
            name = watch["codes"].get(id(code))
        if name is not None and name not in hits:
            hits.append(name)
        if isinstance(obj, functools.partial):
            obj = obj.func
        else:
            obj = getattr(func, "__wrapped__", None)
    # Any other function of the package, found where the package defines it.
    module = getattr(answer, "__module__", None) or ""
    if not hits and isinstance(module, str) and (module == "rlcourse" or module.startswith("rlcourse.")):
        qualname = getattr(answer, "__qualname__", "")
        if isinstance(qualname, str) and qualname and _resolve(f"{module}.{qualname}") is answer:
            hits.append(f"{module}.{qualname}")
    return hits


class ReferenceCalled(BaseException):
    """Raised by the call watch at the first call of a forbidden function: the call stops there.

    A ``BaseException``, so that the student's ``except Exception`` does
    not swallow it; stopping at once also keeps the reference's progress
    bars and its running time out of the feedback.
    """


class CaseTimeout(BaseException):
    """Raised by the case's time limit (``check`` in the student's own notebook)."""


def _watched_call(func, kwargs, watch, guard=None):
    """Call ``func(**kwargs)`` while recording calls of the forbidden code objects.

    Returns the value (None when the watch stopped the call), the names of
    the forbidden functions called, and what the call started that the
    watch cannot follow (from the kernel's audit hook, through ``guard``).
    """
    codes = watch["codes"]
    hits = []

    def profiler(frame, event, arg):
        if event == "call":
            name = codes.get(id(frame.f_code))
            if name is not None:
                if name not in hits:
                    hits.append(name)
                raise ReferenceCalled(name)

    previous = sys.getprofile()
    escaped = []
    value = None
    sys.setprofile(profiler)
    threading.setprofile(profiler)
    try:
        if guard is None:
            value = func(**kwargs)
        else:
            with guard:
                value = func(**kwargs)
            escaped = guard.escaped()
    except ReferenceCalled:
        pass
    finally:
        threads_hook = threading.getprofile() if hasattr(threading, "getprofile") else threading._profile_hook
        intact = sys.getprofile() is profiler and threads_hook is profiler
        sys.setprofile(previous)
        threading.setprofile(None)
        if not intact and not hits:
            hits.append("sys.setprofile: the answer switched the grader's call watch off")
    return value, hits, escaped


def _error(exc):
    return {"type": type(exc).__name__, "message": _short(exc)}


def _seed_value(seed, seed_type):
    """The seed as the student's function receives it: the int, or a generator made from it."""
    if seed_type == "generator":
        import numpy as np

        return np.random.default_rng(seed)
    return seed


class _TimeLimit:
    """Raise :class:`CaseTimeout` in the main thread after ``seconds`` (no limit elsewhere or for None)."""

    def __init__(self, seconds):
        self.seconds = seconds
        self.armed = False

    def __enter__(self):
        import signal

        if (
            not self.seconds
            or threading.current_thread() is not threading.main_thread()
            or not hasattr(signal, "setitimer")
        ):
            return self

        def expire(signum, frame):
            raise CaseTimeout()

        self.previous = signal.signal(signal.SIGALRM, expire)
        self.timer = signal.setitimer(signal.ITIMER_REAL, float(self.seconds))
        self.armed = True
        return self

    def __exit__(self, *exc):
        if self.armed:
            import signal

            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self.previous)
        return False


def call_case(answer, spec, case_spec, watch, guard=None, timeout=None):
    """Run one case against the answer; a record with the encoded output or the error.

    ``case_spec`` is :meth:`rlcourse.grading._cases.Case.call_json` (the
    arguments and seeds).  Never raises, except ``KeyboardInterrupt`` (the
    grader's time limit), which stops the harness.  With ``timeout`` (in
    seconds; the student's own ``check``), a case that runs longer is
    stopped and recorded as ``"timeout"``.  A call that starts a process,
    or a thread outside :mod:`threading`, is recorded as ``"unwatched"``:
    what runs there is beyond the call watch.
    """
    arity = spec["arity"]
    if spec["kind"] == "value":
        if answer is None:
            return {"status": "not_attempted"}
        return {"status": "ok", "output": encode(answer, arity)}
    if not callable(answer):
        return {
            "status": "error",
            "error": {"type": "TypeError", "message": f"{spec['function']} is a {_type_name(answer)}, not a function"},
        }
    args = _cases.args_from_json(case_spec["args"])
    seeds = case_spec.get("seeds")
    outputs, calls, escapes = [], [], []
    with _TimeLimit(timeout):
        for seed in seeds if seeds is not None else [None]:
            try:
                kwargs = _cases.build_args(args)
                if seed is not None:
                    kwargs[spec["seed_arg"]] = _seed_value(seed, spec.get("seed_type", "int"))
                value, hits, escaped = _watched_call(answer, kwargs, watch, guard)
                output = encode(value, arity)
            except NotImplementedError:
                return {"status": "not_attempted"}
            except CaseTimeout:
                return {"status": "timeout", "limit": timeout}
            except KeyboardInterrupt:
                raise
            except SystemExit as exc:
                return {
                    "status": "error",
                    "error": {
                        "type": "SystemExit",
                        "message": f"the function called sys.exit({_short(exc.code) if exc.code is not None else ''})",
                    },
                }
            except BaseException as exc:
                return {"status": "error", "error": _error(exc)}
            calls.extend(h for h in hits if h not in calls)
            escapes.extend(e for e in escaped if e not in escapes)
            if calls:
                break  # no need to run the other seeds: the case scores 0
            outputs.append(output)
    if calls:
        return {"status": "ok", "reference_calls": calls}
    record = {"status": "ok", "output": outputs[0] if seeds is None else {"kind": "list", "items": outputs}}
    if escapes:
        record = {"status": "unwatched", "escaped": escapes}
    return record


def run(user_ns, spec, emit, guard=None):
    """The grader's entry point: run every case of ``spec``, reporting with ``emit(**record)``.

    Called by the kernel's audit hook (:mod:`rlcourse.grading._audit`), which
    writes the records to the grader's channel.  Records: ``{"event":
    "missing"}`` when the function is not defined, ``{"event": "inspect",
    "reference": [...]}``, then per case ``{"event": "start", "case": i}``
    and ``{"event": "result", "case": i, "record": {...}}``, and last
    ``{"event": "end"}``.  A case with a start and no result crashed the
    kernel or hit the time limit.
    """
    if isinstance(spec, str):
        spec = json.loads(spec)
    try:
        name = spec["function"]
        if name not in user_ns:
            emit(event="missing")
            return
        answer = user_ns[name]
        watch = resolve_forbidden(spec["forbidden"])
        static = inspect_answer(answer, watch, spec["kind"])
        emit(event="inspect", reference=static)
        if static:
            return
        for i, case_spec in enumerate(spec["cases"]):
            emit(event="start", case=i)
            start = time.perf_counter()
            try:
                record = call_case(answer, spec, case_spec, watch, guard)
            except KeyboardInterrupt:
                record = {
                    "status": "error",
                    "error": {"type": "KeyboardInterrupt", "message": "stopped by the grader's time limit"},
                }
                record["seconds"] = time.perf_counter() - start
                emit(event="result", case=i, record=record)
                raise
            record["seconds"] = time.perf_counter() - start
            emit(event="result", case=i, record=record)
    finally:
        emit(event="end")
