"""CLI subcommands over several runs: ``variants`` (the paper, its erratum and each option
beyond it) and ``compare`` (several controllers on one scenario)."""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

from ..config import ConfigError, load_scenario
from ..controllers import CONTROLLERS, Controller
from ..outputs import OutputDir, atomic_path, write_json
from ..simulation import simulate
from ..study import (
    leave_one_out,
    markdown_table,
    replace_between_markers,
    run_variants,
    table_row,
    write_table,
)

README_COLUMNS = ("variant", "plant", "outcome", "t_end", "rms_x", "rms_y", "rms_z", "rms_psi",
                  "last10_x", "last10_y", "last10_z", "last10_psi",
                  "thrust_max", "L_abs_max", "M_abs_max", "N_abs_max")


COMPARE_COLUMNS = ("variant", "outcome", "rms_x", "rms_y", "rms_z", "rms_psi",
                   "peak_x", "peak_y", "peak_z", "lastq_x", "lastq_y", "lastq_z", "lastq_psi",
                   "settling_time",
                   "thrust_max", "L_abs_max", "M_abs_max", "N_abs_max", "rotor_saturation_time")


def check_readme(path: str | None, *markers: str) -> None:
    """Fail before any run when --readme names a file that is missing or lacks the markers."""
    if path is None:
        return
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f"--readme {p}: cannot read it ({exc.strerror or exc})") from exc
    for m in markers:
        if f"<!-- {m}:start -->" not in text or f"<!-- {m}:end -->" not in text:
            raise ConfigError(f"--readme {p}: no <!-- {m}:start --> … <!-- {m}:end --> markers")


def cmd_variants(args: argparse.Namespace) -> int:
    from ..plots import erratum_figure, overlay, path_figure, save_figure  # matplotlib: here

    check_readme(args.readme, "variants-table", "options-table")
    out = OutputDir(args.out)
    runs = run_variants()
    rows = [table_row(label, sc, res) for label, sc, res in runs]
    write_table(rows, out, "variants")
    loo = leave_one_out()
    loo_rows = [table_row(label, sc, res) for label, sc, res in loo]
    write_table(loo_rows, out, "options_leave_one_out")
    save_figure(overlay({f"{lbl} / {sc.plant_model}": res for lbl, sc, res in runs},
                        title="Paper experiment: variants"), out.file("fig_variants_errors.png"))
    save_figure(erratum_figure(runs[1][2], runs[2][2]), out.file("fig_erratum.png"))
    save_figure(path_figure({f"{lbl} / {sc.plant_model}": res for lbl, sc, res in runs[1:3]}),
                out.file("fig_erratum_path.png"))
    out.finish()
    print(markdown_table(rows, README_COLUMNS))
    print(markdown_table(loo_rows, README_COLUMNS))
    if args.readme:
        ok1 = replace_between_markers(args.readme, "variants-table",
                                      markdown_table(rows, README_COLUMNS))
        ok2 = replace_between_markers(args.readme, "options-table",
                                      markdown_table(loo_rows, README_COLUMNS))
        print(f"updated {args.readme}" if ok1 and ok2 else f"markers not found in {args.readme}")
    print(f"wrote {out.path}/variants.csv, variants.md, options_leave_one_out.*, figures")
    return 0


def parse_controller_spec(spec: str) -> tuple[str, dict]:
    """'paper:design=rigid:yaw=exact' → ('paper', {'design': 'rigid', 'yaw': 'exact'})."""
    name, *opts = spec.strip().split(":")
    if name not in CONTROLLERS:
        raise ConfigError(f"--controllers: unknown controller {name!r}; allowed: "
                          f"{', '.join(sorted(CONTROLLERS))}")
    table: dict = {"type": name}
    for o in opts:
        if "=" not in o:
            raise ConfigError(f"--controllers: option {o!r} of {name} must be key=value")
        k, v = o.split("=", 1)
        try:
            table[k] = tomllib.loads(f"v = {v}")["v"]
        except tomllib.TOMLDecodeError:
            table[k] = v
    return name, table


def controller_from_spec(spec: str) -> Controller:
    """A controller from a --controllers entry: ``name:key=value:…`` (a registered law and
    its options, as for compare) or ``@SCENARIO`` (the controller of a scenario file or a
    packaged scenario, gains included, e.g. ``@circle_robust``)."""
    spec = spec.strip()
    if spec.startswith("@"):
        try:
            return load_scenario(spec[1:]).controller
        except ConfigError as exc:
            raise ConfigError(f"--controllers {spec!r}: {exc}") from exc
    name, table = parse_controller_spec(spec)
    try:
        return CONTROLLERS[name].from_config(table)
    except ConfigError as exc:
        raise ConfigError(f"--controllers {spec!r}: {exc}") from exc


def labelled_controllers(args: argparse.Namespace) -> list[tuple[str, Controller]]:
    """(label, controller) for each entry of --controllers, labelled by --labels (one per
    controller) or by the entry itself; every controller built before any run."""
    specs = args.controllers.split(",")
    labels = args.labels.split(",") if args.labels else [s.strip() for s in specs]
    if len(labels) != len(specs):
        raise ConfigError(f"--labels: give one label per controller ({len(specs)}), "
                          f"got {len(labels)}")
    return [(label, controller_from_spec(spec)) for spec, label in zip(specs, labels, strict=True)]


def cmd_compare(args: argparse.Namespace) -> int:
    from ..plots import overlay, path_figure, save_figure

    check_readme(args.readme, "compare-table")
    base = load_scenario(args.scenario)
    # every controller first (errors before any run), on the scenario's plant and belief
    labelled = [(label, base.with_(controller=ctrl)) for label, ctrl in labelled_controllers(args)]
    out = OutputDir(args.out)
    results, rows = {}, []
    for label, sc in labelled:
        res = simulate(sc)
        results[label] = res
        rows.append(table_row(label, sc, res))
        print(f"{label:<40} {res.message}")
    write_table(rows, out, "compare")
    save_figure(overlay(results, title=f"{base.name}: controllers"),
                out.file("fig_compare_errors.png"))
    save_figure(path_figure(results), out.file("fig_compare_path.png"))
    write_json(out.file("compare.json"), rows)
    out.finish()
    print(markdown_table(rows))
    if args.readme:
        ok = replace_between_markers(args.readme, "compare-table",
                                     markdown_table(rows, COMPARE_COLUMNS))
        print(f"updated {args.readme}" if ok else f"markers not found in {args.readme}")
    print(f"wrote {out.path}/compare.csv, compare.md, compare.json and figures")
    return 0


def cmd_robustness(args: argparse.Namespace) -> int:
    """Controllers × conditions: the table (robustness.md/csv/json) and its figure."""
    from .. import robustness as rb
    from ..config import read_scenario_dict
    from ..plots import robustness_figure, save_figure
    from ..study import write_records

    check_readme(args.readme, "robustness-table")
    base = read_scenario_dict(args.scenario)
    controllers = labelled_controllers(args)
    names = args.conditions.split(",") if args.conditions else rb.DEFAULT_CONDITIONS
    conditions = [rb.load_condition(n.strip()) for n in names]
    out = OutputDir(args.out)
    cells = rb.robustness(base, controllers, conditions, seeds=args.seeds,
                          progress=not args.no_progress)
    table = rb.markdown(cells, conditions)
    with atomic_path(out.file("robustness.md")) as tmp:
        tmp.write_text(table)
    recs = rb.records(cells)
    write_records(recs, out.file("robustness.csv"))
    write_json(out.file("robustness.json"), recs)
    save_figure(robustness_figure(cells, conditions), out.file("fig_robustness.png"))
    out.finish()
    print(table)
    if args.readme:
        replace_between_markers(args.readme, "robustness-table", table)
        print(f"updated {args.readme}")
    print(f"wrote {out.path}/robustness.md, robustness.csv, robustness.json and "
          f"fig_robustness.png")
    return 0


def register(sub) -> None:
    """Add the ``variants`` and ``compare`` subcommands to the main parser."""
    p = sub.add_parser("variants", help="the paper's experiment, its erratum and each option "
                       "beyond the paper, as a table and figures")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--readme", default=None,
                   help="also rewrite the tables between markers in this README")
    p.set_defaults(func=cmd_variants)

    p = sub.add_parser("compare", help="several controllers on one scenario's plant and "
                       "reference")
    p.add_argument("scenario")
    p.add_argument("--controllers", required=True,
                   help="comma-separated names with optional options, e.g. "
                        "'paper:design=rigid,geometric,pid', or @SCENARIO for the "
                        "controller of a scenario file (gains included), e.g. @circle_robust")
    p.add_argument("--labels", default=None, help="comma-separated labels for the table")
    p.add_argument("--out", required=True)
    p.add_argument("--readme", default=None,
                   help="also rewrite the table between compare-table markers in this README")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("robustness", help="controllers × conditions (mismatch, motor lag, "
                       "drag, wind, turbulence, sensor noise, delay, …): a table and a figure")
    p.add_argument("scenario", help="the base scenario the conditions are laid over "
                   "(e.g. circle_rigid)")
    p.add_argument("--controllers", required=True,
                   help="comma-separated names with options, as for compare")
    p.add_argument("--labels", default=None, help="comma-separated labels for the rows")
    p.add_argument("--conditions", default=None,
                   help="comma-separated condition names or files (default: all packaged: "
                        "nominal, mass_plus20, …; see scenarios/conditions)")
    p.add_argument("--seeds", type=int, default=3,
                   help="runs per condition with random inputs (turbulence, sensor noise)")
    p.add_argument("--out", required=True)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--readme", default=None,
                   help="also rewrite the table between robustness-table markers here")
    p.set_defaults(func=cmd_robustness)
