"""The C twins where a Python FMU cannot go: a closed-loop C host
(tests/native_host/twin_host.c) with the C plant, the real-time properties
of the controller's doStep, the source FMU compiled from the archive alone
without Python, an ARM64 build run under qemu-user, and the win64 binaries
under Wine with no Python present.

The reference everywhere is our fmpy master (or the x86_64 host) on the same
FMUs: the paper's references and disturbance, Gauss-Seidel, 1 kHz.
"""

import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

from helpers import SCENARIOS, WINE, need, needed_libraries, run_ecos
from heli_cosim.fmu import FmuFile
from heli_cosim.fmuset import FmuSet
from heli_cosim.names import C_TWINS, CONTROLLER_INPUTS, FMU_NAMES
from heli_cosim.scenario import derive, load_scenario

HERE = Path(__file__).parent
INCLUDE = Path(fmpy.__file__).parent / "c-code"
TWINS = tuple(C_TWINS.values())
RECORDED = ("Vp", "Vy", "xi_hat_pitch", "nn_pitch")
AARCH64_CC = "aarch64-linux-gnu-gcc"
QEMU = "qemu-aarch64"
AARCH64_ROOT = "/usr/aarch64-linux-gnu"  # Debian's libc6-dev-arm64-cross


@pytest.fixture(scope="module")
def files(fmus):
    opened = {name: FmuFile(fmus[name], name) for name in (*TWINS, "HeliPlant")}
    yield opened
    for f in opened.values():
        f.close()


def _host(cc: str, out: Path, *extra) -> Path:
    subprocess.run([cc, "-std=c99", "-D_GNU_SOURCE", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(INCLUDE),
                    str(HERE / "native_host" / "twin_host.c"), "-o", str(out), *extra], check=True)
    return out


@pytest.fixture(scope="module")
def twin_host(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    need(cc is not None, "a C compiler")
    return _host(cc, tmp_path_factory.mktemp("twin_host") / "twin_host", "-ldl", "-lm", "-lpthread")


def _vrs(f: FmuFile, names) -> str:
    return ",".join(str(f.variables[n].valueReference) for n in names)


def host_args(ctrl: FmuFile, plant: FmuFile, ctrl_lib, plant_lib, steps: int, *options):
    return [str(ctrl_lib), ctrl.model_description.guid, str(plant_lib), plant.model_description.guid, str(steps),
            "0.001", "-ci", _vrs(ctrl, CONTROLLER_INPUTS), "-co", _vrs(ctrl, RECORDED),
            "-pi", _vrs(plant, ["Vp", "Vy", "d_pitch", "d_yaw"]), "-po", _vrs(plant, ["theta", "phi", "theta_dot",
                                                                                      "phi_dot"]), *options]


def run(cmd, env=None, cwd=None):
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=env, cwd=cwd, timeout=900)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])  # 0: a return from main, instances freed
    return proc


def table(proc) -> np.ndarray:
    rows = [line.split() for line in proc.stdout.splitlines() if line.startswith(("0x", "-0x"))]
    return np.array([[float.fromhex(x) for x in row] for row in rows])


def stats(proc) -> dict:
    line = next(line for line in proc.stdout.splitlines() if line.startswith("steps "))
    words = line.split()
    return {k: float(v) for k, v in zip(words[::2], words[1::2])}


# -- the loop closed in C, against the fmpy master -------------------------------------

@pytest.mark.parametrize("name", TWINS)
def test_a_c_host_closes_the_loop_as_the_fmpy_master_does(twin_host, files, fmus, name):
    ctrl, plant = files[name], files["HeliPlant"]
    native = table(run([twin_host, *host_args(ctrl, plant, ctrl.binary, plant.binary, 10000)]))
    scenario = derive(load_scenario(SCENARIOS / "paper_references.toml"), controller_fmu=name,
                      simulation={"stop_time": 10.0, "settle_time": 5.0})
    with FmuSet({n: fmus[n] for n in FMU_NAMES}) as fmu_set:
        data = fmu_set.master(name).run(scenario).data
    reference = np.column_stack([data[c] for c in ("time", *RECORDED, "theta", "phi", "theta_dot", "phi_dot")])
    assert native.shape == reference.shape == (1000, 9)
    diff = float(np.abs(native - reference).max())
    print(f"{name}: C host against the fmpy master over 10 s, max |difference| = {diff:.3g}")
    assert diff <= 1e-12


# -- real-time properties -------------------------------------------------------------------

@pytest.mark.parametrize("name", TWINS)
def test_the_controllers_do_step_allocates_nothing(twin_host, files, name):
    ctrl, plant = files[name], files["HeliPlant"]
    figures = stats(run([twin_host, *host_args(ctrl, plant, ctrl.binary, plant.binary, 20000, "-stats")]))
    assert figures["instantiate_allocs"] > 0  # the interposed allocator sees the FMU's own calls ...
    assert figures["allocs"] == 0  # ... and none in 20 000 doStep calls


@pytest.mark.parametrize("name", TWINS)
def test_the_stepping_loop_makes_no_system_call(twin_host, files, tmp_path, name):
    strace = shutil.which("strace")
    need(strace is not None, "strace (Debian strace)")
    ctrl, plant = files[name], files["HeliPlant"]
    log = tmp_path / "trace"
    run([strace, "-f", "-qq", "-o", log, twin_host, *host_args(ctrl, plant, ctrl.binary, plant.binary, 5000)])
    calls = [line.split(None, 1)[1] for line in log.read_text().splitlines() if line.split(None, 1)[1:]]
    marks = [i for i, call in enumerate(calls) if call.startswith("getppid(")]
    assert len(marks) == 2, calls[-20:]  # the host brackets its stepping loop
    assert calls[marks[0] + 1:marks[1]] == []  # 5000 controller and plant steps: not one system call


@pytest.mark.parametrize("name", TWINS)
def test_many_instances_stepped_from_several_threads_equal_a_lone_one(twin_host, files, name):
    ctrl, plant = files[name], files["HeliPlant"]
    args = host_args(ctrl, plant, ctrl.binary, plant.binary, 5000)
    lone = table(run([twin_host, *args]))
    proc = run([twin_host, *args, "-threads", "8"])
    assert proc.stdout.count(" equal\n") == 7 and "differs" not in proc.stdout  # each pair against the first
    np.testing.assert_array_equal(table(proc), lone)


@pytest.mark.parametrize("name", TWINS)
def test_the_binaries_need_only_libm_and_the_c_runtime(files, name):
    assert set(needed_libraries(files[name].binary)) <= {"libm.so.6", "libc.so.6"}
    objdump = shutil.which("x86_64-w64-mingw32-objdump")
    need(objdump is not None, "x86_64-w64-mingw32-objdump (Debian binutils-mingw-w64-x86-64)")
    dll = Path(files[name].unzip_dir) / "binaries" / "win64" / f"{name}.dll"
    out = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True, check=True).stdout
    imports = {line.split(":", 1)[1].strip().lower() for line in out.splitlines() if "DLL Name:" in line}
    assert imports and imports <= {"kernel32.dll", "msvcrt.dll"}, imports  # no python3.dll


# -- the source FMU, compiled from the archive alone ------------------------------------------

def _compile_sources(fmu: Path, folder: Path, cc: str, env=None, extra=()) -> Path:
    """What docs/c-twins.md tells a user: unzip, then compile the listed sources with a C99 compiler and libm."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    md = fmpy.read_model_description(str(fmu))
    sources = [folder / "sources" / s for fs in md.buildConfigurations[0].sourceFileSets for s in fs.sourceFiles]
    out = folder / f"{md.coSimulation.modelIdentifier}.so"
    subprocess.run([cc, "-std=c99", "-O2", "-shared", "-fPIC", "-I", str(folder / "sources"), *map(str, sources),
                    "-o", str(out), "-lm", *extra], check=True, env=env, capture_output=True)
    return out


def _tools_without_python(folder: Path) -> Path:
    """A PATH holding the C toolchain and nothing else: no python anywhere on it."""
    bin_dir = folder / "bin"
    bin_dir.mkdir()
    for tool in ("cc", "gcc", "as", "ld"):
        found = shutil.which(tool)
        if found:
            (bin_dir / tool).symlink_to(os.path.realpath(found))
    assert shutil.which("python3", path=str(bin_dir)) is None and shutil.which("python", path=str(bin_dir)) is None
    return bin_dir


@pytest.mark.slow
@pytest.mark.parametrize("name", TWINS)
def test_a_user_with_only_a_c_compiler_builds_and_runs_the_source_fmu(twin_host, files, fmus, tmp_path, name):
    bin_dir = _tools_without_python(tmp_path)
    env = {"PATH": str(bin_dir), "HOME": str(tmp_path)}  # env -i: no PYTHON* variable, no python on PATH
    ctrl_so = _compile_sources(fmus[name], tmp_path / name, "cc", env)
    plant_so = _compile_sources(fmus["HeliPlant"], tmp_path / "plant", "cc", env)
    host = tmp_path / "host"
    subprocess.run(["cc", "-std=c99", "-D_GNU_SOURCE", "-O2", "-I", str(tmp_path / name / "sources"),
                    str(HERE / "native_host" / "twin_host.c"), "-o", str(host), "-ldl", "-lm", "-lpthread"],
                   check=True, env=env)
    ctrl, plant = files[name], files["HeliPlant"]
    ours = table(run([host, *host_args(ctrl, plant, ctrl_so, plant_so, 3000)], env=env))
    built = table(run([twin_host, *host_args(ctrl, plant, ctrl.binary, plant.binary, 3000)]))
    np.testing.assert_array_equal(ours, built)  # the build's own flags and C99's: the same bits


# -- ARM64 under qemu-user -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def aarch64(tmp_path_factory):
    cc, qemu = shutil.which(AARCH64_CC), shutil.which(QEMU)
    need(cc is not None and Path(AARCH64_ROOT).is_dir(),
         f"{AARCH64_CC} and {AARCH64_ROOT} (Debian gcc-aarch64-linux-gnu, libc6-dev-arm64-cross)")
    need(qemu is not None, f"{QEMU} (Debian qemu-user)")
    folder = tmp_path_factory.mktemp("aarch64")
    return cc, qemu, _host(cc, folder / "twin_host", "-ldl", "-lm", "-lpthread"), folder


@pytest.mark.slow
@pytest.mark.parametrize("name", TWINS)
def test_the_source_fmu_cross_compiled_for_arm64_runs_alike_under_qemu(aarch64, twin_host, files, fmus, name):
    cc, qemu, host, folder = aarch64
    ctrl_so = _compile_sources(fmus[name], folder / name, cc)
    plant_so = _compile_sources(fmus["HeliPlant"], folder / f"plant_{name}", cc)
    machine = subprocess.run(["readelf", "-h", str(ctrl_so)], capture_output=True, text=True, check=True).stdout
    assert "AArch64" in machine
    ctrl, plant = files[name], files["HeliPlant"]
    arm = table(run([qemu, "-L", AARCH64_ROOT, host, *host_args(ctrl, plant, ctrl_so, plant_so, 10000)]))
    x86 = table(run([twin_host, *host_args(ctrl, plant, ctrl.binary, plant.binary, 10000)]))
    assert arm.shape == x86.shape == (1000, 9)
    diff = float(np.abs(arm - x86).max())
    print(f"{name}: aarch64 under qemu against x86_64 over 10 s, max |difference| = {diff:.3g}")
    assert diff <= 1e-12


# -- win64 under Wine, no Python ----------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name", TWINS)
def test_the_win64_binaries_run_under_wine_with_no_python(twin_host, files, tmp_path, name):
    mingw = shutil.which("x86_64-w64-mingw32-gcc")
    need(mingw is not None, "x86_64-w64-mingw32-gcc (Debian gcc-mingw-w64-x86-64)")
    need(WINE.is_file(), "wine64 (Debian wine64)")
    exe = _host(mingw, tmp_path / "twin_host.exe")
    ctrl, plant = files[name], files["HeliPlant"]
    dlls = [Path(f.unzip_dir) / "binaries" / "win64" / f"{f.model_identifier}.dll" for f in (ctrl, plant)]
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "WINEDEBUG": "-all", "WINEPREFIX": str(tmp_path / "wine")}
    windows = table(run([WINE, exe, *host_args(ctrl, plant, dlls[0], dlls[1], 5000)], env=env))
    linux = table(run([twin_host, *host_args(ctrl, plant, ctrl.binary, plant.binary, 5000)]))
    assert windows.shape == linux.shape == (500, 9)
    diff = float(np.abs(windows - linux).max())
    print(f"{name}: win64 under wine against linux64 over 5 s, max |difference| = {diff:.3g}")
    assert diff <= 1e-9  # the Windows C runtime's sin and cos may round otherwise than glibc's


# -- third-party masters through the SSP export --------------------------------------------------

def _jacobi_reference(paths, scenario, version):
    data = dict(scenario.data, simulation=dict(scenario.data["simulation"], coupling="jacobi",
                                               output_interval=scenario.step_size))
    with FmuSet(paths, version) as s:
        return s.master(scenario.controller_fmu).run(
            derive(scenario, simulation=data["simulation"])).data


@pytest.mark.slow
@pytest.mark.parametrize("name", TWINS)
def test_libcosim_runs_an_export_with_a_c_twin_as_the_controller(fmus, tmp_path, name):
    pytest.importorskip("libcosimpy")
    from test_ssp import run_libcosim
    from heli_cosim.ssp import export_ssp
    scenario = derive(load_scenario(SCENARIOS / "paper_references.toml"), controller_fmu=name,
                      simulation={"stop_time": 15.0, "settle_time": 5.0})
    paths = {n: fmus[n] for n in FMU_NAMES}
    ssp = export_ssp(scenario, paths, tmp_path / "x.ssp")
    with zipfile.ZipFile(ssp) as z:
        assert f"resources/{name}.fmu" in z.namelist()  # the package records which twin runs
    theirs = run_libcosim(ssp, 15.0)
    ours = _jacobi_reference(paths, scenario, 2)
    n = len(ours)
    diff = max(float(np.abs(theirs[c][:n] - ours[c]).max()) for c in ("theta", "phi"))
    print(f"libcosim with {name} against our master (Jacobi): max |difference| = {diff:.3g} rad")
    assert np.abs(ours["theta"]).max() > 0.05 and diff <= 1e-11


@pytest.mark.slow
def test_ecos_runs_the_fmi3_export_with_the_c_twin(fmus3, tmp_path, monkeypatch):
    pytest.importorskip("ecospy")
    from heli_cosim.ssp import PARAMETER_SET, export_ssp
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # Ecos leaves its extracted SSP there
    scenario = derive(load_scenario(SCENARIOS / "plant_mismatch.toml"), controller_fmu="HeliControllerC",
                      simulation={"stop_time": 10.0, "settle_time": 5.0, "fmi_version": 3})
    paths = {n: fmus3[n] for n in FMU_NAMES}
    theirs, _ = run_ecos(export_ssp(scenario, paths, tmp_path / "x3.ssp"), scenario, PARAMETER_SET)
    ours = _jacobi_reference(paths, scenario, 3)
    diff = max(np.abs(theirs[:, 0] - ours["theta"]).max(), np.abs(theirs[:, 1] - ours["phi"]).max())
    print(f"Ecos (FMI 3.0, HeliControllerC) against our master (Jacobi): max |difference| = {diff:.3g} rad")
    assert np.abs(ours["theta"]).max() > 0.05 and diff < 1e-9


# -- the bare one-FMU hosts of both FMI versions --------------------------------------------------

HELD_INPUTS = {"theta": 0.05, "phi": -0.1, "theta_dot": 0.02, "phi_dot": 0.01, "theta_ref": 0.1, "phi_ref": 0.2}


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("name", TWINS)
def test_a_bare_host_of_either_fmi_version_steps_the_c_twin_as_fmpy_does(fmus, fmus3, tmp_path, name, version):
    cc = shutil.which("cc") or shutil.which("gcc")
    need(cc is not None, "a C compiler")
    source = {2: "bare_host.c", 3: "bare_host3.c"}[version]
    host = tmp_path / "bare"
    subprocess.run([cc, "-O2", "-Wall", "-I", str(INCLUDE), str(HERE / "native_host" / source), "-o", str(host),
                    "-ldl"], check=True)
    outputs = ["Vp", "Vy", "u_pitch", "xi_hat_pitch", "nn_yaw", "e_yaw"]
    with FmuFile((fmus if version == 2 else fmus3)[name], name, fmi_version=version) as f:
        args = [host, f.binary, f.model_description.guid, 2000, 0.001]
        args += [a for n, v in HELD_INPUTS.items() for a in ("-i", f"{f.variables[n].valueReference}={v!r}")]
        args += [a for n in outputs for a in ("-o", str(f.variables[n].valueReference))]
        proc = run(args, env=dict(os.environ, HELI_HOST_RETURN="1"), cwd=f.unzip_dir)  # returns from main
        native = np.loadtxt(proc.stdout.splitlines(), ndmin=2)
        inst = f.instantiate("reference")
        try:
            inst.setup_experiment(0.0)
            inst.enter_initialization_mode()
            inst.exit_initialization_mode()
            rows = []
            for k in range(2000):
                inst.set(HELD_INPUTS)
                inst.do_step(k * 0.001, 0.001)
                rows.append(inst.get_real(outputs))
        finally:
            inst.free()
    np.testing.assert_array_equal(native, np.array(rows))  # the same binary, the same calls: the same bits
