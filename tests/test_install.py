"""quadtrack as a user gets it: built from the checkout into an sdist and a wheel, installed
(not editable) into a fresh venv, and run from a directory outside the checkout.

The venv's dependencies come from a wheelhouse (``$XDG_CACHE_HOME/quadtrack-test-wheels``,
default ``~/.cache``), pinned to the versions of the environment running the tests, so they
are downloaded once and installed offline (``--no-index``) afterwards. The fast tests check
the metadata, the files shipped and the command's behaviour on a closed pipe.
"""

from __future__ import annotations

import contextlib
import csv
import email.parser
import fcntl
import importlib.metadata
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import tarfile
import time
import tomllib
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

import quadtrack
from quadtrack import _version

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "quadtrack"
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
EXTRAS = {  # optional extras and a module each must make importable
    "control": ["control"],
    "gym": ["gymnasium"],
    "dask": ["dask", "distributed"],
    "data": ["pandas", "pyarrow", "xarray"],
}
#: what the test's own environment must not leak into a user's process
LEAKY = ("PYTHONPATH", "PYTHONHOME", "PYTHONUNBUFFERED", "PYTHONSTARTUP", "VIRTUAL_ENV")
NOISE = ("Traceback", "Exception ignored", "BrokenPipeError")
SHORT_SCENARIO = 'extends = "paper.toml"\n\n[simulation]\nduration = 1.0\n'


def user_env(**extra: str) -> dict[str, str]:
    """The environment of a user's shell: stdout into a pipe is block-buffered (no
    PYTHONUNBUFFERED), no PYTHONPATH pointing into the checkout."""
    env = {k: v for k, v in os.environ.items() if k not in LEAKY}
    env.update(extra)
    return env


def strict_json(text: str) -> object:
    """json.loads that rejects NaN and ±Infinity (not JSON, though Python writes them)."""

    def reject(token: str) -> None:
        raise ValueError(f"non-standard JSON constant {token}")

    return json.loads(text, parse_constant=reject)


def run(cmd: list[str | Path], *, cwd: Path, env: dict[str, str] | None = None,
        timeout: float = 600.0) -> subprocess.CompletedProcess[str]:
    """Run a command, capturing text output, stdin closed."""
    return subprocess.run([str(c) for c in cmd], cwd=cwd, env=env or user_env(), text=True,
                          capture_output=True, stdin=subprocess.DEVNULL, timeout=timeout)


def ok(r: subprocess.CompletedProcess[str]) -> subprocess.CompletedProcess[str]:
    """``r``, asserting it exited 0 (the message shows the command and its output)."""
    assert r.returncode == 0, (f"{' '.join(r.args)} exited {r.returncode}\n"
                               f"--- stdout\n{r.stdout[-3000:]}\n--- stderr\n{r.stderr[-3000:]}")
    return r


def closed_pipe(cmd: list[str | Path], cwd: Path, env: dict[str, str]) -> tuple[int, str]:
    """Run ``cmd`` with stdout a pipe whose reader has already gone (``… | head`` after
    head exited): (exit code, stderr). Deterministic, unlike a real ``head``."""
    r, w = os.pipe()
    try:
        p = subprocess.Popen([str(c) for c in cmd], cwd=cwd, env=env, stdout=w,
                             stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
    finally:
        os.close(w)
        os.close(r)
    _, err = p.communicate(timeout=300)
    return p.returncode, err


def dev_command() -> list[str]:
    """The ``quadtrack`` console script of the environment running the tests."""
    script = Path(sys.executable).parent / "quadtrack"
    return [str(script)] if script.exists() else [sys.executable, "-m", "quadtrack"]


# ---------------------------------------------------------------------------- metadata


def test_version_is_single_sourced():
    """pyproject reads the version from quadtrack/_version.py; the package and its installed
    metadata agree with it."""
    assert "version" not in PYPROJECT["project"]
    assert "version" in PYPROJECT["project"]["dynamic"]
    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"] == {
        "attr": "quadtrack._version.__version__"}
    assert quadtrack.__version__ == _version.__version__
    assert importlib.metadata.version("quadtrack") == _version.__version__


def test_optional_extras_are_declared_and_installed_with_the_tests():
    extras = PYPROJECT["project"]["optional-dependencies"]
    assert set(EXTRAS) <= set(extras)
    test = " ".join(extras["test"])
    assert all(name in test for name in EXTRAS), "the test extra pulls every optional extra"
    for extra, modules in EXTRAS.items():
        for module in modules:
            assert importlib.util.find_spec(module) is not None, (
                f"{module} (extra {extra!r}) is not installed: pip install -e '.[test]'")


# ------------------------------------------------------------------- broken pipes (dev)


@pytest.mark.parametrize("args", [["--help"], ["--version"], ["validate", "paper.toml"]],
                         ids=["help", "version", "validate"])
def test_closed_pipe_exits_quietly(args: list[str], tmp_path: Path):
    """``quadtrack … | head``: the reader going away is not an error (no traceback, no
    'Exception ignored' from Python's flush of stdout at exit, exit code 0)."""
    for cmd in (dev_command(), [sys.executable, "-m", "quadtrack"]):
        code, err = closed_pipe([*cmd, *args], tmp_path, user_env())
        assert code == 0 and not any(n in err for n in NOISE), (cmd, args, code, err)


def test_head_of_the_help_through_a_shell_pipe(tmp_path: Path):
    cmd = " ".join(dev_command())
    r = ok(run(["bash", "-c", f"set -o pipefail; {cmd} --help | head -n 1; "
                f"{cmd} validate paper.toml | head -c 1"], cwd=tmp_path))
    assert r.stdout.startswith("usage: quadtrack")
    assert not any(n in r.stderr for n in NOISE), r.stderr


# --------------------------------------------------------------------- sdist and wheel


@dataclass
class Built:
    """The sdist and the wheel built from it, and how long that took."""

    sdist: Path
    wheel: Path
    seconds: float


def _ignore(directory: str, names: list[str]) -> set[str]:
    """What a build of the checkout must not see: VCS, venvs, caches, outputs."""
    skip = {".git", ".venv", "venv", "out", "build", "dist", "__pycache__", ".pytest_cache",
            ".ruff_cache", ".hypothesis", ".mypy_cache"}
    return {n for n in names if n in skip or n.endswith((".egg-info", ".nbi", ".nbc", ".pyc"))}


def _setuptools_ok() -> bool:
    try:
        major = int(importlib.metadata.version("setuptools").split(".")[0])
    except (importlib.metadata.PackageNotFoundError, ValueError):
        return False
    return major >= 77


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Built:
    """sdist of a copy of the checkout (the build writes egg-info and build/ next to the
    sources), then the wheel from that sdist, as pip builds it for a user: no network."""
    if importlib.util.find_spec("pip") is None:
        pytest.skip("pip is not available to build and install a wheel")
    if not _setuptools_ok():
        pytest.skip("setuptools>=77 is needed to build without network "
                    "(pip install -e '.[test]' installs it)")
    tmp = tmp_path_factory.mktemp("build")
    src = tmp / "quadtrack-src"
    t0 = time.perf_counter()
    shutil.copytree(ROOT, src, symlinks=True, ignore=_ignore)
    dist = tmp / "dist"
    ok(run([sys.executable, "-c", "import sys; from setuptools import build_meta; "
            "build_meta.build_sdist(sys.argv[1])", dist], cwd=src))
    (sdist,) = dist.glob("quadtrack-*.tar.gz")
    wheels = tmp / "wheels"
    ok(run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
            "--no-build-isolation", "--wheel-dir", wheels, sdist], cwd=tmp))
    (wheel,) = wheels.glob("quadtrack-*.whl")
    return Built(sdist, wheel, time.perf_counter() - t0)


def test_wheel_ships_the_package_its_data_and_metadata(built: Built):
    version = _version.__version__
    info = f"quadtrack-{version}.dist-info"
    with zipfile.ZipFile(built.wheel) as z:
        names = set(z.namelist())
        meta = email.parser.Parser().parsestr(z.read(f"{info}/METADATA").decode())
        entry_points = z.read(f"{info}/entry_points.txt").decode()
        licence = z.read(f"{info}/licenses/LICENSE").decode()
    assert built.wheel.name == f"quadtrack-{version}-py3-none-any.whl"
    assert {n.split("/")[0] for n in names} == {"quadtrack", info}, "nothing else at top level"
    sources = {f"quadtrack/{p.relative_to(PACKAGE).as_posix()}" for p in PACKAGE.rglob("*.py")}
    assert sources <= names, sorted(sources - names)
    scenarios = {f"quadtrack/scenarios/{p.name}" for p in (PACKAGE / "scenarios").glob("*.toml")}
    assert {"quadtrack/scenarios/paper.toml", "quadtrack/scenarios/circle_rigid.toml"} <= scenarios
    assert scenarios <= names, sorted(scenarios - names)
    assert "quadtrack/py.typed" in names
    assert "MIT License" in licence and "Copyright (c) 2026 the quadtrack authors" in licence
    assert "quadtrack = quadtrack.cli:console" in entry_points
    assert meta["Name"] == "quadtrack" and meta["Version"] == version
    assert meta["License-Expression"] == "MIT"
    assert meta["Requires-Python"] == PYPROJECT["project"]["requires-python"]
    assert meta["Description-Content-Type"] == "text/markdown"
    assert meta.get_payload().strip() == (ROOT / "README.md").read_text().strip()
    assert "Typing :: Typed" in meta.get_all("Classifier")
    assert meta["Keywords"]
    assert set(EXTRAS) | {"test"} <= set(meta.get_all("Provides-Extra"))


def test_sdist_carries_what_the_wheel_and_the_tests_are_built_from(built: Built):
    top = built.sdist.name.removesuffix(".tar.gz")
    with tarfile.open(built.sdist) as t:
        names = {n.removeprefix(f"{top}/") for n in t.getnames()}
    for need in ("PKG-INFO", "pyproject.toml", "README.md", "LICENSE",
                 "src/quadtrack/_version.py", "src/quadtrack/py.typed",
                 "src/quadtrack/scenarios/paper.toml", "tests/conftest.py",
                 "scripts/derive_design_terms.py"):
        assert need in names, need
    assert not any("__pycache__" in n or n.endswith((".pyc", ".nbi")) for n in names)


# ------------------------------------------------------------------------- the install


def wheelhouse() -> Path:
    """Where the dependency wheels are kept between runs (one folder per Python)."""
    xdg = os.environ.get("XDG_CACHE_HOME") or ""
    base = Path(xdg) if xdg.strip() and Path(xdg).is_absolute() else Path.home() / ".cache"
    return base / "quadtrack-test-wheels" / f"py{sys.version_info[0]}{sys.version_info[1]}"


def normalize(name: str) -> str:
    """A distribution's name as PEP 503 compares them."""
    return re.sub(r"[-_.]+", "-", name).lower()


def pins() -> dict[str, str]:
    """Normalized name → version of every distribution of the running environment."""
    out: dict[str, str] = {}
    for d in importlib.metadata.distributions():
        name = normalize(d.metadata["Name"] or "")
        if name and name not in ("quadtrack", "pip", "setuptools"):
            out.setdefault(name, d.version)
    return out


@contextlib.contextmanager
def locked(directory: Path) -> Iterator[None]:
    """One test run at a time fills or prunes the wheelhouse."""
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / ".lock", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def prune(directory: Path, keep: dict[str, str]) -> None:
    """Remove wheels of versions the running environment no longer has."""
    for w in directory.glob("*.whl"):
        name, version = w.name.split("-")[:2]
        if keep.get(normalize(name)) != version:
            w.unlink(missing_ok=True)


def install(wheel: Path, venv: Path, timings: dict[str, float]) -> Path:
    """A fresh venv with ``wheel`` and its dependencies installed, non-editable; returns its
    bin directory. The dependencies come from the wheelhouse, which is filled (by pip, with
    its cache) only when it lacks a pinned version."""
    t0 = time.perf_counter()
    r = run([sys.executable, "-m", "venv", venv], cwd=venv.parent)
    if r.returncode != 0:
        pytest.skip(f"cannot create a venv with pip here: {r.stderr.strip()[-500:]}")
    timings["venv"] = time.perf_counter() - t0
    house, keep = wheelhouse(), pins()
    constraints = venv.parent / "constraints.txt"
    constraints.write_text("".join(f"{n}=={v}\n" for n, v in sorted(keep.items())))
    py = venv / "bin" / "python"
    cmd = [py, "-m", "pip", "install", "--quiet", "--no-index", "--find-links", house,
           "--constraint", constraints, wheel]
    with locked(house):
        t0 = time.perf_counter()
        r = run(cmd, cwd=venv.parent)
        if r.returncode != 0:  # first run, or new dependency versions: fill the wheelhouse
            ok(run([sys.executable, "-m", "pip", "wheel", "--quiet", "--wheel-dir", house,
                    "--constraint", constraints, wheel], cwd=venv.parent))
            for w in house.glob("quadtrack-*.whl"):
                w.unlink()
            timings["wheelhouse fill"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            ok(run(cmd, cwd=venv.parent))
        timings["pip install"] = time.perf_counter() - t0
        prune(house, keep)
    return venv / "bin"


@pytest.fixture
def scratch(tmp_path: Path) -> Iterator[Path]:
    """tmp_path, less the venv (~600 MB) and the compiled code afterwards: pytest keeps the
    temporary folders of the last three sessions."""
    yield tmp_path
    for name in ("venv", "numba"):
        shutil.rmtree(tmp_path / name, ignore_errors=True)


@pytest.mark.slow
def test_installed_wheel_works_from_any_directory(built: Built, scratch: Path):
    """pip install of the wheel (no -e), then the command and the library from elsewhere:
    packaged scenarios by name, extends by packaged name, a local file before a packaged
    one, the version, help, a run (cold compile, then cached), a batch, strict outputs."""
    timings = {"sdist + wheel": built.seconds}
    bin_ = install(built.wheel, scratch / "venv", timings)
    py, qt = bin_ / "python", bin_ / "quadtrack"
    home = scratch / "elsewhere"
    home.mkdir()
    assert not (home / "paper.toml").exists()
    env = user_env(QUADTRACK_NUMBA_CACHE=str(scratch / "numba"))  # a cold cache
    version = importlib.metadata.version("quadtrack")

    def step(name: str, *cmd: str | Path, cwd: Path = home) -> subprocess.CompletedProcess[str]:
        t0 = time.perf_counter()
        r = ok(run(list(cmd), cwd=cwd, env=env))
        timings[name] = time.perf_counter() - t0
        return r

    # the installed package, not the checkout
    r = step("import", py, "-c", "import importlib.metadata as m, json, sysconfig, quadtrack; "
             "print(json.dumps([quadtrack.__file__, quadtrack.__version__, "
             "m.version('quadtrack'), sysconfig.get_paths()['purelib']]))")
    file, pkg_version, meta_version, purelib = json.loads(r.stdout)
    print(f"installed quadtrack: {file}")
    assert Path(file).resolve().is_relative_to(Path(purelib).resolve()), (file, purelib)
    assert not Path(file).resolve().is_relative_to(ROOT), file
    assert pkg_version == meta_version == version == _version.__version__

    assert step("--version", qt, "--version").stdout.strip() == f"quadtrack {version}"
    assert ok(run([py, "-m", "quadtrack", "--version"], cwd=home, env=env)).stdout.strip() \
        == f"quadtrack {version}"
    help_text = step("python -m quadtrack --help", py, "-m", "quadtrack", "--help").stdout
    assert help_text.startswith("usage: quadtrack")
    assert all(c in help_text for c in ("run", "validate", "batch", "reproduce"))
    assert step("validate", qt, "validate", "paper.toml").stdout.startswith("paper.toml: valid")

    # a file path wins over the packaged scenario of the same name
    local = home / "local"
    local.mkdir()
    (local / "paper.toml").write_text('name = "mine"\n\n[simulation]\nduration = 1.0\n')
    assert "(mine:" in step("validate local file", qt, "validate", "paper.toml",
                            cwd=local).stdout

    # a user's scenario extending a packaged one by name; the first run compiles
    (home / "short.toml").write_text(SHORT_SCENARIO)
    cold = step("run (cold compile)", qt, "run", "short.toml", "--out", "o", "--no-figures")
    assert "compiling" in cold.stderr, cold.stderr
    m = strict_json((home / "o" / "metrics.json").read_text())
    assert m["status"] == "completed" and m["t_end"] == pytest.approx(1.0), m
    assert len((home / "o" / "timeseries.csv").read_text().splitlines()) == 1 + 101

    # a second process loads the compiled code from the cache: no notice, and fast
    warm = step("run paper.toml (cached)", qt, "run", "paper.toml", "--out", "p",
                "--no-figures")
    assert "compiling" not in warm.stderr, warm.stderr
    m = strict_json((home / "p" / "metrics.json").read_text())
    assert m["status"] == "completed" and m["t_end"] == pytest.approx(40.0), m

    step("batch", qt, "batch", "circle_rigid.toml", "--samples", "4", "--vary",
         "simulation.duration=1", "--out", "b", "--no-progress")
    with open(home / "b" / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and all(r["status"] == "completed" for r in rows), rows
    summary = strict_json((home / "b" / "summary.json").read_text())
    assert summary["runs"] == 4 and summary["status_counts"]["completed"] == 4, summary

    print("timings [s]: " + ", ".join(f"{k} {v:.1f}" for k, v in timings.items()))

    # `quadtrack … | head` with the reader gone: quiet, exit code 0
    code, err = closed_pipe([qt, "validate", "paper.toml"], home, env)
    assert code == 0 and not any(n in err for n in NOISE), (code, err)
