"""A host that is not Python: a small C program, compiled here with the system
compiler, dlopens the three FMU binaries and runs paper case 1 with plain fmi2
calls.  It must reproduce the fmpy master, with the environment the README
documents (libpython preloaded, numpy importable)."""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import fmpy
import numpy as np
import pytest

from heli_cosim.fmu import FmuFile
from heli_cosim.master import CONTROLLER_INPUTS, Master
from heli_cosim.scenario import load_scenario, parse_scenario
from heli_cosim.signal_source import OUTPUTS, parameters_for

from helpers import SCENARIOS, assert_host_ended_as_documented

HERE = Path(__file__).parent


def libpython() -> Path:
    return Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")


def host_environment():
    """The README's recipe: preload libpython; point the embedded interpreter at
    this installation and at a numpy it can import."""
    env = dict(os.environ)
    env["LD_PRELOAD"] = str(libpython())
    env["PYTHONHOME"] = sys.base_prefix
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p and Path(p).is_dir())
    return env


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    out = tmp_path_factory.mktemp("host") / "heli_host"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([shutil.which("cc") or "gcc", "-O2", "-Wall", "-I", str(include), str(HERE / "native_host" / "heli_host.c"),
                    "-o", str(out), "-ldl"], check=True)
    return out


def write_config(path, files, scenario):
    sig, ctrl, plant = files["signals"], files["controller"], files["plant"]
    lines = []
    for f in (sig, ctrl, plant):
        so = Path(f.unzip_dir) / "binaries" / fmpy.platform / (f.model_identifier + fmpy.sharedLibraryExtension)
        lines.append(f"{f.model_identifier} {so} {f.model_description.guid} "
                     f"{(Path(f.unzip_dir) / 'resources').as_uri()}")
    lines.append(f"steps {scenario.n_steps} {scenario.step_size!r} {scenario.start_time!r}")
    lines.append("ctrl_in " + " ".join(map(str, ctrl.vr(CONTROLLER_INPUTS))))
    lines.append("ctrl_out " + " ".join(map(str, ctrl.vr(["Vp", "Vy"]))))
    lines.append("plant_in " + " ".join(map(str, plant.vr(["Vp", "Vy", "d_pitch", "d_yaw"]))))
    lines.append("plant_out " + " ".join(map(str, plant.vr(["theta", "phi", "theta_dot", "phi_dot"]))))
    lines.append("sig_out " + " ".join(map(str, sig.vr(list(OUTPUTS)))))
    for comp, values in (("signals", parameters_for(scenario)), ("controller", scenario.controller),
                         ("plant", scenario.plant)):
        f = files[comp]
        for name, value in values.items():
            var = f.variables[name]
            kind = {"Real": "real", "Integer": "int", "Boolean": "bool"}[var.type]
            lines.append(f"{kind} {comp} {var.valueReference} {float(value)!r}")
    lines.append("end")
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.slow
def test_c_host_reproduces_the_fmpy_master(host, fmus, tmp_path):
    scenario = load_scenario(SCENARIOS / "paper_case1.toml")
    files = {"signals": FmuFile(fmus["HeliSignals"]), "controller": FmuFile(fmus["HeliController"]),
             "plant": FmuFile(fmus["HeliPlant"])}
    try:
        write_config(tmp_path / "host.cfg", files, scenario)
        proc = subprocess.run([str(host), str(tmp_path / "host.cfg"), str(tmp_path / "out.csv")],
                              env=host_environment(), capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-2000:]
        native = np.loadtxt(tmp_path / "out.csv", delimiter=",", skiprows=1)
        data = json.loads(json.dumps(scenario.data))
        data["simulation"]["output_interval"] = 0.001
        with Master(files["controller"], files["plant"]) as m:
            ours = m.run(parse_scenario(data)).data
    finally:
        for f in files.values():
            f.close()
    assert native.shape == (40000, 3)
    np.testing.assert_allclose(native[:, 0], ours["time"], atol=1e-12)
    # The host takes its references from HeliSignals (C libm sin) where the fmpy
    # master uses numpy's sin: ulp-level differences, amplified by case 1's
    # divergence to about 4e-9 rad at |theta| = 32 rad by t = 40 s.
    diff = max(np.abs(native[:, 1] - ours["theta"]).max(), np.abs(native[:, 2] - ours["phi"]).max())
    print(f"native host vs fmpy master: max |difference| = {diff:.2e} rad")
    assert diff < 1e-6
    assert np.abs(native[:10000, 1:] - np.column_stack([ours["theta"], ours["phi"]])[:10000]).max() < 1e-12


def test_without_libpython_the_controller_cannot_load(host, fmus, tmp_path):
    """Documents why the recipe preloads libpython."""
    scenario = parse_scenario({"simulation": {"stop_time": 0.01, "step_size": 0.001, "output_interval": 0.001}})
    files = {"signals": FmuFile(fmus["HeliSignals"]), "controller": FmuFile(fmus["HeliController"]),
             "plant": FmuFile(fmus["HeliPlant"])}
    try:
        write_config(tmp_path / "host.cfg", files, scenario)
        env = host_environment()
        del env["LD_PRELOAD"]
        proc = subprocess.run([str(host), str(tmp_path / "host.cfg"), str(tmp_path / "out.csv")],
                              env=env, capture_output=True, text=True, timeout=120)
    finally:
        for f in files.values():
            f.close()
    assert proc.returncode != 0 and "undefined symbol" in proc.stderr


@pytest.mark.parametrize("ending", ["_exit", "return"])
def test_how_a_host_ends_after_freeing_the_controller(host, fmus, tmp_path, ending):
    """What docs/other-tools.md states: pythonfmu 0.7's export library releases
    its static interpreter state twice at process exit (upstream PythonFMU #228,
    #229), so a host that returns from main after freeing the controller may
    abort (glibc's heap check, depending on the heap); one that ends with
    _exit() exits cleanly.  Either way every step ran."""
    scenario = parse_scenario({"simulation": {"stop_time": 0.5, "step_size": 0.001}})
    files = {"signals": FmuFile(fmus["HeliSignals"]), "controller": FmuFile(fmus["HeliController"]),
             "plant": FmuFile(fmus["HeliPlant"])}
    try:
        write_config(tmp_path / "host.cfg", files, scenario)
        env = host_environment()
        if ending == "return":
            env["HELI_HOST_RETURN"] = "1"
        proc = subprocess.run([str(host), str(tmp_path / "host.cfg"), str(tmp_path / "out.csv")],
                              env=env, capture_output=True, text=True, timeout=120)
    finally:
        for f in files.values():
            f.close()
    assert len(np.loadtxt(tmp_path / "out.csv", delimiter=",", skiprows=1)) == 500  # every step ran
    assert_host_ended_as_documented(proc, ending)
