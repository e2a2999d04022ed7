"""The heli-cosim command line, through a real subprocess."""

import json
import os
import subprocess
import sys

import pytest
from fmpy.util import read_csv

from helpers import ROOT, SCENARIOS


def cli(*args, cwd=None):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "heli_cosim.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd or ROOT, env=env, timeout=300)


@pytest.fixture(scope="module")
def build_dir(fmus):
    return next(iter(fmus.values())).parent


@pytest.fixture(scope="module")
def short_case2(tmp_path_factory, build_dir):
    """Paper case 2 shortened to 12 s, run through the CLI."""
    folder = tmp_path_factory.mktemp("cli")
    text = (SCENARIOS / "paper_case2.toml").read_text().replace("stop_time = 40.0", "stop_time = 12.0")
    scenario = folder / "case2_short.toml"
    scenario.write_text(text)
    out = folder / "run"
    proc = cli("run", scenario, "--out", out, "--build-dir", build_dir)
    return proc, out


def test_run_writes_results_and_prints_metrics(short_case2):
    proc, out = short_case2
    assert proc.returncode == 0, proc.stderr
    assert "RMS error [deg]" in proc.stdout and "paper_case2 pitch" in proc.stdout
    assert {p.name for p in out.iterdir() if not p.name.startswith(".")} == {"results.csv", "summary.json", "tracking.png"}
    data = read_csv(str(out / "results.csv"))  # the fmpy.util CSV format
    assert len(data) == 1200 and data["time"][-1] == pytest.approx(11.99)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is True and summary["error"] is None
    assert summary["metrics"]["pitch"]["rms_error"] > 0
    assert summary["columns"]["Vp"] == "V"
    assert (out / "tracking.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # one verdict line, the same as summary.json's
    assert summary["verdict"]["kind"] == "tracks" and proc.stdout.strip().splitlines()[-1] == summary["verdict"]["text"]


def test_the_printed_case_1_ends_with_a_wound_up_verdict(tmp_path, build_dir):
    scenario = tmp_path / "c1.toml"
    scenario.write_text((SCENARIOS / "paper_case1.toml").read_text().replace("stop_time = 40.0", "stop_time = 20.0"))
    proc = cli("run", scenario, "--out", tmp_path / "c1", "--no-plot", "--build-dir", build_dir)
    assert proc.returncode == 0, proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    assert last.startswith("wound up: |u| was more than 10 times S_max = 24 V") and "docs/reproduction.md" in last
    assert json.loads((tmp_path / "c1" / "summary.json").read_text())["verdict"]["kind"] == "wound_up"


def test_quiet_prints_nothing(tmp_path, build_dir):
    scenario = tmp_path / "s.toml"
    scenario.write_text('[simulation]\nstop_time = 0.5\nstep_size = 0.001\n')
    proc = cli("run", scenario, "--out", tmp_path / "r", "--quiet", "--build-dir", build_dir)
    assert proc.returncode == 0 and proc.stdout == "" and proc.stderr == ""


def test_bad_scenario_exit_2_names_keys_and_writes_nothing(tmp_path, build_dir):
    scenario = tmp_path / "bad.toml"
    scenario.write_text('[simulation]\nstop_time = 1.0\nstep_size = -0.001\n'
                        '[reference.pitch]\nkind = "sine"\namplitude = 0.1\n')
    out = tmp_path / "never"
    proc = cli("run", scenario, "--out", out, "--build-dir", build_dir)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 2, proc.stderr
    assert f"{scenario}: simulation.step_size: must be > 0" in lines[0]
    assert "reference.pitch.omega: missing" in lines[1]
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_bad_override_exit_2(tmp_path, build_dir):
    scenario = tmp_path / "bad.toml"
    scenario.write_text('[simulation]\nstop_time = 1.0\nstep_size = 0.001\n[controller]\nnn_nodes = 0\n')
    proc = cli("run", scenario, "--out", tmp_path / "never", "--build-dir", build_dir)
    assert proc.returncode == 2 and "controller.nn_nodes: must be >= 1" in proc.stderr
    assert not (tmp_path / "never").exists()


def test_diverging_run_exit_1_with_partial_results(tmp_path, build_dir):
    scenario = tmp_path / "fault.toml"
    scenario.write_text('[simulation]\nstop_time = 20.0\nstep_size = 0.001\nangle_limit = 3.0\n'
                        '[reference.yaw]\nkind = "constant"\nvalue = 0.3\n'
                        '[plant]\nKyy = -0.0022\nKyp = 0.0027\n')
    proc = cli("run", scenario, "--out", tmp_path / "r", "--quiet", "--build-dir", build_dir)
    assert proc.returncode == 1 and "diverged" in proc.stderr
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["complete"] is False and "angle_limit" in summary["error"]


def test_plot_compare_info(short_case2, tmp_path, fmus):
    _, out = short_case2
    png = tmp_path / "again.png"
    proc = cli("plot", out, "--out", png)
    assert proc.returncode == 0 and png.stat().st_size > 10000
    cmp_png = tmp_path / "cmp.png"
    proc = cli("compare", out, out, "--out", cmp_png)
    assert proc.returncode == 0 and cmp_png.is_file()
    assert proc.stdout.count("RMS error [deg]") == 1
    proc = cli("info", fmus["HeliController"])
    assert proc.returncode == 0
    assert "xi_hat_pitch" in proc.stdout and "rad/s2" in proc.stdout and "Jp_nom" in proc.stdout
    proc = cli("info", fmus["HeliPlant"])
    assert "max_internal_step" in proc.stdout


def test_plot_of_a_non_run_folder_is_bad_input(tmp_path):
    proc = cli("plot", tmp_path)
    assert proc.returncode == 2 and "results.csv: missing" in proc.stderr


def test_corrupt_fmu_is_bad_input(tmp_path):
    broken = tmp_path / "HeliPlant.fmu"
    broken.write_bytes(b"PK\x03\x04 not really a zip")
    proc = cli("info", broken)
    assert proc.returncode == 2 and str(broken) in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("command", [[], ["build"], ["run"], ["plot"], ["compare"], ["info"], ["sweep"], ["export-ssp"]],
                         ids=["main", "build", "run", "plot", "compare", "info", "sweep", "export-ssp"])
def test_help_on_every_command(command):
    proc = cli(*command, "--help")
    assert proc.returncode == 0 and "usage: heli-cosim" in proc.stdout


@pytest.mark.slow
def test_sweep_command(tmp_path, build_dir):
    base = (SCENARIOS / "paper_case2.toml").read_text().replace("stop_time = 40.0", "stop_time = 2.0") \
        .replace("settle_time = 10.0", "settle_time = 1.0")
    (tmp_path / "base.toml").write_text(base)
    (tmp_path / "s.toml").write_text('base = "base.toml"\n[grid]\n"controller.k2_pitch" = [20.0, 30.0]\n')
    proc = cli("sweep", tmp_path / "s.toml", "--workers", "1", "--out", tmp_path / "o", "--build-dir", build_dir)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "2 runs, 2 ok (100.0 %)" in proc.stdout and "controller.k2_pitch = 30.0" in proc.stdout
    (tmp_path / "bad.toml").write_text('base = "base.toml"\n[grid]\n"controller.k2_pitch" = [-1.0]\n')
    proc = cli("sweep", tmp_path / "bad.toml", "--out", tmp_path / "never", "--build-dir", build_dir)
    assert proc.returncode == 2 and "controller.k2_pitch: must be >= 1e-12" in proc.stderr
    assert not (tmp_path / "never").exists()
