"""Command-line interface: ``quadtrack run | reproduce | validate | gains | batch | …``.

Exit codes: 0 success (a run that stops at the tilt limit or diverges is still a result:
its status is printed and written), 2 invalid input (the message names the field and the
allowed values), 130 interrupted (Ctrl-C; what finished is written).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from dataclasses import asdict

from .. import __version__
from ..config import ConfigError, load_scenario
from ..simulation import ENGINES


def _print_summary(m: dict) -> None:
    print(m["message"])
    print(f"  outcome: {m['outcome']} (position error within {m['settle_tol']:g} m over the "
          f"last quarter: {'yes' if m['settled'] else 'no'})")
    for axis, v in m["errors"].items():
        unit = "rad" if axis == "psi" else "m"
        print(f"  e_{axis:<3} rms {v['rms']:.4g} {unit}  peak {v['peak']:.4g}  "
              f"last quarter max {v['last_quarter_max']:.4g}")


def warn(text: str) -> None:
    """A warning line on stderr."""
    print(f"quadtrack: warning: {text}", file=sys.stderr)


def cmd_run(args: argparse.Namespace) -> int:
    from .._cache import compile_notice
    from ..outputs import simulate_to_directory

    scenario = load_scenario(args.scenario)
    for w in scenario.warnings():
        warn(w)
    with compile_notice():
        res, m = simulate_to_directory(scenario, args.out, engine=args.engine,
                                       figures=not args.no_figures, force=args.force)
    _print_summary(m)
    print(f"wrote {args.out}/timeseries.csv, metrics.json" + ("" if args.no_figures
                                                              else " and figures"))
    return 130 if res.status_name == "interrupted" else 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    args.scenario = "paper"
    return cmd_run(args)


def cmd_validate(args: argparse.Namespace) -> int:
    from ..config import read_scenario_dict
    from .batch import batch_definition

    s = load_scenario(args.scenario)
    table = read_scenario_dict(args.scenario).get("batch")
    if table is not None:  # the [batch] table too: its fields and its varied fields
        samples = None if isinstance(table, dict) and "samples" in table else 1
        batch_definition(args.scenario, samples, None, (), None)
    if read_scenario_dict(args.scenario).get("sweep") is not None:  # and the [sweep] table
        from .sweep import sweep_definition

        sweep_definition(args.scenario)
    w = s.work_estimate()
    print(f"{args.scenario}: valid ({s.name}: {s.plant_model} plant, "
          f"{s.controller.name} controller, {s.duration:g} s, {w['steps']:,} steps, "
          f"≈ {w['seconds']:.2g} s on the {w['engine']} engine)")
    for text in s.warnings():
        warn(text)
    if not args.force:
        s.check_budget(stream=s.engine == "rk4")
    return 0


def _poles(text: str, field: str) -> list[complex]:
    try:
        return [complex(v.strip().replace("i", "j")) for v in text.split(",")]
    except ValueError as exc:
        raise ConfigError(f"{field}: expected comma-separated numbers such as -1.5,-1.75 "
                          f"(complex as -1+0.5j, in conjugate pairs), got {text!r}") from exc


def cmd_gains(args: argparse.Namespace) -> int:
    """Print PaperGains placing the given poles, as a [controller.gains] TOML table."""
    from ..controllers import PaperGains

    try:
        g = PaperGains.from_poles(
            altitude=_poles(args.altitude, "--altitude"),
            estimator=_poles(args.estimator, "--estimator"),
            planar=_poles(args.planar, "--planar"),
            yaw=_poles(args.yaw, "--yaw") if args.yaw else None, sigma=args.sigma,
            delta=args.delta)
    except ConfigError as exc:
        loop = str(exc).split("poles of the ", 1)[-1].split(" loop", 1)[0]
        flag = f"--{loop}" if loop in ("altitude", "estimator", "planar", "yaw") else "gains"
        raise ConfigError(f"{flag}: {exc}") from exc
    print("[controller.gains]")
    for k, v in asdict(g).items():
        print(f"{k} = {float(f'{v:.12g}')!r}")  # 12 digits: no float noise (2.625, not …04)
    return 0


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--engine", choices=ENGINES, default=None,
                   help="override the scenario's engine")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--force", action="store_true",
                   help="run even beyond the work budget (very long or very fine runs)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="quadtrack",
        description="Nonlinear trajectory-tracking control of quadrotors (simulation).")
    parser.add_argument("--version", action="version", version=f"quadtrack {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("run", help="simulate a scenario file")
    p.add_argument("scenario", help="scenario TOML file, or the name of a packaged one "
                   "(paper, circle_rigid, …)")
    _add_run_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("reproduce", help="the paper's experiment (Section IV), with figures")
    _add_run_options(p)
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("validate", help="check a scenario file without running it (fields, "
                       "work budget)")
    p.add_argument("scenario")
    p.add_argument("--force", action="store_true", help="do not check the work budget")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("gains", help="gains of the paper's law from desired closed-loop poles",
                       description="Pole placement for the paper's law. Give negative poles "
                       "with '=', e.g. --planar=-1,-1,-1.5,-2 (complex as -1+0.5j).")
    p.add_argument("--altitude", default="-1.5,-1.75", help="2 poles (λ² + k_d λ + k_p)")
    p.add_argument("--estimator", default="-1.5,-1.75,-2.5", help="3 poles of the estimator")
    p.add_argument("--planar", default="-0.5,-0.5,-0.75,-1.25", help="4 planar poles")
    p.add_argument("--yaw", default=None, help="2 yaw poles (default: those of Table 2)")
    p.add_argument("--sigma", type=float, default=10.0)
    p.add_argument("--delta", type=float, default=1.02)
    p.set_defaults(func=cmd_gains)

    from . import batch, study, sweep

    for module in (batch, study, sweep):
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        try:
            args = build_parser().parse_args(argv)
            code = int(args.func(args) or 0)
        except SystemExit as exc:  # --help, --version and argparse's own usage errors (2)
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        sys.stdout.flush()  # a closed pipe shows here, not in Python's flush at exit
        return code
    except ConfigError as exc:
        print(f"quadtrack: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("quadtrack: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (`quadtrack … | head`): exit quietly, without a traceback
        # from Python flushing stdout at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


def console(argv: Sequence[str] | None = None) -> int:
    """The ``quadtrack`` executable: :func:`main`, then the process's objects frozen out of
    the cyclic collector (:func:`gc.freeze`) for the exit that follows. Python's shutdown
    otherwise collects repeatedly over everything numba and matplotlib left alive: 0.5–0.8 s
    of a 2–4 s warm ``quadtrack reproduce``, reclaiming nothing a finished command needs
    (its files are written and closed; exit handlers still run)."""
    import gc

    code = main(argv)
    gc.freeze()
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(console())
