"""Where numba keeps quadtrack's compiled code, keyed by the package's own source.

numba's ``cache=True`` invalidates a cached function when *its own* file changes,
not when a function it calls from another file does, so an edited controller could
silently run stale machine code. quadtrack's functions are therefore cached in a
directory named after a hash of every source file of the package: any edit selects a
fresh directory (the pure-Python ``cli`` and ``studies`` subpackages, which no compiled
function imports, are left out). The directory is ``$QUADTRACK_NUMBA_CACHE/<hash>`` if that
is set, else ``$XDG_CACHE_HOME/quadtrack/numba/<hash>`` (an unset or empty ``XDG_CACHE_HOME`` means
``~/.cache``). Directories of older source versions unused for :data:`STALE_DAYS` days are
removed.

Only quadtrack's own functions are redirected (a cache locator that claims the files of
this package, placed first in numba's list): importing quadtrack leaves the cache of your
own ``@njit(cache=True)`` functions, and numba's global ``NUMBA_CACHE_DIR``, alone. On
those caches two guards (:func:`_install_guards`): an engine kernel embedding a law from a
namespace that is no importable module is not saved, and an entry that cannot be loaded is
said on stderr and compiled again. A miss is also where a first compile is shared with a
helper process on the second core (:mod:`quadtrack._prefetch`).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import sys
import time
from collections.abc import Iterator
from pathlib import Path

STALE_DAYS = 14  #: remove cache directories of other source versions unused this long
PACKAGE_DIR = Path(__file__).resolve().parent
#: Subpackages of pure Python that no compiled function imports (the command line, the
#: study tools): left out of the hash, so editing them never recompiles the simulator
#: (tests/test_cache.py checks that they hold no compiled code).
UNHASHED = ("cli", "studies")


def hashed_sources() -> list[Path]:
    """The package's .py files that compiled code may depend on (all but :data:`UNHASHED`)."""
    return [p for p in sorted(PACKAGE_DIR.rglob("*.py"))
            if p.relative_to(PACKAGE_DIR).parts[0] not in UNHASHED]


def source_hash() -> str:
    """SHA-1 over the package's .py files (paths and contents), but :data:`UNHASHED`."""
    h = hashlib.sha1()
    for p in hashed_sources():
        h.update(str(p.relative_to(PACKAGE_DIR)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def prune_stale(root: Path, keep: str, days: float = STALE_DAYS) -> list[str]:
    """Remove sibling cache directories (other source versions) unused for ``days`` days."""
    removed = []
    limit = time.time() - days * 86400.0
    try:
        entries = list(root.iterdir())
    except OSError:
        return removed
    for d in entries:
        try:
            if d.is_dir() and d.name != keep and d.stat().st_mtime < limit:
                shutil.rmtree(d, ignore_errors=True)
                removed.append(d.name)
        except OSError:
            continue
    return removed


def cache_root() -> Path:
    """The parent of the per-source-version directories."""
    user = os.environ.get("QUADTRACK_NUMBA_CACHE")
    if user:
        return Path(user)
    xdg = os.environ.get("XDG_CACHE_HOME") or ""  # empty means unset (XDG spec)
    base = Path(xdg) if xdg.strip() and Path(xdg).is_absolute() else Path.home() / ".cache"
    return base / "quadtrack" / "numba"


def configure_numba_cache() -> str | None:
    """Install the locator that caches quadtrack's functions under the source-hash directory;
    returns that directory (None if it cannot be written: numba then uses its defaults)."""
    root = cache_root()
    path = root / source_hash()
    try:
        path.mkdir(parents=True, exist_ok=True)
        os.utime(path)  # mark as in use
    except OSError:
        return None
    prune_stale(root, keep=path.name)
    _install_locator(str(path))
    return str(path)


def _install_locator(path: str) -> None:
    from numba.core import caching

    class QuadtrackCacheLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
        """numba cache locator for the files of the quadtrack package only."""

        def __init__(self, py_func, py_file):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = os.path.join(path, self.get_suitable_cache_subpath(py_file))

        def get_cache_path(self):
            return self._cache_path

        @classmethod
        def from_function(cls, py_func, py_file):
            try:
                Path(py_file).resolve().relative_to(PACKAGE_DIR)
            except (ValueError, OSError):
                return None
            return super().from_function(py_func, py_file)

        quadtrack_cache = True  # the guards below act on this locator's caches only

    classes = caching.CacheImpl._locator_classes
    classes[:] = [c for c in classes if c.__name__ != "QuadtrackCacheLocator"]
    classes.insert(0, QuadtrackCacheLocator)
    _install_guards(caching)


def _rebuildable(env) -> bool:
    """Whether a numba environment cached to disk can be rebuilt in another process: numba
    re-imports its module by name, so the globals must be an importable module's."""
    mod = sys.modules.get(env.globals.get("__name__") or "")
    return mod is not None and mod.__dict__ is env.globals


def _install_guards(caching) -> None:
    """Two guards on the caches of quadtrack's functions (idempotent):

    * **save**: a compiled engine kernel is not written to disk when it embeds code whose
      module cannot be imported (a user's law defined by ``exec`` or in a namespace not in
      ``sys.modules``). numba would save it (it takes its placeholder module for a real one)
      and a later process would fail to load it with ``ModuleNotFoundError: No module
      named '<dynamic>'``; such a law's engine is compiled once per process instead.
    * **load**: a cache entry that cannot be loaded (this, a damaged file) is said on
      stderr and compiled afresh, never a traceback.
    """
    impl, cache = caching.CompileResultCacheImpl, caching.Cache
    if getattr(impl.check_cachable, "quadtrack_guard", False):
        return
    check, load = impl.check_cachable, cache.load_overload

    def check_cachable(self, cres):
        if not check(self, cres):
            return False
        if not getattr(self._locator, "quadtrack_cache", False):
            return True
        find = getattr(cres, "_find_referenced_environments", None)
        envs = [cres.environment, *(find() if find is not None else ())]
        return all(e is None or _rebuildable(e) for e in envs)

    def guarded_load(self, sig, target_context):
        try:
            return load(self, sig, target_context)
        except Exception as exc:  # any failure to load is a cache miss
            fn = getattr(self, "_py_func", None)
            name = getattr(fn, "__qualname__", "a function")
            print(f"quadtrack: could not load the cached machine code of {name} "
                  f"({type(exc).__name__}: {exc}); compiling it again", file=sys.stderr,
                  flush=True)
            return None

    def load_overload(self, sig, target_context):
        if not getattr(self._impl.locator, "quadtrack_cache", False):
            return load(self, sig, target_context)
        from . import _prefetch

        _prefetch.poll_free()  # a helper that has finished frees the second core
        cres = guarded_load(self, sig, target_context)
        if cres is None:  # a miss: compile on both cores where a plan says how
            if _prefetch.await_callee(self, sig):
                cres = guarded_load(self, sig, target_context)
            else:
                _prefetch.on_miss(self, sig)
        return cres

    check_cachable.quadtrack_guard = True
    impl.check_cachable = check_cachable
    cache.load_overload = load_overload


NOTICE = ("quadtrack: compiling the simulator for this scenario (first run only: ≈ 10 s for "
          "a run, up to minutes for a batch kernel with every model; once per control law "
          "and set of models) ...")


@contextlib.contextmanager
def compile_notice() -> Iterator[None]:
    """Inside the block, say once on stderr when numba starts compiling (a cache miss: the
    first run after installing or editing quadtrack, or a law or model not flown before);
    code loaded from the cache says nothing."""
    from numba.core import event

    class Notice(event.Listener):
        said = False

        def on_start(self, ev) -> None:
            if not self.said:
                self.said = True
                print(NOTICE, file=sys.stderr, flush=True)

        def on_end(self, ev) -> None:
            pass

    with event.install_listener("numba:compile", Notice()):
        yield
