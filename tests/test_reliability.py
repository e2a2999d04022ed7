"""Bad input, faults and interruptions: clear errors, nothing lost, nothing
half-written."""

import copy
import json
import math
import os
import signal
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from heli_cosim.errors import FmuLoadError, InputError
from heli_cosim.fmu import FmuFile
from heli_cosim.scenario import load_scenario, parse_scenario
from heli_cosim.sweep import load_sweep

from helpers import BASE, ROOT, SCENARIOS, cli, toml_text, wait_for


# -- scenario files: generated bad input --------------------------------------
BAD_NUMBERS = st.one_of(st.just(0.0), st.floats(max_value=-1e-9, allow_nan=False), st.just(math.nan),
                        st.just(math.inf), st.just(-math.inf), st.just(1e300), st.text(max_size=5),
                        st.booleans(), st.lists(st.integers(), max_size=2))
MUTATIONS = st.one_of(
    st.tuples(st.just("simulation.step_size"), BAD_NUMBERS),
    st.tuples(st.just("simulation.stop_time"), st.one_of(st.just(-5.0), st.just(math.nan), st.just(1e300),
                                                         st.just("forty"), st.just(True))),
    st.tuples(st.just("simulation.output_interval"), st.one_of(st.just(0.0015), st.just(0.0), st.just(-0.01),
                                                               st.just(math.inf))),
    st.tuples(st.just("simulation.settle_time"), st.one_of(st.just(-1.0), st.just(1e6), st.just(math.nan))),
    # Any finite number is a valid amplitude: only wrong types, non-finite and absurd values.
    st.tuples(st.sampled_from(["reference.pitch.amplitude", "disturbance.pitch.amplitude"]),
              st.one_of(st.just(math.nan), st.just(math.inf), st.just(1e300), st.text(max_size=5),
                        st.booleans(), st.lists(st.integers(), max_size=2))),
    st.tuples(st.just("reference.yaw.omega"), BAD_NUMBERS.filter(lambda v: v != 0.0)),
    st.tuples(st.sampled_from(["simulation.tolerance", "reference.roll", "plantt", "reference.pitch.freq"]),
              st.integers()),
    st.tuples(st.sampled_from(["reference.pitch.kind", "disturbance.yaw.kind"]),
              st.sampled_from(["square", "", 3, "Sine"])),
    st.tuples(st.just("simulation.stop_time"), st.just(None)),  # missing key
    st.tuples(st.just("simulation.step_size"), st.just(None)),
)


def mutate(data, path, value):
    node = data
    keys = path.split(".")
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    if value is None:
        node.pop(keys[-1], None)
    else:
        node[keys[-1]] = value


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(MUTATIONS, min_size=1, max_size=3, unique_by=lambda m: m[0]))
def test_generated_bad_scenarios_report_each_key(mutations):
    data = copy.deepcopy(BASE)
    for path, value in mutations:
        mutate(data, path, value)
    with pytest.raises(InputError) as info:
        parse_scenario(data, where="gen.toml")
    problems = info.value.problems
    assert problems and all(p.startswith("gen.toml: ") for p in problems)
    text = "\n".join(problems)
    for path, _ in mutations:
        # The message names the key (an unknown key, or the table holding it) or, for a
        # value that only fails against another (stop before start), that other key.
        head = path.rsplit(".", 1)[0]
        assert path in text or f"{head}.kind" in text or head in text, (path, problems)


@pytest.mark.parametrize("edit,expect", [
    (lambda d: d["simulation"].update(step_size=0.0), "simulation.step_size: must be > 0"),
    (lambda d: d["simulation"].update(stop_time=-1.0), "simulation.stop_time: must be greater than start_time"),
    (lambda d: d["simulation"].update(stop_time=math.nan), "simulation.stop_time: must be finite"),
    (lambda d: d["simulation"].update(output_interval=0.0015), "simulation.output_interval: must be a whole multiple"),
    (lambda d: d["controller"].update(S_max=0.0), "controller.S_max: must be >= 1e-12"),
    (lambda d: d["plant"].update(Jp="heavy"), "plant.Jp: must be a number"),
    (lambda d: d.update(extra=1), "extra: unknown key"),
], ids=["zero step", "stop before start", "nan", "interval", "S_max", "type", "unknown"])
def test_cli_bad_scenario_exit_2_nothing_written(tmp_path, fmus, edit, expect):
    data = copy.deepcopy(BASE)
    edit(data)
    path = tmp_path / "bad.toml"
    path.write_text(toml_text(data))
    out = tmp_path / "out"
    proc = cli("run", path, "--out", out, "--build-dir", next(iter(fmus.values())).parent)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {path}: ") and expect in lines[0]
    assert not out.exists()


SWEEP_MUTATIONS = st.one_of(
    st.tuples(st.just("monte_carlo.samples"), st.sampled_from([0, -3, 1.5, "ten", 10 ** 7])),
    st.tuples(st.just("monte_carlo.seed"), st.sampled_from([-1, "x", 0.5])),
    st.tuples(st.just("divergence_bound"), st.sampled_from([0, -1.0, math.nan, math.inf, "far"])),
    st.tuples(st.just("colour"), st.integers()),
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(SWEEP_MUTATIONS, min_size=1, max_size=3, unique_by=lambda m: m[0]))
def test_generated_bad_sweeps_report_each_key(tmp_path_factory, mutations):
    folder = tmp_path_factory.mktemp("sw")
    (folder / "base.toml").write_text(toml_text(BASE))
    data = {"base": "base.toml", "monte_carlo": {"samples": 2, "parameters": {
        "plant.Ma": {"distribution": "uniform", "relative": True, "low": -0.1, "high": 0.1}}}}
    for path, value in mutations:
        mutate(data, path, value)
    (folder / "s.toml").write_text(toml_text(data))
    with pytest.raises(InputError) as info:
        load_sweep(folder / "s.toml")
    text = "\n".join(info.value.problems)
    for path, _ in mutations:
        assert f"{folder / 's.toml'}: {path}" in text, (path, text)


# -- FMU parameters -------------------------------------------------------------
def test_law_refuses_numerically_singular_model():
    from heli_nn_law import AdaptiveNNLaw, LawParameters, NominalModel
    params = LawParameters(gamma=1e-12, nominal=NominalModel(Kpp=0.1, Kpy=0.2, Kyp=0.1, Kyy=0.2))
    problems = params.problems()
    assert len(problems) == 1 and "numerically singular" in problems[0]
    with pytest.raises(ValueError):
        AdaptiveNNLaw(params)


# -- corrupt or mismatched FMU files -----------------------------------------------
def test_corrupt_fmus_are_named(tmp_path, fmus):
    truncated = tmp_path / "truncated.fmu"
    truncated.write_bytes(fmus["HeliPlant"].read_bytes()[:2000])
    with pytest.raises(FmuLoadError, match="truncated.fmu"):
        FmuFile(truncated)
    with pytest.raises(FmuLoadError, match="model identifier is 'HeliPlant', expected 'HeliController'"):
        FmuFile(fmus["HeliPlant"], "HeliController")
    nobinary = tmp_path / "nobinary.fmu"
    with zipfile.ZipFile(fmus["HeliPlant"]) as src, zipfile.ZipFile(nobinary, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item))
    with pytest.raises(FmuLoadError, match="nobinary.fmu: no binary for this platform"):
        FmuFile(nobinary)


def test_cli_run_with_a_corrupt_fmu_exit_2(tmp_path, fmus):
    build = tmp_path / "build"
    build.mkdir()
    for name, path in fmus.items():
        (build / path.name).write_bytes(path.read_bytes())
    (build / "HeliController.fmu").write_bytes(b"PK\x05\x06" + b"\0" * 18)  # an empty zip
    proc = cli("run", SCENARIOS / "paper_case2.toml", "--out", tmp_path / "out", "--build-dir", build)
    assert proc.returncode == 2 and "HeliController.fmu" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()


# -- interruptions -------------------------------------------------------------------
@pytest.mark.slow
def test_sigint_during_a_run_keeps_a_complete_partial_result(tmp_path, fmus):
    data = copy.deepcopy(BASE)
    data["simulation"]["stop_time"] = 4000.0
    scenario = tmp_path / "long.toml"
    scenario.write_text(toml_text(data))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "heli_cosim.cli", "run", str(scenario), "--out", str(out),
                             "--no-plot", "--build-dir", str(next(iter(fmus.values())).parent)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # The streamed CSV's temporary file appears with the first chunk of rows
    # (about 41 simulated seconds): the loop is stepping.
    assert wait_for(lambda: list(out.glob(".results.csv.*.part")), proc, timeout=120)
    # Most of the loop's time is spent in the controller FMU's Python code (same
    # interpreter): the interrupt must not become an FMI failure there.
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "interrupted by SIGINT at t =" in stderr and str(out) in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["error"].startswith("interrupted by SIGINT at t =")
    rows = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1)
    assert 0 < len(rows) < 40000 and rows.shape[1] == 23
    assert not list(out.glob("*.part"))


@pytest.mark.slow
def test_sigint_during_a_sweep_keeps_finished_runs_and_resumes(tmp_path, fmus):
    data = copy.deepcopy(BASE)
    data["simulation"].update(stop_time=20.0, settle_time=2.0)  # runs long enough to be interrupted mid-sweep
    (tmp_path / "base.toml").write_text(toml_text(data))
    (tmp_path / "s.toml").write_text('base = "base.toml"\n[monte_carlo]\nsamples = 40\nseed = 1\n'
                                     '[monte_carlo.parameters."plant.Ma"]\ndistribution = "uniform"\n'
                                     'relative = true\nlow = -0.2\nhigh = 0.2\n')
    out = tmp_path / "out"
    build = next(iter(fmus.values())).parent
    proc = subprocess.Popen([sys.executable, "-m", "heli_cosim.cli", "sweep", str(tmp_path / "s.toml"),
                             "--workers", "2", "--out", str(out), "--quiet", "--build-dir", str(build)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # its own process group, as on a terminal
    table = out / "runs.csv"
    assert wait_for(lambda: table.is_file() and table.read_text().count("\n") > 4, proc, timeout=120)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the master and every worker
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "run the same command again to resume" in stderr
    import csv
    rows = list(csv.DictReader(open(table)))
    assert 0 < len(rows) < 40 and all(r["status"] == "ok" for r in rows)
    assert not list(out.glob("*.part"))
    proc = cli("sweep", tmp_path / "s.toml", "--workers", "2", "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    rows_after = list(csv.DictReader(open(table)))
    assert len(rows_after) == 40 and {r["key"] for r in rows} <= {r["key"] for r in rows_after}
    assert f"{40 - len(rows)} runs this time" not in proc.stdout  # quiet: nothing printed
    assert proc.stdout == ""


# -- determinism ------------------------------------------------------------------------
def test_same_scenario_bit_identical_across_processes(tmp_path, fmus):
    data = copy.deepcopy(BASE)
    data["simulation"].update(stop_time=5.0, settle_time=2.0)
    data["controller"].update(nn_seed=7)
    scenario = tmp_path / "det.toml"
    scenario.write_text(toml_text(data))
    build = next(iter(fmus.values())).parent
    for name in ("a", "b"):
        proc = cli("run", scenario, "--out", tmp_path / name, "--quiet", "--no-plot", "--build-dir", build)
        assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "b" / "results.csv").read_bytes()
    ma = json.loads((tmp_path / "a" / "summary.json").read_text())["metrics"]
    mb = json.loads((tmp_path / "b" / "summary.json").read_text())["metrics"]
    assert ma == mb
