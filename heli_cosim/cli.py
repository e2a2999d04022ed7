"""The ``heli-cosim`` command line.

Exit codes: 0 success, 1 the simulation (or a build) failed, 2 bad input
(scenario, run folder or FMU file), 128 + N stopped by signal N (130 SIGINT,
143 SIGTERM, 129 SIGHUP).  Errors are
printed as one line per problem, without a traceback.
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import List, Optional

from .cli_parser import create_parser
from .errors import HeliCosimError, InputError, Interrupted

__all__ = ["main", "create_parser"]


EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _require(problems: List[str]) -> None:
    """Bad input: stop before anything runs."""
    if problems:
        raise InputError(problems)


def _build_dir(args) -> Path:
    """The --build-dir of `build`, checked to be a folder we can write (exit 2 otherwise)."""
    from .fileio import check_folder
    path = Path(args.build_dir)
    _require(check_folder(path, "--build-dir"))
    return path


def _fmus(args, fmi: int = 2):
    """The FMU paths of the build folder, built first if needed (only then must
    the folder be writable; ensure_built says that it builds)."""
    from .build import DEFAULT_BUILD_DIR, ensure_built
    path = Path(args.build_dir)
    given = Path(args.build_dir) != DEFAULT_BUILD_DIR
    what = "--build-dir" if given else "build folder"
    _require([f"{what} {path}: is not a folder"] if path.exists() and not path.is_dir() else [])
    return ensure_built(path, fmi=fmi, notice=_notice, what=what)


def _stopped(what: str) -> Interrupted:
    """The error of a command that a termination signal stopped."""
    from .interrupts import pending
    signum = pending() or signal.SIGINT
    return Interrupted(what, signum)


def _fmi(args) -> Optional[int]:
    """The --fmi of a command that runs one FMI version (None: not given)."""
    return None if getattr(args, "fmi", None) is None else int(args.fmi)


def cmd_build(args) -> int:
    from .build import build_all, fmi_versions, version_dir
    from .names import FMU_NAMES
    build_dir = _build_dir(args)
    build_all(build_dir, quiet=not args.verbose, fmi=args.fmi)
    for version in fmi_versions(args.fmi):  # FMI 2.0 in BUILD_DIR, FMI 3.0 in BUILD_DIR/fmi3
        for name in FMU_NAMES:
            print(f"{name}: {version_dir(build_dir, version) / f'{name}.fmu'}")
    return EXIT_OK


def cmd_run(args) -> int:
    from .fileio import check_folder
    from .fmuset import FmuSet
    from .progress import Progress
    from .results import run_to_folder
    from .scenario import load_scenario, on_fmi_version

    scenario = load_scenario(args.scenario)  # bad input stops here, before any build or write
    if _fmi(args) is not None:  # the option overrides the file
        scenario = on_fmi_version(scenario, _fmi(args))
    out = Path(args.out) if args.out else Path("results") / scenario.name
    _require(check_folder(out, "--out"))
    _require(_output_folder(args, out, "run", scenario.name, inputs=[scenario.source, *_table_files(scenario)]))
    progress = Progress(not args.quiet)
    with FmuSet(_fmus(args, scenario.fmi_version), scenario.fmi_version) as fmus:
        record = run_to_folder(fmus, scenario, out, plot=not args.no_plot, progress=progress, notice=_notice,
                               force=args.force)
    progress.close()
    result = record.result
    if not args.quiet:
        from .metrics import format_table
        sim = result.steps_done * scenario.step_size
        print(f"{scenario.name}: {result.steps_done} steps, {sim:g} s simulated in "
              f"{result.wall_time:.2f} s wall (x{sim / max(result.wall_time, 1e-9):.0f} real time)")
        print(format_table({scenario.name: record.metrics}))
        for kind, path in record.written.items():
            print(f"{kind}: {path}")
    if not args.quiet or not result.complete:
        print(record.verdict.text)
    if not result.complete:
        print(f"{record.verdict.text}; results up to that point are in {out} (marked incomplete in summary.json)",
              file=sys.stderr)
        if result.interrupted:
            from .interrupts import exit_code
            return exit_code(result.signal or signal.SIGINT)
        return EXIT_FAILED
    return EXIT_OK


def _build_dirs(args) -> List[Path]:
    """The build folder of a command (never an output), resolved."""
    from .build import DEFAULT_BUILD_DIR
    return [Path(getattr(args, "build_dir", None) or DEFAULT_BUILD_DIR)]


# The files each kind of command writes into its folder (with every *.png).
_WRITES = {"run": ("results.csv", "summary.json", ".heli-cosim.json"),
           "sweep": ("runs.csv", "summary.json", "summary.md", ".heli-cosim.json"),
           "tune": ("study.journal", "trials.csv", "best.toml", "summary.json", "summary.md", ".heli-cosim.json")}


def _output_folder(args, out: Path, kind: str, name: str, fingerprint: str = "", parts=None,
                   inputs=()) -> List[str]:
    """The one rule of an output folder (heli_cosim.fileio.claim_folder), checked before
    anything is built or written: never the build folder, never a folder where an input would be
    overwritten; an existing folder only when it is empty or this tool's output of the same kind,
    name and experiment (or with --force)."""
    from .fileio import claim_folder, output_folder_problems
    problems = output_folder_problems(out, "--out", _build_dirs(args), inputs, _WRITES[kind])
    if problems or not out.is_dir():
        return problems
    adopt = None
    if kind == "run":
        from .results import is_legacy_run_folder
        adopt = lambda folder: is_legacy_run_folder(folder, name)  # noqa: E731
    elif kind == "sweep":
        from .sweep.execution import is_legacy_sweep_folder
        adopt = is_legacy_sweep_folder
    elif kind == "tune":
        from .tune.run import is_legacy_tune_folder
        adopt = is_legacy_tune_folder
    try:
        claim_folder(out, kind, name, fingerprint, write=False, parts=parts, force=args.force, adopt=adopt)
    except InputError as exc:
        return exc.problems
    return []


def _run_files(run) -> List[Path]:
    """The files of a run folder that a command reads (never its output)."""
    from .results import CSV_NAME, SUMMARY_NAME
    from .fileio import OWNER_FILE
    return [Path(run) / CSV_NAME, Path(run) / SUMMARY_NAME, Path(run) / OWNER_FILE, Path(run)]


def _figure_target(args, out: Path, inputs: List[Path], default: Path) -> List[str]:
    """The one rule of an output file, for a figure: a PNG this tool drew may be replaced
    (and, at the command's default place in a run folder, any PNG: a figure of an earlier release)."""
    from .fileio import is_marked_png, output_file_problems

    def ours(path: Path) -> bool:
        if is_marked_png(path):
            return True
        try:
            same = path.resolve() == default.resolve()
            with open(path, "rb") as fh:
                return same and fh.read(8) == b"\x89PNG\r\n\x1a\n"
        except OSError:
            return False
    return output_file_problems(out, "--out", inputs=inputs, build_dirs=_build_dirs(args), ours=ours,
                                force=args.force)


def cmd_plot(args) -> int:
    from .plots import plot_run
    from .results import PLOT_NAME, PLOT_ROWS, load_run, summary_s_max
    default = Path(args.run) / PLOT_NAME
    out = Path(args.out) if args.out else default
    _require(_figure_target(args, out, _run_files(args.run), default))  # before reading: nothing is its input
    data, summary = load_run(args.run, max_rows=PLOT_ROWS)
    _require([] if len(data) else [f"{Path(args.run) / 'results.csv'}: no rows to plot (the run recorded none)"])
    plot_run(data, out, str(summary.get("scenario", Path(args.run).name)), s_max=summary_s_max(summary))
    print(out)
    return EXIT_OK


def _run_fmi_version(summary) -> str:
    """The FMI version a run folder's FMUs had ("2.0", "3.0"; "?" for a summary that says none)."""
    fmus = summary.get("fmus")
    found = {str(f.get("fmiVersion")) for f in fmus.values() if isinstance(f, dict) and f.get("fmiVersion")} \
        if isinstance(fmus, dict) else set()
    if len(found) == 1:
        return found.pop()
    version = summary.get("fmi_version")
    return f"{version}.0" if isinstance(version, int) and not isinstance(version, bool) else "?"


def cmd_compare(args) -> int:
    from .metrics import format_table
    from .plots import plot_compare
    from .results import PLOT_ROWS, load_run, summary_s_max
    default = Path(args.run_a) / "compare.png"
    out = Path(args.out) if args.out else default
    _require(_figure_target(args, out, _run_files(args.run_a) + _run_files(args.run_b), default))
    runs = []
    problems: List[str] = []
    for run in (args.run_a, args.run_b):
        try:
            runs.append((run, *load_run(run, max_rows=PLOT_ROWS)))
        except InputError as exc:
            problems += exc.problems
    problems += [f"{Path(run) / 'results.csv'}: no rows to plot (the run recorded none)"
                 for run, data, _ in runs if not len(data)]
    _require(problems)
    settles = {(s["metrics"].get("settle_time"), (s.get("simulation") or {}).get("start_time")) for _, _, s in runs}
    if len(settles) > 1:
        _notice("notice: the two runs have different settle or start times: each column's metrics are from its "
                "own run's settle time (see the table's heading)")
    labels = [str(summary.get("scenario", Path(run).name)) for run, _, summary in runs]
    if labels[0] == labels[1]:  # the same scenario twice: tell them apart by their folders' names, kept short
        names = [Path(run).resolve().name[:24] for run, _, _ in runs]
        labels = [f"A: {names[0]}", f"B: {names[1]}"] if names[0] != names[1] else ["A", "B"]
    versions = [_run_fmi_version(summary) for _, _, summary in runs]
    if versions[0] != versions[1]:  # an FMI 2.0 run against an FMI 3.0 one: say which is which
        labels = [f"{label} (FMI {version})" for label, version in zip(labels, versions)]
    print(format_table({label: summary["metrics"] for label, (_, _, summary) in zip(labels, runs)}))
    plot_compare([(label, data) for label, (_, data, _) in zip(labels, runs)], out,
                 f"{labels[0]} (solid) vs {labels[1]} (dashed)", s_max=summary_s_max(runs[0][2]))
    print(f"plot: {out}")
    return EXIT_OK


def _table_files(scenario) -> List[Path]:
    """The signal table files a scenario reads (inputs too)."""
    base = scenario.source.parent if scenario.source else Path(".")
    files = []
    for section in ("reference", "disturbance"):
        table = scenario.data.get(section)
        for spec in (table.values() if isinstance(table, dict) else ()):
            if isinstance(spec, dict) and spec.get("kind") == "table" and isinstance(spec.get("file"), str):
                files.append(base / spec["file"])
    return files


def cmd_export_ssp(args) -> int:
    from .fileio import output_file_problems
    from .scenario import load_scenario, on_fmi_version
    from .ssp import COUPLING_NOTICE, export_ssp, is_our_package
    scenario = load_scenario(args.scenario)
    if _fmi(args) is not None:
        scenario = on_fmi_version(scenario, _fmi(args))
    out = Path(args.out) if args.out else Path(args.build_dir) / f"{scenario.name}.ssp"
    inputs = [scenario.source, *_table_files(scenario)]
    _require(output_file_problems(out, "--out", inputs=inputs, build_dirs=_build_dirs(args), ours=is_our_package,
                                  force=args.force))
    paths = _fmus(args, scenario.fmi_version)
    if scenario.coupling == "gauss-seidel":
        _notice(f"notice: {scenario.location}: {COUPLING_NOTICE}")
    export_ssp(scenario, paths, out)
    print(out)
    return EXIT_OK


def _study_start(args, spec, folder: str):
    """A sweep's or tune's checks before anything is written: its --out (default
    ``results/FOLDER/<name>``), the scheduler it names; then the FMU paths of its
    FMI version (built if needed).  Returns (out, paths)."""
    from .cluster import check_scheduler
    from .fileio import check_folder
    spec.run_on(_fmi(args))
    out = Path(args.out) if args.out else Path("results") / folder / spec.name
    _require(check_folder(out, "--out"))
    _require(_output_folder(args, out, {"sweeps": "sweep", "tuning": "tune"}[folder], spec.name, spec.fingerprint,
                            spec.parts, spec.input_files()))
    check_scheduler(args.scheduler)
    return out, _fmus(args, spec.fmi_version)


def _study_end(args, out: Path, summary, kept: str, done: str) -> int:
    """A sweep's or tune's last words: how to resume after an interruption, else the summary."""
    if summary.get("interrupted"):
        raise _stopped(f"{kept}; run the same command again to resume")
    if not args.quiet:
        print((out / "summary.md").read_text(encoding="utf-8"))
        print(done)
    return EXIT_OK


def cmd_sweep(args) -> int:
    from .sweep import expand_with_fmus, load_sweep, run_sweep
    spec = load_sweep(args.sweep)
    out, paths = _study_start(args, spec, "sweeps")
    runs = expand_with_fmus(spec, paths)
    summary = run_sweep(spec, runs, paths, out, workers=args.workers, scheduler=args.scheduler,
                        progress=not args.quiet, notice=_notice, force=args.force)
    return _study_end(args, out, summary, f"{summary['runs']} of {len(runs)} runs are in {out / 'runs.csv'}",
                      f"table: {out / 'runs.csv'}  ({summary['runs_this_session']} runs this time, "
                      f"{summary['wall_time_s']:.1f} s)")


def _notice(text: str) -> None:
    print(text, file=sys.stderr)


def cmd_tune(args) -> int:
    from .fmuset import FmuSet
    from .tune import check_against_fmus, load_tune, plant_overrides, run_tune
    spec = load_tune(args.tunefile)
    if args.trials:
        spec.trials = args.trials
    out, paths = _study_start(args, spec, "tuning")
    with FmuSet(paths, spec.fmi_version) as fmus:
        files = fmus.sections(spec.controller_fmu)
        check_against_fmus(spec, files)
        plants = plant_overrides(spec, files["plant"])
    summary = run_tune(spec, plants, paths, out, workers=args.workers, scheduler=args.scheduler,
                       progress=not args.quiet, notice=_notice, force=args.force)
    return _study_end(args, out, summary, f"{summary['trials']} of {spec.trials} trials are in "
                                          f"{out / 'study.journal'}",
                      f"best scenario: {out / 'best.toml'}  ({summary['trials'] - summary['trials_before']} "
                      f"trials this time, {summary['wall_time_s']:.1f} s)")


def cmd_reproduce(args) -> int:
    from .fileio import check_folder
    from .reproduce import FULL, REDUCED, reproduce
    _require(check_folder(Path(args.out), "--out")
             + ([] if args.no_docs or not args.docs else check_folder(Path(args.docs), "--docs")))
    paths = _fmus(args)
    log = (lambda msg: None) if args.quiet else print
    docs = None if args.no_docs or not args.docs else Path(args.docs)
    reproduce(paths, Path(args.out), Path(args.scenarios), log=log, docs_dir=docs, workers=args.workers,
              config=REDUCED if args.reduced else FULL)
    return EXIT_OK


def cmd_info(args) -> int:
    from .fmu import FmuFile
    with FmuFile(args.fmu, fmi_version=None) as f:  # either version
        md = f.model_description
        print(f"{md.modelName} (FMI {md.fmiVersion} Co-Simulation, {md.generationTool})")
        if md.description:
            print(md.description)
        rows = [("name", "causality", "type", "start", "unit", "min", "max", "description")]
        order = {"input": 0, "output": 1, "parameter": 2}
        for v in sorted(f.variables.values(), key=lambda v: order.get(v.causality, 3)):
            rows.append((v.name, v.causality, v.type, "" if v.start is None else str(v.start),
                         v.unit or "", "" if v.min is None else f"{v.min:g}",
                         "" if v.max is None else f"{v.max:g}", v.description))
        widths = [max(len(r[i]) for r in rows) for i in range(7)]
        for i, r in enumerate(rows):
            print("  ".join(c.ljust(w) for c, w in zip(r[:7], widths)) + "  " + r[7])
            if i == 0:
                print("  ".join("-" * w for w in widths) + "  " + "-" * 11)
    return EXIT_OK


COMMANDS = {"build": cmd_build, "run": cmd_run, "plot": cmd_plot, "compare": cmd_compare, "info": cmd_info,
            "export-ssp": cmd_export_ssp, "sweep": cmd_sweep, "tune": cmd_tune, "reproduce": cmd_reproduce}


_SHOW_WARNING = None  # Python's own warning display, for warnings that are not ours


def _show_notice(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings of our own (an earlier release's spelling in an input file) as one notice line each;
    any other as Python shows it."""
    from .errors import DeprecatedSpelling
    if issubclass(category, DeprecatedSpelling):
        print(f"notice: {message}", file=sys.stderr)
    else:
        _SHOW_WARNING(message, category, filename, lineno, file, line)


def main(argv: Optional[List[str]] = None) -> int:
    import warnings
    from .errors import DeprecatedSpelling
    from .interrupts import deferred_signals, exit_code, raising_signals, signal_name
    warnings.simplefilter("default", DeprecatedSpelling)  # once per file and key
    if warnings.showwarning is not _show_notice:
        global _SHOW_WARNING
        _SHOW_WARNING, warnings.showwarning = warnings.showwarning, _show_notice
    parser = create_parser()
    args = parser.parse_args(argv)
    args.func = COMMANDS[args.command]
    # A sweep's or tune's own process runs no FMU: signals may interrupt it anywhere.
    # Every other command defers them to safe points (see heli_cosim.interrupts).
    guard = raising_signals() if args.func in (cmd_sweep, cmd_tune) else deferred_signals()
    with guard as signals:
        try:
            code = args.func(args)
        except InputError as exc:
            for problem in exc.problems:
                print(f"error: {problem}", file=sys.stderr)
            code = EXIT_BAD_INPUT
        except Interrupted as exc:
            print(f"interrupted by {signal_name(exc.signum)}: {exc}", file=sys.stderr)
            code = exc.exit_code
        except HeliCosimError as exc:
            print(f"error: {exc}", file=sys.stderr)
            code = exc.exit_code
        except BrokenPipeError:  # `heli-cosim info X | head`: the reader has what it wanted
            import os
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            code = EXIT_OK
        except OSError as exc:  # a full disk, a folder removed under us, ...
            where = f": {exc.filename}" if exc.filename else ""
            print(f"error: {exc.strerror or exc}{where}; nothing half-written was left", file=sys.stderr)
            code = EXIT_FAILED
        except KeyboardInterrupt:
            print("interrupted: nothing half-written was left behind", file=sys.stderr)
            code = exit_code(signals.received or signal.SIGINT)
        if signals and code in (EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT):
            name = signal_name(signals.received)
            print(f"interrupted by {name}: what was finished is complete on disk", file=sys.stderr)
            code = exit_code(signals.received)
    return code


_ASCII = {"°": " deg", "±": "+-", "×": "x", "·": "*", "≤": "<=", "≥": ">=", "−": "-", "θ": "theta", "φ": "phi",
          "…": "...", "⁻": "^-", "¹": "1", "²": "2", "³": "3", "⁰": "0", "⁴": "4", "⁵": "5", "⁶": "6", "⁷": "7",
          "⁸": "8", "⁹": "9", "Γ": "Gamma", "σ": "sigma", "γ": "gamma", "Ξ": "Xi", "’": "'", "–": "-", "—": "-"}


def _ascii_fallback(exc: UnicodeEncodeError):
    """An encoding error handler: what an ASCII (or other narrow) terminal can show of our symbols."""
    text = exc.object[exc.start:exc.end]
    return "".join(_ASCII.get(c, "?") for c in text), exc.end


def _usable_streams() -> None:
    """Standard streams every message can go to: a closed one (``>&-``) goes to
    the null device, and one whose encoding cannot show a character
    (``LC_ALL=C``, ``PYTHONIOENCODING=ascii``) spells it in ASCII."""
    import codecs
    import os
    codecs.register_error("heli_cosim_ascii", _ascii_fallback)
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        if stream is None:  # the descriptor was closed when the process started
            setattr(sys, name, open(os.devnull, "w", encoding="utf-8"))
        elif hasattr(stream, "reconfigure"):
            try:
                stream.reconfigure(errors="heli_cosim_ascii")
            except (ValueError, OSError):  # pragma: no cover - a stream that cannot be reconfigured
                pass


def entry_point() -> None:  # pragma: no cover - what `heli-cosim` and `python -m heli_cosim.cli` run
    """Run :func:`main` and end the process with its exit code, without the
    interpreter's exit-time teardown.

    pythonfmu 0.7's export library releases its static interpreter state twice
    at process exit (upstream PythonFMU #228, #229); in a Python host that has
    loaded a pythonfmu FMU the heap is then corrupt, and the process
    sometimes aborts after its work is done ("corrupted double-linked list",
    SIGABRT).  Every file is closed and every FMU freed when main returns, so
    the process flushes its streams and ends with os._exit instead."""
    import os
    _usable_streams()
    code = main()
    from .scratch import remove_process_folder
    remove_process_folder()  # what atexit would do: os._exit below skips it
    try:
        sys.stdout.flush()
    except (OSError, ValueError):  # a closed pipe: the reader has gone
        pass
    try:
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry_point()
