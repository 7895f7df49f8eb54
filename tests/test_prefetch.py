"""A first compile on both cores (quadtrack._prefetch): the same machine code, less waiting."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadtrack import _prefetch

ROOT = Path(__file__).resolve().parents[1]

_RUN = r"""
import json, sys
import numpy as np
from numba.core import event
import quadtrack as qt
from quadtrack.engines import run_rk4
from quadtrack import _prefetch
from quadtrack._prefetch import sig_key
compiled, loops, helpers_at_first = [], [], []
class L(event.Listener):
    def on_start(self, ev):
        if not compiled:  # the first compile of the run (the initial state's reference)
            helpers_at_first.append(len(_prefetch._helpers))
        compiled.append(_f(ev.data["dispatcher"].py_func))
        if compiled[-1].endswith(":rk4_loop"):
            loops.append(compiled[-1] + sig_key(ev.data["args"]))
    def on_end(self, ev):
        pass
def _f(f):
    return f"{f.__module__}:{f.__qualname__}"
with event.install_listener("numba:compile", L()):
    r = run_rk4(qt.load_scenario("paper").with_(duration=float(sys.argv[2])))
np.savez(sys.argv[1], x=np.asarray(r.x), omega=np.asarray(r.omega))
print(json.dumps([compiled, loops, helpers_at_first[0]]))
"""


def _cold_run(tmp_path: Path, name: str, prefetch: bool
              ) -> tuple[dict, list[str], list[str], int]:
    env = dict(os.environ, QUADTRACK_NUMBA_CACHE=str(tmp_path / f"cache_{name}"),
               QUADTRACK_PREFETCH="1" if prefetch else "0")
    out = subprocess.run([sys.executable, "-c", _RUN, str(tmp_path / f"{name}.npz"), "3.0"],
                         env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    data = np.load(tmp_path / f"{name}.npz")
    compiled, loops, helpers = json.loads(out.stdout.strip().splitlines()[-1])
    return {k: data[k] for k in data.files}, compiled, loops, helpers


@pytest.mark.skipif(not _prefetch._enabled(), reason="one CPU: no helper")
def test_the_helper_compiles_its_share_and_the_run_is_bit_identical(tmp_path):
    """A cold paper run with the helper: started ahead of the time loop's call (already at
    work when the run's first kernel compiles), its callees not compiled here (they come
    from the cache it filled), and the trajectory bit for bit the serial one's."""
    par, compiled_par, loops, helpers_par = _cold_run(tmp_path, "par", prefetch=True)
    ser, compiled_ser, _, helpers_ser = _cold_run(tmp_path, "ser", prefetch=False)
    assert (helpers_par, helpers_ser) == (1, 0)
    (loop,) = loops  # the time loop's signature: its plan
    plans = _prefetch._load_plans()  # those worth a helper, as the run reads them
    helper, here = _prefetch.split(plans[loop], plans.keys(), head=_prefetch.AHEAD_S)
    assert helper and here
    for e in helper:
        assert e["func"] in compiled_ser
        assert e["func"] not in compiled_par, e["func"]
    for e in here:
        assert e["func"] in compiled_par
    for k in ser:
        assert np.array_equal(par[k], ser[k]), k


def test_the_plan_is_up_to_date():
    """The packaged plan lists the callees a cold paper run compiles today (names and
    signatures: a change of the time loop or the law must regenerate it)."""
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "gen_compile_plans.py"),
                          "--check"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr + out.stdout


def test_split_balances_and_keeps_the_kernels_order():
    callees = [{"func": f"m:f{i}", "sig": "()", "seconds": s}
               for i, s in enumerate([0.1, 2.0, 0.3, 0.4, 0.05, 0.6])]
    helper, here = _prefetch.split(callees)
    assert sorted(c["func"] for c in helper + here) == sorted(c["func"] for c in callees)
    for part in (helper, here):  # each in the kernel's order
        idx = [callees.index(c) for c in part]
        assert idx == sorted(idx)
    load_h = _prefetch.HELPER_START_S + sum(c["seconds"] for c in helper)
    load_m = sum(c["seconds"] for c in here)
    assert abs(load_h - load_m) <= max(c["seconds"] for c in callees)
    # a single small callee is not worth a helper: this process keeps it
    g = {"func": "m:g", "sig": "()", "seconds": 0.3}
    assert _prefetch.split([g]) == ([], [g])
    # a callee with a plan of its own is in neither share (split at its own level)
    helper, here = _prefetch.split(callees, planned={"m:f1()"})
    assert callees[1] not in helper + here and len(helper + here) == len(callees) - 1


def test_a_helper_that_cannot_compile_says_so_and_one_that_dies_is_not_waited_for():
    bogus = {"func": "quadtrack.no_such_module:f", "sig": "()", "types": "",
             "seconds": 1.0}
    from quadtrack.engines.fixed_step import rk4_loop

    flags = _prefetch.callee_flags(rk4_loop)
    h = _prefetch._Helper(flags, [bogus])
    try:
        assert h.wait_for(0) is False       # it answered "fail 0"
        assert h.done == {0: False}
    finally:
        h.close()
    h = _prefetch._Helper(flags, [bogus])
    h.proc.kill()
    h.proc.wait()
    assert h.wait_for(0) is False           # no answer: not in the cache, compile here
    h.close()


def test_the_helper_can_be_turned_off(monkeypatch):
    monkeypatch.setenv("QUADTRACK_PREFETCH", "0")
    assert not _prefetch._enabled()


def test_when_free_waits_for_the_helper_and_is_at_once_without_one(monkeypatch):
    """The figure worker's imports wait for the second core (quadtrack._figure_worker): a
    hook registered before a run waits while the helper that ahead() found at work
    compiles, runs once this process has read the helper's last word, and runs at once at
    an ahead() with no helper at work (a cached or unplanned kernel)."""
    from quadtrack.engines.fixed_step import rk4_loop

    calls: list[str] = []
    monkeypatch.setattr(_prefetch, "_free_hooks", [])
    monkeypatch.setattr(_prefetch, "_armed", [])
    bogus = {"func": "quadtrack.no_such_module:f", "sig": "()", "types": "", "seconds": 1.0}
    h = _prefetch._Helper(_prefetch.callee_flags(rk4_loop), [bogus])
    monkeypatch.setattr(_prefetch, "_helpers", [h])
    try:
        _prefetch.when_free(lambda: calls.append("busy"))
        _prefetch.ahead(rk4_loop, ())
        _prefetch.poll_free()
        assert calls == []  # the helper is starting: not free
        assert h.wait_for(0) is False  # its last word read: the core is free
        assert calls == ["busy"]
    finally:
        h.close()
    monkeypatch.setattr(_prefetch, "_helpers", [])
    _prefetch.when_free(lambda: calls.append("idle"))
    _prefetch.ahead(rk4_loop, ())  # no plan for these arguments: no helper
    assert calls == ["busy", "idle"]
