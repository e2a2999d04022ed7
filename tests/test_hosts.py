"""Hosts and checkers that are not ours, on the FMUs of both FMI versions: a
bare C host that links only libc and libdl (tests/native_host/bare_host.c and
bare_host3.c), the Windows binaries under wine through the same hosts built
with mingw-w64, fmu-manipulation-toolbox's checker, the SSP schema and Ecos
running the exported SSP.  Then what only FMI 3.0 has: what fmutool misses
there, how a C host ends after freeing a pythonfmu3 controller, and libcosim
refusing the FMI 3.0 export.  (libcosim on FMI 2.0 is in test_ssp.py, the FMI
2.0 controller's native host in test_native_host.py.)"""

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

from helpers import (HOST_H, HOST_STEPS, SCENARIOS, WINE, assert_host_ended_as_documented, fmutool, host_cases,
                     need, needed_libraries, run_ecos, run_host, with_description)
from heli_cosim.errors import FmuLoadError
from heli_cosim.fmu import FmuFile
from heli_cosim.fmuset import FmuSet
from heli_cosim.names import FMU_NAMES
from heli_cosim.scenario import load_scenario, on_fmi_version, parse_scenario
from heli_cosim.ssp import PARAMETER_SET, export_ssp

HERE = Path(__file__).parent
INCLUDE = Path(fmpy.__file__).parent / "c-code"  # fmpy ships the FMI headers of both versions

CASES = host_cases()
STEPS, H = HOST_STEPS, HOST_H
HOST_SOURCES = {2: "bare_host.c", 3: "bare_host3.c"}  # one bare host per FMI version
WINDOWS = {2: "win64", 3: "x86_64-windows"}  # the binaries folder of 64-bit Windows in each version


def host_args(f: FmuFile, name: str):
    """The bare hosts' command line of an experiment (Real parameters only)."""
    params, inputs, outputs = CASES[name]
    args = []
    for k, v in params.items():
        if f.variables[k].type == "Real":
            args += ["-p", f"{f.variables[k].valueReference}={v!r}"]
    for k, v in inputs.items():
        args += ["-i", f"{f.variables[k].valueReference}={v!r}"]
    for k in outputs:
        args += ["-o", str(f.variables[k].valueReference)]
    return args


def in_process(f: FmuFile, name: str) -> np.ndarray:
    """The bare host's experiment through fmpy in this process (Integer parameters
    are left at their defaults: the bare hosts set Reals only)."""
    params, inputs, outputs = CASES[name]
    inst = f.instantiate("reference")
    try:
        inst.setup_experiment(0.0)
        inst.set({k: v for k, v in params.items() if f.variables[k].type == "Real"})
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()
        rows = []
        for k in range(STEPS):
            if inputs:
                inst.set(inputs)
            inst.do_step(k * H, H)
            rows.append(inst.get_real(outputs))
        return np.array(rows)
    finally:
        inst.free()


def compile_host(source: str, out: Path, cc: str, *extra) -> Path:
    subprocess.run([cc, "-O2", "-Wall", "-I", str(INCLUDE), str(HERE / "native_host" / source), "-o", str(out),
                    *extra], check=True)
    return out


def run_bare_host(host: Path, f: FmuFile, name: str) -> np.ndarray:
    return run_host([host, f.binary, f.model_description.guid, STEPS, H, *host_args(f, name)], f.unzip_dir)


@pytest.fixture(scope="module")
def bare_hosts(tmp_path_factory):
    """The FMI 2.0 and FMI 3.0 bare hosts for this platform, by version."""
    cc = shutil.which("cc") or shutil.which("gcc")
    need(cc is not None, "a C compiler")
    folder = tmp_path_factory.mktemp("bare")
    return {v: compile_host(source, folder / Path(source).stem, cc, "-ldl") for v, source in HOST_SOURCES.items()}


@pytest.mark.parametrize("name", ["HeliPlant", "HeliSignals"])
@pytest.mark.parametrize("version", (2, 3), ids=["fmi2", "fmi3"])
def test_a_c_host_with_only_libc_and_libdl_loads_and_steps_each_c_fmu(bare_hosts, fmus, version_fmus, version, name):
    host = bare_hosts[version]
    assert not any(lib.startswith(("libm.", "libpython")) for lib in needed_libraries(host))
    with FmuFile(version_fmus[name], name, fmi_version=version) as f:
        assert "libm.so.6" in needed_libraries(f.binary)  # the FMU declares what it links
        native = run_bare_host(host, f, name)
        reference = in_process(f, name)
    assert native.shape == reference.shape == (STEPS, len(CASES[name][2]))
    np.testing.assert_array_equal(native, reference)  # the same binary, the same calls
    if version == 3:
        with FmuFile(fmus[name], name) as f2:
            native2 = run_bare_host(bare_hosts[2], f2, name)
        np.testing.assert_array_equal(native, native2)  # the same model code under the other FMI version


@pytest.fixture(scope="module")
def windows_hosts(tmp_path_factory):
    """The bare hosts built with mingw-w64, by version, and wine's environment (one prefix for both)."""
    mingw = shutil.which("x86_64-w64-mingw32-gcc")
    need(mingw is not None, "x86_64-w64-mingw32-gcc (Debian gcc-mingw-w64-x86-64)")
    need(WINE.is_file(), "wine64 (Debian wine64)")
    folder = tmp_path_factory.mktemp("win")
    exes = {v: compile_host(source, folder / f"{Path(source).stem}.exe", mingw) for v, source in HOST_SOURCES.items()}
    env = dict(os.environ, WINEDEBUG="-all", WINEPREFIX=str(folder / "prefix"))
    return exes, env


@pytest.mark.slow
@pytest.mark.parametrize("name", ["HeliPlant", "HeliSignals"])
@pytest.mark.parametrize("version", (2, 3), ids=["fmi2", "fmi3"])
def test_the_windows_binary_under_wine_matches_linux(bare_hosts, windows_hosts, version_fmus, version, name):
    exes, env = windows_hosts
    windows = WINDOWS[version]
    with FmuFile(version_fmus[name], name, fmi_version=version) as f:
        unzip = Path(f.unzip_dir)
        dll = unzip / "binaries" / windows / f"{name}.dll"
        assert dll.is_file(), f"heli-cosim build adds {windows} when mingw-w64 is installed"
        args = [f.model_description.guid, STEPS, H, *host_args(f, name)]
        on_linux = run_host([bare_hosts[version], f.binary, *args], unzip)
        on_windows = run_host([WINE, exes[version], f"binaries/{windows}/{dll.name}", *args], unzip, env)
        linux = f.platform
    assert on_windows.shape == on_linux.shape == (STEPS, len(CASES[name][2]))
    diff = float(np.abs(on_windows - on_linux).max())
    print(f"{name} FMI {version}.0: {windows} under wine vs {linux}, max |difference| = {diff:.3g}")
    assert diff <= 1e-12


# -- fmu-manipulation-toolbox's checker ----------------------------------------------------------------
@pytest.mark.parametrize("name", FMU_NAMES)
@pytest.mark.parametrize("version", (2, 3), ids=["fmi2", "fmi3"])
def test_fmu_manipulation_toolbox_finds_no_error(version_fmus, version, name):
    """fmutool -check: the modelDescription against the version's XSD, and
    its semantic rules (FMI 2.0.5 section 2.2.7-2.2.8, FMI 3.0.2 section 2.4:
    unique names and value references, causality / variability / initial /
    start, ModelStructure references, every output listed)."""
    need(shutil.which("fmutool") is not None, "fmutool (pip fmu-manipulation-toolbox)")
    proc = fmutool(version_fmus[name])
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "ERROR" not in text, text
    assert f"compliant with FMI-{version}.0" in text and f"No semantic error against the FMI-{version} standard" in text


# The negative control's defect in each version's plant, and what fmutool says of it.
BROKEN = {2: ('name="phi" valueReference', 'name="theta" valueReference', "used by several variables"),
          3: ('name="Vy" valueReference="1"', 'name="Vy" valueReference="0"',
              "valueReference 0 is used by 'Vp' and 'Vy'")}


@pytest.mark.parametrize("version", (2, 3), ids=["fmi2", "fmi3"])
def test_the_checker_does_catch_a_broken_fmu(version_fmus, tmp_path, version):
    """The negative control: a duplicated variable name (FMI 2.0), two
    variables sharing a value reference (FMI 3.0) are errors to fmutool."""
    need(shutil.which("fmutool") is not None, "fmutool (pip fmu-manipulation-toolbox)")
    old, new, expected = BROKEN[version]
    bad = with_description(tmp_path / "bad.fmu", version_fmus["HeliPlant"], lambda text: text.replace(old, new))
    proc = fmutool(bad)
    assert proc.returncode != 0 and expected in proc.stdout + proc.stderr


# -- the SSP export: the schema, Ecos --------------------------------------------------------------------
def ecos_scenario(version: int):
    """The Ecos experiment (a mismatched plant, gamma changed, references from
    HeliSignals, 20 s) on FMI ``version``, and the folder its paths are relative to."""
    base = load_scenario(SCENARIOS / "plant_mismatch.toml")
    data = dict(base.data, controller={**base.data.get("controller", {}), "gamma": 0.02})
    data["simulation"] = dict(data["simulation"], stop_time=20.0, settle_time=5.0)
    return on_fmi_version(parse_scenario(data, str(base.source), base.source.parent), version), base.source.parent


@pytest.mark.parametrize("version", (2, 3), ids=["fmi2", "fmi3"])
def test_the_exported_ssd_is_valid_against_the_ssp_schema(version_fmus, tmp_path, version):
    from fmpy import read_model_description
    from fmpy.ssp.ssd import read_ssd
    scenario = on_fmi_version(load_scenario(SCENARIOS / "paper_case1.toml"), version)
    ssp = export_ssp(scenario, version_fmus, tmp_path / "case1.ssp")
    ssd = read_ssd(str(ssp), validate=True)
    assert {c.name for c in ssd.system.elements} == {"controller", "plant", "signals"}
    with zipfile.ZipFile(ssp) as z:
        for name in ("HeliController", "HeliPlant", "HeliSignals"):
            (tmp_path / f"{name}.fmu").write_bytes(z.read(f"resources/{name}.fmu"))
            assert read_model_description(str(tmp_path / f"{name}.fmu")).fmiVersion == f"{version}.0"


def test_the_fmi3_export_has_the_fmi2_exports_ssd_and_no_fmi2_fmu(fmus, fmus3, tmp_path):
    """The same SystemStructure.ssd as the FMI 2.0 export (valid against the
    SSP 1.0 schema), around the FMI 3.0 twins under the same names; FMI 2.0
    FMUs in an FMI 3.0 export are refused and nothing is written."""
    from fmpy.ssp.ssd import read_ssd
    scenario, _ = ecos_scenario(3)
    ssp3 = export_ssp(scenario, fmus3, tmp_path / "x3.ssp")
    ssp2 = export_ssp(ecos_scenario(2)[0], fmus, tmp_path / "x2.ssp")
    assert {c.name for c in read_ssd(str(ssp3), validate=True).system.elements} == {"controller", "plant", "signals"}
    with zipfile.ZipFile(ssp3) as z3, zipfile.ZipFile(ssp2) as z2:
        assert z3.read("SystemStructure.ssd") == z2.read("SystemStructure.ssd")
    with pytest.raises(FmuLoadError, match="an FMI 2.0 FMU where an FMI 3.0 FMU is expected"):
        export_ssp(scenario, fmus, tmp_path / "mixed.ssp")
    assert not (tmp_path / "mixed.ssp").exists()


@pytest.fixture(scope="module")
def ecos_runs(tmp_path_factory):
    """``run(version, paths)``: Ecos's plant trajectory (theta, phi at every step) on the
    export of :func:`ecos_scenario`, the controller's gamma and the plant's Ma it read
    back, and what it left in its $TMPDIR; each version run once per module (the FMI 3.0
    test compares with the FMI 2.0 run)."""
    pytest.importorskip("ecospy")
    runs = {}

    def run(version, paths):
        if version in runs:
            return runs[version]
        scenario, _ = ecos_scenario(version)
        folder = tmp_path_factory.mktemp(f"ecos{version}")
        ssp = export_ssp(scenario, paths, folder / "x.ssp")
        scratch = folder / "tmp"
        scratch.mkdir()
        with pytest.MonkeyPatch.context() as env:
            env.setenv("TMPDIR", str(scratch))  # Ecos extracts there and leaves the SSP's folder
            theirs, read_back = run_ecos(ssp, scenario, PARAMETER_SET, ("controller::gamma", "plant::Ma"))
        runs[version] = theirs, read_back, sorted(p.name for p in scratch.iterdir())
        return runs[version]
    return run


@pytest.mark.slow
@pytest.mark.parametrize("version", (2, 3), ids=["fmi2", "fmi3"])
def test_ecos_runs_the_export_with_the_scenarios_parameters(ecos_runs, fmus, version_fmus, version):
    """Ecos 0.7.2 applies the one parameter set named at init; the export names
    every component's set the same, so the scenario (mismatched plant, gamma
    changed, references from HeliSignals) runs as our master runs it in Jacobi
    coupling, on either version.  On the FMI 3.0 twins (it prints 'Function
    "fmi3GetVersion" is not provided by this FMU.' once per FMU, though each
    binary exports it) the plant's trajectory is the FMI 2.0 export's in Ecos,
    bit for bit.  Ecos extracts into $TMPDIR and leaves the SSP's folder
    (ecos_ssp_<uuid>) there, whatever the version."""
    theirs, read_back, left = ecos_runs(version, version_fmus)
    assert read_back == (0.02, 1.29)
    assert left and all(name.startswith("ecos_ssp_") for name in left), left
    if version == 3:
        np.testing.assert_array_equal(theirs, ecos_runs(2, fmus)[0])
    scenario, folder = ecos_scenario(version)
    jacobi = dict(scenario.data, simulation=dict(scenario.data["simulation"], coupling="jacobi",
                                                 output_interval=scenario.step_size))
    with FmuSet(version_fmus, version) as s:
        ours = s.master().run(parse_scenario(jacobi, "jacobi", folder)).data
    diff = max(np.abs(theirs[:, 0] - ours["theta"]).max(), np.abs(theirs[:, 1] - ours["phi"]).max())
    print(f"Ecos vs our master (Jacobi, FMI {version}.0): max |difference| = {diff:.3g} rad")
    assert np.abs(ours["theta"]).max() > 0.05 and diff < 1e-9  # Ecos accumulates its time: 1e-12 here


# -- FMI 3.0 only ------------------------------------------------------------------------------------------
# What fmutool does not check in an FMI 3.0 modelDescription, and fmpy validate does (docs/fmi3.md).
GAPS = {
    "no independent variable": (r'\s*<Float64 name="time"[^>]*?(/>|>.*?</Float64>)',
                                "Exactly one independent variable must be defined"),
    "undefined units": (r"\s*<UnitDefinitions>.*?</UnitDefinitions>", 'The unit "V" of variable "Vp"'),
    "an initial unknown missing": (r"\s*<InitialUnknown [^>]*/>",
                                   "ModelStructure/InitialUnknowns does not contain the expected set"),
}


@pytest.mark.parametrize("gap", list(GAPS))
def test_what_fmutool_misses_in_fmi3_and_fmpy_validate_catches(fmus3, tmp_path, gap):
    """Each defect cut into the FMI 3.0 plant's modelDescription: fmpy validate
    names it, fmutool -check passes it.  When fmutool starts to catch one,
    docs/fmi3.md must say so."""
    import re
    from fmpy.validation import validate_fmu
    need(shutil.which("fmutool") is not None, "fmutool (pip fmu-manipulation-toolbox)")
    pattern, expected = GAPS[gap]

    def cut(text):
        text, n = re.subn(pattern, "", text, count=1, flags=re.S)
        assert n == 1
        return text
    bad = with_description(tmp_path / "bad.fmu", fmus3["HeliPlant"], cut)
    assert any(expected in problem for problem in validate_fmu(str(bad)))
    proc = fmutool(bad)
    assert proc.returncode == 0 and "ERROR" not in proc.stdout + proc.stderr


def host_environment():
    """The README's recipe for a pythonfmu FMU in a C host: preload libpython;
    point the embedded interpreter at this installation and at a numpy it can import."""
    env = dict(os.environ)
    env["LD_PRELOAD"] = str(Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY"))
    env["PYTHONHOME"] = sys.base_prefix
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p and Path(p).is_dir())
    return env


@pytest.mark.parametrize("ending", ["_exit", "return"])
def test_how_a_host_ends_after_freeing_a_pythonfmu3_controller(bare_hosts, fmus3, ending):
    """What docs/fmi3.md states, for pythonfmu3 0.3.4 as for pythonfmu 0.7
    (test_native_host.py): its export library also keeps a static shared_ptr to
    its interpreter state and resets it again in an ELF destructor, so a C
    host that returns from main after freeing the controller may abort
    ("free(): corrupted unsorted chunks": 10 of 10 runs on the development
    machine, none on the CI machine, whose heap differs); one that ends with
    _exit() exits cleanly."""
    with FmuFile(fmus3["HeliController"], "HeliController", fmi_version=3) as f:
        env = host_environment()  # libpython preloaded, numpy importable
        env["HELI_HOST_RESOURCES"] = str(Path(f.unzip_dir) / "resources")
        if ending == "return":
            env["HELI_HOST_RETURN"] = "1"
        x = dict(zip(["theta", "phi", "theta_dot", "phi_dot", "theta_ref", "phi_ref"],
                     [0.1, 0.2, 0.3, -0.1, 0.15, 0.25]))
        args = [a for k, v in x.items() for a in ("-i", f"{f.variables[k].valueReference}={v!r}")]
        args += ["-o", str(f.variables["Vp"].valueReference), "-o", str(f.variables["nn_pitch"].valueReference)]
        proc = subprocess.run([str(bare_hosts[3]), str(f.binary), f.model_description.guid, "500", "0.001", *args],
                              env=env, capture_output=True, text=True, timeout=120)
    rows = np.loadtxt(proc.stdout.splitlines(), ndmin=2)
    assert rows.shape == (500, 2) and np.abs(rows[:, 1]).max() > 0  # every step ran, the NN acted
    assert_host_ended_as_documented(proc, ending)


def test_libcosim_refuses_the_fmi3_export(fmus3, tmp_path):
    """libcosim (libcosimpy 0.0.6) loads FMI 1.0 and 2.0 FMUs only; the FMI
    3.0 export stops at loading its first FMU.  When this starts to pass
    through, libcosim reads FMI 3.0 and docs/fmi3.md must say so."""
    pytest.importorskip("libcosimpy")
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)
    ssp = export_ssp(ecos_scenario(3)[0], fmus3, tmp_path / "x3.ssp")
    with pytest.raises(AssertionError, match="Unable to create execution"):
        CosimExecution.from_ssp_file(str(ssp))
    message = get_last_error_message()
    assert "Unsupported feature: Unsupported FMI version for FMU" in message and message.endswith(".fmu'")
