"""A study's files: ``trials.csv`` (one row per trial), ``best.toml`` (the
first scenario with the best design as its ``[controller]``: runnable with
``heli-cosim run``), ``history.png``, ``importance.png``, ``summary.md`` and
``summary.json``.  Reads the study; runs nothing."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any, Dict, List

from ..fileio import write_text
from ..outcomes import RunStatus
from ..scenario import derive
from ..tomlwrite import dumps
from .spec import BEST_SUFFIX, TuneSpec

__all__ = ["write_report", "TRIALS_NAME", "BEST_NAME"]

TRIALS_NAME, BEST_NAME = "trials.csv", "best.toml"


def _rows(spec: TuneSpec, study) -> List[Dict[str, Any]]:
    from optuna.trial import TrialState
    rows = []
    for t in study.get_trials(deepcopy=False):
        if t.state not in (TrialState.COMPLETE, TrialState.FAIL, TrialState.PRUNED):
            continue
        score = t.value if t.state is TrialState.COMPLETE else None
        row = {"trial": t.number, "state": t.state.name.lower(), "score": score,
               **{x.name: x.choices[0] if x.kind == "fixed" else t.params.get(x.name) for x in spec.parameters},
               **{k: t.user_attrs.get(k) for k in _ATTRIBUTE_COLUMNS}}
        if row["status"] is None:  # cut off by an interruption (or the optimiser itself failed)
            row["status"], row["reason"] = RunStatus.INTERRUPTED.value, "the tune was stopped while this trial ran"
        rows.append(row)
    return rows


_ATTRIBUTE_COLUMNS = ("worst_rms_deg", "saturated_pct", "chatter_v", "peak_v", "effort_v", "status", "reason",
                      "worst_run", "runs", "seconds")


def _design(spec: TuneSpec, params: Dict[str, Any]) -> Dict[str, Any]:
    return {k: params[x.name] for x in spec.parameters for k in x.keys}


def write_report(spec: TuneSpec, study, plants, out: Path) -> Dict[str, Any]:
    from ..plots import plot_tune_history, plot_tune_importance  # heavy
    rows = _rows(spec, study)
    columns = ["trial", "state", "score", *[x.name for x in spec.parameters], *_ATTRIBUTE_COLUMNS]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns)
    w.writeheader()
    for r in rows:
        w.writerow({c: "" if r.get(c) is None else r.get(c) for c in columns})
    write_text(out / TRIALS_NAME, buf.getvalue())
    ok = [r for r in rows if r["status"] == RunStatus.OK.value and r["score"] is not None]
    best = min(ok, key=lambda r: r["score"]) if ok else None
    summary: Dict[str, Any] = {
        "tune": spec.name, "source": str(spec.source), "controller_fmu": spec.controller_fmu,
        "scenarios": [label for label, _, _ in spec.scenarios], "fixed_scenarios": [x[0] for x in spec.fixed],
        "plants": len(plants), "pruner": spec.pruner,
        "runs_per_trial": spec.runs_per_trial, "trials": len(rows), "budget": spec.trials, "sampler": spec.sampler,
        "ok": len(ok), "statuses": {s: sum(r["status"] == s for r in rows) for s in sorted({str(r["status"]) for r in rows})},
        "objective": {"worst steady RMS error [deg] over scenarios x plants x axes": True,
                      **{f"{k}": v for k, v in spec.objective.__dict__.items()}},
        "best": None if best is None else {
            "trial": best["trial"], "score": best["score"],
            **{k: best[k] for k in ("worst_rms_deg", "saturated_pct", "chatter_v", "peak_v", "effort_v",
                                    "worst_run")},
            "controller": _design(spec, {x.name: best[x.name] for x in spec.parameters})},
        "trial_seconds_median": _median([r["seconds"] for r in rows if r["seconds"]]),
    }
    if best is not None:
        label, data, folder = spec.scenarios[0]
        scenario = derive(data, name=f"{spec.name}{BEST_SUFFIX}", controller_fmu=spec.controller_fmu,
                          controller=summary["best"]["controller"], where=f"{spec.source} (best design)",
                          base_dir=Path(folder)).data
        header = (f"The best design of the tuning '{spec.name}' ({spec.source.name}), trial {best['trial']} of "
                  f"{len(rows)}:\nworst steady RMS error {best['worst_rms_deg']:.4g} deg, saturated at most "
                  f"{best['saturated_pct']:.3g} % of the time, over {spec.runs_per_trial} runs per trial.\n"
                  f"Base scenario: {label}.toml (relative paths are relative to {folder}).")
        write_text(out / BEST_NAME, dumps(scenario, header))
    importances = _importances(study)
    summary["importance"] = importances
    write_text(out / "summary.json", json.dumps(summary, indent=2, default=str))
    write_text(out / "summary.md", _markdown(spec, summary))
    if rows:
        plot_tune_history([r["trial"] for r in rows],
                          [r["score"] if r["status"] == RunStatus.OK.value else None for r in rows],
                          out / "history.png", f"{spec.name}: score per trial (failed and pruned trials not drawn)")
    if importances:
        plot_tune_importance(importances, out / "importance.png", f"{spec.name}: parameter importance (PED-ANOVA)")
    return summary


def _median(values):
    values = sorted(v for v in values if v is not None)
    if not values:
        return None
    mid = len(values) // 2
    return values[mid] if len(values) % 2 else 0.5 * (values[mid - 1] + values[mid])


def _importances(study) -> Dict[str, float]:
    import optuna
    from optuna.trial import TrialState
    complete = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
                if t.user_attrs.get("status") == RunStatus.OK.value]
    if len(complete) < 4 or len(complete[0].params) < 2:
        return {}
    try:  # PED-ANOVA: no extra dependency (fANOVA would need scikit-learn)
        return {k: float(v) for k, v in optuna.importance.get_param_importances(
            study, evaluator=optuna.importance.PedAnovaImportanceEvaluator()).items()}
    except Exception:  # too few distinct designs for the evaluator
        return {}


def _markdown(spec: TuneSpec, s: Dict[str, Any]) -> str:
    lines = [f"# Tuning {spec.name}", "", spec.description, "",
             f"{s['trials']} trials ({s['ok']} ok; " + ", ".join(f"{k}: {v}" for k, v in s["statuses"].items())
             + f"), sampler {spec.sampler}, {s['runs_per_trial']} runs per trial "
             f"({len(spec.scenarios)} scenario(s) x {s['plants']} plant(s)"
             + (f" + {len(spec.fixed)} on their own plant" if spec.fixed else "") + "); median trial "
             f"{s['trial_seconds_median'] or 0:.2f} s.", ""]
    if s["best"]:
        b = s["best"]
        lines += [f"Best: trial {b['trial']}, score {b['score']:.4g} (worst steady RMS error {b['worst_rms_deg']:.4g}°, "
                  f"saturated at most {b['saturated_pct']:.3g} % of the time, chatter at most {b['chatter_v']:.3g} V, "
                  f"largest RMS voltage {b['effort_v']:.3g} V; worst run: {b['worst_run']}).", "",
                  "| parameter | value |", "|---|---|"]
        lines += [f"| {k} | {v:.6g} |" if isinstance(v, float) else f"| {k} | {v} |" for k, v in b["controller"].items()]
    if s["importance"]:
        lines += ["", "| parameter | importance (PED-ANOVA) |", "|---|---|"]
        lines += [f"| {k} | {v:.2f} |" for k, v in s["importance"].items()]
    return "\n".join(lines) + "\n"
