"""Robust tuning with Optuna, trials evaluated in parallel on dask.distributed.

One Optuna optimiser runs on each worker; all share one study through
optuna-integration's ``DaskStorage`` over a journal file in the output
folder, so an interrupted tune resumes from that file.  A trial runs every
scenario of the tuning file on every plant sample (in its worker, on the
worker's cached FMU instances) and scores the worst steady RMS tracking
error [deg] over them, plus ``effort_weight`` times the largest RMS applied
voltage [V]; a run that diverges or fails scores ``failed_score`` and is
recorded with its reason: a data point, never the end of the study.
"""

from __future__ import annotations

import copy
import math
import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional

import warnings

from ..metrics import compute_metrics
from ..scenario import parse_scenario
from .spec import TuneSpec

__all__ = ["Objective", "run_tune", "STUDY_FILE", "evaluate"]

STUDY_FILE = "study.journal"


def evaluate(spec_payload: Dict[str, Any], fmu_blobs: Mapping[str, bytes], controller: Dict[str, Any]) -> Dict[str, Any]:
    """Score one controller design on this worker: every scenario on every plant."""
    import numpy as np
    from ..sweep.execution import _worker_master
    master = _worker_master(fmu_blobs, spec_payload["controller_fmu"])
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a diverging design's overflow is a score, not a warning
        return _evaluate(spec_payload, master, controller)


def _evaluate(spec_payload, master, controller) -> Dict[str, Any]:
    started = time.perf_counter()
    runs, worst, effort = 0, 0.0, 0.0

    def outcome(status: str, reason: str = "", score: Optional[float] = None) -> Dict[str, Any]:
        ok = status == "ok" and score is not None and math.isfinite(score)
        if status == "ok" and not ok:
            status, reason = "failed", "the score is not finite"
        return {"score": score if ok else spec_payload["failed_score"], "status": status, "reason": reason[:300],
                "runs": runs, "worst_rms_deg": worst if ok else None, "effort_v": effort if ok else None,
                "seconds": time.perf_counter() - started}

    for label, data, folder in spec_payload["scenarios"]:
        for k, plant in enumerate(spec_payload["plants"]):
            d = copy.deepcopy(data)
            d["controller_fmu"] = spec_payload["controller_fmu"]
            d["controller"] = {**d.get("controller", {}), **controller}
            d["plant"] = {**d.get("plant", {}), **plant}
            d.setdefault("simulation", {})["angle_limit"] = spec_payload["angle_limit"]
            try:
                scenario = parse_scenario(d, f"{label} (plant {k})", Path(folder), label)
                result = master.run(scenario)
            except Exception as exc:  # a refused design is a data point
                return outcome("failed", f"{label}, plant {k}: {type(exc).__name__}: {exc}")
            runs += 1
            m = compute_metrics(result.data, scenario.settle_time)
            if not result.complete or m["pitch"]["rms_error"] is None:
                return outcome(result.status.value, f"{label}, plant {k}: {result.error}")
            worst = max(worst, math.degrees(max(m["pitch"]["rms_error"], m["yaw"]["rms_error"])))
            effort = max(effort, m["pitch"]["rms_voltage"], m["yaw"]["rms_voltage"])
    return outcome("ok", score=worst + spec_payload["effort_weight"] * effort)


class Objective:
    """The Optuna objective: suggest the design, evaluate it, keep the details
    as user attributes of the trial."""

    def __init__(self, spec_payload: Dict[str, Any], fmu_blobs):
        self.spec = spec_payload
        self.blobs = fmu_blobs

    def design(self, trial) -> Dict[str, Any]:
        controller = {}
        for x in self.spec["parameters"]:
            if x["kind"] == "choice":
                value = trial.suggest_categorical(x["name"], list(x["choices"]))
            elif x["kind"] == "int":
                value = trial.suggest_int(x["name"], int(x["low"]), int(x["high"]), log=x["log"])
            else:
                value = trial.suggest_float(x["name"], x["low"], x["high"], log=x["log"])
            controller.update({k: value for k in x["keys"]})
        return controller

    def __call__(self, trial) -> float:
        out = evaluate(self.spec, self.blobs, self.design(trial))
        for key in ("status", "reason", "runs", "worst_rms_deg", "effort_v", "seconds"):
            trial.set_user_attr(key, out[key])
        return out["score"]


def payload(spec: TuneSpec, plants: List[Dict[str, float]], angle_limit: float) -> Dict[str, Any]:
    """What a worker needs of the spec (plain data, picklable)."""
    return {"controller_fmu": spec.controller_fmu, "angle_limit": angle_limit,
            "scenarios": [(label, data, str(folder)) for label, data, folder in spec.scenarios],
            "plants": plants, "effort_weight": spec.effort_weight, "failed_score": spec.failed_score,
            "parameters": [x.__dict__ for x in spec.parameters]}


def _sampler(spec: TuneSpec, worker: int):
    import optuna
    seed = spec.seed + worker  # each optimiser its own stream: no two propose the same design
    if spec.sampler == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    return optuna.samplers.TPESampler(seed=seed, multivariate=True, n_startup_trials=min(20, spec.trials // 4 or 1))


def _quiet_optuna() -> None:
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)


def _optimize(study_name: str, storage, spec: TuneSpec, objective: Objective, worker: int) -> int:
    """One optimiser on a worker; runs until the study holds ``spec.trials`` finished trials."""
    import optuna
    _quiet_optuna()
    from optuna.study import MaxTrialsCallback
    from optuna.trial import TrialState
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name=study_name, storage=storage, sampler=_sampler(spec, worker))
    stop = MaxTrialsCallback(spec.trials, states=(TrialState.COMPLETE, TrialState.FAIL))
    if len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.FAIL))) >= spec.trials:
        return 0
    study.optimize(objective, n_trials=spec.trials, callbacks=[stop], catch=(Exception,), gc_after_trial=False)
    return 1


def run_tune(spec: TuneSpec, plants: List[Dict[str, float]], fmu_paths: Mapping[str, Path], out_dir,
             workers: Optional[int] = None, scheduler: Optional[str] = None, angle_limit: float = 2 * math.pi,
             progress: bool = True) -> Dict[str, Any]:
    """Run (or resume) the study in ``out_dir``; write its table, best.toml,
    figures and summary; return the summary."""
    import dask
    import distributed  # noqa: F401  (registers its configuration before dask.config.set below)
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend
    from optuna.trial import TrialState
    from optuna_integration import DaskStorage

    from ..progress import Progress
    from ..sweep.execution import _client, _fmu_blobs
    from .report import write_report

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _quiet_optuna()
    journal = JournalStorage(JournalFileBackend(str(out / STUDY_FILE)))
    study = optuna.create_study(study_name=spec.name, storage=journal, direction="minimize", load_if_exists=True)
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):  # cut off by an interruption
        journal.set_trial_state_values(t._trial_id, TrialState.FAIL)
    done_before = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.FAIL)))
    started = time.perf_counter()
    interrupted, execution = False, 0.0
    if done_before < spec.trials:
        with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
            client, cluster = _client(workers, scheduler)
            try:
                client.run(_quiet_optuna)
                storage = DaskStorage(storage=journal, client=client)
                blobs = _fmu_blobs(fmu_paths)
                objective = Objective(payload(spec, plants, angle_limit), blobs)
                n = max(1, sum(client.nthreads().values()))
                exec_started = time.perf_counter()
                futures = [client.submit(_optimize, spec.name, storage, spec, objective, i, pure=False)
                           for i in range(n)]
                shared = optuna.load_study(study_name=spec.name, storage=storage)
                bar = Progress(progress, delay=0.0)
                try:
                    _wait(futures, shared, spec, bar)
                except KeyboardInterrupt:
                    interrupted = True
                    for f in futures:
                        f.cancel()
                bar.close()
                execution = time.perf_counter() - exec_started
                summary = write_report(spec, shared, plants, out)
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()
    else:
        summary = write_report(spec, study, plants, out)
    summary.update(interrupted=interrupted, trials_before=done_before, wall_time_s=time.perf_counter() - started,
                   execution_wall_time_s=execution)
    import json
    from ..fileio import write_text
    write_text(out / "summary.json", json.dumps(summary, indent=2, default=str))
    return summary


def _wait(futures, study, spec: TuneSpec, bar) -> None:
    """Block until every optimiser ends, redrawing the progress line."""
    from distributed import wait
    from optuna.trial import TrialState
    while True:
        try:
            wait(futures, timeout=1.0, return_when="ALL_COMPLETED")
            finished = True
        except TimeoutError:  # the tick of the progress line
            finished = False
        n = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.FAIL)))
        bar.update(min(n, spec.trials), spec.trials, "trials")
        if finished:
            for f in futures:
                f.result()  # an optimiser's own failure surfaces here
            return
