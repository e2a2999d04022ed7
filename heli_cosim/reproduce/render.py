"""The reproduction report as text: a pure function of a
:class:`~.records.Reproduction`.  Every number comes from the record; what
each section concludes (and every rule or threshold that decides it) comes
from :mod:`.findings`, so an explanatory sentence is printed only when the
finding it states holds.  Prose and tables only."""

from __future__ import annotations

import csv
import io
import math
from typing import Dict, List, Optional

from ..metrics import WINDUP_RATIO
from ..verdict import CHATTER_SHARE, SATURATED_SHARE, WOUND_UP_SHARE
from .findings import (NN_EFFECT, Region, ablation_pairs, case_findings, design_verdicts, fan_findings, grid_runs,
                       margin_category, margin_findings, nn_drift, nn_factor_findings, nn_grid_findings, not_landed,
                       quanser_findings, rig_nn_findings, run_lengths, scan_findings, tuned_against_tuned)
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
    f = case_findings(rep)
    lines = [
        "## 1. The paper's cases with the printed parameters", "",
        "Sec. 4, as `paper_case1.toml` states it: "
        + printed_design_text(getattr(c1.result.scenario, "controller", {}), rep.s_max)
        + "; references x_d = [π/18 sin t, 5π/36 sin t], d(t) = [−0.2 sin t, −0.1 (sin 0.5t + sin 0.2t)].",
        "", _table(["run"] + METRIC_HEADER, [[r.label] + _metrics_cells(r) for r in (c1, c2)]), "",
        f"- Does the tracking error of case 1 converge to a small value? {_yes(cl.steady)} "
        f"(steady RMS {_fmt(c1.steady('pitch'))}° / {_fmt(c1.steady('yaw'))}°).",
        f"- Is |sat(u)| ≤ {rep.s_max:g} V? {_yes(cl.bounded)} (max {_fmt(c1.max_sat)} V and {_fmt(c2.max_sat)} V).",
        f"- Is case 1 better than case 2? {_yes(f.case1_better)}; "
        f"at least {CLAIM_RATIO:g}× better? {_yes(cl.better)}.", "",
        f"![Fig. 2 layout, case 1 printed]({figs['fig2']})", "",
        f"![Fig. 3 layout, case 2 printed]({figs['fig3']})", ""]
    if cl.all:
        return lines
    lines.append("**As printed, case 1 does not reproduce the paper's Fig. 2.**")
    if f.wound_up:
        lines[-1] += (f" The evidence, in the controller's own outputs: u before saturation grows to "
                      f"{_fmt(c1.peak_u)} V, far past S_max, and the observer estimate Ξ̂ grows with it:")
    lines += ["", f"![signals of case 1]({figs['evidence']})", ""]
    if f.starved:
        lines += [
            f"Why: the eigenvalues of P Pᵀ at θ = 0 are {sp.eigenvalues[0]:.4f} and {sp.eigenvalues[1]:.4f}, "
            f"small against γ = {sp.gamma:g}, so (P Pᵀ + γI)⁻¹ P Pᵀ passes only {100 * sp.shares[0]:.0f} % and "
            f"{100 * sp.shares[1]:.0f} % of the commanded acceleration to the plant. The other part, −γv of "
            "(9), is left to the lumped disturbance that the observer estimates; the observer then has to "
            "supply most of the control, through a loop whose gain is that same small share. Under the "
            f"{rep.s_max:g} V saturation the observer keeps integrating the saturation error Δu (nothing in "
            "(18)–(19) stops it), Ξ̂ and u wind up and the loop is lost.", ""]
    if f.case2_tracks:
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
    f = scan_findings(rep)
    best = f.best
    if best is None:
        return lines + ["**No single-parameter change in the scan reproduces every claim.**", ""]
    a, b = best.case1, best.case2
    text = (f"**The smallest change: {best.label} = {best.value:g} instead of {best.printed:g}** (the passing "
            f"value closest to the printed one, in ratio). With it case 1 tracks to {_fmt(a.steady('pitch'))}° / "
            f"{_fmt(a.steady('yaw'))}° RMS, |sat(u)| stays ≤ {_fmt(a.max_sat)} V, and case 2 ({_degrees(b)}) is "
            f"{_fmt(f.worse_by[0])}× and {_fmt(f.worse_by[1])}× "
            "worse: every qualitative claim of Sec. 4 holds.")
    sc = rep.shares_changed
    if f.gamma_explains:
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
    pairs = ablation_pairs(rep)
    if pairs:
        findings = [f"{pl} plant, observer {'on' if obs else 'off'}: NN on {_degrees(on)}, off {_degrees(off)}"
                    for pl, obs, on, off in pairs]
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
    f = nn_factor_findings(rep)
    best = f.best
    if best is None:
        return lines + ["No NN study run completed on both sides.", ""]
    text = (f"With the default NN design the NN reduces the pitch error by {_fmt(100 * f.default_reduction, 3)} %. "
            f"The largest reduction in the study is {_fmt(100 * best.reduction('pitch'), 3)} % "
            f"({best.key}{'' if best.value is None else f' = {best.value:g}'}).")
    ev = f.evidence
    if f.helps:
        text += " The NN measurably reduces the error under these conditions."
    elif ev is not None:
        text += (" Over this one-factor study, the NN does not measurably reduce the tracking "
                 f"error: its term F⁻¹ŴᵀH has an RMS of {ev.nn[0]:.2g} rad/s² on pitch and {ev.nn[1]:.2g} rad/s² "
                 f"on yaw after the settle time, {100 * f.share_of_disturbance[0]:.2g} % and "
                 f"{100 * f.share_of_disturbance[1]:.2g} % of the RMS external disturbance alone "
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
    f = nn_grid_findings(study)
    table = []
    for e in f.setups:
        if e.best is None:
            table.append([e.setup, "-", "-", "-", "-", str(e.failed)])
            continue
        best = e.best
        table.append([e.setup, _nn_design(best), f"{_share(best['reduction_pitch'])} / {_share(best['reduction_yaw'])}",
                      f"{best['rms_pitch_deg']:.3g} / {best['rms_pitch_nn_off_deg']:.3g}",
                      f"{e.large} of {e.finished}", str(e.failed)])
    lines += [_table(["setup", "largest pitch reduction at", "reduction p / y", "pitch RMS NN on / off [deg]",
                      f"designs with ≥ {100 * NN_EFFECT:g} % pitch reduction", "designs that diverged or failed"],
                     table), ""]
    findings = []
    if f.best is not None:
        best = f.best
        findings.append(f"Over the whole searched space the largest reduction of the pitch error is "
                        f"{_share(best['reduction_pitch'])} (`{best['setup']}`, Γw = {best['Gamma_w']:g}, "
                        f"σ1 = {best['sigma_1']:g}, {best['nn_nodes']} nodes, width {best['nn_width']:g}); the median "
                        f"over all designs and setups is {_share(f.median)}.")
        findings += [_region_sentence(r) for r in f.regions]
    if f.failed:
        gamma_from, (sigma_from, sigma_to) = f.failed_ranges
        findings.append(f"{len(f.failed)} designs diverged or failed, all with Γw ≥ {gamma_from:g} "
                        f"(σ1 from {sigma_from:g} to {sigma_to:g}).")
    lines += ["Measured, in the searched space only: " + " ".join(findings), ""]
    return lines + _section_nn_costs(rep)


def _region_sentence(r: Region) -> str:
    """Where in Γw × σ1 the NN halves the pitch error, for one setup, and
    where it makes it worse."""
    if not r.finished:
        return f"`{r.setup}`: no design finished."
    text = f"`{r.setup}`: "
    if r.halves:
        text += (f"the NN at least halves the pitch error in {r.halves} of {r.finished} finished designs, all with "
                 f"Γw ≥ {r.gamma_from:g} and σ1 ≤ {r.sigma_up_to:g} ({r.halves} of the {r.in_box} finished designs "
                 "in that box)")
    else:
        text += f"the NN never halves the pitch error (best {_share(r.best)})"
    if r.worse:
        text += (f"; it makes the error more than {100 * NN_EFFECT:g} % worse in {r.worse} designs (up to "
                 f"{r.worst_ratio:.3g}× the NN-off error)")
    return text + "."


def _section_nn_costs(rep: Reproduction) -> List[str]:
    lines: List[str] = []
    c = rep.nn_costs
    if c is not None:
        on, off = c.sensors_on, c.sensors_off
        growth = nn_drift(c)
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


def _designs_table(rep: Reproduction) -> List[str]:
    lines = ["The designs, each read when the report runs from the one place that holds it:", "",
             _table(["design", "controller FMU", "values", "read from"],
                    [[d.label, d.controller_fmu, _design_values(d), d.source] for d in rep.designs]), ""]
    for new, old in not_landed(rep.designs):
        lines += [f"**{new.label} are the same values as {old.label}**: the rig tuning "
                  f"({new.source.split('`')[1]}) has not landed in the FMUs of this build, so the "
                  f"rows of {new.label} below measure the ideal-tuned design again.", ""]
    return lines


def _section_beyond(rep: Reproduction) -> List[str]:
    lines = ["## 5. Every shipped scenario, every design: tuned against tuned", "",
             "Each scenario file that states conditions only (no design), run with every design passed "
             "explicitly. **NN defaults** and **LQR+I defaults** are the FMUs' defaults, which come from the rig "
             "tunings (the same scenarios, plants, objective and budget; each file's own description: "
             + "; ".join(f"`{d.source.split('`')[1]}`: \"{d.description}\"" for d in rep.designs
                         if d.key in ("nn_rig", "lqri_rig") and d.description) + "). The ideal-tuned "
             "designs were tuned the same way on an ideal plant. HeliLQRI is LQR with integral "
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
    for d in design_verdicts(rep):
        others = _kinds(d.others)
        findings.append(f"{d.label}: verdict *tracks* in {d.tracks} of {d.scenarios} scenarios"
                        + (f"; {others}" if others else "") + ".")
    if findings:
        stops = run_lengths([r for e in rep.beyond for r in e.rows.values()])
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
    """NN defaults against LQR+I defaults (:func:`.findings.tuned_against_tuned`) in words."""
    t = tuned_against_tuned(rep)
    if t is None:
        return []
    text = (f"Tuned against tuned (NN defaults against LQR+I defaults), over the {t.scenarios} scenarios: both track "
            f"in {len(t.both)}")
    if t.both:
        text += (f", and there the NN controller has the smaller steady RMS error on both axes in {len(t.nn_better)} "
                 f"({', '.join(t.nn_better) or 'none'}), the LQR+I in {len(t.lqri_better)} "
                 f"({', '.join(t.lqri_better) or 'none'}), the rest split by axis")
    text += (f"; only the NN defaults track in {len(t.only_nn)} ({', '.join(t.only_nn) or 'none'}), only the LQR+I "
             f"defaults in {len(t.only_lqri)} ({', '.join(t.only_lqri) or 'none'}).")
    return [text]


def _kinds(groups) -> str:
    """``saturates on a, b; wound up on c``: scenarios grouped by verdict kind."""
    return "; ".join(f"{k.replace('_', ' ')} on {', '.join(v)}" for k, v in groups)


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
    found = fan_findings(rep)
    better = found.better
    text = (f"with {f.design.label} on this plant the observer gives the smaller steady RMS error on "
            + ("both axes" if len(better) == 2 else (f"{better[0]} only" if better else "neither axis"))
            + f" ({_degrees(on)} on, {_degrees(off)} off); the verdicts are *{_verdict_cell(on)}* (on) and "
              f"*{_verdict_cell(off)}* (off).")
    claim = "The paper's Sec. 5 claim, that the observer improves tracking under the fan,"
    text += {"holds": f" {claim} holds here.",
             "not_tracking": " The observer lowers the error, but the run with it does not track by the verdict.",
             "one_axis": f" {claim} holds on {better[0]} only for this design on this plant." if better else "",
             "fails": f" {claim} does not hold for this design on this plant."}[found.claim]
    return lines + ["Measured on one design, one plant and one noise realisation: " + text, ""]


def _ms(x: Optional[float]) -> str:
    return "none" if x is None else f"{1000 * x:g} ms"


def _rad(x: Optional[float]) -> str:
    return "none" if x is None else f"{x:g} rad"


def _largest_margin(found, what: str, fmt, edge: str) -> List[str]:
    """The finding naming the largest ``what`` margin and its designs (none when no
    design has a margin); ``edge`` when it is the largest value searched."""
    if found is None:
        return []
    return [f"The largest {what} margin is {fmt(found.value)} ({', '.join(found.designs)})"
            + (f", {edge}" if found.at_edge else "") + "."]


def _cell_text(c: MarginCell) -> str:
    rms = "/".join(_fmt(v, 2) for v in c.rms_deg)
    category = margin_category(c)
    if category == "tracks":
        return f"✓ {rms}"
    if category == "loose":
        return f"RMS {rms}"
    if category == "saturates":
        return f"saturates {_fmt(100 * (c.saturated or 0), 2)} %"
    if category == "chatters":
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
            rows.append((line.design.label, [margin_category(c) for c in cells],
                         None if line.margin is None else scale * line.margin))
        panels.append((title, xlabel, xs, rows))
    if quanser is not None and quanser.lags:
        values = sorted({c.value for l in quanser.lags for c in l.cells})
        rows = [(l.design.label, [margin_category(c) for c in sorted(l.cells, key=lambda c: c.value)],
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
    f = margin_findings(rep)
    lag_lines, noise_lines = f.lag_lines, f.noise_lines
    searched = (f"{len(lag_lines)} designs; thrust lags {', '.join(f'{1000 * x:g}' for x in m.lags)} ms at "
                f"{m.lag_noise:g} rad noise, and noise levels {', '.join(f'{x:g}' for x in m.noises)} rad at a "
                f"{1000 * m.noise_lag:g} ms lag; {m.stop_time:g}-s runs, metrics after t = {m.settle_time:g} s")
    longest = f.usual_length
    lines = ["### 6b. Lag and noise margins of each design", "",
             f"`{m.scenario}.toml`'s plant (its sensors, noise seed and stops), the lag or the noise level set per "
             f"run: {searched}"
             + (f" (shorter than the {longest:g}-s runs elsewhere, so that the grid stays cheap: "
                f"{m.stop_time - m.settle_time:g} s of steady samples per run)" if f.shorter else "")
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
    if f.at_rig is not None:
        findings.append(f"At the rig's own conditions ({1000 * m.noise_lag:g} ms, {m.lag_noise:g} rad) "
                        f"{len(f.at_rig)} of {len(lag_lines)} designs track: {', '.join(f.at_rig) or 'none'}.")
    never = f.nowhere
    if never:
        findings.append(f"{', '.join(never)} track{'s' if len(never) == 1 else ''} nowhere in the grid, not even "
                        "without a lag or without noise.")
    findings += _largest_margin(f.largest_lag, "lag", _ms, "the largest lag searched")
    findings += _largest_margin(f.largest_noise, "noise", _rad, "the largest level searched")
    for label, zero in f.ideal_at_zero:
        findings.append(f"{label} does not track even at {1000 * zero.value:g} ms "
                        f"(*{zero.kind.replace('_', ' ')}*): a design tuned on an ideal plant is not a rig design.")
    if f.printed_nowhere:
        findings.append("The printed design does not track at any lag of the grid: on this plant the paper's "
                        "design does not hold as printed.")
    if findings:
        lines += [f"Measured in the searched space only ({searched}): " + " ".join(findings), ""]
    return lines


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
    f = rig_nn_findings(rep)
    lines += _rig_nn_table(f)
    findings = []
    if f.best is not None:
        best, counts = f.best, f.counts
        findings.append(f"Over the {len(rows)} design-setup pairs, the NN helps in {counts['helps']}, hurts in "
                        f"{counts['hurts']}, makes no measurable difference in {counts['neutral']}, and "
                        f"{counts['diverged']} diverged or failed. The largest pitch reduction is "
                        f"{_share(best['reduction_pitch'])} (`{best['setup']}`, Γw = {best['Gamma_w']:g}, "
                        f"σ1 = {best['sigma_1']:g}, {best['nn_nodes']} nodes, width {best['nn_width']:g}); the median "
                        f"is {_share(f.median)}.")
        findings += [_region_sentence(r) for r in f.regions]
        findings += _own_nn(f.own)
        if f.ideal_best is not None:
            findings.append(f"For comparison, section 4b's best on ideal sensors is {_share(f.ideal_best)}.")
    else:
        findings.append("No NN design finished.")
    lines += ["Measured, in the searched space only: " + " ".join(findings), ""]
    return lines


def _rig_nn_table(f) -> List[str]:
    """6c's table: per setup, the NN off, the best design and the help / hurt counts."""
    table = []
    for e in f.setups:
        off = e.off
        off_cell = (f"{_fmt(off['rms_pitch_nn_off_deg'])} / {_fmt(off['rms_yaw_nn_off_deg'])}, "
                    f"{str(off['verdict_nn_off']).replace('_', ' ')}")
        if e.best is not None:
            best = e.best
            design = _nn_design(best)
            red = f"{_share(best['reduction_pitch'])} / {_share(best['reduction_yaw'])}"
            on_cell = (f"{_fmt(best['rms_pitch_deg'])} / {_fmt(best['rms_yaw_deg'])}, "
                       f"{best['verdict'].replace('_', ' ')}")
        else:
            design = red = on_cell = "-"
        table.append([e.setup, off_cell, design, red, on_cell, str(e.counts["helps"]), str(e.counts["hurts"]),
                      str(e.counts["neutral"]), str(e.counts["diverged"])])
    return [_table(["setup", "NN off: RMS p / y [deg], verdict", "largest pitch reduction at", "reduction p / y",
                  "there, NN on: RMS p / y, verdict", "help", "hurt", "no effect", "diverged"], table), ""]


def _own_nn(own) -> List[str]:
    """The defaults' own NN on the rig (:class:`.findings.OwnNn`) in words."""
    if own is None:
        return []
    return [f"With the defaults' own NN (Γw = {_fmt(own.gamma_w)}, σ1 = {_fmt(own.sigma_1)}; "
            f"section 5's rig_realism run) the steady pitch error is {_fmt(own.pitch_on)}° against "
            f"{_fmt(own.pitch_off)}° with the NN off ({_share(own.reduction)} lower; yaw {_fmt(own.yaw_on)}° against "
            f"{_fmt(own.yaw_off)}°)."]


def _shares_table(q) -> List[str]:
    """Section 7's eigenvalues of P Pᵀ and the shares that reach the plant, per nominal model."""
    t1, qu, qt = q.shares_table1, q.shares_quanser, q.shares_quanser_tuned
    return ["The eigenvalues of P Pᵀ at θ = 0 (P: the input matrix of the controller's nominal model, section 1) "
          "and the share λ / (λ + γ) of the commanded acceleration that reaches the plant:", "",
          _table(["nominal model", "λ1, λ2 of P Pᵀ", "γ", "share λ/(λ+γ)"],
                 [["Table 1", f"{t1.eigenvalues[0]:.3g}, {t1.eigenvalues[1]:.3g}", f"{t1.gamma:g} (printed)",
                   f"{100 * t1.shares[0]:.3g} %, {100 * t1.shares[1]:.3g} %"],
                  ["Quanser", f"{qu.eigenvalues[0]:.3g}, {qu.eigenvalues[1]:.3g}", f"{qu.gamma:g} (printed)",
                   f"{100 * qu.shares[0]:.3g} %, {100 * qu.shares[1]:.3g} %"],
                  ["Quanser", f"{qt.eigenvalues[0]:.3g}, {qt.eigenvalues[1]:.3g}", f"{qt.gamma:g} (tuned)",
                   f"{100 * qt.shares[0]:.4g} %, {100 * qt.shares[1]:.4g} %"]]), ""]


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
    t1, qu = q.shares_table1, q.shares_quanser
    lines += _shares_table(q)
    f = quanser_findings(rep)
    findings = [f"The Quanser rig's smaller eigenvalue is {_fmt(f.eigenvalue_ratio)}× Table 1's."]
    gamma_ok = f.gamma_starves_table1_only
    if gamma_ok:
        findings.append(f"With the printed γ = {qu.gamma:g}, Table 1's plant passes only {100 * t1.shares[0]:.2g} % / "
                        f"{100 * t1.shares[1]:.2g} % of the command (the windup of section 1), the Quanser rig "
                        f"{100 * qu.shares[0]:.3g} % / {100 * qu.shares[1]:.3g} %: on the Quanser rig γ = "
                        f"{qu.gamma:g} does not starve the loop. γ acts only against the eigenvalues of the rig's own "
                        "P Pᵀ: a γ that is small on one rig is large on the other, so it has to be chosen from the "
                        "rig's nominal model, not copied.")
    pl = f.printed_lag
    if pl is not None and pl.outcome == "fails_from":
        findings.append(f"The printed design tracks the Quanser rig with a lag up to {_ms(pl.margin)} and not from "
                        f"{_ms(pl.cell.value)} (*{pl.cell.kind.replace('_', ' ')}*)"
                        + (": there the lag, not γ, is what the printed gains do not survive." if gamma_ok
                           else "."))
    elif pl is not None and pl.outcome == "everywhere":
        findings.append(f"The printed design tracks the Quanser rig at every lag searched (up to "
                        f"{_ms(pl.cell.value)}).")
    elif pl is not None:
        findings.append(f"The printed design does not track the Quanser rig even at {_ms(pl.cell.value)} "
                        f"(*{pl.cell.kind.replace('_', ' ')}*).")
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
    runs = grid_runs(rep)
    stops = run_lengths(rep.rows)
    lines = [
        "# Reproduction report: adaptive NN control of a 2-DOF helicopter", "",
        "Regenerated by `heli-cosim reproduce` (the report folder `results/reproduction/` and this file). "
        f"{len(rep.rows)} closed-loop runs at 1 kHz through the fmpy master ("
        + " and ".join(f"{x:g} s" for x in stops) + " long)"
        + (f" and {runs} runs of the grid studies (sections 4b, 6b, 6c, 7) through the sweep engine on dask"
           if runs else "") + f", {rep.seconds:.0f} s. "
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


def _nn_design(row) -> str:
    """An NN study row's design in words."""
    return f"Γw = {row['Gamma_w']:g}, σ1 = {row['sigma_1']:g}, {row['nn_nodes']} nodes, width {row['nn_width']:g}"
