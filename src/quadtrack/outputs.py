"""Writing results to disk without ever leaving a half-written or stale file behind.

* Every file is written under a temporary name in its directory and renamed into place
  (:func:`atomic_path`), so a reader sees the old file or the new one, never a truncated
  one; ``timeseries.csv`` streams into ``timeseries.csv.partial`` while the run goes on.
* JSON files are strict (:func:`write_json`): NaN and ±inf become ``null``.
* An output directory remembers what quadtrack wrote into it (``.quadtrack-manifest.json``);
  a rerun into it removes the files of the previous run that it did not write again
  (stale figures, ``series/run_*.csv``), and the manifest says ``"state": "writing"``
  until the new set is complete. Files quadtrack did not write are never touched.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from .analysis import metrics
from .results import CSVLog, SimulationResult
from .validation import ConfigError

MANIFEST = ".quadtrack-manifest.json"


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars/arrays turned into Python values and non-finite floats into
    None, so ``json.dumps(..., allow_nan=False)`` accepts it."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _umask() -> int:
    """The process's umask (read by setting it and setting it back, once: os.umask is
    process-wide, so it is not read again while other threads may create files)."""
    global _UMASK
    if _UMASK is None:
        _UMASK = os.umask(0o022)
        os.umask(_UMASK)
    return _UMASK


_UMASK: int | None = None


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed to ``path``, with the
    permissions a plainly created file would have (0666 less the umask: mkstemp's 0600
    would hide results from the group on a shared file system)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if tmp_path.exists():  # a writer may have replaced it; chmod what will be renamed
            os.chmod(tmp_path, 0o666 & ~_umask())
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def write_json(path: str | Path, obj: Any) -> Path:
    """Strict JSON (no NaN/inf), atomically."""
    text = json.dumps(jsonable(obj), indent=2, allow_nan=False) + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def check_output_dir(out: str | Path) -> Path:
    """The output directory, created if needed; a ConfigError naming ``--out`` if it cannot
    be one (empty, a file, not writable)."""
    if str(out).strip() == "":
        raise ConfigError("--out must name a directory, got an empty string")
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"--out {p}: exists and is not a directory")
    try:
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".quadtrack-probe.", dir=p)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(f"--out {p}: cannot write there ({exc.strerror or exc})") from exc
    return p


class OutputDir:
    """An output directory whose files are tracked (see the module docstring)."""

    def __init__(self, out: str | Path) -> None:
        self.path = check_output_dir(out)
        self.manifest = self.path / MANIFEST
        self.previous = self._read_manifest()
        self.written: list[str] = []
        write_json(self.manifest, {"state": "writing", "files": sorted(self.previous)})

    def _read_manifest(self) -> set[str]:
        try:
            files = json.loads(self.manifest.read_text()).get("files", [])
        except (OSError, ValueError, AttributeError):
            return set()
        return {f for f in files if isinstance(f, str) and ".." not in Path(f).parts}

    def file(self, name: str) -> Path:
        """Path of an output file (``series/run_00001.csv`` too), recorded as written."""
        p = self.path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if name not in self.written:
            self.written.append(name)
        return p

    def save_figures(self, figs) -> list[str]:
        """Each figure of ``figs`` (name → Figure) saved as ``<name>.png`` here, recorded as
        written (:func:`quadtrack.plots.save_all`: on two cores); returns the file names."""
        from .plots import save_all

        names = [f"{key}.png" for key in figs]
        save_all([(fig, self.file(name)) for fig, name in zip(figs.values(), names, strict=True)])
        return names

    def finish(self) -> None:
        """Remove the previous run's files this run did not write; mark the set complete."""
        for name in self.previous - set(self.written):
            with contextlib.suppress(OSError):
                (self.path / name).unlink()
        for name in {str(Path(n).parent) for n in self.previous} - {"."}:
            with contextlib.suppress(OSError):
                (self.path / name).rmdir()  # only if now empty
        write_json(self.manifest, {"state": "complete", "files": sorted(self.written)})


def run_metrics(result: SimulationResult, extra: dict | None = None) -> dict:
    """metrics.json content: the metrics, the message, the scenario description."""
    m = metrics(result)
    m["message"] = result.message
    m["scenario"] = result.info
    if extra:
        m.update(extra)
    return m


def run_figure_set(result: SimulationResult) -> dict:
    """The figures of a run, name → Figure: those of any scenario (x-y and 3-D paths
    against the reference, errors, attitude, rotor speeds against their limits, wrench)
    and, for the paper's reference (eq 19), the paper's Figs. 2-6 first."""
    from . import plots

    figs = plots.run_figures(result)
    if result.info.get("reference", {}).get("type") == "paper":
        figs = {**plots.paper_figures(result), **figs}
    return figs


def write_figures(result: SimulationResult, out: OutputDir, worker=None) -> list[str]:
    """Save :func:`run_figure_set` into ``out``; returns the file names. With a
    :mod:`figure worker <quadtrack._figure_worker>` started before the run, the worker
    draws them; if it fails, this process does."""
    if worker is not None:
        names = worker.draw(result, out.path)
        if names is not None:
            for name in names:
                out.file(name)
            return names
    return out.save_figures(run_figure_set(result))


def write_run(result: SimulationResult, outdir: str | Path | OutputDir, *, figures: bool = True,
              extra: dict | None = None, csv_written: bool = False, worker=None) -> dict:
    """Write ``result`` into ``outdir`` (timeseries.csv unless ``csv_written``, metrics.json,
    figures, drawn by ``worker`` if given: :func:`write_figures`); returns the metrics dict
    written to metrics.json."""
    out = outdir if isinstance(outdir, OutputDir) else OutputDir(outdir)
    if csv_written:
        out.file("timeseries.csv")
    else:
        result.to_csv(out.file("timeseries.csv"))
    m = run_metrics(result, extra)
    if figures:
        m["figures"] = write_figures(result, out, worker)
    write_json(out.file("metrics.json"), m)
    out.finish()
    return m


def simulate_to_directory(scenario, outdir: str | Path, *, engine: str | None = None,
                          figures: bool = True, force: bool = False) -> tuple[SimulationResult,
                                                                               dict]:
    """Run ``scenario`` and write its outputs; the compiled engine streams timeseries.csv to
    disk as it runs (bounded memory whatever the duration). With ``figures``, a figure
    worker is forked first where it can be (:mod:`quadtrack._figure_worker`: matplotlib
    imported beside the run)."""
    from . import _figure_worker, _prefetch
    from .engines import run_adaptive, run_rk4

    out = OutputDir(outdir)
    eng = engine or scenario.engine
    if eng == "rk4" and not force:
        scenario.check_budget("rk4", stream=True)
    with _figure_worker.start() if figures else contextlib.nullcontext() as worker:
        if worker is not None and eng == "rk4":  # imports once a first compile leaves
            _prefetch.when_free(worker.go)     # the second core (at once if cached)
        elif worker is not None:
            worker.go()
        if eng == "rk4":
            with CSVLog(out.file("timeseries.csv"), scenario.controller.state_names,
                        scenario.reference) as log:
                res = run_rk4(scenario, force=True, sink=log)
            m = write_run(res, out, figures=figures, csv_written=True, worker=worker)
        else:
            res = run_adaptive(scenario, force=force)
            m = write_run(res, out, figures=figures, worker=worker)
    return res, m
