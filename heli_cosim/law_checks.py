"""The controller FMUs' own refusals, made by the host before a run: a
scenario whose controller parameters the law would refuse when the FMU
initialises (``gamma`` leaving P Pᵀ + γI numerically singular, a nominal
model with J <= 0, ...) is bad input, one message per problem, instead of an
``fmi_error`` at the first step.

The rules are the laws' own ``problems()`` (``LawParameters`` in
``fmu_src/controller/heli_nn_law.py``, ``LQRIParameters`` in
``fmu_src/lqri/heli_lqri_law.py``), never written twice: the law modules are
loaded here under private names and never enter ``sys.modules`` under the
names the FMUs import (every pythonfmu FMU of a process shares it).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import sys
import threading
from types import ModuleType
from typing import Any, Dict, List, Mapping

from .names import C_TWINS
from .paths import SOURCE_ROOT
from .validation import typed_value

__all__ = ["LAWS", "law_module", "law_parameters", "controller_problems"]

# controller FMU -> (its law's file under fmu_src/, the parameters class, the nominal model class's name there)
LAWS = {"HeliController": ("controller/heli_nn_law.py", "LawParameters", "NominalModel"),
        "HeliLQRI": ("lqri/heli_lqri_law.py", "LQRIParameters", "Nominal")}
# The C twins refuse what their Python twins refuse, in the same words (tests/test_c_laws.py): one rule.
LAWS.update({c: LAWS[python] for python, c in C_TWINS.items()})
_NOMINAL = "heli_nominal"  # the shared module the laws import by this name
_LOCK = threading.Lock()


def _exec(path, name: str) -> ModuleType:
    """Execute ``path`` as a module named ``name`` (registered only while it runs:
    its dataclasses look their module up there)."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    finally:
        sys.modules.pop(name, None)
    return module


@functools.lru_cache(maxsize=None)
def law_module(controller_fmu: str) -> ModuleType:
    """The law module of ``controller_fmu`` (a name of :data:`LAWS`), loaded
    privately from the package's FMU sources, with its own private
    ``heli_nominal``."""
    relative = LAWS[controller_fmu][0]
    with _LOCK:
        nominal = _exec(SOURCE_ROOT / "common" / f"{_NOMINAL}.py", f"_heli_cosim_check_{_NOMINAL}")
        # The law imports heli_nominal by that name: lend it the private copy while it loads, then
        # put back whatever an FMU of this process may have loaded under that name.
        previous = sys.modules.get(_NOMINAL)
        sys.modules[_NOMINAL] = nominal
        try:
            return _exec(SOURCE_ROOT / relative, f"_heli_cosim_check_{controller_fmu}")
        finally:
            if previous is None:
                sys.modules.pop(_NOMINAL, None)
            else:
                sys.modules[_NOMINAL] = previous


def law_parameters(controller_fmu: str, values: Mapping[str, Any]):
    """The parameters object the FMU's law is made from, given every parameter
    of the FMU by name (``*_nom``: the nominal model), as its interface makes it."""
    module = law_module(controller_fmu)
    _, params_class, nominal_class = LAWS[controller_fmu]
    nominal_type = getattr(module, nominal_class)
    nominal = nominal_type(**{f.name: values[f"{f.name}_nom"] for f in dataclasses.fields(nominal_type)
                              if f"{f.name}_nom" in values})
    kwargs = {f.name: values[f.name] for f in dataclasses.fields(getattr(module, params_class))
              if f.name != "nominal" and f.name in values}
    return getattr(module, params_class)(nominal=nominal, **kwargs)


def controller_problems(controller_fmu: str, overrides: Mapping[str, Any], controller_file) -> List[str]:
    """Every problem the law of ``controller_fmu`` would refuse, for the FMU
    ``controller_file`` (a :class:`~heli_cosim.fmu.FmuFile`) with its parameters'
    start values overlaid by ``overrides`` (a scenario's ``[controller]``, already
    checked against the FMU's types and ranges).  Empty for a controller
    without a law here."""
    if controller_fmu not in LAWS:
        return []
    variables = controller_file.variables
    values: Dict[str, Any] = {}
    for name in controller_file.names("parameter"):
        var = variables[name]
        value = overrides.get(name, var.start)
        if value is not None:
            values[name] = typed_value(var, value)
    return law_parameters(controller_fmu, values).problems()
