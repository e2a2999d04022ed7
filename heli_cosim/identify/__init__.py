"""Grey-box identification of the plant (1)-(2) and its thrust lag from rig logs.

One concern per module, each importing only those before it:
``model`` (the plant simulated for many segments and parameter sets at once)
-> ``logs`` (reading and checking logs) -> ``fit`` (multiple-shooting output
error, identifiability, uncertainty) -> ``report`` (the rig scenario, JSON,
Markdown, figures); ``excite`` writes an identification experiment.  Nothing
here runs an FMU; ``heli-cosim identify`` and ``heli-cosim excite``
(:mod:`heli_cosim.cli`) are the commands.
"""
