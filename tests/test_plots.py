"""Figures from synthetic results (no simulation): data, scales, labels, backend, files."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text

from quadtrack import plots
from quadtrack.layout import NX, STATUS_OK, STATUS_TILT
from quadtrack.results import SimulationResult

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def make_result(t: np.ndarray, pos: np.ndarray, ref_pos: np.ndarray, *, status: int = STATUS_OK,
                rotor_limits: list[float] | None = None, duration: float | None = None,
                psi_d: np.ndarray | None = None) -> SimulationResult:
    """A SimulationResult from arrays: pos, ref_pos (n, 3) NED positions; the rest synthetic."""
    n = t.size
    x = np.zeros((n, NX))
    x[:, 0:3] = pos
    x[:, 3:6] = np.gradient(pos, t, axis=0)
    x[:, 6] = 0.2 * np.exp(-t) * np.cos(2 * t)          # phi
    x[:, 7] = -0.15 * np.exp(-t) * np.sin(3 * t)        # theta
    x[:, 8] = 0.1 * np.sin(0.3 * t) + (0 if psi_d is None else psi_d)
    x[:, 9:12] = np.gradient(x[:, 6:9], t, axis=0)
    ref = np.zeros((n, 4, 5))
    ref[:, 0:3, 0] = ref_pos
    ref[:, 3, 0] = 0.0 if psi_d is None else psi_d
    wrench_cmd = np.column_stack([7.2 + 0.5 * np.exp(-t), 0.01 * np.sin(t),
                                  0.008 * np.cos(t), 0.001 * np.sin(2 * t)])
    wrench = wrench_cmd.copy()
    wrench[:, 0] = np.minimum(wrench[:, 0], 7.5)        # a little saturation
    omega = np.column_stack([60 + k + 3 * np.exp(-t) * np.sin(t + k) for k in range(4)])
    info = {"rotor_limits": rotor_limits, "duration": duration if duration else float(t[-1])}
    return SimulationResult(t=t, x=x, ref=ref, wrench=wrench, wrench_cmd=wrench_cmd,
                            omega=omega, status=status, t_end=float(t[-1]), engine="rk4",
                            controller_state_names=("zhat2", "sigma11", "sigma12"), info=info)


def circle_run(offset: float = 0.3) -> SimulationResult:
    """A 5 m circle at 2 m altitude, tracked with a decaying offset."""
    t = np.linspace(0.0, 20.0, 801)
    ref = np.column_stack([5 * np.cos(0.5 * t), 5 * np.sin(0.5 * t), -2.0 + 0 * t])
    dev = (offset * np.exp(-0.5 * t) + 0.05)[:, None] * np.array([1.0, -0.5, 0.3])
    return make_result(t, ref + dev, ref, rotor_limits=[0.0, math.inf])


def paper_reference(t: np.ndarray) -> np.ndarray:
    return np.column_stack([10 * np.sin(0.2 * t), 10 * np.cos(0.2 * t),
                            0.2 + 10 * np.cos(0.2 * t) ** 2])


def flyaway_run() -> SimulationResult:
    """Diverges from the paper's reference to about 3 km and stops at the tilt limit."""
    t = np.append(np.arange(676) * 0.025, 16.893)   # last sample at t_end, off the log grid
    ref = paper_reference(t)
    grow = np.expm1(t / 2.1)
    start = np.array([10.0, 0.0, 0.0]) - ref[0]            # the paper's initial position
    pos = ref + np.column_stack([-0.6 * grow, 1.1 * grow, 0 * t]) + np.exp(-t)[:, None] * start
    res = make_result(t, pos, ref, status=STATUS_TILT, rotor_limits=[10.0, 70.0], duration=40.0)
    res.x[:, 6] = np.radians(89.0) * (t / t[-1]) ** 2    # roll reaches 89° at the stop
    res.wrench[:, 0] = res.wrench_cmd[:, 0] = 7.2 + 0.1 * grow    # thrust grows to ~260 N
    res.info["stop"] = {"reason": 1, "quantity": "roll |φ|", "value": 89.0, "unit": "deg",
                        "bound": 89.0, "field": "simulation.tilt_margin_deg"}
    return res


def rigid_run() -> SimulationResult:
    """Tracks the paper's reference to about 0.1 m."""
    t = np.linspace(0.0, 40.0, 1601)
    ref = paper_reference(t)
    pos = ref + np.column_stack([0.1 * np.cos(0.2 * t), 0.1 * np.sin(0.2 * t), 0 * t])
    pos[:, 0] += 10 * np.exp(-t)
    return make_result(t, pos, ref)


def all_figures() -> dict[str, Figure]:
    """Every figure the module makes, on the synthetic runs."""
    circle, fly, rigid = circle_run(), flyaway_run(), rigid_run()
    figs = {f"paper_{k}": f for k, f in plots.paper_figures(rigid).items()}
    figs |= {f"run_{k}": f for k, f in plots.run_figures(circle).items()}
    figs |= {f"fly_{k}": f for k, f in plots.run_figures(fly).items()}
    figs["overlay"] = plots.overlay({"a": rigid, "b (same as a)": rigid, "flyaway": fly},
                                    title="synthetic")
    figs["path"] = plots.path_figure({"flyaway": fly, "rigid": rigid})
    figs["path_small"] = plots.path_figure({"circle": circle, "circle 2": circle_run(0.6)})
    figs["erratum"] = plots.erratum_figure(fly, rigid)
    return figs


@pytest.fixture(scope="module")
def figures() -> dict[str, Figure]:
    return all_figures()


def line(ax, label: str):
    (found,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
    return found


def test_every_function_returns_figures(figures):
    assert set(plots.paper_figures(rigid_run())) == {
        "fig2_error_xy", "fig3_error_z_psi", "fig4_thrust_L", "fig5_M_N", "fig6_attitude"}
    assert set(plots.run_figures(circle_run())) == {
        "path_xy", "path_3d", "errors", "attitude", "rotors", "wrench"}
    assert all(isinstance(f, Figure) for f in figures.values())


def test_line_data_equal_the_inputs(figures):
    res = circle_run()
    run = plots.run_figures(res)
    ax = run["path_xy"].axes[0]
    np.testing.assert_array_equal(line(ax, "reference").get_xydata(),
                                  np.column_stack([res.ref[:, 1, 0], res.ref[:, 0, 0]]))
    np.testing.assert_array_equal(line(ax, "vehicle").get_xydata(),
                                  np.column_stack([res["y"], res["x"]]))
    ax3 = run["path_3d"].axes[0]
    xs, ys, zs = line(ax3, "vehicle").get_data_3d()
    np.testing.assert_array_equal(np.column_stack([xs, ys, zs]),
                                  np.column_stack([res["y"], res["x"], -res["z"]]))
    e = res.errors()
    for ax, k in zip(run["errors"].axes, ("x", "y", "z", "psi"), strict=True):
        np.testing.assert_array_equal(ax.get_lines()[0].get_xydata(),
                                      np.column_stack([res.t, e[k]]))
    rot = run["rotors"].axes[0]
    for i in range(4):
        np.testing.assert_array_equal(rot.get_lines()[i].get_ydata(), res.omega[:, i])
    for i, ax in enumerate(run["wrench"].axes):
        np.testing.assert_array_equal(line(ax, "produced by the rotors").get_ydata(),
                                      res.wrench[:, i])
        np.testing.assert_array_equal(line(ax, "commanded").get_ydata(), res.wrench_cmd[:, i])
    att = run["attitude"].axes
    np.testing.assert_allclose(line(att[0], r"$\theta$").get_ydata(), np.degrees(res["theta"]))
    np.testing.assert_array_equal(line(att[1], "$r$").get_ydata(), res["r"])
    fig2 = plots.paper_figures(res)["fig2_error_xy"].axes[0]
    np.testing.assert_array_equal(line(fig2, "$e_y$").get_ydata(), e["y"])


def limit_lines(ax) -> list:
    return [ln for ln in ax.get_lines() if ln.get_label().startswith(r"$\omega_\mathrm")]


def test_rotor_limits_drawn_and_infinite_limit_skipped():
    circle = plots.run_figures(circle_run())["rotors"].axes[0]   # limits [0, inf]
    (low,) = limit_lines(circle)
    assert low.get_ydata()[0] == 0.0
    # 0 rad/s is far below the ~60 rad/s data: noted, and not allowed to squash the curves
    assert "off the view, below" in low.get_label() and circle.get_ylim()[0] > 50.0
    fly = plots.run_figures(flyaway_run())["rotors"].axes[0]    # limits [10, 70]
    assert [ln.get_ydata()[0] for ln in limit_lines(fly)] == [10.0, 70.0]
    assert fly.get_ylim()[1] > 70.0
    res = circle_run()
    res.info["rotor_limits"] = None
    rot = plots.run_figures(res)["rotors"].axes[0]
    assert len(rot.get_lines()) == 4 and not limit_lines(rot)


def test_early_stop_is_marked_on_time_plots():
    fly = flyaway_run()
    for key, fig in plots.run_figures(fly).items():
        if key.startswith("path"):
            continue
        for ax in fig.axes:
            marks = [ln for ln in ax.get_lines() if ln.get_label() == "_stop"]
            assert len(marks) == 1 and marks[0].get_xdata()[0] == fly.t_end, key
            assert ax.get_xlim()[1] >= 40.0 - 1e-9, key      # planned duration shown
        texts = " ".join(t.get_text() for t in fig.findobj(Text))
        assert "stopped at t = 16.89 s: roll |φ| at its 89 deg bound" in texts, key
    del fly.info["stop"]                   # without the engine's record: the status name
    texts = " ".join(t.get_text() for t in plots.run_figures(fly)["errors"].findobj(Text))
    assert "stopped at t = 16.89 s: tilt limit" in texts
    ok = plots.run_figures(circle_run())["errors"]
    assert not [ln for ax in ok.axes for ln in ax.get_lines() if ln.get_label() == "_stop"]


def test_path_figure_stays_at_reference_scale_for_a_flyaway(figures):
    fly, rigid = flyaway_run(), rigid_run()
    fig = plots.path_figure({"flyaway": fly, "rigid": rigid})
    main, wide = fig.axes[:2]
    far = (fly["y"][-1], fly["x"][-1])
    assert math.hypot(*far) > 2500.0
    (x0, x1), (y0, y1) = main.get_xlim(), main.get_ylim()
    ref_e, ref_n = rigid.ref[:, 1, 0], rigid.ref[:, 0, 0]     # the full reference is drawn
    assert x0 <= ref_e.min() and ref_e.max() <= x1 and y0 <= ref_n.min() and ref_n.max() <= y1
    assert x1 - x0 < 100.0 and y1 - y0 < 100.0
    assert not (x0 <= far[0] <= x1 and y0 <= far[1] <= y1)
    np.testing.assert_array_equal(line(main, "reference").get_xydata(),
                                  np.column_stack([ref_e, ref_n]))
    # the flyaway is indicated: exit marker and legend note here, full extent beside
    assert [ln for ln in main.get_lines() if ln.get_label() == "_exit"]
    legend = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    assert "flyaway: leaves this view" in legend
    (w0, w1), (v0, v1) = wide.get_xlim(), wide.get_ylim()
    assert w0 <= far[0] <= w1 and v0 <= far[1] <= v1
    # a path that stays near its reference is not split
    assert len(plots.path_figure({"circle": circle_run()}).axes) == 1


def test_erratum_error_axis_is_logarithmic(figures):
    fig = plots.erratum_figure(flyaway_run(), rigid_run())
    err = fig.axes[0]
    assert err.get_yscale() in ("log", "symlog")
    lo, hi = err.get_ylim()
    assert lo < 0.1 and hi > 2500.0        # both the 0.1 m residual and the km divergence
    texts = " ".join(t.get_text() for t in fig.findobj(Text))
    assert "tilt limit" in texts
    assert [ln for ln in fig.axes[1].get_lines() if ln.get_label() == "_stop"]


def test_overlay_curves_distinguishable_and_legend_outside(figures):
    fig = figures["overlay"]
    a, b = fig.axes[0].get_lines()[:2]       # identical data
    np.testing.assert_array_equal(a.get_ydata(), b.get_ydata())
    assert a.get_color() != b.get_color()
    assert a.get_linestyle() != b.get_linestyle()
    assert b.get_linewidth() < a.get_linewidth() and b.get_zorder() > a.get_zorder()
    assert not any(ax.get_legend() for ax in fig.axes) and len(fig.legends) == 1
    FigureCanvasAgg(fig).draw()
    box = fig.legends[0].get_window_extent()
    for ax in fig.axes:
        assert not box.overlaps(ax.get_window_extent())


def test_no_nm_unit_and_labels_inside_figure(figures):
    for name, fig in figures.items():
        for txt in fig.findobj(Text):
            assert "Nm" not in txt.get_text(), (name, txt.get_text())
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        renderer = canvas.get_renderer()
        fb = fig.bbox
        labels = [fig._suptitle] if fig._suptitle else []
        for ax in fig.axes:
            labels += [ax.xaxis.label, ax.yaxis.label, ax.title]
            if hasattr(ax, "zaxis"):
                labels.append(ax.zaxis.label)
        for lab in labels:
            if not lab.get_text():
                continue
            bb = lab.get_window_extent(renderer)
            assert (bb.x0 >= fb.x0 - 0.5 and bb.x1 <= fb.x1 + 0.5 and bb.y0 >= fb.y0 - 0.5
                    and bb.y1 <= fb.y1 + 0.5), (name, lab.get_text(), bb, fb)


def test_save_figures_writes_png_atomically(tmp_path, figures):
    figs = plots.paper_figures(circle_run())
    paths = plots.save_figures(figs, tmp_path / "out", prefix="p_")
    assert [p.name for p in paths] == [f"p_{k}.png" for k in figs]
    for p in paths:
        assert p.read_bytes()[:8] == PNG_SIGNATURE
    assert sorted(os.listdir(tmp_path / "out")) == sorted(p.name for p in paths)
    # a failed save keeps the old file and leaves no temporary behind
    target = paths[0]
    before = target.read_bytes()

    class Boom(Figure):
        def savefig(self, *args, **kwargs):
            args[0].write(b"partial")
            raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError):
        plots.save_figure(Boom(), target)
    assert target.read_bytes() == before
    assert sorted(os.listdir(tmp_path / "out")) == sorted(p.name for p in paths)


_FRESH = r"""
import os, sys
sys.path.insert(0, sys.argv[1])
from pathlib import Path
import pytest
from test_plots import PNG_SIGNATURE, circle_run
from quadtrack import plots
tmp = Path(sys.argv[2])
if not plots._may_fork():
    print("no-fork")
    raise SystemExit(0)
"""


def _fresh(code: str, tmp_path) -> str:
    """Run ``code`` after :data:`_FRESH` in a new Python: no thread of this test session (a
    progress bar's monitor, a dask client) keeps save_all from forking there."""
    out = subprocess.run([sys.executable, "-c", _FRESH + code, str(Path(__file__).parent),
                          str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    if "no-fork" in out.stdout:
        pytest.skip("no fork or a single CPU here: save_all saves in one process")
    return out.stdout


def test_save_all_on_two_cores_writes_the_serial_bytes(tmp_path):
    _fresh(r"""
run = circle_run()
def save(where):  # fresh figures each time (a draw settles their layout)
    figs = list(plots.paper_figures(run).values())[:4]
    plots.save_all([(f, tmp / where / f"{i}.png") for i, f in enumerate(figs)])
save("two")
plots._may_fork = lambda: False
save("one")
for i in range(4):  # the child's figures (odd) and this process's alike
    assert (tmp / "two" / f"{i}.png").read_bytes() == (tmp / "one" / f"{i}.png").read_bytes()
assert sorted(os.listdir(tmp / "two")) == [f"{i}.png" for i in range(4)]
""", tmp_path)


def test_save_all_child_failure_is_not_silent(tmp_path):
    _fresh(r"""
figs = list(plots.paper_figures(circle_run()).values())[:3]
(tmp / "file").write_text("not a directory")
good0, bad, good2 = tmp / "a.png", tmp / "file" / "b.png", tmp / "c.png"
# the child's figure (index 1) cannot be written: the parent tries it again and raises
with pytest.raises(OSError):
    plots.save_all([(figs[0], good0), (figs[1], bad), (figs[2], good2)])
assert good0.read_bytes()[:8] == PNG_SIGNATURE and good2.read_bytes()[:8] == PNG_SIGNATURE
assert not [p for p in os.listdir(tmp) if p.endswith(".tmp")]
""", tmp_path)


def test_save_all_child_that_dies_leaves_its_figure_to_the_parent(tmp_path):
    _fresh(r"""
figs = list(plots.paper_figures(circle_run()).values())[:4]
real, parent = plots.save_figure, os.getpid()
# the child dies on the first figure it takes from the queue, before confirming it
plots.save_figure = lambda fig, path: os._exit(9) if os.getpid() != parent else real(fig, path)
paths = [tmp / f"{i}.png" for i in range(4)]
plots.save_all(list(zip(figs, paths)))
assert all(p.read_bytes()[:8] == PNG_SIGNATURE for p in paths)
assert sorted(os.listdir(tmp)) == [f"{i}.png" for i in range(4)]
""", tmp_path)


def test_figure_worker_writes_the_in_process_bytes(tmp_path):
    _fresh(r"""
from quadtrack import _figure_worker
from quadtrack.outputs import OutputDir, write_figures
run = circle_run()
worker = _figure_worker.start()
assert worker.pid > 0
mine = OutputDir(tmp / "worker")
names = write_figures(run, mine, worker)
assert worker.pid == 0  # reaped once it answered
alone = OutputDir(tmp / "alone")
assert write_figures(run, alone) == names and mine.written == alone.written == names
for name in names:
    assert (tmp / "worker" / name).read_bytes() == (tmp / "alone" / name).read_bytes()
assert sorted(os.listdir(tmp / "worker")) == sorted([*names, ".quadtrack-manifest.json"])
""", tmp_path)


@pytest.mark.parametrize("how", ["dies", "raises"])
def test_figure_worker_failure_leaves_the_figures_to_the_caller(tmp_path, how):
    _fresh(r"""
from quadtrack import _figure_worker, outputs
from quadtrack.outputs import OutputDir, write_figures
if HOW == "dies":  # the worker exits before it answers
    _figure_worker._serve = lambda jobs, replies: os._exit(3)
else:  # drawing fails in the worker only (the run_figure_set it imports)
    real = outputs.run_figure_set
    outputs.run_figure_set = lambda res: 1 / 0
worker = _figure_worker.start()
if HOW == "raises":
    outputs.run_figure_set = real  # this process draws as usual
out = OutputDir(tmp / "out")
names = write_figures(circle_run(), out, worker)
assert worker.pid == 0 and names and out.written == names
for name in names:
    assert (tmp / "out" / name).read_bytes()[:8] == PNG_SIGNATURE
""".replace("HOW", repr(how)), tmp_path)


def test_figure_worker_not_started_where_forking_is_off(monkeypatch):
    from quadtrack import _figure_worker

    monkeypatch.setenv("QUADTRACK_FIGURE_WORKER", "0")
    worker = _figure_worker.start()
    assert worker.pid == 0 and worker.draw(circle_run(), "/nonexistent") is None


def test_save_all_does_not_fork_beside_other_threads(monkeypatch):
    import threading

    monkeypatch.setattr(threading, "active_count", lambda: 2)
    assert not plots._may_fork()


@pytest.mark.parametrize("backend", [None, "svg"])
def test_import_does_not_touch_backend(backend):
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    if backend:
        env["MPLBACKEND"] = backend

    def run(code: str) -> list[str]:
        return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                              text=True, check=True, timeout=120).stdout.split()

    (plain,) = run("import matplotlib; print(matplotlib.get_backend())")
    # the raw rcParams entry is read without resolving it (get_backend() may import pyplot)
    raw = "dict.__getitem__(matplotlib.rcParams, 'backend')"
    same, pyplot, after = run(
        f"import sys, matplotlib; r0 = {raw}; import quadtrack.plots; r1 = {raw}; "
        "print(r0 is r1 or r0 == r1, 'matplotlib.pyplot' in sys.modules, "
        "matplotlib.get_backend())")
    assert same == "True"          # matplotlib.use() was not called
    assert pyplot == "False"       # no pyplot: no global figure state, no backend resolution
    assert after == plain
    if backend:
        assert after == backend


if __name__ == "__main__":  # write every figure for a visual check
    outdir = sys.argv[1] if len(sys.argv) > 1 else "/tmp/plots_check"
    for p in plots.save_figures(all_figures(), outdir):
        print(p)
