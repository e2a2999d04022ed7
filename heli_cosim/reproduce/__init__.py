"""``heli-cosim reproduce``: the paper's claims, measured, in one report.

Runs, from the scenario files, the paper's two cases with the printed
parameters; a one-parameter-at-a-time scan for the smallest change of design
parameters under which case 1 reproduces every qualitative claim of Sec. 4;
an ablation (observer, NN, parameters, plant mismatch); the NN's
contribution, one factor at a time and crossed; every design (printed,
γ = 0.02, ideal-tuned, the FMU defaults, for both controllers) on every
shipped conditions-only scenario; the paper's Sec. 5 fan experiment on a
rig-like plant; each design's lag and noise margins; the crossed NN study on
rig setups; and the Quanser rig.  Writes ``report.md`` (figures embedded),
``metrics.csv``, ``metrics.md``, the grid studies' tables and the PNGs into
the output folder.

* :mod:`.studies`: the in-process studies, each returning a typed record;
* :mod:`.rig`, :mod:`.nn_study`: the grid studies, through the sweep engine
  on dask (:mod:`.batch`);
* :mod:`.config`: what runs (the full report, or a reduced one for tests);
* :mod:`.records`: the records;
* :mod:`.render`: the report text, a pure function of the records.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Dict, Mapping, Optional

from ..fileio import atomic_copy, write_text
from ..fmuset import FmuSet
from . import studies
from .batch import shared_cluster
from .config import FULL, REDUCED, Config
from .nn_study import run_nn_study
from .records import CLAIM_RATIO, CLAIM_RMS_DEG, Claims, Reproduction, Row
from .render import (margin_panels, render_margins_csv, render_metrics_csv, render_metrics_md, render_nn_csv,
                     render_report)
from .rig import margins, rig_nn_setups

__all__ = ["reproduce", "run_studies", "Row", "Claims", "Reproduction", "CLAIM_RMS_DEG", "CLAIM_RATIO", "Config",
           "FULL", "REDUCED"]


def run_studies(fmus: FmuSet, scenario_dir: Path, log: Callable[[str], None] = print,
                out: Optional[Path] = None, workers: Optional[int] = None, config: Config = FULL) -> Reproduction:
    """Every study of the report, measured on ``fmus``.  The grid studies
    (the crossed NN studies, the margins) run through the sweep engine on one
    local dask cluster of ``workers`` into ``out/`` (a rerun resumes); without
    ``out`` they are skipped."""
    started = time.perf_counter()
    timings: Dict[str, float] = {}

    def timed(name: str, fn, *args, **kwargs):
        t = time.perf_counter()
        value = fn(*args, **kwargs)
        timings[name] = time.perf_counter() - t
        return value

    runner = studies.Runner(fmus, scenario_dir, log, simulation=config.simulation)
    nominal, mismatch = studies.nominal_model(fmus), studies.mismatch_plant(scenario_dir)
    designs = studies.designs(fmus, scenario_dir)
    by_key = {d.key: d for d in designs}
    log("paper cases, printed parameters")
    cases = timed("paper cases", studies.paper_cases, runner)
    log("one parameter at a time")
    scan = timed("scan", studies.parameter_scan, runner, config.scan)
    log("ablation")
    ablation = timed("ablation", studies.ablation, runner, scan.changed, mismatch)
    log("NN study, one factor at a time")
    nn = timed("NN one factor", studies.nn_study, runner, scan.changed, mismatch)
    log("scenarios beyond the paper, every design")
    beyond = timed("beyond", studies.beyond, runner, designs)
    log("Sec. 5 on the rig: the fan, observer on and off")
    fan = timed("fan", studies.fan, runner, by_key["nn_rig"])
    joint = costs = margins_ = quanser_lags = rig_nn = None
    if out is not None:
        with shared_cluster(workers) as scheduler:
            log("NN study, Gamma_w x sigma_1 x nodes x width on dask")
            joint = timed("NN crossed", run_nn_study, fmus.paths, scenario_dir, mismatch, Path(out) / "nn_study",
                          grid=config.nn_grid, setups=config.nn_setups, log=log, simulation=config.nn_simulation,
                          scheduler=scheduler)
            log("lag and noise margins on dask")
            margins_, quanser_lags = timed(
                "margins", margins, fmus, scenario_dir, designs,
                [by_key["printed"], studies.quanser_design(scenario_dir)], config, Path(out) / "margins",
                scheduler=scheduler, log=log)
            log("NN study on the rig on dask")
            rig_nn = timed("NN on the rig", run_nn_study, fmus.paths, scenario_dir, mismatch,
                           Path(out) / "rig_nn_study", grid=config.rig_nn_grid,
                           setups=rig_nn_setups(by_key["nn_rig"], config.rig_nn_setups), log=log,
                           simulation=config.rig_nn_simulation, scheduler=scheduler)
        log("what the best NN design costs")
        costs = timed("NN costs", studies.nn_costs, runner, joint, mismatch, by_key["gamma"], config.hour)
    log("the Quanser rig")
    rig_printed = next(e.rows["printed"] for e in beyond if e.scenario == studies.RIG)
    quanser = timed("Quanser", studies.quanser, runner, by_key["printed"], rig_printed, quanser_lags or [],
                    nominal)
    printed_gamma = float(cases.case1.result.scenario.controller["gamma"])  # paper_case1.toml sets every printed value
    return Reproduction(
        cases=cases, scan=scan, ablation=ablation, nn=nn,
        nn_evidence=studies.nn_evidence(nn[0].on, nn[0].on.result.scenario.settle_time),
        nn_joint=joint, nn_costs=costs,
        beyond=beyond, shares_printed=studies.gain_shares(nominal, printed_gamma),
        shares_changed=studies.gain_shares(nominal, scan.changed["gamma"]) if "gamma" in scan.changed else None,
        mismatch=mismatch, nominal=nominal, s_max=cases.case1.s_max, rows=runner.rows,
        designs=designs, fan=fan, margins=margins_, rig_nn=rig_nn, quanser=quanser, config=config,
        timings=timings, seconds=time.perf_counter() - started)


def _figures(rep: Reproduction, out: Path) -> Dict[str, str]:
    """Draw the report's figures into ``out``; returns {role: file name}."""
    from ..plots import plot_compare, plot_run, plot_signals  # heavy
    figs: Dict[str, str] = {}

    def fig2(row: Row, name: str, title: str, role: str) -> None:
        plot_run(row.result.data, out / name, title, s_max=row.s_max)
        figs[role] = name
    fig2(rep.cases.case1, "fig2_case1_printed.png", "Case 1 (observer on), printed parameters", "fig2")
    fig2(rep.cases.case2, "fig3_case2_printed.png", "Case 2 (observer off), printed parameters", "fig3")
    plot_signals(rep.cases.case1.result.data, out / "case1_printed_signals.png",
                 f"Why {rep.cases.case1.label} fails: the signals", s_max=rep.cases.case1.s_max)
    figs["evidence"] = "case1_printed_signals.png"
    best = rep.scan.best
    if best is not None:
        fig2(best.case1, "fig2_case1_changed.png", f"Case 1, {best.label} = {best.value:g}", "fig2c")
        fig2(best.case2, "fig3_case2_changed.png", f"Case 2, {best.label} = {best.value:g}", "fig3c")
    if rep.nn_joint is not None:
        from ..plots import plot_nn_heatmap  # heavy
        plot_nn_heatmap(rep.nn_joint.rows, rep.nn_joint.grid, out / "nn_study_heatmap.png")
        figs["nn_heatmap"] = "nn_study_heatmap.png"
    for e in rep.beyond:
        rows = [e.rows[k] for k in ("nn_rig", "lqri_rig") if k in e.rows]
        if not rows:
            continue
        labels = [r.label.split(": ")[-1] for r in rows]
        plot_compare([(label, r.result.data) for label, r in zip(labels, rows)], out / f"beyond_{e.scenario}.png",
                     f"{e.scenario}: {' (solid) vs '.join(labels)} (dashed)", s_max=rows[0].s_max)
        figs[f"beyond_{e.scenario}"] = f"beyond_{e.scenario}.png"
    if rep.fan is not None:
        f = rep.fan
        fig2(f.observer_on, "fig5_rig_fan_observer_on.png",
             f"Sec. 5 on the rig-like plant (rig_fan): {f.design.label}, observer on", "fig5")
        fig2(f.observer_off, "fig6_rig_fan_observer_off.png",
             f"Sec. 5 on the rig-like plant (rig_fan): {f.design.label}, observer off", "fig6")
        plot_compare([("observer on", f.observer_on.result.data), ("observer off", f.observer_off.result.data)],
                     out / "rig_fan_compare.png", "rig_fan: observer on (solid) vs off (dashed)",
                     s_max=f.observer_on.s_max)
        figs["fan_compare"] = "rig_fan_compare.png"
    if rep.margins is not None:
        from ..plots import plot_margins  # heavy
        plot_margins(margin_panels(rep.margins, rep.quanser), out / "margins.png",
                     f"Where each design tracks on {rep.margins.scenario} (and the Quanser rig): verdict per run")
        figs["margins"] = "margins.png"
    if rep.rig_nn is not None:
        from ..plots import plot_nn_heatmap  # heavy
        plot_nn_heatmap(rep.rig_nn.rows, rep.rig_nn.grid, out / "rig_nn_study_heatmap.png")
        figs["rig_nn_heatmap"] = "rig_nn_study_heatmap.png"
    if rep.quanser is not None:
        q = rep.quanser
        plot_compare([("Quanser-tuned", q.tuned.result.data), ("printed", q.printed.result.data)],
                     out / "quanser_2dof.png", "quanser_2dof: Quanser-tuned (solid) vs printed design (dashed)",
                     s_max=q.tuned.s_max)
        figs["quanser"] = "quanser_2dof.png"
    return figs


def _publish(out: Path, report_text: str, files, docs_dir: Path) -> None:
    """Copy the report and its files into ``docs_dir`` (links rewritten)."""
    figdir = docs_dir / "reproduction"
    figdir.mkdir(parents=True, exist_ok=True)
    for name in files:
        atomic_copy(out / name, figdir / name)
    for name in sorted(files, key=len, reverse=True):
        report_text = report_text.replace(f"]({name})", f"](reproduction/{name})")
    write_text(docs_dir / "reproduction.md", report_text)


def reproduce(fmu_paths: Mapping[str, Path], out_dir, scenario_dir: Path,
              log: Callable[[str], None] = print, docs_dir: Optional[Path] = None,
              workers: Optional[int] = None, config: Config = FULL) -> Path:
    """Run everything (``config``: :data:`FULL`, or :data:`REDUCED` for a
    quick check of every path) and write the report; returns the path of report.md."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with FmuSet(fmu_paths) as fmus:
        rep = run_studies(fmus, Path(scenario_dir), log, out=out, workers=workers, config=config)
    rep.figures = _figures(rep, out)
    write_text(out / "metrics.csv", render_metrics_csv(rep.rows))
    write_text(out / "metrics.md", render_metrics_md(rep.rows))
    extra = {"metrics.md", "metrics.csv"}
    for name, study in (("nn_study.csv", rep.nn_joint), ("rig_nn_study.csv", rep.rig_nn)):
        if study is not None:
            write_text(out / name, render_nn_csv(study.rows))
            extra.add(name)
    if rep.margins is not None:
        write_text(out / "margins.csv", render_margins_csv(rep.margins, rep.quanser))
        extra.add("margins.csv")
    text = render_report(rep)
    report = write_text(out / "report.md", text)
    if docs_dir is not None:
        _publish(out, text, sorted(set(rep.figures.values()) | extra), Path(docs_dir))
    log(f"report: {report}")
    return report
