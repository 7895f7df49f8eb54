"""A first compile on both cores: a helper process compiles part of a kernel's callees.

numba compiles one function at a time on one core, and a kernel's callees are compiled
inside its type inference (each callee's return type is needed to go on). The time loop
of a run spends about a third of its first compile on the control law alone. When a
quadtrack kernel is about to be compiled (a cache miss, called from Python or from another
kernel: the batch kernels call the single run's time loop) and :data:`PLAN_FILE` lists its
direct callees for that signature, part of them go to a helper process
(``python -m quadtrack._prefetch``) that compiles them with the flags the kernel's own
compile passes down (the ones numba's callees inherit) into the shared cache, while this
process compiles the others; when the kernel's typing reaches a callee the helper has, it
waits for the helper's word and loads the callee from the cache.

A single run starts the helper earlier: :func:`ahead`, called by the engine with the time
loop's arguments before it computes the initial state (whose reference compiles here), sees
the loop will miss the cache and hands the helper its share then, counted
:data:`AHEAD_S` ahead (the helper takes the law; this process the reference, then the
loop's other callees).

What each process compiles is fixed by the plan, never by who is faster, so the machine
code does not depend on timing: the helper compiles its callees and everything under them
from scratch (it loads nothing from the cache) and saves only those callees, whose cached
code embeds what they call. A stale plan (a changed signature) only costs the helper's
work: this process compiles what it was not given. ``QUADTRACK_PREFETCH=0`` turns the
helper off; it is not used on a single CPU or when the cache directory is not writable.

The plan is written by ``scripts/gen_compile_plans.py`` (checked by the tests) from the
packaged scenarios it lists: for each kernel that compiles quadtrack callees, its signature
and those callees with their signatures and compile times; a plan is used where they take
at least :data:`MIN_PLAN_S`. A callee with a plan of its own is split at its own level
(neither given to the helper nor compiled ahead: the batch kernels' time loop, the lane
loop).
"""

from __future__ import annotations

import atexit
import base64
import contextlib
import functools
import importlib
import json
import os
import pickle
import subprocess
import sys
import time
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
PLAN_FILE = PACKAGE_DIR / "compile_plans.json"
#: The helper pays its start (a Python with numba and quadtrack imported) before it
#: compiles; the split gives it callees worth about this much less than this process.
HELPER_START_S = 0.4
#: A kernel whose callees compile in less than this is not worth a helper.
MIN_PLAN_S = 1.0


def worth_it(plans: dict) -> dict:
    """The plans whose callees take at least :data:`MIN_PLAN_S` to compile."""
    return {k: v for k, v in plans.items() if sum(c["seconds"] for c in v) >= MIN_PLAN_S}


def func_key(py_func) -> str:
    """``module:qualname`` of a compiled function's Python function."""
    return f"{py_func.__module__}:{py_func.__qualname__}"


def sig_key(sig) -> str:
    """The argument types of a signature (a tuple or a numba Signature) as text."""
    from numba.core import sigutils

    args, _ = sigutils.normalize_signature(sig)
    return repr(tuple(args))


def _enabled() -> bool:
    from ._threads import switched_off, usable_cpus

    return not switched_off("QUADTRACK_PREFETCH") and usable_cpus() > 1


@functools.cache
def _load_plans() -> dict:
    """The packaged plans worth a helper (none for another numba version)."""
    import numba

    try:
        data = json.loads(PLAN_FILE.read_text())
        return worth_it(data["plans"]) if data.get("numba") == numba.__version__ else {}
    except (OSError, ValueError, KeyError):
        return {}


def callee_flags(dispatcher):
    """The flags a compile of ``dispatcher`` pushes on numba's ConfigStack for its callees
    (``nrt``, ``forceinline``, ``fastmath``, ``error_model`` inherited from the caller on
    the stack now, when its own options leave them unset)."""
    from numba.core import compiler

    flags = compiler.Flags()
    dispatcher.targetdescr.options.parse_as_flags(flags, dispatcher.targetoptions)
    return flags


def _resolve(key: str):
    """The dispatcher named ``module:qualname``."""
    module, qualname = key.split(":")
    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def split(callees: list[dict], planned=frozenset(), head: float = 0.0
          ) -> tuple[list[dict], list[dict]]:
    """(helper's, this process's) callees, each in the kernel's order: the largest first to
    whichever process has less to do, the helper counted from its start-up
    (:data:`HELPER_START_S`) less ``head`` (the seconds this process works on other things
    before its share: :func:`ahead`); the signatures of one function on the same side (both
    processes would write its cache index). Callees whose key is in ``planned`` (they have
    plans of their own) are in neither: the kernel's typing compiles them, split at their
    level."""
    by_func: dict[str, list[int]] = {}
    for i, c in enumerate(callees):
        if f"{c['func']}{c['sig']}" not in planned:
            by_func.setdefault(c["func"], []).append(i)
    load = {"helper": HELPER_START_S - head, "here": 0.0}
    where = {}
    cost = {f: sum(callees[i]["seconds"] for i in idx) for f, idx in by_func.items()}
    for f in sorted(by_func, key=lambda f: -cost[f]):
        side = min(load, key=load.__getitem__)
        where.update(dict.fromkeys(by_func[f], side))
        load[side] += cost[f]
    return ([c for i, c in enumerate(callees) if where.get(i) == "helper"],
            [c for i, c in enumerate(callees) if where.get(i) == "here"])


class _Helper:
    """The helper process and what it has said."""

    def __init__(self, flags, entries: list[dict]) -> None:
        self.pending = {(e["func"], e["sig"]): i for i, e in enumerate(entries)}
        self.done: dict[int, bool] = {}
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(PACKAGE_DIR.parent), *filter(None, [os.environ.get("PYTHONPATH")])]))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "quadtrack._prefetch"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env, text=True)
        assert self.proc.stdin is not None
        self.proc.stdin.write(json.dumps({"flags": _pickle(flags), "entries": entries}))
        self.proc.stdin.close()

    def wait_for(self, index: int) -> bool:
        """Block until the helper says entry ``index`` is compiled (True) or failed, or it
        exits; returns whether it is in the cache."""
        out = self.proc.stdout
        while index not in self.done and out is not None:
            line = out.readline()
            if not line:
                break
            word, _, i = line.strip().partition(" ")
            if i.isdigit():
                self.done[int(i)] = word == "ok"
        poll_free()
        return self.done.get(index, False)

    def running(self) -> bool:
        return self.proc.poll() is None and len(self.done) < len(self.pending)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        with contextlib.suppress(Exception):
            self.proc.wait(timeout=10)
        poll_free()


_helpers: list[_Helper] = []
_local_depth = [0]
_started: set[str] = set()  #: the plans this process has acted on (each once)
#: plans whose helper :func:`ahead` started: this process's share and the flags, compiled
#: at the kernel's miss
_ahead: dict[str, tuple[list[dict], object]] = {}
#: Callables waiting for the second core to be free of compile work (:func:`when_free`):
#: until the next :func:`ahead` decides, then (armed) until its helper is done.
_free_hooks: list = []
_armed: list = []
#: What :func:`ahead`'s caller compiles before the kernel's call, in seconds of a first run
#: (the paper's reference at t = 0: ≈ 0.5–0.6 s): the helper's head start.
AHEAD_S = 0.6


def _compile_share(mine: list[dict], flags) -> None:
    """Compile this process's callees of a plan under the kernel's callee flags."""
    from numba.core.targetconfig import ConfigStack

    _local_depth[0] += 1
    try:
        for e in mine:
            with contextlib.suppress(Exception), ConfigStack().enter(flags.copy()):
                # any failure here is met again, and reported, by the kernel's own compile
                _resolve(e["func"]).compile(_unpickle(e["types"]))
    finally:
        _local_depth[0] -= 1


def _will_miss(dispatcher, sig) -> bool:
    """Whether calling ``dispatcher`` with argument types ``sig`` (not compiled in this
    process) will compile: not in its on-disk cache index."""
    cache = getattr(dispatcher, "_cache", None)
    impl = getattr(cache, "_impl", None)
    if impl is None or not getattr(impl.locator, "quadtrack_cache", False):
        return False
    try:
        key = cache._index_key(tuple(sig), dispatcher.targetctx.codegen())
        return key not in cache._cache_file._load_index()
    except Exception:  # an index numba does not read this way: no guess
        return False


def when_free(hook) -> None:
    """Call ``hook()`` once the second core is free of a first compile's work: at the next
    :func:`ahead` if it starts no helper (a cached kernel: at once), else once its helper
    has finished (:func:`poll_free`, at this process's next cache lookup or read of the
    helper's words). For work that would otherwise share the two cores with the compile
    (the figure worker's imports), never for anything the compile waits on."""
    _free_hooks.append(hook)


def _run(hooks: list) -> None:
    while hooks:
        with contextlib.suppress(Exception):
            hooks.pop(0)()


def poll_free() -> None:
    """Run the armed :func:`when_free` hooks if no helper is compiling any more."""
    if _armed and not any(h.running() for h in _helpers):
        _run(_armed)


def ahead(dispatcher, args) -> None:
    """:func:`_ahead_start`, then the :func:`when_free` hooks: at once if no helper is at
    work, else armed for :func:`poll_free`."""
    _ahead_start(dispatcher, args)
    _armed.extend(_free_hooks)
    _free_hooks.clear()
    poll_free()


def _ahead_start(dispatcher, args) -> None:
    """Before a planned kernel is called with ``args``: when the call will compile it (a
    cache miss), start the helper on its share now, counted :data:`AHEAD_S` ahead, so it
    works while this process compiles what comes before the call (a run's reference at
    t = 0); this process compiles its own share at the miss
    (:func:`on_miss`). Only before the kernel's first call in this process; nothing without
    a plan, when the kernel is cached, or while a helper is at work; the split is fixed by
    the plan and :data:`AHEAD_S`, never by timing."""
    if dispatcher.overloads or _local_depth[0] or not _enabled() or \
            any(h.running() for h in _helpers):
        return  # (the kernel in this process already: typing the arguments, ≈ 0.2
        # ms, is not repeated at every run; a later signature's miss gets its helper then)
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
    except Exception:  # an argument numba cannot type: the call raises it
        return
    pkey = f"{func_key(dispatcher.py_func)}{sig_key(sig)}"
    plan = _load_plans().get(pkey)
    if not plan or pkey in _started or not _will_miss(dispatcher, sig):
        return
    share = _start_helper(plan, dispatcher, head=AHEAD_S)
    if share:
        _started.add(pkey)
        _ahead[pkey] = share


def _start_helper(plan: list[dict], dispatcher, head: float = 0.0):
    """Split ``plan`` (:func:`split`) and start a helper on its share, under the flags
    ``dispatcher``'s compile pushes for its callees: (this process's share, those flags),
    or None when there is too little to share or no helper could start."""
    theirs, mine = split(plan, _load_plans().keys(), head=head)
    if not theirs:  # too little to share
        return None
    flags = callee_flags(dispatcher)
    try:
        _helpers.append(_Helper(flags, theirs))
    except OSError:
        return None
    return mine, flags


def on_miss(cache, sig) -> None:
    """Called by quadtrack's cache when a kernel misses it, before numba compiles it: with
    a plan for it, start the helper on its share and compile this process's share now
    (nothing without a plan, while this process compiles its share of another plan, or
    while a helper is still at work)."""
    if _local_depth[0]:
        return
    fkey = func_key(cache._py_func)
    pkey = f"{fkey}{sig_key(sig)}"
    if pkey in _ahead:  # its helper started ahead of the call: this process's share now
        _compile_share(*_ahead.pop(pkey))
        return
    if not _enabled() or any(h.running() for h in _helpers):
        return
    plan = _load_plans().get(pkey)
    if not plan or pkey in _started:
        return
    _started.add(pkey)
    share = _start_helper(plan, _resolve(fkey))
    if share:
        _compile_share(*share)


def await_callee(cache, sig) -> bool:
    """Whether a callee that missed the cache is the helper's: then wait for it and return
    True if it is now in the cache."""
    if not _helpers:
        return False
    key = (func_key(cache._py_func), sig_key(sig))
    for h in _helpers:
        if key in h.pending:
            return h.wait_for(h.pending[key])
    return False


def close_helpers() -> None:
    """Stop the helpers (done or not: what they saved stays valid)."""
    while _helpers:
        _helpers.pop().close()


atexit.register(close_helpers)


def _pickle(obj) -> str:
    """``obj`` (argument types as a tuple, or flags) pickled, as text."""
    if isinstance(obj, list):
        obj = tuple(obj)
    return base64.b64encode(pickle.dumps(obj)).decode()


def _unpickle(text: str):
    return pickle.loads(base64.b64decode(text))


# --- recording a plan ----------------------------------------------------------------

@contextlib.contextmanager
def recording():
    """Inside the block, record the plans of the quadtrack kernels compiled: yields the
    dict ``{kernel key: [callee, ...]}`` it fills (every kernel that compiled quadtrack
    callees: which of them are worth a helper, :func:`worth_it`, is decided from the
    recorded times when the plan is used, so the file's contents do not hang on them)."""
    from numba.core import event

    found: dict[str, list[dict]] = {}
    stack: list[tuple[dict, float, list]] = []

    class Recorder(event.Listener):
        def on_start(self, ev) -> None:
            f = ev.data["dispatcher"].py_func
            entry = {"func": func_key(f), "sig": sig_key(ev.data["args"])}
            try:
                entry["types"] = _pickle(ev.data["args"])
            except Exception:  # not picklable: a callee the helper cannot be given
                entry["types"] = None
            stack.append((entry, time.perf_counter(), []))

        def on_end(self, ev) -> None:
            entry, t0, callees = stack.pop()
            entry["seconds"] = round(time.perf_counter() - t0, 3)
            if not entry["func"].startswith("quadtrack."):
                return
            if stack and "<locals>" not in entry["func"] and entry["types"] is not None:
                stack[-1][2].append(entry)
            if callees:
                found[f"{entry['func']}{entry['sig']}"] = callees

    with event.install_listener("numba:compile", Recorder()):
        yield found


# --- the helper process ------------------------------------------------------------

def _helper_main() -> int:
    """Compile the entries read from stdin under the flags read with them (those the
    planned kernel's compile passes down to its callees); say ``ok i`` / ``fail i`` for
    each on stdout. Nothing is loaded from the cache and only the entries themselves are
    saved (see the module docstring)."""
    request = json.loads(sys.stdin.read())
    from numba.core import caching
    from numba.core.targetconfig import ConfigStack

    import quadtrack  # noqa: F401 - configures the cache directory

    current: list = [None]
    save = caching.Cache.save_overload

    def load_overload(self, sig, target_context):
        return None

    def save_overload(self, sig, data):
        if getattr(self, "_py_func", None) is current[0]:
            save(self, sig, data)

    caching.Cache.load_overload = load_overload
    caching.Cache.save_overload = save_overload
    flags = _unpickle(request["flags"])
    for i, e in enumerate(request["entries"]):
        word = "fail"
        try:
            disp = _resolve(e["func"])
            current[0] = disp.py_func
            with ConfigStack().enter(flags.copy()):
                disp.compile(_unpickle(e["types"]))
            word = "ok"
        except Exception:  # the main process compiles it, and reports the error
            pass
        print(f"{word} {i}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(_helper_main())
