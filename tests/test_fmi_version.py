"""Choosing the FMI version of a run, a sweep or a tune: ``simulation.fmi_version``
and ``--fmi`` (the option overrides the file), one version per run, per sweep
and per tune, and the same numbers on either set; bad versions and FMUs of
the other version are bad input.  (The master on the FMI 3.0 twins is in
test_master.py.)

The twins run the same code, and the FMI layer passes doubles through
unchanged (test_fmi3.py), so every comparison here is exact equality."""

import csv
import json
import shutil
import zipfile

import pytest

from helpers import TUNE, case2_cut, cli, toml_text
from heli_cosim.errors import InputError
from heli_cosim.names import FMU_NAMES
from heli_cosim.scenario import fmi_version_of, on_fmi_version, parse_scenario, with_fmi_version
from heli_cosim.sweep import METRIC_COLUMNS, expand, load_sweep
from heli_cosim.tune import load_tune
from heli_cosim.tune.run import evaluate, payload

FMI = (2, 3)


def sets(fmus, fmus3):
    """{FMI version: {model name: path}}."""
    return {2: fmus, 3: fmus3}


# -- the scenario key and the option ----------------------------------------------------------------------
@pytest.mark.parametrize("value,ok", [(2, True), (3, True), (4, False), (1, False), ("3", False), (3.0, False),
                                      (True, False)], ids=["2", "3", "4", "1", "string", "float", "bool"])
def test_simulation_fmi_version_is_the_integer_2_or_3(value, ok):
    data = case2_cut()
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
    data = case2_cut()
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
    data = case2_cut("s3")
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
    data = case2_cut()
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
    path.write_text(toml_text(case2_cut()))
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
    (tmp_path / "base.toml").write_text(toml_text(case2_cut("base", stop_time=3.0)))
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
    data = case2_cut("base")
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
        data = case2_cut(f"base{i}", stop_time=3.0)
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
    data = case2_cut("fixed", stop_time=3.0)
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
