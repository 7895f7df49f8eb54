"""The numba cache directory follows the package source (no stale machine code)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import quadtrack
from quadtrack._cache import source_hash


def test_cache_dir_is_keyed_by_source_hash():
    assert quadtrack.NUMBA_CACHE_DIR.endswith(source_hash())
    assert source_hash() == source_hash()


def _python(code: str, env: dict, cwd=None) -> list[str]:
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=120, cwd=cwd)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


def test_user_cache_dir_is_used_and_keyed(tmp_path):
    env = {**os.environ, "QUADTRACK_NUMBA_CACHE": str(tmp_path / "c")}
    env.pop("NUMBA_CACHE_DIR", None)
    got = _python("import quadtrack; print(quadtrack.NUMBA_CACHE_DIR)", env)
    assert got == [str(tmp_path / "c" / source_hash())]


def test_empty_xdg_cache_home_means_unset(tmp_path):
    """XDG: an empty XDG_CACHE_HOME is treated as unset (never a relative ./quadtrack)."""
    env = {**os.environ, "XDG_CACHE_HOME": "", "HOME": str(tmp_path / "home")}
    env.pop("QUADTRACK_NUMBA_CACHE", None)
    got = _python("import quadtrack; print(quadtrack.NUMBA_CACHE_DIR)", env, cwd=tmp_path)
    assert got == [str(tmp_path / "home" / ".cache" / "quadtrack" / "numba" / source_hash())]
    assert not (tmp_path / "quadtrack").exists()


def test_importing_quadtrack_leaves_the_users_numba_cache_alone(tmp_path):
    """A user's own @njit(cache=True) function is cached where numba would cache it without
    quadtrack (its __pycache__), and numba.config.CACHE_DIR is untouched."""
    mod = tmp_path / "usermod.py"
    mod.write_text("from numba import njit\n\n@njit(cache=True)\ndef f(x):\n"
                   "    return 2.0 * x\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    env.pop("NUMBA_CACHE_DIR", None)
    got = _python("import quadtrack, numba, usermod; usermod.f(1.0); "
                  "print(repr(numba.config.CACHE_DIR))", env, cwd=tmp_path)
    assert got == ["''"]
    assert list((tmp_path / "__pycache__").glob("usermod.f-*.nbi"))
    assert not list(Path(quadtrack.NUMBA_CACHE_DIR).rglob("usermod*"))


def test_stale_cache_directories_are_pruned(tmp_path):
    from quadtrack._cache import STALE_DAYS, prune_stale

    root = tmp_path / "numba"
    for name, age_days in (("old", STALE_DAYS + 1), ("recent", 1), ("current", STALE_DAYS + 5)):
        d = root / name
        d.mkdir(parents=True)
        t = os.path.getmtime(d) - age_days * 86400
        os.utime(d, (t, t))
    removed = prune_stale(root, keep="current")
    assert removed == ["old"]
    assert sorted(p.name for p in root.iterdir()) == ["current", "recent"]


def test_unhashed_subpackages_hold_no_compiled_code():
    """Editing cli/ or studies/ does not recompile: they must define no compiled function and
    no module of compiled code may import them."""
    from quadtrack._cache import PACKAGE_DIR, UNHASHED, hashed_sources

    for sub in UNHASHED:
        for p in (PACKAGE_DIR / sub).rglob("*.py"):
            text = p.read_text()
            assert "@kernel" not in text and "njit" not in text and "@jit" not in text, p
    for p in hashed_sources():
        text = p.read_text()
        if "@kernel" not in text:
            continue
        for sub in UNHASHED:
            assert f"from .{sub}" not in text and f"from ..{sub}" not in text \
                and f"quadtrack.{sub}" not in text, (p, sub)


def test_compile_notice_says_it_when_numba_compiles_and_only_then(capsys):
    """The notice follows numba's own compile events: a cache miss is announced once, a
    function already compiled is not (whatever law or model the scenario flies)."""
    from numba import njit

    from quadtrack._cache import NOTICE, compile_notice

    @njit
    def twice(v):  # a fresh function: its first call compiles
        return 2.0 * v

    with compile_notice():
        assert twice(1.5) == 3.0
        assert twice(2.5) == 5.0  # same signature: no second compile, no second notice
    assert capsys.readouterr().err.count(NOTICE) == 1
    with compile_notice():
        assert twice(4.0) == 8.0  # compiled already
    assert NOTICE not in capsys.readouterr().err
    assert twice(3) == 6  # a compile outside the block says nothing
    assert NOTICE not in capsys.readouterr().err


def test_an_ideal_run_compiles_no_optional_model(tmp_path):
    """Compile only what the scenario flies: with a cold cache, the paper's ideal run
    compiles neither the motors, the environment (wind, aerodynamics, disturbances), the
    sensors nor the noise inputs, nor the law's zero-order-hold evaluation (it flies under
    continuous control), and not the other control laws. (The helper off: every compile
    is this process's, where the listener sees it.)"""
    env = {**os.environ, "QUADTRACK_NUMBA_CACHE": str(tmp_path / "c"), "QUADTRACK_PREFETCH": "0"}
    code = """
from numba.core import event
import quadtrack as qt
compiled = set()
class L(event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        compiled.add(f.__module__ + "." + f.__qualname__)
    def on_end(self, ev):
        pass
with event.install_listener("numba:compile", L()):
    res = qt.simulate(qt.Scenario.paper(duration=0.01))
assert res.status_name == "completed", res.status_name
print(" ".join(sorted(compiled)))
"""
    got = set(_python(code, env))
    assert "quadtrack.engines.fixed_step.rk4_loop" in got
    # the law (inlined into the loop) still compiles its γ+ on its own: the listener sees it
    assert "quadtrack.controllers.saturation.gamma_plus" in got
    # kernels compiled on their own (not inlined) by what an optional model flies
    for name in ("model.motors.motor_derivative", "model.motors.motor_command",
                 "model.wind.wind_velocity", "model.disturbances.disturbance_at",
                 "model.sensors.measurement_noise_wide", "model.noise_inputs.draw_sensors_run",
                 "model.noise_inputs.refresh_noise", "engines.fixed_step.tick_measurement",
                 "model.wind.dryden_derivative", "model.aerodynamics.rotor_aero",
                 "controllers.paper.paper_law_held"):
        assert "quadtrack." + name not in got, name
    assert not [g for g in got if ".geometric." in g or ".pid." in g or ".fullstate." in g]


_EXEC_LAW = '''
import sys
import numpy as np
from numba import njit
import quadtrack as qt
if sys.argv[1] == "shift":  # one more numba function first: numba's ids of later ones move
    njit(lambda v: v + 1.0)(1.0)
SRC = """
from numba import njit
@njit
def lift(t, y, xc, ref, veh, p, u, dxc):
    u[0] = veh[0] * veh[1] * (1.0 + p[0] * (y[2] - ref[2, 0]))
    u[1] = u[2] = u[3] = 0.0
"""
ns = {"__name__": "__nowhere__"}  # a namespace no module of sys.modules holds
exec(compile(SRC, "<law>", "exec"), ns)
law = qt.CompiledController(ns["lift"], params=np.array([0.1]))
r = qt.simulate(qt.Scenario.paper(duration=0.2).with_(controller=law, engine="adaptive"))
print(r.status_name, repr(float(r.x[-1, 2])))
'''


def test_a_law_from_a_namespace_no_module_holds_is_not_loaded_from_a_stale_cache(tmp_path):
    """A law defined by ``exec`` in a namespace that is no importable module: its engine
    kernels are not written to the disk cache (numba would, and a later process whose numba
    ids differ failed to rebuild them: ``ModuleNotFoundError: No module named
    '<dynamic>'``); every process compiles them and flies the same run."""
    env = {**os.environ, "QUADTRACK_NUMBA_CACHE": str(tmp_path / "c")}
    script = tmp_path / "law.py"
    script.write_text(_EXEC_LAW)
    runs = []
    for mode in ("plain", "shift", "shift"):
        out = subprocess.run([sys.executable, str(script), mode], env=env, capture_output=True,
                             text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        assert "Traceback" not in out.stderr and "could not load" not in out.stderr
        runs.append(out.stdout.split())
    assert runs[0][0] == "completed" and runs[0] == runs[1] == runs[2]


def test_a_cache_entry_that_cannot_be_loaded_is_compiled_again_with_a_word(tmp_path):
    """A damaged cache file of a quadtrack function is a cache miss said on stderr: the
    function is compiled again and returns the right value, no traceback."""
    env = {**os.environ, "QUADTRACK_NUMBA_CACHE": str(tmp_path / "c")}
    code = ("import math; from quadtrack.mathfn import _poly8 as f; "
            "print(repr(f(0.5, 0.25, 0.0625, 0.00390625, 1.0, 2.0, 0, 0, 0, 0, 0, 0, 0)))")
    assert _python(code, env) == ["2.0"]
    data = list((tmp_path / "c").rglob("mathfn._poly8-*.nbc"))
    assert data
    for d in data:
        d.write_bytes(b"not a pickle")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["2.0"]
    assert "could not load the cached machine code of _poly8" in out.stderr
    assert "Traceback" not in out.stderr
