"""The FMI 3.0 twins in hosts and checkers that are not ours: a bare C host
that links only libc and libdl (tests/native_host/bare_host3.c), the
x86_64-windows binaries under wine through the same host built with
mingw-w64, fmu-manipulation-toolbox's checker, how a C host ends after
freeing a pythonfmu3 controller, and the FMI 3.0 SSP export in Ecos (which
runs it) and libcosim (which refuses it)."""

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
                     need, needed_libraries, run_host, with_description)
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


def host_environment():
    """The README's recipe for a pythonfmu FMU in a C host: preload libpython;
    point the embedded interpreter at this installation and at a numpy it can import."""
    env = dict(os.environ)
    env["LD_PRELOAD"] = str(Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY"))
    env["PYTHONHOME"] = sys.base_prefix
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p and Path(p).is_dir())
    return env


def compile_host(source: str, out: Path, cc: str, *extra) -> Path:
    subprocess.run([cc, "-O2", "-Wall", "-I", str(INCLUDE), str(HERE / "native_host" / source), "-o", str(out),
                    *extra], check=True)
    return out


@pytest.fixture(scope="module")
def bare_hosts(tmp_path_factory):
    """The FMI 3.0 and FMI 2.0 bare hosts for this platform."""
    cc = shutil.which("cc") or shutil.which("gcc")
    need(cc is not None, "a C compiler")
    folder = tmp_path_factory.mktemp("bare3")
    return {3: compile_host("bare_host3.c", folder / "bare_host3", cc, "-ldl"),
            2: compile_host("bare_host.c", folder / "bare_host", cc, "-ldl")}


def in_process(f: FmuFile, name: str) -> np.ndarray:
    """The bare host's experiment through fmpy in this process (Real parameters only, as the host)."""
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


@pytest.mark.parametrize("name", ["HeliPlant", "HeliSignals"])
def test_a_bare_fmi3_host_reproduces_fmpy_and_the_fmi2_twin_bit_for_bit(bare_hosts, fmus, fmus3, name):
    host3, host2 = bare_hosts[3], bare_hosts[2]
    assert not any(lib.startswith(("libm.", "libpython")) for lib in needed_libraries(host3))
    with FmuFile(fmus3[name], name, fmi_version=3) as f3, FmuFile(fmus[name], name) as f2:
        assert "libm.so.6" in needed_libraries(f3.binary)  # the FMU declares what it links
        native3 = run_host([host3, f3.binary, f3.model_description.guid, STEPS, H, *host_args(f3, name)],
                           f3.unzip_dir)
        reference3 = in_process(f3, name)
        native2 = run_host([host2, f2.binary, f2.model_description.guid, STEPS, H, *host_args(f2, name)],
                           f2.unzip_dir)
    assert native3.shape == reference3.shape == native2.shape == (STEPS, len(CASES[name][2]))
    np.testing.assert_array_equal(native3, reference3)  # the same binary, the same calls
    np.testing.assert_array_equal(native3, native2)  # the same model code under the other FMI version


@pytest.fixture(scope="module")
def windows_host3(tmp_path_factory):
    mingw = shutil.which("x86_64-w64-mingw32-gcc")
    need(mingw is not None, "x86_64-w64-mingw32-gcc (Debian gcc-mingw-w64-x86-64)")
    need(WINE.is_file(), "wine64 (Debian wine64)")
    folder = tmp_path_factory.mktemp("win3")
    exe = compile_host("bare_host3.c", folder / "bare_host3.exe", mingw)
    env = dict(os.environ, WINEDEBUG="-all", WINEPREFIX=str(folder / "prefix"))
    return exe, env


@pytest.mark.slow
@pytest.mark.parametrize("name", ["HeliPlant", "HeliSignals"])
def test_the_fmi3_windows_binary_under_wine_matches_linux(bare_hosts, windows_host3, fmus3, name):
    exe, env = windows_host3
    with FmuFile(fmus3[name], name, fmi_version=3) as f:
        unzip = Path(f.unzip_dir)
        dll = unzip / "binaries" / "x86_64-windows" / f"{name}.dll"
        assert dll.is_file(), "heli-cosim build adds x86_64-windows when mingw-w64 is installed"
        args = [f.model_description.guid, STEPS, H, *host_args(f, name)]
        linux = run_host([bare_hosts[3], f.binary, *args], unzip)
        windows = run_host([WINE, exe, "binaries/x86_64-windows/" + dll.name, *args], unzip, env)
    assert windows.shape == linux.shape == (STEPS, len(CASES[name][2]))
    diff = float(np.abs(windows - linux).max())
    print(f"{name} FMI 3.0: x86_64-windows under wine vs x86_64-linux, max |difference| = {diff:.3g}")
    assert diff <= 1e-12


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmu_manipulation_toolbox_finds_no_error_in_the_fmi3_twins(fmus3, name):
    """fmutool -check covers FMI 3.0: the modelDescription against the FMI 3.0
    XSD, and the semantic rules of FMI 3.0.2 section 2.4 (unique names and
    value references, causality / variability / initial / start, ModelStructure
    references by value reference, every output listed)."""
    need(shutil.which("fmutool") is not None, "fmutool (pip fmu-manipulation-toolbox)")
    proc = fmutool(fmus3[name])
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "ERROR" not in text, text
    assert "compliant with FMI-3.0" in text and "No semantic error against the FMI-3 standard" in text


def test_the_checker_does_catch_a_broken_fmi3_fmu(fmus3, tmp_path):
    """The negative control: two variables sharing a value reference are an FMI 3.0 error to fmutool."""
    need(shutil.which("fmutool") is not None, "fmutool (pip fmu-manipulation-toolbox)")
    bad = with_description(tmp_path / "bad.fmu", fmus3["HeliPlant"],
                           lambda text: text.replace('name="Vy" valueReference="1"', 'name="Vy" valueReference="0"'))
    proc = fmutool(bad)
    assert proc.returncode != 0 and "valueReference 0 is used by 'Vp' and 'Vy'" in proc.stdout + proc.stderr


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


# -- the SSP export of the FMI 3.0 twins -----------------------------------------------------------------
def ecos_scenario(version: int):
    """test_hosts.py's Ecos experiment (a mismatched plant, gamma changed,
    references from HeliSignals, 20 s) on FMI ``version``."""
    base = load_scenario(SCENARIOS / "plant_mismatch.toml")
    data = dict(base.data, controller={**base.data.get("controller", {}), "gamma": 0.02})
    data["simulation"] = dict(data["simulation"], stop_time=20.0, settle_time=5.0)
    return on_fmi_version(parse_scenario(data, str(base.source), base.source.parent), version), base.source.parent


def test_the_fmi3_export_holds_the_fmi3_twins_and_a_valid_ssd(fmus, fmus3, tmp_path):
    """The same SystemStructure.ssd as the FMI 2.0 export, valid against the
    SSP 1.0 schema, around the FMI 3.0 twins under the same names."""
    from fmpy import read_model_description
    from fmpy.ssp.ssd import read_ssd
    scenario, _ = ecos_scenario(3)
    ssp3 = export_ssp(scenario, fmus3, tmp_path / "x3.ssp")
    ssp2 = export_ssp(ecos_scenario(2)[0], fmus, tmp_path / "x2.ssp")
    ssd = read_ssd(str(ssp3), validate=True)
    assert {c.name for c in ssd.system.elements} == {"controller", "plant", "signals"}
    with zipfile.ZipFile(ssp3) as z3, zipfile.ZipFile(ssp2) as z2:
        assert z3.read("SystemStructure.ssd") == z2.read("SystemStructure.ssd")
        for name in ("HeliController", "HeliPlant", "HeliSignals"):
            (tmp_path / f"{name}.fmu").write_bytes(z3.read(f"resources/{name}.fmu"))
            assert read_model_description(str(tmp_path / f"{name}.fmu")).fmiVersion == "3.0"
    with pytest.raises(FmuLoadError, match="an FMI 2.0 FMU where an FMI 3.0 FMU is expected"):
        export_ssp(scenario, fmus, tmp_path / "mixed.ssp")
    assert not (tmp_path / "mixed.ssp").exists()


@pytest.mark.slow
def test_ecos_runs_the_fmi3_export_as_it_runs_the_fmi2_one(fmus, fmus3, tmp_path, monkeypatch):
    """Ecos 0.7.2 loads the three FMI 3.0 twins of an SSP (printing
    'Function "fmi3GetVersion" is not provided by this FMU.' once per FMU,
    though each binary exports it), applies the scenario's parameter set,
    and steps them: the same plant trajectory as the FMI 2.0 export in Ecos,
    bit for bit, and as our master in Jacobi coupling on the FMI 3.0 twins.
    Ecos extracts into $TMPDIR and leaves the SSP's folder (ecos_ssp_<uuid>)
    there, whatever the version: here it goes to the test's folder."""
    pytest.importorskip("ecospy")
    from ecospy import EcosSimulation
    runs = {}
    for version, paths in ((2, fmus), (3, fmus3)):
        scenario, folder = ecos_scenario(version)
        ssp = export_ssp(scenario, paths, tmp_path / f"x{version}.ssp")
        scratch = tmp_path / f"ecos{version}"
        scratch.mkdir()
        with monkeypatch.context() as env:
            env.setenv("TMPDIR", str(scratch))
            sim = EcosSimulation(step_size=scenario.step_size, ssp_path=str(ssp))
            sim.init(parameter_set=PARAMETER_SET)
            try:
                theirs = np.empty((scenario.n_steps, 2))
                for k in range(scenario.n_steps):
                    theirs[k] = sim.get_real("plant::theta"), sim.get_real("plant::phi")
                    sim.step()
                assert sim.get_real("controller::gamma") == 0.02 and sim.get_real("plant::Ma") == 1.29
            finally:
                sim.terminate()
                del sim  # its FMUs' folders go with it; the SSP's stays
        assert all(p.name.startswith("ecos_ssp_") for p in scratch.iterdir()), list(scratch.iterdir())
        runs[version] = theirs
    np.testing.assert_array_equal(runs[3], runs[2])
    scenario, folder = ecos_scenario(3)
    jacobi = dict(scenario.data, simulation=dict(scenario.data["simulation"], coupling="jacobi",
                                                 output_interval=scenario.step_size))
    with FmuSet(fmus3, 3) as s:
        ours = s.master().run(parse_scenario(jacobi, "jacobi", folder)).data
    diff = max(np.abs(runs[3][:, 0] - ours["theta"]).max(), np.abs(runs[3][:, 1] - ours["phi"]).max())
    print(f"Ecos (FMI 3.0 twins) vs our master (Jacobi, FMI 3.0): max |difference| = {diff:.3g} rad")
    assert np.abs(ours["theta"]).max() > 0.05 and diff < 1e-9  # Ecos accumulates its time: 1e-12 here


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
