"""One machine code per symbol: the copies numba links into a caller, named by their content.

numba links every compiled callee into its caller's LLVM module as a ``linkonce_odr`` copy
and optimises the caller's module with it. "odr" promises LLVM that every definition of that
name is equivalent, so the JIT resolves a call that was not inlined to *whichever* definition
of the name it loaded first: the callee's own, or another caller's copy. Under the project's
FMA contraction (``contract``), a copy optimised again in its caller's module is not always
the same arithmetic. A sum of two products may be fused either way, so the result depends on
which copy runs, and that depends on what the process compiled or loaded before. Seen in
the wild: ``quadtrack run minsnap_rigid.toml`` gave different last bits on its first run
(cold cache: the calls reached the callees' own code) and on every later one (cached: each
caller's own copy), and the piecewise-polynomial reference depended on the tests run before
it in the same process.

:func:`install` renames each such copy after the caller's module is optimised, and before
its machine code is made. The new name is the old one plus a hash of the copy's optimised
body and attributes, with its callees named the same way. Two definitions share a name only
when their code is the same, so the promise holds, and a caller always runs the code it was
compiled with, whether it was compiled in this process or loaded from the cache. Identical
copies still share one name, so linking still merges them. The library's own exported
functions and numba's C helpers (``NRT_*``) keep their names. This changes which code
runs, not what compiles, so it is installed whatever ``QUADTRACK_NUMBA_PATCHES`` says:
a cache must not mix code built both ways. Like the compile patches, it serves any numba
code compiled in the process once quadtrack is imported. Tested in tests/test_numba_symbols.py.
"""

from __future__ import annotations

import hashlib
import re

#: Appended to a renamed copy's name, then its content hash (16 hex digits).
SUFFIX = ".qt"
_SUFFIXED = re.compile(re.escape(SUFFIX) + "[0-9a-f]{16}$")
_MANGLED = "_ZN"  # numba's mangled functions; C helpers (NRT_incref …) are left alone


def _base(name: str) -> str:
    """The name without an earlier content suffix (a copy of a copy is renamed afresh)."""
    return _SUFFIXED.sub("", name)


def _digest(fn) -> str:
    """Hash of ``fn``'s IR text with its own name blanked, and of its attributes."""
    text = str(fn).replace(f'@"{fn.name}"(', "@(").replace(f"@{fn.name}(", "@(")
    attrs = b"|".join(bytes(a) for a in fn.attributes)
    return hashlib.blake2b(text.encode() + b"\0" + attrs, digest_size=8).hexdigest()


def name_copies_by_content(module) -> int:
    """Rename the ``linkonce_odr`` numba functions defined in ``module`` (an llvmlite
    module) to base name + :data:`SUFFIX` + content hash; returns how many there are.

    The callees are named first (their names are part of their callers' text): renaming
    repeats until no name changes, one round per call depth. A recursive cycle that never
    settles is named by the hash of all the copies together, which is unique to this set
    of bodies, though it merges less."""
    from llvmlite import binding as ll

    fns = [f for f in module.functions
           if not f.is_declaration and f.linkage == ll.Linkage.linkonce_odr
           and f.name.startswith(_MANGLED)]
    for _ in range(len(fns) + 2):
        changed = False
        for f in fns:
            new = _base(f.name) + SUFFIX + _digest(f)
            if new != f.name:
                f.name = new
                changed = True
        if not changed:
            return len(fns)
    whole = hashlib.blake2b(b"".join(_digest(f).encode() for f in fns), digest_size=8)
    for f in fns:
        f.name = _base(f.name) + SUFFIX + whole.hexdigest()
    return len(fns)


def copies_in(module) -> list[str]:
    """The content-named copies defined in an llvmlite ``module`` (tests, inspection)."""
    return [f.name for f in module.functions
            if not f.is_declaration and _SUFFIXED.search(f.name)]


def install() -> bool:
    """Wrap numba's ``CPUCodeLibrary._optimize_final_module`` so that the linked copies
    are renamed by content once the module is optimised (once per process; False on a
    numba without that method, which is then left alone)."""
    try:
        from numba.core.codegen import CPUCodeLibrary
    except ImportError:  # pragma: no cover - another numba
        return False
    optimize = getattr(CPUCodeLibrary, "_optimize_final_module", None)
    if optimize is None:  # pragma: no cover - another numba
        return False
    if hasattr(optimize, "__wrapped__"):  # installed already
        return True

    def _optimize_final_module(self):
        optimize(self)
        name_copies_by_content(self._final_module)

    _optimize_final_module.__wrapped__ = optimize
    CPUCodeLibrary._optimize_final_module = _optimize_final_module
    return True
