"""The FMI 3.0 twins of the four FMUs: built beside the FMI 2.0 ones, valid,
declaring the same interface, loaded by heli_cosim.fmu, and computing the
same numbers as their FMI 2.0 twins, step by step, bit for bit.

The FMI 2.0 and FMI 3.0 twins run the same code (the C model and glue core,
the Python laws and life cycle); what differs is the FMI layer, which passes
doubles through unchanged, so every comparison here is exact equality.
(Hostile calls: test_hostile.py; hosts and checkers: test_hosts.py.)"""

import json
import math
import sys
import zipfile
from ctypes import c_double, c_uint
from pathlib import Path

import attrs
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from helpers import SCENARIOS
from heli_cosim.build import FMI_CHOICES, build_all, ensure_built, fmi_versions, version_dir
from heli_cosim.cli_parser import create_parser
from heli_cosim.errors import CosimError, FmuLoadError
from heli_cosim.fmu import Fmi3Instance, FmuFile, FmuInstance
from heli_cosim.names import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, FMU_NAMES, PLANT_INPUTS, PLANT_OUTPUTS
from heli_cosim.scenario import load_scenario
from heli_cosim.signal_source import OUTPUTS as SIGNAL_OUTPUTS, parameters_for
from heli_cosim.signals import stack

from heli_nn_law import AdaptiveNNLaw, LawParameters

H = 1e-3


@pytest.fixture(scope="module")
def files(fmus, fmus3):
    """{(model name, FMI version): FmuFile}, opened once for the module."""
    out = {}
    for name in FMU_NAMES:
        out[name, 2] = FmuFile(fmus[name], name)
        out[name, 3] = FmuFile(fmus3[name], name, fmi_version=3)
    yield out
    for f in out.values():
        f.close()


def started(file, params=None, stop_time=None, name="x"):
    """An instance of either version, initialised with ``params``."""
    inst = file.instantiate(name)
    inst.setup_experiment(0.0, stop_time)
    if params:
        inst.set(params)
    inst.enter_initialization_mode()
    inst.exit_initialization_mode()
    return inst


# fmpy's own FMI calls of each version: (set Reals, get Reals)
FMPY = {2: ("setReal", "getReal"), 3: ("setFloat64", "getFloat64")}


def drive(inst, in_names, out_names, inputs, t0=0.0):
    """Set ``inputs[k]``, step, read the outputs, with fmpy's calls of the instance's version."""
    set_name, get_name = FMPY[inst.fmi_version]
    setter, getter = getattr(inst.fmu, set_name), getattr(inst.fmu, get_name)
    vr_in, vr_out = inst.file.vr(in_names), inst.file.vr(out_names)
    rows = []
    for k, x in enumerate(inputs):
        if len(vr_in):
            setter(vr_in, list(x))
        inst.fmu.doStep(t0 + k * H, H)
        rows.append(getter(vr_out))
    return np.array(rows)


def sample_inputs(n, seed=11):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * H
    return np.column_stack([rng.normal(0, 0.1, n), rng.normal(0, 0.3, n), rng.normal(0, 0.5, n),
                            rng.normal(0, 0.5, n), 0.17 * np.sin(t), 0.44 * np.sin(t),
                            0.17 * np.cos(t), 0.44 * np.cos(t), -0.17 * np.sin(t), -0.44 * np.sin(t)])


# -- the build -----------------------------------------------------------------------------------
def test_the_twins_are_built_beside_the_fmi2_ones_under_the_same_names(fmus, fmus3):
    build = next(iter(fmus.values())).parent
    assert set(fmus3) == set(fmus) == set(FMU_NAMES)
    for name in FMU_NAMES:
        assert fmus[name] == build / f"{name}.fmu" and fmus3[name] == build / "fmi3" / f"{name}.fmu"
        assert read_model_description(str(fmus[name])).fmiVersion == "2.0"
        assert read_model_description(str(fmus3[name])).fmiVersion == "3.0"


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmpy_validate_finds_no_problems_in_the_fmi3_twins(fmus3, name):
    assert validate_fmu(str(fmus3[name])) == []


@pytest.mark.parametrize("name", ["HeliPlant", "HeliSignals"])
def test_a_c_twin_is_a_source_fmu_with_platform_tuple_binaries(fmus3, name):
    md = read_model_description(str(fmus3[name]))
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and not cs.needsExecutionTool  # fmpy spells them so
    assert not cs.hasEventMode and not cs.providesIntermediateUpdate
    with zipfile.ZipFile(fmus3[name]) as zf:
        names = set(zf.namelist())
    files = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert "fmi3_glue.c" in files and "glue_core.c" in files and "fmi2_glue.c" not in files
    assert all(f"sources/{f}" in names for f in files) and "sources/buildDescription.xml" in names
    assert f"binaries/x86_64-linux/{name}.so" in names
    from heli_cosim.build import win64_compiler
    if win64_compiler():
        assert f"binaries/x86_64-windows/{name}.dll" in names
    assert not any(n.startswith(("binaries/linux64", "binaries/win64")) for n in names)


def test_the_fmi3_plant_recompiles_from_the_fmu_alone(fmus3, tmp_path):
    """FMI 3.0 lists a source FMU's files in sources/buildDescription.xml: fmpy's build reads it."""
    from fmpy import extract
    from fmpy.build import build_platform_binary
    extract(str(fmus3["HeliPlant"]), unzipdir=str(tmp_path / "x"))
    binary = tmp_path / "x" / "binaries" / "x86_64-linux" / "HeliPlant.so"
    binary.unlink()
    (tmp_path / "cmake").mkdir()
    build_platform_binary(str(tmp_path / "x"), str(tmp_path / "cmake"))
    assert binary.is_file()


@pytest.mark.parametrize("name", ["HeliController", "HeliLQRI"])
def test_a_python_twin_ships_its_adapter_law_and_pythonfmu3(fmus3, name):
    adapter = {"HeliController": "heli_controller_fmu3", "HeliLQRI": "heli_lqri_fmu3"}[name]
    with zipfile.ZipFile(fmus3[name]) as zf:
        names = set(zf.namelist())
        assert zf.read("resources/slavemodule.txt").decode() == adapter
    assert {f"resources/{adapter}.py", "resources/heli_fmu_common.py", "resources/heli_fmi3_slave.py",
            "resources/requirements.txt", f"binaries/x86_64-linux/{name}.so",
            f"binaries/x86_64-windows/{name}.dll"} <= names
    assert "resources/pythonfmu3/fmi3slave.py" in names
    assert not any(n.startswith("resources/pythonfmu/") or "heli_fmi2_slave" in n for n in names)  # no FMI 2.0 code


def test_build_all_and_ensure_built_by_version(tmp_path, fmus):
    """fmi=3 builds the FMI 3.0 set only; ensure_built keeps returning the FMI 2.0
    set by default and reuses a fresh build of either set."""
    paths3 = build_all(tmp_path, fmi=3)
    assert paths3 == {n: tmp_path / "fmi3" / f"{n}.fmu" for n in FMU_NAMES}
    assert all(p.is_file() for p in paths3.values()) and not list(tmp_path.glob("*.fmu"))
    stamps = {n: p.stat().st_mtime_ns for n, p in paths3.items()}
    assert ensure_built(tmp_path, fmi=3) == paths3
    assert {n: p.stat().st_mtime_ns for n, p in paths3.items()} == stamps  # fresh: not rebuilt
    build2 = next(iter(fmus.values())).parent
    assert ensure_built(build2) == fmus  # the FMI 2.0 paths, as before
    assert version_dir(tmp_path, 2) == tmp_path and version_dir(tmp_path, 3) == tmp_path / "fmi3"
    assert fmi_versions("both") == (2, 3) and fmi_versions(3) == (3,) and fmi_versions("2") == (2,)
    for bad in ("4", "fmi3", ""):
        with pytest.raises(ValueError):
            fmi_versions(bad)
    with pytest.raises(ValueError):
        ensure_built(tmp_path, fmi="both")


def test_the_build_command_takes_fmi_2_3_or_both(capsys):
    parser = create_parser()
    assert parser.parse_args(["build"]).fmi == "both"
    assert [parser.parse_args(["build", "--fmi", v]).fmi for v in FMI_CHOICES] == ["2", "3", "both"]
    with pytest.raises(SystemExit) as info:
        parser.parse_args(["build", "--fmi", "4"])
    assert info.value.code == 2
    assert "--fmi: invalid choice: '4'" in capsys.readouterr().err


# -- the interface ---------------------------------------------------------------------------------
def _declared(md):
    out = {}
    for v in md.modelVariables:
        out[v.name] = dict(vr=v.valueReference, causality=v.causality, variability=v.variability,
                           initial=v.initial, start=v.start, unit=v.unit, min=v.min, max=v.max,
                           description=v.description, type=v.type)
    return out


KIND = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}


@pytest.mark.parametrize("name", FMU_NAMES)
def test_the_twins_declare_the_same_variables_units_ranges_and_defaults(fmus, fmus3, name):
    md2, md3 = read_model_description(str(fmus[name])), read_model_description(str(fmus3[name]))
    v2, v3 = _declared(md2), _declared(md3)
    # FMI 3.0 requires an independent variable: time [s], after the other value references.
    time = v3.pop("time")
    assert time["causality"] == "independent" and time["unit"] == "s" and time["vr"] == len(v2)
    assert list(v3) == list(v2)
    for n, a in v2.items():
        b = dict(v3[n])
        assert KIND[b.pop("type")] == a.pop("type"), n
        start2, start3 = a.pop("start"), b.pop("start")
        assert (start2 is None) == (start3 is None), n
        if start2 is not None:  # the same value, whatever its spelling
            same = (str(start2).lower() == str(start3).lower() if str(start2).lower() in ("true", "false")
                    else float(start2) == float(start3))
            assert same, (n, start2, start3)
        assert a == b, n
    units2 = {u.name: attrs.asdict(u.baseUnit) for u in md2.unitDefinitions}
    units3 = {u.name: attrs.asdict(u.baseUnit) for u in md3.unitDefinitions}
    assert {k: units3[k] for k in units2} == units2 and set(units3) - set(units2) <= {"s"}
    assert md3.description == md2.description
    if name in ("HeliPlant", "HeliSignals"):
        assert md3.guid == md2.guid  # MODEL_GUID is both the guid and the instantiationToken
        assert (md3.defaultExperiment.stopTime, md3.defaultExperiment.stepSize) == \
            (md2.defaultExperiment.stopTime, md2.defaultExperiment.stepSize)


@pytest.mark.parametrize("name", ["HeliPlant", "HeliSignals"])
def test_fmi3_binary_defaults_equal_the_declared_start_values(files, name):
    f = files[name, 3]
    inst = f.instantiate()
    try:
        for typ, getter in (("Real", "getFloat64"), ("Integer", "getInt32")):
            params = [v for v in f.variables.values() if v.causality == "parameter" and v.type == typ]
            values = inst.call(getter, [v.valueReference for v in params])
            assert [float(x) for x in values] == [float(v.start) for v in params]
        assert inst.get_real(["time"]) == [0.0]
    finally:
        inst.free()


def test_the_variable_kinds_read_the_same_for_both_versions(files):
    """heli_cosim's checks dispatch on Variable.type; an FMI 3.0 Float64 is a Real there."""
    for name in FMU_NAMES:
        for var in files[name, 2].variables.values():
            twin = files[name, 3].variables[var.name]
            assert (twin.type, twin.unit, twin.min, twin.max, twin.valueReference) == \
                (var.type, var.unit, var.min, var.max, var.valueReference)
            assert twin.fmi_type == {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}[var.type]


# -- loading -------------------------------------------------------------------------------------------
def test_an_fmu_of_the_other_version_is_a_load_error_naming_file_and_versions(fmus, fmus3):
    with pytest.raises(FmuLoadError) as info:
        FmuFile(fmus3["HeliPlant"], "HeliPlant")  # FMI 2.0 expected by default
    assert str(fmus3["HeliPlant"]) in str(info.value) and "FMI 3.0" in str(info.value) \
        and "FMI 2.0" in str(info.value) and info.value.exit_code == 2
    with pytest.raises(FmuLoadError) as info:
        FmuFile(fmus["HeliController"], "HeliController", fmi_version=3)
    assert str(fmus["HeliController"]) in str(info.value) and "FMI 2.0 FMU where an FMI 3.0" in str(info.value)
    with FmuFile(fmus3["HeliLQRI"], fmi_version=None) as f:  # either version
        assert f.fmi_version == 3 and f.platform == "x86_64-linux" and f.binary.is_file()


def test_instances_have_one_surface_for_both_versions(files):
    for version in (2, 3):
        inst = started(files["HeliPlant", version], {"theta_0": 0.2, "encoder_counts_pitch": 4096}, stop_time=1.0)
        try:
            assert isinstance(inst, Fmi3Instance if version == 3 else FmuInstance) and inst.fmi_version == version
            inst.set({"Vp": 3.0, "Vy": 1.0})
            inst.do_step(0.0, H)
            with pytest.raises(CosimError) as info:  # a failure names the FMU, the function, the message
                inst.do_step(0.5, H)
            text = str(info.value)
            assert text.startswith("x: ") and f"fmi{version}DoStep failed with status 3" in text
            assert "does not match the instance time" in text and info.value.time == 0.5
            state = inst.get_state()
            blob = inst.serialize_state(state)
            inst.do_step(H, H)
            after = inst.get_real(PLANT_OUTPUTS)
            inst.set_state(inst.deserialize_state(blob))
            inst.do_step(H, H)
            assert inst.get_real(PLANT_OUTPUTS) == after
            inst.free_state(state)
            inst.terminate()
            inst.reset()
            inst.setup_experiment(0.0)
            inst.enter_initialization_mode()
            inst.exit_initialization_mode()
        finally:
            inst.free()


@pytest.mark.parametrize("version", [2, 3])
def test_fast_calls_equal_fmpys_calls_and_return_the_fmi_status(files, version):
    """The master's three raw calls per instance, one signature for both
    versions: the same values as fmpy's wrappers, the FMI status returned,
    the FMI functions named for the caller's message."""
    ctrl_f, plant_f = files["HeliController", version], files["HeliPlant", version]
    fast = started(ctrl_f, name="fast"), started(plant_f, name="pfast")
    slow = started(ctrl_f, name="slow"), started(plant_f, name="pslow")
    try:
        c_set, c_step, c_get, c_names = fast[0].fast_calls()
        p_set, p_step, p_get, p_names = fast[1].fast_calls()
        prefix = f"fmi{version}"
        assert c_names == p_names == ((f"{prefix}SetReal", f"{prefix}DoStep", f"{prefix}GetReal") if version == 2
                                      else (f"{prefix}SetFloat64", f"{prefix}DoStep", f"{prefix}GetFloat64"))
        c_in_vr, c_out_vr = (c_uint * 10)(*ctrl_f.vr(CONTROLLER_INPUTS)), (c_uint * 10)(*ctrl_f.vr(CONTROLLER_OUTPUTS))
        p_in_vr, p_out_vr = (c_uint * 4)(*plant_f.vr(PLANT_INPUTS)), (c_uint * 4)(*plant_f.vr(PLANT_OUTPUTS))
        c_in, c_out, p_in, p_out = (c_double * 10)(), (c_double * 10)(), (c_double * 4)(), (c_double * 4)()
        inputs = sample_inputs(50)
        expected_c = drive(slow[0], CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, inputs)
        rows, statuses = [], set()
        for k, x in enumerate(inputs):
            c_in[:] = list(x)
            statuses |= {c_set(c_in_vr, 10, c_in), c_step(k * H, H, 1), c_get(c_out_vr, 10, c_out)}
            rows.append(list(c_out))
            p_in[:] = [c_out[0], c_out[1], 0.1, -0.1]
            statuses |= {p_set(p_in_vr, 4, p_in), p_step(k * H, H, 1)}
        statuses.add(p_get(p_out_vr, 4, p_out))
        assert statuses == {0}
        assert np.array_equal(np.array(rows), expected_c)
        expected_p = drive(slow[1], PLANT_INPUTS, PLANT_OUTPUTS,
                           [[r[0], r[1], 0.1, -0.1] for r in expected_c])
        assert list(p_out) == list(expected_p[-1])
        if version == 3:  # fmi3DoStep's results land in the instance's buffers
            event, terminate, early, last = fast[1].step_results
            assert (event.value, terminate.value, early.value, last.value) == (False, False, False, len(inputs) * H)
        assert p_step(0.7, H, 1) == 3  # off the instance's time: Error
        assert "does not match the instance time" in fast[1].last_messages(1)
        assert c_step(math.nan, H, 1) == 2  # a controller refuses with Discard
        assert p_set((c_uint * 1)(*plant_f.vr(["theta"])), 1, (c_double * 1)(1.0)) == 3  # an output
        assert c_step(len(inputs) * H, H, 1) == 0 and p_step(len(inputs) * H, H, 1) == 0  # still usable
    finally:
        for inst in fast + slow:
            inst.free()


# -- the same numbers, step by step ---------------------------------------------------------------------
PLANT_CASES = {
    "defaults": {},
    "sensors": {"theta_0": 0.3, "phi_dot_0": 0.2, "noise_std": 1e-4, "noise_seed": 7,
                "encoder_counts_pitch": 4096, "encoder_counts_yaw": 8192, "rate_filter_cutoff": 100.0},
    "rig extras": {"thrust_time_constant": 0.05, "pitch_stops": 1, "pitch_min": -0.2, "pitch_max": 0.3,
                   "Ma": 1.2, "max_internal_step": 1e-4},
}


@pytest.mark.parametrize("params", list(PLANT_CASES.values()), ids=list(PLANT_CASES))
def test_the_plant_twins_are_bit_identical(files, params):
    rng = np.random.default_rng(3)
    n = 3000
    inputs = np.column_stack([rng.uniform(-30, 30, n), rng.uniform(-30, 30, n), rng.normal(0, 0.3, n),
                              rng.normal(0, 0.3, n)])
    names = PLANT_OUTPUTS + ("theta_true", "phi_true", "theta_dot_true", "phi_dot_true")
    rows = {}
    for version in (2, 3):
        inst = started(files["HeliPlant", version], params)
        try:
            rows[version] = drive(inst, PLANT_INPUTS, names, inputs)
        finally:
            inst.free()
    assert np.array_equal(rows[2], rows[3])
    assert np.ptp(rows[2][:, 4]) > 0.01  # it moved


def test_the_signal_twins_are_bit_identical(files):
    scenario = load_scenario(SCENARIOS / "paper_case1.toml")
    params = parameters_for(scenario)
    rows = {}
    for version in (2, 3):
        inst = started(files["HeliSignals", version], params)
        try:
            rows[version] = drive(inst, [], list(SIGNAL_OUTPUTS), [[]] * 3000)
        finally:
            inst.free()
    assert np.array_equal(rows[2], rows[3]) and np.ptp(rows[2][:, 0]) > 0.1


@pytest.mark.parametrize("name,params", [
    ("HeliController", {}),
    ("HeliController", {"use_observer": False, "nn_nodes": 7, "nn_seed": 3, "gamma": 0.05}),
    ("HeliLQRI", {}),
    ("HeliLQRI", {"q_angle": 1e5, "S_max": 12.0}),
], ids=["NN defaults", "NN other", "LQRI defaults", "LQRI other"])
def test_the_controller_twins_are_bit_identical(files, name, params):
    inputs = sample_inputs(400)
    rows = {}
    for version in (2, 3):
        inst = started(files[name, version], params)
        try:
            rows[version] = drive(inst, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, inputs)
        finally:
            inst.free()
    assert np.array_equal(rows[2], rows[3])
    if name == "HeliController":  # and both are the law itself
        law = AdaptiveNNLaw(LawParameters(**params))
        assert np.array_equal(rows[3], np.array([law.step(*x, H) for x in inputs]))


class Pair:
    """One controller and one plant of one FMI version on paper case 1, coupled
    Gauss-Seidel as the master couples them, with fmpy's calls directly."""

    def __init__(self, files, version, controller="HeliController", name="a", seconds=4.0):
        sc = load_scenario(SCENARIOS / "paper_case1.toml")
        self.version = version
        params = sc.controller if controller == "HeliController" else {}  # the paper's law, or the baseline's defaults
        self.ctrl = started(files[controller, version], params, stop_time=40.0, name=f"c{name}{version}")
        self.plant = started(files["HeliPlant", version], sc.plant, stop_time=40.0, name=f"p{name}{version}")
        cf, pf = files[controller, version], files["HeliPlant", version]
        self.c_in, self.c_out = cf.vr(CONTROLLER_INPUTS), cf.vr(CONTROLLER_OUTPUTS)
        self.p_in, self.p_out = pf.vr(PLANT_INPUTS), pf.vr(PLANT_OUTPUTS)
        t = np.arange(int(round(seconds / H))) * H
        self.refs = stack([sc.references["pitch"], sc.references["yaw"]], t)[:, [0, 3, 1, 4, 2, 5]]
        self.dist = stack([sc.disturbances["pitch"], sc.disturbances["yaw"]], t)[:, [0, 3]]
        self.n = 0

    def step(self):
        set_name, get_name = FMPY[self.version]
        c, p, n = self.ctrl.fmu, self.plant.fmu, self.n
        x = getattr(p, get_name)(self.p_out)
        getattr(c, set_name)(self.c_in, x + list(self.refs[n]))
        c.doStep(n * H, H)
        out = getattr(c, get_name)(self.c_out)
        getattr(p, set_name)(self.p_in, out[:2] + list(self.dist[n]))
        p.doStep(n * H, H)
        self.n += 1
        return x + out

    def run_to(self, n_end):
        return np.array([self.step() for _ in range(n_end - self.n)])

    def free(self):
        self.ctrl.free()
        self.plant.free()


@pytest.mark.parametrize("controller", ["HeliController", "HeliLQRI"])
def test_closed_loops_of_the_twins_are_bit_identical(files, controller):
    """Paper case 1's references and disturbance for 4 s, both pairs in one
    process, stepped alternately (their Python modules must not collide)."""
    pairs = {v: Pair(files, v, controller) for v in (2, 3)}
    try:
        rows = {2: [], 3: []}
        for _ in range(4000):
            for v in (2, 3):
                rows[v].append(pairs[v].step())
    finally:
        for pair in pairs.values():
            pair.free()
    a, b = np.array(rows[2]), np.array(rows[3])
    print(f"{controller}: FMI 2.0 vs FMI 3.0 closed loop over 4 s, max |difference| = {np.abs(a - b).max():.3g}")
    assert np.array_equal(a, b)
    assert np.ptp(a[:, 0]) > 0.01 and np.abs(a[:, 4:6]).max() > 0  # a live loop with non-zero voltages
    adapter = {"HeliController": "heli_controller_fmu", "HeliLQRI": "heli_lqri_fmu"}[controller]
    assert {adapter, adapter + "3"} <= set(sys.modules)  # both adapters, one interpreter


# -- FMU state ------------------------------------------------------------------------------------------------
def test_fmi3_state_save_restore_serialize_bit_identical_with_the_nn_weights(files):
    loop = Pair(files, 3, seconds=3.0)
    try:
        loop.run_to(1500)
        saved = [inst.get_state() for inst in (loop.ctrl, loop.plant)]
        blobs = [inst.serialize_state(s) for inst, s in zip((loop.ctrl, loop.plant), saved)]
        first = loop.run_to(3000)
        for inst, s in zip((loop.ctrl, loop.plant), saved):
            inst.set_state(s)
        loop.n = 1500
        again = loop.run_to(3000)
        restored = [inst.deserialize_state(b) for inst, b in zip((loop.ctrl, loop.plant), blobs)]
        for inst, s in zip((loop.ctrl, loop.plant), restored):
            inst.set_state(s)
        loop.n = 1500
        from_bytes = loop.run_to(3000)
    finally:
        loop.free()
    assert np.array_equal(first, again) and np.array_equal(first, from_bytes)
    # The NN weights are in the state: they adapted, and the serialized state carries them.
    state = json.loads(blobs[0])
    weights = np.array(state["__law__"]["weights"])
    assert weights.shape == (32, 2) and np.abs(weights).max() > 0
    assert np.any(first[:, 12:14] != 0)  # nn_pitch / nn_yaw: the NN acted


def test_an_fmi3_state_restores_into_a_fresh_instance(files):
    """Serialized at 1 s, deserialized into another instance of each FMU: that
    instance continues exactly as the first does (weights, observer, time)."""
    a = Pair(files, 3, name="a", seconds=2.0)
    b = Pair(files, 3, name="b", seconds=2.0)
    try:
        a.run_to(1000)
        for src, dst in ((a.ctrl, b.ctrl), (a.plant, b.plant)):
            blob = src.serialize_state(src.get_state())
            dst.set_state(dst.deserialize_state(blob))
        b.n = 1000
        assert np.array_equal(a.run_to(2000), b.run_to(2000))
    finally:
        a.free()
        b.free()


def test_the_c_twins_share_their_state_bytes(files):
    """The FMU state is the core's (glue_core.c), so an FMI 2.0 plant's
    serialized state restores into the FMI 3.0 plant."""
    p2 = started(files["HeliPlant", 2], {"theta_0": 0.25})
    p3 = started(files["HeliPlant", 3])
    try:
        drive(p2, PLANT_INPUTS, PLANT_OUTPUTS, [[5.0, -4.0, 0.0, 0.0]] * 200)
        blob = p2.serialize_state(p2.get_state())
        p3.set_state(p3.deserialize_state(blob))
        rest = [[3.0, 2.0, 0.1, 0.0]] * 200
        assert np.array_equal(drive(p2, PLANT_INPUTS, PLANT_OUTPUTS, rest, t0=0.2),
                              drive(p3, PLANT_INPUTS, PLANT_OUTPUTS, rest, t0=0.2))
    finally:
        p2.free()
        p3.free()


@pytest.mark.parametrize("name", ["HeliController", "HeliLQRI"])
def test_fmi3_reset_reproduces_a_fresh_run(files, name):
    inputs = sample_inputs(200)
    inst = started(files[name, 3])
    try:
        first = drive(inst, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, inputs)
        inst.reset()
        inst.setup_experiment(0.0)
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()
        assert np.array_equal(drive(inst, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, inputs), first)
    finally:
        inst.free()


# -- many instances ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", FMU_NAMES)
def test_instantiate_and_free_an_fmi3_twin_200_times(files, name):
    f = files[name, 3]
    for i in range(200):
        inst = started(f, name=f"{name}{i}")
        inst.do_step(0.0, H)
        inst.terminate()
        inst.free()


def test_two_fmi3_pairs_interleaved_equal_each_pair_alone(files):
    alone = Pair(files, 3, name="alone", seconds=2.0)
    ref = alone.run_to(2000)
    alone.free()
    a = Pair(files, 3, name="a", seconds=2.0)
    b = Pair(files, 3, name="b", seconds=2.0)
    try:
        rows_a, rows_b = [], []
        for _ in range(2000):
            rows_a.append(a.step())
            rows_b.append(b.step())
    finally:
        a.free()
        b.free()
    assert np.array_equal(np.array(rows_a), ref) and np.array_equal(np.array(rows_b), ref)
