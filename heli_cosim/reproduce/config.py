"""What ``heli-cosim reproduce`` runs: the full report (:data:`FULL`), or a
reduced configuration (:data:`REDUCED`, ``--reduced``) that takes every
code path of the report in a fraction of the time, for tests.  Plain data;
nothing here runs a simulation.

The report states the configuration it ran (run lengths, grids), so a
reduced report says what it searched as plainly as the full one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Tuple

__all__ = ["Config", "FULL", "REDUCED", "NN_GRID", "RIG_NN_GRID"]

# The joint NN study of section 4b (the paper's setups): Gamma_w x sigma_1 x nodes x width.
NN_GRID = {"controller.Gamma_w": [15.0, 150.0, 1500.0, 15000.0, 100000.0],
           "controller.sigma_1": [1e-5, 1e-4, 1e-3, 1e-2, 1e-1],
           "controller.nn_nodes": [32, 128],
           "controller.nn_width": [2.0, 4.0]}
# The same crossing on the rig: Gamma_w two decades lower, around the range the rig tunings
# search (scenarios/tuning/nn_rig.toml: 0.05-200); sigma_1 over 4b's span in steps of two decades
# (on rig setups sigma_1 moved the error less than Gamma_w, and the 40-s rig runs cost three times
# as much under a lag: 60 designs per setup keep the study near 5 minutes on 2 loaded cores);
# nodes and width as in 4b.
RIG_NN_GRID = {"controller.Gamma_w": [0.15, 1.5, 15.0, 150.0, 1500.0],
               "controller.sigma_1": [1e-5, 1e-3, 1e-1],
               "controller.nn_nodes": [32, 128],
               "controller.nn_width": [2.0, 4.0]}


@dataclass(frozen=True)
class Config:
    """One configuration of the report.

    ``simulation``: overlay of every in-process run's ``[simulation]`` table
    (``{}``: the scenario files' own 40 s); ``hour``: [s] the NN-drift run of
    section 4c; ``scan``: the one-parameter scan of section 2 (None: the
    full one); ``nn_grid``, ``nn_setups``, ``nn_simulation``: the crossed NN
    study of 4b (grid, setups, ``[simulation]`` overlay); ``rig_nn_grid``,
    ``rig_nn_setups``, ``rig_nn_simulation``: the same on the rig (6c);
    ``margin_lags`` [s] at ``margin_noise`` [rad] and ``margin_noises``
    [rad] at ``margin_lag`` [s]: the margin grids of 6b, run with
    ``margin_simulation``; ``quanser_lags`` [s]: the lag line of section 7.
    """

    name: str
    simulation: Mapping[str, Any] = field(default_factory=dict)
    hour: float = 3600.0
    scan: Optional[Tuple[Tuple[str, Tuple[str, ...], Tuple[float, ...]], ...]] = None  # None: studies.SCAN
    nn_grid: Mapping[str, list] = field(default_factory=lambda: NN_GRID)
    nn_setups: Optional[Tuple[str, ...]] = None  # None: every setup of nn_study.SETUPS
    nn_simulation: Mapping[str, Any] = field(default_factory=dict)
    rig_nn_grid: Mapping[str, list] = field(default_factory=lambda: RIG_NN_GRID)
    rig_nn_setups: Tuple[str, ...] = ("rig", "rig_no_observer", "rig_mismatch")
    rig_nn_simulation: Mapping[str, Any] = field(default_factory=dict)
    margin_lags: Tuple[float, ...] = (0.0, 0.01, 0.02, 0.05, 0.075, 0.1, 0.15, 0.2)
    margin_noise: float = 1e-4
    margin_noises: Tuple[float, ...] = (0.0, 1e-4, 2e-4, 3e-4, 5e-4, 1e-3)
    margin_lag: float = 0.05
    margin_simulation: Mapping[str, Any] = field(default_factory=lambda: {"stop_time": 20.0, "settle_time": 10.0})
    quanser_lags: Tuple[float, ...] = (0.0, 0.01, 0.02, 0.05, 0.075, 0.1)

    @property
    def reduced(self) -> bool:
        return self.name != "full"

    def sim(self, extra: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
        """The ``[simulation]`` overlay of an in-process run: the
        configuration's, then ``extra`` (which wins)."""
        return {**self.simulation, **(extra or {})}


FULL = Config("full")
# Every path of the report in well under a minute of simulation: 2-s runs, two-point grids.
_SHORT = {"stop_time": 2.0, "settle_time": 1.0}
REDUCED = Config(
    "reduced", simulation=_SHORT, hour=4.0,
    scan=(("gamma", ("gamma",), (0.02,)), ("F", ("F_pitch", "F_yaw"), (5.0,))),
    nn_grid={"controller.Gamma_w": [15.0, 1500.0], "controller.sigma_1": [1e-3], "controller.nn_nodes": [8],
             "controller.nn_width": [2.0]},
    nn_setups=("no_observer_mismatch",), nn_simulation=_SHORT,
    rig_nn_grid={"controller.Gamma_w": [1.5, 150.0], "controller.sigma_1": [1e-3], "controller.nn_nodes": [8],
                 "controller.nn_width": [2.0]},
    rig_nn_setups=("rig", "rig_no_observer"), rig_nn_simulation=_SHORT,
    margin_lags=(0.0, 0.1), margin_noises=(0.0, 1e-3), margin_simulation=_SHORT, quanser_lags=(0.0, 0.1))
