"""The master on the FMI 3.0 twins: ``run --fmi 3`` and ``simulation.fmi_version``,
the same loop, sinks, metrics and verdict, and the same bytes as the FMI 2.0
run; FMU state through the master's own instances; sweeps and tunes on
either set; bad versions are bad input.

The twins run the same code, and the FMI layer passes doubles through
unchanged (test_fmi3.py), so every comparison here is exact equality.
(The bench, bench/bench_fmi3.py and bench/run_all.py, times the two.)"""

import csv
import json
import shutil
import zipfile
from ctypes import c_double, c_uint

import numpy as np
import pytest

from helpers import BASE, SCENARIOS, TUNE, cli, toml_text
from heli_cosim.errors import FmuLoadError, InputError
from heli_cosim.fmu import FmuFile
from heli_cosim.fmuset import FmuSet
from heli_cosim.master import COLUMNS, Master
from heli_cosim.names import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, FMU_NAMES, PLANT_INPUTS, PLANT_OUTPUTS
from heli_cosim.results import run_to_folder
from heli_cosim.scenario import (derive, fmi_version_of, load_scenario, on_fmi_version, parse_scenario,
                                 with_fmi_version)
from heli_cosim.signals import stack
from heli_cosim.sweep import METRIC_COLUMNS, expand, load_sweep
from heli_cosim.tune import load_tune
from heli_cosim.tune.run import evaluate, payload

FMI = (2, 3)


def sets(fmus, fmus3):
    """{FMI version: {model name: path}}."""
    return {2: fmus, 3: fmus3}


def short(name="short", stop_time=4.0, **simulation):
    """Paper case 2 cut to ``stop_time`` [s], as a scenario's parsed TOML."""
    data = dict(BASE, name=name)
    data["simulation"] = {**BASE["simulation"], "stop_time": stop_time, "settle_time": stop_time / 2, **simulation}
    return data


# -- the paper's cases through the master --------------------------------------------------------------
@pytest.mark.parametrize("case", ["paper_case1", "paper_case2"])
def test_a_paper_case_on_the_fmi3_twins_writes_the_bytes_of_the_fmi2_run(fmus, fmus3, tmp_path, case):
    """The whole of ``heli-cosim run`` below the CLI (master, CSV sink,
    metrics, verdict, summary) on each set: results.csv byte for byte, the
    same metrics and verdict, and summary.json saying which version ran."""
    records, summaries = {}, {}
    for v, paths in sets(fmus, fmus3).items():
        scenario = on_fmi_version(load_scenario(SCENARIOS / f"{case}.toml"), v)
        with FmuSet(paths, v) as s:
            records[v] = run_to_folder(s, scenario, tmp_path / str(v), plot=False)
        summaries[v] = json.loads((tmp_path / str(v) / "summary.json").read_text())
    csv2, csv3 = ((tmp_path / str(v) / "results.csv").read_bytes() for v in FMI)
    assert records[2].result.complete and records[3].result.complete
    assert csv2.count(b"\n") == 4001 and csv3 == csv2  # 40 s every 10 ms, and a header
    assert records[3].metrics == records[2].metrics and records[3].verdict.as_dict() == records[2].verdict.as_dict()
    for v in FMI:
        assert summaries[v]["fmi_version"] == v
        assert {f["fmiVersion"] for f in summaries[v]["fmus"].values()} == {f"{v}.0"}
        assert all(("/fmi3/" in f["path"]) == (v == 3) for f in summaries[v]["fmus"].values())
    assert summaries[3]["metrics"] == summaries[2]["metrics"]


def test_the_master_runs_one_version_and_says_so(fmus, fmus3):
    with FmuFile(fmus["HeliController"], fmi_version=2) as c2, FmuFile(fmus3["HeliPlant"], fmi_version=3) as p3:
        with pytest.raises(FmuLoadError) as info:
            Master(c2, p3)
    assert str(fmus["HeliController"]) in str(info.value) and str(fmus3["HeliPlant"]) in str(info.value)
    assert "FMI 2.0" in str(info.value) and "FMI 3.0" in str(info.value)
    scenario = parse_scenario(short(), "s.toml")
    assert scenario.fmi_version == 2
    with FmuSet(fmus3, 3) as s:
        master = s.master()
        assert master.fmi_version == 3
        with pytest.raises(InputError) as info:
            master.run(scenario)  # a scenario for FMI 2.0 on FMI 3.0 FMUs
        assert master.controller is None  # refused before any instance
    assert info.value.problems == [f"s.toml: simulation.fmi_version: the scenario runs on FMI 2.0, and "
                                   f"{fmus3['HeliController']} and {fmus3['HeliPlant']} are FMI 3.0 FMUs"]
    with FmuSet(fmus3, 2) as s, pytest.raises(FmuLoadError, match="an FMI 3.0 FMU where an FMI 2.0 FMU is expected"):
        s.file("HeliPlant")


# -- FMU state through the master's instances ---------------------------------------------------------
class Stepper:
    """The master's Gauss-Seidel step, taken one at a time with the raw calls
    the master's loop uses (``fast_calls``) on the master's own instances.
    Each step returns the row the master records at that step (:data:`COLUMNS`)."""

    def __init__(self, ctrl, plant, scenario):
        self.calls = ctrl.fast_calls(), plant.fast_calls()
        cf, pf = ctrl.file, plant.file

        def vrs(file, names):
            return (c_uint * len(names))(*file.vr(names))
        self.c_in_vr, self.c_out_vr = vrs(cf, CONTROLLER_INPUTS), vrs(cf, CONTROLLER_OUTPUTS)
        self.p_in_vr, self.p_out_vr = vrs(pf, PLANT_INPUTS), vrs(pf, PLANT_OUTPUTS)
        self.c_in, self.c_out = (c_double * 10)(), (c_double * 10)()
        self.p_in, self.x = (c_double * 4)(), (c_double * 4)()
        self.h = scenario.step_size
        self.times = scenario.start_time + np.arange(scenario.n_steps) * self.h
        sc = scenario
        self.refs = stack([sc.references["pitch"], sc.references["yaw"]], self.times)[:, [0, 3, 1, 4, 2, 5]]
        self.dist = stack([sc.disturbances["pitch"], sc.disturbances["yaw"]], self.times)[:, [0, 3]]
        self.n = 0

    def step(self):
        (c_set, c_step, c_get, _), (p_set, p_step, p_get, _) = self.calls
        n, t = self.n, self.times[self.n]
        statuses = [p_get(self.p_out_vr, 4, self.x)]
        self.c_in[:] = list(self.x) + list(self.refs[n])
        statuses += [c_set(self.c_in_vr, 10, self.c_in), c_step(t, self.h, 1), c_get(self.c_out_vr, 10, self.c_out)]
        self.p_in[:] = [self.c_out[0], self.c_out[1], *self.dist[n]]
        statuses += [p_set(self.p_in_vr, 4, self.p_in), p_step(t, self.h, 1)]
        assert statuses == [0] * 6, statuses
        self.n += 1
        return [t, *self.c_in, *self.dist[n], *self.c_out]

    def run_to(self, n_end):
        return np.array([self.step() for _ in range(n_end - self.n)])


@pytest.mark.parametrize("version", FMI)
def test_state_round_trips_through_the_masters_instances_with_the_nn_weights(fmus, fmus3, version):
    """Through the instances a master ran paper case 1 on (reset, initialised
    again by it): the steps equal the master's own run; the state taken at
    1 s, restored after running on to 3 s, and its serialized bytes restored
    likewise, give the same 2 s again bit for bit (the adapted NN weights are
    in it); the master's next run is unchanged by all this."""
    base = load_scenario(SCENARIOS / "paper_case1.toml")
    scenario = on_fmi_version(derive(base, simulation={"stop_time": 3.0, "settle_time": 1.0,
                                                       "output_interval": 1e-3}), version)
    with FmuSet(sets(fmus, fmus3)[version], version) as s:
        master = s.master()
        reference = master.run(scenario).data
        plain = np.ascontiguousarray(reference).view(np.float64).reshape(len(reference), len(COLUMNS))
        ctrl, plant = master._initialise(scenario)  # what a run starts with: reset, set up, initialised
        assert ctrl.fmi_version == plant.fmi_version == version
        loop = Stepper(ctrl, plant, scenario)
        before = loop.run_to(1000)
        saved = [inst.get_state() for inst in (ctrl, plant)]
        blobs = [inst.serialize_state(st) for inst, st in zip((ctrl, plant), saved)]
        first = loop.run_to(3000)
        for inst, st in zip((ctrl, plant), saved):
            inst.set_state(st)
        loop.n = 1000
        again = loop.run_to(3000)
        for inst, blob in zip((ctrl, plant), blobs):
            restored = inst.deserialize_state(blob)
            inst.set_state(restored)
            inst.free_state(restored)
        loop.n = 1000
        from_bytes = loop.run_to(3000)
        for inst, st in zip((ctrl, plant), saved):
            inst.free_state(st)
        for inst in (ctrl, plant):
            inst.terminate()
        after = master.run(scenario).data
    assert np.array_equal(np.vstack([before, first]), plain)  # the stepper is the master's loop
    assert np.array_equal(first, again) and np.array_equal(first, from_bytes)
    assert after.tobytes() == reference.tobytes()
    weights = np.array(json.loads(blobs[0])["__law__"]["weights"])
    assert weights.shape == (32, 2) and np.abs(weights).max() > 0  # adapted weights, in the state
    nn = [COLUMNS.index("nn_pitch"), COLUMNS.index("nn_yaw")]
    assert np.abs(first[:, nn]).max() > 0 and np.ptp(first[:, COLUMNS.index("theta")]) > 0.01


# -- the scenario key and the option ----------------------------------------------------------------------
@pytest.mark.parametrize("value,ok", [(2, True), (3, True), (4, False), (1, False), ("3", False), (3.0, False),
                                      (True, False)], ids=["2", "3", "4", "1", "string", "float", "bool"])
def test_simulation_fmi_version_is_the_integer_2_or_3(value, ok):
    data = short()
    data["simulation"] = {**data["simulation"], "fmi_version": value}
    if ok:
        assert parse_scenario(data, "f.toml").fmi_version == value == fmi_version_of(data)
        return
    expected = f"f.toml: simulation.fmi_version: must be 2 or 3 (the FMI version of the FMUs to run), got {value!r}"
    with pytest.raises(InputError) as info:
        parse_scenario(data, "f.toml")
    assert info.value.problems == [expected]
    with pytest.raises(InputError) as info:
        fmi_version_of(data, "f.toml")
    assert info.value.problems == [expected]


def test_an_override_writes_the_key_only_where_the_version_changes():
    data = short()
    assert with_fmi_version(data, 2) == data and "fmi_version" not in data["simulation"]
    three = with_fmi_version(data, 3)
    assert three["simulation"]["fmi_version"] == 3 and "fmi_version" not in data["simulation"]  # a copy
    assert with_fmi_version(three, 3) == three and with_fmi_version(three, 2)["simulation"]["fmi_version"] == 2
    scenario = on_fmi_version(parse_scenario(data, "f.toml"), 3)
    assert scenario.fmi_version == 3 and scenario.data["simulation"]["fmi_version"] == 3


def test_run_fmi_3_on_the_cli_and_the_option_overrides_the_file(fmus, fmus3, tmp_path):
    """``run --fmi`` against a file stating the other version, ``info`` and
    ``export-ssp --fmi 3`` on the FMI 3.0 twins."""
    build = fmus["HeliPlant"].parent
    path = tmp_path / "s3.toml"
    data = short("s3")
    data["simulation"]["fmi_version"] = 3
    path.write_text(toml_text(data))
    for option, version in (([], 3), (["--fmi", "2"], 2)):
        proc = cli("run", path, *option, "--out", tmp_path / str(version), "--quiet", "--no-plot",
                   "--build-dir", build)
        assert proc.returncode == 0 and proc.stderr == "", proc.stderr
        summary = json.loads((tmp_path / str(version) / "summary.json").read_text())
        assert summary["fmi_version"] == version and summary["status"] == "ok"
        assert {f["fmiVersion"] for f in summary["fmus"].values()} == {f"{version}.0"}
        assert summary["fmus"]["HeliPlant"]["path"] == str(sets(fmus, fmus3)[version]["HeliPlant"])
    assert (tmp_path / "3" / "results.csv").read_bytes() == (tmp_path / "2" / "results.csv").read_bytes()
    proc = cli("info", fmus3["HeliController"])
    assert proc.returncode == 0 and "(FMI 3.0 Co-Simulation, PythonFMU3" in proc.stdout and "gamma" in proc.stdout
    ssp = tmp_path / "x.ssp"
    proc = cli("export-ssp", path, "--fmi", "3", "--out", ssp, "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    with zipfile.ZipFile(ssp) as zf:
        for name in ("HeliController", "HeliPlant", "HeliSignals"):
            assert zf.read(f"resources/{name}.fmu") == fmus3[name].read_bytes()


@pytest.mark.slow
def test_build_fmi_3_builds_and_prints_the_fmi3_set_only(tmp_path):
    proc = cli("build", "--fmi", "3", "--build-dir", tmp_path)
    assert proc.returncode == 0, proc.stderr
    expected = [f"{n}: {tmp_path / 'fmi3' / f'{n}.fmu'}" for n in FMU_NAMES]
    assert proc.stdout.splitlines() == expected
    assert not list(tmp_path.glob("*.fmu")) and all(p.split(": ")[1] for p in expected)


# -- bad input: exit 2, one line per problem, no traceback ---------------------------------------------------
def bad(proc, *expected):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr and all(text in proc.stderr for text in expected), proc.stderr


@pytest.mark.parametrize("command", [["run", "s.toml"], ["export-ssp", "s.toml"], ["sweep", "w.toml"],
                                     ["tune", "t.toml"]], ids=["run", "export-ssp", "sweep", "tune"])
def test_a_bad_fmi_option_is_refused_by_the_parser(tmp_path, command):
    proc = cli(*command, "--fmi", "4", "--out", tmp_path / "o", cwd=tmp_path)
    bad(proc, "argument --fmi: invalid choice: '4' (choose from '2', '3')")
    assert not (tmp_path / "o").exists()


def test_fmi_version_4_in_a_scenario_file_is_bad_input_naming_the_key(fmus, tmp_path):
    path = tmp_path / "s.toml"
    data = short()
    data["simulation"]["fmi_version"] = 4
    path.write_text(toml_text(data))
    proc = cli("run", path, "--out", tmp_path / "o", "--build-dir", fmus["HeliPlant"].parent)
    assert proc.stderr.splitlines() == [f"error: {path}: simulation.fmi_version: must be 2 or 3 (the FMI version "
                                        "of the FMUs to run), got 4"]
    bad(proc)
    assert not (tmp_path / "o").exists()


def test_an_fmu_of_the_other_version_in_a_build_folder_is_bad_input_naming_it(fmus, fmus3, tmp_path):
    """A user's --build-dir whose HeliPlant.fmu is an FMI 3.0 file (fresh, so
    not rebuilt); and an FMI 2.0 controller in its fmi3/ for ``--fmi 3``."""
    build = tmp_path / "build"
    (build / "fmi3").mkdir(parents=True)
    for name in fmus:
        shutil.copy(fmus[name], build / f"{name}.fmu")
        shutil.copy(fmus3[name], build / "fmi3" / f"{name}.fmu")
    shutil.copy(fmus3["HeliPlant"], build / "HeliPlant.fmu")
    shutil.copy(fmus["HeliController"], build / "fmi3" / "HeliController.fmu")
    path = tmp_path / "s.toml"
    path.write_text(toml_text(short()))
    proc = cli("run", path, "--out", tmp_path / "o", "--build-dir", build)
    bad(proc, f"error: {build / 'HeliPlant.fmu'}: an FMI 3.0 FMU where an FMI 2.0 FMU is expected")
    proc = cli("run", path, "--fmi", "3", "--out", tmp_path / "o", "--build-dir", build)
    bad(proc, f"error: {build / 'fmi3' / 'HeliController.fmu'}: an FMI 2.0 FMU where an FMI 3.0 FMU is expected")
    assert not (tmp_path / "o").exists()
    assert (build / "HeliPlant.fmu").read_bytes() == fmus3["HeliPlant"].read_bytes()  # left as it was


# -- sweeps and tunes ------------------------------------------------------------------------------------
SWEEP = """
name = "twins"
base = "base.toml"
[grid]
"controller.gamma" = [0.005, 0.02]
"plant.Ma" = [1.0, 1.2]
"""


@pytest.fixture()
def sweep_file(tmp_path):
    (tmp_path / "base.toml").write_text(toml_text(short("base", stop_time=3.0)))
    (tmp_path / "twins.toml").write_text(SWEEP)
    return tmp_path / "twins.toml"


def test_a_sweep_runs_on_one_version_and_its_folder_is_that_versions(sweep_file, tmp_path):
    spec = load_sweep(sweep_file)
    keys2 = [r.key for r in expand(spec)]
    assert spec.fmi_version == 2
    spec.run_on(2)
    assert [r.key for r in expand(spec)] == keys2  # a base run on its own version is unchanged
    print_two = spec.fingerprint
    spec.run_on(3)
    runs3 = expand(spec)
    assert spec.fmi_version == 3 and {r.scenario["simulation"]["fmi_version"] for r in runs3} == {3}
    assert not set(keys2) & {r.key for r in runs3} and spec.fingerprint != print_two
    # A grid may not change the version: a sweep's workers hold one version's FMUs.
    sweep_file.write_text(SWEEP + '"simulation.fmi_version" = [2, 3]\n')
    with pytest.raises(InputError) as info:
        expand(load_sweep(sweep_file))
    assert any("run 1: sets simulation.fmi_version = 3: every run of a sweep runs on one FMI version" in p
               for p in info.value.problems)
    data = short("base")
    data["simulation"]["fmi_version"] = "3"
    (tmp_path / "base.toml").write_text(toml_text(data))
    with pytest.raises(InputError, match=r"twins.toml: base: .*base.toml: simulation.fmi_version: must be 2 or 3"):
        load_sweep(sweep_file)


@pytest.mark.slow
def test_a_sweep_on_the_fmi3_twins_gives_the_fmi2_sweeps_metrics(fmus, fmus3, sweep_file, tmp_path):
    """The same 2 x 2 grid on each set, through the CLI on one worker: every
    run ok, every metric the same number; the FMI 2.0 sweep's folder refuses
    the FMI 3.0 sweep (another experiment), and keeps its table."""
    build = fmus["HeliPlant"].parent
    tables = {}
    for v in FMI:
        out = tmp_path / f"out{v}"
        proc = cli("sweep", sweep_file, "--fmi", str(v), "--workers", "1", "--out", out, "--quiet",
                   "--build-dir", build)
        assert proc.returncode == 0, proc.stderr
        with open(out / "runs.csv", newline="") as fh:
            tables[v] = list(csv.DictReader(fh))
        assert json.loads((out / "summary.json").read_text())["fmi_version"] == v
    assert len(tables[2]) == len(tables[3]) == 4 and {r["status"] for r in tables[2] + tables[3]} == {"ok"}
    for a, b in zip(tables[2], tables[3]):
        assert a["index"] == b["index"] and a["key"] != b["key"]
        assert [a[c] for c in METRIC_COLUMNS] == [b[c] for c in METRIC_COLUMNS]
        assert a["controller.gamma"] == b["controller.gamma"] and a["plant.Ma"] == b["plant.Ma"]
    assert len({r["pitch_rms_error"] for r in tables[2]}) == 4  # four different runs
    before = (tmp_path / "out2" / "runs.csv").read_bytes()
    proc = cli("sweep", sweep_file, "--fmi", "3", "--workers", "1", "--out", tmp_path / "out2", "--quiet",
               "--build-dir", build)
    bad(proc, "holds another sweep")
    assert (tmp_path / "out2" / "runs.csv").read_bytes() == before


def write_tune(tmp_path, versions=(None,)):
    names = []
    for i, version in enumerate(versions):
        data = short(f"base{i}", stop_time=3.0)
        if version is not None:
            data["simulation"]["fmi_version"] = version
        (tmp_path / f"base{i}.toml").write_text(toml_text(data))
        names.append(f'"base{i}.toml"')
    text = TUNE.format(controller="HeliController", parameters="gamma = { low = 0.005, high = 0.05, log = true }")
    path = tmp_path / "small.toml"
    path.write_text(text.replace('scenarios = ["base.toml"]', f"scenarios = [{', '.join(names)}]")
                    .replace("trials = 6", "trials = 4"))
    return path


def test_a_tune_evaluates_a_design_alike_on_both_versions(fmus, fmus3, tmp_path):
    """A tune worker's evaluation of one design, on each set (the workers'
    cached masters of each version, in this process): the same score and figures."""
    spec = load_tune(write_tune(tmp_path))
    outs = {}
    for v in FMI:
        spec.run_on(v)
        assert spec.fmi_version == v
        blobs = {n: sets(fmus, fmus3)[v][n].read_bytes() for n in ("HeliController", "HeliPlant")}
        outs[v] = evaluate(payload(spec, [{}, {"Ma": 1.2}], 6.3), blobs, {"gamma": 0.02})
    for out in outs.values():
        out.pop("seconds")
    assert outs[2]["status"] == "ok" and outs[2]["runs"] == 2 and outs[3] == outs[2]


def test_a_tunes_scenarios_run_on_one_version(tmp_path):
    spec = load_tune(write_tune(tmp_path, versions=(None, 3)))
    with pytest.raises(InputError) as info:
        spec.run_on(None)
    assert info.value.problems == [f"{tmp_path / 'small.toml'}: scenarios: run on different FMI versions (base0: "
                                   "FMI 2.0, base1: FMI 3.0; simulation.fmi_version): a tune runs one; give --fmi "
                                   "or make them agree"]
    before = spec.fingerprint
    spec.run_on(3)
    assert spec.fmi_version == 3 and spec.fingerprint != before
    # A fixed scenario is one of them.
    path = write_tune(tmp_path)
    path.write_text(path.read_text().replace("scenarios = [", 'fixed_scenarios = [{ file = "fixed.toml" }]\n'
                                             "scenarios = [", 1))
    data = short("fixed", stop_time=3.0)
    data["simulation"]["fmi_version"] = 3
    (tmp_path / "fixed.toml").write_text(toml_text(data))
    spec = load_tune(path)
    with pytest.raises(InputError, match=r"\(fixed: FMI 3.0, base0: FMI 2.0; simulation.fmi_version\)"):
        spec.run_on(None)
    spec.run_on(2)
    assert spec.fmi_version == 2 and spec.fixed[0][1]["simulation"]["fmi_version"] == 2
    assert [r[1]["simulation"].get("fmi_version", 2) for r in payload(spec, [{}], 6.3)["runs"]] == [2, 2]


@pytest.mark.slow
def test_a_tune_on_the_fmi3_twins_scores_its_trials_as_on_fmi2(fmus, tmp_path):
    """The same study (one worker, the same seed: the same designs in the same
    order) on each set: the same trials, the same scores."""
    build = fmus["HeliPlant"].parent
    path = write_tune(tmp_path)
    tables = {}
    for v in FMI:
        out = tmp_path / f"tune{v}"
        proc = cli("tune", path, "--fmi", str(v), "--workers", "1", "--out", out, "--quiet", "--build-dir", build)
        assert proc.returncode == 0, proc.stderr
        with open(out / "trials.csv", newline="") as fh:
            tables[v] = [{k: r[k] for k in ("trial", "state", "score", "gamma", "worst_rms_deg", "status")}
                         for r in csv.DictReader(fh)]
        assert json.loads((out / "summary.json").read_text())["fmi_version"] == v
    assert len(tables[2]) == 4 and tables[3] == tables[2]
    assert any(r["status"] == "ok" for r in tables[2])
