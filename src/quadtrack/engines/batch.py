"""Batch engine: many closed-loop runs in parallel, summary metrics only.

:func:`run_batch` packs a sequence of :class:`~quadtrack.simulation.Scenario` into
per-run arrays (initial state, true vehicle block P, the controller's belief + gains
C, options O, reference kernel and parameters RP padded into 2-D arrays, numerics)
and runs them chunk by chunk with a compiled ``prange`` kernel on all cores.

Each run goes through :func:`quadtrack.engines.fixed_step.rk4_loop`, the time loop of
the single-run engine :func:`~quadtrack.engines.run_rk4`, so the RK4 step, the closed
loop, the domain checks and the logging instants are the same code. Instead of storing
the logged series, each logged sample is streamed into the accumulator of
:mod:`quadtrack.analysis`, so a batch of one reports what
:func:`quadtrack.analysis.metrics` reports for :func:`quadtrack.engines.run_rk4`.

Memory per run is a few hundred bytes (plus, during its chunk, its packed
parameters); full series are only produced for the indices in ``keep_series``
(rerun with :func:`~quadtrack.engines.run_rk4`). A run that leaves the domain, diverges
or fails numerically stops with its status; the others are unaffected (compiled code
uses numpy's error model: a division by zero gives inf/NaN and the run stops as
``non_finite``, it never raises inside the kernel).

Chunks are cut short so that the packed reference tables stay under
:data:`PACK_BUDGET` bytes and the RK4 steps of a chunk under :data:`CHUNK_STEPS`: Ctrl-C
(handled between chunks) stops the batch within seconds, keeping every finished chunk
(the unfinished runs report ``interrupted``), and ``on_chunk`` sees each chunk's rows as
it finishes (the CLI writes them to disk as it goes). Scenarios asking for the adaptive
engine are run with it, one after the other (correct, not fast); the others in parallel on
the compiled RK4 engine.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import prange

from .. import _interrupt
from ..analysis import (
    AXES,
    NACC,
    NPEAK,
    NSTAT,
    OUTCOMES,
    PEAK_NAMES,
    S_PENDING,
    S_SAT_TIME,
    S_SETTLE_T,
    init_stats,
    metrics_from,
    new_stats,
    outcome,
    peaks_of,
)
from ..jit import kernel
from ..layout import (
    NP,
    STATUS_INTERRUPTED,
    STATUS_NAMES,
    STATUS_OK,
    STOP_INTERRUPT,
    STOP_STATUS,
)
from ..model.flown import Flown
from ..references import kind_constant, kind_of_run
from ..results import SimulationResult
from ..validation import ConfigError
from .fixed_step import new_workspace, rk4_loop
from .lane_jit import LANES
from .lanes import (
    group_key,
    lane_eligible,
    lanes_supported,
    probe_run,
    run_lane_groups,
    uncompiled_option_sets,
)

METRIC_KEYS = ("rms", "peak", "last_quarter_max", "last_10s_max")
#: Metric columns of a batch table, in order.
METRIC_COLUMNS = (tuple(f"e_{a}_{k}" for a in AXES for k in METRIC_KEYS) + PEAK_NAMES
                  + ("settling_time", "rotor_saturation_time"))
DEFAULT_CHUNK = 256


@kernel(parallel=True)
def batch_kernel(X0, dt, nsteps, hold_steps, log_every, plant_model, P, C, O, ref_kind, RP,
                 limits, t_final, reason, t_end, acc, stats, law, flown) -> None:
    """Run len(X0) closed loops in parallel (``prange``), writing per-run summaries.

    Inputs, one row per run: X0 (N, NX), dt, t_final (N,), nsteps, hold_steps,
    log_every, plant_model, ref_kind (N,) int64 (or one :class:`~quadtrack.references.RefKind`
    when every run flies that kind: only it is compiled), P (N, NVEH), C (N, nC), O (N, nO),
    RP (N, nRP) (rows zero-padded), limits (N, 5). Outputs: reason, t_end (N,),
    acc (N, 4, NACC), stats (N, NSTAT) (initialised here). ``law``: the compiled law every
    run of the call flies (:mod:`quadtrack.controllers.registry`; a batch is run law by law).
    """
    n = X0.shape[0]
    no_t = np.zeros(0)  # empty series: summaries only
    no_x = np.zeros((0, 1))
    for r in prange(n):
        # the run's accumulators are its own (not rows of acc/stats, which neighbouring
        # runs on the other core would share cache lines with), copied out at the end
        acc_r = np.zeros((acc.shape[1], acc.shape[2]))
        S_r = np.zeros(NSTAT)
        init_stats(S_r)
        progress = np.zeros(4)
        x0 = X0[r].copy()
        Wk, K, Rb = new_workspace(x0, P[r], C[r], RP[r])
        lim = (limits[r, 0], limits[r, 1], limits[r, 2], limits[r, 3], limits[r, 4])
        # a run-time 0 for the first step and log row: a literal 0 would be typed
        # Literal[int](0) and compile a second time loop next to the single run's (9 s)
        zero = nsteps[r] - nsteps[r]
        _, rs, te, _ = rk4_loop(x0, zero, nsteps[r], dt[r], nsteps[r], hold_steps[r],
                                log_every[r], plant_model[r], P[r], C[r], O[r],
                                kind_of_run(ref_kind, r),
                                RP[r], lim, no_t, no_x, no_x, no_x, no_x, zero, t_final[r], acc_r,
                                S_r, Wk, K, Rb, progress, law, flown)
        acc[r] = acc_r
        stats[r] = S_r
        reason[r] = rs
        t_end[r] = te


#: Bytes of packed reference tables per chunk before a chunk is cut short (tabulated
#: Python trajectories take ≈ 160 bytes per RK4 step per run).
PACK_BUDGET = 256 * 2**20
#: RK4 steps per chunk before it is cut short (≈ 5-10 s on two cores): the latency of Ctrl-C.
CHUNK_STEPS = 20_000_000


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
                                             "plant_model", "ref_kind", "t_final",
                                             "settle_tol", "n_states")}
    limits = []
    for s in scenarios:
        X0.append(s.initial_vector())
        P.append(s.plant_array())
        C.append(s.controller.param_array(s.belief))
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
        cols["settle_tol"].append(s.settle_tol)
        cols["n_states"].append(s.controller.n_states)  # the controller slots in use
        limits.append(s.limits)
    # states of different sizes (motors, turbulence) padded with zeros: a model that is off
    # leaves its zero states untouched, so every run integrates exactly its own state
    out = {"X0": _pad(X0, float), "P": np.array(P, dtype=float),
           "C": _pad(C, float), "O": _pad(O, np.int64), "RP": _pad(RP, float),
           "limits": np.array(limits, dtype=float).reshape(-1, 5)}
    for k, v in cols.items():
        out[k] = np.array(v, dtype=float if k in ("dt", "t_final", "settle_tol") else np.int64)
    assert out["P"].shape[1] == NP
    return out


def _run_chunk(arrs: dict[str, np.ndarray], law) -> tuple[np.ndarray, ...]:
    """(reason, t_end, acc, stats) of the packed runs of one law, in parallel (compiled for
    the optional models any of them flies)."""
    n = arrs["X0"].shape[0]
    reason = np.empty(n, dtype=np.int64)
    t_end = np.empty(n)
    acc = np.empty((n, 4, NACC))
    stats = np.empty((n, NSTAT))
    # load balance: numba's TBB layer (quadtrack._threads) steals work between threads
    batch_kernel(arrs["X0"], arrs["dt"], arrs["nsteps"], arrs["hold_steps"], arrs["log_every"],
                 arrs["plant_model"], arrs["P"], arrs["C"], arrs["O"],
                 kind_constant(arrs["ref_kind"]),
                 arrs["RP"], arrs["limits"], arrs["t_final"], reason, t_end, acc, stats, law,
                 Flown.union(arrs["P"], held=bool(np.any(arrs["hold_steps"] > 0))))
    return reason, t_end, acc, stats


def _compile_law(arrs: dict[str, np.ndarray], law) -> None:
    """Compile (or load from the cache) the batch kernel for ``law`` with a zero-step run of
    the chunk's first scenario, so compile time never counts as run time (the progress bar's
    rate, a chunk's timing)."""
    _run_chunk(probe_run(arrs), law)


#: Values of ``run_batch(engine=...)``.
ENGINES = ("auto", "lanes", "scalar")
#: Runs a batch must have, per lane kernel it would compile, for ``engine="auto"`` to compile
#: lane kernels it does not find in the cache (≈ 30 s once per law, set of models and option
#: set; the lanes save ≈ 5 ms a paper run, so from ≈ 5,000 runs on it pays back within the
#: batch, and every later batch is faster).
LANES_COMPILE_RUNS = 5000
#: Runs a lane group must have for ``engine="auto"`` to run it on the lane engine (a group
#: costs as much as ≈ L / 2 scalar runs, whatever its size: benchmarks/README.md).
LANES_MIN = LANES // 2


def _by_engine(engine: str, runs: list, members: list[int], packed: dict | None = None
               ) -> list[tuple[str, list[int]]]:
    """The chunk indices ``members`` (scenarios ``runs``) split into (engine, indices)
    (``packed``: receives the packed arrays of the lane runs, when made here, by indices):
    ``"auto"`` sends a run to the lane engine if at least :data:`LANES_MIN` runs of the chunk
    share its lane group (:func:`.lanes.group_key`: a sweep over the reference or the options
    makes one group per run, which would mostly compute padding)."""
    if engine == "scalar":
        return [("scalar", members)]
    ok = [lane_eligible(s) for s in runs]
    lane = [k for k, e in zip(members, ok, strict=True) if e]
    rest = [k for k, e in zip(members, ok, strict=True) if not e]
    if engine == "auto" and lane:
        cand = [runs[members.index(k)] for k in lane]
        arrs = pack(cand)
        keys = [group_key(arrs, j) for j in range(len(cand))]
        count: dict = {}
        for key in keys:
            count[key] = count.get(key, 0) + 1
        small = {k for k, key in zip(lane, keys, strict=True) if count[key] < LANES_MIN}
        if not small and packed is not None:
            packed[tuple(lane)] = arrs
        rest = sorted(rest + list(small))
        lane = [k for k in lane if k not in small]
    return [(kind, idx) for kind, idx in (("lanes", lane), ("scalar", rest)) if idx]


def _serial_summary(s) -> tuple[int, float, np.ndarray, np.ndarray]:
    """(reason, t_end, acc, stats) of one scenario run on its own: on the adaptive engine
    (its own choice), or a law that calls Python on the RK4 engine."""
    from ..analysis import accumulate_series
    from . import run_adaptive, run_rk4

    res = run_adaptive(s, force=True) if s.engine != "rk4" else run_rk4(s, force=True)
    lo, hi = s.vehicle.rotor_speed_range
    acc, S = accumulate_series(res.t, res.x, res.ref, res.wrench, res.omega, s.duration,
                               s.settle_tol, lo, hi)
    return res.info["stop"]["reason"], res.t_end, acc, S


@dataclass
class BatchResult:
    """Per-run summaries of a batch (one entry per run, in input order).

    status (N,) int codes (:data:`quadtrack.layout.STATUS_NAMES`), reason (N,) why each
    stopped (:data:`quadtrack.layout.STOP_STATUS`), t_end (N,) [s], acc (N, 4, NACC) the
    metrics accumulators, stats (N, NSTAT) actuator/tilt peaks, settling and saturation
    (:mod:`quadtrack.analysis`), duration and settle_tol (N,) as requested, params
    optional extra per-run columns (e.g. the varied values), series {index: result}.
    ``complete`` is False when the batch was interrupted (the runs it did not reach
    report ``interrupted``).
    """

    status: np.ndarray
    t_end: np.ndarray
    acc: np.ndarray
    stats: np.ndarray
    duration: np.ndarray
    settle_tol: np.ndarray
    reason: np.ndarray
    params: dict[str, np.ndarray] = field(default_factory=dict)
    series: dict[int, SimulationResult] = field(default_factory=dict)
    complete: bool = True
    #: seconds spent compiling (or loading from the cache) the kernels before the runs
    compile_time_s: float = 0.0

    def __len__(self) -> int:
        return int(self.status.shape[0])

    def status_names(self) -> list[str]:
        return [STATUS_NAMES[int(s)] for s in self.status]

    def settling_time(self) -> np.ndarray:
        """(N,) settling times [s] (nan: outside the tolerance at the end)."""
        return np.where(self.stats[:, S_PENDING] > 0.5, np.nan, self.stats[:, S_SETTLE_T])

    def settled(self) -> np.ndarray:
        """(N,) bool: completed and within the tolerance over the last quarter."""
        with np.errstate(invalid="ignore"):
            return (self.status == STATUS_OK) & (self.settling_time() <= 0.75 * self.duration)

    def outcomes(self) -> list[str]:
        """One word per run: settled, unsettled, diverged, tilt_limit, … (analysis.outcome)."""
        return [outcome(int(st), bool(ok)) for st, ok in zip(self.status, self.settled(),
                                                             strict=True)]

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
        pk = np.array([list(peaks_of(S).values()) for S in self.stats]).reshape(n, NPEAK)
        out[:, 16:16 + NPEAK] = pk
        out[:, 16 + NPEAK] = self.settling_time()
        out[:, 17 + NPEAK] = self.stats[:, S_SAT_TIME]
        return out

    def metrics(self, i: int) -> dict:
        """Run ``i`` in the layout of :func:`quadtrack.analysis.metrics`."""
        return metrics_from(self.acc[i], self.stats[i], int(self.status[i]),
                            float(self.t_end[i]), float(self.duration[i]),
                            float(self.settle_tol[i]), "batch")

    def table(self) -> np.ndarray:
        """Structured array, one row per run: index, params, status, outcome, t_end, metrics."""
        names = ["index", *self.params, "status", "outcome", "t_end", *METRIC_COLUMNS]
        dtypes = [np.int64, *(np.asarray(v).dtype if np.asarray(v).dtype.kind in "bif" else
                              f"U{max([1, *(len(str(x)) for x in np.asarray(v).ravel())])}"
                              for v in self.params.values()), "U16", "U16", float,
                  *([float] * len(METRIC_COLUMNS))]
        tab = np.empty(len(self), dtype=list(zip(names, dtypes, strict=True)))
        tab["index"] = np.arange(len(self))
        for k, v in self.params.items():
            tab[k] = v
        tab["status"] = self.status_names()
        tab["outcome"] = self.outcomes()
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
        """Write :meth:`table` as CSV (one row per run), atomically."""
        from ..outputs import atomic_path

        path = Path(path)
        with atomic_path(path) as tmp, tmp.open("w", newline="") as fh:
            write_csv_rows(fh, self.table(), header=True)
        return path

    def summary(self, quantiles: Sequence[float] = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)
                ) -> dict:
        """Counts per outcome and per status, quantiles of every metric (over finite values)."""
        names = self.status_names()
        counts = {name: names.count(name) for name in STATUS_NAMES.values() if name != "running"}
        outs = self.outcomes()
        m = self.metrics_array()
        qs = {}
        for j, c in enumerate(METRIC_COLUMNS):
            col = m[:, j]
            col = col[np.isfinite(col)]
            qs[c] = ({f"q{round(100 * q):g}": float(np.quantile(col, q)) for q in quantiles}
                     if col.size else {})
            if col.size:
                qs[c]["mean"] = float(col.mean())
        settled = self.settled()
        return {"runs": len(self), "complete": self.complete,
                "outcome_counts": {o: outs.count(o) for o in OUTCOMES},
                "status_counts": counts,
                "settled_fraction": float(settled.mean()) if len(self) else None,
                "completed_fraction": float((self.status == STATUS_OK).mean()) if len(self)
                else None,
                "quantiles": qs}


def write_csv_rows(fh, tab: np.ndarray, header: bool) -> None:
    """Rows of a structured table as CSV (floats with 10 significant digits, nan as 'nan')."""
    w = csv.writer(fh)
    if header:
        w.writerow(tab.dtype.names)
    for row in tab:
        w.writerow([f"{v:.10g}" if isinstance(v, float | np.floating) else v
                    for v in row.tolist()])


def run_batch(scenarios: Sequence, *, keep_series: Sequence[int] = (), progress: bool = False,
              chunk: int = DEFAULT_CHUNK, params: dict[str, np.ndarray] | None = None,
              force: bool = False, on_chunk: Callable[[BatchResult, int, int], None] | None = None,
              engine: str = "auto") -> BatchResult:
    """Run every scenario (compiled RK4 in parallel; adaptive ones one by one); summaries.

    ``scenarios`` only needs ``len`` and indexing: it is packed chunk by chunk
    (``chunk`` runs at a time), so a lazy sequence keeps memory bounded for large N.
    The tqdm progress bar (stderr, ``progress=True``) updates between chunks. Each run
    is checked against the work budget first (``force=True`` skips it).
    ``keep_series``: indices whose full :class:`SimulationResult` is also returned
    (``BatchResult.series``; rerun with :func:`quadtrack.engines.run_rk4`).
    ``params``: optional per-run columns copied into the result table (default: the
    sequence's own ``columns()`` if it has them, as a study design's scenarios do).
    ``on_chunk(result, lo, hi)``: called after each chunk with the (partial) result and
    the run indices it finished. Ctrl-C between chunks ends the batch early: the result
    has ``complete = False`` and the runs not reached report ``interrupted``.
    ``engine``: ``"lanes"`` runs every run the lane engine can (:mod:`.lanes`: lockstep
    groups vectorised across runs; continuous control, compiled laws) on it, ``"scalar"``
    none, ``"auto"`` (default) those of a lane group with at least :data:`LANES_MIN` runs
    in the chunk (fewer would mostly fill padding lanes), if the lane kernels (one per law,
    set of models and option set) are compiled already (in numba's cache) or the batch has
    :data:`LANES_COMPILE_RUNS` runs or more per kernel to compile.
    """
    from . import controller_law, run_adaptive, run_rk4

    n = len(scenarios)
    if engine not in ENGINES:
        raise ConfigError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if isinstance(chunk, bool) or not isinstance(chunk, int | np.integer) or chunk < 1:
        raise ConfigError(f"chunk must be an integer >= 1, got {chunk!r}")
    reason = np.full(n, STOP_INTERRUPT, dtype=np.int64)
    t_end = np.zeros(n)
    acc = np.zeros((n, 4, NACC))
    stats = np.tile(new_stats(), (n, 1)) if n else np.zeros((0, NSTAT))
    duration = np.full(n, np.nan)
    settle_tol = np.full(n, np.nan)
    res = BatchResult(status=np.full(n, STATUS_INTERRUPTED, dtype=np.int64), t_end=t_end,
                      acc=acc, stats=stats, duration=duration, settle_tol=settle_tol,
                      reason=reason, complete=False)
    if params is None and callable(getattr(scenarios, "columns", None)):
        params = scenarios.columns()
    res.params = {k: np.asarray(v) for k, v in (params or {}).items()}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, unit="run", desc="batch", leave=True)
    ready: set[tuple[str, str]] = set()  # (law, models) kernels compiled or loaded
    try:
        with _interrupt.deferred():
            lo = 0
            while lo < n:
                # at most ``chunk`` runs, PACK_BUDGET bytes of tables, CHUNK_STEPS RK4 steps
                batch_runs, nbytes, nsteps = [], 0, 0
                while lo + len(batch_runs) < n and len(batch_runs) < chunk:
                    s = scenarios[lo + len(batch_runs)]
                    if not force:
                        s.check_budget(s.engine, stream=True)
                    nbytes += _reference_bytes(s) if s.engine == "rk4" else 0
                    nsteps += s.n_steps
                    if batch_runs and (nbytes > PACK_BUDGET or nsteps > CHUNK_STEPS):
                        break
                    batch_runs.append(s)
                hi = lo + len(batch_runs)
                duration[lo:hi] = [s.duration for s in batch_runs]
                settle_tol[lo:hi] = [s.settle_tol for s in batch_runs]
                # compiled runs in parallel, law by law (the kernel is compiled per law);
                # adaptive runs and laws that call Python (they need the interpreter) one by one
                groups: dict[str, list[int]] = {}
                laws, serial = {}, []
                for k, s in enumerate(batch_runs):
                    law = controller_law(s.controller)
                    if s.engine != "rk4" or getattr(s.controller, "calls_python", False):
                        serial.append(k)
                    else:  # one compiled loop per law and per set of optional models
                        key = (law.key, Flown.of(s.plant_array()).key)
                        groups.setdefault(key, []).append(k)
                        laws[key] = law
                for key, members in groups.items():
                    packed: dict = {}
                    for kind, compiled in _by_engine(engine, [batch_runs[k] for k in members],
                                                     members, packed):
                        arrs = packed.pop(tuple(compiled), None)
                        if arrs is None:
                            arrs = pack([batch_runs[k] for k in compiled])
                        kkey = (*key, kind)
                        if kind == "lanes":  # a lane kernel per option set
                            kkey = (*kkey, *sorted({r.tobytes() for r in arrs["O"]}))
                        if kkey not in ready:  # compile first, then restart the bar's clock
                            if bar is not None:
                                bar.set_description(f"batch (loading the {key[0]} kernel)")
                            t_c = time.perf_counter()
                            missing = (uncompiled_option_sets(arrs, laws[key])
                                       if kind == "lanes" and engine == "auto" else 0)
                            if missing and n < LANES_COMPILE_RUNS * missing:
                                kind = "scalar"  # a short batch: not worth the compilations
                                kkey = (*key, kind)
                            if kind == "lanes" and not lanes_supported(laws[key], key[1], arrs):
                                kind = "scalar"
                                kkey = (*key, kind)
                            if kind == "scalar" and kkey not in ready:  # (lanes: compiled
                                _compile_law(arrs, laws[key])  # by lanes_supported above)
                            res.compile_time_s += time.perf_counter() - t_c
                            ready.add(kkey)
                            if bar is not None:
                                bar.set_description("batch")
                                bar.unpause()
                        if kind == "lanes":
                            rs, te, ac, st = run_lane_groups(arrs, laws[key])
                        else:
                            rs, te, ac, st = _run_chunk(arrs, laws[key])
                        idx = lo + np.array(compiled)
                        reason[idx], t_end[idx], acc[idx], stats[idx] = rs, te, ac, st
                        del arrs
                for k in serial:
                    reason[lo + k], t_end[lo + k], acc[lo + k], stats[lo + k] = \
                        _serial_summary(batch_runs[k])
                res.status[lo:hi] = [STOP_STATUS[int(r)] for r in reason[lo:hi]]
                del batch_runs
                if on_chunk is not None:
                    on_chunk(res, lo, hi)
                if bar is not None:
                    bar.update(hi - lo)
                lo = hi
                if _interrupt.requested():
                    break
            res.complete = lo >= n
    finally:
        if bar is not None:
            bar.close()
    for i in keep_series:
        if not 0 <= int(i) < n:
            raise IndexError(f"keep_series index {i} out of range for {n} runs")
        if res.complete:  # an interrupted batch reruns nothing
            s = scenarios[int(i)]
            res.series[int(i)] = run_rk4(s, force=True) if s.engine == "rk4" \
                else run_adaptive(s, force=True)
    return res


__all__ = ["ENGINES", "METRIC_COLUMNS", "BatchResult", "batch_kernel", "pack", "run_batch"]
