"""Regenerate the README's generated tables and the figures under docs/figures.

    python scripts/regenerate_docs.py        # runs reproduce, variants, compare, robustness

Each command writes into out/docs/<name>; the figures and tables the README shows are
copied into docs/figures/<name>, and the tables between the README's markers are rewritten.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from quadtrack.cli import main

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "docs"
COMPARE = ("paper:design=rigid,paper:design=rigid:feedforward=true:gamma_dot=2:yaw=exact:"
           "estimator_init=at_rest,paper_fullstate:design=rigid,geometric,pid")
LABELS = "paper (rigid design),paper all options,paper full-state,geometric SE(3),cascaded PID"
ROBUST = ("paper:design=eq9,paper:design=rigid,paper:design=rigid:feedforward=true:gamma_dot=2:"
          "yaw=exact:estimator_init=at_rest,@circle_robust,@gusts_dryden,geometric,pid")
ROBUST_LABELS = ("paper (eq-9 design),paper (rigid design),paper all options,"
                 "paper robust (rejection),paper for gusts (order-2 observer + lagged thrust),"
                 "geometric SE(3),cascaded PID")
KEEP = {
    "paper": ("fig2_error_xy.png", "fig3_error_z_psi.png", "fig4_thrust_L.png", "fig5_M_N.png",
              "fig6_attitude.png", "metrics.json"),
    "variants": ("fig_erratum.png", "fig_erratum_path.png", "fig_variants_errors.png",
                 "variants.md", "options_leave_one_out.md"),
    "compare": ("fig_compare_errors.png", "fig_compare_path.png", "compare.md"),
    "robustness": ("fig_robustness.png", "robustness.md"),
}


def run(argv: list[str]) -> None:
    print("$ quadtrack " + " ".join(argv), flush=True)
    rc = main(argv)
    if rc != 0:
        sys.exit(rc)


def main_() -> None:
    readme = str(ROOT / "README.md")
    run(["reproduce", "--out", str(OUT / "paper")])
    run(["variants", "--out", str(OUT / "variants"), "--readme", readme])
    run(["compare", "circle_rigid", "--controllers", COMPARE, "--labels", LABELS,
         "--out", str(OUT / "compare"), "--readme", readme])
    run(["robustness", "circle_rigid", "--controllers", ROBUST, "--labels", ROBUST_LABELS,
         "--seeds", "3", "--no-progress", "--out", str(OUT / "robustness"), "--readme", readme])
    for name, files in KEEP.items():
        dest = ROOT / "docs" / "figures" / name
        dest.mkdir(parents=True, exist_ok=True)
        for f in files:
            shutil.copy2(OUT / name / f, dest / f)
    print(f"updated {readme} and docs/figures")


if __name__ == "__main__":
    main_()
