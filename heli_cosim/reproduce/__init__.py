"""``heli-cosim reproduce``: the paper's claims, measured, in one report.

Runs, from the scenario files, the paper's two cases with the printed
parameters; a one-parameter-at-a-time scan for the smallest change of design
parameters under which case 1 reproduces every qualitative claim of Sec. 4;
an ablation (observer, NN, parameters, plant mismatch); a study of the NN's
contribution; and the LQR + integral baseline on the scenarios beyond the
paper.  Writes ``report.md`` (figures embedded), ``metrics.csv``,
``metrics.md`` and the PNGs into the output folder.

* :mod:`.studies`: the studies, each returning a typed record;
* :mod:`.records`: those records;
* :mod:`.render`: the report text, a pure function of the records.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Dict, Mapping, Optional

from ..fileio import atomic_copy, write_text
from ..fmuset import FmuSet
from . import studies
from .records import CLAIM_RATIO, CLAIM_RMS_DEG, Claims, Reproduction, Row
from .render import render_metrics_csv, render_metrics_md, render_nn_csv, render_report

__all__ = ["reproduce", "run_studies", "Row", "Claims", "Reproduction", "CLAIM_RMS_DEG", "CLAIM_RATIO"]


def run_studies(fmus: FmuSet, scenario_dir: Path, log: Callable[[str], None] = print,
                nn_out: Optional[Path] = None, nn_grid=None, workers: Optional[int] = None) -> Reproduction:
    """Every study of the report, measured on ``fmus``; the joint NN study's
    sweeps go to ``nn_out`` (skipped when None)."""
    from .nn_study import run_nn_study
    started = time.perf_counter()
    runner = studies.Runner(fmus, scenario_dir, log)
    nominal, mismatch = studies.nominal_model(fmus), studies.mismatch_plant(scenario_dir)
    log("paper cases, printed parameters")
    cases = studies.paper_cases(runner)
    log("one parameter at a time")
    scan = studies.parameter_scan(runner)
    log("ablation")
    ablation = studies.ablation(runner, scan.changed, mismatch)
    log("NN study, one factor at a time")
    nn = studies.nn_study(runner, scan.changed, mismatch)
    joint = costs = None
    if nn_out is not None:
        log("NN study, Gamma_w x sigma_1 x nodes x width on dask")
        joint = run_nn_study(fmus.paths, scenario_dir, mismatch, nn_out, grid=nn_grid, workers=workers, log=log)
        log("what the best NN design costs")
        costs = studies.nn_costs(runner, joint, mismatch)
    log("scenarios beyond the paper, four controllers")
    beyond = studies.beyond(runner, scan.changed, studies.tuned_design(fmus, scenario_dir))
    printed_gamma = float(cases.case1.result.scenario.controller["gamma"])  # paper_case1.toml sets every printed value
    return Reproduction(
        cases=cases, scan=scan, ablation=ablation, nn=nn, nn_evidence=studies.nn_evidence(nn[0].on),
        nn_joint=joint, nn_costs=costs,
        beyond=beyond, shares_printed=studies.gain_shares(nominal, printed_gamma),
        shares_changed=studies.gain_shares(nominal, scan.changed["gamma"]) if "gamma" in scan.changed else None,
        mismatch=mismatch, nominal=nominal, s_max=cases.case1.s_max, rows=runner.rows,
        seconds=time.perf_counter() - started)


def _figures(rep: Reproduction, out: Path) -> Dict[str, str]:
    """Draw the report's figures into ``out``; returns {role: file name}."""
    from ..plots import plot_compare, plot_run, plot_signals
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
        from ..plots import plot_nn_heatmap
        plot_nn_heatmap(rep.nn_joint.rows, rep.nn_joint.grid, out / "nn_study_heatmap.png")
        figs["nn_heatmap"] = "nn_study_heatmap.png"
    for e in rep.beyond:
        rows = [r for r in (e.tuned, e.lqri) if r is not None]
        labels = [r.label.split(": ")[-1] for r in rows]
        plot_compare([(label, r.result.data) for label, r in zip(labels, rows)], out / f"beyond_{e.scenario}.png",
                     f"{e.scenario}: {' (solid) vs '.join(labels)} (dashed)", s_max=rows[0].s_max)
        figs[f"beyond_{e.scenario}"] = f"beyond_{e.scenario}.png"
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
              log: Callable[[str], None] = print, docs_dir: Optional[Path] = None, nn_grid=None,
              workers: Optional[int] = None) -> Path:
    """Run everything and write the report; returns the path of report.md."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with FmuSet(fmu_paths) as fmus:
        rep = run_studies(fmus, Path(scenario_dir), log, nn_out=out / "nn_study", nn_grid=nn_grid, workers=workers)
    rep.figures = _figures(rep, out)
    write_text(out / "metrics.csv", render_metrics_csv(rep.rows))
    write_text(out / "metrics.md", render_metrics_md(rep.rows))
    extra = {"metrics.md", "metrics.csv"}
    if rep.nn_joint is not None:
        write_text(out / "nn_study.csv", render_nn_csv(rep.nn_joint.rows))
        extra.add("nn_study.csv")
    text = render_report(rep)
    report = write_text(out / "report.md", text)
    if docs_dir is not None:
        _publish(out, text, sorted(set(rep.figures.values()) | extra), Path(docs_dir))
    log(f"report: {report}")
    return report
