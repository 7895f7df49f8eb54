"""``quadtrack sweep``: a study of a scenario over a design (grids, quasi-random or random
samples, seeds, controllers), here or on a Dask cluster; ``quadtrack plot``: its figures again.

::

    quadtrack sweep SCENARIO --grid FIELD=GRID ... [--vary FIELD=DIST ... (--samples N |
        --sobol N | --lhs N)] [--seeds K] [--controllers SPEC,... [--labels L,...]]
        --out DIR [--chunk C] [--resume] [--workers N | --scheduler ADDRESS]
    quadtrack plot DIR [--metric M] [--x FIELD --y FIELD]

GRID is linspace(a,b,n), geomspace(a,b,n) or values(v1,v2,...); several --grid fields make a
full factorial. DIST is one of the forms of quadtrack batch (normal(mu,sd), uniform(a,b)
with bounds a <= b, choice(a,b,...), a constant) or any scipy.stats distribution by name with
scipy's parametrisation: norm(0.74,0.05), truncnorm(-2,2,loc=0.74,scale=0.05),
stats.uniform(loc,scale). --sobol and --lhs draw the varied fields quasi-randomly (scaled
through each distribution). --seeds K flies every point K times, replicate k with the k-th of
K seeds (the same at every point). --controllers uses the syntax of quadtrack compare
(paper:design=rigid,geometric,pid, or @SCENARIO for the controller of a scenario file, gains
included: @circle_robust); an option with a dot sets a scenario field
(paper:design=eq9:plant.model=eq9).

The controller's belief is fixed by the scenario file: varying vehicle.* changes the true
plant only; vary belief.* to change what the controller believes.

The scenario file may carry the study itself (command-line values add to and override it);
without a [sweep] table, a [batch] table (quadtrack batch) gives its samples, seed and vary::

    [sweep]
    seeds = 2
    chunk = 256
    [sweep.grid]
    "initial.euler_deg[0]" = "linspace(-80,80,17)"
    "initial.euler_deg[1]" = "linspace(-80,80,17)"
    [[sweep.controllers]]
    label = "paper, eq-9 design, eq-9 plant"
    plant.model = "eq9"
    controller.design = "eq9"
    [[sweep.controllers]]
    label = "cascaded PID"
    controller.type = "pid"

Writes, in DIR: chunks/chunk_NNNNNN.parquet as each chunk lands and manifest.json (the
definition and the finished chunks; --resume runs only the rest), then runs.parquet and
runs.csv (index, controller, every field set, status, outcome, t_end, metrics; one row per
run), study.nc (an xarray Dataset over the design's dims, NetCDF-3), summary.json (outcome
counts, quantiles, timing; strict JSON) and the figures (maps of the outcome and of --metric
for two or more grid fields, histograms, ECDFs, outcome counts). Read them back with
pd.read_parquet("DIR/runs.parquet") and xr.open_dataset("DIR/study.nc").
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path
from typing import Any

from ..config import read_scenario_dict
from ..validation import ConfigError
from .batch import plain_text

SWEEP_KEYS = ("grid", "vary", "samples", "sobol", "lhs", "seed", "seeds", "controllers",
              "chunk", "metric")
SAMPLE_KEYS = ("samples", "sobol", "lhs")
METHOD_OF = {"samples": "random", "sobol": "sobol", "lhs": "lhs"}


def parse_controllers(specs: str, labels: str | None) -> list[dict]:
    """``paper:design=rigid,geometric`` (+ labels) → controller levels {label, overrides}."""
    from .study import parse_controller_spec

    items = [s.strip() for s in specs.split(",") if s.strip()]
    names = [s.strip() for s in labels.split(",")] if labels else items
    if len(names) != len(items):
        raise ConfigError(f"--labels: give one label per controller ({len(items)}), got "
                          f"{len(names)}")
    out = []
    for spec, label in zip(items, names, strict=True):
        if spec.startswith("@"):  # the controller of a scenario file, gains included
            out.append({"label": label, "controller": spec})
            continue
        _, table = parse_controller_spec(spec)
        level: dict[str, Any] = {"label": label}
        ctrl = {}
        for k, v in table.items():
            if "." in k:
                level[k] = v
            else:
                ctrl[k] = v
        level["controller"] = ctrl
        out.append(level)
    return out


def _flat(table: dict, prefix: str = "") -> dict:
    """``{vehicle = {mass = ...}}`` (TOML's unquoted ``vehicle.mass = ...``) →
    ``{"vehicle.mass": ...}``: a field path either way."""
    out = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def sweep_definition(path: str | Path, args: argparse.Namespace | None = None):
    """(scenario dict, Design, {chunk, metric}) from the [sweep] table and the command line."""
    from ..studies.designs import Design

    d = read_scenario_dict(path)
    table = d.get("sweep")
    if table is None and isinstance(d.get("batch"), dict):
        # a [batch] table (quadtrack batch) is a random design: its samples, seed and vary
        table = {k: d["batch"][k] for k in ("samples", "seed", "vary") if k in d["batch"]}
    table = {} if table is None else table
    if not isinstance(table, dict):
        raise ConfigError("[sweep] must be a table")
    for k in table:
        if k not in SWEEP_KEYS:
            raise ConfigError(f"sweep.{k}: unknown field; allowed: {', '.join(SWEEP_KEYS)}")
    for k in ("grid", "vary"):
        if not isinstance(table.get(k, {}), dict):
            raise ConfigError(f"sweep.{k} must be a table {{FIELD = ...}}")
    grid = _flat(table.get("grid", {}))
    vary = _flat(table.get("vary", {}))
    from ..studies.designs import parse_pairs

    a = args
    if a is not None:
        grid.update(parse_pairs(a.grid or (), "--grid"))
        vary.update(parse_pairs(a.vary or (), "--vary"))
    given = {k: table[k] for k in SAMPLE_KEYS if k in table}
    if a is not None and any(getattr(a, k, None) is not None for k in SAMPLE_KEYS):
        given = {k: getattr(a, k) for k in SAMPLE_KEYS if getattr(a, k, None) is not None}
    if len(given) > 1:
        raise ConfigError(f"sweep: give one of samples, sobol, lhs, not {' and '.join(given)}")
    key, n = next(iter(given.items()), ("samples", None))
    seed = a.seed if a is not None and a.seed is not None else table.get("seed", 0)
    seeds = a.seeds if a is not None and a.seeds is not None else table.get("seeds")
    controllers = table.get("controllers")
    if controllers is not None and not isinstance(controllers, list):
        raise ConfigError("sweep.controllers must be an array of tables [[sweep.controllers]]")
    if a is not None and a.controllers:
        controllers = parse_controllers(a.controllers, a.labels)
    elif a is not None and a.labels:
        raise ConfigError("--labels needs --controllers")
    chunk = a.chunk if a is not None and a.chunk is not None else table.get("chunk")
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int)
                              or chunk < 1):
        raise ConfigError(f"sweep.chunk must be a positive integer, got {chunk!r}")
    metric = a.metric if a is not None and a.metric else table.get("metric",
                                                                   "e_pos_last_10s_max")
    from ..engines.batch import METRIC_COLUMNS
    from ..studies.tables import POSITION_COLUMNS

    allowed = ("t_end", *METRIC_COLUMNS, *POSITION_COLUMNS)
    if metric not in allowed:
        raise ConfigError(f"--metric {metric!r}: not a metric; allowed: {', '.join(allowed)}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        design = Design(grid=grid, vary=vary, samples=n, method=METHOD_OF[key], seed=seed,
                        seeds=seeds, controllers=controllers)
    for w in caught:
        print(f"quadtrack: warning: {w.message}", file=sys.stderr)
    return d, design, {"chunk": chunk, "metric": metric}


#: What each [sweep] key means (read by :func:`sweep_definition`): key → (type, meaning).
SWEEP_DOCS: dict[str, tuple[str, str]] = {
    "grid": ("table {FIELD = GRID}", "grid fields, full factorial (`--grid FIELD=GRID`, which "
                                     "adds to and overrides this table); GRID is "
                                     "linspace(a,b,n), geomspace(a,b,n), values(v1,v2,...) or a "
                                     "list of values"),
    "vary": ("table {FIELD = DIST}", "varied fields, drawn `samples`, `sobol` or `lhs` times "
                                     "(`--vary FIELD=DIST`); DIST as in [batch] or any "
                                     "scipy.stats distribution by name with scipy's "
                                     "parametrisation, e.g. truncnorm(-2,2,loc=0.74,scale=0.05)"),
    "samples": ("integer ≥ 1", "N pseudo-random samples of the varied fields (`--samples`)"),
    "sobol": ("integer ≥ 1", "N scrambled Sobol' points of the varied fields, a power of 2 "
                             "(`--sobol`)"),
    "lhs": ("integer ≥ 1", "an N-point Latin hypercube of the varied fields (`--lhs`)"),
    "seed": ("integer ≥ 0", "seed of the design: random draws and scrambling (`--seed`)"),
    "seeds": ("integer ≥ 1", "fly every point K times, replicate k with the k-th of K seeds as "
                             "simulation.seed, the same K at every point (`--seeds`)"),
    "controllers": ("array of tables", "controller levels `[[sweep.controllers]]`, each a "
                                       "`label` and scenario overrides (`controller.type`, "
                                       "`controller.design`, `plant.model`, ...) merged like "
                                       "`extends`, or `controller = \"@SCENARIO\"` for the "
                                       "controller of a scenario file, gains included "
                                       "(`--controllers`)"),
    "chunk": ("integer ≥ 1", "runs per chunk, one compiled batch and one Parquet file "
                             "(`--chunk`; unset: about 16 chunks per worker, 64-4096)"),
    "metric": ("string", "the metric of the map figure (`--metric`)"),
}


def sweep_spec(path: str | Path) -> dict:
    """The [sweep] table of a file as :func:`sweep_definition` reads it: every key of
    :data:`SWEEP_KEYS` with its value or default (None: unset), as plain data."""
    _, design, opts = sweep_definition(path)
    n = {k: design.samples if design.samples is not None and METHOD_OF[k] == design.method
         else None for k in SAMPLE_KEYS}
    return {"grid": {f: v.tolist() for f, v in design.grid.items()},
            "vary": {f: str(v) for f, v in design.vary.items()}, **n, "seed": design.seed,
            "seeds": design.seeds,
            "controllers": [{"label": lv.label, **lv.overrides} for lv in design.controllers]
            or None, "chunk": opts["chunk"], "metric": opts["metric"]}


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run the study and write its tables, Dataset, summary and figures."""
    from .._cache import compile_notice
    from ..studies.designs import builder_for
    from ..studies.sweep import run_sweep

    base, design, opts = sweep_definition(args.scenario, args)
    if len(design) == 0:
        raise ConfigError("sweep: the design has no runs")
    name = str(base.get("name", Path(args.scenario).stem))
    builder = builder_for(base, design, name)
    for w in builder(0, {}, 0).warnings():
        print(f"quadtrack: warning: {w}", file=sys.stderr)
    client = cluster = None
    if args.scheduler is not None or args.workers is not None:
        from ..studies.cluster import close, make_client

        client, cluster = make_client(args.scheduler, args.workers, args.threads_per_worker)
    print(f"{design!r} of {args.scenario}"
          + (f" on {client.scheduler.address}" if client is not None else ""), file=sys.stderr)
    t0 = time.perf_counter()
    try:
        with compile_notice():
            res = run_sweep(design, base, args.out, chunk=opts["chunk"], resume=args.resume,
                            client=client, progress=not args.no_progress, force=args.force,
                            name=name, figures=not args.no_figures, metric=opts["metric"],
                            csv=not args.no_csv, scenario_label=str(args.scenario))
    finally:
        if client is not None:
            close(client, cluster)
    wall = time.perf_counter() - t0
    s = res.summary
    counts = ", ".join(f"{v} {k}" for k, v in s.get("outcome_counts", {}).items() if v)
    if not res.complete:
        print(f"quadtrack: interrupted: {s.get('runs_finished', 0)} of {res.runs} runs in "
              f"{len(res.chunks_run) + res.chunks_resumed} of {res.chunks} chunks are in "
              f"{res.out}/chunks; rerun with --resume to finish", file=sys.stderr)
        return 130
    rate = s.get("runs_per_second")
    resumed = f", {res.chunks_resumed} chunks resumed" if res.chunks_resumed else ""
    print(f"{res.runs} runs in {wall:.2f} s ({rate or 0:.1f} runs/s{resumed}): {counts}")
    print(f"wrote {res.out}: " + ", ".join(s.get("files", [])) + ", summary.json")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    """Redraw a study's figures from its saved results (no simulation)."""
    from ..engines.batch import METRIC_COLUMNS
    from ..plots import save_figures
    from ..studies import figures as F
    from ..studies.tables import POSITION_COLUMNS, _need

    d = Path(args.study)
    runs = d / "runs.parquet"
    if not runs.is_file():
        raise ConfigError(f"{d}: no runs.parquet (not a finished study; an interrupted one "
                          f"finishes with quadtrack sweep … --resume)")
    allowed = ("t_end", *METRIC_COLUMNS, *POSITION_COLUMNS)
    if args.metric not in allowed:
        raise ConfigError(f"--metric {args.metric!r}: not a metric; allowed: "
                          f"{', '.join(allowed)}")
    pd = _need("pandas")
    df = pd.read_parquet(runs)
    ds = None
    if (d / "study.nc").is_file():
        from ..studies.tables import load_study

        ds = load_study(d)
    out = Path(args.out) if args.out else d
    figs = F.study_figures(df, ds, args.metric)
    if ds is not None and (args.x or args.y):
        try:
            figs["fig_outcome_map"] = F.outcome_map(ds, args.x, args.y)
            figs[f"fig_map_{args.metric}"] = F.metric_map(ds, args.metric, args.x, args.y)
        except ValueError as exc:
            raise ConfigError(f"--x/--y: {exc}") from exc
    names = [p.name for p in save_figures(figs, out)]
    _record(out, names)
    print(f"wrote {len(names)} figures to {out}: {', '.join(names)}")
    return 0


def _record(out: Path, names: list[str]) -> None:
    """Add files to the directory's output manifest (a later run removes them if stale)."""
    from ..outputs import MANIFEST, write_json

    m = out / MANIFEST
    try:
        data = json.loads(m.read_text())
    except (OSError, ValueError):
        data = {"state": "complete", "files": []}
    if isinstance(data, dict) and isinstance(data.get("files"), list):
        data["files"] = sorted(set(data["files"]) | set(names))
        write_json(m, data)


def register(subparsers: Any) -> None:
    """Add the ``sweep`` and ``plot`` subcommands (dispatch: args.func)."""
    p = subparsers.add_parser(
        "sweep", help="a study over a design (grids, Sobol', LHS, distributions, seeds, "
        "controllers), here or on Dask", description=plain_text(__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", help="scenario TOML file or packaged name (may contain a "
                   "[sweep] table)")
    p.add_argument("--grid", action="append", metavar="FIELD=GRID",
                   help="a grid field: linspace(a,b,n), geomspace(a,b,n), values(...) "
                   "(repeatable: full factorial)")
    p.add_argument("--vary", action="append", metavar="FIELD=DIST",
                   help="a varied field (repeatable); DIST as in quadtrack batch or a "
                   "scipy.stats distribution by name")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--samples", type=int, default=None, metavar="N",
                   help="N pseudo-random samples of the varied fields")
    g.add_argument("--sobol", type=int, default=None, metavar="N",
                   help="N scrambled Sobol' points (a power of 2 keeps their balance)")
    g.add_argument("--lhs", type=int, default=None, metavar="N", help="N-point Latin hypercube")
    p.add_argument("--seed", type=int, default=None, help="seed of the design (default 0)")
    p.add_argument("--seeds", type=int, default=None, metavar="K",
                   help="fly every point K times with K seeds (simulation.seed)")
    p.add_argument("--controllers", default=None, metavar="SPEC,...",
                   help="controller levels, e.g. 'paper:design=rigid,geometric,pid'")
    p.add_argument("--labels", default=None, help="labels of the controller levels")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--chunk", type=int, default=None,
                   help="runs per chunk (one compiled batch, one Parquet file; default about "
                   "16 chunks per worker, 64-4096)")
    p.add_argument("--resume", action="store_true",
                   help="run only the chunks DIR/manifest.json does not list as finished")
    c = p.add_mutually_exclusive_group()
    c.add_argument("--workers", type=int, default=None, metavar="N",
                   help="run the chunks on a local Dask cluster of N worker processes")
    c.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the chunks on the Dask cluster at ADDRESS (tcp://host:8786)")
    p.add_argument("--threads-per-worker", type=int, default=1,
                   help="threads per local Dask worker (numba threads of its batches)")
    p.add_argument("--metric", default=None, help="metric of the map figure "
                   "(default e_pos_last_10s_max)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--no-csv", action="store_true", help="skip runs.csv (Parquet only)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--force", action="store_true",
                   help="run even runs beyond the work budget (very long or very fine runs)")
    p.set_defaults(func=cmd_sweep)

    p = subparsers.add_parser("plot", help="redraw a study's figures from its saved results",
                              description="Redraw the figures of a finished study "
                              "(quadtrack sweep) from DIR/runs.parquet and DIR/study.nc, "
                              "without simulating.")
    p.add_argument("study", help="the study's directory (quadtrack sweep --out)")
    p.add_argument("--metric", default="e_pos_last_10s_max", help="metric of the map")
    p.add_argument("--x", default=None, help="grid field on the x axis of the maps")
    p.add_argument("--y", default=None, help="grid field on the y axis of the maps")
    p.add_argument("--out", default=None, help="where to write the figures (default: DIR)")
    p.set_defaults(func=cmd_plot)


__all__ = ["SWEEP_DOCS", "SWEEP_KEYS", "cmd_plot", "cmd_sweep", "parse_controllers",
           "register", "sweep_definition", "sweep_spec"]
