"""The reproduction report as text: a pure function of a
:class:`~.records.Reproduction`.  Every number comes from the record; an
explanatory sentence is printed only when the measurement it states holds."""

from __future__ import annotations

import csv
import io
import math
from typing import Dict, List, Optional

from ..metrics import WINDUP_RATIO
from ..verdict import CHATTER_SHARE, SATURATED_SHARE, WOUND_UP_SHARE
from .nn_study import COLUMNS
from .records import (AXES, CLAIM_RATIO, CLAIM_RMS_DEG, RIG_RMS_DEG, Design, MarginCell, MarginLine, Margins,
                      QuanserStudy, Reproduction, Row)

__all__ = ["render_report", "render_metrics_md", "render_metrics_csv", "render_nn_csv", "render_margins_csv",
           "margin_panels", "METRIC_HEADER"]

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


def printed_design_text(controller: Dict[str, object], s_max: float) -> str:
    """The scenario's ``[controller]`` table as one sentence: the design values
    in the file's order, S_max [V] with its unit, the switches as TOML spells
    them (``k1_pitch = 15, …, S_max = 24 V, use_observer = true``)."""
    values = [f"{k} = {v:g}" for k, v in controller.items()
              if isinstance(v, (int, float)) and not isinstance(v, bool) and k != "S_max"]
    switches = [f"{k} = {str(v).lower()}" for k, v in controller.items() if isinstance(v, bool)]
    return ", ".join(values + [f"S_max = {s_max:g} V"] + switches)


def _section_cases(rep: Reproduction) -> List[str]:
    c1, c2, cl = rep.cases.case1, rep.cases.case2, rep.cases.claims
    sp, figs = rep.shares_printed, rep.figures
    lines = [
        "## 1. The paper's cases with the printed parameters", "",
        "Sec. 4, as `paper_case1.toml` states it: "
        + printed_design_text(getattr(c1.result.scenario, "controller", {}), rep.s_max)
        + "; references x_d = [π/18 sin t, 5π/36 sin t], d(t) = [−0.2 sin t, −0.1 (sin 0.5t + sin 0.2t)].",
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
    if c1.peak_u > WINDUP_RATIO * rep.s_max:
        lines[-1] += (f" The evidence, in the controller's own outputs: u before saturation grows to "
                      f"{_fmt(c1.peak_u)} V, far past S_max, and the observer estimate Ξ̂ grows with it:")
    lines += ["", f"![signals of case 1]({figs['evidence']})", ""]
    if max(sp.shares) < 0.5 and c1.peak_u > WINDUP_RATIO * rep.s_max:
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
    for setup, mine in _rows_by_setup(study, rows, keep_empty=True):
        ok = [r for r in mine if r["reduction_pitch"] is not None]
        failed = len(mine) - len(ok)
        if not ok:
            table.append([setup, "-", "-", "-", "-", str(failed)])
            continue
        best = max(ok, key=lambda r: r["reduction_pitch"])
        design = _nn_design(best)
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


def _verdict_cell(r: Row) -> str:
    return r.verdict.kind.replace("_", " ")


def _pct_pair(r: Row, key: str = "saturated_fraction") -> str:
    m = r.metrics
    return " / ".join("-" if m[a][key] is None else _fmt(100 * m[a][key], 3) for a in AXES)


def _v_pair(r: Row, key: str) -> str:
    m = r.metrics
    return " / ".join(_fmt(m[a][key]) for a in AXES)


RIG_HEADER = ["RMS e p / y [deg]", "max e p / y [deg]", "saturated [%] p / y", "chatter [V] p / y", "peak |u| [V]",
              "verdict"]


def _rig_cells(r: Row) -> List[str]:
    return [_pair(r), f"{_fmt(r.max_deg('pitch'))} / {_fmt(r.max_deg('yaw'))}", _pct_pair(r),
            _v_pair(r, "chatter"), _fmt(r.worst("peak_abs_u")), _verdict_cell(r)]


def _design_values(d: Design) -> str:
    keys = [k for k in d.controller if k not in ("S_max", "use_observer", "use_nn")]
    return ", ".join(f"{k} = {_fmt(float(d.controller[k]), 3)}" for k in keys)


def _same_design(a: Design, b: Design) -> bool:
    """The two designs set the same values on the keys they share, and share every key of ``a``."""
    return all(k in b.controller and math.isclose(float(v), float(b.controller[k]), rel_tol=1e-9)
               for k, v in a.controller.items())


def _designs_table(rep: Reproduction) -> List[str]:
    lines = ["The designs, each read when the report runs from the one place that holds it:", "",
             _table(["design", "controller FMU", "values", "read from"],
                    [[d.label, d.controller_fmu, _design_values(d), d.source] for d in rep.designs]), ""]
    by = {d.key: d for d in rep.designs}
    for new, old in (("nn_rig", "nn_ideal"), ("lqri_rig", "lqri_ideal")):
        if new in by and old in by and _same_design(by[new], by[old]):
            lines += [f"**{by[new].label} are the same values as {by[old].label}**: the rig tuning "
                      f"({by[new].source.split('`')[1]}) has not landed in the FMUs of this build, so the "
                      f"rows of {by[new].label} below measure the ideal-tuned design again.", ""]
    return lines


def _section_beyond(rep: Reproduction) -> List[str]:
    lines = ["## 5. Every shipped scenario, every design: tuned against tuned", "",
             "Each scenario file that states conditions only (no design), run with every design passed "
             "explicitly. **NN defaults** and **LQR+I defaults** are the FMUs' defaults, which come from the rig "
             "tunings (the same scenarios, plants, objective and budget; each file's own description: "
             + "; ".join(f"`{d.source.split('`')[1]}`: \"{d.description}\"" for d in rep.designs
                         if d.key in ("nn_rig", "lqri_rig") and d.description) + "). The ideal-tuned "
             "designs are the previous release's defaults, tuned on an ideal plant. HeliLQRI is LQR with integral "
             "action on the angles, designed on the linearisation at θ = 0 from its nominal parameters, with "
             "gravity feed-forward and integrators frozen while an input saturates.", ""]
    lines += _designs_table(rep)
    header = ["scenario", "design"] + RIG_HEADER
    lines += [_table(header, [[e.scenario, r.label.split(": ")[-1]] + _rig_cells(r)
                              for e in rep.beyond for r in e.rows.values()]), ""]
    lines += [f"Verdicts as `heli-cosim run` prints them (`heli_cosim/verdict.py`): *saturates* when the applied "
              f"voltage sits at ±S_max in more than {100 * SATURATED_SHARE:g} % of the steady samples, *chatters* when "
              f"it jumps by more than {CHATTER_SHARE:g} S_max RMS between recorded samples, *wound up* when |u| "
              f"exceeds {WINDUP_RATIO:g} times S_max in more than {100 * WOUND_UP_SHARE:g} % of them.", ""]
    findings = _tuned_against_tuned(rep)
    for key in ("nn_rig", "lqri_rig", "nn_ideal", "lqri_ideal", "gamma", "printed"):
        rows = [(e.scenario, e.rows[key]) for e in rep.beyond if key in e.rows]
        if not rows:
            continue
        label = rows[0][1].label.split(": ")[-1]
        tracks = [sc for sc, r in rows if r.verdict.kind == "tracks"]
        others = _kinds([(sc, r.verdict.kind) for sc, r in rows if r.verdict.kind != "tracks"])
        findings.append(f"{label}: verdict *tracks* in {len(tracks)} of {len(rows)} scenarios"
                        + (f"; {others}" if others else "") + ".")
    if findings:
        stops = sorted({r.result.scenario.stop_time for e in rep.beyond for r in e.rows.values()
                        if r.result.scenario is not None})
        lines += [f"Measured on these scenarios only ({' / '.join(f'{x:g}' for x in stops)}-s runs, the files' own "
                  "plants and sensors, one noise realisation): " + " ".join(findings), ""]
    for e in rep.beyond:
        if f"beyond_{e.scenario}" in rep.figures:
            lines += [f"![{e.scenario}]({rep.figures[f'beyond_{e.scenario}']})", ""]
    lines += ["Scenario files: `scenarios/paper_references.toml` (the paper's references and disturbance, Table 1 "
              "plant), `plant_mismatch.toml`, `step_setpoints.toml` (filtered set-point steps), "
              "`sensor_realism.toml` (4096 / 8192-count encoders, 1e-4 rad noise, rates from a 125 rad/s filtered "
              "derivative), `gust.toml` (a fan on from 15 s to 25 s), `rig_realism.toml`, `rig_steps.toml` and "
              "`rig_fan.toml` (the rig-like plant of section 6 with the paper's references, the steps and the "
              "fan). With quantised sensors the error metrics are those the controller sees (measured angles). "
              "Every run of this report is in [metrics.md](metrics.md) and `metrics.csv`.", ""]
    return lines


def _tuned_against_tuned(rep: Reproduction) -> List[str]:
    """NN defaults against LQR+I defaults: the errors compared where both track
    (a wound-up loop's small error is no win), and where only one does."""
    pairs = [(e.scenario, e.rows["nn_rig"], e.rows["lqri_rig"]) for e in rep.beyond
             if "nn_rig" in e.rows and "lqri_rig" in e.rows]
    if not pairs:
        return []
    both = [(sc, t, q) for sc, t, q in pairs if t.verdict.kind == q.verdict.kind == "tracks"]
    better = [sc for sc, t, q in both if all(t.steady(a) < q.steady(a) for a in AXES)]
    worse = [sc for sc, t, q in both if all(t.steady(a) > q.steady(a) for a in AXES)]
    only_nn = [sc for sc, t, q in pairs if t.verdict.kind == "tracks" != q.verdict.kind]
    only_lq = [sc for sc, t, q in pairs if q.verdict.kind == "tracks" != t.verdict.kind]
    text = (f"Tuned against tuned (NN defaults against LQR+I defaults), over the {len(pairs)} scenarios: both track in "
            f"{len(both)}")
    if both:
        text += (f", and there the NN controller has the smaller steady RMS error on both axes in {len(better)} "
                 f"({', '.join(better) or 'none'}), the LQR+I in {len(worse)} ({', '.join(worse) or 'none'}), the "
                 "rest split by axis")
    text += (f"; only the NN defaults track in {len(only_nn)} ({', '.join(only_nn) or 'none'}), only the LQR+I "
             f"defaults in {len(only_lq)} ({', '.join(only_lq) or 'none'}).")
    return [text]


def _kinds(pairs) -> str:
    """``saturates on a, b; wound up on c``: scenarios grouped by verdict kind."""
    groups = {}
    for sc, kind in pairs:
        groups.setdefault(kind, []).append(sc)
    return "; ".join(f"{k.replace('_', ' ')} on {', '.join(v)}" for k, v in groups.items())


def _rig_plant(rep: Reproduction) -> str:
    """The rig-like plant in words, from the fan run's scenario."""
    if rep.fan is None:
        return "the rig-like plant"
    p = rep.fan.observer_on.result.scenario.plant
    parts = []
    if "encoder_counts_pitch" in p:
        parts.append(f"encoders of {p['encoder_counts_pitch']} / {p.get('encoder_counts_yaw', '-')} counts")
    if "noise_std" in p:
        parts.append(f"{p['noise_std']:g} rad angle noise (seed {p.get('noise_seed', '-')})")
    if "rate_filter_cutoff" in p:
        parts.append(f"rates from a {p['rate_filter_cutoff']:g} rad/s filtered derivative")
    if "thrust_time_constant" in p:
        parts.append(f"a {1000 * p['thrust_time_constant']:g} ms first-order thrust lag")
    if p.get("pitch_stops"):
        parts.append(f"pitch stops at {p.get('pitch_min', '-'):g} / {p.get('pitch_max', '-'):g} rad")
    return "Table 1's dynamics with " + ", ".join(parts)


def _section_rig(rep: Reproduction) -> List[str]:
    lines = ["## 6. The paper's Sec. 5 on a rig-like plant", "",
             f"The paper's evidence is an experiment on the Quanser rig (Sec. 5, Figs. 5–6: observer on and off, a "
             f"fan as the disturbance). Here the rig is simulated: {_rig_plant(rep)} (`rig_realism.toml`, "
             "`rig_fan.toml`).", ""]
    lines += _section_fan(rep) + _section_margins(rep) + _section_rig_nn(rep)
    return lines


def _section_fan(rep: Reproduction) -> List[str]:
    f = rep.fan
    if f is None:
        return []
    on, off = f.observer_on, f.observer_off
    sc = on.result.scenario
    lines = ["### 6a. The fan experiment, observer on against observer off", "",
             f"`rig_fan.toml`: the paper's references, a fan from 15 s to 25 s (the gust of `gust.toml`), "
             f"{sc.stop_time:g}-s runs, metrics after t = {sc.settle_time:g} s; {f.design.label} "
             f"({_design_values(f.design)}), `use_observer` true and false.", "",
             _table(["run"] + RIG_HEADER, [[r.label.split(": ")[-1]] + _rig_cells(r) for r in (on, off)]), "",
             f"![Fig. 5 layout: observer on]({rep.figures['fig5']})", "",
             f"![Fig. 6 layout: observer off]({rep.figures['fig6']})", "",
             f"![observer on against off]({rep.figures['fan_compare']})", ""]
    better = [a for a in AXES if on.steady(a) < off.steady(a)]
    text = (f"with {f.design.label} on this plant the observer gives the smaller steady RMS error on "
            + ("both axes" if len(better) == 2 else (f"{better[0]} only" if better else "neither axis"))
            + f" ({_degrees(on)} on, {_degrees(off)} off); the verdicts are *{_verdict_cell(on)}* (on) and "
              f"*{_verdict_cell(off)}* (off).")
    claim = "The paper's Sec. 5 claim, that the observer improves tracking under the fan,"
    if len(better) == 2 and on.verdict.kind == "tracks":
        text += f" {claim} holds here."
    elif len(better) == 2:
        text += " The observer lowers the error, but the run with it does not track by the verdict."
    elif better:
        text += f" {claim} holds on {better[0]} only for this design on this plant."
    else:
        text += f" {claim} does not hold for this design on this plant."
    return lines + ["Measured on one design, one plant and one noise realisation: " + text, ""]


def _ms(x: Optional[float]) -> str:
    return "none" if x is None else f"{1000 * x:g} ms"


def _rad(x: Optional[float]) -> str:
    return "none" if x is None else f"{x:g} rad"


def _largest_margin(lines: List[MarginLine], what: str, fmt, largest_searched: float, edge: str) -> List[str]:
    """The finding naming the largest ``what`` margin among ``lines`` and its
    designs (none when no design has a margin); ``edge`` when it is the
    largest value searched."""
    with_margin = [l for l in lines if l.margin is not None]
    if not with_margin:
        return []
    top = max(l.margin for l in with_margin)
    best = [l.design.label for l in with_margin if l.margin == top]
    return [f"The largest {what} margin is {fmt(top)} ({', '.join(best)})"
            + (f", {edge}" if math.isclose(top, largest_searched) else "") + "."]


def _category(c: MarginCell) -> str:
    if c.tracks:
        return "tracks"
    if c.kind == "tracks":
        return "loose"
    return c.kind if c.kind in ("saturates", "chatters", "wound_up") else "ended"


def _cell_text(c: MarginCell) -> str:
    rms = "/".join(_fmt(v, 2) for v in c.rms_deg)
    if c.tracks:
        return f"✓ {rms}"
    if c.kind == "tracks":
        return f"RMS {rms}"
    if c.kind == "saturates":
        return f"saturates {_fmt(100 * (c.saturated or 0), 2)} %"
    if c.kind == "chatters":
        return f"chatters {_fmt(c.chatter, 2)} V"
    return c.kind.replace("_", " ")


def margin_panels(m: Margins, quanser: Optional[QuanserStudy] = None):
    """The panels of ``margins.png`` (:func:`heli_cosim.plots.plot_margins`)."""
    panels = []
    for variable, xs, xlabel, title in (
            ("lag", [1000 * x for x in m.lags], "thrust lag [ms]", f"{m.scenario}: lag, noise {m.lag_noise:g} rad"),
            ("noise", list(m.noises), "angle noise [rad]", f"{m.scenario}: noise, lag {1000 * m.noise_lag:g} ms")):
        rows = []
        for line in (l for l in m.lines if l.variable == variable):
            cells = sorted(line.cells, key=lambda c: c.value)
            scale = 1000.0 if variable == "lag" else 1.0
            rows.append((line.design.label, [_category(c) for c in cells],
                         None if line.margin is None else scale * line.margin))
        panels.append((title, xlabel, xs, rows))
    if quanser is not None and quanser.lags:
        values = sorted({c.value for l in quanser.lags for c in l.cells})
        rows = [(l.design.label, [_category(c) for c in sorted(l.cells, key=lambda c: c.value)],
                 None if l.margin is None else 1000 * l.margin) for l in quanser.lags]
        panels.append((f"{quanser.printed.scenario}: lag, noise {quanser.lags[0].held:g} rad", "thrust lag [ms]",
                       [1000 * v for v in values], rows))
    return panels


def _line_table(lines: List[MarginLine], values, fmt) -> str:
    return _table(["design"] + [fmt(v) for v in values] + ["margin"],
                  [[l.design.label] + [_cell_text(c) for c in sorted(l.cells, key=lambda c: c.value)]
                   + [fmt(l.margin) if l.margin is not None else "none"] for l in lines])


def _tracks_definition() -> str:
    return (f"A run **tracks** when its verdict is *tracks* (it ran to the end without passing 2π rad, was not wound "
            f"up, its applied voltage sat at ±S_max in at most {100 * SATURATED_SHARE:g} % of the steady samples "
            f"and did not chatter: RMS change of sat(u) between recorded samples ≤ {CHATTER_SHARE:g} S_max) and its "
            f"steady RMS error is at most {RIG_RMS_DEG:g}° on both axes. A design's **margin** is the largest grid "
            "value up to which it tracks at every grid value (none: it does not track at the smallest).")


def _section_margins(rep: Reproduction) -> List[str]:
    m = rep.margins
    if m is None:
        return []
    lag_lines = [l for l in m.lines if l.variable == "lag"]
    noise_lines = [l for l in m.lines if l.variable == "noise"]
    searched = (f"{len(lag_lines)} designs; thrust lags {', '.join(f'{1000 * x:g}' for x in m.lags)} ms at "
                f"{m.lag_noise:g} rad noise, and noise levels {', '.join(f'{x:g}' for x in m.noises)} rad at a "
                f"{1000 * m.noise_lag:g} ms lag; {m.stop_time:g}-s runs, metrics after t = {m.settle_time:g} s")
    stops = [r.result.scenario.stop_time for r in rep.rows if r.result.scenario is not None]
    longest = max(set(stops), key=stops.count) if stops else 0.0  # the usual run length of the report
    lines = ["### 6b. Lag and noise margins of each design", "",
             f"`{m.scenario}.toml`'s plant (its sensors, noise seed and stops), the lag or the noise level set per "
             f"run: {searched}"
             + (f" (shorter than the {longest:g}-s runs elsewhere, so that the grid stays cheap: "
                f"{m.stop_time - m.settle_time:g} s of steady samples per run)" if m.stop_time < longest else "")
             + ". Every run goes through the sweep engine on dask; the table is [margins.csv](margins.csv).", "",
             _tracks_definition(), "",
             _table(["design", f"largest lag (noise {m.lag_noise:g} rad)",
                     f"largest noise (lag {1000 * m.noise_lag:g} ms)", "tracks again above the margin at"],
                    [[l.design.label, _ms(l.margin), _rad(n.margin),
                      ", ".join([f"{1000 * v:g} ms" for v in l.beyond] + [f"{v:g} rad" for v in n.beyond]) or "-"]
                     for l, n in zip(lag_lines, noise_lines)]), "",
             "Each run along the lag (cells: ✓ and the steady RMS p/y in degrees when it tracks, else why not):", "",
             _line_table(lag_lines, m.lags, lambda x: f"{1000 * x:g} ms"), "",
             "Along the noise level:", "",
             _line_table(noise_lines, m.noises, lambda x: f"{x:g} rad"), ""]
    if "margins" in rep.figures:
        lines += [f"![margins]({rep.figures['margins']})", ""]
    findings = []
    at_rig = [l.design.label for l in lag_lines
              if any(c.tracks for c in l.cells if math.isclose(c.value, m.noise_lag))]
    if any(math.isclose(x, m.noise_lag) for x in m.lags):
        findings.append(f"At the rig's own conditions ({1000 * m.noise_lag:g} ms, {m.lag_noise:g} rad) "
                        f"{len(at_rig)} of {len(lag_lines)} designs track: {', '.join(at_rig) or 'none'}.")
    never = [l.design.label for l, n in zip(lag_lines, noise_lines) if not any(c.tracks for c in l.cells + n.cells)]
    if never:
        findings.append(f"{', '.join(never)} track{'s' if len(never) == 1 else ''} nowhere in the grid, not even "
                        "without a lag or without noise.")
    findings += _largest_margin(lag_lines, "lag", _ms, max(m.lags), "the largest lag searched")
    findings += _largest_margin(noise_lines, "noise", _rad, max(m.noises), "the largest level searched")
    ideal = [l for l in lag_lines if l.design.key in ("nn_ideal", "lqri_ideal")]
    for l in ideal:
        zero = min(l.cells, key=lambda c: c.value)
        if not zero.tracks:
            findings.append(f"{l.design.label} does not track even at {1000 * zero.value:g} ms "
                            f"(*{zero.kind.replace('_', ' ')}*): a design tuned on an ideal plant is not a rig design.")
    printed = next((l for l in lag_lines if l.design.key == "printed"), None)
    if printed is not None and printed.margin is None:
        findings.append("The printed design does not track at any lag of the grid: on this plant the paper's "
                        "design does not hold as printed.")
    if findings:
        lines += [f"Measured in the searched space only ({searched}): " + " ".join(findings), ""]
    return lines


def _nn_counts(rows) -> Dict[str, int]:
    """Designs that help, hurt, make no measurable difference, or diverge (see the report's definition)."""
    out = {"helps": 0, "hurts": 0, "neutral": 0, "diverged": 0}
    for r in rows:
        out[_nn_effect(r)] += 1
    return out


NN_EFFECT = 0.1  # |reduction| below this: no measurable effect


def _nn_effect(r) -> str:
    """``diverged`` (did not finish), ``hurts`` (either axis' error more than NN_EFFECT worse, or the
    setup's verdict tracks without the NN and not with it), ``helps`` (pitch at least NN_EFFECT
    better, neither axis worse by more than NN_EFFECT), else ``neutral``."""
    if r["status"] != "ok" or r["reduction_pitch"] is None:
        return "diverged"
    worse_verdict = r.get("verdict_nn_off") == "tracks" and r.get("verdict") != "tracks"
    yaw = r["reduction_yaw"] if r["reduction_yaw"] is not None else 0.0
    if worse_verdict or min(r["reduction_pitch"], yaw) < -NN_EFFECT:
        return "hurts"
    return "helps" if r["reduction_pitch"] >= NN_EFFECT else "neutral"


def _section_rig_nn(rep: Reproduction) -> List[str]:
    study = rep.rig_nn
    if study is None:
        return []
    g, rows = study.grid, study.rows
    searched = ", ".join(f"{k.split('.')[-1]} ∈ {{{', '.join(f'{v:g}' for v in vals)}}}" for k, vals in g.items())
    sim = study.simulation or {}
    length = f"{sim['stop_time']:g}-s runs" if "stop_time" in sim else "the files' 40-s runs"
    n_designs = len(rows) // max(1, len(study.setups))
    mm_text = ", mismatched plant (" + ", ".join(f"{k} = {v:g}" for k, v in rep.mismatch.items()) + ")"
    own = next(iter(study.setups.values()))[1] if study.setups else {}
    lines = ["### 6c. When does the NN help, on the rig?", "",
             f"Section 4b's question with realistic sensors and the lag. Searched: {searched}, every combination "
             f"({n_designs} designs), {length}, on {len(study.setups)} setups, each NN design against the same "
             "setup with the NN off (`use_nn` false); the grid replaces the defaults' own "
             + ", ".join(f"{k.split('.')[-1]} = {_fmt(float(own[k.split('.')[-1]]))}" for k in g
                         if k.split('.')[-1] in own) + ": " + "; ".join(
                 f"`{name}` ({file}.toml, the NN defaults, observer {'on' if ctrl.get('use_observer', True) else 'off'}"
                 f"{mm_text if mm else ''})"
                 for name, (file, ctrl, mm) in study.setups.items())
             + ". The table is [rig_nn_study.csv](rig_nn_study.csv), one row per design and setup.", "",
             f"A design **helps** when the NN lowers the steady pitch RMS error by at least {100 * NN_EFFECT:g} % "
             f"without raising either axis' by more than {100 * NN_EFFECT:g} %; it **hurts** when it raises either "
             "axis' error by more than that, or when the setup tracks with the NN off (verdict) and not with it; "
             "**diverged** counts the runs that did not finish.", ""]
    if "rig_nn_heatmap" in rep.figures:
        lines += [f"![NN error reduction on the rig over Γw × σ1]({rep.figures['rig_nn_heatmap']})", ""]
    table = []
    for setup, mine in _rows_by_setup(study, rows):
        counts = _nn_counts(mine)
        ok = [r for r in mine if r["reduction_pitch"] is not None]
        off = mine[0]
        off_cell = (f"{_fmt(off['rms_pitch_nn_off_deg'])} / {_fmt(off['rms_yaw_nn_off_deg'])}, "
                    f"{str(off['verdict_nn_off']).replace('_', ' ')}")
        if ok:
            best = max(ok, key=lambda r: r["reduction_pitch"])
            design = _nn_design(best)
            red = f"{_share(best['reduction_pitch'])} / {_share(best['reduction_yaw'])}"
            on_cell = (f"{_fmt(best['rms_pitch_deg'])} / {_fmt(best['rms_yaw_deg'])}, "
                       f"{best['verdict'].replace('_', ' ')}")
        else:
            design = red = on_cell = "-"
        table.append([setup, off_cell, design, red, on_cell, str(counts["helps"]), str(counts["hurts"]),
                      str(counts["neutral"]), str(counts["diverged"])])
    lines += [_table(["setup", "NN off: RMS p / y [deg], verdict", "largest pitch reduction at", "reduction p / y",
                      "there, NN on: RMS p / y, verdict", "help", "hurt", "no effect", "diverged"], table), ""]
    ok = [r for r in rows if r["reduction_pitch"] is not None]
    findings = []
    if ok:
        best = max(ok, key=lambda r: r["reduction_pitch"])
        counts = _nn_counts(rows)
        findings.append(f"Over the {len(rows)} design-setup pairs, the NN helps in {counts['helps']}, hurts in "
                        f"{counts['hurts']}, makes no measurable difference in {counts['neutral']}, and "
                        f"{counts['diverged']} diverged or failed. The largest pitch reduction is "
                        f"{_share(best['reduction_pitch'])} (`{best['setup']}`, Γw = {best['Gamma_w']:g}, "
                        f"σ1 = {best['sigma_1']:g}, {best['nn_nodes']} nodes, width {best['nn_width']:g}); the median "
                        f"is {_share(sorted(r['reduction_pitch'] for r in ok)[len(ok) // 2])}.")
        for setup in study.setups:
            findings.append(_region_sentence(setup, [r for r in ok if r["setup"] == setup]))
        findings += _own_nn(rep, study)
        ideal = rep.nn_joint
        ideal_ok = [r for r in ideal.rows if r["reduction_pitch"] is not None] if ideal is not None else []
        if ideal_ok:
            ib = max(r["reduction_pitch"] for r in ideal_ok)
            findings.append(f"For comparison, section 4b's best on ideal sensors is {_share(ib)}.")
    else:
        findings.append("No NN design finished.")
    lines += ["Measured, in the searched space only: " + " ".join(findings), ""]
    return lines


def _own_nn(rep: Reproduction, study) -> List[str]:
    """The defaults' own NN on the rig: section 5's rig_realism run of the
    defaults (NN on) against the `rig` setup's NN-off run (the same scenario,
    design and run length)."""
    setup = study.setups.get("rig")
    run = next((e.rows.get("nn_rig") for e in rep.beyond if e.scenario == "rig_realism"), None)
    off = next((r for r in study.rows if r["setup"] == "rig"), None)
    if setup is None or run is None or off is None or off["rms_pitch_nn_off_deg"] is None:
        return []
    if "stop_time" in (study.simulation or {}) and study.simulation["stop_time"] != run.result.scenario.stop_time:
        return []  # runs of different lengths: no comparison
    if run.verdict.kind != "tracks" or not math.isfinite(run.steady("pitch")):
        return []
    on_p, off_p = run.steady("pitch"), off["rms_pitch_nn_off_deg"]
    own = setup[1]
    return [f"With the defaults' own NN (Γw = {_fmt(float(own['Gamma_w']))}, σ1 = {_fmt(float(own['sigma_1']))}; "
            f"section 5's rig_realism run) the steady pitch error is {_fmt(on_p)}° against {_fmt(off_p)}° with the NN "
            f"off ({_share(1 - on_p / off_p)} lower; yaw {_fmt(run.steady('yaw'))}° against "
            f"{_fmt(off['rms_yaw_nn_off_deg'])}°)."]


def _section_quanser(rep: Reproduction) -> List[str]:
    q = rep.quanser
    if q is None:
        return []
    qs = q.printed.result.scenario
    lines = ["## 7. A second rig: the Quanser 2-DOF Helicopter", "",
             "`scenarios/quanser_2dof.toml`: the classic Quanser 2-DOF Helicopter with the model parameters of "
             "Quanser's reference manual (Table 2), on both the plant and the controller's nominal model, with the "
             f"rig sensors, a {1000 * qs.plant.get('thrust_time_constant', 0.0):g} ms thrust lag and pitch stops "
             f"(the conditions of `rig_realism.toml`). Three {qs.stop_time:g}-s runs: the paper's printed design on "
             "Table 1's plant under those conditions, the printed design on the Quanser rig (with the Quanser nominal "
             "model), and the Quanser-tuned design (`quanser_2dof.toml`'s [controller], from "
             "`scenarios/tuning/quanser_2dof.toml`: "
             + ", ".join(f"{k} = {_fmt(float(v), 3)}" for k, v in q.tuned_design.items()) + ").", "",
             _table(["run"] + RIG_HEADER,
                    [[r.label] + _rig_cells(r) for r in (q.printed_table1, q.printed, q.tuned)]), ""]
    if "quanser" in rep.figures:
        lines += [f"![the Quanser rig]({rep.figures['quanser']})", ""]
    if q.lags:
        values = sorted({c.value for l in q.lags for c in l.cells})
        lines += [f"Over the thrust lag on the Quanser rig (noise {q.lags[0].held:g} rad; the margin runs of 6b: "
                  f"{rep.margins.stop_time:g}-s runs):" if rep.margins else "Over the thrust lag on the Quanser rig:",
                  "", _line_table(q.lags, values, lambda x: f"{1000 * x:g} ms"), ""]
    t1, qu, qt = q.shares_table1, q.shares_quanser, q.shares_quanser_tuned
    lines += ["The eigenvalues of P Pᵀ at θ = 0 (P: the input matrix of the controller's nominal model, section 1) "
              "and the share λ / (λ + γ) of the commanded acceleration that reaches the plant:", "",
              _table(["nominal model", "λ1, λ2 of P Pᵀ", "γ", "share λ/(λ+γ)"],
                     [["Table 1", f"{t1.eigenvalues[0]:.3g}, {t1.eigenvalues[1]:.3g}", f"{t1.gamma:g} (printed)",
                       f"{100 * t1.shares[0]:.3g} %, {100 * t1.shares[1]:.3g} %"],
                      ["Quanser", f"{qu.eigenvalues[0]:.3g}, {qu.eigenvalues[1]:.3g}", f"{qu.gamma:g} (printed)",
                       f"{100 * qu.shares[0]:.3g} %, {100 * qu.shares[1]:.3g} %"],
                      ["Quanser", f"{qt.eigenvalues[0]:.3g}, {qt.eigenvalues[1]:.3g}", f"{qt.gamma:g} (tuned)",
                       f"{100 * qt.shares[0]:.4g} %, {100 * qt.shares[1]:.4g} %"]]), ""]
    findings = []
    ratio = qu.eigenvalues[0] / t1.eigenvalues[0] if t1.eigenvalues[0] > 0 else math.inf
    findings.append(f"The Quanser rig's smaller eigenvalue is {_fmt(ratio)}× Table 1's.")
    gamma_ok = max(t1.shares) < 0.5 < min(qu.shares)  # the printed gamma starves one rig, not the other
    if gamma_ok:
        findings.append(f"With the printed γ = {qu.gamma:g}, Table 1's plant passes only {100 * t1.shares[0]:.2g} % / "
                        f"{100 * t1.shares[1]:.2g} % of the command (the windup of section 1), the Quanser rig "
                        f"{100 * qu.shares[0]:.3g} % / {100 * qu.shares[1]:.3g} %: on the Quanser rig γ = "
                        f"{qu.gamma:g} does not starve the loop. γ acts only against the eigenvalues of the rig's own "
                        "P Pᵀ: a γ that is small on one rig is large on the other, so it has to be chosen from the "
                        "rig's nominal model, not copied.")
    pl = next((l for l in q.lags if l.design.key == "printed"), None)
    if pl is not None:
        cells = sorted(pl.cells, key=lambda c: c.value)
        fail = next((c for c in cells if not c.tracks), None)
        if cells and cells[0].tracks and fail is not None:
            findings.append(f"The printed design tracks the Quanser rig with a lag up to {_ms(pl.margin)} and not from "
                            f"{_ms(fail.value)} (*{fail.kind.replace('_', ' ')}*)"
                            + (": there the lag, not γ, is what the printed gains do not survive." if gamma_ok
                               else "."))
        elif cells and cells[0].tracks:
            findings.append(f"The printed design tracks the Quanser rig at every lag searched (up to "
                            f"{_ms(cells[-1].value)}).")
        elif cells:
            findings.append(f"The printed design does not track the Quanser rig even at {_ms(cells[0].value)} "
                            f"(*{cells[0].kind.replace('_', ' ')}*).")
    findings.append(f"Under the same rig conditions the printed design's verdict is "
                    f"*{_verdict_cell(q.printed_table1)}* on "
                    f"Table 1's plant and *{_verdict_cell(q.printed)}* on the Quanser rig; the Quanser-tuned design's "
                    f"is *{_verdict_cell(q.tuned)}* ({_degrees(q.tuned)}).")
    lines += ["Measured on these two rigs only (nominal plants, one noise realisation): " + " ".join(findings), ""]
    return lines


def _section_runtime(rep: Reproduction) -> List[str]:
    if not rep.timings:
        return []
    return ["## Runtime", "",
            f"Wall time of each study in this run ({rep.seconds:.0f} s in all"
            + (", the grid studies on a local dask cluster" if rep.margins is not None else "") + "):", "",
            _table(["study", "wall time [s]"], [[k, f"{v:.0f}"] for k, v in rep.timings.items()]), ""]


def render_margins_csv(m: Margins, quanser: Optional[QuanserStudy] = None) -> str:
    """``margins.csv``: one row per margin run (errors in degrees)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["scenario", "design", "variable", "value", "held", "status", "verdict", "rms_pitch_deg",
                "rms_yaw_deg", "saturated_pct", "chatter_v", "tracks"])
    lines = list(m.lines) + (list(quanser.lags) if quanser is not None else [])
    for l in lines:
        for c in sorted(l.cells, key=lambda c: c.value):
            w.writerow([l.scenario, l.design.key, l.variable, f"{c.value:g}", f"{l.held:g}", c.status, c.kind,
                        *("" if v is None else f"{v:.6g}" for v in c.rms_deg),
                        "" if c.saturated is None else f"{100 * c.saturated:.6g}",
                        "" if c.chatter is None else f"{c.chatter:.6g}", c.tracks])
    return buf.getvalue()


def render_report(rep: Reproduction) -> str:
    """``report.md``: every section, figures referenced by file name."""
    grid_runs = sum(len(st.rows) + len(st.setups) for st in (rep.nn_joint, rep.rig_nn) if st is not None)
    if rep.margins is not None:
        grid_runs += len({(c.value, l.held, l.variable, l.design.key, l.scenario) for l in rep.margins.lines
                          for c in l.cells}) + sum(len(l.cells) for l in (rep.quanser.lags if rep.quanser else []))
    stops = sorted({r.result.scenario.stop_time for r in rep.rows if r.result.scenario is not None})
    lines = [
        "# Reproduction report: adaptive NN control of a 2-DOF helicopter", "",
        "Regenerated by `heli-cosim reproduce` (the report folder `results/reproduction/` and this file). "
        f"{len(rep.rows)} closed-loop runs at 1 kHz through the fmpy master ("
        + " and ".join(f"{x:g} s" for x in stops) + " long)"
        + (f" and {grid_runs} runs of the grid studies (sections 4b, 6b, 6c, 7) through the sweep engine on dask"
           if grid_runs else "") + f", {rep.seconds:.0f} s. "
        f"Metrics after the settle time (10 s unless stated); the claims are checked as: steady RMS tracking error "
        f"≤ {CLAIM_RMS_DEG}° on both axes, |sat(u)| ≤ {rep.s_max:g} V throughout, and case 1 at least "
        f"{CLAIM_RATIO:g}× better than case 2 in steady RMS error on both axes.", ""]
    if rep.config is not None and rep.config.reduced:
        lines += [f"**Reduced configuration** (`heli-cosim reproduce --reduced`): every run "
                  f"{rep.config.simulation.get('stop_time', 40.0):g} s long with metrics after "
                  f"{rep.config.simulation.get('settle_time', 10.0):g} s, and two-point grids. It checks that "
                  "every study runs; its numbers are not the report's findings.", ""]
    for section in (_section_cases, _section_scan, _section_ablation, _section_nn, _section_nn_joint,
                    _section_beyond, _section_rig, _section_quanser, _section_runtime):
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
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow(["" if r[c] is None else (f"{r[c]:.6g}" if isinstance(r[c], float) else r[c]) for c in COLUMNS])
    return buf.getvalue()


def _rows_by_setup(study, rows, keep_empty: bool = False):
    """(setup, its rows) of an NN study, in the study's order."""
    for setup in study.setups:
        mine = [r for r in rows if r["setup"] == setup]
        if mine or keep_empty:
            yield setup, mine


def _nn_design(row) -> str:
    """An NN study row's design in words."""
    return f"Γw = {row['Gamma_w']:g}, σ1 = {row['sigma_1']:g}, {row['nn_nodes']} nodes, width {row['nn_width']:g}"
