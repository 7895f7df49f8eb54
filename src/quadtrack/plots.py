"""Figures: the paper's Figs. 2-6, per-run figures for any scenario, overlays of several runs.

Every function returns :class:`matplotlib.figure.Figure` objects built without pyplot, so
importing this module never selects or changes a backend and no figure is registered in
pyplot's global state (a notebook displays a returned figure; nothing accumulates).
Saving is the caller's choice: :func:`save_figure` / :func:`save_figures` / :func:`save_all`
write PNGs atomically (several at once on two cores). Units are SI with a space before them:
m, rad, deg, N, N m, rad/s, s.
"""

from __future__ import annotations

import math
import os
import secrets
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from matplotlib.ticker import FuncFormatter, LogLocator

from .layout import STATUS_NAMES
from .results import SimulationResult

__all__ = [
    "erratum_figure",
    "overlay",
    "paper_figures",
    "path_figure",
    "robustness_figure",
    "run_figures",
    "save_all",
    "save_figure",
    "save_figures",
]

DPI = 120  #: resolution of saved PNGs
TIME_LABEL = "time t (s)"
LOG_FLOOR = 1e-12  #: |e| below this is drawn at this value on log axes (log 0 is undefined)
ZOOM_RATIO = 4.0  #: a path view zooms on the reference when the data span this many times more

_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
           "tab:brown", "tab:pink", "tab:gray", "tab:olive", "tab:cyan")
_DASHES = ("-", (0, (5, 2)), (0, (1, 1.5)), (0, (6, 2, 1, 2)), (0, (3, 1, 1, 1, 1, 1)),
           (0, (8, 3)), (0, (2, 3)), (0, (6, 1.5, 1.5, 1.5, 1.5, 1.5)))
_WIDTHS = (2.4, 1.6, 1.2, 1.0, 0.9)
_STOP_COLOR = "crimson"
_REF_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.1}
_STOP_REASON = {"tilt_limit": "tilt limit", "non_finite": "non-finite state",
                "diverged": "diverged", "interrupted": "interrupted",
                "solver_failed": "solver failed"}


# --- small helpers -----------------------------------------------------------

def _figure(width: float, height: float) -> Figure:
    """A pyplot-free figure whose constrained layout keeps every label inside it."""
    return Figure(figsize=(width, height), layout="constrained")


def _column(fig: Figure, n: int, sharex: bool = True) -> list[Axes]:
    """``n`` stacked axes sharing the time axis, gridded, time label on the bottom one."""
    axes = list(np.atleast_1d(fig.subplots(n, 1, sharex=sharex, squeeze=False)[:, 0]))
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel(TIME_LABEL)
    return axes


def _style(i: int) -> dict:
    """Colour, line style, width and drawing order of the ``i``-th of several curves.

    Colours and dashes both change, later curves are thinner and drawn on top, so two
    identical curves still show as a wide line with a thin dashed one inside it.
    """
    return {"color": _COLORS[i % len(_COLORS)], "linestyle": _DASHES[i % len(_DASHES)],
            "linewidth": _WIDTHS[min(i, len(_WIDTHS) - 1)], "zorder": 2.0 + 0.1 * i}


def _status_name(res: SimulationResult) -> str:
    return STATUS_NAMES.get(res.status, str(res.status))


def _stop(res: SimulationResult) -> dict:
    """What stopped the run, as the engines record it in ``info["stop"]`` (may be empty)."""
    stop = res.info.get("stop") if isinstance(res.info, dict) else None
    return stop if isinstance(stop, dict) else {}


def _stop_label(res: SimulationResult) -> str:
    """Short status of a run that stopped early, e.g. 'stopped at t = 16.90 s: tilt limit'
    or, when the engine recorded it, 'stopped at t = 16.90 s: roll |φ| at its 89 deg bound'."""
    name = _status_name(res)
    verb = "diverged" if name == "diverged" else "stopped"
    stop = _stop(res)
    if "quantity" in stop and "bound" in stop:
        why = f"{stop['quantity']} at its {stop['bound']:.3g} {stop.get('unit', '')} bound"
    else:
        why = _STOP_REASON.get(name, name)
    return f"{verb} at t = {res.t_end:.2f} s: {why}"


def _message(res: SimulationResult) -> str:
    """``res.message`` without the trailing remark; the short label if it is unavailable."""
    try:
        return res.message.split(";")[0]
    except (KeyError, AttributeError):
        return _stop_label(res)


def _time_span(res: SimulationResult) -> tuple[float, float]:
    """Time axis limits: the planned duration when known, so an early stop shows as a gap."""
    t0 = float(res.t[0]) if res.t.size else 0.0
    planned = res.info.get("duration") if isinstance(res.info, dict) else None
    t1 = max(float(planned), res.t_end) if planned else res.t_end
    return t0, t1 if t1 > t0 else t0 + 1.0


def _mark_stop(axes: Sequence[Axes], res: SimulationResult, text: str | None = None,
               text_on: int = 0) -> None:
    """A dashed vertical line at ``res.t_end`` on every axes of a run that stopped early,
    with its status in a boxed label on ``axes[text_on]`` (on the empty side if possible)."""
    if res.ok:
        return
    for ax in axes:
        ax.axvline(res.t_end, color=_STOP_COLOR, linestyle=(0, (4, 2)), linewidth=1.3,
                   zorder=6, label="_stop")
    t0, t1 = axes[text_on].get_xlim()
    right = (res.t_end - t0) / (t1 - t0) < 0.7 if t1 > t0 else False
    axes[text_on].annotate(
        text or _stop_label(res), xy=(res.t_end, 1.0), xycoords=("data", "axes fraction"),
        xytext=(5 if right else -5, -5), textcoords="offset points",
        ha="left" if right else "right", va="top", fontsize=8, color=_STOP_COLOR, zorder=10,
        bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": _STOP_COLOR, "alpha": 0.95})


def _legend_right(ax: Axes) -> None:
    """Legend beside the axes (never on the data)."""
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False,
              handlelength=3.0)


def _legend_below(fig: Figure, handles: list, labels: list[str], ncols: int = 2) -> None:
    """One figure legend under all axes (constrained layout makes room for it)."""
    fig.legend(handles, labels, loc="outside lower center", ncols=max(1, min(ncols, len(labels))),
               fontsize=8, frameon=False, handlelength=3.2)


def _run_title(fig: Figure, title: str, res: SimulationResult) -> None:
    """Figure title; a run that stopped early gets its status in red below, wrapped to the
    figure's width (messages name the quantity, its bound and the field that sets it)."""
    if res.ok:
        fig.suptitle(title, fontsize=11)
        return
    chars = max(int(fig.get_figwidth() * 72.0 / (11 * 0.62)), 30)
    fig.suptitle(f"{title}\n{textwrap.fill(_message(res), chars)}", color=_STOP_COLOR,
                 fontsize=11)


def _finite_box(*arrays: np.ndarray) -> np.ndarray:
    """[east_min, east_max, north_min, north_max] of pairs (east, north) arrays, finite only."""
    east = np.concatenate([np.ravel(a) for a in arrays[0::2]])
    north = np.concatenate([np.ravel(a) for a in arrays[1::2]])
    ok = np.isfinite(east) & np.isfinite(north)
    if not ok.any():
        return np.array([-1.0, 1.0, -1.0, 1.0])
    return np.array([east[ok].min(), east[ok].max(), north[ok].min(), north[ok].max()])


def _box_size(box: np.ndarray) -> float:
    return float(max(box[1] - box[0], box[3] - box[2]))


def _distance(d: float) -> str:
    """A distance in metres, readable at any scale: '0.105 m', '12.3 m', '3,910 m'."""
    return f"{d:,.0f} m" if abs(d) >= 1000.0 else f"{d:.3g} m"


def _log_bottom(ax: Axes, values: list[np.ndarray], floor: float) -> None:
    """Bottom of a log axis at the 2nd percentile of the data (not below ``floor``), so the
    zero-crossing spikes of |e| do not stretch the axis over many empty decades."""
    v = np.concatenate([np.ravel(a) for a in values]) if values else np.array([])
    v = v[np.isfinite(v)]
    if v.size:
        lo = max(float(np.percentile(v, 2.0)), floor)
        ax.set_ylim(bottom=lo / 3.0 if lo > floor else floor / 3.0)


def _log_or_linear(ax: Axes, values: list[np.ndarray], floor: float) -> None:
    """Log scale when positive data span more than a decade, else linear (readable ticks)."""
    v = np.concatenate([np.ravel(a) for a in values])
    v = v[np.isfinite(v)]
    if v.size and v.max() > 10.0 * max(v.min(), floor):
        ax.set_yscale("log")
        if v.max() < 1e3 * max(v.min(), floor):  # few decades: label 1, 2, 5 of each
            ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g}"))


# --- the paper's figures -----------------------------------------------------

def _two_panels(title_top: str, title_bottom: str) -> tuple[Figure, Axes, Axes]:
    fig = _figure(7.0, 6.0)
    a, b = _column(fig, 2)
    a.set_title(title_top)
    b.set_title(title_bottom)
    return fig, a, b


def paper_figures(res: SimulationResult) -> dict[str, Figure]:
    """The paper's Figs. 2-6 (same panels and titles), keyed by their file stem.

    Keys: fig2_error_xy, fig3_error_z_psi, fig4_thrust_L, fig5_M_N, fig6_attitude.
    """
    t, e = res.t, res.errors()
    span = _time_span(res)
    figs: dict[str, Figure] = {}

    fig = _figure(7.0, 4.0)
    ax = _column(fig, 1)[0]
    ax.plot(t, e["x"], label="$e_x$", **_style(0))
    ax.plot(t, e["y"], label="$e_y$", **_style(1))
    ax.set(title="Tracking error", ylabel="Position error (m)", xlim=span)
    _legend_right(ax)
    _mark_stop([ax], res)
    figs["fig2_error_xy"] = fig

    pairs = (
        ("fig3_error_z_psi", ("Tracking error ($e_z$)", e["z"], "Z position error (m)"),
         (r"Tracking error ($e_\psi$)", e["psi"], "Orientation error (rad)")),
        ("fig4_thrust_L", ("Total thrust", res.wrench[:, 0], "Applied force (N)"),
         ("Moment around x", res.wrench[:, 1], "Applied moment (N m)")),
        ("fig5_M_N", ("Moment around y", res.wrench[:, 2], "Applied moment (N m)"),
         ("Moment around z", res.wrench[:, 3], "Applied moment (N m)")),
    )
    for key, top, bottom in pairs:
        fig, a, b = _two_panels(top[0], bottom[0])
        for ax, (_, series, ylabel) in ((a, top), (b, bottom)):
            ax.plot(t, series, **{**_style(0), "linewidth": 1.6})
            ax.set(ylabel=ylabel, xlim=span)
        _mark_stop([a, b], res)
        figs[key] = fig

    fig, a, b = _two_panels("Orientation around x and y", "Angular rate around x and y")
    a.plot(t, res["phi"], label=r"$\phi$", **_style(0))
    a.plot(t, res["theta"], label=r"$\theta$", **_style(1))
    a.set(ylabel="Orientation (rad)", xlim=span)
    b.plot(t, res["p"], label="$p$", **_style(0))
    b.plot(t, res["q"], label="$q$", **_style(1))
    b.set_ylabel("Angular rate (rad/s)")
    _legend_right(a)
    _legend_right(b)
    _mark_stop([a, b], res)
    figs["fig6_attitude"] = fig
    return figs


# --- per-run figures for any scenario -----------------------------------------

def _errors_figure(res: SimulationResult) -> Figure:
    """e_x, e_y, e_z [m] and e_ψ [rad] against time, one panel each."""
    fig = _figure(7.5, 7.5)
    axes = _column(fig, 4)
    e = res.errors()
    rows = (("x", "$e_x$ (m)"), ("y", "$e_y$ (m)"), ("z", "$e_z$ (m)"),
            ("psi", r"$e_\psi$ (rad)"))
    for i, (ax, (k, ylabel)) in enumerate(zip(axes, rows, strict=True)):
        ax.plot(res.t, e[k], color=_COLORS[i], linewidth=1.6)
        ax.axhline(0.0, color="0.5", linewidth=0.6, zorder=1)
        ax.set_ylabel(ylabel)
    axes[0].set_xlim(_time_span(res))
    _mark_stop(axes, res)
    _run_title(fig, "Tracking errors e = actual − desired", res)
    return fig


def _tilt_limit_deg(res: SimulationResult) -> float | None:
    """The tilt limit [deg] a run stopped at: from info when given, else the angle reached."""
    if _status_name(res) != "tilt_limit" or res.t.size == 0:
        return None
    stop = _stop(res)
    if stop.get("unit") == "deg" and "bound" in stop:
        return float(stop["bound"])
    margin = res.info.get("tilt_margin_deg") if isinstance(res.info, dict) else None
    if margin is not None:
        return 90.0 - float(margin)
    return float(np.degrees(max(abs(res["phi"][-1]), abs(res["theta"][-1]))))


def _attitude_figure(res: SimulationResult) -> Figure:
    """φ, θ, ψ (and ψ_d) in degrees; body rates p, q, r in rad/s."""
    fig = _figure(8.0, 6.0)
    a, b = _column(fig, 2)
    for i, name in enumerate(("phi", "theta", "psi")):
        a.plot(res.t, np.degrees(res[name]), label=rf"$\{name}$", **_style(i))
    a.plot(res.t, np.degrees(res.ref[:, 3, 0]), color="black", linestyle=":", linewidth=1.0,
           label=r"$\psi_d$", zorder=5)
    lim = _tilt_limit_deg(res)
    if lim is not None:
        for s in (1.0, -1.0):
            a.axhline(s * lim, color=_STOP_COLOR, linewidth=0.8, linestyle=(0, (1, 2)),
                      label=f"tilt limit ±{lim:.1f}°" if s > 0 else "_tilt")
    a.set(ylabel="Euler angle (deg)", xlim=_time_span(res), title="ZYX Euler angles")
    for i, name in enumerate("pqr"):
        b.plot(res.t, res[name], label=f"${name}$", **_style(i))
    b.set(ylabel="Body rate (rad/s)", title="Body angular rates")
    _legend_right(a)
    _legend_right(b)
    _mark_stop([a, b], res)
    _run_title(fig, "Attitude and body rates", res)
    return fig


def _rotors_figure(res: SimulationResult) -> Figure:
    """The four rotor speeds ω_i [rad/s], with the rotor limits when the run had them."""
    fig = _figure(8.0, 4.5)
    ax = _column(fig, 1)[0]
    for i in range(4):
        ax.plot(res.t, res.omega[:, i], label=rf"$\omega_{i + 1}$", **_style(i))
    w = res.omega[np.isfinite(res.omega)]
    lo_d, hi_d = (float(w.min()), float(w.max())) if w.size else (0.0, 1.0)
    # a limit far from the data (e.g. ω_min = 0 under a 600 rad/s hover) would squash the
    # curves into a line: it is still drawn, but outside the view, and the legend says so
    near = max(2.0 * (hi_d - lo_d), 0.2 * max(abs(lo_d), abs(hi_d)), 1e-9)
    view = [lo_d, hi_d]
    limits = res.info.get("rotor_limits") if isinstance(res.info, dict) else None
    if limits is not None and len(limits) == 2:
        for value, name, ls in ((limits[0], "min", (0, (6, 2))), (limits[1], "max", "-.")):
            if value is None or not np.isfinite(value):
                continue
            value = float(value)
            label = rf"$\omega_\mathrm{{{name}}}$ = {value:g} rad/s"
            if lo_d - near <= value <= hi_d + near:
                view = [min(view[0], value), max(view[1], value)]
            else:
                label += " (off the view, " + ("below)" if value < lo_d else "above)")
            ax.axhline(value, color="black", linewidth=1.0, linestyle=ls, zorder=5, label=label)
    pad = 0.06 * max(view[1] - view[0], 1e-6 * max(abs(view[1]), 1.0))
    ax.set(ylabel="Rotor speed (rad/s)", xlim=_time_span(res),
           ylim=(view[0] - pad, view[1] + pad))
    _legend_right(ax)
    _mark_stop([ax], res)
    _run_title(fig, "Rotor speeds", res)
    return fig


def _wrench_figure(res: SimulationResult) -> Figure:
    """Thrust and moments: produced by the rotors (solid) against commanded (thin dashed)."""
    fig = _figure(7.5, 7.5)
    axes = _column(fig, 4)
    rows = ("$T_T$ (N)", "$L$ (N m)", "$M$ (N m)", "$N$ (N m)")
    for i, (ax, ylabel) in enumerate(zip(axes, rows, strict=True)):
        ax.plot(res.t, res.wrench[:, i], color=_COLORS[i], linewidth=2.2, zorder=2,
                label="produced by the rotors")
        ax.plot(res.t, res.wrench_cmd[:, i], color="black", linewidth=0.9,
                linestyle=(0, (4, 2)), zorder=3, label="commanded")
        ax.set_ylabel(ylabel)
    axes[0].set_xlim(_time_span(res))
    handles = [Line2D([], [], color="0.35", linewidth=2.2),
               Line2D([], [], color="black", linewidth=0.9, linestyle=(0, (4, 2)))]
    _legend_below(fig, handles, ["produced by the rotors (solid)", "commanded (thin dashed)"])
    _mark_stop(axes, res)
    _run_title(fig, "Thrust and moments", res)
    return fig


def _path_3d_figure(res: SimulationResult) -> Figure:
    """3-D path against the reference, east / north / altitude (−z, up positive)."""
    fig = _figure(7.5, 7.0)
    ax = fig.add_subplot(projection="3d")
    north, east, up = res["x"], res["y"], -res["z"]
    rn, re, ru = res.ref[:, 0, 0], res.ref[:, 1, 0], -res.ref[:, 2, 0]
    ax.plot(re, rn, ru, label="reference", **_REF_STYLE)
    ax.plot(east, north, up, label="vehicle", color=_COLORS[0], linewidth=1.8)
    if res.t.size:
        ax.plot([east[0]], [north[0]], [up[0]], "o", color=_COLORS[0], mfc="white",
                markersize=7, label="start")
        ax.plot([east[-1]], [north[-1]], [up[-1]], "s", color=_COLORS[0], markersize=6,
                label="end")
    # same scale on both horizontal axes (a circle looks round); altitude keeps its own
    box = _finite_box(east, north, re, rn)
    half = max(_box_size(box), 1.0) / 2.0 * 1.05
    ce, cn = (box[0] + box[1]) / 2.0, (box[2] + box[3]) / 2.0
    ax.set_xlim(ce - half, ce + half)
    ax.set_ylim(cn - half, cn + half)
    ax.set_box_aspect((1.0, 1.0, 0.7), zoom=0.88)
    ax.set_xlabel("y, east (m)")
    ax.set_ylabel("x, north (m)")
    ax.set_zlabel("altitude −z (m, up)")
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, 1.0), fontsize=8, frameon=False)
    _run_title(fig, "Path in 3-D (altitude up)", res)
    return fig


def run_figures(res: SimulationResult) -> dict[str, Figure]:
    """Figures for any scenario: path_xy, path_3d, errors, attitude, rotors, wrench."""
    path_xy = path_figure({"vehicle": res}, title="Horizontal path")
    _run_title(path_xy, "Horizontal path", res)
    return {
        "path_xy": path_xy,
        "path_3d": _path_3d_figure(res),
        "errors": _errors_figure(res),
        "attitude": _attitude_figure(res),
        "rotors": _rotors_figure(res),
        "wrench": _wrench_figure(res),
    }


# --- several runs ------------------------------------------------------------

def overlay(results: Mapping[str, SimulationResult],
            title: str = "Tracking errors") -> Figure:
    """|e_x|, |e_y|, |e_z| [m] and |e_ψ| [rad] of several labelled runs, log scale.

    Each run has its own colour, dash and width (later runs thinner, on top) so equal
    curves stay distinguishable; the legend sits below the axes, off the data.
    """
    fig = _figure(8.0, 9.0)
    axes = _column(fig, 4)
    rows = (("x", r"$|e_x|$ (m)"), ("y", r"$|e_y|$ (m)"), ("z", r"$|e_z|$ (m)"),
            ("psi", r"$|e_\psi|$ (rad)"))
    handles, labels = [], []
    plotted: list[list[np.ndarray]] = [[] for _ in rows]
    for i, (label, res) in enumerate(results.items()):
        e = res.errors()
        stopped = not res.ok and res.t.size > 0
        for j, (ax, (k, _)) in enumerate(zip(axes, rows, strict=True)):
            y = np.maximum(np.abs(e[k]), LOG_FLOOR)
            plotted[j].append(y)
            (line,) = ax.semilogy(res.t, y, label=label, markevery=[-1] if stopped else None,
                                  marker="X" if stopped else None, markersize=8, **_style(i))
        handles.append(line)
        labels.append(label if not stopped else f"{label} (× {_stop_label(res)})")
    for ax, (_, ylabel), values in zip(axes, rows, plotted, strict=True):
        ax.set_ylabel(ylabel)
        ax.grid(True, which="major", alpha=0.3)
        _log_bottom(ax, values, LOG_FLOOR)
    axes[0].set_title(f"log scale: |e| < {LOG_FLOOR:g} drawn at {LOG_FLOOR:g}; sharp dips are "
                      "zero crossings", loc="right", fontsize=8, color="0.3")
    fig.suptitle(title, fontsize=11)
    _legend_below(fig, handles, labels, ncols=2)
    return fig


def _reference_run(results: Mapping[str, SimulationResult]) -> SimulationResult:
    """The first run, or a longer run that has the same reference (a run that stopped early
    only logged part of the reference, which would make it look like a different path)."""
    runs = list(results.values())
    first, best = runs[0], runs[0]
    if first.t.size == 0:
        return first
    own = first.ref[:, :2, 0]
    tol = 1e-4 * max(1.0, float(np.nanmax(np.abs(own))) if np.isfinite(own).any() else 1.0)
    for r in runs[1:]:
        if r.t.size < 2 or r.t[-1] <= best.t[-1] or r.t[0] > first.t[0] or r.t[-1] < first.t[-1]:
            continue
        # compare at the first run's times (its last sample is at t_end, off the log grid)
        other = np.column_stack([np.interp(first.t, r.t, r.ref[:, k, 0]) for k in range(2)])
        if np.nanmax(np.abs(other - own)) <= tol:
            best = r
    return best


def _draw_paths(ax: Axes, ref: tuple[np.ndarray, np.ndarray],
                runs: list[tuple[str, SimulationResult]], thin: bool = False) -> list:
    """Reference (dashed black) and each run's (east, north) path with start/end markers."""
    (ref_line,) = ax.plot(ref[1], ref[0], label="reference", zorder=4, **_REF_STYLE)
    lines = [ref_line]
    for i, (label, res) in enumerate(runs):
        st = _style(i)
        if thin:
            st["linewidth"] = min(st["linewidth"], 1.4)
        (line,) = ax.plot(res["y"], res["x"], label=label, **st)
        lines.append(line)
        if res.t.size:
            ax.plot(res["y"][0], res["x"][0], "o", color=st["color"], mfc="white", markersize=7,
                    zorder=7, label="_start")
            ax.plot(res["y"][-1], res["x"][-1], "s", color=st["color"], markersize=6, zorder=7,
                    label="_end")
    ax.set_xlabel("y, east (m)")
    ax.set_ylabel("x, north (m)")
    ax.grid(True, alpha=0.3)
    return lines


def path_figure(results: Mapping[str, SimulationResult],
                title: str = "Horizontal path") -> Figure:
    """Horizontal paths (x north vs y east) of several runs against the reference of the first.

    When a run goes far beyond the reference (a flyaway), the left panel stays at the
    reference's scale, marks where each run leaves it, and a right panel shows the full extent.
    """
    runs = list(results.items())
    if not runs:
        raise ValueError("path_figure needs at least one run")
    ref_res = _reference_run(results)
    ref = (ref_res.ref[:, 0, 0], ref_res.ref[:, 1, 0])
    starts = [(r["y"][:1], r["x"][:1]) for _, r in runs]
    core = _finite_box(ref[1], ref[0], *[a for s in starts for a in s])
    full = _finite_box(ref[1], ref[0], *[a for _, r in runs for a in (r["y"], r["x"])])
    zoom = _box_size(full) > ZOOM_RATIO * max(_box_size(core), 1.0)

    if not zoom:
        fig = _figure(6.5, 7.0)
        ax = fig.subplots()
        lines = _draw_paths(ax, ref, runs)
        ax.set_aspect("equal", adjustable="datalim")
        labels = [ln.get_label() for ln in lines]
    else:
        fig = _figure(11.0, 6.8)
        ax, wide = fig.subplots(1, 2, width_ratios=(1.25, 1.0))
        lines = _draw_paths(ax, ref, runs)
        margin = 0.15 * max(_box_size(core), 1.0) + 0.5
        view = core + np.array([-margin, margin, -margin, margin])
        ax.set_xlim(view[0], view[1])
        ax.set_ylim(view[2], view[3])
        ax.set_aspect("equal", adjustable="box")
        ax.set_title("at the reference's scale", fontsize=10, pad=12)
        labels = [lines[0].get_label()]
        for (label, res), line in zip(runs, lines[1:], strict=True):
            east, north = res["y"], res["x"]
            out = ~((east >= view[0]) & (east <= view[1])
                    & (north >= view[2]) & (north <= view[3]))
            if out.any():
                k = int(np.argmax(out))
                if k > 0:
                    ax.plot(east[k - 1], north[k - 1], marker="X", markersize=11,
                            color=line.get_color(), mec="black", zorder=8, clip_on=False,
                            label="_exit")
                far = _distance(float(np.nanmax(np.hypot(east - ref[1][0], north - ref[0][0]))))
                labels.append(f"{label}: leaves this view at t = {res.t[k]:.1f} s (× marks "
                              f"where) and goes {far} from the reference's start; "
                              "full extent on the right")
            else:
                labels.append(label)
        _draw_paths(wide, ref, runs, thin=True)
        frame = Rectangle((view[0], view[2]), view[1] - view[0], view[3] - view[2],
                          fill=False, edgecolor="black", linewidth=1.2, zorder=9)
        wide.add_patch(frame)
        wide.set_aspect("equal", adjustable="datalim")
        wide.set_title("full extent", fontsize=10)
    handles = [*lines, Line2D([], [], color="0.3", marker="o", mfc="white", linestyle="none"),
               Line2D([], [], color="0.3", marker="s", linestyle="none")]
    labels += ["start", "end"]
    if zoom:
        handles.append(Rectangle((0, 0), 1, 1, fill=False, edgecolor="black", linewidth=1.2))
        labels.append("right: the area shown on the left")
    _legend_below(fig, handles, labels, ncols=1 if zoom else 2)
    fig.suptitle(title, fontsize=11)
    return fig


def erratum_figure(paper_design: SimulationResult, rigid_design: SimulationResult) -> Figure:
    """The paper's eq-9 design against the rigid-body design, both on the rigid-body plant.

    Horizontal error and thrust on log axes, so the kilometre divergence of the first and
    the ~0.1 m residual of the second are both readable; tilt and its limit in degrees.
    """
    fig = _figure(8.0, 9.0)
    axes = _column(fig, 3)
    runs = ((paper_design, "paper's eq-9 design"), (rigid_design, "rigid-body design"))
    floor = 1e-4
    handles, labels, dists, thrusts = [], [], [], []
    for i, (res, label) in enumerate(runs):
        e = res.errors()
        st = _style(i)
        dist = np.maximum(np.hypot(e["x"], e["y"]), floor)
        dists.append(dist)
        (h,) = axes[0].semilogy(res.t, dist, **st, label=label)
        axes[1].plot(res.t, np.degrees(res["phi"]), **st, label=rf"$\phi$, {label}")
        axes[1].plot(res.t, np.degrees(res["theta"]), **{**st, "linewidth": 1.0,
                                                          "linestyle": (0, (1, 1.2))},
                     label=rf"$\theta$, {label}")
        thrust = np.maximum(res.wrench[:, 0], 1e-3)
        thrusts.append(thrust)
        axes[2].plot(res.t, thrust, **st, label=label)
        handles.append(h)
        end = f"{_distance(dist[-1])} at t = {res.t[-1]:.1f} s" if res.t.size else "no data"
        labels.append(f"{label} ({'final' if res.ok else _stop_label(res) + ';'} "
                      f"horizontal error {end})")
    axes[0].set(ylabel=r"horizontal error $\|(e_x, e_y)\|$ (m)",
                title="Rigid-body plant, paper's experiment")
    axes[0].grid(True, which="major", alpha=0.3)
    _log_bottom(axes[0], dists, floor)
    axes[1].set_ylabel("Euler angle (deg)")
    axes[1].set_title(r"$\phi$ in its design's line style, $\theta$ thin dotted", loc="right",
                      fontsize=8, color="0.3")
    axes[2].set_ylabel("$T_T$ (N)")
    axes[2].grid(True, which="major", alpha=0.3)
    _log_or_linear(axes[2], thrusts, 1e-3)
    lim = _tilt_limit_deg(paper_design)
    if lim is not None:
        for s in (1.0, -1.0):
            axes[1].axhline(s * lim, color=_STOP_COLOR, linewidth=0.8, linestyle=(0, (1, 2)),
                            zorder=1)
        axes[1].set_ylim(-lim - 10.0, lim + 10.0)
    t_hi = max(_time_span(paper_design)[1], _time_span(rigid_design)[1])
    axes[0].set_xlim(min(_time_span(paper_design)[0], _time_span(rigid_design)[0]), t_hi)
    if not paper_design.ok:
        text = _stop_label(paper_design)
        if lim is not None:
            text += f"\ntilt limit |φ|, |θ| = {lim:.0f}°: dotted red lines"
        _mark_stop(axes, paper_design, text=text, text_on=1)
    _legend_below(fig, handles, labels, ncols=1)
    return fig


# --- files -------------------------------------------------------------------

def save_figure(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` as a PNG (dpi 120) atomically: a temporary file in the same directory is
    renamed over ``path``, so an interrupted save never leaves a truncated PNG."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        with tmp.open("xb") as fh:  # created with the umask's permissions, like the target
            fig.savefig(fh, format="png", dpi=DPI)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def save_figures(figs: Mapping[str, Figure], outdir: str | Path, prefix: str = "") -> list[Path]:
    """Save each figure as ``outdir / (prefix + key + ".png")``; returns the paths in order.

    The figures are not registered with pyplot, so they are freed once unreferenced.
    """
    out = Path(outdir)
    pairs = [(fig, out / f"{prefix}{key}.png") for key, fig in figs.items()]
    save_all(pairs)
    return [path for _, path in pairs]


def _may_fork() -> bool:
    """Whether a forked child may share the saving (:func:`quadtrack._threads.may_fork`)."""
    from ._threads import may_fork

    return may_fork()


_TOKEN = 4  #: bytes of one figure's index in :func:`save_all`'s pipes (≤ PIPE_BUF: atomic)


def _claim(fd: int) -> int | None:
    """The next figure index from :func:`save_all`'s queue, or None when it is empty."""
    b = os.read(fd, _TOKEN)
    return int.from_bytes(b, "little") if len(b) == _TOKEN else None


def _cost(fig: Figure) -> int:
    """A figure's rendering cost, roughly: its axes and their lines (to save the largest
    first, so the two processes finish close together)."""
    return sum(4 + len(ax.lines) for ax in fig.axes)


def save_all(pairs: Sequence[tuple[Figure, str | Path]]) -> None:
    """Save each ``(figure, path)`` with :func:`save_figure`; with two or more figures on a
    machine with a second CPU, a forked child shares the saving (rendering a PNG is pure
    Python and C on one core; the paper's 11 figures take 2.5 s on one). The two take the
    figures one at a time from a queue, largest first, so neither waits for the other
    (every other figure each left one process 1.4 s of the 2.5 and the other 1.05).

    Every file is complete or absent, as with :func:`save_figure`: the figures a child
    did not confirm (it failed, or died) are saved by this process, and a failure here
    stops nothing else: every figure that can be saved is, then the first error is raised.
    """
    from ._threads import fork_child

    pairs = list(pairs)
    n = len(pairs)
    if n < 2 or n * _TOKEN > 4096 or not _may_fork():  # the queue fits a pipe's buffer
        for fig, path in pairs:
            save_figure(fig, path)
        return
    order = sorted(range(n), key=lambda i: -_cost(pairs[i][0]))
    queue_r, queue_w = os.pipe()
    os.write(queue_w, b"".join(i.to_bytes(_TOKEN, "little") for i in order))
    os.close(queue_w)  # an empty queue then reads as end of file
    done_r, done_w = os.pipe()

    def child() -> int:  # any failure: what it did not confirm, the parent saves
        os.close(done_r)
        while (i := _claim(queue_r)) is not None:
            save_figure(*pairs[i])
            os.write(done_w, i.to_bytes(_TOKEN, "little"))  # confirmed once on disk
        return 0

    pid = fork_child(child)
    os.close(done_w)
    saved: set[int] = set()
    error: Exception | None = None
    try:
        while (i := _claim(queue_r)) is not None:
            try:
                save_figure(*pairs[i])
                saved.add(i)
            except Exception as exc:  # the rest of the queue is the child's; raised below
                error = exc
                break
    finally:
        os.waitpid(pid, 0)
        with os.fdopen(done_r, "rb") as fh:
            confirmed = fh.read()
        os.close(queue_r)
    saved.update(int.from_bytes(confirmed[k:k + _TOKEN], "little")
                 for k in range(0, len(confirmed), _TOKEN))
    for i in range(n):
        if i not in saved:
            try:
                save_figure(*pairs[i])
            except Exception as exc:
                error = error or exc
    if error is not None:
        raise error


def robustness_figure(cells, conditions) -> Figure:
    """Controllers × conditions: the worst last-10-s position error on a log colour scale,
    each cell annotated with its value (stopped runs hatched grey, named)."""
    labels = [c.label for c in conditions]
    rows = list(dict.fromkeys(c.controller for c in cells))
    val = np.full((len(rows), len(labels)), np.nan)
    text = [["" for _ in labels] for _ in rows]
    for c in cells:
        i, j = rows.index(c.controller), labels.index(c.condition)
        val[i, j] = c.worst if c.stop is None else np.nan
        text[i][j] = c.text()
    fig = Figure(figsize=(max(6.0, 1.6 + 0.85 * len(labels)), 1.6 + 0.55 * len(rows)),
                 layout="constrained")
    ax = fig.add_subplot()
    finite = val[np.isfinite(val)]
    lo = max(float(finite.min()) if finite.size else 1e-3, 1e-6)
    hi = max(float(finite.max()) if finite.size else 1.0, lo * 10.0)
    from matplotlib.colors import LogNorm

    im = ax.imshow(np.where(np.isfinite(val), val, np.nan), cmap="viridis",
                   norm=LogNorm(vmin=lo, vmax=hi), aspect="auto")
    for i in range(len(rows)):
        for j in range(len(labels)):
            if not np.isfinite(val[i, j]):
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1,
                                       facecolor="0.85", hatch="//", edgecolor="0.6", lw=0))
            dark = np.isfinite(val[i, j]) and val[i, j] < math.sqrt(lo * hi)
            ax.text(j, i, text[i][j], ha="center", va="center", fontsize=7,
                    color="white" if dark else "black")
    ax.set_xticks(range(len(labels)), labels, rotation=35, ha="right", fontsize=8)
    ax.set_yticks(range(len(rows)), rows, fontsize=8)
    ax.set_title("Worst last-10-s position error (m) over the seeds\n(n/N: seeds settled; "
                 "grey: a run stopped, named)", fontsize=9)
    fig.colorbar(im, ax=ax, label="position error (m)", shrink=0.8)
    return fig
