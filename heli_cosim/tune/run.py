"""Robust tuning with Optuna, trials evaluated in parallel on dask.distributed.

One Optuna optimiser runs on each worker; all share one study through
optuna-integration's ``DaskStorage`` over a journal file in the output
folder, so an interrupted tune resumes from that file.  A trial runs every
scenario of the tuning file on every plant sample (in its worker, on the
worker's cached FMU instances) and is scored by the file's
:class:`~heli_cosim.tune.spec.Objective`: the worst steady RMS tracking
error [deg] plus weighted penalties for effort, saturation, chatter and
peak demand, each at its worst over the runs.  A run that diverges or fails
scores ``failed_score`` and is recorded with its reason: a data point,
never the end of the study.

Pruning, through Optuna's pruner interface: after each run the trial reports
its score so far (a running worst case, so it can only grow) at the step
"runs done", and asks its pruner.  ``hopeless`` prunes a trial whose score
can no longer beat the best finished trial (exact: it never stops a trial
that could win); ``median`` also prunes one worse than the median of the
other trials at the same step (Optuna's ``MedianPruner``; a heuristic).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional

import warnings

from ..cluster import connect, fmu_blobs, worker_master
from ..errors import InputError
from ..fileio import FolderLock, claim_folder, write_text
from ..metrics import compute_metrics
from ..outcomes import RunStatus
from ..progress import Progress
from ..scenario import derive
from .report import write_report
from .spec import WORST_KEYS, Objective as Scoring, TuneSpec

__all__ = ["Objective", "run_tune", "STUDY_FILE", "evaluate", "repair_journal", "bind_journal",
           "is_legacy_tune_folder"]

STUDY_FILE = "study.journal"


def evaluate(spec_payload: Dict[str, Any], blobs: Mapping[str, bytes], controller: Dict[str, Any],
             after_run: Optional[Callable[[int, float], bool]] = None) -> Dict[str, Any]:
    """Score one controller design on this worker: every scenario on every
    plant.  ``after_run(runs done, score so far)`` may return True to stop
    (the trial is pruned)."""
    import numpy as np
    master = worker_master(blobs, spec_payload["controller_fmu"], spec_payload["fmi_version"])
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a diverging design's overflow is a score, not a warning
        return _evaluate(spec_payload, master, controller, after_run)


def _evaluate(spec_payload, master, controller, after_run) -> Dict[str, Any]:
    started = time.perf_counter()
    scoring = Scoring(**spec_payload["objective"])
    runs = 0
    worst = dict.fromkeys(WORST_KEYS, 0.0)
    worst_run, by_scenario = "", {}

    def outcome(status: RunStatus, reason: str = "") -> Dict[str, Any]:
        score = scoring.score(worst) if status in (RunStatus.OK, RunStatus.PRUNED) else None
        if status is RunStatus.OK and not (score is not None and math.isfinite(score)):
            status, reason, score = RunStatus.FAILED, "the score is not finite", None
        return {"score": scoring.failed_score if score is None else score, "status": status.value,
                "reason": reason[:300], "runs": runs, "seconds": time.perf_counter() - started,
                "worst_run": worst_run, "rms_deg_by_scenario": by_scenario,
                **{k: (v if score is not None else None) for k, v in worst.items()},
                "worst_rms_deg": worst["rms_deg"] if score is not None else None,
                "saturated_pct": 100.0 * worst["saturated"] if score is not None else None}

    runs_planned = spec_payload["runs"]
    for label, data, folder, plant, k, target in runs_planned:
        where = f"{label}, plant {k}" if k is not None else f"{label}, its own plant"
        try:
            scenario = derive(data, controller_fmu=spec_payload["controller_fmu"], controller=controller,
                              plant=plant, angle_limit=spec_payload["angle_limit"], where=where,
                              base_dir=Path(folder), default_name=label)
            result = master.run(scenario)
        except Exception as exc:  # a refused design is a data point
            return outcome(RunStatus.FAILED, f"{where}: {type(exc).__name__}: {exc}")
        runs += 1
        m = compute_metrics(result.data, scenario.settle_time)
        if not result.complete or m["pitch"]["rms_error"] is None:
            return outcome(result.status if not result.complete else RunStatus.FAILED,
                           f"{where}: {result.error or 'no sample after the settle time'}")
        s_max = master.s_max(scenario)
        rms = math.degrees(max(m["pitch"]["rms_error"], m["yaw"]["rms_error"]))
        axes = (m["pitch"], m["yaw"])
        figures = {"rms_deg": rms, "rms_ratio": rms / (target or scoring.rms_target_deg),
                   "effort_v": max(a["rms_voltage"] for a in axes),
                   "saturated": max(a["saturated_fraction"] for a in axes),
                   "chatter_v": max(a["chatter"] for a in axes),
                   "peak_v": max(a["peak_abs_u"] for a in axes),
                   "peak_excess_v": max(0.0, max(a["peak_abs_u"] for a in axes) - s_max)}
        if figures["rms_ratio"] >= worst["rms_ratio"]:
            worst_run = where
        for key, value in figures.items():
            worst[key] = max(worst[key], value)
        by_scenario[label] = max(by_scenario.get(label, 0.0), rms)
        if after_run is not None and runs < len(runs_planned) and after_run(runs, scoring.score(worst)):
            return outcome(RunStatus.PRUNED, f"pruned after {runs} of {len(runs_planned)} runs")
    return outcome(RunStatus.OK)


class Objective:
    """The Optuna objective: suggest the design, evaluate it with pruning,
    keep the details as user attributes of the trial (what optuna-dashboard
    shows: per-scenario errors, saturation, chatter, the worst plant)."""

    ATTRIBUTES = ("status", "reason", "runs", "seconds", "worst_rms_deg", "effort_v", "saturated_pct", "chatter_v",
                  "peak_v", "worst_run")

    def __init__(self, spec_payload: Dict[str, Any], blobs):
        self.spec = spec_payload
        self.blobs = blobs

    def design(self, trial) -> Dict[str, Any]:
        controller = {}
        for x in self.spec["parameters"]:
            if x["kind"] == "fixed":
                value = x["choices"][0]
            elif x["kind"] == "choice":
                value = trial.suggest_categorical(x["name"], list(x["choices"]))
            elif x["kind"] == "int":
                value = trial.suggest_int(x["name"], int(x["low"]), int(x["high"]), log=x["log"])
            else:
                value = trial.suggest_float(x["name"], x["low"], x["high"], log=x["log"])
            controller.update({k: value for k in x["keys"]})
        return controller

    def __call__(self, trial) -> float:
        import optuna
        pruner = self.spec["pruner"]

        def after_run(step: int, score: float) -> bool:
            if pruner == "none":
                return False
            trial.report(score, step)
            return trial.should_prune()
        out = evaluate(self.spec, self.blobs, self.design(trial), after_run)
        for key in self.ATTRIBUTES:
            trial.set_user_attr(key, out[key])
        for label, rms in out["rms_deg_by_scenario"].items():
            trial.set_user_attr(f"rms_deg {label}", rms)
        if out["worst_run"] and not out["worst_run"].endswith("its own plant"):
            k = int(out["worst_run"].rsplit(" ", 1)[-1])
            trial.set_user_attr("worst_plant", self.spec["plants"][k] or "the scenarios' own plant")
        if out["status"] == RunStatus.PRUNED.value:
            raise optuna.TrialPruned(out["reason"])
        return out["score"]


def planned_runs(spec: TuneSpec, plants: List[Dict[str, Any]]) -> List[tuple]:
    """A trial's runs in their fixed order (the pruners' steps mean the same run in
    every trial): the fixed scenarios first (one run each: a design that fails the
    ideal plant is pruned after one run), then every scenario on every plant:
    (label, data, folder, plant overlay, plant index or None, RMS target or None)."""
    runs = [(label, data, str(folder), {}, None, target) for label, data, folder, target in spec.fixed]
    runs += [(label, data, str(folder), plant, k, None) for label, data, folder in spec.scenarios
             for k, plant in enumerate(plants)]
    return runs


def payload(spec: TuneSpec, plants: List[Dict[str, Any]], angle_limit: float) -> Dict[str, Any]:
    """What a worker needs of the spec (plain data, picklable)."""
    return {"controller_fmu": spec.controller_fmu, "fmi_version": spec.fmi_version, "angle_limit": angle_limit,
            "runs": planned_runs(spec, plants), "plants": plants, "objective": dict(spec.objective.__dict__),
            "pruner": spec.pruner, "parameters": [x.__dict__ for x in spec.parameters]}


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


_FINISHED = ("COMPLETE", "FAIL", "PRUNED")  # trial states that count towards the budget
_CUT_OFF = "interrupted"  # the status attribute of a trial an interruption or a power loss cut off


def _finished(study) -> int:
    """Trials that count towards the budget: every finished one except those
    cut off, whose designs are run again (:func:`_requeue_cut_off`)."""
    from optuna.trial import TrialState
    return sum(1 for t in study.get_trials(deepcopy=False, states=tuple(TrialState[s] for s in _FINISHED))
               if not (t.state is TrialState.FAIL and t.user_attrs.get("status") == _CUT_OFF))


def _requeue_cut_off(study, storage) -> int:
    """Mark every trial left RUNNING (cut off by an interruption or a power
    loss) as failed with status ``interrupted``, and enqueue its design again,
    so the resumed study runs it as a new trial; returns how many."""
    from optuna.trial import TrialState
    cut = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    for t in cut:
        storage.set_trial_user_attr(t._trial_id, "status", _CUT_OFF)
        storage.set_trial_user_attr(t._trial_id, "reason", "cut off by an interruption; its design is run again")
        storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
        study.enqueue_trial(dict(t.params), skip_if_exists=False)
    return len(cut)


def _pruner(spec: TuneSpec):
    import optuna

    class Hopeless(optuna.pruners.BasePruner):
        """Prunes a trial whose score so far reached the best finished trial's:
        the score is a running worst case, so it cannot win any more.  With
        ``then``, also what that pruner prunes."""

        def __init__(self, then=None):
            self.then = then

        def prune(self, study, trial) -> bool:
            step = trial.last_step
            if step is None:
                return False
            try:
                if trial.intermediate_values[step] >= study.best_value:
                    return True
            except ValueError:  # no finished trial yet
                pass
            return self.then is not None and self.then.prune(study, trial)

    if spec.pruner == "median":
        # Not before 5 trials have finished: the median of fewer says little.
        return Hopeless(optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=0))
    if spec.pruner == "hopeless":
        return Hopeless()
    return optuna.pruners.NopPruner()


def _optimize(study_name: str, storage, spec: TuneSpec, objective: Objective, worker: int) -> int:
    """One optimiser on a worker; runs until the study holds ``spec.trials`` finished trials."""
    import optuna
    _quiet_optuna()
    study = optuna.load_study(study_name=study_name, storage=storage, sampler=_sampler(spec, worker),
                              pruner=_pruner(spec))
    if _finished(study) >= spec.trials:
        return 0

    def stop(study, trial) -> None:  # MaxTrialsCallback, less the trials run again
        if _finished(study) >= spec.trials:
            study.stop()

    study.optimize(objective, n_trials=spec.trials, callbacks=[stop], catch=(Exception,), gc_after_trial=False)
    return 1


def repair_journal(path: Path, notice: Callable[[str], None] = lambda text: None) -> None:
    """Make a study journal whole again after a crash or a power loss.

    Optuna's journal is one JSON record per line, appended.  A last record
    cut off before its newline (a torn tail) is removed, with a ``notice``
    (the trial it belonged to is then found RUNNING: recorded as interrupted, its design run again); new
    records would otherwise be appended onto the broken line and corrupt the
    study.  Any other damage (a line that is not a JSON record) is an
    :class:`~heli_cosim.errors.InputError` naming the file and the line."""
    import json
    import os
    if not path.is_file():
        return
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError([f"{path}: cannot read ({exc.strerror or exc})"]) from None
    cut = data.rfind(b"\n") + 1
    lines = data[:cut].split(b"\n")[:-1]
    for number, line in enumerate(lines, start=1):
        try:
            record = json.loads(line)
            if not isinstance(record, dict) or "op_code" not in record:
                raise ValueError("not a journal record")
        except (ValueError, UnicodeDecodeError):
            raise InputError([f"{path}: line {number}: not an Optuna journal record; the study cannot be "
                              "resumed from this file (move it away to start afresh)"]) from None
    if cut < len(data):
        with open(path, "r+b") as fh:
            fh.truncate(cut)
            fh.flush()
            os.fsync(fh.fileno())
        notice(f"notice: {path}: its last record was cut off (line {len(lines) + 1}); it was removed and the "
               "trial it belonged to is run again")


def run_tune(spec: TuneSpec, plants: List[Dict[str, Any]], fmu_paths: Mapping[str, Path], out_dir,
             workers: Optional[int] = None, scheduler: Optional[str] = None, angle_limit: float = 2 * math.pi,
             progress: bool = True, notice: Callable[[str], None] = lambda text: None,
             force: bool = False) -> Dict[str, Any]:
    """Run (or resume) the study in ``out_dir``; write its table, best.toml,
    figures and summary; return the summary.

    The folder belongs to this study (:func:`heli_cosim.fileio.claim_folder`):
    another process writing it, or another study's journal in it, is an
    :class:`~heli_cosim.errors.InputError` and nothing is touched."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with FolderLock(out):
        claim_folder(out, "tune", spec.name, spec.fingerprint, write=False, parts=spec.parts, force=force,
                     adopt=is_legacy_tune_folder)
        repair_journal(out / STUDY_FILE, notice)
        bind_journal(spec, out / STUDY_FILE)  # the journal is this study's, or nothing is touched
        claim_folder(out, "tune", spec.name, spec.fingerprint, parts=spec.parts, force=True)
        return _run_tune(spec, plants, fmu_paths, out, workers, scheduler, angle_limit, progress)


def is_legacy_tune_folder(folder) -> bool:
    """A folder from before folders had owners that holds a study journal (which
    :func:`bind_journal` then checks)."""
    return (Path(folder) / STUDY_FILE).is_file()


STUDY_ATTR = "heli_cosim"  # the study's user attribute that binds it to its tuning file: {fingerprint, parts}


def _journal_contents(path: Path):
    """(study names, the heli-cosim attribute of the study, {param: distributions seen}) of a journal."""
    import json
    names, attr, dists = [], None, {}
    with open(path, "rb") as fh:
        for line in fh:
            try:
                record = json.loads(line)
            except ValueError:
                continue  # repair_journal has refused anything but a torn tail
            op = record.get("op_code")
            if op == 0:
                names.append(record.get("study_name"))
            elif op == 2 and isinstance(record.get("user_attr"), dict) and STUDY_ATTR in record["user_attr"]:
                attr = record["user_attr"][STUDY_ATTR]
            elif op == 5 and isinstance(record.get("distribution"), str):
                try:
                    dists.setdefault(record.get("param_name"), []).append(json.loads(record["distribution"]))
                except ValueError:
                    pass
    return names, attr, dists


def _range_text(d) -> str:
    a = d.get("attributes") if isinstance(d, dict) else None
    if not isinstance(a, dict):
        return repr(d)[:80]
    if "choices" in a:
        return f"choices {a['choices']}"
    return f"[{a.get('low')!r}, {a.get('high')!r}]" + (" log" if a.get("log") else "")


def bind_journal(spec: TuneSpec, path: Path) -> None:
    """Refuse (:class:`~heli_cosim.errors.InputError`, saying what differs) a
    journal that is not this study's: one holding a study of another name (a
    renamed tuning file, a copied journal), or this name over another search
    space: the study attribute written when it was created names the parts
    that changed (ranges, pruner, objective, seed, ...); a journal from before
    that attribute is compared by the ranges its trials were drawn from."""
    if not path.is_file():
        return
    names, attr, dists = _journal_contents(path)
    others = [n for n in dict.fromkeys(names) if n != spec.name]
    if others:
        raise InputError([f"{path}: holds the study {', '.join(map(repr, others))}, not {spec.name!r}: a renamed "
                          f"tuning file is another study; give it its old name to resume, or choose another --out"])
    if isinstance(attr, dict):
        if attr.get("fingerprint") != spec.fingerprint:
            theirs, mine = attr.get("parts") or {}, spec.parts
            changed = [k for k in dict.fromkeys([*mine, *theirs]) if theirs.get(k) != mine.get(k)] or ["the experiment"]
            raise InputError([f"{path}: holds the study {spec.name!r} of another experiment: its "
                              f"{', '.join(changed)} changed; resume it with its own tuning file, or choose "
                              "another --out"])
        return
    mine = spec.distributions()
    differs = []
    for name, seen in dists.items():
        if name not in mine:
            differs.append(f"{name} is not tuned here")
        elif any(d != mine[name] for d in seen):
            old = next(d for d in seen if d != mine[name])
            differs.append(f"{name} {_range_text(old)} in the journal, {_range_text(mine[name])} here")
    if differs:
        raise InputError([f"{path}: holds the study {spec.name!r} over other parameter ranges ("
                          f"{'; '.join(differs)}); one study keeps one search space: choose another --out"])


def _run_tune(spec, plants, fmu_paths, out: Path, workers, scheduler, angle_limit, progress) -> Dict[str, Any]:
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend
    from optuna_integration import DaskStorage


    _quiet_optuna()
    journal = JournalStorage(JournalFileBackend(str(out / STUDY_FILE)))
    study = optuna.create_study(study_name=spec.name, storage=journal, direction="minimize", load_if_exists=True)
    if STUDY_ATTR not in study.user_attrs:  # bound to its tuning file from now on (bind_journal)
        study.set_user_attr(STUDY_ATTR, {"fingerprint": spec.fingerprint, "parts": spec.parts})
    if spec.first_design is not None and not study.get_trials(deepcopy=False):
        study.enqueue_trial(dict(spec.first_design))  # budget.start = "scenario": the design to beat
    _requeue_cut_off(study, journal)
    done_before = _finished(study)
    started = time.perf_counter()
    interrupted, execution = False, 0.0
    if done_before < spec.trials:
        with connect(workers, scheduler, {"distributed.scheduler.allowed-failures": 0}) as client:
            client.run(_quiet_optuna)
            storage = DaskStorage(storage=journal, client=client)
            objective = Objective(payload(spec, plants, angle_limit), fmu_blobs(fmu_paths))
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
    else:
        summary = write_report(spec, study, plants, out)
    summary.update(interrupted=interrupted, trials_before=done_before, wall_time_s=time.perf_counter() - started,
                   execution_wall_time_s=execution, fmi_version=spec.fmi_version)
    import json
    write_text(out / "summary.json", json.dumps(summary, indent=2, default=str))
    return summary


def _wait(futures, study, spec: TuneSpec, bar) -> None:
    """Block until every optimiser ends, redrawing the progress line."""
    from distributed import wait
    while True:
        try:
            wait(futures, timeout=1.0, return_when="ALL_COMPLETED")
            finished = True
        except TimeoutError:  # the tick of the progress line
            finished = False
        bar.update(min(_finished(study), spec.trials), spec.trials, "trials")
        if finished:
            for f in futures:
                f.result()  # an optimiser's own failure surfaces here
            return
