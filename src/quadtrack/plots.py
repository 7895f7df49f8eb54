"""Figures: the paper's Section IV panels (Figs. 2-6) and overlays of several runs."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt
import numpy as np

from .results import SimulationResult

_STYLE = {"linewidth": 1.2}


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _two_panels(title_top: str, title_bottom: str):
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    a.set_title(title_top)
    b.set_title(title_bottom)
    b.set_xlabel("Time (s)")
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
    return fig, a, b


def paper_figures(res: SimulationResult, outdir: str | Path, prefix: str = "fig") -> list[Path]:
    """Figs. 2-6 of the paper, same panels, as PNG files in ``outdir``."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    t, e = res.t, res.errors()
    paths = []

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, e["x"], "-", label="$e_x$", **_STYLE)
    ax.plot(t, e["y"], "--", label="$e_y$", **_STYLE)
    ax.set(title="Tracking error", xlabel="Time (s)", ylabel="Position error (m)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    paths.append(_save(fig, out / f"{prefix}2_error_xy.png"))

    pairs = (
        ("3_error_z_psi", ("Tracking error ($e_z$)", e["z"], "Z position error (m)"),
         (r"Tracking error ($e_\psi$)", e["psi"], "Orientation error (rad)")),
        ("4_thrust_L", ("Total thrust", res.wrench[:, 0], "Applied force (N)"),
         ("Moment around x", res.wrench[:, 1], "Applied moment (Nm)")),
        ("5_M_N", ("Moment around y", res.wrench[:, 2], "Applied moment (Nm)"),
         ("Moment around z", res.wrench[:, 3], "Applied moment (Nm)")),
    )
    for name, top, bottom in pairs:
        fig, a, b = _two_panels(top[0], bottom[0])
        for ax, (_, series, ylabel) in ((a, top), (b, bottom)):
            ax.plot(t, series, **_STYLE)
            ax.set_ylabel(ylabel)
        paths.append(_save(fig, out / f"{prefix}{name}.png"))

    fig, a, b = _two_panels("Orientation around x and y", "Angular rate around x and y")
    a.plot(t, res["phi"], "-", label=r"$\phi$", **_STYLE)
    a.plot(t, res["theta"], "--", label=r"$\theta$", **_STYLE)
    a.set_ylabel("Orientation (rad)")
    a.legend()
    b.plot(t, res["p"], "-", label="p", **_STYLE)
    b.plot(t, res["q"], "--", label="q", **_STYLE)
    b.set_ylabel("Angular rate (rad/s)")
    b.legend()
    paths.append(_save(fig, out / f"{prefix}6_attitude.png"))
    return paths


def overlay(results: Mapping[str, SimulationResult], path: str | Path,
            title: str = "Tracking errors") -> Path:
    """Tracking errors (x, y, z, ψ; log scale of |e|) of several labelled runs on one figure."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    names = (("x", "|e_x| (m)"), ("y", "|e_y| (m)"), ("z", "|e_z| (m)"), ("psi", "|e_ψ| (rad)"))
    for label, res in results.items():
        e = res.errors()
        for ax, (k, _) in zip(axes, names, strict=True):
            ax.semilogy(res.t, np.maximum(np.abs(e[k]), 1e-12), label=label, **_STYLE)
    for ax, (_, ylabel) in zip(axes, names, strict=True):
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_title(title)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("Time (s)")
    return _save(fig, Path(path))


def path_figure(results: Mapping[str, SimulationResult], path: str | Path) -> Path:
    """Horizontal path (x, y) of each run against the reference of the first."""
    fig, ax = plt.subplots(figsize=(6, 6))
    first = next(iter(results.values()))
    ax.plot(first.ref[:, 1, 0], first.ref[:, 0, 0], "k:", label="reference")
    for label, res in results.items():
        ax.plot(res["y"], res["x"], label=label, **_STYLE)
    ax.set(xlabel="y (m, east)", ylabel="x (m, north)", title="Horizontal path")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, Path(path))


def erratum_figure(paper_design: SimulationResult, rigid_design: SimulationResult,
                   path: str | Path) -> Path:
    """The paper's eq-9 design vs the rigid-body design, both on the rigid-body plant."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for res, label, ls in ((paper_design, "paper's eq-9 design", "-"),
                           (rigid_design, "rigid-body design", "--")):
        e = res.errors()
        axes[0].plot(res.t, e["x"], ls, label=f"$e_x$, {label}", **_STYLE)
        axes[0].plot(res.t, e["y"], ls, label=f"$e_y$, {label}", **_STYLE)
        axes[1].plot(res.t, np.degrees(res["phi"]), ls, label=rf"$\phi$, {label}", **_STYLE)
        axes[1].plot(res.t, np.degrees(res["theta"]), ls, label=rf"$\theta$, {label}", **_STYLE)
        axes[2].plot(res.t, res.wrench[:, 0], ls, label=f"$T_T$, {label}", **_STYLE)
    if not paper_design.ok:
        for ax in axes:
            ax.axvline(paper_design.t_end, color="r", alpha=0.4)
        axes[1].annotate(f"tilt limit at t = {paper_design.t_end:.1f} s",
                         (paper_design.t_end, 80), ha="right", color="r")
    axes[0].set(ylabel="error (m)", title="Rigid-body plant, paper's experiment")
    axes[1].set(ylabel="angle (deg)")
    axes[2].set(ylabel="thrust (N)", xlabel="Time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    return _save(fig, Path(path))
