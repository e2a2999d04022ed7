"""Identification, end to end on simulated rigs: `heli-cosim excite` writes the
experiment, `heli-cosim run` runs it on our HeliPlant FMU (the rig, its
parameters hidden from identification), `heli-cosim identify` recovers them.
Bad logs are refused with one message each, exit 2 and nothing written."""

import csv
import math
import re

import numpy as np
import pytest

from helpers import SCENARIOS, cli

from heli_cosim.identify.logs import LogFormat, read_logs
from heli_cosim.identify.model import Rig, lag_states, simulate
from heli_cosim.results import load_run

# The hidden rig: the Quanser unit with 10 % more pitch inertia, 20 % less pitch friction, a 15 % stronger yaw
# motor and a 30 ms lag; what identification is told: Ma, la, Jy (weighed and measured), sensors and stops.
HIDDEN = {"Jp": 0.04224, "Dp": 0.64, "Kyy": 0.0828, "thrust_time_constant": 0.03}
TRUTH = {"Jp": 0.04224, "Jy": 0.0432, "Ma": 1.3872, "la": 0.186, "Dp": 0.64, "Dy": 0.318, "Kpp": 0.204,
         "Kpy": 0.0068, "Kyp": 0.0219, "Kyy": 0.0828, "thrust_time_constant": 0.03}
FIX = ["--fix", "Ma=1.3872", "--fix", "la=0.186", "--fix", "Jy=0.0432"]
SENSORS = ["--encoder-counts", "4096,8192", "--noise-std", "1e-4"]


def hidden_rig(tmp_path):
    """The Quanser scenario with the hidden plant (its design and nominal model unchanged: the current design)."""
    text = (SCENARIOS / "quanser_2dof.toml").read_text()
    for name, value in HIDDEN.items():
        text = re.sub(rf"^{name} = [^\n#]*", f"{name} = {value}", text, flags=re.M)
    rig = tmp_path / "hidden_rig.toml"
    rig.write_text(text.replace('name = "quanser_2dof"', 'name = "hidden_rig"'))
    return rig


@pytest.fixture(scope="module")
def rig_run(tmp_path_factory, fmus):
    """A 30 s identification experiment on the hidden rig, run by `heli-cosim run`."""
    tmp = tmp_path_factory.mktemp("rig")
    build = next(iter(fmus.values())).parent
    rig = hidden_rig(tmp)
    exp = tmp / "experiment.toml"
    proc = cli("excite", "--rig", rig, "--out", exp, "--duration", "30")
    assert proc.returncode == 0, proc.stderr
    run = tmp / "run"
    proc = cli("run", exp, "--out", run, "--no-plot", "--quiet", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    return run, build


def test_the_simulator_is_the_plant_fmu(tmp_path, fmus):
    """On ideal sensors (true angles and rates recorded), the identification model simulated from a recorded
    state reproduces the FMU's angles to 1e-6 rad: the same equations, clipping, lag and stops."""
    build = next(iter(fmus.values())).parent
    text = hidden_rig(tmp_path).read_text()
    for key, value in (("encoder_counts_pitch", 0), ("encoder_counts_yaw", 0), ("noise_std", 0.0),
                       ("rate_filter_cutoff", 0.0)):
        text = re.sub(rf"^{key} = [^\n]*", f"{key} = {value}", text, flags=re.M)
    rig = tmp_path / "ideal.toml"
    rig.write_text(text)
    exp = tmp_path / "exp.toml"
    assert cli("excite", "--rig", rig, "--out", exp, "--duration", "20").returncode == 0
    proc = cli("run", exp, "--out", tmp_path / "run", "--no-plot", "--quiet", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    data, _ = load_run(tmp_path / "run")
    t = data["time"]
    v = np.clip(np.stack([data["Vp"], data["Vy"]], -1), -24, 24)
    starts = np.array([3000, 9000, 15000])
    idx = starts[None, :] + np.arange(2000)[:, None]
    tau = np.array([TRUTH["thrust_time_constant"]])
    ve0 = np.stack([lag_states(v[:s][:, None], np.diff(t)[:s][:, None], tau, np.zeros((1, 1, 2)))[0, 0]
                    for s in starts])[None]
    x0 = np.stack([data[n][starts] for n in ("theta", "phi", "theta_dot", "phi_dot")], -1)[None]
    params = np.array([[TRUTH[n] for n in ("Jp", "Jy", "Ma", "la", "Dp", "Dy", "Kpp", "Kpy", "Kyp", "Kyy",
                                           "thrust_time_constant")]])
    y = simulate(params, x0, ve0, v[idx], np.diff(t)[idx], None, Rig(24.0))
    measured = np.stack([data["theta"], data["phi"]], -1)[np.vstack([idx, idx[-1:] + 1])]
    # 1e-6 rad: the lag enters each 1 ms step as its mean (the plant: RK4 at 0.25 ms), far below a count
    np.testing.assert_allclose(y[:, 0], measured, atol=1e-6)


@pytest.mark.slow
def test_identifies_the_hidden_rig(rig_run, tmp_path):
    run, _ = rig_run
    out = tmp_path / "id" / "my_rig.toml"
    proc = cli("identify", run, "--out", out, *FIX, *SENSORS)
    assert proc.returncode == 0, proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    assert "next: heli-cosim tune" in last and str(out.with_name("my_rig_tuning.toml")) in last
    import json
    import tomllib
    summary = json.loads(out.with_suffix(".json").read_text())
    tuning = tomllib.loads(out.with_name("my_rig_tuning.toml").read_text())
    # the tune's plants range around the identified rig as far as the log leaves it uncertain, with a floor,
    # not the +-20 % of the shipped file for a rig nobody measured; its lag range holds the true lag
    assert 0.05 <= tuning["plants"]["spread"] < 0.2 and tuning["budget"]["start"] == "scenario"
    lo, hi = tuning["plants"]["ranges"]["thrust_time_constant"]
    assert lo <= TRUTH["thrust_time_constant"] <= hi and hi - lo <= 0.02
    inside = 0
    for name, truth in TRUTH.items():
        entry = summary["parameters"][name]
        if entry.get("fixed"):
            continue
        if name == "thrust_time_constant":
            assert abs(entry["value"] - truth) < 0.005, (name, entry)
        else:
            assert entry["value"] == pytest.approx(truth, rel=0.05), (name, entry)
        inside += entry["ci95"][0] <= truth <= entry["ci95"][1]
    assert inside >= 6, summary["parameters"]  # of 8: the intervals are honest, not merely wide
    for part in ("estimation", "validation"):
        for fit in summary["fit_percent"][part].values():
            assert fit["pitch"] >= 95 and fit["yaw"] >= 95, summary["fit_percent"]
    from heli_cosim.scenario import load_scenario
    scenario = load_scenario(out)
    assert scenario.plant["Jp"] == pytest.approx(TRUTH["Jp"], rel=0.05)
    assert scenario.controller["Jp_nom"] == scenario.plant["Jp"]
    assert scenario.plant["encoder_counts_pitch"] == 4096
    for suffix in (".md", ".json"):
        assert out.with_suffix(suffix).is_file()
    assert out.with_name("my_rig_fit_1.png").stat().st_size > 10_000


@pytest.mark.slow
def test_refuses_a_scale_the_log_does_not_hold(rig_run, tmp_path):
    """With Jy not fixed, yaw's parameters (Jy, Kyp, Kyy, Dy) scale together at nearly the same fit: refused,
    naming what to fix, nothing written."""
    run, _ = rig_run
    out = tmp_path / "id" / "rig.toml"
    proc = cli("identify", run, "--out", out, "--fix", "Ma=1.3872", "--fix", "la=0.186", *SENSORS)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "yaw scale" in errors[0] and "--fix Jy" in errors[0], proc.stderr
    assert not out.parent.exists()


def write_csv(path, t, u, y, header=("time", "u_pitch", "u_yaw", "pitch", "yaw")):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in zip(t, u[:, 0], u[:, 1], y[:, 0], y[:, 1]):
            w.writerow([repr(float(x)) for x in row])
    return path


def _log(rig_run):
    data, _ = load_run(rig_run[0])
    return data["time"], np.stack([data["Vp"], data["Vy"]], -1), np.stack([data["theta"], data["phi"]], -1)


def test_the_log_formats_read_the_same(rig_run, tmp_path):
    """Our results.csv, a CSV in degrees with other column names, one in encoder counts, and a .mat file
    (QUARC's To File matrix, rows [t; u; y]) all read to the same log."""
    import scipy.io
    t, u, y = _log(rig_run)
    rig = Rig(24.0, -0.65, 0.65, 4096, 8192)
    ours = read_logs([rig_run[0]], LogFormat(), rig)[0]
    deg = write_csv(tmp_path / "deg.csv", t, u, np.degrees(y), ("t", "Vp", "Vy", "th", "ph"))
    fmt = LogFormat(columns={"time": "t", "u_pitch": "Vp", "u_yaw": "Vy", "pitch": "th", "yaw": "ph"},
                    pitch_unit="deg", yaw_unit="deg")
    counts = write_csv(tmp_path / "counts.csv", t * 1000, u, y / (2 * math.pi / np.array([4096, 8192])))
    mat = tmp_path / "log.mat"
    scipy.io.savemat(mat, {"data": np.vstack([t, u.T, y.T])})
    logs = [read_logs([deg], fmt, rig)[0],
            read_logs([counts], LogFormat(pitch_unit="counts", yaw_unit="counts", time_unit="ms"), rig)[0],
            read_logs([mat], LogFormat(), rig)[0]]
    for log in logs:
        np.testing.assert_allclose(log.time, ours.time, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(log.u, ours.u, rtol=1e-12)
        np.testing.assert_allclose(log.y, ours.y, rtol=1e-12, atol=1e-12)


BAD_LOGS = {
    "too_short": (lambda t, u, y: (t[:5000], u[:5000], y[:5000]), "too short"),
    "constant_input": (lambda t, u, y: (t, np.column_stack([u[:, 0], np.full(len(t), 3.0)]), y), "u_yaw is constant"),
    "nan": (lambda t, u, y: (t, u, np.column_stack([np.where(np.arange(len(t)) == 4000, np.nan, y[:, 0]), y[:, 1]])),
            "missing"),
    "time_backwards": (lambda t, u, y: (np.concatenate([t[:3000], t[3000:] - 0.5]), u, y), "time goes backwards"),
    "stops_all_the_time": (lambda t, u, y: (t, u, np.column_stack([np.where(t > 0.4 * t[-1], 0.65, y[:, 0]),
                                                                    y[:, 1]])), "rests on a stop"),
    "mixed_units": (lambda t, u, y: (t, u, np.column_stack([np.degrees(y[:, 0]), y[:, 1]])), "pitch"),
}


@pytest.mark.parametrize("case", list(BAD_LOGS), ids=list(BAD_LOGS))
def test_a_bad_log_is_one_message_and_nothing_written(rig_run, tmp_path, case):
    edit, words = BAD_LOGS[case]
    log = write_csv(tmp_path / f"{case}.csv", *edit(*_log(rig_run)))
    out = tmp_path / "out" / "rig.toml"
    proc = cli("identify", log, "--out", out, *FIX, *SENSORS)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and words in errors[0] and str(log) in errors[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.parent.exists()


@pytest.mark.parametrize("args, words", [
    (["--fix", "Mass=1"], "Mass is not a parameter"),
    (["--fix", "Ma"], "NAME=VALUE"),
    (["--fix", "Ma=heavy"], "not a number"),
    (["--encoder-counts", "4096"], "two numbers"),
    (["--pitch-stops", "0.5,-0.5"], "MIN must be below MAX"),
], ids=["unknown", "no_value", "not_a_number", "one_count", "stops_reversed"])
def test_bad_options_are_refused_before_reading(tmp_path, args, words):
    proc = cli("identify", tmp_path / "none.csv", "--out", tmp_path / "o" / "r.toml", *args)
    assert proc.returncode == 2 and words in proc.stderr, proc.stderr


def test_excite_writes_a_valid_experiment_within_the_stops(tmp_path):
    out = tmp_path / "exp.toml"
    refs = tmp_path / "refs.csv"
    proc = cli("excite", "--rig", SCENARIOS / "quanser_2dof.toml", "--out", out, "--signals", refs)
    assert proc.returncode == 0, proc.stderr
    from heli_cosim.scenario import load_scenario
    s = load_scenario(out)
    assert s.output_interval == s.step_size == 0.001 and s.stop_time == 60
    assert s.plant["Jp"] == 0.0384 and s.controller["k1_pitch"] == 15.7  # the rig and its current design
    table = np.loadtxt(refs, delimiter=",", skiprows=1)
    assert np.abs(table[:, 1]).max() < 0.65 and np.abs(table[:, 1]).max() > 0.1
    assert table[0, 1] == pytest.approx(0.0, abs=1e-12)
    proc = cli("excite", "--out", tmp_path / "e.toml", "--pitch-offset", "0.9")
    assert proc.returncode == 2 and "outside the pitch stops" in proc.stderr


@pytest.mark.slow
def test_two_logs_in_one_fit(rig_run, tmp_path):
    """A second experiment (other phases, 20 s) fitted with the first: one set of estimates, the fit and a
    figure for each log."""
    run, build = rig_run
    exp = tmp_path / "second.toml"
    assert cli("excite", "--rig", hidden_rig(tmp_path), "--out", exp, "--duration", "20", "--seed", "2").returncode == 0
    second = tmp_path / "second"
    assert cli("run", exp, "--out", second, "--no-plot", "--quiet", "--build-dir", build).returncode == 0
    out = tmp_path / "id" / "two.toml"
    proc = cli("identify", run, second, "--out", out, *FIX, *SENSORS)
    assert proc.returncode == 0, proc.stderr
    assert "fit validation run/results.csv" in proc.stdout and "fit validation second/results.csv" in proc.stdout
    import json
    summary = json.loads(out.with_suffix(".json").read_text())
    assert len(summary["fit_percent"]["validation"]) == 2
    assert summary["parameters"]["Jp"]["value"] == pytest.approx(TRUTH["Jp"], rel=0.05)
    assert out.with_name("two_fit_2.png").is_file()
