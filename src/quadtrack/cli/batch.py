"""``quadtrack batch``: Monte-Carlo runs of a scenario with varied fields.

::

    quadtrack batch SCENARIO --samples N --seed S --vary FIELD=DIST ... --out DIR [--keep K]

FIELD is a dotted path into the scenario file's tables, with an optional list index:
``initial.position[0]``, ``initial.euler_deg[1]``, ``vehicle.mass``, ``belief.mass``,
``controller.gains.kp``, ``reference.omega``, ``simulation.duration``, …
DIST is one of ``normal(mu,sd)``, ``uniform(a,b)``, ``choice(a,b,c,...)`` or a constant
(a number, true/false, or a word such as ``rigid``).

The controller's belief is fixed by the scenario file: varying ``vehicle.*`` changes the
true plant only; vary ``belief.*`` to change what the controller believes. Each run gets
its own random seed (turbulence, sensor and motor noise; the ``simulation.seed`` column),
drawn from the batch seed, unless ``simulation.seed`` is varied.

The scenario file may carry the batch itself (command-line values override it)::

    [batch]
    samples = 1000
    seed = 1
    keep = 0
    vary = {"initial.position[0]" = "uniform(5,15)", "belief.mass" = "normal(0.74,0.05)"}

Writes ``DIR/runs.csv`` (index, the varied values, status, outcome, t_end, metrics; one
row per run, written chunk by chunk as the batch goes), ``DIR/summary.json`` (outcome and
status counts, quantiles of every metric, the batch definition, timing; strict JSON)
and, with ``--keep K``, the full time series of the first K runs
as ``DIR/series/run_NNNNN.csv``. Progress is shown on stderr (tqdm).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import (
    current_list,
    read_scenario_dict,
    scenario_from_dict,
    set_dotted,
    vehicle_table,
)
from ..layout import STATUS_INTERRUPTED
from ..validation import ConfigError

#: ``--engine`` values: engines.batch.ENGINES (not imported here: ``--help`` stays fast)
BATCH_ENGINES = ("auto", "lanes", "scalar")

DIST_FORMS = "normal(mu,sd), uniform(a,b), choice(a,b,...) or a constant (number, true/false, word)"
FIELD_FORMS = ("a dotted path into the scenario tables with an optional list index, e.g. "
               "initial.position[0], vehicle.mass, belief.mass, controller.gains.kp, "
               "reference.omega")
BATCH_KEYS = ("samples", "seed", "vary", "keep")
_FIELD_RE = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*(\[\d+\])?$")
_DIST_RE = re.compile(r"^\s*(normal|uniform|choice)\s*\((.*)\)\s*$")


def _literal(tok: str) -> Any:
    """A DIST argument: int, float, bool or a bare/quoted word."""
    tok = tok.strip()
    if not tok:
        raise ValueError("empty value")
    for conv in (int, float):
        try:
            return conv(tok)
        except ValueError:
            pass
    if tok.lower() in ("true", "false"):
        return tok.lower() == "true"
    return tok.strip("'\"")


@dataclass(frozen=True)
class Dist:
    """A sampling distribution for one field: kind in normal, uniform, choice, const."""

    kind: str
    args: tuple

    @classmethod
    def parse(cls, field: str, text: Any) -> Dist:
        """Parse DIST text (or a TOML number/bool) for ``field``; errors name both."""
        if isinstance(text, bool | int | float):
            return cls("const", (text,))
        if not isinstance(text, str):
            raise ConfigError(f"--vary {field}: distribution must be text, got {text!r}; "
                              f"allowed: {DIST_FORMS}")
        m = _DIST_RE.match(text)
        try:
            if m is None:
                if "(" in text or ")" in text or "," in text:
                    raise ValueError("unknown form")
                return cls("const", (_literal(text),))
            kind = m.group(1)
            args = tuple(_literal(a) for a in m.group(2).split(","))
        except ValueError as exc:
            raise ConfigError(f"--vary {field}={text}: cannot parse ({exc}); allowed: "
                              f"{DIST_FORMS}") from exc
        if kind in ("normal", "uniform"):
            if len(args) != 2 or not all(isinstance(a, int | float) and not isinstance(a, bool)
                                         and math.isfinite(a) for a in args):
                raise ConfigError(f"--vary {field}={text}: {kind} takes two finite numbers; "
                                  f"allowed: {DIST_FORMS}")
            if kind == "normal" and args[1] < 0:
                raise ConfigError(f"--vary {field}={text}: normal needs sd >= 0")
            if kind == "uniform" and args[1] < args[0]:
                raise ConfigError(f"--vary {field}={text}: uniform needs a <= b")
            if kind == "uniform" and not math.isfinite(args[1] - args[0]):
                raise ConfigError(f"--vary {field}={text}: the range b − a overflows; give "
                                  f"bounds whose difference is finite")
        elif len(args) < 1:
            raise ConfigError(f"--vary {field}={text}: choice needs at least one value")
        return cls(kind, args)

    def sample(self, rng: np.random.Generator, n: int) -> list:
        """n draws (Python scalars, so they go into a scenario dict as TOML values would)."""
        if self.kind == "normal":
            return [float(v) for v in rng.normal(self.args[0], self.args[1], n)]
        if self.kind == "uniform":
            return [float(v) for v in rng.uniform(self.args[0], self.args[1], n)]
        if self.kind == "choice":
            idx = rng.integers(0, len(self.args), n)
            return [self.args[int(i)] for i in idx]
        return [self.args[0]] * n

    def __str__(self) -> str:
        if self.kind == "const":
            return str(self.args[0])
        return f"{self.kind}({','.join(str(a) for a in self.args)})"


def parse_vary(items: Sequence[str] | dict) -> dict[str, Dist]:
    """``["FIELD=DIST", ...]`` or ``{FIELD: DIST}`` → {FIELD: Dist}; errors name the field."""
    pairs = list(items.items()) if isinstance(items, dict) else []
    if not isinstance(items, dict):
        for it in items:
            if "=" not in it:
                raise ConfigError(f"--vary {it!r}: expected FIELD=DIST with FIELD {FIELD_FORMS} "
                                  f"and DIST {DIST_FORMS}")
            f, d = it.split("=", 1)
            pairs.append((f.strip(), d.strip()))
    out: dict[str, Dist] = {}
    for f, d in pairs:
        if not _FIELD_RE.match(f):
            raise ConfigError(f"--vary {f!r}: not a field path; FIELD must be {FIELD_FORMS}")
        out[f] = Dist.parse(f, d)
    return out


class VariedScenarios(Sequence):
    """A lazy sequence of scenarios: the base scenario dict with sampled field values.

    The belief is fixed when the base scenario is made (the package's one rule, see
    :mod:`quadtrack.simulation`): it is spelled out in full here, so ``vehicle.*`` fields
    perturb the true plant only, and ``belief.*`` fields change what the controller
    believes, independently. A list entry the file does not spell out
    (``initial.euler_deg[0]``, ``vehicle.external_force[2]``) starts from the base
    scenario's value of that list.

    Scenario ``i`` is built (and validated) on access, so N can be large without
    holding N scenarios in memory.
    """

    def __init__(self, base: dict, values: dict[str, list], n: int, name: str = "batch") -> None:
        self.base = resolved_base({k: v for k, v in base.items() if k != "batch"}, values)
        self.values = values
        self.name = name
        if any(len(v) != n for v in values.values()):
            raise ValueError(f"every varied field needs {n} samples")
        self.n = n

    def __len__(self) -> int:
        return self.n

    def scenario_dict(self, i: int) -> dict:
        d = self.base
        for f, vals in self.values.items():
            try:
                d = set_dotted(d, f, vals[i])
            except (ConfigError, ValueError, TypeError, AttributeError) as exc:
                raise ConfigError(f"--vary {f}: {exc}; FIELD must be {FIELD_FORMS}") from exc
        return d

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(self.n))]
        d = self.scenario_dict(i)
        try:
            return scenario_from_dict(d, name=f"{self.name}[{i}]")
        except ConfigError as exc:
            vals = ", ".join(f"{f}={v[i]!r}" for f, v in self.values.items())
            raise ConfigError(f"batch run {i} ({vals}): {exc}") from exc


def resolved_base(base: dict, fields: Sequence[str]) -> dict:
    """The base scenario dict with the belief spelled out in full (fixed when the scenario is
    made) and every varied list the file does not spell out filled from the scenario."""
    sc = scenario_from_dict(base)
    out = {**base, "belief": vehicle_table(sc.belief)}
    for f in fields:
        m = re.match(r"^(.*)\[\d+\]$", f)
        if m is None:
            continue
        key = m.group(1)
        *tables, name = key.split(".")
        node: Any = out
        for part in tables:  # the (nested) table the list belongs to, as the file has it
            node = node.get(part, {}) if isinstance(node, dict) else None
        if isinstance(node, dict) and name not in node:
            seq = current_list(sc, key)
            if seq is not None:
                out = set_dotted(out, key, seq)
                if key == "initial.euler_deg":
                    out["initial"].pop("euler", None)
    return out


def _check_fields(base: dict, vary: dict[str, Dist]) -> None:
    """Fail early, naming the field, when a varied field is not a valid scenario field."""
    resolved = resolved_base({k: v for k, v in base.items() if k != "batch"}, list(vary))
    for f, dist in vary.items():
        probe = dist.sample(np.random.default_rng(0), 1)[0]
        try:
            scenario_from_dict(set_dotted(resolved, f, probe))
        except (ConfigError, ValueError, TypeError, AttributeError) as exc:
            raise ConfigError(f"--vary {f}={dist}: {exc}. FIELD must be {FIELD_FORMS}; DIST "
                              f"{DIST_FORMS}") from exc


def batch_definition(path: str | Path, samples: int | None, seed: int | None,
                     vary: Sequence[str], keep: int | None) -> tuple[dict, dict]:
    """(scenario dict, {samples, seed, keep, vary: {field: Dist}}) from file + command line."""
    d = read_scenario_dict(path)
    table = d.get("batch", {})
    if not isinstance(table, dict):
        raise ConfigError("[batch] must be a table")
    for k in table:
        if k not in BATCH_KEYS:
            raise ConfigError(f"batch.{k}: unknown field; allowed: {', '.join(BATCH_KEYS)}")
    file_vary = table.get("vary", {})
    if not isinstance(file_vary, dict):
        raise ConfigError("batch.vary must be a table {FIELD = DIST}")
    merged = parse_vary(file_vary)
    merged.update(parse_vary(vary))
    n = samples if samples is not None else table.get("samples")
    if n is None:
        raise ConfigError("batch: give --samples N or samples in the [batch] table")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"batch.samples must be a positive integer, got {n!r}")
    s = seed if seed is not None else table.get("seed", 0)
    if isinstance(s, bool) or not isinstance(s, int) or s < 0:
        raise ConfigError(f"batch.seed must be a non-negative integer, got {s!r}")
    k = keep if keep is not None else table.get("keep", 0)
    if isinstance(k, bool) or not isinstance(k, int) or k < 0:
        raise ConfigError(f"batch.keep must be a non-negative integer, got {k!r}")
    _check_fields(d, merged)
    return d, {"samples": n, "seed": s, "keep": min(k, n), "vary": merged}


RUN_SEED = "simulation.seed"


def sample_values(vary: dict[str, Dist], n: int, seed: int) -> dict[str, list]:
    """Draw n values per field, field by field in the given order, from one seeded stream;
    unless ``simulation.seed`` is varied, each run also gets its own seed (the random
    streams of turbulence and sensor and motor noise), drawn from a stream of its own so
    adding a varied field does not change them."""
    rng = np.random.default_rng(seed)
    values = {f: dist.sample(rng, n) for f, dist in vary.items()}
    if RUN_SEED not in values:
        seeds = np.random.default_rng([seed, 0x5EED]).integers(0, 2**48, n)
        values[RUN_SEED] = [int(s) for s in seeds]
    return values


def cmd_batch(args: argparse.Namespace) -> int:
    """Run the batch and write runs.csv, summary.json (and kept series) as it goes."""
    from .._cache import compile_notice
    from ..engines import run_batch
    from ..engines.batch import write_csv_rows
    from ..outputs import OutputDir, write_json

    if args.chunk < 1:
        raise ConfigError(f"--chunk must be an integer >= 1, got {args.chunk}")
    base, spec = batch_definition(args.scenario, args.samples, args.seed, args.vary or (),
                                  args.keep)
    values = sample_values(spec["vary"], spec["samples"], spec["seed"])
    scen = VariedScenarios(base, values, spec["samples"],
                           name=str(base.get("name", Path(args.scenario).stem)))
    for i in range(len(scen)):  # validate every sample (and its budget) before any CPU time
        sc = scen[i]
        if not args.force:
            try:
                sc.check_budget(sc.engine, stream=True)
            except ConfigError as exc:
                vals = ", ".join(f"{f}={v[i]!r}" for f, v in values.items())
                raise ConfigError(f"batch run {i} ({vals}): {exc}") from exc
    for w in scen[0].warnings():
        print(f"quadtrack: warning: {w}", file=sys.stderr)
    out = OutputDir(args.out)
    runs_csv = out.file("runs.csv")
    partial = runs_csv.with_name("runs.csv.partial")
    definition = {"scenario": str(args.scenario), "samples": spec["samples"],
                  "seed": spec["seed"], "vary": {f: str(d) for f, d in spec["vary"].items()}}
    t0 = time.perf_counter()
    with partial.open("w", newline="") as fh:
        def on_chunk(res, lo, hi):  # finished runs reach the disk as each chunk ends
            tab = res.table()[lo:hi]
            write_csv_rows(fh, tab, header=lo == 0)
            fh.flush()

        with compile_notice():
            res = run_batch(scen, keep_series=range(spec["keep"]),
                            progress=not args.no_progress, chunk=args.chunk,
                            params={f: np.asarray(v) for f, v in values.items()},
                            force=True, on_chunk=on_chunk, engine=args.engine)
    wall = time.perf_counter() - t0
    if res.complete:
        os.replace(partial, runs_csv)
    else:  # keep what finished, under the final name, and say it is incomplete
        done = int(np.sum(res.status != STATUS_INTERRUPTED))
        res.to_csv(runs_csv)
        partial.unlink(missing_ok=True)
        print(f"quadtrack: interrupted after {done} of {len(res)} runs; runs.csv has every "
              f"run, the unfinished ones with status 'interrupted'", file=sys.stderr)
    run_wall = wall - res.compile_time_s  # the runs alone: compiling is said apart
    summary = {**definition, "wall_time_s": wall, "compile_time_s": res.compile_time_s,
               "runs_per_second": spec["samples"] / run_wall if run_wall > 0 else None,
               **res.summary()}
    write_json(out.file("summary.json"), summary)
    for i, r in res.series.items():
        r.to_csv(out.file(f"series/run_{i:05d}.csv"))
    out.finish()
    counts = ", ".join(f"{v} {k}" for k, v in summary["outcome_counts"].items() if v)
    rate = summary["runs_per_second"]
    compiling = (f"; compiling took {res.compile_time_s:.1f} s first"
                 if res.compile_time_s > 0.5 else "")
    print(f"{spec['samples']} runs in {run_wall:.2f} s ({rate or 0:.1f} runs/s{compiling}): "
          f"{counts}")
    print(f"wrote {runs_csv}, {out.path / 'summary.json'}"
          + (f" and {len(res.series)} series in {out.path / 'series'}" if res.series else ""))
    return 0 if res.complete else 130


def plain_text(doc: str) -> str:
    """A docstring as help text: no reST markup (``literal``, ``::`` blocks)."""
    text = re.sub(r"``([^`]+)``", r"\1", doc)
    text = re.sub(r"::\n", ":\n", text)
    return re.sub(r"\n\s*:\n", "\n", text).strip()


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``batch`` subcommand to an argparse subparsers object (dispatch: args.func)."""
    p = subparsers.add_parser(
        "batch", help="Monte-Carlo batch of a scenario with varied fields",
        description=plain_text(__doc__), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", help="scenario TOML file or packaged name (may contain a "
                   "[batch] table)")
    p.add_argument("--samples", type=int, default=None, help="number of runs N")
    p.add_argument("--seed", type=int, default=None, help="random seed (default 0)")
    p.add_argument("--vary", action="append", metavar="FIELD=DIST",
                   help=f"vary a field; DIST is {DIST_FORMS} (repeatable)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--keep", type=int, default=None, metavar="K",
                   help="also write the full time series of the first K runs")
    p.add_argument("--chunk", type=int, default=256,
                   help="runs per parallel chunk (progress updates between chunks)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--engine", choices=BATCH_ENGINES, default="auto",
                   help="lanes: runs in lockstep groups vectorised across runs (continuous "
                   "control, compiled laws; the rest on the scalar kernel); scalar: one run "
                   "per thread; auto (default): lanes where a chunk has enough such runs")
    p.add_argument("--force", action="store_true",
                   help="run even runs beyond the work budget (very long or very fine runs)")
    p.set_defaults(func=cmd_batch)
    return p


__all__ = ["Dist", "VariedScenarios", "batch_definition", "cmd_batch", "parse_vary",
           "register", "sample_values"]
