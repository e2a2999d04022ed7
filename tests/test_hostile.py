"""Hostile values, paths, concurrent writers and signals other than SIGINT,
and the calls a careless or hostile host makes to the FMUs of both FMI
versions: refused steps, hostile values and state bytes; for FMI 3.0 also
its C glue's call sequence and NULL or inconsistent arguments, through raw
ctypes calls (FMI 2.0's are in test_plant_fmu.py and test_controller_fmu.py).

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
import textwrap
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
def probe(fmus, code, **values):
    """Run ``code`` against the built FMUs (``paths``) in a child interpreter, with ``values``
    as its globals; its JSON print."""
    return run_fmu_probe(code, paths={k: str(v) for k, v in fmus.items()}, **values)


# The raw calls of each version's controller probe: (set, get) of its Real / Float64 variables.
RAW_REALS = {2: ("setReal", "getReal"), 3: ("setFloat64", "getFloat64")}


@pytest.mark.parametrize("name", ["HeliController", "HeliLQRI"])
@pytest.mark.parametrize("version", (2, 3), ids=["fmi2", "fmi3"])
def test_a_controller_refuses_invalid_steps_and_keeps_its_state(version_fmus, version, name):
    out = probe(version_fmus, f"""
        NAME, V, (SET, GET) = {name!r}, {version}, {RAW_REALS[version]!r}
        f = FmuFile(paths[NAME], fmi_version=V)
        def fresh(start=0.0, stop=None):
            i = f.instantiate()
            i.setup_experiment(start, stop)
            i.enter_initialization_mode(); i.exit_initialization_mode()
            return i
        def init_again(i):  # the raw calls after a reset: FMI 2.0 sets up the experiment first
            if V == 2:
                i.fmu.setupExperiment(startTime=0.0)
            i.fmu.enterInitializationMode(); i.fmu.exitInitializationMode()
        vin, vout = f.vr(CONTROLLER_INPUTS), f.vr(CONTROLLER_OUTPUTS)
        x = [0.1, 0.2, 0.3, -0.1, 0.15, 0.25, 0.0, 0.0, 0.0, 0.0]
        a, b = fresh(), fresh()
        set_a, set_b = getattr(a.fmu, SET), getattr(b.fmu, SET)
        set_a(vin, x); a.fmu.doStep(0.0, 1e-3)
        got = {{}}
        for label, (t, h) in {{"nan h": (1e-3, math.nan), "zero h": (1e-3, 0.0), "negative h": (1e-3, -1e-3),
                              "huge h": (1e-3, 1e6), "backwards": (0.0, 1e-3), "skip ahead": (0.5, 1e-3),
                              "nan t": (math.nan, 1e-3)}}.items():
            got[label] = status(lambda: a.fmu.doStep(t, h))
        set_a(vin, [1e308] * 10)
        got["1e308 inputs"] = status(lambda: a.fmu.doStep(1e-3, 1e-3))
        if V == 3:
            set_a(vin, x[:2] + [math.nan] + x[3:])
            got["nan input"] = [status(lambda: a.fmu.doStep(1e-3, 1e-3)), "theta_dot" in a.last_messages(1)]
        set_a(vin, x); a.fmu.doStep(1e-3, 1e-3)
        set_b(vin, x); b.fmu.doStep(0.0, 1e-3); b.fmu.doStep(1e-3, 1e-3)
        got["same as untouched"] = getattr(a.fmu, GET)(vout) == getattr(b.fmu, GET)(vout)
        got["unknown vr"] = status(lambda: set_a([99999], [1.0]))
        got["step after unknown vr"] = status(lambda: a.fmu.doStep(2e-3, 1e-3))
        got["reset then step"] = status(lambda: (a.fmu.reset(), init_again(a), a.fmu.doStep(0.0, 1e-3)))
        others = []
        if V == 3:
            got["get unknown vr"] = [status(lambda: a.fmu.getFloat64([99999])),
                                     math.isnan(a.fmu.getFloat64([99999])[0]), status(lambda: a.fmu.doStep(1e-3, 1e-3))]
            c = fresh()
            got["Int32 of a Float64"] = [status(lambda: c.fmu.getInt32([vout[0]])),
                                         status(lambda: c.fmu.doStep(0.0, 1e-3))]
            c.fmu.reset(); init_again(c)
            got["Boolean of a Float64"] = [status(lambda: c.fmu.setBoolean([vin[0]], [True])),
                                           status(lambda: c.fmu.doStep(0.0, 1e-3))]
            d = fresh()
            state = d.fmu.deserializeFMUState(b"not json at all \\xff")
            got["garbage state"] = [status(lambda: d.fmu.setFMUState(state)),
                                    status(lambda: d.fmu.doStep(0.0, 1e-3)), "not a state" in d.last_messages(3)]
            # pythonfmu3 0.3.4 passes no times to the slave: the first step sets the time base,
            # and a stop time cannot be enforced.
            e = fresh(5.0, 5.002)
            got["times"] = [status(lambda: e.fmu.doStep(5.0, 1e-3)), status(lambda: e.fmu.doStep(5.001, 1e-3)),
                            status(lambda: e.fmu.doStep(5.002, 1e-3)), status(lambda: e.fmu.doStep(0.0, 1e-3))]
            others = [c, d, e]
        for i in (a, b, *others):
            i.free()
        print(json.dumps(got))
    """)
    refused = ("nan h", "zero h", "negative h", "huge h", "backwards", "skip ahead", "nan t", "1e308 inputs")
    assert {k: out[k] for k in refused} == {k: "discard" for k in refused}
    assert out["same as untouched"] is True
    # pythonfmu (pythonfmu3) cannot return an error from set_real (set_float64) without
    # fmi2Fatal (fmi3Fatal): the call is accepted, logged, and the instance refuses its
    # next step until reset.
    assert out["unknown vr"] == "ok" and out["step after unknown vr"] == "discard"
    assert out["reset then step"] == "ok"
    if version == 3:
        assert out["nan input"] == ["discard", True]
        assert out["get unknown vr"] == ["ok", True, "discard"]
        assert out["Int32 of a Float64"] == ["ok", "discard"] and out["Boolean of a Float64"] == ["ok", "discard"]
        assert out["garbage state"] == ["ok", "discard", True]
        assert out["times"] == ["ok", "ok", "ok", "discard"]


@pytest.mark.parametrize("version", (2, 3), ids=["fmi2", "fmi3"])
def test_the_plant_bounds_the_work_of_one_step(version_fmus, version):
    out = probe(version_fmus, """
        import time
        f = FmuFile(paths["HeliPlant"], fmi_version=V)
        got = {}
        for label, params, h in (("1e5 s step", {}, 1e5), ("tiny internal step", {"max_internal_step": 1e-12}, 1e-3),
                                 ("normal", {}, 1e-3)):
            i = f.instantiate()
            i.setup_experiment(0.0)
            i.set(params)
            i.enter_initialization_mode(); i.exit_initialization_mode()
            t0 = time.perf_counter()
            got[label] = [status(lambda: i.fmu.doStep(0.0, h)), time.perf_counter() - t0, i.last_messages(1)]
            i.free()
        print(json.dumps(got))
    """, V=version)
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


# -- raw calls: FMI 3.0's C glue and pythonfmu3 twins, both versions' binaries in one process ------------
def probe3(fmus3, code, fmus=None):
    """Run ``code`` in a child interpreter against the built FMUs (``paths``: the FMI 3.0 ones,
    ``paths2``: the FMI 2.0 ones), with ctypes at hand; its last JSON print."""
    return run_fmu_probe(code, imports="""
        import ctypes
        from ctypes import CFUNCTYPE, POINTER, byref, c_bool, c_char_p, c_double, c_int, c_int32, c_size_t, \\
            c_uint, c_uint8, c_void_p
    """, paths={k: str(v) for k, v in fmus3.items()}, paths2={k: str(v) for k, v in (fmus or {}).items()})


# The C glue through raw ctypes: the FMI 3.0 functions with their C signatures.
C_API = """
    f = FmuFile(paths[NAME], fmi_version=3)
    lib = ctypes.CDLL(str(f.binary))
    token = f.model_description.guid.encode()
    LOG = CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)
    messages = []
    log = LOG(lambda env, st, cat, msg: messages.append(msg.decode()))
    def fn(name, restype, *argtypes):
        g = getattr(lib, name)
        g.restype, g.argtypes = restype, list(argtypes)
        return g
    VR, F64, I32 = POINTER(c_uint), POINTER(c_double), POINTER(c_int32)
    instantiate = fn("fmi3InstantiateCoSimulation", c_void_p, c_char_p, c_char_p, c_char_p, c_bool, c_bool, c_bool,
                     c_bool, VR, c_size_t, c_void_p, LOG, c_void_p)
    free = fn("fmi3FreeInstance", None, c_void_p)
    enter = fn("fmi3EnterInitializationMode", c_int, c_void_p, c_bool, c_double, c_double, c_bool, c_double)
    exit_init = fn("fmi3ExitInitializationMode", c_int, c_void_p)
    terminate = fn("fmi3Terminate", c_int, c_void_p)
    reset = fn("fmi3Reset", c_int, c_void_p)
    get_f64 = fn("fmi3GetFloat64", c_int, c_void_p, VR, c_size_t, F64, c_size_t)
    set_f64 = fn("fmi3SetFloat64", c_int, c_void_p, VR, c_size_t, F64, c_size_t)
    get_i32 = fn("fmi3GetInt32", c_int, c_void_p, VR, c_size_t, I32, c_size_t)
    set_i32 = fn("fmi3SetInt32", c_int, c_void_p, VR, c_size_t, I32, c_size_t)
    B = POINTER(c_bool)
    do_step = fn("fmi3DoStep", c_int, c_void_p, c_double, c_double, c_bool, B, B, B, F64)
    def vrs(*names):
        return (c_uint * len(names))(*[f.variables[n].valueReference if isinstance(n, str) else n for n in names])
    def f64(*values):
        return (c_double * len(values))(*values)
    flags = [c_bool(), c_bool(), c_bool()]
    last = c_double()
    def step(c, t, h, out=True):
        if not out:
            return do_step(c, t, h, True, None, None, None, None)
        return do_step(c, t, h, True, byref(flags[0]), byref(flags[1]), byref(flags[2]), byref(last))
    def fresh(params=None, stop=None):
        c = instantiate(b"probe", token, b"", False, False, False, False, None, 0, None, log, None)
        for name, value in (params or {}).items():
            set_f64(c, vrs(name), 1, f64(value), 1)
        enter(c, False, 0.0, 0.0, stop is not None, stop or 0.0)
        exit_init(c)
        return c
    def last_message():
        return messages[-1] if messages else ""
"""


@pytest.mark.parametrize("name", ["HeliPlant", "HeliSignals"])
def test_the_c_glue_refuses_what_fmi3_forbids_and_stays_usable(fmus3, name):
    out = probe3(fmus3, f"NAME = {name!r}\n" + textwrap.dedent(C_API) + textwrap.dedent("""
    got = {}
    null = lambda **kw: instantiate(kw.get("name", b"x"), kw.get("token", token), b"", False, False,
                                    kw.get("event", False), False, kw.get("req"), kw.get("nreq", 0), None, log, None)
    got["no name"] = null(name=b"") is None
    got["wrong token"] = null(token=b"{not-the-token}") is None and "instantiationToken" in last_message()
    got["no token"] = null(token=None) is None
    got["event mode"] = null(event=True) is None and "event mode" in last_message()
    got["intermediate"] = null(req=vrs(0), nreq=1) is None
    me = fn("fmi3InstantiateModelExchange", c_void_p, c_char_p, c_char_p, c_char_p, c_bool, c_bool, c_void_p, LOG)
    got["model exchange"] = me(b"x", token, b"", False, False, None, log) is None
    # A NULL logMessage is allowed by FMI 3.0: the instance works and is silent.
    quiet = instantiate(b"quiet", token, b"", False, False, False, False, None, 0, None, LOG(), None)
    got["no logger"] = [quiet is not None, step(quiet, 0.0, 1e-3), enter(quiet, False, 0, 0, False, 0)]
    free(quiet)
    got["NULL instance"] = [step(None, 0.0, 1e-3), reset(None), get_f64(None, vrs(0), 1, f64(0.0), 1)]
    free(None)

    c = instantiate(b"seq", token, b"", False, False, False, False, None, 0, None, log, None)
    got["step before init"] = [step(c, 0.0, 1e-3), "illegal call sequence" in last_message()]
    got["exit before enter"] = exit_init(c)
    got["stop before start"] = enter(c, False, 0.0, 1.0, True, 0.5)
    got["enter"] = enter(c, False, 0.0, 0.0, True, 0.003)
    got["enter twice"] = enter(c, False, 0.0, 0.0, False, 0.0)
    first = next(n for n in f.names("parameter") if f.variables[n].type == "Real")
    got["inf parameter"] = set_f64(c, vrs(first), 1, f64(math.inf), 1)
    got["exit names it"] = [exit_init(c), first in last_message()]
    got["corrected"] = [set_f64(c, vrs(first), 1, f64(float(f.variables[first].start)), 1), exit_init(c)]
    outputs = f.names("output")
    got["nValues"] = [set_f64(c, vrs(first), 1, f64(1.0, 2.0), 2), "nValues" in last_message()]
    got["NULL vr"] = get_f64(c, None, 1, f64(0.0), 1)
    got["NULL values"] = get_f64(c, vrs(outputs[0]), 1, None, 1)
    got["vr 99999"] = get_f64(c, vrs(99999), 1, f64(0.0), 1)
    int_params = [n for n in f.names("parameter") if f.variables[n].type == "Integer"]
    got["Int32 as Float64"] = get_f64(c, vrs(int_params[0]), 1, f64(0.0), 1)
    got["set time"] = set_f64(c, vrs("time"), 1, f64(1.0), 1)
    got["set output"] = [set_f64(c, vrs(outputs[0]), 1, f64(1.0), 1), "output" in last_message()]
    got["parameter after init"] = [set_f64(c, vrs(first), 1, f64(1.0), 1), "fixed" in last_message()]
    for label, (t, h) in {"h = 0": (0.0, 0.0), "h < 0": (0.0, -1e-3), "h nan": (0.0, math.nan),
                          "h inf": (0.0, math.inf), "off time": (0.5, 1e-3), "t nan": (math.nan, 1e-3),
                          "past stop": (0.0, 0.01)}.items():
        got[label] = step(c, t, h)
    got["NULL results"] = step(c, 0.0, 1e-3, out=False)
    got["valid step"] = [step(c, 0.0, 1e-3), last.value, flags[0].value, flags[1].value, flags[2].value]
    t = (c_double * 1)()
    got["time"] = [get_f64(c, vrs("time"), 1, t, 1), t[0]]
    both = (c_double * 2)()
    got["time among others"] = [get_f64(c, vrs(outputs[0], "time"), 2, both, 2), both[1]]
    other = fresh(stop=0.003)
    step(other, 0.0, 1e-3)
    mine, theirs = f64(*[0.0] * len(outputs)), f64(*[0.0] * len(outputs))
    get_f64(c, vrs(*outputs), len(outputs), mine, len(outputs))
    get_f64(other, vrs(*outputs), len(outputs), theirs, len(outputs))
    got["same as untouched"] = list(mine) == list(theirs)
    got["step to stop"] = [step(c, 1e-3, 1e-3), step(c, 2e-3, 1e-3), step(c, 3e-3, 1e-3), "stop time" in last_message()]
    none = lambda g, *a: g(c, *a)
    got["not provided"] = [
        fn("fmi3EnterEventMode", c_int, c_void_p)(c), fn("fmi3EnterStepMode", c_int, c_void_p)(c),
        fn("fmi3EnterConfigurationMode", c_int, c_void_p)(c),
        fn("fmi3EnterContinuousTimeMode", c_int, c_void_p)(c),
        fn("fmi3SetTime", c_int, c_void_p, c_double)(c, 1.0),
        fn("fmi3ActivateModelPartition", c_int, c_void_p, c_uint, c_double)(c, 0, 0.0),
        fn("fmi3GetNumberOfContinuousStates", c_int, c_void_p, POINTER(c_size_t))(c, byref(c_size_t()))]
    get_bool = fn("fmi3GetBoolean", c_int, c_void_p, VR, c_size_t, POINTER(c_bool), c_size_t)
    got["no Booleans"] = [get_bool(c, vrs(0), 0, None, 0), get_bool(c, vrs(0), 1, (c_bool * 1)(), 1)]
    get_state = fn("fmi3GetFMUState", c_int, c_void_p, POINTER(c_void_p))
    size_of = fn("fmi3SerializedFMUStateSize", c_int, c_void_p, c_void_p, POINTER(c_size_t))
    serialize = fn("fmi3SerializeFMUState", c_int, c_void_p, c_void_p, POINTER(c_uint8), c_size_t)
    deserialize = fn("fmi3DeserializeFMUState", c_int, c_void_p, POINTER(c_uint8), c_size_t, POINTER(c_void_p))
    free_state = fn("fmi3FreeFMUState", c_int, c_void_p, POINTER(c_void_p))
    state, size = c_void_p(), c_size_t()
    got["state"] = [get_state(c, byref(state)), size_of(c, state, byref(size)), get_state(c, None)]
    blob = (c_uint8 * size.value)()
    got["small buffer"] = serialize(c, state, blob, size.value - 1)
    serialize(c, state, blob, size.value)
    target = c_void_p()
    got["wrong size"] = deserialize(c, blob, size.value - 8, byref(target))
    garbage = (c_uint8 * size.value)(*([0xAB] * size.value))
    got["garbage"] = [deserialize(c, garbage, size.value, byref(target)), "not a" in last_message()]
    got["restore"] = [deserialize(c, blob, size.value, byref(target)), free_state(c, byref(state)),
                      free_state(c, byref(target)), target.value is None]
    got["terminate"] = [terminate(c), step(c, 3e-3, 1e-3), reset(c)]
    got["after reset"] = [enter(c, False, 0.0, 0.0, False, 0.0), exit_init(c), step(c, 0.0, 1e-3)]
    if NAME == "HeliPlant":
        got["1e5 s step"] = [step(c, 1e-3, 1e5), "substeps" in last_message()]
        blow = fresh({"theta_dot_0": 1e308, "phi_dot_0": 1e308})
        got["non-finite"] = [step(blow, 0.0, 1e-3), "non-finite" in last_message(), step(blow, 0.0, 1e-3),
                             terminate(blow), reset(blow)]
        free(blow)
        counts = (c_int32 * 1)(4096)
        got["Int32"] = [reset(c), set_i32(c, vrs("encoder_counts_pitch"), 1, counts, 1),
                        get_i32(c, vrs("encoder_counts_pitch"), 1, counts, 1), counts[0],
                        set_i32(c, vrs("encoder_counts_pitch"), 1, counts, 2)]
    free(c)
    free(other)
    print(json.dumps(got))
    """))
    ERROR = 3
    for label in ("no name", "wrong token", "no token", "event mode", "intermediate", "model exchange"):
        assert out[label] is True, label
    assert out["no logger"] == [True, ERROR, 0]
    assert out["NULL instance"] == [ERROR, ERROR, ERROR]
    assert out["step before init"] == [ERROR, True] and out["exit before enter"] == ERROR
    assert out["stop before start"] == ERROR and out["enter"] == 0 and out["enter twice"] == ERROR
    assert out["inf parameter"] == 0 and out["exit names it"] == [ERROR, True] and out["corrected"] == [0, 0]
    assert out["nValues"] == [ERROR, True]
    for label in ("NULL vr", "NULL values", "vr 99999", "Int32 as Float64", "set time"):
        assert out[label] == ERROR, label
    assert out["set output"] == [ERROR, True] and out["parameter after init"] == [ERROR, True]
    for label in ("h = 0", "h < 0", "h nan", "h inf", "off time", "t nan", "past stop", "NULL results"):
        assert out[label] == ERROR, label
    assert out["valid step"] == [0, 1e-3, False, False, False]
    assert out["time"] == [0, 1e-3] and out["time among others"] == [0, 1e-3]
    assert out["same as untouched"] is True  # every refused call changed nothing
    assert out["step to stop"] == [0, 0, ERROR, True]
    assert out["not provided"] == [ERROR] * 7
    assert out["no Booleans"] == [0, ERROR]
    assert out["state"] == [0, 0, ERROR] and out["small buffer"] == ERROR and out["wrong size"] == ERROR
    assert out["garbage"] == [ERROR, True] and out["restore"] == [0, 0, 0, True]
    assert out["terminate"] == [0, ERROR, 0] and out["after reset"] == [0, 0, 0]
    if name == "HeliPlant":
        assert out["1e5 s step"] == [ERROR, True]
        assert out["non-finite"] == [ERROR, True, ERROR, 0, 0]
        assert out["Int32"] == [0, 0, 0, 4096, ERROR]


def test_a_bad_parameter_refuses_the_first_fmi3_step_naming_it(fmus3):
    out = probe3(fmus3, """
        f = FmuFile(paths["HeliController"], fmi_version=3)
        i = f.instantiate("bad")
        i.setup_experiment(0.0)
        i.set({"nn_nodes": 0, "k2_yaw": -1.0})
        i.enter_initialization_mode()
        i.exit_initialization_mode()  # logged, not fatal
        got = {"first step": status(lambda: i.fmu.doStep(0.0, 1e-3)), "messages": i.last_messages(5)}
        i.free()
        print(json.dumps(got))
    """)
    assert out["first step"] == "discard"
    assert "nn_nodes" in out["messages"] and "k2_yaw" in out["messages"]


def test_c_fmus_loaded_with_rtld_global_keep_their_own_tables(fmus, fmus3):
    """Each C binary exports its FMI functions only (-fvisibility=hidden): a host
    that loads HeliPlant and then HeliSignals with RTLD_GLOBAL (FMI 2.0 and
    FMI 3.0 twins, all four in one process) gets each FMU's own defaults.
    Without it HeliSignals' glue bound HeliPlant's variable table."""
    out = probe3(fmus3, """
        from ctypes import RTLD_GLOBAL, CDLL
        got = {}
        LOG2 = CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p)
        LOG3 = CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)
        log2, log3 = LOG2(lambda *a: None), LOG3(lambda *a: None)
        class Callbacks(ctypes.Structure):
            _fields_ = [("logger", LOG2), ("allocate", c_void_p), ("free", c_void_p), ("step", c_void_p),
                        ("env", c_void_p)]
        files = {(n, v): FmuFile((paths2 if v == 2 else paths)[n], fmi_version=v)
                 for v in (2, 3) for n in ("HeliPlant", "HeliSignals")}
        libs = {key: CDLL(str(f.binary), mode=RTLD_GLOBAL) for key, f in files.items()}
        for (n, v), f in files.items():
            lib = libs[n, v]
            reals = [x for x in f.variables.values() if x.causality == "parameter" and x.type == "Real"]
            vr = (c_uint * len(reals))(*[x.valueReference for x in reals])
            values = (c_double * len(reals))()
            if v == 2:
                lib.fmi2Instantiate.restype = c_void_p
                cb = Callbacks(log2, None, None, None, None)
                c = lib.fmi2Instantiate(b"g", 1, f.model_description.guid.encode(), b"", byref(cb), 0, 0)
                lib.fmi2GetReal.argtypes = [c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double)]
                st = lib.fmi2GetReal(c, vr, len(reals), values)
                lib.fmi2FreeInstance.argtypes = [c_void_p]
                lib.fmi2FreeInstance(c)
            else:
                lib.fmi3InstantiateCoSimulation.restype = c_void_p
                lib.fmi3InstantiateCoSimulation.argtypes = [c_char_p, c_char_p, c_char_p, c_bool, c_bool, c_bool,
                                                            c_bool, c_void_p, c_size_t, c_void_p, LOG3, c_void_p]
                c = lib.fmi3InstantiateCoSimulation(b"g", f.model_description.guid.encode(), b"", False, False,
                                                    False, False, None, 0, None, log3, None)
                lib.fmi3GetFloat64.argtypes = [c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double), c_size_t]
                st = lib.fmi3GetFloat64(c, vr, len(reals), values, len(reals))
                lib.fmi3FreeInstance.argtypes = [c_void_p]
                lib.fmi3FreeInstance(c)
            got[f"{n} {v}"] = [st, list(values) == [float(x.start) for x in reals]]
        print(json.dumps(got))
    """, fmus)
    assert out == {f"{n} {v}": [0, True] for v in (2, 3) for n in ("HeliPlant", "HeliSignals")}


# Text a host may hand an FMU that an FMU quotes in its messages: printf conversions that read
# arguments (%s, %n writes one) and a plain percentage.
PERCENT_TEXT = "50% of %s, %d, %n, %%"


@pytest.mark.parametrize("name", ["HeliController", "HeliLQRI"])
def test_a_message_with_percent_reaches_the_host_intact_in_both_versions(fmus, fmus3, name):
    """pythonfmu 0.7 passes a message to FMI 2.0's variadic logger as its
    printf format, and fmpy's logger proxy formats it: unescaped, the text
    below crashed the host (SIGSEGV).  State bytes whose law state holds that
    text are refused with a message quoting it, and so is every later step;
    each message arrives as the FMU wrote it, in both versions (FMI 3.0's
    logMessage takes a plain string, so there nothing is escaped)."""
    out = probe3(fmus3, f"""
        NAME, TEXT = {name!r}, {PERCENT_TEXT!r}
        got = {{}}
        for v in (2, 3):
            f = FmuFile((paths2 if v == 2 else paths)[NAME], fmi_version=v)
            inst = f.instantiate("c")
            inst.setup_experiment(0.0, 1.0)
            inst.enter_initialization_mode()
            inst.exit_initialization_mode()
            state = json.loads(inst.serialize_state(inst.get_state()))
            law = state["__law__"]
            law[next(k for k, x in law.items() if isinstance(x, list))] = [TEXT]  # not a number
            try:  # refused at the call (heli_cosim raises on the error the FMU logs), and at every step
                inst.set_state(inst.deserialize_state(json.dumps(state).encode()))
                refused = False
            except Exception as exc:
                refused = type(exc).__name__
            step = status(lambda: inst.fmu.doStep(0.0, 1e-3))
            got[v] = [step, [[s, m] for s, m in inst.messages], refused]
            inst.free()
            f.close()
        print(json.dumps(got))
    """, fmus)
    for v in ("2", "3"):
        step, messages, refused = out[v]
        assert refused == "CosimError" and step == "discard" and len(messages) == 2, (v, messages)
        assert all(s == 3 and repr(PERCENT_TEXT) in m for s, m in messages), (v, messages)
        assert "%%" not in messages[0][1].replace(PERCENT_TEXT, "")  # nothing doubled around it
        assert messages[1][1].endswith("; state unchanged")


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


def test_a_signal_while_a_cluster_stops_is_recorded_and_a_second_one_stops_it():
    """A sweep's own process raises on a signal anywhere, except while it
    stops its local cluster: a first signal then is recorded (the exit code
    says it); the next one raises as a Ctrl-C does, also when the first came
    before the clean-up began (it is what began it)."""
    import os

    from heli_cosim.interrupts import raising_signals, shielded

    def deliver(*signums):
        for signum in signums:
            os.kill(os.getpid(), signum)
        for _ in range(100):  # the handler runs between two bytecodes
            pass
    with raising_signals() as signals:
        with shielded():
            deliver(signal.SIGINT)
        assert signals.signals == [signal.SIGINT]
        with pytest.raises(KeyboardInterrupt), shielded():
            deliver(signal.SIGTERM)
        assert signals.signals == [signal.SIGINT, signal.SIGTERM]
    with raising_signals() as signals:
        with pytest.raises(KeyboardInterrupt):  # outside the shield, the first one raises
            deliver(signal.SIGINT)
        with pytest.raises(KeyboardInterrupt), shielded():  # the clean-up it began: the next one raises
            deliver(signal.SIGHUP)
        assert signals.signals == [signal.SIGINT, signal.SIGHUP]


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
