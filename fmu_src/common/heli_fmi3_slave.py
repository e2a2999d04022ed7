"""The FMI 3.0 slave of every heli-cosim Python controller: pythonfmu3's
``Fmi3Slave`` with the shared life cycle of ``heli_fmu_common``.

Only what is FMI 3.0 lives here: pythonfmu3's variable classes and enums
(Float64, Int32, Boolean scalars), the names pythonfmu3 calls
(``get_float64``, ``set_int32``, ...), the FMI 3.0 function names in the
messages, and the modelDescription fixes.  Shipped inside each FMI 3.0
controller FMU.

An adapter imports :class:`ControllerSlave` under the name ``Fmi3Slave`` and
declares ``class Name(Interface, Fmi3Slave):`` on one line.  pythonfmu3
0.3.4 finds the slave class, in its builder and again in its export library
at instantiation, with the regular expression
``^class (\\w+)\\(([^)]*\\bFmi3Slave(?:Base)?\\b[^)]*)\\)\\s*:`` applied line
by line to the script: the first line that starts with ``class Name(`` and
whose base list (one line, no nested parentheses) holds the word
``Fmi3Slave`` or ``Fmi3SlaveBase`` wins.  The script must be the one
``slavemodule.txt`` names, and hold no earlier matching line.
"""

from pythonfmu3 import Boolean, Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64, Int32
from pythonfmu3.enums import Fmi3Initial, Fmi3Status

from heli_fmu_common import ControllerCore, add_units_and_bounds

_CAUSALITY = {"input": Fmi3Causality.input, "output": Fmi3Causality.output, "parameter": Fmi3Causality.parameter}
_VARIABLE = {"real": Float64, "integer": Int32, "boolean": Boolean}


class ControllerSlave(ControllerCore, Fmi3Slave):
    """:class:`heli_fmu_common.ControllerCore` as a pythonfmu3 FMI 3.0 slave.

    pythonfmu3 0.3.4 passes no start or stop time to the slave (its
    ``fmi3EnterInitializationMode`` ignores them), so the instance takes its
    time base from its first step and cannot refuse a step past the stop time;
    every later step must start where the previous one ended."""

    # Messages go as they are: FMI 3.0's logMessage takes a plain string (not a
    # format), and pythonfmu3 passes it through, so a '%' reaches the host intact;
    # doubling it as the FMI 2.0 slave does would show '%%'.

    ERROR = Fmi3Status.error
    REAL_CLASS = Float64
    REAL_TYPE = "Float64"
    FN = {"set_real": "fmi3SetFloat64", "get_real": "fmi3GetFloat64", "get_state": "fmi3GetFMUState",
          "set_state": "fmi3SetFMUState"}

    def _register_variable(self, kind: str, name: str, causality: str, description: str) -> None:
        extra = {}
        if causality == "parameter":
            variability = Fmi3Variability.fixed
        else:
            variability = Fmi3Variability.continuous if kind == "real" else Fmi3Variability.discrete
            if causality == "output":
                extra["initial"] = Fmi3Initial.exact  # as the FMI 2.0 twin
        self.register_variable(_VARIABLE[kind](name, causality=_CAUSALITY[causality], variability=variability,
                                               description=description, **extra))

    def _register_independent(self) -> None:
        # FMI 3.0 requires exactly one independent variable; after every other
        # variable, so that theirs keep the FMI 2.0 twin's value references.
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous,
                                       description="Simulation time: the last communication point"))

    # -- modelDescription -----------------------------------------------------------
    def to_xml(self, model_options=dict()):
        root = add_units_and_bounds(super().to_xml(model_options), self.REAL_PARAMETERS, self.INTEGER_BOUNDS, 3)
        # pythonfmu3 writes Float64 start values with 16 significant digits, which
        # need not read back as the default; repr does (the FMI 2.0 twin's text).
        for sv in root.find("ModelVariables"):
            if sv.tag == "Float64" and sv.get("start") is not None:
                sv.set("start", repr(float(getattr(self, sv.get("name")))))
        return root

    # -- the accessors pythonfmu3 0.3.4 calls ------------------------------------------
    # The Float64 ones are the core's fast ones themselves: no extra call at 1 kHz.
    set_float64 = ControllerCore._set_reals
    get_float64 = ControllerCore._get_reals

    def get_int32(self, vrs):
        return self._guarded("fmi3GetInt32", lambda: Fmi3Slave.get_int32(self, vrs), [0] * len(vrs))

    def get_int64(self, vrs):
        return self._guarded("fmi3GetInt64", lambda: Fmi3Slave.get_int64(self, vrs), [0] * len(vrs))

    def get_uint64(self, vrs):
        return self._guarded("fmi3GetUInt64", lambda: Fmi3Slave.get_uint64(self, vrs), [0] * len(vrs))

    def get_boolean(self, vrs):
        return self._guarded("fmi3GetBoolean", lambda: Fmi3Slave.get_boolean(self, vrs), [False] * len(vrs))

    def get_string(self, vrs):
        return self._guarded("fmi3GetString", lambda: Fmi3Slave.get_string(self, vrs), [""] * len(vrs))

    def set_int32(self, vrs, values):
        self._guarded("fmi3SetInt32", lambda: Fmi3Slave.set_int32(self, vrs, values), None)

    def set_int64(self, vrs, values):
        self._guarded("fmi3SetInt64", lambda: Fmi3Slave.set_int64(self, vrs, values), None)

    def set_uint64(self, vrs, values):
        self._guarded("fmi3SetUInt64", lambda: Fmi3Slave.set_uint64(self, vrs, values), None)

    def set_boolean(self, vrs, values):
        self._guarded("fmi3SetBoolean", lambda: Fmi3Slave.set_boolean(self, vrs, values), None)

    def set_string(self, vrs, values):
        self._guarded("fmi3SetString", lambda: Fmi3Slave.set_string(self, vrs, values), None)

