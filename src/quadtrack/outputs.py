"""Writing a run to disk: timeseries.csv, metrics.json and the figures."""

from __future__ import annotations

import json
from pathlib import Path

from .analysis import metrics
from .results import SimulationResult


def write_run(result: SimulationResult, outdir: str | Path, *, figures: bool = True,
              extra: dict | None = None) -> dict:
    """Write ``result`` into ``outdir``; returns the metrics dict written to metrics.json."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    result.to_csv(out / "timeseries.csv")
    m = metrics(result)
    m["message"] = result.message
    m["scenario"] = result.info
    if extra:
        m.update(extra)
    if figures:
        from .plots import paper_figures

        m["figures"] = [p.name for p in paper_figures(result, out)]
    (out / "metrics.json").write_text(json.dumps(m, indent=2, default=float) + "\n")
    return m
