"""heli-cosim: an adaptive RBF-NN helicopter controller as an FMI 2.0 FMU,
the plant it controls, and the fmpy co-simulation master that runs them.

Layers, each importing only those before it: ``names``, ``validation``,
``keypaths``, ``plants``, ``scenario`` / ``signals`` (pure data) -> ``fmu``
(loading FMUs with fmpy) -> ``master`` (the co-simulation loop) -> ``fmuset``
-> ``metrics``, ``verdict`` -> ``plots`` / ``results`` (run folders) ->
``cluster`` (dask) -> ``ssp``, ``sweep``, ``tune``, ``reproduce`` -> ``cli``.
``build`` and ``c_model`` make the FMUs.
"""

from .errors import BuildError, CosimError, FmuLoadError, HeliCosimError, InputError, Interrupted

__version__ = "0.1.0"

__all__ = ["BuildError", "CosimError", "FmuLoadError", "HeliCosimError", "InputError", "Interrupted",
           "__version__"]
