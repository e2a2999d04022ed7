"""The ``heli-cosim`` command line: one function per command, and the table
that names them.  The parsers are in :mod:`heli_cosim.cli_parser`; notices,
the exit codes (0 ok, 1 failed, 2 bad input, 128 + N stopped by signal N) and
the error messages, one line per problem without a traceback, in
:mod:`heli_cosim.terminal`.
"""

from __future__ import annotations

import math
import signal
import sys
from pathlib import Path
from typing import List, Optional

from .build import DEFAULT_BUILD_DIR, build_all, ensure_built, fmi_versions, nominal_table1, version_dir
from .cli_parser import create_parser
from .cluster import check_scheduler
from .errors import InputError
from .fileio import (OWNER_FILE, check_file_target, check_folder, claim_folder, is_marked_png, output_file_problems,
                     output_folder_problems, write_text)
from .interrupts import exit_code
from .names import CONTROLLER_FMUS, FMU_NAMES, implementation_of, twin_of
from .progress import Progress
from .tomlwrite import dumps
from .validation import read_toml
from .terminal import EXIT_FAILED, EXIT_OK, end_process, notice, run_guarded, show_notices, stopped, usable_streams

__all__ = ["main", "create_parser"]


def _require(problems: List[str]) -> None:
    """Bad input: stop before anything runs."""
    if problems:
        raise InputError(problems)


def _build_dir(args) -> Path:
    """The --build-dir of `build`, checked to be a folder we can write (exit 2 otherwise)."""
    path = Path(args.build_dir)
    _require(check_folder(path, "--build-dir"))
    return path


def _fmus(args, fmi: int = 2):
    """The FMU paths of the build folder, built first if needed (only then must
    the folder be writable; ensure_built says that it builds)."""
    path = Path(args.build_dir)
    given = Path(args.build_dir) != DEFAULT_BUILD_DIR
    what = "--build-dir" if given else "build folder"
    _require([f"{what} {path}: is not a folder"] if path.exists() and not path.is_dir() else [])
    return ensure_built(path, fmi=fmi, notice=notice, what=what)


def _fmi(args) -> Optional[int]:
    """The --fmi of a command that runs one FMI version (None: not given)."""
    return None if getattr(args, "fmi", None) is None else int(args.fmi)


def _with_impl(args, scenario):
    """The scenario with its controller as the --impl twin (unchanged without --impl)."""
    from .scenario import derive  # heavy
    impl = getattr(args, "impl", None)
    if impl is None or scenario.controller_fmu not in CONTROLLER_FMUS:
        return scenario
    return derive(scenario, controller_fmu=twin_of(scenario.controller_fmu, impl))


def cmd_build(args) -> int:
    build_dir = _build_dir(args)
    build_all(build_dir, quiet=not args.verbose, fmi=args.fmi)
    for version in fmi_versions(args.fmi):  # FMI 2.0 in BUILD_DIR, FMI 3.0 in BUILD_DIR/fmi3
        for name in FMU_NAMES:
            print(f"{name}: {version_dir(build_dir, version) / f'{name}.fmu'}")
    return EXIT_OK


def cmd_run(args) -> int:
    from .fmuset import FmuSet  # heavy
    from .results import run_to_folder  # heavy
    from .scenario import load_scenario, on_fmi_version  # heavy

    scenario = load_scenario(args.scenario)  # bad input stops here, before any build or write
    if _fmi(args) is not None:  # the option overrides the file
        scenario = on_fmi_version(scenario, _fmi(args))
    scenario = _with_impl(args, scenario)
    out = Path(args.out) if args.out else Path("results") / scenario.name
    _require(check_folder(out, "--out"))
    _require(_output_folder(args, out, "run", scenario.name, inputs=[scenario.source, *_table_files(scenario)]))
    progress = Progress(not args.quiet)
    with FmuSet(_fmus(args, scenario.fmi_version), scenario.fmi_version) as fmus:
        record = run_to_folder(fmus, scenario, out, plot=not args.no_plot, progress=progress, notice=notice,
                               force=args.force)
    progress.close()
    result = record.result
    if not args.quiet:
        from .metrics import format_table  # heavy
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
            return exit_code(result.signal or signal.SIGINT)
        return EXIT_FAILED
    return EXIT_OK


def _build_dirs(args) -> List[Path]:
    """The build folder of a command (never an output), resolved."""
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
    problems = output_folder_problems(out, "--out", _build_dirs(args), inputs, _WRITES[kind])
    if problems or not out.is_dir():
        return problems
    adopt = None
    if kind == "run":
        from .results import is_legacy_run_folder  # heavy
        adopt = lambda folder: is_legacy_run_folder(folder, name)  # noqa: E731
    elif kind == "sweep":
        from .sweep.execution import is_legacy_sweep_folder  # heavy
        adopt = is_legacy_sweep_folder
    elif kind == "tune":
        from .tune.run import is_legacy_tune_folder  # heavy
        adopt = is_legacy_tune_folder
    try:
        claim_folder(out, kind, name, fingerprint, write=False, parts=parts, force=args.force, adopt=adopt)
    except InputError as exc:
        return exc.problems
    return []


def _run_files(run) -> List[Path]:
    """The files of a run folder that a command reads (never its output)."""
    from .results import CSV_NAME, SUMMARY_NAME  # heavy
    return [Path(run) / CSV_NAME, Path(run) / SUMMARY_NAME, Path(run) / OWNER_FILE, Path(run)]


def _figure_target(args, out: Path, inputs: List[Path], default: Path) -> List[str]:
    """The one rule of an output file, for a figure: a PNG this tool drew may be replaced
    (and, at the command's default place in a run folder, any PNG: a figure of an earlier release)."""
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
    from .plots import plot_run  # heavy
    from .results import PLOT_NAME, PLOT_ROWS, load_run, summary_s_max  # heavy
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
    from .metrics import format_table  # heavy
    from .plots import plot_compare  # heavy
    from .results import PLOT_ROWS, load_run, summary_s_max  # heavy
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
        notice("notice: the two runs have different settle or start times: each column's metrics are from its "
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
    from .scenario import load_scenario, on_fmi_version  # heavy
    from .ssp import COUPLING_NOTICE, export_ssp, is_our_package  # heavy
    scenario = load_scenario(args.scenario)
    if _fmi(args) is not None:
        scenario = on_fmi_version(scenario, _fmi(args))
    scenario = _with_impl(args, scenario)
    out = Path(args.out) if args.out else Path(args.build_dir) / f"{scenario.name}.ssp"
    inputs = [scenario.source, *_table_files(scenario)]
    _require(output_file_problems(out, "--out", inputs=inputs, build_dirs=_build_dirs(args), ours=is_our_package,
                                  force=args.force))
    paths = _fmus(args, scenario.fmi_version)
    if scenario.coupling == "gauss-seidel":
        notice(f"notice: {scenario.location}: {COUPLING_NOTICE}")
    export_ssp(scenario, paths, out)
    print(out)
    return EXIT_OK


def _study_start(args, spec, folder: str):
    """A sweep's or tune's checks before anything is written: its --out (default
    ``results/FOLDER/<name>``), the scheduler it names; then the FMU paths of its
    FMI version (built if needed).  Returns (out, paths)."""
    spec.run_on(_fmi(args))
    spec.run_with(args.impl)
    out = Path(args.out) if args.out else Path("results") / folder / spec.name
    _require(check_folder(out, "--out"))
    _require(_output_folder(args, out, {"sweeps": "sweep", "tuning": "tune"}[folder], spec.name, spec.fingerprint,
                            spec.parts, spec.input_files()))
    check_scheduler(args.scheduler)
    return out, _fmus(args, spec.fmi_version)


def _study_end(args, out: Path, summary, kept: str, done: str) -> int:
    """A sweep's or tune's last words: how to resume after an interruption, else the summary."""
    if summary.get("interrupted"):
        raise stopped(f"{kept}; run the same command again to resume")
    if not args.quiet:
        print((out / "summary.md").read_text(encoding="utf-8"))
        print(done)
    return EXIT_OK


def cmd_sweep(args) -> int:
    from .sweep import expand_with_fmus, load_sweep, run_sweep  # heavy
    spec = load_sweep(args.sweep)
    out, paths = _study_start(args, spec, "sweeps")
    runs = expand_with_fmus(spec, paths)
    summary = run_sweep(spec, runs, paths, out, workers=args.workers, scheduler=args.scheduler,
                        progress=not args.quiet, notice=notice, force=args.force)
    return _study_end(args, out, summary, f"{summary['runs']} of {len(runs)} runs are in {out / 'runs.csv'}",
                      f"table: {out / 'runs.csv'}  ({summary['runs_this_session']} runs this time, "
                      f"{summary['wall_time_s']:.1f} s)")


def cmd_tune(args) -> int:
    from .fmuset import FmuSet  # heavy
    from .tune import check_against_fmus, load_tune, plant_overrides, run_tune  # heavy
    spec = load_tune(args.tunefile)
    if args.trials:
        spec.trials = args.trials
    out, paths = _study_start(args, spec, "tuning")
    with FmuSet(paths, spec.fmi_version) as fmus:
        files = fmus.sections(spec.controller_fmu)
        check_against_fmus(spec, files)
        plants = plant_overrides(spec, files["plant"])
    summary = run_tune(spec, plants, paths, out, workers=args.workers, scheduler=args.scheduler,
                       progress=not args.quiet, notice=notice, force=args.force)
    return _study_end(args, out, summary, f"{summary['trials']} of {spec.trials} trials are in "
                                          f"{out / 'study.journal'}",
                      f"best scenario: {out / 'best.toml'}  ({summary['trials'] - summary['trials_before']} "
                      f"trials this time, {summary['wall_time_s']:.1f} s)")


def cmd_reproduce(args) -> int:
    from .reproduce import FULL, REDUCED, reproduce  # heavy
    _require(check_folder(Path(args.out), "--out")
             + ([] if args.no_docs or not args.docs else check_folder(Path(args.docs), "--docs")))
    paths = _fmus(args)
    log = (lambda msg: None) if args.quiet else print
    docs = None if args.no_docs or not args.docs else Path(args.docs)
    reproduce(paths, Path(args.out), Path(args.scenarios), log=log, docs_dir=docs, workers=args.workers,
              config=REDUCED if args.reduced else FULL)
    return EXIT_OK


def _implementation_line(model: str) -> str:
    """What a controller FMU is and which twin it has (empty for the plant and the signals)."""
    if model not in CONTROLLER_FMUS:
        return ""
    if implementation_of(model) == "c":
        return (f"implementation: C (no Python inside; needs libm only); its Python twin: "
                f"{twin_of(model, 'python')}.fmu, the same variables and law")
    return (f"implementation: Python (pythonfmu; the host must provide Python with numpy); its C twin: "
            f"{twin_of(model, 'c')}.fmu, the same variables and law")


def _list_fmus(args) -> int:
    """``heli-cosim info`` without a file: the FMUs of the build folder."""
    from .fmu import FmuFile  # heavy
    fmi = _fmi(args) or 2
    folder = version_dir(_build_dir(args), fmi)
    rows = [("FMU", "implementation", "platforms", "a host needs")]
    for name in FMU_NAMES:
        path = folder / f"{name}.fmu"
        if not path.is_file():
            rows.append((f"{name}.fmu", "(not built: heli-cosim build)", "", ""))
            continue
        with FmuFile(path, name, fmi) as f:
            platforms = sorted({Path(n).parts[1] for n in f.members if n.startswith("binaries/")
                                and len(Path(n).parts) > 2})
        python = name in CONTROLLER_FMUS and implementation_of(name) == "python"
        kind = "Python (pythonfmu)" if python else "C"
        needs = "Python with numpy in the host process" if python else "a C runtime and libm"
        rows.append((f"{name}.fmu", kind, ", ".join(platforms) + ("" if python else ", sources"), needs))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    print(f"FMI {fmi}.0 FMUs in {folder}:")
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
    return EXIT_OK


def cmd_info(args) -> int:
    from .fmu import FmuFile  # heavy
    from .interfaces import INFO_COLUMNS, variable_rows  # heavy
    if args.fmu is None:
        return _list_fmus(args)
    with FmuFile(args.fmu, fmi_version=None) as f:  # either version
        md = f.model_description
        print(f"{md.modelName} (FMI {md.fmiVersion} Co-Simulation, {md.generationTool})")
        if md.description:
            print(md.description)
        if _implementation_line(md.modelName):
            print(_implementation_line(md.modelName))
        rows = [INFO_COLUMNS] + variable_rows(f)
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
    from .identify.logs import CANONICAL, LogFormat  # heavy
    from .identify.model import PARAMETERS, Rig  # heavy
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
    problems += check_file_target(out, "--out")
    _require(problems)
    rig = Rig(v_max=args.v_max, pitch_min=stops[0] if stops else None, pitch_max=stops[1] if stops else None,
              counts_pitch=counts[0], counts_yaw=counts[1], noise_std=args.noise_std)
    fmt = LogFormat(columns=columns, pitch_unit=args.pitch_unit or args.angle_unit,
                    yaw_unit=args.yaw_unit or args.angle_unit, time_unit=args.time_unit,
                    voltage_scale=args.voltage_scale)
    return rig, fmt, fixed, out


def cmd_identify(args) -> int:
    from .identify.fit import FitOptions, identify  # heavy
    from .identify.logs import read_logs  # heavy
    from .identify.report import short_name, write_outputs  # heavy
    from .scenario import resolve_scenario_path  # heavy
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
        from .identify.model import PARAMETERS, UNITS  # heavy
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
    from .identify.excite import experiment, nominal_of, signal_table  # heavy
    from .scenario import load_scenario, parse_scenario  # heavy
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


def main(argv: Optional[List[str]] = None) -> int:
    show_notices()
    parser = create_parser()
    args = parser.parse_args(argv)
    args.func = COMMANDS[args.command]
    # A sweep's or tune's own process runs no FMU: signals may interrupt it anywhere.
    # Every other command defers them to safe points (see heli_cosim.interrupts).
    return run_guarded(args.func, args, raising=args.func in (cmd_sweep, cmd_tune))


def entry_point() -> None:  # pragma: no cover - what `heli-cosim` and `python -m heli_cosim.cli` run
    """Run :func:`main` and end the process with its exit code (see :func:`~heli_cosim.terminal.end_process`)."""
    usable_streams()
    end_process(main())


if __name__ == "__main__":  # pragma: no cover
    entry_point()
