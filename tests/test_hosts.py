"""Hosts and checkers that are not ours: a bare C host that links only libc
and libdl, the win64 binaries under wine through a mingw-built host, Ecos
running the exported SSP, fmu-manipulation-toolbox's checker and the SSP
schema.  (libcosim is in test_ssp.py, the controller's native host in
test_native_host.py.)"""

import os
import shutil
import subprocess
from pathlib import Path

import fmpy
import numpy as np
import pytest

from helpers import (HOST_H, HOST_STEPS, SCENARIOS, WINE, fmutool, host_cases, need, needed_libraries,
                     run_host, with_description)
from heli_cosim.fmu import FmuFile
from heli_cosim.names import FMU_NAMES
from heli_cosim.fmuset import FmuSet
from heli_cosim.scenario import load_scenario, parse_scenario
from heli_cosim.ssp import PARAMETER_SET, export_ssp

HERE = Path(__file__).parent
INCLUDE = Path(fmpy.__file__).parent / "c-code"


CASES = host_cases()
STEPS, H = HOST_STEPS, HOST_H


def host_args(f: FmuFile, name: str):
    params, inputs, outputs = CASES[name]
    real = {k: v for k, v in params.items() if f.variables[k].type == "Real"}
    args = []
    for k, v in real.items():
        args += ["-p", f"{f.variables[k].valueReference}={v!r}"]
    for k, v in inputs.items():
        args += ["-i", f"{f.variables[k].valueReference}={v!r}"]
    for k in outputs:
        args += ["-o", str(f.variables[k].valueReference)]
    return args


def fmpy_reference(f: FmuFile, name: str) -> np.ndarray:
    """The same experiment through fmpy, in this process (Integer parameters
    are left at their defaults: the bare host sets Reals only)."""
    params, inputs, outputs = CASES[name]
    inst = f.instantiate("reference")
    try:
        inst.call("setupExperiment", startTime=0.0)
        inst.set({k: v for k, v in params.items() if f.variables[k].type == "Real"})
        inst.call("enterInitializationMode")
        inst.call("exitInitializationMode")
        rows = []
        for k in range(STEPS):
            if inputs:
                inst.set(inputs)
            inst.call("doStep", currentCommunicationPoint=k * H, communicationStepSize=H)
            rows.append(inst.get_real(outputs))
        return np.array(rows)
    finally:
        inst.free()


@pytest.fixture(scope="module")
def bare_host(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    need(cc is not None, "a C compiler")
    out = tmp_path_factory.mktemp("bare") / "bare_host"
    subprocess.run([cc, "-O2", "-Wall", "-I", str(INCLUDE), str(HERE / "native_host" / "bare_host.c"), "-o", str(out),
                    "-ldl"], check=True)
    return out


@pytest.mark.parametrize("name", ["HeliPlant", "HeliSignals"])
def test_a_c_host_with_only_libc_and_libdl_loads_and_steps_each_c_fmu(bare_host, fmus, name):
    assert not any(lib.startswith("libm.") for lib in needed_libraries(bare_host))
    with FmuFile(fmus[name], name) as f:
        so = Path(f.unzip_dir) / "binaries" / "linux64" / f"{name}.so"
        assert "libm.so.6" in needed_libraries(so)  # the FMU declares what it links
        native = run_host([bare_host, so, f.model_description.guid, STEPS, H, *host_args(f, name)], f.unzip_dir)
        reference = fmpy_reference(f, name)
    assert native.shape == reference.shape == (STEPS, len(CASES[name][2]))
    np.testing.assert_array_equal(native, reference)  # the same binary, the same calls


@pytest.fixture(scope="module")
def windows_host(tmp_path_factory):
    mingw = shutil.which("x86_64-w64-mingw32-gcc")
    need(mingw is not None, "x86_64-w64-mingw32-gcc (Debian gcc-mingw-w64-x86-64)")
    need(WINE.is_file(), "wine64 (Debian wine64)")
    folder = tmp_path_factory.mktemp("win")
    exe = folder / "bare_host.exe"
    subprocess.run([mingw, "-O2", "-Wall", "-I", str(INCLUDE), str(HERE / "native_host" / "bare_host.c"),
                    "-o", str(exe)], check=True)
    env = dict(os.environ, WINEDEBUG="-all", WINEPREFIX=str(folder / "prefix"))
    return exe, env


@pytest.mark.slow
@pytest.mark.parametrize("name", ["HeliPlant", "HeliSignals"])
def test_the_win64_binary_under_wine_matches_linux64(bare_host, windows_host, fmus, name):
    exe, env = windows_host
    with FmuFile(fmus[name], name) as f:
        unzip = Path(f.unzip_dir)
        dll = unzip / "binaries" / "win64" / f"{name}.dll"
        assert dll.is_file(), "heli-cosim build adds win64 when mingw-w64 is installed"
        args = [f.model_description.guid, STEPS, H, *host_args(f, name)]
        linux = run_host([bare_host, unzip / "binaries" / "linux64" / f"{name}.so", *args], unzip)
        windows = run_host([WINE, exe, "binaries/win64/" + dll.name, *args], unzip, env)
    assert windows.shape == linux.shape == (STEPS, len(CASES[name][2]))
    diff = float(np.abs(windows - linux).max())
    print(f"{name}: win64 under wine vs linux64, max |difference| = {diff:.3g}")
    assert diff <= 1e-12


@pytest.mark.slow
def test_ecos_runs_the_export_with_the_scenarios_parameters(fmus, tmp_path, monkeypatch):
    """Ecos applies the one parameter set named at init; the export names every
    component's set the same, so the scenario (mismatched plant, gamma changed,
    references from HeliSignals) runs as our master runs it in Jacobi coupling.
    (Ecos leaves its extracted SSP, ecos_ssp_<uuid>, in $TMPDIR: the test's folder here.)"""
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    pytest.importorskip("ecospy")
    from ecospy import EcosSimulation
    base = load_scenario(SCENARIOS / "plant_mismatch.toml")
    data = dict(base.data, controller={**base.data.get("controller", {}), "gamma": 0.02})
    data["simulation"] = dict(data["simulation"], stop_time=20.0, settle_time=5.0)
    scenario = parse_scenario(data, str(base.source), base.source.parent)
    ssp = export_ssp(scenario, fmus, tmp_path / "x.ssp")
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
    jacobi = dict(data, simulation=dict(data["simulation"], coupling="jacobi", output_interval=scenario.step_size))
    with FmuSet(fmus) as s:
        ours = s.master().run(parse_scenario(jacobi, "jacobi", base.source.parent)).data
    diff = max(np.abs(theirs[:, 0] - ours["theta"]).max(), np.abs(theirs[:, 1] - ours["phi"]).max())
    print(f"Ecos vs our master (Jacobi): max |difference| = {diff:.3g} rad")
    assert np.abs(ours["theta"]).max() > 0.05 and diff < 1e-9


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmu_manipulation_toolbox_finds_no_error(fmus, name):
    need(shutil.which("fmutool") is not None, "fmutool (pip fmu-manipulation-toolbox)")
    proc = fmutool(fmus[name])
    assert proc.returncode == 0 and "ERROR" not in proc.stdout + proc.stderr, proc.stdout + proc.stderr


def test_the_checker_does_catch_a_broken_fmu(fmus, tmp_path):
    """The negative control: a duplicated variable name is an error to fmutool."""
    need(shutil.which("fmutool") is not None, "fmutool (pip fmu-manipulation-toolbox)")
    bad = with_description(tmp_path / "bad.fmu", fmus["HeliPlant"],
                           lambda text: text.replace('name="phi" valueReference', 'name="theta" valueReference'))
    proc = fmutool(bad)
    assert proc.returncode != 0 and "used by several variables" in proc.stdout + proc.stderr


def test_the_exported_ssd_is_valid_against_the_ssp_schema(fmus, tmp_path):
    from fmpy.ssp.ssd import read_ssd
    ssp = export_ssp(load_scenario(SCENARIOS / "paper_case1.toml"), fmus, tmp_path / "case1.ssp")
    ssd = read_ssd(str(ssp), validate=True)
    assert {c.name for c in ssd.system.elements} == {"controller", "plant", "signals"}
