"""The reproduction report as text: a pure function of a
:class:`~.records.Reproduction`.  Every number comes from the record; an
explanatory sentence is printed only when the measurement it states holds."""

from __future__ import annotations

import csv
import io
import math
from typing import List, Optional

from .records import AXES, CLAIM_RATIO, CLAIM_RMS_DEG, Reproduction, Row

__all__ = ["render_report", "render_metrics_md", "render_metrics_csv", "render_nn_csv", "METRIC_HEADER"]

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
    lines = ["## 4. When does the NN help?", "", "### 4a. One factor at a time", "",
             "Where the NN has the most to do: no observer (the NN is the only compensation), the changed "
             "parameters, the mismatched plant; one NN design parameter at a time, NN on against NN off "
             "(section 4b crosses them):", "",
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
        text += (" Over this one-factor study, the NN does not measurably reduce the tracking "
                 f"error: its term F⁻¹ŴᵀH has an RMS of {ev.nn[0]:.2g} rad/s² on pitch and {ev.nn[1]:.2g} rad/s² "
                 f"on yaw after the settle time, {100 * ev.nn[0] / ev.disturbance[0]:.2g} % and "
                 f"{100 * ev.nn[1] / ev.disturbance[1]:.2g} % of the RMS external disturbance alone "
                 f"({ev.disturbance[0]:.2g} and {ev.disturbance[1]:.2g} rad/s²).")
    return lines + [text, ""]


def _share(x: Optional[float]) -> str:
    return "-" if x is None else f"{100 * x:.3g} %"


def _section_nn_joint(rep: Reproduction) -> List[str]:
    study = rep.nn_joint
    if study is None:
        return []
    g = study.grid
    rows = study.rows
    searched = ", ".join(f"{k.split('.')[-1]} ∈ {{{', '.join(f'{v:g}' for v in vals)}}}" for k, vals in g.items())
    lines = ["### 4b. Γw × σ1 × nodes × width, crossed", "",
             f"Searched: {searched}, every combination ({len(rows) // max(1, len(study.setups))} designs), on "
             f"{len(study.setups)} setups: " + "; ".join(
                 f"`{name}` ({file}.toml{', ' + ', '.join(f'{k} = {v}' for k, v in ctrl.items()) if ctrl else ''}"
                 f"{', mismatched plant' if mm else ''})" for name, (file, ctrl, mm) in study.setups.items())
             + f". {len(rows)} runs with the NN on through the sweep engine on dask, each against the same setup "
               "with the NN off; the table is [nn_study.csv](nn_study.csv), one row per design and setup.", ""]
    if "nn_heatmap" in rep.figures:
        lines += [f"![NN error reduction over Γw × σ1]({rep.figures['nn_heatmap']})", ""]
    table = []
    for setup in study.setups:
        mine = [r for r in rows if r["setup"] == setup]
        ok = [r for r in mine if r["reduction_pitch"] is not None]
        failed = len(mine) - len(ok)
        if not ok:
            table.append([setup, "-", "-", "-", "-", str(failed)])
            continue
        best = max(ok, key=lambda r: r["reduction_pitch"])
        design = f"Γw = {best['Gamma_w']:g}, σ1 = {best['sigma_1']:g}, {best['nn_nodes']} nodes, width {best['nn_width']:g}"
        big = sum(r["reduction_pitch"] >= 0.1 for r in ok)
        table.append([setup, design, f"{_share(best['reduction_pitch'])} / {_share(best['reduction_yaw'])}",
                      f"{best['rms_pitch_deg']:.3g} / {best['rms_pitch_nn_off_deg']:.3g}",
                      f"{big} of {len(ok)}", str(failed)])
    lines += [_table(["setup", "largest pitch reduction at", "reduction p / y", "pitch RMS NN on / off [deg]",
                      "designs with ≥ 10 % pitch reduction", "designs that diverged or failed"], table), ""]
    ok = [r for r in rows if r["reduction_pitch"] is not None]
    findings = []
    if ok:
        best = max(ok, key=lambda r: r["reduction_pitch"])
        findings.append(f"Over the whole searched space the largest reduction of the pitch error is "
                        f"{_share(best['reduction_pitch'])} (`{best['setup']}`, Γw = {best['Gamma_w']:g}, "
                        f"σ1 = {best['sigma_1']:g}, {best['nn_nodes']} nodes, width {best['nn_width']:g}); the median "
                        f"over all designs and setups is {_share(sorted(r['reduction_pitch'] for r in ok)[len(ok) // 2])}.")
        for setup in study.setups:
            findings.append(_region_sentence(setup, [r for r in ok if r["setup"] == setup]))
    bad = [r for r in rows if r["reduction_pitch"] is None]
    if bad:
        findings.append(f"{len(bad)} designs diverged or failed, all with Γw ≥ {min(r['Gamma_w'] for r in bad):g} "
                        f"(σ1 from {min(r['sigma_1'] for r in bad):g} to {max(r['sigma_1'] for r in bad):g}).")
    lines += ["Measured, in the searched space only: " + " ".join(findings), ""]
    return lines + _section_nn_costs(rep)


def _region_sentence(setup: str, rows) -> str:
    """Where in Γw × σ1 the NN halves the pitch error, for one setup, and
    where it makes it worse."""
    if not rows:
        return f"`{setup}`: no design finished."
    half = [r for r in rows if r["reduction_pitch"] >= 0.5]
    worse = [r for r in rows if r["reduction_pitch"] < -0.1]
    text = f"`{setup}`: "
    if half:
        g, sg = min(r["Gamma_w"] for r in half), max(r["sigma_1"] for r in half)
        box = [r for r in rows if r["Gamma_w"] >= g and r["sigma_1"] <= sg]
        text += (f"the NN at least halves the pitch error in {len(half)} of {len(rows)} finished designs, all with "
                 f"Γw ≥ {g:g} and σ1 ≤ {sg:g} ({len(half)} of the {len(box)} finished designs in that box)")
    else:
        best = max(r["reduction_pitch"] for r in rows)
        text += f"the NN never halves the pitch error (best {_share(best)})"
    if worse:
        text += (f"; it makes the error more than 10 % worse in {len(worse)} designs (up to "
                 f"{1 - min(r['reduction_pitch'] for r in worse):.3g}× the NN-off error)")
    return text + "."


def _section_nn_costs(rep: Reproduction) -> List[str]:
    lines: List[str] = []
    c = rep.nn_costs
    if c is not None:
        on, off = c.sensors_on, c.sensors_off
        growth = [c.nn_rms_last[i] / c.nn_rms_first[i] if c.nn_rms_first[i] > 0 else math.nan for i in range(2)]
        d = c.hour.result.data
        lines += ["### 4c. What the best design costs", "",
                  f"The best design of 4b (`{c.setup}`, " + ", ".join(f"{k} = {v:g}" for k, v in c.design.items())
                  + f"; pitch / yaw error reduced by {_share(c.reduction[0])} / {_share(c.reduction[1])}), measured "
                  "where it could hurt:", "",
                  _table(["cost", "NN on", "NN off / reference"], [
                      ["realistic sensors (`sensor_realism.toml`): RMS error p / y [deg]", _pair(on), _pair(off)],
                      ["realistic sensors: RMS sat(u) p / y [V]",
                       f"{_fmt(on.metrics['pitch']['rms_voltage'])} / {_fmt(on.metrics['yaw']['rms_voltage'])}",
                       f"{_fmt(off.metrics['pitch']['rms_voltage'])} / {_fmt(off.metrics['yaw']['rms_voltage'])}"],
                      ["realistic sensors: peak |u| [V]", _fmt(on.peak_u), _fmt(off.peak_u)],
                      ["one hour: NN term RMS, last 10 min / first 10 min (p / y)",
                       f"{_fmt(growth[0])} / {_fmt(growth[1])}", "1 = no drift"],
                      ["one hour: RMS error p / y [deg], ran to the end",
                       f"{_pair(c.hour)}, {'yes' if c.hour.result.complete else c.hour.result.status.value}", ""],
                      ["one hour: peak |u| [V]", _fmt(c.hour.peak_u), f"S_max = {rep.s_max:g}"],
                  ]), ""]
        if len(d) == 0:
            lines += ["(The one-hour run recorded nothing.)", ""]
    return lines


def _section_beyond(rep: Reproduction) -> List[str]:
    lines = ["## 5. Scenarios beyond the paper: tuned NN against tuned LQR + integral", "",
             "Four controllers on every scenario: the NN controller with the printed parameters, with the "
             "smallest change of section 2, and with its defaults (**NN tuned**: the best-scoring design of "
             "`scenarios/tuning/nn_robust.toml` that holds all 100 plants of the ±20 % robustness sweep); and "
             "`HeliLQRI` with its defaults "
             "(**LQR+I tuned**: the best design of `scenarios/tuning/lqri_robust.toml`, the same scenarios, "
             "plants, objective and budget). HeliLQRI is LQR with integral action on the angles, designed on the "
             "linearisation at θ = 0 from its nominal parameters, with gravity feed-forward and integrators frozen "
             "while an input saturates. The figures overlay the two tuned controllers.", "",
             _table(["scenario", "controller"] + METRIC_HEADER,
                    [[e.scenario, r.label.split(": ")[1]] + _metrics_cells(r)
                     for e in rep.beyond for r in (e.printed, e.changed, e.tuned, e.lqri) if r is not None]), ""]
    wins = [(e.scenario, e.tuned, e.lqri) for e in rep.beyond if e.tuned is not None]
    if wins:
        better = [sc for sc, t, q in wins if all(t.steady(a) < q.steady(a) for a in AXES)]
        worse = [sc for sc, t, q in wins if all(t.steady(a) > q.steady(a) for a in AXES)]
        lines += [f"Tuned against tuned: the NN controller has the smaller steady RMS error on both axes in "
                  f"{len(better)} of {len(wins)} scenarios ({', '.join(better) or 'none'}), the LQR+I in "
                  f"{len(worse)} ({', '.join(worse) or 'none'}); the rest split by axis.", ""]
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
        f"{len(rep.rows)} closed-loop runs at 1 kHz through the fmpy master (40 s each, one of an hour)"
        + (f" and {len(rep.nn_joint.rows) + len(rep.nn_joint.setups)} runs of the joint NN study on dask"
           if rep.nn_joint is not None else "") + f", {rep.seconds:.0f} s. "
        f"Metrics after t = 10 s; the claims are checked as: steady RMS tracking error ≤ {CLAIM_RMS_DEG}° on "
        f"both axes, |sat(u)| ≤ {rep.s_max:g} V throughout, and case 1 at least {CLAIM_RATIO:g}× better than "
        "case 2 in steady RMS error on both axes.", ""]
    for section in (_section_cases, _section_scan, _section_ablation, _section_nn, _section_nn_joint,
                    _section_beyond):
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


def render_nn_csv(rows) -> str:
    """``nn_study.csv``: one row per design and setup (errors in degrees)."""
    from .nn_study import COLUMNS
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow(["" if r[c] is None else (f"{r[c]:.6g}" if isinstance(r[c], float) else r[c]) for c in COLUMNS])
    return buf.getvalue()
