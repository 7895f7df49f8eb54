"""The command line: reproduce writes its files; bad scenarios name the field."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from quadtrack.cli import main
from quadtrack.config import packaged_scenario

REQUIRED = ("t,x,y,z,vx,vy,vz,phi,theta,psi,p,q,r,x_d,y_d,z_d,psi_d,thrust,L,M,N,"
            "w1,w2,w3,w4,zhat2,sigma11,sigma12").split(",")


def test_reproduce_writes_timeseries_metrics_and_figures(tmp_path):
    out = tmp_path / "paper"
    assert main(["reproduce", "--out", str(out)]) == 0
    with (out / "timeseries.csv").open() as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    for col in REQUIRED:
        assert col in header, col
    assert len(rows) == 1 + 4001  # 40 s at 100 Hz, both ends
    assert float(rows[-1][0]) == pytest.approx(40.0)
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "completed"
    for axis in ("x", "y", "z", "psi"):
        assert set(m["errors"][axis]) >= {"rms", "peak", "last_quarter_max"}
    for n in (2, 3, 4, 5, 6):
        pngs = list(out.glob(f"fig{n}_*.png"))
        assert len(pngs) == 1 and pngs[0].stat().st_size > 10_000


def test_console_script_runs_a_scenario(tmp_path):
    exe = Path(sys.executable).with_name("quadtrack")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "quadtrack"]
    sc = tmp_path / "short.toml"
    text = packaged_scenario("paper").read_text().replace("duration = 40.0", "duration = 2.0")
    sc.write_text(text)
    r = subprocess.run([*cmd, "run", str(sc), "--out", str(tmp_path / "o"), "--no-figures"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "completed" in r.stdout
    assert (tmp_path / "o" / "timeseries.csv").exists()


@pytest.mark.parametrize("edit,field", [
    (("mass = 0.74", 'mass = "heavy"'), "vehicle.mass"),
    (('model = "eq9"      # the paper', 'model = "eq6"      # the paper'), "plant.model"),
    (("gamma_dot = 0 ", "gamma_dot = 7 "), "controller.gamma_dot"),
    (("delta = 1.02", "delta = 0.5"), "gains.delta"),
    (("omega = 0.2", "omegaa = 0.2"), "reference.omegaa"),
    (("position = [10.0, 0.0, 0.0]", "position = [10.0, 0.0]"), "initial.position"),
    (("dt = 0.001", "dt = 0.004"), "simulation.log_rate"),
    (("dt = 0.001", "dt = 0.003"), "simulation.duration"),
    (('engine = "rk4"', 'engine = "euler"'), "simulation.engine"),
])
def test_malformed_scenario_fails_naming_the_field(tmp_path, capsys, edit, field):
    text = packaged_scenario("paper").read_text()
    assert edit[0] in text
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(edit[0], edit[1], 1))
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert field in err, err


def test_allowed_values_are_listed(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    shutil.copy(packaged_scenario("paper"), p)
    p.write_text(p.read_text().replace('yaw = "error"', 'yaw = "spin"'))
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "controller.yaw" in err and "'exact'" in err and "'regulation'" in err


def test_not_toml_and_missing_file(tmp_path, capsys):
    p = tmp_path / "x.toml"
    p.write_text("this is [not toml")
    assert main(["validate", str(p)]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert main(["validate", str(tmp_path / "nope.toml")]) == 2
    assert "not found" in capsys.readouterr().err


def test_gains_command_prints_table2_as_toml(capsys):
    import tomllib
    from dataclasses import asdict

    from quadtrack import PaperGains

    assert main(["gains"]) == 0
    table = tomllib.loads(capsys.readouterr().out)["controller"]["gains"]
    for k, v in asdict(PaperGains()).items():
        assert table[k] == pytest.approx(v, rel=1e-12), k
    assert main(["gains", "--planar=-1,-1,-1,-1"]) == 0
    table = tomllib.loads(capsys.readouterr().out)["controller"]["gains"]
    assert (table["Kj"], table["Ka"], table["Kd"], table["Kp"]) == pytest.approx((4, 6, 4, 1))
    assert main(["gains", "--planar=1,-1,-1,-1"]) == 2
    assert "negative real parts" in capsys.readouterr().err


def test_console_is_main_then_freezes_the_heap_for_exit(tmp_path, capsys):
    # the executable's entry point: main's exit code (2 for a bad file, as main), and every
    # object frozen out of the cyclic collector for the shutdown that follows
    import gc

    from quadtrack.cli import console

    gc.unfreeze()
    try:
        assert console(["validate", str(tmp_path / "nope.toml")]) == 2
        assert "not found" in capsys.readouterr().err
        assert gc.get_freeze_count() > 10_000
    finally:
        gc.unfreeze()  # this test process goes on: hand the objects back to the collector


def test_the_parser_does_not_import_matplotlib():
    # commands without figures (validate, gains, batch, --help) do not pay matplotlib's
    # import (≈ 0.5 s); the figure-writing commands import it where they draw
    code = ("import sys; from quadtrack.cli import build_parser; build_parser(); "
            "print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "False"
