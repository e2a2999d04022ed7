"""The grid studies on rig-like plants, through the sweep engine on dask:
each design's lag and noise margins (on ``rig_realism.toml``'s sensors
and stops, and on the Quanser rig), and the setups of the crossed NN study
on the rig.  Each returns typed records (:mod:`.records`); nothing here
formats text.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from ..scenario import derive, load_scenario
from ..sweep.report import number
from .batch import DIVERGENCE_BOUND, row_verdict, run_batch, s_max_of
from .config import Config
from .nn_study import Setup
from .records import Design, MarginCell, MarginLine, Margins

__all__ = ["margins", "rig_nn_setups", "LAG", "NOISE"]

LAG, NOISE = "thrust_time_constant", "noise_std"  # the plant parameters a margin line varies


def _lines(scenario_dir: Path, scenario: str, designs: Sequence[Design],
           variables: Sequence[Tuple[str, Sequence[float], float]], simulation
           ) -> List[Tuple[Dict[str, Any], Any, Design, str, float]]:
    """The runs of each design's lines on ``scenario``: (values, derived scenario, design, variable, held)."""
    base = load_scenario(Path(scenario_dir) / f"{scenario}.toml")
    out = []
    for d in designs:
        for variable, grid, held in variables:
            other = NOISE if variable == "lag" else LAG
            for value in grid:
                plant = {LAG if variable == "lag" else NOISE: float(value), other: float(held)}
                sc = derive(base, name=f"{scenario}_{d.key}", controller_fmu=d.controller_fmu,
                            controller=d.controller, plant=plant, simulation=simulation,
                            angle_limit=DIVERGENCE_BOUND)
                values = {"scenario": scenario, "design": d.key, "variable": variable,
                          f"plant.{LAG}": plant[LAG], f"plant.{NOISE}": plant[NOISE]}
                out.append((values, sc, d, variable, held))
    return out


def _cell(row: Dict[str, str], scenario, s_max: float, value: float) -> MarginCell:
    import math
    deg = tuple(None if number(row[f"{a}_rms_error"]) is None or row["status"] != "ok"
                else math.degrees(number(row[f"{a}_rms_error"])) for a in ("pitch", "yaw"))
    worst = lambda key: max((v for v in (number(row.get(f"{a}_{key}")) for a in ("pitch", "yaw"))  # noqa: E731
                             if v is not None), default=None)
    return MarginCell(value, row["status"], row_verdict(row, scenario.settle_time, s_max).kind, deg,
                      worst("saturated_fraction"), worst("chatter"))


def margins(fmus, scenario_dir: Path, designs: Sequence[Design], quanser_designs: Sequence[Design],
            config: Config, out: Path, rig: str = "rig_realism", quanser: str = "quanser_2dof",
            workers: Optional[int] = None, scheduler: Optional[str] = None, log=print
            ) -> Tuple[Margins, List[MarginLine]]:
    """Each design's largest thrust lag (at ``config.margin_noise``) and
    largest noise level (at ``config.margin_lag``) on ``rig``, and the
    ``quanser_designs`` over ``config.quanser_lags`` on ``quanser``: one
    sweep on dask into ``out/`` (a rerun resumes).  Returns the margins on
    the rig and the lag lines on the Quanser rig."""
    started = time.perf_counter()
    sim = dict(config.margin_simulation)
    cases = _lines(scenario_dir, rig, designs, [("lag", config.margin_lags, config.margin_noise),
                                                ("noise", config.margin_noises, config.margin_lag)], sim)
    cases += _lines(scenario_dir, quanser, quanser_designs, [("lag", config.quanser_lags, config.margin_noise)], sim)
    rows = run_batch("margins", [(v, sc) for v, sc, *_ in cases], fmus, Path(out), workers=workers,
                     scheduler=scheduler, log=log)
    lines: Dict[Tuple[str, str, str], MarginLine] = {}
    for (values, sc, d, variable, held), row in zip(cases, rows):
        line = lines.setdefault((values["scenario"], d.key, variable),
                                MarginLine(d, values["scenario"], variable, held, []))
        value = values[f"plant.{LAG}"] if variable == "lag" else values[f"plant.{NOISE}"]
        line.cells.append(_cell(row, sc, s_max_of(sc, fmus), value))
    first = cases[0][1] if cases else load_scenario(Path(scenario_dir) / f"{rig}.toml")
    result = Margins(rig, tuple(config.margin_lags), config.margin_noise, tuple(config.margin_noises),
                     config.margin_lag, first.stop_time, first.settle_time,
                     [l for (s, _, _), l in lines.items() if s == rig], time.perf_counter() - started)
    return result, [l for (s, _, _), l in lines.items() if s == quanser]


def rig_nn_setups(defaults: Design, names: Sequence[str]) -> Dict[str, Setup]:
    """The crossed NN study's setups on the rig: ``defaults`` (the NN
    controller's FMU defaults) on ``rig_realism.toml`` with the observer on
    (``rig``), off (``rig_no_observer``), and on the mismatched plant with
    the observer on (``rig_mismatch``)."""
    base = dict(defaults.controller)
    every = {"rig": ("rig_realism", {**base, "use_observer": True}, False),
             "rig_no_observer": ("rig_realism", {**base, "use_observer": False}, False),
             "rig_mismatch": ("rig_realism", {**base, "use_observer": True}, True)}
    return {n: every[n] for n in names}
