"""Results a user can trust: honest outcomes, physical defaults, hostile and careless input.

Reproducers of ../shared/repro (each must exit 0 with complete outputs or 2 naming the
field), interruption and atomic outputs, the poles → gains property, and a fuzz test over
scenario files."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quadtrack as qt
from quadtrack.analysis import metrics
from quadtrack.cli import main
from quadtrack.config import load_scenario, packaged_scenario
from quadtrack.controllers.paper import PaperGains
from quadtrack.validation import ConfigError

QT = [sys.executable, "-m", "quadtrack"]


def _strict_json(path: Path):
    """Parse with a parser that refuses NaN/Infinity (strict JSON)."""
    def bad(token):
        raise ValueError(f"non-standard JSON constant {token}")

    return json.loads(path.read_text(), parse_constant=bad)


# --- outcomes -----------------------------------------------------------------------
def test_flyaway_from_85_deg_roll_is_not_completed():
    """The paper's law (rigid design, rotors 0-70 rad/s) from φ0 = 85° with a clipping mixer
    flies away (16.8 km before the bounds existed): the run stops as diverged, naming the
    quantity, the bound and the time. The default attitude-priority allocator keeps the roll
    moment and recovers (measured last-quarter error 0.21 m: the circle's snap residual)."""
    base = load_scenario(packaged_scenario("circle_rigid"))
    start = qt.InitialState(position=(2.5, 0.5, -1.5), euler=(math.radians(85.0), 0, 0))
    clip = base.with_(vehicle=base.vehicle.replace(allocation="clip"),
                      belief=base.belief.replace(allocation="clip"), initial=start)
    res = qt.simulate(clip)
    assert res.status_name in ("diverged", "tilt_limit"), res.message
    assert f"t = {res.t_end:.3f} s" in res.message and "simulation." in res.message
    assert not metrics(res)["settled"]
    assert metrics(qt.simulate(base.with_(initial=start)))["outcome"] == "settled"


def test_geometric_on_the_eq9_plant_diverges_instead_of_overflowing():
    """Measured before the bounds existed: 1e63 m and 1e65 N, reported 'completed'."""
    sc = qt.Scenario(plant_model="eq9", controller=qt.GeometricController(), duration=20.0)
    res = qt.simulate(sc)
    assert res.status_name == "diverged", res.message
    assert np.abs(res.x[:, :3]).max() < 1e4 and np.abs(res.wrench).max() < 1e6


def test_bounds_can_be_disabled_and_name_the_speed():
    sc = qt.Scenario(plant_model="eq9", controller=qt.GeometricController(), duration=20.0,
                     max_speed=5.0)
    res = qt.simulate(sc)
    assert res.status_name == "diverged" and "speed reached" in res.message
    assert "simulation.max_speed" in res.message
    assert res.info["stop"]["value"] > 5.0
    free = qt.simulate(sc.with_(max_speed=math.inf, max_position_error=math.inf,
                                duration=2.0))
    assert free.status_name != "diverged"


def test_heavier_vehicle_with_every_option_is_flagged_unsettled():
    """rigid_all with +10 % true mass ends metres off (growing): completed, but unsettled."""
    sc = load_scenario(packaged_scenario("rigid_all"))
    res = qt.simulate(sc.with_(vehicle=sc.vehicle.replace(mass=1.1 * sc.vehicle.mass)))
    m = metrics(res)
    assert m["outcome"] in ("unsettled", "diverged"), m["outcome"]
    assert not m["settled"]


def test_settled_means_within_tolerance_over_the_last_quarter(paper_run):
    m = metrics(paper_run)
    assert m["outcome"] == "settled" and m["settled"]
    assert m["settling_time"] <= 0.75 * m["duration"]
    # with a tolerance below the residual the same run is unsettled
    tight = metrics(paper_run, settle_tol=0.05)
    assert not tight["settled"] and tight["outcome"] == "unsettled"


def test_batch_summary_counts_outcomes(paper_scenario):
    ok = paper_scenario.with_(duration=5.0)
    tight = ok.with_(settle_tol=1e-3)
    away = qt.Scenario(plant_model="eq9", controller=qt.GeometricController(), duration=20.0)
    b = qt.engines.run_batch([ok.with_(duration=40.0), tight, away])
    summ = b.summary()
    assert summ["outcome_counts"]["settled"] == 1
    assert summ["outcome_counts"]["unsettled"] == 1
    assert summ["outcome_counts"]["diverged"] == 1
    assert summ["status_counts"]["completed"] == 2


# --- physical defaults -----------------------------------------------------------------
def test_paper_reproduction_unchanged_by_non_reversible_rotors(paper_scenario, paper_run):
    """The paper's run never asks for ω < 0 (smallest ≈ 7 rad/s), so clipping at ω ≥ 0 (the
    default) leaves it bit for bit as with the ideal reversible actuator."""
    assert paper_run.omega.min() > 6.0
    ideal = qt.simulate(paper_scenario.with_(
        vehicle=paper_scenario.vehicle.replace(reversible_rotors=True)))
    np.testing.assert_array_equal(paper_run.x, ideal.x)


def test_defaults_are_the_rigid_body_and_the_published_experiment_is_named():
    sc = qt.Scenario()
    assert sc.plant_model == "rigid" and sc.controller.options.design == "rigid"
    assert not sc.vehicle.reversible_rotors and sc.warnings() == []
    p = qt.Scenario.paper()
    toml = load_scenario(packaged_scenario("paper"))
    assert p.plant_model == toml.plant_model == "eq9"
    assert p.controller == toml.controller and p.belief == toml.belief
    assert qt.Scenario(plant_model="rigid", controller=qt.PaperController.published()
                       ).warnings()  # the erratum combination is called out


# --- poles → gains -------------------------------------------------------------------
pole = st.floats(-5.0, -0.05)
pair = st.tuples(st.floats(-5.0, -0.05), st.floats(0.01, 3.0))


@st.composite
def pole_set(draw, n):
    poles = []
    while len(poles) < n:
        if n - len(poles) >= 2 and draw(st.booleans()):
            re, im = draw(pair)
            poles += [complex(re, im), complex(re, -im)]
        else:
            poles.append(complex(draw(pole), 0.0))
    return poles


@settings(max_examples=60)
@given(pole_set(2), pole_set(3), pole_set(4), pole_set(2))
def test_gains_place_exactly_the_requested_poles(alt, est, planar, yaw):
    g = PaperGains.from_poles(alt, est, planar, yaw)
    checks = ((alt, [1, g.kd, g.kp]), (est, [1, -g.Gamma11, -g.Gamma12, -g.Gamma13]),
              (planar, [1, g.Kj, g.Ka, g.Kd, g.Kp]), (yaw, [1, g.kd_psi, g.kp_psi]))
    # the characteristic polynomial of the gains is Π(z − λ_i) as a function of z (checked
    # at n + 3 points: same polynomial, so the same roots with the same multiplicities;
    # np.roots itself would lose digits on repeated poles)
    z = 3.0 * np.exp(1j * np.linspace(0.1, 6.0, 7))
    for want, coeffs in checks:
        char = np.polyval(np.array(coeffs, dtype=float), z)
        prod = np.prod([z - w for w in want], axis=0)
        np.testing.assert_allclose(char, prod, rtol=1e-9)


@pytest.mark.parametrize("planar,needle", [
    ((-1 + 0.5j, -1, -2, -3), "no conjugate"),
    ((-1, -2), "exactly 4 poles"),
    ((-1, -1, -1, -1, -1), "exactly 4 poles"),
    ((0.1, -1, -1, -1), "negative real parts"),
    ((-1j, 1j, -1, -1), "negative real parts"),
])
def test_bad_poles_are_rejected_naming_the_loop(planar, needle):
    with pytest.raises(ConfigError, match="planar") as exc:
        PaperGains.from_poles(planar=planar)
    assert needle in str(exc.value)


def test_gains_print_without_float_noise(capsys):
    assert main(["gains"]) == 0
    out = capsys.readouterr().out
    assert "kp = 2.625\n" in out and "0000000" not in out and "9999999" not in out


# --- hostile and careless input ------------------------------------------------------
REPRO = Path(__file__).resolve().parents[2] / "shared" / "repro"


@pytest.mark.parametrize("name,needle", [
    ("r01_position_scalar", "initial.position"),
    ("r02_tilt_margin_str", "simulation.tilt_margin_deg"),
    ("r03_invalid_utf8", "UTF-8"),
    ("r04_extends_dir", "directory"),
    ("r05_adaptive_zero_steps", "simulation.duration"),
    ("r06_adaptive_tiny_tol", "simulation.rtol"),
    ("r09_tiny_dt_hang", "simulation.dt"),
    ("r10_huge_duration", "budget"),
    ("r11_duration_rounded_up", "whole multiple of simulation.dt"),
    ("r12_duration_rounded_down", "whole multiple of simulation.dt"),
    ("r13_zero_steps_completed", "at least one step"),
    ("r16_face_velocity_str", "reference.face_velocity"),
    ("r17_minsnap_degree", "reference.degree"),
    ("r19_dt_1e-300", "simulation.dt"),
])
def test_repro_files_exit_2_naming_the_field(tmp_path, capsys, name, needle):
    path = REPRO / f"{name}.toml"
    if not path.exists():
        pytest.skip("reproducer not available outside the workspace")
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-figures"]) == 2
    assert needle in capsys.readouterr().err


@pytest.mark.parametrize("name,status", [
    ("r07_geometric_zerodiv", None),
    ("r08_adaptive_nan_hang", "non_finite"),
    ("r14_extends_switch_type", "diverged"),  # the geometric law on the paper's eq-9 plant
    ("r15_extends_euler", "completed"),
])
def test_repro_files_that_run_give_an_honest_status(tmp_path, name, status):
    path = REPRO / f"{name}.toml"
    if not path.exists():
        pytest.skip("reproducer not available outside the workspace")
    out = tmp_path / "o"
    assert main(["run", str(path), "--out", str(out), "--no-figures"]) == 0
    m = _strict_json(out / "metrics.json")
    if status:
        assert m["status"] == status, m["message"]
    else:
        assert m["status"] != "completed" or m["outcome"] != "settled"
    assert (out / "timeseries.csv").exists() and not (out / "timeseries.csv.partial").exists()


def test_extends_switching_type_and_euler(tmp_path):
    p = tmp_path / "g.toml"
    p.write_text('extends = "paper.toml"\n[controller]\ntype = "geometric"\n'
                 '[initial]\neuler = [0.1, 0.0, 0.0]\n')
    sc = load_scenario(p)
    assert sc.controller.name == "geometric" and sc.initial.euler == (0.1, 0.0, 0.0)


def test_deep_and_special_extends_are_refused(tmp_path):
    prev = "paper.toml"
    for i in range(40):
        (tmp_path / f"s{i}.toml").write_text(f'extends = "{prev}"\n')
        prev = f"s{i}.toml"
    with pytest.raises(ConfigError, match="deeper than"):
        load_scenario(tmp_path / "s39.toml")
    (tmp_path / "z.toml").write_text('extends = "/dev/zero"\n')
    with pytest.raises(ConfigError, match="not a regular file"):
        load_scenario(tmp_path / "z.toml")


class WrongShape(qt.Trajectory):
    def at(self, t):
        return np.zeros(4)


def test_wrong_shape_reference_is_an_error_naming_it():
    with pytest.raises(ConfigError, match=r"WrongShape\.at\(0\) must return shape \(4, 5\)"):
        qt.simulate(qt.Scenario(reference=WrongShape(), duration=0.1))


def test_numpy_scalars_are_numbers_and_wrong_types_are_named():
    v = qt.VehicleParams(mass=np.float32(0.8), omega_max=np.int64(70))
    assert v.mass == pytest.approx(0.8) and isinstance(v.mass, float)
    sc = qt.Scenario(duration=np.float64(1.0), dt=np.float64(0.001), log_rate=np.int64(100))
    assert sc.n_steps == 1000
    with pytest.raises(ConfigError, match="vehicle must be a quadtrack.VehicleParams"):
        qt.Scenario(vehicle={"mass": 1.0})
    with pytest.raises(ConfigError, match="controller must be a quadtrack controller"):
        qt.Scenario(controller="paper")
    with pytest.raises(ConfigError, match="scenario must be a quadtrack.Scenario"):
        qt.simulate("paper.toml")
    with pytest.raises(ConfigError, match="vehicle.reversible_rotors must be true or false"):
        qt.VehicleParams(reversible_rotors="no")


def test_bad_output_directories_exit_2(tmp_path, capsys):
    sc = tmp_path / "s.toml"
    sc.write_text("[simulation]\nduration = 0.01\n")
    f = tmp_path / "file"
    f.write_text("x")
    for out in ("", str(f), "/proc/quadtrack-test"):
        assert main(["run", str(sc), "--out", out, "--no-figures"]) == 2
        assert "--out" in capsys.readouterr().err
    assert f.read_text() == "x"


def test_missing_readme_is_found_before_any_run(tmp_path, capsys):
    t0 = time.perf_counter()
    assert main(["variants", "--out", str(tmp_path / "v"), "--readme",
                 str(tmp_path / "missing.md")]) == 2
    assert "--readme" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 5.0 and not (tmp_path / "v").exists()


def test_adaptive_engine_logs_the_last_sample():
    sc = qt.Scenario(duration=0.125, engine="adaptive")  # not a multiple of the log period
    res = qt.simulate(sc)
    assert res.t[-1] == pytest.approx(0.125, abs=1e-12)
    assert qt.simulate(sc, engine="rk4").t[-1] == pytest.approx(0.125, abs=1e-12)


# --- nothing lost or stale ------------------------------------------------------------
def test_rerun_into_a_directory_removes_stale_outputs_but_nothing_else(tmp_path):
    out = tmp_path / "o"
    sc = tmp_path / "s.toml"
    sc.write_text("[simulation]\nduration = 0.5\n")
    assert main(["run", str(sc), "--out", str(out)]) == 0
    figs = {p.name for p in out.glob("*.png")}
    assert figs and (out / "timeseries.csv").exists()
    (out / "mine.txt").write_text("my notes")
    assert main(["run", str(sc), "--out", str(out), "--no-figures"]) == 0
    assert not list(out.glob("*.png"))  # the figures of the previous run are gone
    assert (out / "mine.txt").read_text() == "my notes"
    assert _strict_json(out / ".quadtrack-manifest.json")["state"] == "complete"
    assert not [p for p in out.iterdir() if p.name.endswith((".tmp", ".partial"))]


def _wait_for(path: Path, size: int, proc, timeout: float = 240.0) -> None:
    t0 = time.time()
    while time.time() - t0 < timeout:
        if path.exists() and path.stat().st_size > size:
            return
        if proc.poll() is not None:
            raise AssertionError(f"exited early: {proc.communicate()}")
        time.sleep(0.05)
    raise AssertionError(f"{path} did not grow in {timeout} s")


@pytest.mark.slow
def test_ctrl_c_stops_a_long_run_and_keeps_its_data(tmp_path):
    sc = tmp_path / "long.toml"
    sc.write_text("[simulation]\nduration = 20000.0\nlog_rate = 10.0\n")
    out = tmp_path / "o"
    proc = subprocess.Popen([*QT, "run", str(sc), "--out", str(out), "--no-figures"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(out / "timeseries.csv.partial", 20_000, proc)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    m = _strict_json(out / "metrics.json")
    assert m["status"] == "interrupted" and 0.0 < m["t_end"] < 20000.0
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert float(rows[-1].split(",")[0]) == pytest.approx(m["t_end"])
    assert len(rows) - 1 == round(m["t_end"] * 10.0) + 1


@pytest.mark.slow
def test_ctrl_c_from_a_terminal_still_draws_the_figures(tmp_path):
    """Ctrl-C at a terminal signals the whole process group, the figure worker too
    (quadtrack._figure_worker): it ignores it and draws the interrupted run's figures."""
    sc = tmp_path / "long.toml"
    sc.write_text("[simulation]\nduration = 20000.0\nlog_rate = 10.0\n")
    out = tmp_path / "o"
    proc = subprocess.Popen([*QT, "run", str(sc), "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    _wait_for(out / "timeseries.csv.partial", 20_000, proc)
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    m = _strict_json(out / "metrics.json")
    assert m["status"] == "interrupted" and m["figures"]
    manifest = _strict_json(out / ".quadtrack-manifest.json")
    assert manifest["state"] == "complete"
    for name in m["figures"]:
        assert name in manifest["files"]
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in os.listdir(out) if p.endswith(".tmp")]


@pytest.mark.slow
def test_ctrl_c_in_a_batch_keeps_every_finished_chunk(tmp_path):
    sc = tmp_path / "b.toml"
    sc.write_text("[simulation]\nduration = 40.0\n")
    out = tmp_path / "b"
    proc = subprocess.Popen([*QT, "batch", str(sc), "--samples", "400", "--chunk", "8",
                             "--vary", "initial.position[0]=uniform(-1,1)", "--out", str(out),
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    _wait_for(out / "runs.csv.partial", 2_000, proc)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    summ = _strict_json(out / "summary.json")
    assert summ["complete"] is False and summ["runs"] == 400
    lines = (out / "runs.csv").read_text().splitlines()
    assert len(lines) == 401
    done = summ["runs"] - summ["status_counts"]["interrupted"]
    assert 8 <= done < 400


# --- fuzz ------------------------------------------------------------------------------
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else
                                            "-inf" if v == -math.inf else repr(v))
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return str(v)


def _toml(d: dict) -> str:
    lines, tables = [], []
    for k, v in d.items():
        (tables if isinstance(v, dict) else lines).append((k, v))
    out = [f"{k} = {_toml_value(v)}" for k, v in lines]
    for k, v in tables:
        sub = {kk: vv for kk, vv in v.items() if not isinstance(vv, dict)}
        out.append(f"[{k}]")
        out += [f"{kk} = {_toml_value(vv)}" for kk, vv in sub.items()]
        for kk, vv in v.items():
            if isinstance(vv, dict):
                out.append(f"[{k}.{kk}]")
                out += [f"{a} = {_toml_value(b)}" for a, b in vv.items()]
    return "\n".join(out) + "\n"


numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                    st.integers(-10**6, 10**6), st.sampled_from([0, 1, -1, 0.5, 1e-9, 1e9]))
junk = st.one_of(numbers, st.booleans(), st.text(max_size=6), st.lists(numbers, max_size=5))
vec3 = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)
# plausible values per field (a fuzz that only produced invalid files would test one path)
VALID = {
    ("vehicle", "mass"): st.floats(0.3, 2.0), ("vehicle", "Jxx"): st.floats(0.002, 0.02),
    ("vehicle", "arm"): st.floats(0.1, 0.5), ("vehicle", "omega_min"): st.floats(0.0, 20.0),
    ("vehicle", "omega_max"): st.floats(40.0, 120.0), ("vehicle", "external_force"): vec3,
    ("vehicle", "reversible_rotors"): st.booleans(), ("vehicle", "C_T"): st.floats(0.3, 0.8),
    ("belief", "mass"): st.floats(0.3, 2.0), ("belief", "gravity"): st.floats(9.0, 10.0),
    ("belief", "omega_max"): st.floats(40.0, 120.0),
    ("plant", "model"): st.sampled_from(["rigid", "eq9"]),
    ("controller", "type"): st.sampled_from(["paper", "geometric", "pid", "paper_fullstate"]),
    ("controller", "design"): st.sampled_from(["rigid", "eq9"]),
    ("controller", "gamma_dot"): st.sampled_from([0, 1, 2]),
    ("controller", "feedforward"): st.booleans(),
    ("controller", "yaw"): st.sampled_from(["exact", "error", "regulation"]),
    ("reference", "type"): st.sampled_from(["paper", "circle", "hover", "lemniscate", "step"]),
    ("reference", "radius"): st.floats(0.5, 5.0), ("reference", "omega"): st.floats(-1.0, 1.0),
    ("reference", "center"): vec3, ("reference", "face_velocity"): st.booleans(),
    ("reference", "amplitude"): st.floats(0.5, 5.0), ("reference", "position"): vec3,
    ("initial", "position"): vec3, ("initial", "velocity"): vec3,
    ("initial", "euler"): st.lists(st.floats(-1.5, 1.5), min_size=3, max_size=3),
    ("initial", "euler_deg"): st.lists(st.floats(-170.0, 170.0), min_size=3, max_size=3),
    ("initial", "rates"): vec3,
    ("simulation", "control"): st.sampled_from(["zoh", "continuous"]),
    ("simulation", "control_rate"): st.sampled_from([100.0, 250.0, 500.0, 1000.0]),
    ("simulation", "log_rate"): st.sampled_from([10.0, 50.0, 100.0]),
    ("simulation", "tilt_margin_deg"): st.floats(0.5, 30.0),
    ("simulation", "max_speed"): st.floats(1.0, 200.0),
    ("simulation", "max_position_error"): st.floats(1.0, 2000.0),
    ("simulation", "settle_tol"): st.floats(0.01, 1.0),
    ("simulation", "engine"): st.sampled_from(["rk4", "adaptive"]),
}
FIELDS: dict[str, list[str]] = {}
for (section, name) in VALID:
    FIELDS.setdefault(section, []).append(name)
FIELDS["vehicle"].append("bogus")
FIELDS["reference"] += ["waypoints", "times", "degree"]


@st.composite
def scenario_dicts(draw):
    d: dict = {}
    for section, names in FIELDS.items():
        for name in draw(st.lists(st.sampled_from(names), max_size=3, unique=True)):
            valid = VALID.get((section, name))
            use_junk = valid is None or draw(st.integers(0, 9)) == 0
            d.setdefault(section, {})[name] = draw(junk if use_junk else valid)
    # keep any run that validates short, so the fuzz stays fast
    d.setdefault("simulation", {})["duration"] = draw(st.sampled_from([0.05, 0.1, 0.2]))
    return d


@settings(max_examples=int(os.environ.get("QUADTRACK_FUZZ_EXAMPLES", "100")), deadline=None)
@given(scenario_dicts())
def test_fuzz_scenarios_exit_0_or_2_with_complete_outputs(tmp_path_factory, d):
    tmp = tmp_path_factory.mktemp("fuzz")
    path = tmp / "s.toml"
    path.write_text(_toml(d))
    rc = main(["validate", str(path)])
    assert rc in (0, 2)
    out = tmp / "o"
    rc_run = main(["run", str(path), "--out", str(out), "--no-figures"])
    assert rc_run in (0, 2)
    if rc == 0:
        assert rc_run == 0
    if rc_run == 0:
        m = _strict_json(out / "metrics.json")
        assert m["status"] in ("completed", "diverged", "tilt_limit", "non_finite",
                               "solver_failed")
        rows = (out / "timeseries.csv").read_text().splitlines()
        assert len(rows) >= 2
        assert float(rows[-1].split(",")[0]) == pytest.approx(m["t_end"])
    else:
        assert not (out / "metrics.json").exists()


def test_env_has_no_stray_outputs():
    """The suite never writes into the working directory."""
    assert not Path(os.getcwd(), "quadtrack").exists()


def test_outputs_have_the_permissions_of_a_plainly_created_file(tmp_path):
    """Atomic writes (mkstemp makes 0600) end with 0666 less the umask, like open()."""
    import os
    import stat

    from quadtrack.outputs import write_json

    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    out = write_json(tmp_path / "metrics.json", {"a": 1})
    mode = stat.S_IMODE(os.stat(out).st_mode)
    assert mode == stat.S_IMODE(os.stat(plain).st_mode)
