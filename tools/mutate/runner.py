"""Running the mutants: one copy of the tree per worker in a temporary folder, a small pytest server
in each (``mutate.py --serve COPY``) that forks one child per mutant, and the result of a module."""

from __future__ import annotations

import concurrent.futures
import datetime
import hashlib
import json
import os
import queue
import re
import shutil
import subprocess
import sys
import signal
import tempfile
import threading
import time
from dataclasses import asdict
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

from .config import MODULES, ROOT, SCRIPT, _norm, load_equivalents
from .mutants import Mutant, list_mutants


def _tree_files(root: Path) -> List[str]:
    proc = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=root, capture_output=True,
                          check=True)
    return [f for f in proc.stdout.decode().split("\0") if f and (root / f).is_file()]


def _copy_tree(root: Path, target: Path) -> None:
    for rel in _tree_files(root):
        dst = target / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / rel, dst)


_LIVE: set = set()  # running pytest servers, killed (with their process groups) on interrupt
_STOP = threading.Event()

# Third-party modules the test files import, loaded once per worker before it forks a child per
# mutant (an interpreter start with these costs seconds on a loaded machine, a fork milliseconds).
# Nothing of the project itself is imported before the fork: every mutant is imported fresh.
_PRELOAD = ("numpy", "scipy.linalg", "scipy.integrate", "fmpy", "fmpy.fmi2", "fmpy.validation",
            "fmpy.model_description", "pytest")


def _kill(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # the server, its child and what that started
    except ProcessLookupError:
        pass


def _serve(copy: str) -> None:
    """Worker server (``mutate.py --serve COPY``): preload, then for each job line on stdin fork a
    child that runs pytest in the copy; answer one JSON line per job."""
    import importlib
    os.chdir(copy)
    sys.path.insert(0, copy)
    for name in _PRELOAD:
        try:
            importlib.import_module(name)
        except ImportError:
            pass
    for line in sys.stdin:
        job = json.loads(line)
        out_path = Path(job["basetemp"] + ".out")
        t0 = time.monotonic()
        pid = os.fork()
        if pid == 0:  # the child: its own process group, so that a timeout kills all it started
            os.setpgid(0, 0)
            fd = os.open(out_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            code = 3
            try:
                import pytest
                code = int(pytest.main(job["args"]))
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code)
        status = None
        while status is None:
            done, st = os.waitpid(pid, os.WNOHANG)
            if done:
                status = st
            elif time.monotonic() - t0 > job["timeout"]:
                try:
                    os.killpg(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                os.waitpid(pid, 0)
                status = "timeout"
            else:
                time.sleep(0.02)
        dt = time.monotonic() - t0
        rc = "timeout" if status == "timeout" else (-os.WTERMSIG(status) if os.WIFSIGNALED(status)
                                                  else os.WEXITSTATUS(status))
        text = out_path.read_text(errors="replace") if out_path.exists() else ""
        print(json.dumps({"rc": rc, "seconds": dt, "output": text[-20000:]}), flush=True)


class _Worker:
    """One tree copy and its pytest server."""

    def __init__(self, copy: Path):
        self.copy = copy
        # No plugin autoloading: the selections use none, and scanning the installed distributions'
        # entry points (pytest-benchmark, hypothesis, ...) costs more than most test files.  One BLAS
        # thread: the server forks after numpy is loaded.
        # HYPOTHESIS_PROFILE: tests/conftest.py's "mutation" profile, which does not shrink a failing
        # example (a killed mutant needs the failure, not the smallest one: shrinking took minutes).
        env = dict(os.environ, PYTHONPATH=str(copy), PYTHONDONTWRITEBYTECODE="1", PYTEST_DISABLE_PLUGIN_AUTOLOAD="1",
                   OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", HYPOTHESIS_PROFILE="mutation")
        self.proc = subprocess.Popen([sys.executable, str(SCRIPT), "--serve", str(copy)],
                                     cwd=copy, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     start_new_session=True)
        _LIVE.add(self.proc)

    def pytest(self, tests: Sequence[str], timeout: float, marker: str) -> Tuple[str, float, str]:
        """Run the selection: ("survived" | "killed" | "timeout" | "crash" | "error", seconds, detail)."""
        basetemp = str(self.copy.parent / (self.copy.name + "_pytest"))
        args = ["-x", "-q", "-p", "no:cacheprovider", "--basetemp", basetemp, "-m", marker, *tests]
        self.proc.stdin.write(json.dumps({"args": args, "timeout": timeout, "basetemp": basetemp}) + "\n")
        self.proc.stdin.flush()
        answer = self.proc.stdout.readline()
        if not answer:
            raise SystemExit(f"the pytest server of {self.copy} ended unexpectedly")
        r = json.loads(answer)
        rc, dt, text = r["rc"], r["seconds"], r["output"]
        if rc == "timeout":
            return "timeout", dt, f"no result after {timeout:.0f} s"
        failed = re.findall(r"^(?:FAILED|ERROR) (.+?)(?: - .*)?$", text, re.M)
        detail = failed[0] if failed else text.strip().splitlines()[-1] if text.strip() else ""
        if rc == 0:
            return "survived", dt, ""
        if rc in (1, 2):
            return "killed", dt, detail
        if rc < 0:
            return "crash", dt, f"signal {-rc}"
        if rc == 5:
            return "error", dt, "no tests collected"
        return "crash", dt, f"pytest exit {rc}: {detail}"

    def close(self) -> None:
        try:
            self.proc.stdin.close()
            self.proc.wait(timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            _kill(self.proc)
        _LIVE.discard(self.proc)


def _carry(name: str, mutants: List[Mutant], previous: Optional[dict], log) -> Tuple[List[Mutant], List[dict]]:
    """(the mutants to run, the stored rows kept): with ``previous``, a killed mutant keeps its result."""
    if previous is None:
        return mutants, []
    path = MODULES[name].path
    if previous["sha256"] != hashlib.sha256((ROOT / path).read_bytes()).hexdigest():
        raise SystemExit(f"{name}: the stored result is of another version of {path}; run it in full")
    dead = {(r["before"], r["after"], r["start"]): r for r in previous["mutants"]
            if r["status"] in ("killed", "timeout", "crash")}
    carried = [dict(dead[(m.before, m.after, m.start)], number=m.number) for m in mutants
               if (m.before, m.after, m.start) in dead]
    mutants = [m for m in mutants if (m.before, m.after, m.start) not in dead]
    log(f"{name}: {len(carried)} mutants killed in the run of {previous['date']} kept, {len(mutants)} re-run")
    return mutants, carried


def _start_workers(name: str, tmp: Path, n: int, tests: Sequence[str], marker: str) -> Tuple[List[_Worker], float]:
    """``n`` tree copies with their pytest servers, and the unmutated selection's time [s] (it must pass)."""
    copies = []
    for w in range(n):
        copy = tmp / f"tree{w}"
        _copy_tree(ROOT, copy)
        copies.append(_Worker(copy))
    status, baseline, detail = copies[0].pytest(tests, 3600, marker)
    if status != "survived":
        raise SystemExit(f"{name}: the unmutated tests do not pass ({status}: {detail})")
    return copies, baseline


def _run_all(run_one, mutants: List[Mutant], copies: List[_Worker]) -> List[dict]:
    """``run_one(mutant, worker)`` for every mutant, each on a free worker, a thread per worker; an
    interruption kills the workers."""
    free: "queue.Queue[_Worker]" = queue.Queue()
    for c in copies:
        free.put(c)

    def one(m: Mutant) -> Optional[dict]:
        if _STOP.is_set():
            return None
        worker = free.get()
        try:
            return run_one(m, worker)
        finally:
            free.put(worker)

    pool = concurrent.futures.ThreadPoolExecutor(len(copies))
    try:
        rows = [r for r in pool.map(one, mutants) if r is not None]
    except BaseException:  # interrupted: stop the workers, then the temporary trees are removed
        _STOP.set()
        for proc in list(_LIVE):
            _kill(proc)
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown()
    for w in copies:
        w.close()
    return rows


def run_module(name: str, jobs: int, tests: Optional[Sequence[str]], only: Optional[set],
               marker: str, log, previous: Optional[dict] = None, sample: int = 1) -> dict:
    """Run a module's mutants.  With ``previous`` (a stored result of the same file), only the
    mutants that were not killed then are run again; the killed ones keep their result (tests are
    only ever added, so a killed mutant stays killed)."""
    module = MODULES[name]
    mutants, invalid = list_mutants(name)
    if only:
        mutants = [m for m in mutants if m.number in only]
    if sample > 1:
        mutants = [m for m in mutants if m.number % sample == 1]
    mutants, carried = _carry(name, mutants, previous, log)
    tests = list(tests or module.tests)
    equivalents = load_equivalents()
    original = (ROOT / module.path).read_bytes()
    t_start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix=f"mutate_{name}_") as tmp:
        copies, baseline = _start_workers(name, Path(tmp), max(1, min(jobs, len(mutants) or 1)), tests, marker)
        timeout = max(60.0, 4.0 * baseline)
        log(f"{name}: {len(mutants)} mutants ({invalid} invalid dropped), selection {' '.join(tests)}, "
            f"baseline {baseline:.1f} s, timeout {timeout:.0f} s, {len(copies)} worker(s)")

        def one(m: Mutant, worker: _Worker) -> dict:
            target = worker.copy / module.path
            try:
                target.write_bytes(m.apply(original))
                status, dt, detail = worker.pytest(tests, timeout, marker)
            finally:
                target.write_bytes(original)
            row = asdict(m)
            row.update(status=status, seconds=round(dt, 2), detail=detail)
            eq = equivalents.get((module.path, *m.key()))
            if eq is not None:
                row["equivalent"] = eq
            log(f"  #{m.number:3d} {m.operator:7s} line {m.line:4d}: {status:8s} {dt:5.1f} s  {detail[:90]}")
            return row

        rows = _run_all(one, mutants, copies)
    for row in carried:
        row.pop("equivalent", None)
        eq = equivalents.get((module.path, _norm(row["before"]), _norm(row["after"])))
        if eq is not None:
            row["equivalent"] = eq
    rows = sorted(rows + carried, key=lambda r: r["number"])
    seconds = time.monotonic() - t_start
    if previous is not None:
        seconds += previous["seconds"]  # the time the whole list took, over both runs
    return {"module": name, "path": module.path, "tests": tests, "marker": marker,
            "sha256": hashlib.sha256(original).hexdigest(), "commit": _commit(), "dirty": _dirty(),
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "seconds": round(seconds, 1), "baseline_seconds": round(baseline, 1), "invalid": invalid,
            "partial": bool(only), "sample": sample, "incremental": previous is not None and (previous.get("incremental") or
                                                                              previous["date"]),
            "mutants": rows}


def _commit() -> str:
    p = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    return p.stdout.strip()


def _dirty() -> bool:
    p = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True,
                       text=True)
    return bool(p.stdout.strip())
