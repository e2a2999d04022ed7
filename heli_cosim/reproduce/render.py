"""The reproduction report as text: a pure function of a
:class:`~.records.Reproduction`.  Every number comes from the record; an
explanatory sentence is printed only when the measurement it states holds."""

from __future__ import annotations

import csv
import io
import math
from typing import List

from .records import AXES, CLAIM_RATIO, CLAIM_RMS_DEG, Reproduction, Row

__all__ = ["render_report", "render_metrics_md", "render_metrics_csv", "METRIC_HEADER"]

METRIC_HEADER = ["RMS e pitch [deg]", "RMS e yaw [deg]", "max e pitch [deg]", "max e yaw [deg]",
                 "RMS V pitch [V]", "RMS V yaw [V]", "saturated [%] p / y", "ran to the end"]


def _fmt(v, digits=3) -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return "∞"
    return f"{v:.{digits}g}"


def _yes(b: bool) -> str:
    return "**yes**" if b else "**no**"


def _table(header: List[str], rows: List[List[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _metrics_cells(r: Row) -> List[str]:
    m = r.metrics
    return [_fmt(r.rms_deg("pitch")), _fmt(r.rms_deg("yaw")), _fmt(r.max_deg("pitch")), _fmt(r.max_deg("yaw")),
            _fmt(m["pitch"]["rms_voltage"]), _fmt(m["yaw"]["rms_voltage"]),
            _fmt(100 * (m["pitch"]["saturated_fraction"] or 0), 3) + " / "
            + _fmt(100 * (m["yaw"]["saturated_fraction"] or 0), 3),
            "yes" if r.result.complete else r.result.status.value]


def _pair(r: Row) -> str:
    return f"{_fmt(r.steady('pitch'))} / {_fmt(r.steady('yaw'))}"


def _degrees(r: Row) -> str:
    return f"{_fmt(r.steady('pitch'))}° / {_fmt(r.steady('yaw'))}°"


def _section_cases(rep: Reproduction) -> List[str]:
    c1, c2, cl = rep.cases.case1, rep.cases.case2, rep.cases.claims
    sp, figs = rep.shares_printed, rep.figures
    lines = [
        "## 1. The paper's cases with the printed parameters", "",
        "Sec. 4: k1 = diag(15, 15), k2 = diag(20, 20), Γw = 15 I, σ1 = 0.1, γ = 0.1, F = diag(15, 15), "
        "S_max = 24 V; references x_d = [π/18 sin t, 5π/36 sin t], d(t) = [−0.2 sin t, −0.1 (sin 0.5t + sin 0.2t)].",
        "", _table(["run"] + METRIC_HEADER, [[r.label] + _metrics_cells(r) for r in (c1, c2)]), "",
        f"- Does the tracking error of case 1 converge to a small value? {_yes(cl.steady)} "
        f"(steady RMS {_fmt(c1.steady('pitch'))}° / {_fmt(c1.steady('yaw'))}°).",
        f"- Is |sat(u)| ≤ {rep.s_max:g} V? {_yes(cl.bounded)} (max {_fmt(c1.max_sat)} V and {_fmt(c2.max_sat)} V).",
        f"- Is case 1 better than case 2? {_yes(all(c1.steady(a) < c2.steady(a) for a in AXES))}; "
        f"at least {CLAIM_RATIO:g}× better? {_yes(cl.better)}.", "",
        f"![Fig. 2 layout, case 1 printed]({figs['fig2']})", "",
        f"![Fig. 3 layout, case 2 printed]({figs['fig3']})", ""]
    if cl.all:
        return lines
    lines.append("**As printed, case 1 does not reproduce the paper's Fig. 2.**")
    if c1.peak_u > 10 * rep.s_max:
        lines[-1] += (f" The evidence, in the controller's own outputs: u before saturation grows to "
                      f"{_fmt(c1.peak_u)} V, far past S_max, and the observer estimate Ξ̂ grows with it:")
    lines += ["", f"![signals of case 1]({figs['evidence']})", ""]
    if max(sp.shares) < 0.5 and c1.peak_u > 10 * rep.s_max:
        lines += [
            f"Why: the eigenvalues of P Pᵀ at θ = 0 are {sp.eigenvalues[0]:.4f} and {sp.eigenvalues[1]:.4f}, "
            f"small against γ = {sp.gamma:g}, so (P Pᵀ + γI)⁻¹ P Pᵀ passes only {100 * sp.shares[0]:.0f} % and "
            f"{100 * sp.shares[1]:.0f} % of the commanded acceleration to the plant. The other part, −γv of "
            "(9), is left to the lumped disturbance that the observer estimates; the observer then has to "
            "supply most of the control, through a loop whose gain is that same small share. Under the "
            f"{rep.s_max:g} V saturation the observer keeps integrating the saturation error Δu (nothing in "
            "(18)–(19) stops it), Ξ̂ and u wind up and the loop is lost.", ""]
    if c2.result.complete and c2.max_sat < rep.s_max and max(c2.steady(a) for a in AXES) < 10.0:
        lines += ["Case 2 has no observer, hence no windup: it tracks within the voltage bound, with errors "
                  f"of {_fmt(c2.steady('pitch'))}° / {_fmt(c2.steady('yaw'))}° RMS.", ""]
    return lines


def _section_scan(rep: Reproduction) -> List[str]:
    scan, figs = rep.scan, rep.figures
    lines = ["## 2. The smallest change that reproduces the claims", "",
             "Each design parameter changed alone (F, k1 and k2 on both axes together), case 1 and case 2 "
             "with the same change:", "",
             _table(["parameter", "value (printed)", "case 1 RMS p / y [deg]", "case 2 RMS p / y [deg]",
                     f"steady ≤ {CLAIM_RMS_DEG}°", f"≤ {rep.s_max:g} V", f"≥ {CLAIM_RATIO:g}× better", "all"],
                    [[e.label, f"{e.value:g} ({e.printed:g})", _pair(e.case1), _pair(e.case2),
                      _yes(e.claims.steady), _yes(e.claims.bounded), _yes(e.claims.better), _yes(e.claims.all)]
                     for e in scan.entries]), ""]
    best = scan.best
    if best is None:
        return lines + ["**No single-parameter change in the scan reproduces every claim.**", ""]
    a, b = best.case1, best.case2
    text = (f"**The smallest change: {best.label} = {best.value:g} instead of {best.printed:g}** (the passing "
            f"value closest to the printed one, in ratio). With it case 1 tracks to {_fmt(a.steady('pitch'))}° / "
            f"{_fmt(a.steady('yaw'))}° RMS, |sat(u)| stays ≤ {_fmt(a.max_sat)} V, and case 2 ({_degrees(b)}) is "
            f"{_fmt(b.steady('pitch') / a.steady('pitch'))}× and {_fmt(b.steady('yaw') / a.steady('yaw'))}× "
            "worse: every qualitative claim of Sec. 4 holds.")
    sc = rep.shares_changed
    if best.label == "gamma" and sc is not None and min(sc.shares) > max(rep.shares_printed.shares):
        text += (f" Why it works: with γ = {best.value:g} the share of the command reaching the plant rises to "
                 f"{100 * sc.shares[0]:.0f} % / {100 * sc.shares[1]:.0f} %, so the observer no longer has to "
                 "carry the control and does not wind up.")
    return lines + [text, "", f"![case 1 changed]({figs['fig2c']})", "", f"![case 2 changed]({figs['fig3c']})", ""]


def _section_ablation(rep: Reproduction) -> List[str]:
    mismatch = ", ".join(f"{k} = {v:g} (nominal {rep.nominal[k]:g})" for k, v in rep.mismatch.items())
    lines = ["## 3. Ablation", "",
             f"Paper case 1 references and disturbance; mismatched plant (`plant_mismatch.toml`): {mismatch}, "
             "against the controller's nominal values (Table 1, as the built FMU declares them).", "",
             _table(["parameters", "plant", "observer", "NN"] + METRIC_HEADER,
                    [[e.params, e.plant, "on" if e.observer else "off", "on" if e.nn else "off"]
                     + _metrics_cells(e.row) for e in rep.ablation]), ""]
    if rep.scan.changed:
        by = {(e.params, e.plant, e.observer, e.nn): e.row for e in rep.ablation}
        findings = [f"{pl} plant, observer {'on' if obs else 'off'}: NN on {_degrees(by['changed', pl, obs, True])}, "
                    f"off {_degrees(by['changed', pl, obs, False])}"
                    for pl in ("nominal", "mismatch") for obs in (True, False)]
        lines += ["What the NN contributes (changed parameters, steady RMS pitch / yaw): " + "; ".join(findings) + ".", ""]
    return lines


def _section_nn(rep: Reproduction) -> List[str]:
    lines = ["## 4. When does the NN help?", "",
             "Where the NN has the most to do: no observer (the NN is the only compensation), the changed "
             "parameters, the mismatched plant; one NN design parameter at a time, NN on against NN off:", "",
             _table(["NN setting", "NN on RMS p / y [deg]", "NN off RMS p / y [deg]", "reduction p / y [%]"],
                    [[e.key + ("" if e.value is None else f" = {e.value:g}"), _pair(e.on), _pair(e.off),
                      " / ".join("-" if e.reduction(a) is None else _fmt(100 * e.reduction(a), 3) for a in AXES)]
                     for e in rep.nn]), ""]
    measured = [e for e in rep.nn if e.reduction("pitch") is not None]
    if not measured:
        return lines + ["No NN study run completed on both sides.", ""]
    best = max(measured, key=lambda e: e.reduction("pitch"))
    default = rep.nn[0]
    text = (f"With the default NN design the NN reduces the pitch error by {_fmt(100 * (default.reduction('pitch') or 0), 3)} %. "
            f"The largest reduction in the study is {_fmt(100 * best.reduction('pitch'), 3)} % "
            f"({best.key}{'' if best.value is None else f' = {best.value:g}'}).")
    ev = rep.nn_evidence
    if best.reduction("pitch") > 0.1:
        text += " The NN measurably reduces the error under these conditions."
    elif ev is not None:
        text += (" In this loop, over this one-factor study, the NN does not measurably reduce the tracking "
                 f"error: its term F⁻¹ŴᵀH has an RMS of {ev.nn[0]:.2g} rad/s² on pitch and {ev.nn[1]:.2g} rad/s² "
                 f"on yaw after the settle time, {100 * ev.nn[0] / ev.disturbance[0]:.2g} % and "
                 f"{100 * ev.nn[1] / ev.disturbance[1]:.2g} % of the RMS external disturbance alone "
                 f"({ev.disturbance[0]:.2g} and {ev.disturbance[1]:.2g} rad/s²).")
    return lines + [text, ""]


def _section_beyond(rep: Reproduction) -> List[str]:
    lines = ["## 5. Scenarios beyond the paper, against an LQR + integral baseline", "",
             "`HeliLQRI`: LQR with integral action on the angles, designed on the linearisation at θ = 0 from "
             "the nominal parameters (Bryson weights: 1° of angle error, 0.2 rad/s of rate error, 0.01 rad·s "
             f"of integrated error, {rep.s_max:g} V), gravity feed-forward, integrators frozen while an input "
             "saturates. Same FMU interface; a scenario switches with `controller_fmu = \"HeliLQRI\"`.", "",
             _table(["scenario", "controller"] + METRIC_HEADER,
                    [[e.scenario, r.label.split(": ")[1]] + _metrics_cells(r)
                     for e in rep.beyond for r in (e.printed, e.changed, e.lqri) if r is not None]), ""]
    for e in rep.beyond:
        lines += [f"![{e.scenario}]({rep.figures[f'beyond_{e.scenario}']})", ""]
    lines += ["Scenario files: `scenarios/paper_case1.toml`, `plant_mismatch.toml`, `step_setpoints.toml` "
              "(filtered set-point steps), `sensor_realism.toml` (4096 / 8192-count encoders, 1e-4 rad noise, "
              "rates from a 125 rad/s filtered derivative), `gust.toml` (a fan on from 15 s to 25 s). With "
              "quantised sensors the error metrics are those the controller sees (measured angles). Every "
              "run of this report is in [metrics.md](metrics.md) and `metrics.csv`.", ""]
    return lines


def render_report(rep: Reproduction) -> str:
    """``report.md``: every section, figures referenced by file name."""
    lines = [
        "# Reproduction report: adaptive NN control of a 2-DOF helicopter", "",
        "Regenerated by `heli-cosim reproduce` (the report folder `results/reproduction/` and this file). "
        f"{len(rep.rows)} closed-loop runs of 40 s at 1 kHz through the fmpy master, {rep.seconds:.0f} s. "
        f"Metrics after t = 10 s; the claims are checked as: steady RMS tracking error ≤ {CLAIM_RMS_DEG}° on "
        f"both axes, |sat(u)| ≤ {rep.s_max:g} V throughout, and case 1 at least {CLAIM_RATIO:g}× better than "
        "case 2 in steady RMS error on both axes.", ""]
    for section in (_section_cases, _section_scan, _section_ablation, _section_nn, _section_beyond):
        lines += section(rep)
    return "\n".join(lines)


def render_metrics_md(rows: List[Row]) -> str:
    return "# All runs of the reproduction\n\n" + _table(
        ["run", "scenario", "controller", "changes"] + METRIC_HEADER,
        [[r.label, r.scenario, r.controller, r.changes] + _metrics_cells(r) for r in rows]) + "\n"


def render_metrics_csv(rows: List[Row]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\r\n")
    keys = list(rows[0].metrics["pitch"]) if rows else []
    w.writerow(["label", "scenario", "controller", "changes", "complete", "status", "error"]
               + [f"{a}_{k}" for a in AXES for k in keys])
    for r in rows:
        w.writerow([r.label, r.scenario, r.controller, r.changes, r.result.complete, r.result.status.value,
                    r.result.error or ""] + [r.metrics[a][k] for a in AXES for k in keys])
    return buf.getvalue()
