"""Batch engine: many closed-loop runs in parallel, summary metrics only.

:func:`run_batch` packs a sequence of :class:`~quadtrack.simulation.Scenario` into
per-run arrays (initial state, true vehicle block P, the controller's belief + gains
C, options O, reference kernel and parameters RP padded into 2-D arrays, numerics)
and runs them chunk by chunk with a compiled ``prange`` kernel on all cores.

Each run goes through :func:`quadtrack.engines.fixed_step.rk4_loop`, the time loop of
the single-run engine :func:`~quadtrack.engines.fixed_step.rk4_run`, so the RK4 step,
the closed loop (:func:`quadtrack.closedloop.closed_loop_eval` / ``held_loop_eval``),
the domain check and the logging instants are the same code. Instead of storing the
logged series, each logged sample is streamed into the metrics accumulator of
:mod:`quadtrack.analysis` (RMS, peak, last-quarter and last-10-s peaks per axis) and
into the actuator peaks, so a batch of one reports what
:func:`quadtrack.analysis.metrics` reports for :func:`quadtrack.engines.run_rk4`.

Memory per run is a few hundred bytes (plus, during its chunk, its packed
parameters); full series are only produced for the indices in ``keep_series``
(rerun with :func:`~quadtrack.engines.run_rk4`). A run that leaves the domain
(tilt limit or a non-finite state) stops with its status; the others are unaffected.
Every run uses the compiled RK4 engine whatever ``scenario.engine`` says.

References: the HARMONIC and PPOLY kernels run natively; other Python trajectories
are tabulated at dt/2 per run (:func:`quadtrack.engines.compiled_reference`), which
costs memory (≈ 160 bytes per RK4 step) during the chunk; chunks are cut short so the
packed tables stay under :data:`PACK_BUDGET` bytes.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import prange

from ..analysis import AXES, NACC, summarize
from ..jit import kernel
from ..layout import NVEH, NX, STATUS_NAMES
from ..results import SimulationResult
from .fixed_step import NPEAK, PEAK_NAMES, PK_THRUST_MIN, PK_TILT, new_workspace, rk4_loop

METRIC_KEYS = ("rms", "peak", "last_quarter_max", "last_10s_max")
#: Metric columns of a batch table, in order.
METRIC_COLUMNS = tuple(f"e_{a}_{k}" for a in AXES for k in METRIC_KEYS) + PEAK_NAMES
DEFAULT_CHUNK = 256


@kernel(inline=False, parallel=True)
def batch_kernel(X0, dt, nsteps, hold_steps, log_every, plant_model, P, C, O, ref_kind, RP,
                 tilt, t_final, status, t_end, acc, peaks) -> None:
    """Run len(X0) closed loops in parallel (``prange``), writing per-run summaries.

    Inputs, one row per run: X0 (N, NX), dt, t_final (N,), nsteps, hold_steps,
    log_every, plant_model, ref_kind (N,) int64, P (N, NVEH), C (N, nC), O (N, nO),
    RP (N, nRP) (rows zero-padded), tilt (N, 2). Outputs: status, t_end (N,),
    acc (N, 4, NACC), peaks (N, NPEAK) (initialised here).
    """
    n = X0.shape[0]
    no_t = np.zeros(0)  # empty series: summaries only
    no_x = np.zeros((0, 1))
    for r in prange(n):
        # the run's accumulators are its own (not rows of acc/peaks, which neighbouring
        # runs on the other core would share cache lines with), copied out at the end
        acc_r = np.zeros((acc.shape[1], acc.shape[2]))
        peaks_r = np.zeros(NPEAK)
        peaks_r[0] = -np.inf
        peaks_r[PK_THRUST_MIN] = np.inf
        Wk, K, Rb = new_workspace(X0[r], P[r], C[r], RP[r])
        _, st, te = rk4_loop(X0[r], 0.0, dt[r], nsteps[r], hold_steps[r], log_every[r],
                             plant_model[r], P[r], C[r], O[r], ref_kind[r], RP[r],
                             (tilt[r, 0], tilt[r, 1]), no_t, no_x, no_x, no_x, no_x, t_final[r],
                             acc_r, peaks_r, Wk, K, Rb)
        acc[r] = acc_r
        peaks[r] = peaks_r
        status[r] = st
        t_end[r] = te


#: Bytes of packed reference tables per chunk before a chunk is cut short (tabulated
#: Python trajectories take ≈ 160 bytes per RK4 step per run).
PACK_BUDGET = 256 * 2**20


def _reference_bytes(s) -> int:
    """Packed size of a scenario's reference parameters (large only when tabulated)."""
    spec = s.reference.compiled_spec()
    if spec is not None:
        return 8 * int(np.asarray(spec[1]).size)
    return 8 * (3 + 20 * (2 * s.n_steps + 1))


def _pad(rows: list[np.ndarray], dtype) -> np.ndarray:
    width = max(len(r) for r in rows)
    out = np.zeros((len(rows), width), dtype=dtype)
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
    return out


def pack(scenarios: Sequence) -> dict[str, np.ndarray]:
    """Per-run kernel arrays for ``scenarios`` (ragged C, O, RP zero-padded)."""
    from . import compiled_reference

    X0, P, C, O, RP = [], [], [], [], []
    cols: dict[str, list] = {k: [] for k in ("dt", "nsteps", "hold_steps", "log_every",
                                             "plant_model", "ref_kind", "t_final")}
    tilt = []
    for s in scenarios:
        X0.append(s.initial_vector())
        P.append(s.vehicle.to_array())
        C.append(s.controller.param_array())
        O.append(s.controller.option_array())
        rk, rp = compiled_reference(s)
        RP.append(np.asarray(rp, dtype=float))
        cols["dt"].append(s.dt)
        cols["nsteps"].append(s.n_steps)
        cols["hold_steps"].append(s.hold_steps)
        cols["log_every"].append(s.log_every)
        cols["plant_model"].append(s.plant_code)
        cols["ref_kind"].append(rk)
        cols["t_final"].append(s.duration)
        tilt.append(s.tilt_limit)
    out = {"X0": np.array(X0, dtype=float).reshape(-1, NX), "P": np.array(P, dtype=float),
           "C": _pad(C, float), "O": _pad(O, np.int64), "RP": _pad(RP, float),
           "tilt": np.array(tilt, dtype=float)}
    for k, v in cols.items():
        out[k] = np.array(v, dtype=float if k in ("dt", "t_final") else np.int64)
    assert out["P"].shape[1] == NVEH
    return out


def _run_chunk(arrs: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
    n = arrs["X0"].shape[0]
    status = np.empty(n, dtype=np.int64)
    t_end = np.empty(n)
    acc = np.empty((n, 4, NACC))
    peaks = np.empty((n, NPEAK))
    # load balance: numba's TBB layer (quadtrack._threads) steals work between threads
    batch_kernel(arrs["X0"], arrs["dt"], arrs["nsteps"], arrs["hold_steps"], arrs["log_every"],
                 arrs["plant_model"], arrs["P"], arrs["C"], arrs["O"], arrs["ref_kind"],
                 arrs["RP"], arrs["tilt"], arrs["t_final"], status, t_end, acc, peaks)
    return status, t_end, acc, peaks


@dataclass
class BatchResult:
    """Per-run summaries of a batch (one entry per run, in input order).

    status (N,) int codes (:data:`quadtrack.layout.STATUS_NAMES`), t_end (N,) [s],
    acc (N, 4, NACC) the metrics accumulators, peaks (N, NPEAK) actuator/tilt peaks
    (tilt in rad), duration (N,) the requested durations, params optional extra
    per-run columns (e.g. the varied values), series {index: SimulationResult}.
    """

    status: np.ndarray
    t_end: np.ndarray
    acc: np.ndarray
    peaks: np.ndarray
    duration: np.ndarray
    params: dict[str, np.ndarray] = field(default_factory=dict)
    series: dict[int, SimulationResult] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.status.shape[0])

    def status_names(self) -> list[str]:
        return [STATUS_NAMES[int(s)] for s in self.status]

    def metrics_array(self) -> np.ndarray:
        """(N, len(METRIC_COLUMNS)) float array of the metric columns."""
        n = len(self)
        out = np.empty((n, len(METRIC_COLUMNS)))
        cnt = self.acc[:, :, 4]
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.where(cnt > 0, np.sqrt(self.acc[:, :, 0] / np.where(cnt > 0, cnt, 1.0)),
                           np.nan)
        # as analysis.summarize: no value for a window the run stopped before
        lastq = self.t_end >= 0.75 * self.duration
        last10 = self.t_end >= self.duration - 10.0
        for a in range(4):
            out[:, 4 * a] = rms[:, a]
            out[:, 4 * a + 1] = self.acc[:, a, 1]
            out[:, 4 * a + 2] = np.where(lastq, self.acc[:, a, 2], np.nan)
            out[:, 4 * a + 3] = np.where(last10, self.acc[:, a, 3], np.nan)
        out[:, 16:16 + NPEAK] = self.peaks
        out[:, 16 + PK_TILT] = np.degrees(self.peaks[:, PK_TILT])
        return out

    def metrics(self, i: int) -> dict:
        """Run ``i`` in the layout of :func:`quadtrack.analysis.metrics` (errors and peaks)."""
        pk = self.peaks[i]
        peaks = {name: float(pk[k]) for k, name in enumerate(PEAK_NAMES)}
        peaks["tilt_abs_max_deg"] = float(np.degrees(pk[PK_TILT]))
        return {"status": STATUS_NAMES[int(self.status[i])], "t_end": float(self.t_end[i]),
                "duration": float(self.duration[i]), "engine": "rk4",
                "errors": summarize(self.acc[i], float(self.t_end[i]), float(self.duration[i])),
                "peaks": peaks}

    def table(self) -> np.ndarray:
        """Structured array, one row per run: index, params, status, t_end, metrics."""
        names = ["index", *self.params, "status", "t_end", *METRIC_COLUMNS]
        dtypes = [np.int64, *(np.asarray(v).dtype if np.asarray(v).dtype.kind in "if" else "U32"
                              for v in self.params.values()), "U16", float,
                  *([float] * len(METRIC_COLUMNS))]
        tab = np.empty(len(self), dtype=list(zip(names, dtypes, strict=True)))
        tab["index"] = np.arange(len(self))
        for k, v in self.params.items():
            tab[k] = v
        tab["status"] = self.status_names()
        tab["t_end"] = self.t_end
        m = self.metrics_array()
        for j, c in enumerate(METRIC_COLUMNS):
            tab[c] = m[:, j]
        return tab

    def rows(self) -> list[dict]:
        """:meth:`table` as a list of dicts (Python scalars)."""
        tab = self.table()
        return [{k: tab[k][i].item() for k in tab.dtype.names} for i in range(len(self))]

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`table` as CSV (one row per run)."""
        path = Path(path)
        tab = self.table()
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(tab.dtype.names)
            for row in tab:
                w.writerow([f"{v:.10g}" if isinstance(v, float | np.floating) else v
                            for v in row.tolist()])
        return path

    def summary(self, quantiles: Sequence[float] = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)
                ) -> dict:
        """Counts per status and quantiles of every metric column (over finite values)."""
        names = self.status_names()
        counts = {name: names.count(name) for name in STATUS_NAMES.values() if name != "running"}
        m = self.metrics_array()
        qs = {}
        for j, c in enumerate(METRIC_COLUMNS):
            col = m[:, j]
            col = col[np.isfinite(col)]
            qs[c] = ({f"q{round(100 * q):g}": float(np.quantile(col, q)) for q in quantiles}
                     if col.size else {})
            if col.size:
                qs[c]["mean"] = float(col.mean())
        completed = self.status == 0
        return {"runs": len(self), "status_counts": counts,
                "completed_fraction": float(completed.mean()) if len(self) else math.nan,
                "quantiles": qs}


def run_batch(scenarios: Sequence, *, keep_series: Sequence[int] = (), progress: bool = False,
              chunk: int = DEFAULT_CHUNK, params: dict[str, np.ndarray] | None = None
              ) -> BatchResult:
    """Run every scenario on the compiled RK4 engine, in parallel; summaries per run.

    ``scenarios`` only needs ``len`` and indexing: it is packed chunk by chunk
    (``chunk`` runs at a time), so a lazy sequence keeps memory bounded for large N.
    The tqdm progress bar (stderr, ``progress=True``) updates between chunks.
    ``keep_series``: indices whose full :class:`SimulationResult` is also returned
    (``BatchResult.series``; rerun with :func:`quadtrack.engines.run_rk4`).
    ``params``: optional per-run columns copied into the result table.
    """
    from . import run_rk4

    n = len(scenarios)
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    status = np.empty(n, dtype=np.int64)
    t_end = np.empty(n)
    acc = np.empty((n, 4, NACC))
    peaks = np.empty((n, NPEAK))
    duration = np.empty(n)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, unit="run", desc="batch", leave=True)
    try:
        lo = 0
        while lo < n:
            # at most ``chunk`` runs, and at most ~PACK_BUDGET bytes of reference tables
            batch_runs, nbytes = [], 0
            while lo + len(batch_runs) < n and len(batch_runs) < chunk:
                s = scenarios[lo + len(batch_runs)]
                nbytes += _reference_bytes(s)
                if batch_runs and nbytes > PACK_BUDGET:
                    break
                batch_runs.append(s)
            hi = lo + len(batch_runs)
            arrs = pack(batch_runs)
            del batch_runs
            st, te, ac, pk = _run_chunk(arrs)
            status[lo:hi], t_end[lo:hi], acc[lo:hi], peaks[lo:hi] = st, te, ac, pk
            duration[lo:hi] = arrs["t_final"]
            del arrs
            if bar is not None:
                bar.update(hi - lo)
            lo = hi
    finally:
        if bar is not None:
            bar.close()
    series = {}
    for i in keep_series:
        if not 0 <= int(i) < n:
            raise IndexError(f"keep_series index {i} out of range for {n} runs")
        series[int(i)] = run_rk4(scenarios[int(i)])
    return BatchResult(status=status, t_end=t_end, acc=acc, peaks=peaks, duration=duration,
                       params=dict(params or {}), series=series)


__all__ = ["METRIC_COLUMNS", "BatchResult", "batch_kernel", "pack", "run_batch"]
