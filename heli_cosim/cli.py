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
    progress = Progress(not args.quiet)
    with FmuSet(_fmus(args, scenario.fmi_version), scenario.fmi_version) as fmus:
        record = run_to_folder(fmus, scenario, out, plot=not args.no_plot, progress=progress, notice=_notice)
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


def cmd_plot(args) -> int:
    from .fileio import check_file_target
    from .plots import plot_run
    from .results import PLOT_NAME, PLOT_ROWS, load_run, summary_s_max
    data, summary = load_run(args.run, max_rows=PLOT_ROWS)
    _require([] if len(data) else [f"{Path(args.run) / 'results.csv'}: no rows to plot (the run recorded none)"])
    out = Path(args.out) if args.out else Path(args.run) / PLOT_NAME
    _require(check_file_target(out, "--out"))
    plot_run(data, out, str(summary.get("scenario", Path(args.run).name)), s_max=summary_s_max(summary))
    print(out)
    return EXIT_OK


def cmd_compare(args) -> int:
    from .fileio import check_file_target
    from .metrics import format_table
    from .plots import plot_compare
    from .results import PLOT_ROWS, load_run, summary_s_max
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
    out = Path(args.out) if args.out else Path(args.run_a) / "compare.png"
    _require(check_file_target(out, "--out"))
    print(format_table({label: summary["metrics"] for label, (_, _, summary) in zip(labels, runs)}))
    plot_compare([(label, data) for label, (_, data, _) in zip(labels, runs)], out,
                 f"{labels[0]} (solid) vs {labels[1]} (dashed)", s_max=summary_s_max(runs[0][2]))
    print(f"plot: {out}")
    return EXIT_OK


def cmd_export_ssp(args) -> int:
    from .fileio import check_file_target
    from .scenario import load_scenario, on_fmi_version
    from .ssp import export_ssp
    scenario = load_scenario(args.scenario)
    if _fmi(args) is not None:
        scenario = on_fmi_version(scenario, _fmi(args))
    out = Path(args.out) if args.out else Path(args.build_dir) / f"{scenario.name}.ssp"
    _require(check_file_target(out, "--out"))
    paths = _fmus(args, scenario.fmi_version)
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
                        progress=not args.quiet, notice=_notice)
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
                       progress=not args.quiet, notice=_notice)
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


def _pair(text: str, what: str, problems: List[str], cast=float):
    """``A,B`` as two numbers, or None with a problem recorded."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return cast(parts[0]), cast(parts[1])
    except ValueError:
        problems.append(f"{what} {text!r}: two numbers separated by a comma")
        return None


def _identify_inputs(args):
    """The rig statement, the log format and the fixed values of `identify`, every problem at once."""
    import math
    from .identify.logs import CANONICAL, LogFormat
    from .identify.model import PARAMETERS, Rig
    problems: List[str] = []
    counts = _pair(args.encoder_counts, "--encoder-counts", problems, int) or (0, 0)
    if min(counts) < 0:
        problems.append(f"--encoder-counts {args.encoder_counts}: counts per turn are >= 0")
    stops = None if args.pitch_stops.strip().lower() == "none" else _pair(args.pitch_stops, "--pitch-stops",
                                                                            problems)
    if stops and not stops[0] < stops[1]:
        problems.append(f"--pitch-stops {args.pitch_stops}: MIN must be below MAX")
    if not (args.v_max > 0 and math.isfinite(args.v_max)):
        problems.append(f"--v-max {args.v_max:g}: must be > 0")
    if not 0 <= args.validation < 0.9:
        problems.append(f"--validation {args.validation:g}: a share in [0, 0.9)")
    if not 0.2 <= args.segment <= 30:
        problems.append(f"--segment {args.segment:g}: between 0.2 and 30 s")
    fixed = {}
    for item in args.fix:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            problems.append(f"--fix {item}: NAME=VALUE, e.g. --fix Ma=1.3872")
        elif name not in PARAMETERS:
            problems.append(f"--fix {item}: {name} is not a parameter of (1)-(2); one of {', '.join(PARAMETERS)} "
                            f"(g is fixed at 9.81)")
        else:
            try:
                fixed[name] = float(value)
                if not math.isfinite(fixed[name]):
                    raise ValueError
            except ValueError:
                problems.append(f"--fix {item}: {value!r} is not a number")
    columns = {c: c for c in CANONICAL}
    for item in (args.columns.split(",") if args.columns else []):
        key, sep, value = item.partition("=")
        if not sep or key.strip() not in CANONICAL or not value.strip():
            problems.append(f"--columns {item}: NAME=COLUMN with NAME one of {', '.join(CANONICAL)}")
        else:
            columns[key.strip()] = value.strip()
    out = Path(args.out)
    if out.suffix != ".toml":
        problems.append(f"--out {out}: the rig scenario, a .toml file")
    from .fileio import check_file_target
    problems += check_file_target(out, "--out")
    _require(problems)
    rig = Rig(v_max=args.v_max, pitch_min=stops[0] if stops else None, pitch_max=stops[1] if stops else None,
              counts_pitch=counts[0], counts_yaw=counts[1], noise_std=args.noise_std)
    fmt = LogFormat(columns=columns, pitch_unit=args.pitch_unit or args.angle_unit,
                    yaw_unit=args.yaw_unit or args.angle_unit, time_unit=args.time_unit,
                    voltage_scale=args.voltage_scale)
    return rig, fmt, fixed, out


def cmd_identify(args) -> int:
    from .identify.fit import FitOptions, identify
    from .identify.logs import read_logs
    from .identify.report import short_name, write_outputs
    from .scenario import resolve_scenario_path
    from .validation import read_toml
    rig, fmt, fixed, out = _identify_inputs(args)
    template_path = resolve_scenario_path(args.template)
    template = read_toml(template_path, "scenario")
    tuning_template = read_toml(resolve_scenario_path("quanser_2dof", "tuning"), "tuning")
    logs = read_logs(args.logs, fmt, rig)
    opts = FitOptions(segment=args.segment, validation=args.validation)
    import numpy as np
    try:
        result = identify(logs, rig, fixed, opts)
    except np.linalg.LinAlgError as exc:  # a log so degenerate that even the regression is singular
        raise InputError([f"{', '.join(map(str, args.logs))}: the fit is singular on these logs ({exc}): do they "
                          f"excite both axes?"]) from None
    out.parent.mkdir(parents=True, exist_ok=True)
    paths = write_outputs(out, result, rig, template, tuning_template, [log.name for log in logs],
                          {"segment_s": opts.segment, "validation": opts.validation, "fit_rate_hz": opts.fit_rate,
                           "bootstrap": opts.bootstrap})
    if not args.quiet:
        from .identify.model import PARAMETERS, UNITS
        for n in PARAMETERS:
            if n in result.fixed:
                print(f"{n:>22} = {result.estimate[n]:<12.6g} {UNITS[n]:<10} fixed")
            else:
                lo, hi = result.interval[n]
                print(f"{n:>22} = {result.estimate[n]:<12.6g} {UNITS[n]:<10} 95 % [{lo:.5g}, {hi:.5g}]")
        for part, table in (("estimation", result.fit_estimation), ("validation", result.fit_validation)):
            for log, fit in table.items():
                print(f"fit {part} {short_name(log)}: pitch {fit['pitch']:.2f} %, yaw {fit['yaw']:.2f} %")
        for warning in result.warnings:
            print(f"warning: {warning}")
    print(f"wrote {paths['scenario']}, {paths['tuning'].name}, {paths['json'].name}, {paths['report'].name} and "
          f"{len(paths['figures'])} figure(s) in {paths['scenario'].parent}; next: heli-cosim tune "
          f"{paths['tuning']}")
    return EXIT_OK


def cmd_excite(args) -> int:
    import math
    from .build import nominal_table1
    from .fileio import check_file_target, write_text
    from .identify.excite import experiment, nominal_of, signal_table
    from .scenario import load_scenario, parse_scenario
    from .tomlwrite import dumps
    out = Path(args.out)
    problems = check_file_target(out, "--out") + (check_file_target(Path(args.signals), "--signals")
                                                  if args.signals else [])
    for name in ("duration", "budget", "yaw_span", "pitch_offset"):
        if not math.isfinite(getattr(args, name)):
            problems.append(f"--{name.replace('_', '-')}: must be finite")
    _require(problems)
    rig = load_scenario(args.rig).data if args.rig else None
    data, note = experiment(rig, nominal_of(rig, nominal_table1()), duration=args.duration, seed=args.seed,
                            budget=args.budget, pitch_span=args.pitch_span, yaw_span=args.yaw_span,
                            pitch_offset=args.pitch_offset, name=out.stem)
    parse_scenario(data, str(out), out.parent)  # what is written is a valid scenario
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text(out, dumps(data, note))
    if args.signals:
        import io
        import numpy as np
        buf = io.StringIO()
        buf.write("time,theta_ref,phi_ref,theta_ref_dot,phi_ref_dot,theta_ref_ddot,phi_ref_ddot\n")
        np.savetxt(buf, signal_table(data), delimiter=",", fmt="%.9g")
        write_text(Path(args.signals), buf.getvalue())
    print(f"wrote {out}{' and ' + args.signals if args.signals else ''}; next: heli-cosim run {out} --out RUN, "
          f"then heli-cosim identify RUN --out RIG.toml --fix Ma=... --fix la=... --fix Jy=...")
    return EXIT_OK


COMMANDS = {"build": cmd_build, "run": cmd_run, "plot": cmd_plot, "compare": cmd_compare, "info": cmd_info,
            "export-ssp": cmd_export_ssp, "sweep": cmd_sweep, "tune": cmd_tune, "reproduce": cmd_reproduce,
            "excite": cmd_excite, "identify": cmd_identify}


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
