"""Running a study: the design cut into chunks, each chunk a compiled batch, results on disk
as each chunk lands, resumable.

:func:`run_sweep` runs a :class:`~quadtrack.studies.designs.Design` over a base scenario,
here (each chunk one :func:`quadtrack.engines.run_batch` on all cores) or on a Dask cluster
(:mod:`quadtrack.studies.cluster`: each chunk a batch on one worker). Either way:

* the design's values are generated per chunk (bounded memory at any N); a chunk's runs are
  built and run by :func:`compute_chunk`, and its rows land in ``DIR/chunks/chunk_NNNNNN.parquet``
  (atomically) as soon as it finishes;
* ``DIR/manifest.json`` (rewritten atomically as each chunk lands) holds the definition, its
  fingerprint and the finished chunks; ``resume=True`` runs only the chunks not finished (a
  study of another definition in DIR is an error, never silently mixed in);
* when every chunk is in, they are combined, each run exactly once
  (:func:`~quadtrack.studies.tables.combine_chunks`), into ``runs.parquet`` and ``runs.csv``,
  the design's Dataset ``study.nc``, the strict-JSON ``summary.json`` and the figures;
* Ctrl-C stops at the end of the current chunk (locally) or cancels the chunks in flight
  (Dask); what landed stays, ``summary.json`` says how far it got, ``resume=True`` finishes.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _interrupt
from ..validation import ConfigError
from .designs import Design, DesignScenarios, DictBuilder, builder_for, check_design
from .tables import (
    DATASET_MAX_RUNS,
    Summary,
    combine_chunks,
    run_table,
    to_dataset,
    write_netcdf,
    write_parquet,
)

MANIFEST = "manifest.json"
CHUNKS = "chunks"
FORMAT = "quadtrack-study/1"
#: Chunk sizes chosen by default: about 16 chunks, between these bounds [runs].
CHUNK_MIN, CHUNK_MAX = 64, 4096
#: Figures are drawn from the combined table up to this many runs.
FIGURE_MAX_RUNS = DATASET_MAX_RUNS


def default_chunk(n: int, workers: int = 1) -> int:
    """Runs per chunk: ~16 chunks per worker's share, clamped to [CHUNK_MIN, CHUNK_MAX]."""
    return int(min(CHUNK_MAX, max(CHUNK_MIN, math.ceil(n / (16 * max(workers, 1))))))


def chunk_file(cid: int) -> str:
    return f"{CHUNKS}/chunk_{cid:06d}.parquet"


def chunk_bounds(cid: int, chunk: int, n: int) -> tuple[int, int]:
    return cid * chunk, min(n, (cid + 1) * chunk)


def fault_point(fault_dir: str | None, cid: int) -> None:
    """Test-only fault injection: if ``fault_dir/kill-<cid>`` exists, the first process to
    claim it (an atomic rename) exits at once, as a killed worker would. Never active unless
    a test passes ``fault_dir``."""
    if not fault_dir:
        return
    flag = Path(fault_dir) / f"kill-{cid}"
    try:
        os.rename(flag, flag.with_name(f"fired-{cid}-{os.getpid()}"))
    except OSError:
        return
    os._exit(17)


def compute_chunk(builder: Callable, values: dict[str, np.ndarray], levels: np.ndarray, lo: int,
                  *, inner_chunk: int = 256, force: bool = False, threads: int | None = None,
                  fault_dir: str | None = None, cid: int = -1):
    """Runs lo.. of a design (their columns ``values``) as one compiled batch; the chunk's
    per-run DataFrame, or None if Ctrl-C stopped it before the end."""
    from ..engines import run_batch

    fault_point(fault_dir, cid)
    if threads is not None:
        import numba

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    seq = DesignScenarios(builder, values, levels, lo)
    res = run_batch(seq, chunk=inner_chunk, force=force)
    if not res.complete:
        return None
    return run_table(res, values, lo)


def _ranges(ids: list[int]) -> list[list[int]]:
    """Sorted chunk ids as [first, last] ranges (a compact manifest at any N)."""
    out: list[list[int]] = []
    for i in sorted(ids):
        if out and i == out[-1][1] + 1:
            out[-1][1] = i
        else:
            out.append([i, i])
    return out


def _unranges(r: list) -> set[int]:
    return {i for a, b in r for i in range(int(a), int(b) + 1)}


def base_fingerprint(builder: Any) -> str:
    """A hash of what the runs are made from (the resolved scenario dicts)."""
    if isinstance(builder, DictBuilder):
        text = json.dumps(builder.bases, sort_keys=True, default=str)
    else:
        fn = getattr(builder, "fn", builder)
        text = f"{getattr(fn, '__module__', '')}.{getattr(fn, '__qualname__', repr(fn))}"
    return hashlib.sha1(text.encode()).hexdigest()[:12]


@dataclass
class StudyResult:
    """What a sweep did: where, how many runs and chunks, whether it is complete."""

    out: Path
    runs: int
    complete: bool
    chunks: int
    chunks_run: list[int] = field(default_factory=list)
    chunks_resumed: int = 0
    wall_time_s: float = 0.0
    summary: dict = field(default_factory=dict)
    files: list[str] = field(default_factory=list)


class Manifest:
    """DIR/manifest.json: the definition, its fingerprint, the finished chunks (atomic)."""

    def __init__(self, path: Path, definition: dict, fingerprint: str, runs: int, chunk: int
                 ) -> None:
        self.path = path
        self.data = {"format": FORMAT, "state": "running", "fingerprint": fingerprint,
                     "runs": runs, "chunk": chunk, "chunks": math.ceil(runs / chunk) if runs
                     else 0, "done": [], "definition": definition}
        self.done: set[int] = set()

    @staticmethod
    def read(path: Path) -> dict | None:
        try:
            d = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        return d if isinstance(d, dict) and d.get("format") == FORMAT else None

    def write(self, state: str | None = None) -> None:
        from ..outputs import write_json

        if state:
            self.data["state"] = state
        self.data["done"] = _ranges(list(self.done))
        self.data["updated"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        write_json(self.path, self.data)


def _local_chunks(builder, design: Design, pending: list[int], chunk: int, *, inner_chunk: int,
                  force: bool, **_: Any) -> Iterator[tuple[int, Any]]:
    """Run the pending chunks here, one after the other (each on all cores)."""
    n = len(design)
    for cid in pending:
        lo, hi = chunk_bounds(cid, chunk, n)
        df = compute_chunk(builder, design.values(lo, hi), design.level_index(lo, hi), lo,
                           inner_chunk=inner_chunk, force=force, cid=cid)
        if df is None:  # Ctrl-C inside the batch: this chunk is not finished
            return
        yield cid, df
        if _interrupt.requested():
            return


def run_sweep(design: Design, base: Any, out: str | Path, *, chunk: int | None = None,
              resume: bool = False, client: Any = None, progress: bool = True,
              force: bool = False, inner_chunk: int = 256, name: str | None = None,
              figures: bool = True, metric: str = "e_pos_last_10s_max", csv: bool = True,
              scenario_label: str | None = None, retries: int = 3,
              fault_dir: str | None = None,
              on_chunk: Callable[[int, Any], None] | None = None) -> StudyResult:
    """Run every run of ``design`` over ``base`` into ``out`` (see the module docstring).

    ``base``: a scenario file or packaged name, a scenario dict, or ``fn(row) -> Scenario``.
    ``client``: a ``dask.distributed.Client`` to run the chunks on (None: here).
    ``chunk``: runs per chunk (default :func:`default_chunk`); a resumed study keeps its own.
    ``on_chunk(cid, df)``: called as each chunk lands (after it is on disk).
    ``fault_dir``: test-only fault injection (:func:`fault_point`).
    """
    from ..outputs import OutputDir, write_json

    t0 = time.perf_counter()
    builder = builder_for(base, design, name)
    check_design(design, builder)
    n = len(design)
    workers = 1
    if client is not None:
        from .cluster import total_threads

        workers = max(1, total_threads(client))
    out_dir = OutputDir(out)
    mpath = out_dir.path / MANIFEST
    fingerprint = f"{design.fingerprint()}-{base_fingerprint(builder)}"
    previous = Manifest.read(mpath)
    definition = {"scenario": scenario_label or (str(base) if isinstance(base, str | Path)
                                                 else getattr(builder, "name", "python")),
                  "design": design.describe()}
    resumed: set[int] = set()
    if resume and previous is not None:
        if previous.get("fingerprint") != fingerprint or previous.get("runs") != n:
            raise ConfigError(f"--resume: {out_dir.path} holds a study of another definition "
                              f"(fingerprint {previous.get('fingerprint')}, this one "
                              f"{fingerprint}); drop --resume to start afresh there, or choose "
                              f"another --out")
        chunk = int(previous["chunk"])
        resumed = {c for c in _unranges(previous.get("done", []))
                   if (out_dir.path / chunk_file(c)).exists()}
    elif previous is not None:
        # a fresh start: the previous study's chunks would be stale
        for c in _unranges(previous.get("done", [])):
            with contextlib.suppress(OSError):
                (out_dir.path / chunk_file(c)).unlink()
    if chunk is None:
        chunk = default_chunk(n, workers)
    if isinstance(chunk, bool) or not isinstance(chunk, int | np.integer) or chunk < 1:
        raise ConfigError(f"--chunk must be an integer >= 1, got {chunk!r}")
    # results of a previous session are stale until combined again
    stale = {n_ for n_ in out_dir.previous if not n_.startswith(f"{CHUNKS}/")}
    for f in stale | {"runs.parquet", "runs.csv", "study.nc", "summary.json"}:
        if f != MANIFEST:
            with contextlib.suppress(OSError):
                (out_dir.path / f).unlink()
    (out_dir.path / CHUNKS).mkdir(exist_ok=True)
    manifest = Manifest(mpath, definition, fingerprint, n, int(chunk))
    manifest.done = set(resumed)
    manifest.write()
    nchunks = manifest.data["chunks"]
    pending = [c for c in range(nchunks) if c not in resumed]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=nchunks, initial=len(resumed), unit="chunk", desc="sweep",
                   file=sys.stderr, leave=True)
    ran: list[int] = []
    runs_done = 0
    t_run = time.perf_counter()
    executor = _local_chunks
    if client is not None:
        from .cluster import dask_chunks

        executor = dask_chunks
    try:
        with _interrupt.deferred():
            for cid, df in executor(builder, design, pending, int(chunk), inner_chunk=inner_chunk,
                                    force=force, client=client, retries=retries,
                                    fault_dir=fault_dir):
                if cid in manifest.done:  # landed twice: the first copy stands
                    continue
                write_parquet(df, out_dir.path / chunk_file(cid))
                manifest.done.add(cid)
                manifest.write()
                ran.append(cid)
                runs_done += len(df)
                if on_chunk is not None:
                    on_chunk(cid, df)
                if bar is not None:
                    bar.update(1)
                    rate = runs_done / max(time.perf_counter() - t_run, 1e-9)
                    bar.set_postfix_str(f"{rate:.0f} runs/s", refresh=False)
    finally:
        if bar is not None:
            bar.close()
    run_wall = time.perf_counter() - t_run
    complete = len(manifest.done) == nchunks
    files = [MANIFEST, *(chunk_file(c) for c in sorted(manifest.done))]
    for f in files:
        out_dir.file(f)
    info = {**definition, "fingerprint": fingerprint, "runs": n, "chunk": int(chunk),
            "chunks": nchunks, "chunks_run": len(ran), "chunks_resumed": len(resumed),
            "executor": "dask" if client is not None else "local",
            "workers": workers if client is not None else None,
            "run_wall_time_s": run_wall,
            "runs_per_second": runs_done / run_wall if run_wall > 0 and runs_done else None}
    result = StudyResult(out=out_dir.path, runs=n, complete=complete, chunks=nchunks,
                         chunks_run=ran, chunks_resumed=len(resumed))
    if not complete:
        manifest.write("interrupted")
        summ = Summary(n)
        for c in sorted(manifest.done):
            summ.add(_read_chunk(out_dir.path / chunk_file(c)))
        done = summ.rows
        summary = {**info, "complete": False, "runs_finished": done, **summ.result(),
                   "resume": "rerun the same command with --resume to finish"}
        summary["runs"] = n
        write_json(out_dir.file("summary.json"), summary)
        result.summary = summary
        result.wall_time_s = time.perf_counter() - t0
        result.files = [*files, "summary.json"]
        return result
    summ = Summary(n)
    combine_chunks([out_dir.path / f for f in files[1:]], n, out_dir.file("runs.parquet"),
                   out_dir.file("runs.csv") if csv else None, on_table=summ.add)
    written = ["runs.parquet", *(["runs.csv"] if csv else [])]
    ds = df_all = None
    if n <= DATASET_MAX_RUNS:
        import pandas as pd

        df_all = pd.read_parquet(out_dir.path / "runs.parquet")
        ds = to_dataset(df_all, design, {"scenario": definition["scenario"],
                                         "fingerprint": fingerprint})
        write_netcdf(ds, out_dir.file("study.nc"))
        written.append("study.nc")
    if figures and df_all is not None:
        written += write_study_figures(out_dir, df_all, ds, metric)
    manifest.write("complete")
    summary = {**info, "complete": True, **summ.result(), "files": written,
               "wall_time_s": time.perf_counter() - t0}
    summary["runs"] = n
    if ds is None:
        summary["study_nc"] = (f"not written: {n:,} runs > {DATASET_MAX_RUNS:,}; read "
                               f"runs.parquet (pyarrow reads it in row groups)")
    write_json(out_dir.file("summary.json"), summary)
    out_dir.finish()
    result.summary = summary
    result.wall_time_s = summary["wall_time_s"]
    result.files = [*files, *written, "summary.json"]
    return result


def _read_chunk(path: Path):
    import pandas as pd

    return pd.read_parquet(path)


def write_study_figures(out_dir, df, ds, metric: str) -> list[str]:
    """The study's figures (:func:`~quadtrack.studies.figures.study_figures`) as PNGs."""
    from .figures import study_figures

    return out_dir.save_figures(study_figures(df, ds, metric))


__all__ = ["StudyResult", "compute_chunk", "default_chunk", "fault_point", "run_sweep"]
