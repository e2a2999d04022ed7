"""The FMI 2.0 slave of every heli-cosim Python controller: pythonfmu's
``Fmi2Slave`` with the shared life cycle of ``heli_fmu_common``.

Only what is FMI 2.0 lives here: pythonfmu's variable classes and enums, the
names pythonfmu calls (``get_real``, ``set_real``, ...) and the FMI 2.0
function names in the messages.  Shipped inside each FMI 2.0 controller FMU.

An adapter imports :class:`ControllerSlave` under the name ``Fmi2Slave``,
declares ``class Name(Interface, Fmi2Slave):`` and calls
:func:`pin_globals` at its top level.  pythonfmu 0.7's builder takes the
class of the script with the longest MRO that contains pythonfmu's
``Fmi2Slave``.  Its export library, at every instantiation, imports the
script, executes its source once more with the module's globals (classes
land in a scratch namespace), takes the class whose MRO holds ``Fmi2Slave``
deepest, and then releases the module's globals dictionary, a borrowed
reference, once (``Py_DECREF(PyModule_GetDict(...))`` in ``findClass``).  A
script whose classes hold few references to its globals loses its module
dictionary after a few instantiations (the next one fails: "module has no
attribute ..."); :func:`pin_globals` takes one reference per execution.
"""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from heli_fmu_common import ControllerCore, add_units_and_bounds

_PINNED = []


def pin_globals(namespace: dict) -> None:
    """Hold one more reference to an adapter script's globals each time its
    top level runs: what pythonfmu 0.7's export library releases once per
    instantiation without having taken it (see the module docstring).  One
    list entry per instantiation is the cost."""
    _PINNED.append(namespace)


_CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output, "parameter": Fmi2Causality.parameter}
_VARIABLE = {"real": Real, "integer": Integer, "boolean": Boolean}


class ControllerSlave(ControllerCore, Fmi2Slave):
    """:class:`heli_fmu_common.ControllerCore` as a pythonfmu FMI 2.0 slave."""

    ERROR = Fmi2Status.error
    REAL_CLASS = Real
    REAL_TYPE = "Real"
    FN = {"set_real": "fmi2SetReal", "get_real": "fmi2GetReal", "get_state": "fmi2GetFMUstate",
          "set_state": "fmi2SetFMUstate"}

    def _register_variable(self, kind: str, name: str, causality: str, description: str) -> None:
        extra = {}
        if causality == "parameter":
            variability = Fmi2Variability.fixed
        else:
            variability = Fmi2Variability.continuous
            if causality == "output":
                extra["initial"] = Fmi2Initial.exact  # fmpy validate wants an initial value of every output
        self.register_variable(_VARIABLE[kind](name, causality=_CAUSALITY[causality], variability=variability,
                                               description=description, **extra))

    # -- messages -------------------------------------------------------------------
    def log(self, msg, status=Fmi2Status.ok, category=None, debug=None):
        """Log ``msg`` with every '%' doubled.  FMI 2.0's logger is variadic:
        its message is a printf format, and pythonfmu 0.7's export library
        passes ``msg`` as that format with no arguments.  A '%' in it (a
        value or text from the host, quoted in a refusal) makes a formatting
        logger such as fmpy's read arguments that are not there and crash the
        host (measured: SIGSEGV with '%s %n').  '%%' is printed as '%'."""
        super().log(str(msg).replace("%", "%%"), status, category)

    # -- modelDescription: units, bounds ------------------------------------------
    def to_xml(self, model_options=dict()):
        return add_units_and_bounds(super().to_xml(model_options), self.REAL_PARAMETERS, self.INTEGER_BOUNDS, 2)

    # -- the accessors pythonfmu 0.7 calls --------------------------------------------
    # The Float ones are the core's fast ones themselves: no extra call at 1 kHz.
    set_real = ControllerCore._set_reals
    get_real = ControllerCore._get_reals

    def get_integer(self, vrs):
        return self._guarded("fmi2GetInteger", lambda: Fmi2Slave.get_integer(self, vrs), [0] * len(vrs))

    def get_boolean(self, vrs):
        return self._guarded("fmi2GetBoolean", lambda: Fmi2Slave.get_boolean(self, vrs), [False] * len(vrs))

    def get_string(self, vrs):
        return self._guarded("fmi2GetString", lambda: Fmi2Slave.get_string(self, vrs), [""] * len(vrs))

    def set_integer(self, vrs, values):
        self._guarded("fmi2SetInteger", lambda: Fmi2Slave.set_integer(self, vrs, values), None)

    def set_boolean(self, vrs, values):
        self._guarded("fmi2SetBoolean", lambda: Fmi2Slave.set_boolean(self, vrs, values), None)

    def set_string(self, vrs, values):
        self._guarded("fmi2SetString", lambda: Fmi2Slave.set_string(self, vrs, values), None)
