"""What identification writes: the rig scenario (``RIG.toml``), a tuning file
for it (``RIG_tuning.toml``), the figures and intervals (``RIG.json``), the
report (``RIG.md``) and one figure per log (``RIG_fit_N.png``: measured
against simulated angles and the residuals).  They appear together or not at
all (:class:`~heli_cosim.fileio.StagedFiles`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..fileio import StagedFiles
from ..tomlwrite import dumps
from .fit import Identification
from .model import PARAMETERS, UNITS, Rig

__all__ = ["rig_scenario", "tuning_file", "write_outputs", "summary_json", "short_name"]


def short_name(log: str) -> str:
    """A log's name for a table or a title: the file's name, with its folder for a run's ``results.csv``."""
    path = Path(log)
    return f"{path.parent.name}/{path.name}" if path.name == "results.csv" else path.name

_DESIGN_KEEP = ("S_max",)  # controller keys of the template kept beside the nominal model


def rig_scenario(result: Identification, rig: Rig, template: Mapping[str, Any], name: str,
                 logs: Sequence[str]) -> Dict[str, Any]:
    """The identified rig as a scenario: ``template``'s simulation, references and disturbance; ``[plant]`` the
    estimates, the lag and the sensors and stops as stated; ``[controller]`` the estimates as the nominal
    model (the design stays the FMU's default until ``heli-cosim tune``)."""
    data = {k: v for k, v in template.items() if k in ("simulation", "reference", "disturbance")}
    data = {"name": name,
            "description": f"identified from {', '.join(short_name(x) for x in logs)} (heli-cosim identify)",
            **json.loads(json.dumps(data))}
    plant: Dict[str, Any] = {n: _round(result.estimate[n]) for n in PARAMETERS}
    tplant = dict(template.get("plant", {}) or {})
    plant.update({"theta_0": float(tplant.get("theta_0", 0.0)), "phi_0": float(tplant.get("phi_0", 0.0)),
                  "encoder_counts_pitch": int(rig.counts_pitch), "encoder_counts_yaw": int(rig.counts_yaw),
                  "noise_std": float(rig.noise_std), "noise_seed": int(tplant.get("noise_seed", 7)),
                  "rate_filter_cutoff": float(tplant.get("rate_filter_cutoff", 125.0 if rig.counts_pitch else 0.0)),
                  "V_max": float(rig.v_max)})
    if rig.has_stops:
        plant.update({"pitch_stops": 1, "pitch_min": float(rig.pitch_min), "pitch_max": float(rig.pitch_max)})
    else:
        plant["pitch_stops"] = 0
    controller = {k: v for k, v in (template.get("controller", {}) or {}).items() if k in _DESIGN_KEEP}
    controller.update({f"{n}_nom": _round(result.estimate[n]) for n in PARAMETERS[:10]})
    data["plant"], data["controller"] = plant, controller
    return data


def _round(x: float) -> float:
    """Six significant digits: more than any interval here supports, few enough to read."""
    return float(f"{x:.6g}")


SPREAD_FLOOR = 0.05  # the least relative spread of the tuning's plant samples around the identified values
SPREAD_CAP = 0.5  # and the most: every sample keeps the sign of its parameter
LAG_FLOOR = 0.005  # [s] the least half-width of the tuning's lag range around the identified lag


def tuning_spread(result: Identification) -> Tuple[float, Tuple[float, float]]:
    """How far the tuning's plant samples range around the identified rig: the
    relative spread of the physical parameters, three times the widest 95 %
    half-interval of an estimate but at least SPREAD_FLOOR (the intervals hold
    the log's noise, not what drifts on a rig or a model error), and the lag
    range, the estimate +- three half-intervals but at least LAG_FLOOR, never
    below 0 [s].  The spread is at most SPREAD_CAP, so that every sample keeps
    its parameter's sign."""
    widest = 0.0
    for n in PARAMETERS[:10]:
        if n in result.fixed:
            continue
        lo, hi = result.interval[n]
        widest = max(widest, 0.5 * (hi - lo) / abs(result.estimate[n]))
    tau = result.estimate["thrust_time_constant"]
    if "thrust_time_constant" in result.fixed:
        half = LAG_FLOOR
    else:
        lo, hi = result.interval["thrust_time_constant"]
        half = max(LAG_FLOOR, 1.5 * (hi - lo))
    return min(SPREAD_CAP, max(SPREAD_FLOOR, 3.0 * widest)), (max(0.0, tau - half), tau + half)


def tuning_file(template: Mapping[str, Any], rig_file: str, name: str,
                result: Optional[Identification] = None) -> Dict[str, Any]:
    """A tuning file for the identified rig: ``template`` (a shipped tuning file) pointed at ``rig_file``, its
    first trial the design ``rig_file`` holds (``budget.start = "scenario"``), and with ``result`` its plant
    samples as far around the identified values as :func:`tuning_spread` says, not the template's (which
    stands for a rig nobody measured)."""
    data = json.loads(json.dumps(template))
    data["name"] = name
    data["scenarios"] = [rig_file]
    data.setdefault("budget", {})["start"] = "scenario"  # the first trial: RIG.toml's design, the one to beat
    what = data.get("description", "").split(": ", 1)[-1]
    if result is not None:
        spread, lag = tuning_spread(result)
        plants = data.setdefault("plants", {})
        plants["spread"] = _round(spread)
        plants.setdefault("ranges", {})["thrust_time_constant"] = [_round(lag[0]), _round(lag[1])]
        what = (f"worst of {int(plants.get('samples', 0)) + 1} plants (+-{100 * spread:.3g} %, lag "
                f"{1000 * lag[0]:.3g}-{1000 * lag[1]:.3g} ms around the identified values)")
    data["description"] = f"HeliController on the identified rig {rig_file}: {what}"
    return data


def summary_json(result: Identification, rig: Rig, logs: Sequence[str], options: Mapping[str, Any]) -> Dict:
    """Estimates, intervals, fit figures and the sensitivity spectrum, machine-readable (SI units)."""
    params = {}
    for n in PARAMETERS:
        entry: Dict[str, Any] = {"value": result.estimate[n], "unit": UNITS[n]}
        if n in result.fixed:
            entry["fixed"] = True
        else:
            lo, hi = result.interval[n]
            entry.update({"se_jacobian": result.se_jacobian[n], "se_bootstrap": result.se_bootstrap[n],
                          "ci95": [lo, hi], "start": result.start[n]})
        params[n] = entry
    return _finite({
        "logs": [str(x) for x in logs],
        "rig": {"v_max": rig.v_max, "pitch_min": rig.pitch_min, "pitch_max": rig.pitch_max,
                "encoder_counts_pitch": rig.counts_pitch, "encoder_counts_yaw": rig.counts_yaw},
        "fixed": result.fixed, "parameters": params, "correlation": result.correlation,
        "warnings": result.warnings,
        "fit_percent": {"estimation": result.fit_estimation, "validation": result.fit_validation},
        "residual_rms_rad": result.residual_rms, "noise_floor_rad": result.noise_floor,
        "segments": result.segments, "evaluations": result.nfev,
        "spectrum": result.spectrum, "timings_s": result.timings, "options": dict(options),
    })


def _finite(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer)):
        return _finite(obj.item())
    return obj


def _figure(result: Identification, log: str, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(3, 1, figsize=(11, 8), sharex=True, constrained_layout=True)
    for part, style in (("estimation", "-"), ("validation", "-")):
        for trace in result.traces:
            if trace["log"] != log or trace["part"] != part:
                continue
            t, m, s = trace["time"], trace["measured"], trace["simulated"]
            seg = trace["segment"]
            for k in np.unique(seg):  # one line per segment: each is simulated from its own start
                sel = seg == k
                colour = "tab:green" if part == "validation" else None
                for a in range(2):
                    axs[a].plot(t[sel], np.degrees(m[sel, a]), color="0.6", lw=1.6)
                    axs[a].plot(t[sel], np.degrees(s[sel, a]), color=colour or ("tab:blue", "tab:red")[a], lw=0.8)
                axs[2].plot(t[sel], np.degrees(m[sel, 0] - s[sel, 0]), color="tab:blue", lw=0.5)
                axs[2].plot(t[sel], np.degrees(m[sel, 1] - s[sel, 1]), color="tab:red", lw=0.5)
    axs[0].set_ylabel("pitch [deg]")
    axs[1].set_ylabel("yaw [deg]")
    axs[2].set_ylabel("measured - simulated [deg]")
    axs[2].set_xlabel("time [s]")
    axs[0].set_title(f"{short_name(log)}: measured (grey) and simulated (colour; green: validation, not fitted)",
                     loc="left", fontsize=10)
    for ax in axs:
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=90, format="png")
    plt.close(fig)


def _markdown(result: Identification, summary: Dict, figures: List[str], rig_name: str, tune_name: str) -> str:
    lines = [f"# Identification of {rig_name}", "",
             f"Logs: {', '.join(f'`{x}`' for x in summary['logs'])}. "
             f"Fixed (measured): {', '.join(f'{k} = {v:g}' for k, v in result.fixed.items()) or 'none'}. "
             f"{result.segments['estimation']} segments fitted, {result.segments['validation']} held back; "
             f"{result.nfev} evaluations, {result.timings['total']:.1f} s.", "",
             "| parameter | estimate | unit | s.e. (Jacobian) | s.e. (bootstrap) | 95 % interval |",
             "|---|---|---|---|---|---|"]
    for n in PARAMETERS:
        if n in result.fixed:
            lines.append(f"| {n} | {result.estimate[n]:.6g} | {UNITS[n]} | fixed | fixed | |")
        else:
            lo, hi = result.interval[n]
            lines.append(f"| {n} | {result.estimate[n]:.6g} | {UNITS[n]} | {result.se_jacobian[n]:.3g} | "
                         f"{result.se_bootstrap[n]:.3g} | [{lo:.5g}, {hi:.5g}] |")
    lines += ["", "The interval is the wider of the Jacobian's and the bootstrap's (over segments, which keeps the "
              "correlation of the residuals within a segment).", "", "## Fit (NRMSE, as MATLAB's compare)", "",
              "| log | part | pitch [%] | yaw [%] |", "|---|---|---|---|"]
    for part, table in (("estimation", result.fit_estimation), ("validation", result.fit_validation)):
        for log, fit in table.items():
            lines.append(f"| {short_name(log)} | {part} | {fit['pitch']:.2f} | {fit['yaw']:.2f} |")
    lines += ["", f"Residual RMS {result.residual_rms['pitch']:.3g} / {result.residual_rms['yaw']:.3g} rad "
              f"(pitch / yaw) against a noise floor of {result.noise_floor['pitch']:.3g} / "
              f"{result.noise_floor['yaw']:.3g} rad (the angles about their smoothed course, at least a count's "
              f"quantisation).", ""]
    if result.warnings:
        lines += ["## Warnings", ""] + [f"- {w}" for w in result.warnings] + [""]
    lines += ["## Sensitivity spectrum", "",
              "Eigenvalues of the curvature in relative units (log of each parameter; the lag per 10 ms), each "
              "segment's initial state projected out, and the bootstrap's spread along each direction.", "",
              "| relative eigenvalue | s.e. Jacobian | s.e. bootstrap | parameters involved |", "|---|---|---|---|"]
    for e in result.spectrum:
        lines.append(f"| {e['relative']:.2e} | {e['se_jacobian']:.2e} | {e['se_bootstrap']:.2e} | "
                     f"{', '.join(e['involved'])} |")
    lines += ["", "## Figures", ""] + [f"![fit]({f})" for f in figures] + \
        ["", f"Next: `heli-cosim tune {tune_name}`, then `heli-cosim run OUT/best.toml`.", ""]
    return "\n".join(lines)


def write_outputs(out: Path, result: Identification, rig: Rig, template: Mapping[str, Any],
                  tuning_template: Mapping[str, Any], logs: Sequence[str], options: Mapping[str, Any]) -> Dict:
    """Write RIG.toml, RIG_tuning.toml, RIG.json, RIG.md and the figures as one set; the paths written."""
    out = Path(out)
    stem = out.stem
    paths = {"scenario": out, "tuning": out.with_name(f"{stem}_tuning.toml"), "json": out.with_suffix(".json"),
             "report": out.with_suffix(".md")}
    figures = [out.with_name(f"{stem}_fit_{i + 1}.png") for i in range(len(logs))]
    scenario = rig_scenario(result, rig, template, stem, logs)
    tuning = tuning_file(tuning_template, out.name, f"{stem}_tuning", result)
    summary = summary_json(result, rig, logs, options)
    header = (f"The rig identified by heli-cosim identify from {', '.join(short_name(x) for x in logs)}.\n"
              f"[plant]: the estimates (see {paths['json'].name}, {paths['report'].name}), the lag, the sensors "
              f"and stops as stated;\n[controller]: the same values as the nominal model. Fixed: "
              f"{', '.join(f'{k} = {v:g}' for k, v in result.fixed.items()) or 'none'}.\n"
              f"Every key is documented in scenarios/README.md.")
    with StagedFiles() as staged:
        staged_path = staged.stage(paths["scenario"])
        staged_path.write_text(dumps(scenario, header), encoding="utf-8")
        staged.stage(paths["tuning"]).write_text(
            dumps(tuning, f"Robust tuning of the design for {out.name} (heli-cosim identify wrote it from the "
                          f"shipped quanser_2dof tuning file).\nEvery key is documented in "
                          f"scenarios/tuning/README.md."), encoding="utf-8")
        staged.stage(paths["json"]).write_text(json.dumps(summary, indent=2), encoding="utf-8")
        for log, fig in zip(logs, figures):
            _figure(result, log, staged.stage(fig))
        staged.stage(paths["report"]).write_text(
            _markdown(result, summary, [f.name for f in figures], stem, paths["tuning"].name), encoding="utf-8")
        staged.commit()
    paths["figures"] = figures
    return paths
