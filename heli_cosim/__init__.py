"""heli-cosim: an adaptive RBF-NN helicopter controller and its LQR + integral
baseline as FMI 2.0 and 3.0 Co-Simulation FMUs, the plant they control, and
the fmpy co-simulation master that runs them.

For scripts::

    import heli_cosim
    result = heli_cosim.run("paper_case2")                  # a RunResult: data, status, error
    short = heli_cosim.derive(heli_cosim.load_scenario("paper_case2"), simulation={"stop_time": 5.0})
    summary = heli_cosim.sweep("robustness_rig", "results/sweeps/rig")
    summary = heli_cosim.tune("nn_rig", "results/tuning/nn_rig", trials=10)

(:mod:`heli_cosim.api`; the heavy parts load on first use.)

Layers, each importing only those before it: ``paths``, ``names``,
``outcomes``, ``errors``, ``validation``, ``keypaths``, ``plants``,
``scenario`` / ``signals`` (pure data) -> ``fmu`` (loading FMUs with fmpy) ->
``master`` (the co-simulation loop) -> ``fmuset`` -> ``metrics``, ``verdict``
-> ``plots`` / ``results`` (run folders) -> ``cluster`` (dask) -> ``ssp``,
``sweep``, ``tune``, ``reproduce``, ``interfaces`` -> ``api`` -> ``cli``
(with ``cli_parser`` and ``terminal``).  ``build`` and ``c_model`` make the FMUs.
"""

import importlib

from .errors import BuildError, CosimError, FmuLoadError, HeliCosimError, InputError, Interrupted

__version__ = "0.1.0"

# The face, imported when first used: numpy, fmpy, dask and optuna stay unloaded until then.
_FACE = {"run": "api", "load_scenario": "scenario", "derive": "scenario"}
_CALLABLE_PACKAGES = ("sweep", "tune")  # heli_cosim.sweep(...) and heli_cosim.tune(...) call api.sweep / api.tune

__all__ = ["run", "load_scenario", "derive", "sweep", "tune", "BuildError", "CosimError", "FmuLoadError",
           "HeliCosimError", "InputError", "Interrupted", "__version__"]


def __getattr__(name):
    if name in _FACE:
        return getattr(importlib.import_module(f".{_FACE[name]}", __name__), name)
    if name in _CALLABLE_PACKAGES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
