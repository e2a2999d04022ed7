"""The FMI 3.0 twins against calls a careless or hostile host makes: the call
sequence, NULL and inconsistent arguments, refused steps, hostile values and
state bytes, bad parameters.  The same defensive behaviour as the FMI 2.0
glue and adapters (test_plant_fmu.py, test_controller_fmu.py,
test_hostile.py).

Every probe runs in a child process, through raw ctypes calls where fmpy
would not let a NULL through: a regression may kill the child by a signal,
which the test then reports instead of dying with it."""

import textwrap

import pytest

from helpers import run_fmu_probe


def probe(fmus3, code, fmus=None):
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
    out = probe(fmus3, f"NAME = {name!r}\n" + textwrap.dedent(C_API) + textwrap.dedent("""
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


@pytest.mark.parametrize("name", ["HeliController", "HeliLQRI"])
def test_a_python_twin_refuses_invalid_steps_and_keeps_its_state(fmus3, name):
    out = probe(fmus3, f"""
        f = FmuFile(paths["{name}"], fmi_version=3)
        def fresh(**times):
            i = f.instantiate()
            i.fmu.enterInitializationMode(**times); i.exit_initialization_mode()
            return i
        vin, vout = f.vr(CONTROLLER_INPUTS), f.vr(CONTROLLER_OUTPUTS)
        x = [0.1, 0.2, 0.3, -0.1, 0.15, 0.25, 0.0, 0.0, 0.0, 0.0]
        a, b = fresh(), fresh()
        a.fmu.setFloat64(vin, x); a.fmu.doStep(0.0, 1e-3)
        got = {{}}
        for label, (t, h) in {{"nan h": (1e-3, math.nan), "zero h": (1e-3, 0.0), "negative h": (1e-3, -1e-3),
                              "huge h": (1e-3, 1e6), "backwards": (0.0, 1e-3), "skip ahead": (0.5, 1e-3),
                              "nan t": (math.nan, 1e-3)}}.items():
            got[label] = status(lambda: a.fmu.doStep(t, h))
        a.fmu.setFloat64(vin, [1e308] * 10)
        got["1e308 inputs"] = status(lambda: a.fmu.doStep(1e-3, 1e-3))
        a.fmu.setFloat64(vin, x[:2] + [math.nan] + x[3:])
        got["nan input"] = [status(lambda: a.fmu.doStep(1e-3, 1e-3)), "theta_dot" in a.last_messages(1)]
        a.fmu.setFloat64(vin, x); a.fmu.doStep(1e-3, 1e-3)
        b.fmu.setFloat64(vin, x); b.fmu.doStep(0.0, 1e-3); b.fmu.doStep(1e-3, 1e-3)
        got["same as untouched"] = a.fmu.getFloat64(vout) == b.fmu.getFloat64(vout)
        got["unknown vr"] = status(lambda: a.fmu.setFloat64([99999], [1.0]))
        got["step after unknown vr"] = status(lambda: a.fmu.doStep(2e-3, 1e-3))
        got["reset then step"] = status(lambda: (a.fmu.reset(), a.fmu.enterInitializationMode(),
                                                 a.fmu.exitInitializationMode(), a.fmu.doStep(0.0, 1e-3)))
        got["get unknown vr"] = [status(lambda: a.fmu.getFloat64([99999])), math.isnan(a.fmu.getFloat64([99999])[0]),
                                 status(lambda: a.fmu.doStep(1e-3, 1e-3))]
        c = fresh()
        got["Int32 of a Float64"] = [status(lambda: c.fmu.getInt32([vout[0]])), status(lambda: c.fmu.doStep(0.0, 1e-3))]
        c.fmu.reset(); c.fmu.enterInitializationMode(); c.fmu.exitInitializationMode()
        got["Boolean of a Float64"] = [status(lambda: c.fmu.setBoolean([vin[0]], [True])),
                                       status(lambda: c.fmu.doStep(0.0, 1e-3))]
        d = fresh()
        state = d.fmu.deserializeFMUState(b"not json at all \\xff")
        got["garbage state"] = [status(lambda: d.fmu.setFMUState(state)), status(lambda: d.fmu.doStep(0.0, 1e-3)),
                                "not a state" in d.last_messages(3)]
        # pythonfmu3 0.3.4 passes no times to the slave: the first step sets the time base,
        # and a stop time cannot be enforced.
        e = fresh(startTime=5.0, stopTime=5.002)
        got["times"] = [status(lambda: e.fmu.doStep(5.0, 1e-3)), status(lambda: e.fmu.doStep(5.001, 1e-3)),
                        status(lambda: e.fmu.doStep(5.002, 1e-3)), status(lambda: e.fmu.doStep(0.0, 1e-3))]
        for i in (a, b, c, d, e):
            i.free()
        print(json.dumps(got))
    """)
    refused = ("nan h", "zero h", "negative h", "huge h", "backwards", "skip ahead", "nan t", "1e308 inputs")
    assert {k: out[k] for k in refused} == {k: "discard" for k in refused}
    assert out["nan input"] == ["discard", True]
    assert out["same as untouched"] is True
    # pythonfmu3 cannot return an error from set_float64 without fmi3Fatal: the call
    # is accepted, logged, and the instance refuses its next step until reset.
    assert out["unknown vr"] == "ok" and out["step after unknown vr"] == "discard"
    assert out["reset then step"] == "ok"
    assert out["get unknown vr"] == ["ok", True, "discard"]
    assert out["Int32 of a Float64"] == ["ok", "discard"] and out["Boolean of a Float64"] == ["ok", "discard"]
    assert out["garbage state"] == ["ok", "discard", True]
    assert out["times"] == ["ok", "ok", "ok", "discard"]


def test_a_bad_parameter_refuses_the_first_fmi3_step_naming_it(fmus3):
    out = probe(fmus3, """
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
    out = probe(fmus3, """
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
    out = probe(fmus3, f"""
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
