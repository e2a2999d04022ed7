"""Hostile values, paths, concurrent writers and signals other than SIGINT.

Each test is a probe that once crashed, printed a traceback, spliced two
runs or lost a run.  FMU probes run in a child process: a regression there
may kill the process by a signal, which the test then reports instead of
dying with it."""

import copy
import json
import resource
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from helpers import ROOT, SCENARIOS, run_fmu_probe, with_description
from helpers import BASE, cli, toml_text, wait_for


def scenario_file(tmp_path, name="s", **changes):
    """BASE (paper case 2) shortened to 2 s, with ``changes`` as {"section.key": value}."""
    data = copy.deepcopy(BASE)
    data["simulation"].update(stop_time=2.0, settle_time=1.0)
    for key, value in changes.items():
        section, _, name_ = key.partition(".")
        if name_:
            data.setdefault(section, {})[name_] = value
        else:
            data[section] = value
    path = tmp_path / f"{name}.toml"
    path.write_text(toml_text(data))
    return path


@pytest.fixture(scope="module")
def build(fmus):
    return next(iter(fmus.values())).parent


def no_traceback(proc):
    assert "Traceback" not in proc.stderr and proc.returncode >= 0, (proc.returncode, proc.stderr[-2000:])


# -- numeric extremes -----------------------------------------------------------------
def probe(fmus, code):
    """Run ``code`` against the built FMUs (``paths``) in a child interpreter; its JSON print."""
    return run_fmu_probe(code, paths={k: str(v) for k, v in fmus.items()})


@pytest.mark.parametrize("name", ["HeliController", "HeliLQRI"])
def test_a_controller_refuses_invalid_steps_and_keeps_its_state(fmus, name):
    out = probe(fmus, f"""
        f = FmuFile(paths["{name}"])
        def fresh():
            i = f.instantiate()
            i.call("setupExperiment", startTime=0.0)
            i.call("enterInitializationMode"); i.call("exitInitializationMode")
            return i
        vin, vout = f.vr(CONTROLLER_INPUTS), f.vr(CONTROLLER_OUTPUTS)
        x = [0.1, 0.2, 0.3, -0.1, 0.15, 0.25, 0.0, 0.0, 0.0, 0.0]
        a, b = fresh(), fresh()
        a.fmu.setReal(vin, x); a.fmu.doStep(0.0, 1e-3)
        got = {{}}
        for label, (t, h) in {{"nan h": (1e-3, math.nan), "zero h": (1e-3, 0.0), "negative h": (1e-3, -1e-3),
                              "huge h": (1e-3, 1e6), "backwards": (0.0, 1e-3), "skip ahead": (0.5, 1e-3),
                              "nan t": (math.nan, 1e-3)}}.items():
            got[label] = status(lambda: a.fmu.doStep(t, h))
        a.fmu.setReal(vin, [1e308] * 10)
        got["1e308 inputs"] = status(lambda: a.fmu.doStep(1e-3, 1e-3))
        a.fmu.setReal(vin, x); a.fmu.doStep(1e-3, 1e-3)
        b.fmu.setReal(vin, x); b.fmu.doStep(0.0, 1e-3); b.fmu.doStep(1e-3, 1e-3)
        got["same as untouched"] = a.fmu.getReal(vout) == b.fmu.getReal(vout)
        got["unknown vr"] = status(lambda: a.fmu.setReal([99999], [1.0]))
        got["step after unknown vr"] = status(lambda: a.fmu.doStep(2e-3, 1e-3))
        got["reset then step"] = status(lambda: (a.fmu.reset(), a.fmu.setupExperiment(startTime=0.0),
                                                 a.fmu.enterInitializationMode(), a.fmu.exitInitializationMode(),
                                                 a.fmu.doStep(0.0, 1e-3)))
        a.freeInstance() if hasattr(a, "freeInstance") else a.free(); b.free()
        print(json.dumps(got))
    """)
    refused = ("nan h", "zero h", "negative h", "huge h", "backwards", "skip ahead", "nan t", "1e308 inputs")
    assert {k: out[k] for k in refused} == {k: "discard" for k in refused}
    assert out["same as untouched"] is True
    # pythonfmu cannot return an error from set_real without fmi2Fatal: the call
    # is accepted, logged, and the instance refuses its next step until reset.
    assert out["unknown vr"] == "ok" and out["step after unknown vr"] == "discard"
    assert out["reset then step"] == "ok"


def test_the_plant_bounds_the_work_of_one_step(fmus):
    out = probe(fmus, """
        import time
        f = FmuFile(paths["HeliPlant"])
        got = {}
        for label, params, h in (("1e5 s step", {}, 1e5), ("tiny internal step", {"max_internal_step": 1e-12}, 1e-3),
                                 ("normal", {}, 1e-3)):
            i = f.instantiate()
            i.call("setupExperiment", startTime=0.0)
            i.set(params)
            i.call("enterInitializationMode"); i.call("exitInitializationMode")
            t0 = time.perf_counter()
            got[label] = [status(lambda: i.fmu.doStep(0.0, h)), time.perf_counter() - t0, i.last_messages(1)]
            i.free()
        print(json.dumps(got))
    """)
    for label in ("1e5 s step", "tiny internal step"):
        assert out[label][0] == "error" and out[label][1] < 1.0 and "substeps" in out[label][2]
    assert out["normal"][0] == "ok"


def test_finite_but_huge_initial_rates_end_the_run_with_a_message(tmp_path, build):
    s = scenario_file(tmp_path, **{"plant.theta_dot_0": 1e308, "plant.phi_dot_0": 1e308})
    proc = cli("run", s, "--out", tmp_path / "out", "--no-plot", "--build-dir", build)
    no_traceback(proc)
    assert proc.returncode == 1 and "HeliController" in proc.stderr or "controller" in proc.stderr
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["status"] == "fmi_error"


def test_integers_beyond_32_bits_are_refused_before_any_fmu_call(tmp_path, build):
    for value in (4294967297, 2147483648):
        s = scenario_file(tmp_path, **{"plant.noise_seed": value})
        proc = cli("run", s, "--out", tmp_path / "never", "--build-dir", build)
        assert proc.returncode == 2 and "plant.noise_seed: must fit a 32-bit fmi2Integer" in proc.stderr
        assert not (tmp_path / "never").exists()


@pytest.mark.parametrize("edit,expect", [
    (lambda t: t.replace('stop_time = 2.0', 'stop_time = 1' + "0" * 400), "simulation.stop_time: magnitude"),
    (lambda t: t.replace('name = "paper_case2"', 'name = "' + "x" * 300 + '"'), "name: must be a non-empty string"),
    (lambda t: t.replace('name = "paper_case2"', 'name = ".."'), "name: must be a non-empty string"),
    (lambda t: "\ufeff" + t, None),  # a byte-order mark is fine
    (lambda t: t.replace('description = ', 'description = "a\\u0007b" # ') , "description: must not contain control"),
    (lambda t: t.replace('start_time = 0.0', 'start_time = -5.0').replace('settle_time = 1.0\n', ''),
     None),  # a negative start with the default settle time keeps its metrics
], ids=["int beyond float", "300-char name", "dotdot name", "BOM", "control char", "negative start"])
@pytest.mark.slow
def test_scenario_values_that_once_broke(tmp_path, build, edit, expect):
    path = scenario_file(tmp_path)
    text = path.read_text()
    assert edit(text) != text or expect is None
    path.write_text(edit(text), encoding="utf-8")
    proc = cli("run", path, "--out", tmp_path / "out", "--no-plot", "--quiet", "--build-dir", build)
    no_traceback(proc)
    if expect is None:
        assert proc.returncode == 0, proc.stderr
        metrics = json.loads((tmp_path / "out" / "summary.json").read_text())["metrics"]
        assert metrics["pitch"]["rms_error"] is not None
    else:
        assert proc.returncode == 2 and expect in proc.stderr, proc.stderr
        assert not (tmp_path / "out").exists()


# -- paths ------------------------------------------------------------------------------
def test_table_files_are_numeric_csv_and_never_echoed(tmp_path, build):
    secret = tmp_path / "secret.txt"
    secret.write_text("root:SECRET-HASH:19000:0:99999:7:::\n")
    big = tmp_path / "big.csv"
    big.write_text("time,value\n" + "1" * 200_000 + ",0\n")
    for file, expect in ((secret, "must be a .csv file"), (big, "cannot read"),
                         (tmp_path, "must be a .csv file")):
        s = scenario_file(tmp_path, **{"reference.pitch": {"kind": "table", "file": str(file)}})
        proc = cli("run", s, "--out", tmp_path / "never", "--build-dir", build)
        no_traceback(proc)
        assert proc.returncode == 2 and expect in proc.stderr and "SECRET" not in proc.stderr, proc.stderr
    shadow = tmp_path / "shadow.csv"
    shadow.write_text("root:SECRET-HASH:19000\n1,2\n")
    s = scenario_file(tmp_path, **{"reference.pitch": {"kind": "table", "file": str(shadow)}})
    proc = cli("run", s, "--out", tmp_path / "never", "--build-dir", build)
    assert proc.returncode == 2 and "header" in proc.stderr and "SECRET" not in proc.stderr


@pytest.mark.parametrize("args,expect", [
    (lambda t, s: ["run", s, "--out", "/dev/null"], "--out /dev/null: is not a folder"),
    (lambda t, s: ["run", s, "--out", t / "file.txt"], "is not a folder"),
    (lambda t, s: ["run", s, "--out", t / "file.txt" / "sub"], "is not a folder"),
    (lambda t, s: ["run", "/dev/zero"], "not a regular file"),
    (lambda t, s: ["run", t], "is a folder"),
    (lambda t, s: ["export-ssp", s, "--out", t], "is a folder; name a file"),
    (lambda t, s: ["plot", t / "run", "--out", t / "file.txt" / "x.png"], "is not a folder"),
    (lambda t, s: ["build", "--build-dir", t / "file.txt"], "--build-dir"),
    (lambda t, s: ["sweep", t / "sw.toml", "--workers", "-1"], "must be a whole number >= 1"),
    (lambda t, s: ["sweep", t / "sw.toml", "--workers", "0"], "must be a whole number >= 1"),
    (lambda t, s: ["sweep", t / "sw.toml", "--scheduler", "tcp://127.0.0.1:9"], "--scheduler tcp://127.0.0.1:9"),
    (lambda t, s: ["sweep", t / "sw.toml", "--scheduler", "not an address"], "--scheduler not an address"),
    (lambda t, s: ["sweep", t / "dotdot.toml"], "name: must be a non-empty string"),
    (lambda t, s: ["sweep", t / "huge.toml"], "at most 100000 per sweep"),
    (lambda t, s: ["sweep", t / "bound.toml"], "divergence_bound: must be a number"),
], ids=["out /dev/null", "out file", "out under file", "run /dev/zero", "run folder", "ssp out folder",
        "plot out", "build dir", "workers -1", "workers 0", "closed port", "bad address", "sweep ..",
        "huge grid", "bound 1e300"])
@pytest.mark.slow
def test_bad_paths_and_options_are_messages_before_any_run(tmp_path, build, paper_run_folder, args, expect):
    s = scenario_file(tmp_path)
    (tmp_path / "file.txt").write_text("x")
    (tmp_path / "sw.toml").write_text(f'base = "{s.name}"\n')
    (tmp_path / "dotdot.toml").write_text(f'name = ".."\nbase = "{s.name}"\n')
    (tmp_path / "huge.toml").write_text(f'base = "{s.name}"\n[grid]\n"plant.Ma" = {list(range(10000))}\n'
                                        f'"plant.Jp" = {list(range(1, 10001))}\n')
    (tmp_path / "bound.toml").write_text(f'base = "{s.name}"\ndivergence_bound = 1e300\n')
    import shutil
    shutil.copytree(paper_run_folder, tmp_path / "run")
    started = time.monotonic()
    argv = [str(a) for a in args(tmp_path, s)]
    if argv[0] != "plot" and "--build-dir" not in argv:
        argv += ["--build-dir", str(build)]
    proc = cli(*argv)
    no_traceback(proc)
    assert proc.returncode == 2 and expect in proc.stderr, proc.stderr
    assert time.monotonic() - started < 30  # the scheduler probes give up within 10 s
    assert not list(tmp_path.rglob("*.part"))


@pytest.fixture(scope="module")
def paper_run_folder(tmp_path_factory, build):
    out = tmp_path_factory.mktemp("paper") / "run"
    s = scenario_file(tmp_path_factory.mktemp("sc"))
    proc = cli("run", s, "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    return out


def test_an_fmu_with_a_renamed_variable_or_a_hostile_identifier_is_named(tmp_path, fmus, build):
    from heli_cosim.errors import FmuLoadError
    from heli_cosim.fmu import FmuFile
    from heli_cosim.master import Master
    for label, old, new in (("renamed", 'name="theta_dot"', 'name="theta_rate"'),
                            ("identifier", 'modelIdentifier="HeliPlant"', 'modelIdentifier="../var/tmp/X"')):
        bad = with_description(tmp_path / f"{label}.fmu", fmus["HeliPlant"],
                               lambda text, old=old, new=new: text.replace(old, new))
        with pytest.raises(FmuLoadError) as info:
            with FmuFile(bad) as plant, FmuFile(fmus["HeliController"]) as ctrl:
                Master(ctrl, plant)
        assert str(bad) in str(info.value)
        assert ("theta_dot" in str(info.value)) if label == "renamed" else ("not a C identifier" in str(info.value))
    assert not list((tmp_path.parent).glob("var"))


def test_plot_and_compare_on_damaged_or_identical_run_folders(tmp_path, paper_run_folder):
    import shutil
    for label, text in (("list", "[]"), ("no metrics", '{"scenario": "x"}')):
        run = tmp_path / label
        shutil.copytree(paper_run_folder, run)
        (run / "summary.json").write_text(text)
        proc = cli("plot", run)
        no_traceback(proc)
        assert proc.returncode == 2 and "not a heli-cosim run summary" in proc.stderr
    empty = tmp_path / "header only"
    shutil.copytree(paper_run_folder, empty)
    csv = empty / "results.csv"
    csv.write_text(csv.read_text().split("\n", 1)[0] + "\n")
    proc = cli("plot", empty)
    assert proc.returncode == 2 and proc.stderr.strip() == f"error: {csv}: no rows to plot (the run recorded none)"
    assert not (empty / "tracking.png").exists() or (empty / "tracking.png").stat().st_mtime <= csv.stat().st_mtime
    twin = tmp_path / "twin"
    shutil.copytree(paper_run_folder, twin)
    proc = cli("compare", paper_run_folder, twin)
    no_traceback(proc)
    assert proc.returncode == 0 and (paper_run_folder / "compare.png").is_file()


def test_a_name_with_mathtext_characters_is_plotted(tmp_path, build):
    s = scenario_file(tmp_path, **{"name": "a$_$b"})
    proc = cli("run", s, "--out", tmp_path / "out", "--quiet", "--build-dir", build)
    no_traceback(proc)
    assert proc.returncode == 0 and (tmp_path / "out" / "tracking.png").is_file()


def test_a_rerun_without_plot_leaves_no_stale_figure(tmp_path, build):
    s = scenario_file(tmp_path)
    assert cli("run", s, "--out", tmp_path / "out", "--quiet", "--build-dir", build).returncode == 0
    assert (tmp_path / "out" / "tracking.png").is_file()
    assert cli("run", s, "--out", tmp_path / "out", "--quiet", "--no-plot", "--build-dir", build).returncode == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir() if not p.name.startswith(".")) == \
        ["results.csv", "summary.json"]


def test_export_ssp_refuses_control_characters(tmp_path, build):
    s = scenario_file(tmp_path)
    s.write_text(s.read_text().replace('description = ', 'description = "bell\\u0001" # '))
    proc = cli("export-ssp", s, "--out", tmp_path / "x.ssp", "--build-dir", build)
    no_traceback(proc)
    assert proc.returncode == 2 and "description" in proc.stderr and not (tmp_path / "x.ssp").exists()


# -- concurrent writers, signals, full disk ---------------------------------------------------
def long_run(tmp_path, build, out, seconds=4000.0):
    s = scenario_file(tmp_path, name="long", **{"simulation.stop_time": seconds})
    return subprocess.Popen([sys.executable, "-m", "heli_cosim.cli", "run", str(s), "--out", str(out), "--no-plot",
                             "--build-dir", str(build)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


@pytest.mark.slow
def test_a_second_writer_of_a_run_folder_is_refused_at_once(tmp_path, build):
    out = tmp_path / "out"
    first = long_run(tmp_path, build, out)
    try:
        assert wait_for(lambda: (out / ".heli-cosim.lock").exists(), first, timeout=120)
        second = cli("run", scenario_file(tmp_path), "--out", out, "--build-dir", build)
        no_traceback(second)
        assert second.returncode == 2 and f"pid {first.pid}" in second.stderr
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=120)
    assert first.returncode == 143
    summary = json.loads((out / "summary.json").read_text())
    assert summary["source"].endswith("long.toml")  # the first run's set, untouched by the second


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_keep_a_complete_partial_run(tmp_path, build, sig):
    out = tmp_path / "out"
    proc = long_run(tmp_path, build, out)
    assert wait_for(lambda: list(out.glob(".results.csv.*.part")), proc, timeout=120)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, stderr
    assert f"interrupted by {signal.Signals(sig).name}" in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["status"] == "interrupted"
    rows = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1)
    assert len(rows) > 0 and rows.shape[1] == 23 and not list(out.glob("*.part")) and not list(out.glob(".*lock"))


def test_a_signal_during_initialisation_ends_the_run_at_its_start(fmus):
    """A signal that came before the first step (while FMUs load) stops the run
    there, as interrupted; the FMUs never see it."""
    from heli_cosim.fmuset import FmuSet
    from heli_cosim.interrupts import deferred_signals
    from heli_cosim.master import RunStatus
    from heli_cosim.scenario import load_scenario
    with FmuSet(fmus) as s, deferred_signals() as signals:
        signals.signals.append(signal.SIGINT)
        result = s.master().run(load_scenario(SCENARIOS / "paper_case2.toml"))
    assert result.status is RunStatus.INTERRUPTED and result.steps_done == 0 and "SIGINT" in result.error


def test_a_write_failure_is_a_message_and_leaves_the_previous_run(tmp_path, build):
    """A file-size limit makes every write past 6 MB fail, as a full disk does."""
    s = scenario_file(tmp_path)
    out = tmp_path / "out"
    assert cli("run", s, "--out", out, "--quiet", "--build-dir", build).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    long = scenario_file(tmp_path, name="long", **{"simulation.stop_time": 300.0})

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (6_000_000, 6_000_000))
    proc = subprocess.run([sys.executable, "-m", "heli_cosim.cli", "run", str(long), "--out", str(out),
                           "--build-dir", str(build)], cwd=ROOT, capture_output=True, text=True,
                          preexec_fn=limit, timeout=300)
    no_traceback(proc)
    assert proc.returncode == 1 and "File too large" in proc.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # the previous set, whole


# -- generated numeric extremes -------------------------------------------------------------
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

EXTREMES = st.one_of(st.integers(min_value=-10 ** 400, max_value=10 ** 400), st.floats(allow_nan=True),
                     st.sampled_from([0, -0.0, 5e-324, 1.7976931348623157e308, 2 ** 31, -2 ** 31 - 1, 2 ** 63]))
KEYS = st.sampled_from(["simulation.start_time", "simulation.stop_time", "simulation.step_size",
                        "simulation.output_interval", "simulation.settle_time", "simulation.angle_limit",
                        "plant.theta_dot_0", "plant.noise_seed", "plant.encoder_counts_pitch", "plant.max_internal_step",
                        "controller.nn_nodes", "controller.gamma", "reference.pitch.amplitude",
                        "disturbance.pitch.omega"])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(KEYS, EXTREMES), min_size=1, max_size=4))
def test_numeric_extremes_are_accepted_or_refused_with_a_message(controller_file, plant_file, changes):
    """Any number at any numeric key: a valid scenario, or one InputError whose
    lines each name a key; never another exception."""
    from heli_cosim.errors import InputError
    from heli_cosim.scenario import check_overrides, parse_scenario
    data = copy.deepcopy(BASE)
    for key, value in changes:
        section, *rest = key.split(".")
        node = data.setdefault(section, {})
        for part in rest[:-1]:
            node = node.setdefault(part, {})
        node[rest[-1]] = value
    try:
        scenario = parse_scenario(data, where="gen.toml")
        check_overrides(scenario, {"plant": plant_file, "controller": controller_file})
    except InputError as exc:
        assert exc.problems and all(p.startswith("gen.toml: ") or p.startswith("<scenario>: ") for p in exc.problems)
        text = "\n".join(exc.problems)
        # each message names a key: the changed one, or the one it is checked against
        assert any(key in text or f": {key.split('.')[0]}." in text for key, _ in changes), text
