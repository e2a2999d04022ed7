"""Parameter sweeps and Monte Carlo robustness runs on dask.distributed.

A sweep file (TOML, documented in ``scenarios/sweeps/README.md``) names a
base scenario, a grid over scenario keys and/or Monte Carlo sampling of
scenario values.  :func:`expand` turns it into runs, each a fully resolved
scenario keyed by a hash of its content, and validates every one before
anything runs.  :func:`run_sweep` executes them on a dask cluster (a local
one of process workers by default, or any scheduler by address):

* the FMUs are sent to each worker once; a worker extracts and instantiates
  them once and reuses the instances across runs (``fmi2Reset``);
* at most one run is in flight per worker thread, so a worker that dies
  takes only its own run with it; that run is recorded as ``crashed``;
* failures are data: every run ends as a row of the table with its status
  (``ok``, ``failed``, ``diverged``, ``crashed``) and error message;
* the table is rewritten atomically as results arrive, and runs whose key is
  already in it are skipped, so an interrupted sweep resumes.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import io
import itertools
import json
import math
import os
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .errors import ScenarioError
from .metrics import METRIC_UNITS, compute_metrics
from .scenario import Scenario, check_overrides, parse_scenario

__all__ = ["SweepSpec", "Run", "load_sweep", "expand", "run_sweep", "execute_run", "TABLE_NAME",
           "summarize"]

TABLE_NAME, SUMMARY_NAME, SUMMARY_MD = "runs.csv", "summary.json", "summary.md"
_TOP_KEYS = {"name", "description", "base", "divergence_bound", "grid", "monte_carlo"}
_DISTRIBUTIONS = {"uniform": ({"low", "high"}, set()), "normal": ({"std"}, {"mean"})}
DEFAULT_DIVERGENCE_BOUND = 2 * math.pi  # [rad]: a full turn of pitch is not a flight any more


@dataclass
class Distribution:
    path: str
    kind: str  # "uniform" or "normal"
    relative: bool
    a: float  # low (uniform) or mean (normal)
    b: float  # high (uniform) or std (normal)


@dataclass
class SweepSpec:
    name: str
    source: Path
    base: Dict[str, Any]  # the base scenario's parsed TOML
    base_dir: Path
    divergence_bound: float
    grid: Dict[str, List[Any]]
    samples: int
    seed: int
    distributions: List[Distribution]
    description: str = ""


@dataclass
class Run:
    index: int
    key: str  # hash of the resolved scenario
    values: Dict[str, Any]  # the grid and sampled values of this run, by key path
    scenario: Dict[str, Any]  # resolved scenario data (TOML structure)
    base_dir: str


# -- key paths --------------------------------------------------------------
def _split(path: str) -> List[Any]:
    parts: List[Any] = []
    for token in path.split("."):
        while "[" in token and token.endswith("]"):
            name, _, rest = token.partition("[")
            if name:
                parts.append(name)
            idx, _, tail = rest.partition("]")
            parts.append(int(idx))
            token = tail
        if token:
            parts.append(token)
    return parts


def _get(data, path: str):
    node = data
    for part in _split(path):
        node = node[part]
    return node


def _set(data, path: str, value) -> None:
    parts = _split(path)
    node = data
    for part in parts[:-1]:
        if isinstance(part, int):
            node = node[part]
        else:
            node = node.setdefault(part, {})
    node[parts[-1]] = value


_SECTIONS = ("simulation", "reference", "disturbance", "plant", "controller", "controller_fmu")


def _path_problem(path: str) -> Optional[str]:
    try:
        parts = _split(path)
    except ValueError:
        return "is not a key path like plant.Ma or disturbance.yaw.terms[0].amplitude"
    if parts == ["controller_fmu"]:
        return None
    if len(parts) < 2 or parts[0] not in _SECTIONS:
        return f"must start with one of {', '.join(_SECTIONS)} (e.g. plant.Ma)"
    return None


# -- loading ----------------------------------------------------------------
def load_sweep(path) -> SweepSpec:
    """Read and validate a sweep file; :class:`ScenarioError` listing every problem."""
    path = Path(path)
    where = str(path)
    problems: List[str] = []
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise ScenarioError([f"{where}: no such sweep file"]) from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError([f"{where}: cannot read ({exc})"]) from None

    def bad(key, message):
        problems.append(f"{where}: {key}: {message}")

    for key in data:
        if key not in _TOP_KEYS:
            bad(key, f"unknown key (allowed: {', '.join(sorted(_TOP_KEYS))})")
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name or any(c in name for c in "/\\\0"):
        bad("name", f"must be a non-empty string usable as a folder name, got {name!r}")
    base_data, base_dir = {}, path.parent
    base = data.get("base")
    if not isinstance(base, str) or not base:
        bad("base", "missing (required: the base scenario file, relative to the sweep file)"
            if base is None else f"must be a file name, got {base!r}")
    else:
        base_path = (path.parent / base)
        try:
            base_data = tomllib.loads(base_path.read_bytes().decode("utf-8"))
            base_dir = base_path.parent
        except FileNotFoundError:
            bad("base", f"scenario file {str(base_path)!r} not found")
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            bad("base", f"cannot read {str(base_path)!r}: {exc}")
    bound = data.get("divergence_bound", DEFAULT_DIVERGENCE_BOUND)
    if isinstance(bound, bool) or not isinstance(bound, (int, float)) or not math.isfinite(bound) or bound <= 0:
        bad("divergence_bound", f"must be a number > 0 [rad], got {bound!r}")

    grid: Dict[str, List[Any]] = {}
    raw_grid = data.get("grid", {})
    if not isinstance(raw_grid, dict):
        bad("grid", f"must be a table of \"key.path\" = [values], got {raw_grid!r}")
        raw_grid = {}
    for key, values in raw_grid.items():
        problem = _path_problem(key)
        if problem:
            bad(f'grid."{key}"', problem)
        elif not isinstance(values, list) or not values:
            bad(f'grid."{key}"', f"must be a non-empty array of values, got {values!r}")
        else:
            grid[key] = values

    samples, seed, dists = 1, 0, []
    mc = data.get("monte_carlo")
    if mc is not None:
        if not isinstance(mc, dict):
            bad("monte_carlo", f"must be a table, got {mc!r}")
            mc = {}
        for key in mc:
            if key not in ("samples", "seed", "parameters"):
                bad(f"monte_carlo.{key}", "unknown key (allowed: parameters, samples, seed)")
        samples = mc.get("samples", 1)
        if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= 10 ** 6:
            bad("monte_carlo.samples", f"must be an integer from 1 to 1000000, got {samples!r}")
            samples = 1
        seed = mc.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            bad("monte_carlo.seed", f"must be an integer >= 0, got {seed!r}")
            seed = 0
        params = mc.get("parameters", {})
        if not isinstance(params, dict) or not params:
            bad("monte_carlo.parameters", "must be a table of \"key.path\" = {distribution, ...} tables")
            params = {}
        for key, spec in params.items():
            loc = f'monte_carlo.parameters."{key}"'
            problem = _path_problem(key)
            if problem:
                bad(loc, problem)
                continue
            if key in grid:
                bad(loc, "is also a grid key")
                continue
            if not isinstance(spec, dict):
                bad(loc, f"must be a table with a 'distribution' key, got {spec!r}")
                continue
            kind = spec.get("distribution")
            if kind not in _DISTRIBUTIONS:
                bad(f"{loc}.distribution", f"must be uniform or normal, got {kind!r}")
                continue
            required, optional = _DISTRIBUTIONS[kind]
            allowed = required | optional | {"distribution", "relative"}
            for k in spec:
                if k not in allowed:
                    bad(f"{loc}.{k}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
            numbers = {}
            for k in required | optional:
                v = spec.get(k, 0.0 if k == "mean" else None)
                if v is None:
                    bad(f"{loc}.{k}", "missing (required)")
                elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    bad(f"{loc}.{k}", f"must be a finite number, got {v!r}")
                else:
                    numbers[k] = float(v)
            relative = spec.get("relative", False)
            if not isinstance(relative, bool):
                bad(f"{loc}.relative", f"must be true or false, got {relative!r}")
                continue
            if len(numbers) != len(required | optional):
                continue
            if kind == "uniform":
                if not numbers["low"] < numbers["high"]:
                    bad(loc, f"low ({numbers['low']!r}) must be below high ({numbers['high']!r})")
                    continue
                dists.append(Distribution(key, kind, relative, numbers["low"], numbers["high"]))
            else:
                if not numbers["std"] > 0:
                    bad(f"{loc}.std", f"must be > 0, got {numbers['std']!r}")
                    continue
                dists.append(Distribution(key, kind, relative, numbers["mean"], numbers["std"]))
    if problems:
        raise ScenarioError(problems)
    return SweepSpec(name=name, source=path, base=base_data, base_dir=base_dir,
                     divergence_bound=float(bound), grid=grid, samples=samples, seed=seed,
                     distributions=dists, description=str(data.get("description", "")))


def _key(scenario: Dict[str, Any]) -> str:
    text = json.dumps(scenario, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def expand_with_fmus(spec: SweepSpec, fmu_paths: Dict[str, Path]) -> List[Run]:
    """:func:`expand`, checking every run against the FMUs in ``fmu_paths``."""
    from .fmu import FmuFile
    files = {}
    try:
        for name in ("HeliPlant", "HeliController", "HeliLQRI"):
            if name in fmu_paths:
                files[name] = FmuFile(fmu_paths[name], name)
        return expand(spec, files)
    finally:
        for f in files.values():
            f.close()


def expand(spec: SweepSpec, files: Optional[Dict[str, Any]] = None) -> List[Run]:
    """All runs of a sweep, validated (every problem of every run at once).

    ``files`` (``{"plant": FmuFile, "controller": FmuFile}``) gives the nominal
    values of parameters the base scenario does not set, for relative
    sampling, and checks the overrides against the FMUs.
    """
    where = str(spec.source)
    problems: List[str] = []
    nominal: Dict[str, float] = {}
    for d in spec.distributions:
        try:
            value = _get(spec.base, d.path)
        except (KeyError, IndexError, TypeError):
            value = None
            section, _, name = d.path.partition(".")
            f = _section_file(files, section, spec.base.get("controller_fmu", "HeliController"))
            if f is not None and name in f.variables:
                value = f.variables[name].start
        if d.relative and (value is None or isinstance(value, bool)):
            problems.append(f'{where}: monte_carlo.parameters."{d.path}": relative sampling needs a '
                            "nominal value, and neither the base scenario nor the FMU has one")
            continue
        nominal[d.path] = float(value) if value is not None else 0.0
    if problems:
        raise ScenarioError(problems)

    rng = np.random.default_rng(spec.seed)
    draws = np.empty((spec.samples, len(spec.distributions)))
    for j, d in enumerate(spec.distributions):
        draws[:, j] = (rng.uniform(d.a, d.b, spec.samples) if d.kind == "uniform"
                       else rng.normal(d.a, d.b, spec.samples))
    grid_keys = list(spec.grid)
    runs: List[Run] = []
    seen: Dict[str, int] = {}
    for combo in itertools.product(*(spec.grid[k] for k in grid_keys)):
        for s in range(spec.samples):
            data = copy.deepcopy(spec.base)
            data.setdefault("simulation", {})
            data["simulation"].setdefault("angle_limit", spec.divergence_bound)
            values: Dict[str, Any] = {}
            for key, value in zip(grid_keys, combo):
                values[key] = value
            for j, d in enumerate(spec.distributions):
                x = float(draws[s, j])
                values[d.path] = nominal[d.path] * (1.0 + x) if d.relative else nominal[d.path] + x
            index = len(runs)
            try:
                for key, value in values.items():
                    _set(data, key, value)
            except (KeyError, IndexError, TypeError) as exc:
                problems.append(f"{where}: run {index}: cannot set {key!r} in the base scenario ({exc})")
                continue
            try:
                scenario = parse_scenario(data, f"{where} (run {index})", spec.base_dir, spec.name)
                if files is not None:
                    check_overrides(scenario, {s: _section_file(files, s, scenario.controller_fmu)
                                               for s in ("plant", "controller")})
            except ScenarioError as exc:
                problems += exc.problems
                continue
            key = _key(data)
            if key in seen:
                problems.append(f"{where}: run {index} repeats run {seen[key]} exactly")
                continue
            seen[key] = index
            runs.append(Run(index, key, values, data, str(spec.base_dir)))
    if problems:
        raise ScenarioError(problems[:50] + ([f"... and {len(problems) - 50} more"] if len(problems) > 50 else []))
    return runs


def _section_file(files, section: str, controller_fmu: str):
    """The FmuFile behind a scenario section: ``files`` maps model names (or,
    for callers with one controller, "plant" / "controller") to FmuFiles."""
    if not files:
        return None
    if section in files:
        return files[section]
    return files.get({"plant": "HeliPlant", "controller": controller_fmu}.get(section, ""))


# -- running ----------------------------------------------------------------
_WORKER_CACHE: Dict[str, Any] = {}


def _worker_master(fmu_blobs: Dict[str, bytes], controller: str):
    """The worker's Master for ``controller``, created once per worker process,
    controller and FMU content."""
    from .fmu import FmuFile
    from .master import Master
    digest = hashlib.sha256(fmu_blobs[controller] + fmu_blobs["HeliPlant"]).hexdigest()
    master = _WORKER_CACHE.get(digest)
    if master is None:
        folder = Path(tempfile.mkdtemp(prefix="heli_sweep_worker_"))
        paths = {}
        for name in (controller, "HeliPlant"):
            paths[name] = folder / f"{name}.fmu"
            paths[name].write_bytes(fmu_blobs[name])
        master = Master(FmuFile(paths[controller], controller), FmuFile(paths["HeliPlant"], "HeliPlant"))
        _WORKER_CACHE[digest] = master
    return master


def execute_run(fmu_blobs: Dict[str, bytes], run: Dict[str, Any]) -> Dict[str, Any]:
    """Run one sweep run on this worker; always returns a result row."""
    started = time.perf_counter()
    row: Dict[str, Any] = {"key": run["key"], "index": run["index"]}
    try:
        scenario = parse_scenario(run["scenario"], f"run {run['index']}", Path(run["base_dir"]))
        result = _worker_master(fmu_blobs, scenario.controller_fmu).run(scenario)
        metrics = compute_metrics(result.data, scenario.settle_time)
        row.update(_flat_metrics(metrics))
        if result.complete:
            row["status"], row["error"] = "ok", ""
        else:
            row["status"] = "diverged" if result.error.startswith("diverged") else "failed"
            row["error"] = result.error
        row["sim_wall_time_s"] = result.wall_time
    except Exception as exc:  # a failed run is data, never a failed sweep
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    row["wall_time_s"] = time.perf_counter() - started
    return row


def _flat_metrics(metrics: Dict[str, Any]) -> Dict[str, Any]:
    out = {}
    for axis in ("pitch", "yaw"):
        for k, v in metrics[axis].items():
            out[f"{axis}_{k}"] = v
    return out


METRIC_COLUMNS = [f"{axis}_{k}" for axis in ("pitch", "yaw") for k in METRIC_UNITS]


def _read_table(path: Path) -> List[Dict[str, str]]:
    if not path.is_file():
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _write_table(path: Path, rows: List[Dict[str, Any]], value_columns: Sequence[str]) -> None:
    columns = ["index", "key", "status", "error", "wall_time_s", "sim_wall_time_s", *value_columns,
               *METRIC_COLUMNS]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    for row in sorted(rows, key=lambda r: int(r["index"])):
        writer.writerow({c: ("" if row.get(c) is None else row.get(c, "")) for c in columns})
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(buf.getvalue())
    os.replace(tmp, path)


class _Bar:
    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled = total, enabled and sys.stderr.isatty()
        self.start = time.perf_counter()

    def update(self, done: int, failed: int) -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        eta = elapsed / done * (self.total - done) if done else float("nan")
        frac = done / self.total if self.total else 1.0
        sys.stderr.write(f"\r[{'#' * int(30 * frac):<30}] {done}/{self.total} runs, {failed} failed, "
                         f"ETA {eta:5.0f} s ")
        if done >= self.total:
            sys.stderr.write("\n")


def _local_cluster(n_workers: int, log_level: int):
    """A LocalCluster whose worker processes ignore SIGINT: a Ctrl-C on the
    terminal reaches the whole process group, and inside a worker it would
    land in FMU code (fmi2Fatal) and turn a good run into a failed row.  The
    sweep's own process handles the interrupt and cancels the runs in flight."""
    import signal
    import threading
    from dask.distributed import LocalCluster
    ignore = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if ignore else None
    try:
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            dashboard_address=None, silence_logs=log_level)
    finally:
        if ignore:
            signal.signal(signal.SIGINT, previous)


def _fmu_blobs(paths: Dict[str, Path]) -> Dict[str, bytes]:
    return {name: Path(paths[name]).read_bytes() for name in ("HeliController", "HeliLQRI", "HeliPlant")
            if name in paths}


def run_sweep(spec: SweepSpec, runs: List[Run], fmu_paths: Dict[str, Path], out_dir,
              workers: Optional[int] = None, scheduler: Optional[str] = None, progress: bool = True,
              run_function: Callable = execute_run) -> Dict[str, Any]:
    """Run every run not yet in ``out_dir/runs.csv``; write the table, the
    summary and the plots; return the summary dict.

    ``scheduler`` is the address of an existing dask scheduler; without it a
    ``LocalCluster`` of ``workers`` single-threaded process workers (default:
    the number of cores) is started and stopped.
    """
    import dask
    from dask.distributed import Client, as_completed

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = out / TABLE_NAME
    value_columns = list(spec.grid) + [d.path for d in spec.distributions]
    done_rows = {r["key"]: r for r in _read_table(table)}
    todo = [r for r in runs if r.key not in done_rows]
    rows = list(done_rows.values())
    bar = _Bar(len(runs), progress)
    bar.update(len(rows), sum(1 for r in rows if r.get("status") != "ok"))
    started = time.perf_counter()

    cluster = None
    interrupted = False
    execution_wall = 0.0
    config = {"distributed.scheduler.allowed-failures": 0,  # a run that kills its worker is not retried
              "distributed.scheduler.worker-saturation": 1.0}
    with dask.config.set(config):
        if todo:
            import logging
            if scheduler:
                client = Client(scheduler)
            else:
                n = workers or os.cpu_count() or 1
                cluster = _local_cluster(n, logging.CRITICAL)
                client = Client(cluster)
            try:
                slots = max(1, sum(client.nthreads().values()))
                blobs = client.scatter(_fmu_blobs(fmu_paths), broadcast=True)
                queue = list(todo)
                by_future = {}
                completed = as_completed()

                def submit():
                    run = queue.pop(0)
                    payload = {"key": run.key, "index": run.index, "scenario": run.scenario,
                               "base_dir": run.base_dir}
                    fut = client.submit(run_function, blobs, payload, pure=False, key=f"run-{run.key}")
                    by_future[fut.key] = run
                    completed.add(fut)

                exec_started = time.perf_counter()
                for _ in range(min(slots, len(queue))):
                    submit()
                try:
                    _collect(completed, by_future, rows, value_columns, bar, queue, submit, table)
                except KeyboardInterrupt:
                    # Ctrl-C: keep every finished run, drop the ones in flight.
                    interrupted = True
                    for fut in list(completed.futures):
                        fut.cancel()
                execution_wall = time.perf_counter() - exec_started
            finally:
                _write_table(table, rows, value_columns)
                client.close()
                if cluster is not None:
                    cluster.close()
    if not todo:
        _write_table(table, rows, value_columns)
    summary = summarize(spec, _read_table(table), value_columns)
    summary["wall_time_s"] = time.perf_counter() - started
    summary["runs_this_session"] = len(todo)
    # From the first submission to the last result: cluster start-up excluded.
    summary["execution_wall_time_s"] = execution_wall if todo else 0.0
    summary["interrupted"] = interrupted
    _write_summary(out, summary, _read_table(table), value_columns)
    return summary


def _collect(completed, by_future, rows, value_columns, bar, queue, submit, table) -> None:
    """Gather results as they come, submit the next run, rewrite the table
    every couple of seconds."""
    last_write = time.perf_counter()
    failed = sum(1 for r in rows if r.get("status") != "ok")
    for fut in completed:
        run = by_future.pop(fut.key)
        try:
            row = fut.result()
        except Exception as exc:  # KilledWorker and friends: the worker died
            row = {"key": run.key, "index": run.index, "status": "crashed",
                   "error": f"worker process died during the run ({type(exc).__name__})"}
        row.update({c: run.values.get(c) for c in value_columns})
        rows.append(row)
        failed += row["status"] != "ok"
        bar.update(len(rows), failed)
        if queue:
            submit()
        if time.perf_counter() - last_write > 2.0:
            _write_table(table, rows, value_columns)
            last_write = time.perf_counter()


# -- summary ------------------------------------------------------------------
def _num(v) -> Optional[float]:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _group_label(row: Dict[str, str], grid_keys: Sequence[str]) -> str:
    return ", ".join(f"{k} = {row.get(k)}" for k in grid_keys) or "all runs"


def summarize(spec: SweepSpec, rows: List[Dict[str, str]], value_columns: Sequence[str]) -> Dict[str, Any]:
    """Success rate, percentiles of the steady RMS errors [deg] per grid group,
    the worst runs, and the most influential sampled parameter."""
    grid_keys = list(spec.grid)
    groups: Dict[str, List[Dict[str, str]]] = {}
    for r in rows:
        groups.setdefault(_group_label(r, grid_keys), []).append(r)
    out: Dict[str, Any] = {"sweep": spec.name, "grid_keys": grid_keys, "runs": len(rows),
                           "ok": sum(r["status"] == "ok" for r in rows),
                           "statuses": {s: sum(r["status"] == s for r in rows)
                                        for s in sorted({r["status"] for r in rows})},
                           "groups": {}}
    out["success_rate"] = out["ok"] / len(rows) if rows else None
    percentiles = (5, 50, 95, 100)
    for label, members in groups.items():
        ok = [r for r in members if r["status"] == "ok"]
        g = {"runs": len(members), "ok": len(ok), "success_rate": len(ok) / len(members)}
        for axis in ("pitch", "yaw"):
            vals = np.degrees([_num(r[f"{axis}_rms_error"]) for r in ok if _num(r[f"{axis}_rms_error"]) is not None])
            g[f"{axis}_rms_error_deg"] = ({f"p{p}": float(np.percentile(vals, p)) for p in percentiles}
                                          if len(vals) else None)
        out["groups"][label] = g
    def badness(r):
        if r["status"] != "ok":
            return math.inf
        return max(_num(r["pitch_rms_error"]) or 0.0, _num(r["yaw_rms_error"]) or 0.0)
    worst = sorted(rows, key=badness, reverse=True)[:5]
    out["worst_runs"] = [{"index": int(r["index"]), "key": r["key"], "status": r["status"],
                          "error": r["error"], "pitch_rms_error_deg": _deg(r["pitch_rms_error"]),
                          "yaw_rms_error_deg": _deg(r["yaw_rms_error"]),
                          **{c: r.get(c) for c in value_columns}} for r in worst]
    # The sampled parameter that best explains the pitch RMS error: |Pearson r|
    # between the parameter and log10(error) with each grid group's mean log
    # error removed, so that a grid key (observer on / off) does not mask it.
    sampled = [d.path for d in spec.distributions]
    ok = [r for r in rows if r["status"] == "ok" and (_num(r["pitch_rms_error"]) or 0) > 0]
    logs = np.log10([_num(r["pitch_rms_error"]) for r in ok]) if ok else np.zeros(0)
    labels = [_group_label(r, grid_keys) for r in ok]
    means = {lab: float(np.mean([v for v, l in zip(logs, labels) if l == lab])) for lab in set(labels)}
    y = np.array([v - means[l] for v, l in zip(logs, labels)])
    best = None
    for name in sampled:
        x = np.array([_num(r.get(name)) for r in ok], dtype=float)
        keep = np.isfinite(x) & np.isfinite(y)
        if keep.sum() >= 3 and np.ptp(x[keep]) > 0 and np.ptp(y[keep]) > 0:
            r_xy = float(np.corrcoef(x[keep], y[keep])[0, 1])
            if best is None or abs(r_xy) > abs(best[1]):
                best = (name, r_xy)
    out["most_influential"] = None if best is None else {"parameter": best[0], "pearson_r_pitch_rms": best[1]}
    # (r is between the parameter and the group-centred log10 pitch RMS error)
    return out


def _deg(v) -> Optional[float]:
    x = _num(v)
    return None if x is None else math.degrees(x)


def _write_summary(out: Path, summary: Dict[str, Any], rows: List[Dict[str, str]], value_columns) -> None:
    tmp = out / (SUMMARY_NAME + ".part")
    tmp.write_text(json.dumps(summary, indent=2))
    os.replace(tmp, out / SUMMARY_NAME)
    lines = [f"# Sweep {summary['sweep']}", "",
             f"{summary['runs']} runs, {summary['ok']} ok ({100 * (summary['success_rate'] or 0):.1f} %); "
             + ", ".join(f"{k}: {v}" for k, v in summary["statuses"].items()), "",
             "| group | runs | ok | pitch RMS error p5 / p50 / p95 / max [deg] | yaw RMS error p5 / p50 / p95 / max [deg] |",
             "|---|---|---|---|---|"]
    for label, g in summary["groups"].items():
        cells = []
        for axis in ("pitch", "yaw"):
            p = g[f"{axis}_rms_error_deg"]
            cells.append("-" if p is None else " / ".join(f"{p[k]:.3g}" for k in ("p5", "p50", "p95", "p100")))
        lines.append(f"| {label} | {g['runs']} | {g['ok']} | {cells[0]} | {cells[1]} |")
    mi = summary["most_influential"]
    if mi:
        lines += ["", f"Most influential sampled parameter on the pitch RMS error: `{mi['parameter']}` "
                      f"(Pearson r = {mi['pearson_r_pitch_rms']:.2f})."]
    lines += ["", "Worst runs:", "", "| index | status | pitch RMS [deg] | yaw RMS [deg] | error |", "|---|---|---|---|---|"]
    for w in summary["worst_runs"]:
        fmt = lambda v: "-" if v is None else f"{v:.3g}"
        lines.append(f"| {w['index']} | {w['status']} | {fmt(w['pitch_rms_error_deg'])} | "
                     f"{fmt(w['yaw_rms_error_deg'])} | {w['error'][:90].replace('|', chr(92) + '|')} |")
    tmp = out / (SUMMARY_MD + ".part")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, out / SUMMARY_MD)
    _plots(out, summary, rows)


def _plots(out: Path, summary: Dict[str, Any], rows: List[Dict[str, str]]) -> None:
    grid_keys = summary["grid_keys"]
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    grid_labels = list(summary["groups"])
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return
    fig, axs = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for ax, axis in zip(axs, ("pitch", "yaw")):
        all_vals = np.degrees([_num(r[f"{axis}_rms_error"]) for r in ok])
        bins = np.logspace(np.log10(max(all_vals.min(), 1e-6)), np.log10(max(all_vals.max(), 1e-5)), 30)
        for label in grid_labels:
            members = [r for r in ok if _group_label(r, grid_keys) == label]
            vals = np.degrees([_num(r[f"{axis}_rms_error"]) for r in members])
            if len(vals):
                ax.hist(vals, bins=bins, alpha=0.6, label=label)
        ax.set_xscale("log")
        ax.set_xlabel(f"{axis} steady RMS error [deg]")
        ax.set_ylabel("runs")
        ax.set_title(f"{axis}: distribution of the RMS error", loc="left")
        ax.legend(fontsize=8)
    _save(fig, out / "rms_distribution.png")
    mi = summary["most_influential"]
    if mi:
        fig, ax = plt.subplots(figsize=(6.5, 4.5), constrained_layout=True)
        for label in grid_labels:
            members = [r for r in ok if _group_label(r, grid_keys) == label]
            x = [_num(r.get(mi["parameter"])) for r in members]
            y = np.degrees([_num(r["pitch_rms_error"]) for r in members])
            ax.scatter(x, y, s=12, alpha=0.7, label=label)
        ax.set_yscale("log")
        ax.set_xlabel(mi["parameter"])
        ax.set_ylabel("pitch steady RMS error [deg]")
        ax.set_title(f"pitch error against {mi['parameter']} (r = {mi['pearson_r_pitch_rms']:.2f})", loc="left")
        ax.legend(fontsize=8)
        _save(fig, out / "error_vs_parameter.png")


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt
    tmp = path.with_name(path.name + ".part")
    fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
    os.replace(tmp, path)
