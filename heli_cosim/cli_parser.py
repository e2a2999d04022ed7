"""The argument parser of the ``heli-cosim`` command line: one sub-parser per
command, grouped by what they work on.  Parsing only; the commands are in
:mod:`heli_cosim.cli`."""

from __future__ import annotations

import argparse
from typing import Optional

from .names import FMI_CHOICES, FMI_VERSIONS, IMPLEMENTATIONS, STUDY_IMPLEMENTATION
from .paths import DEFAULT_BUILD_DIR, DOCS_ROOT, SCENARIO_ROOT

__all__ = ["create_parser", "positive_int"]


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return value



def _add_build_dir(p: argparse.ArgumentParser, help: str = "where the FMUs are") -> None:
    p.add_argument("--build-dir", default=str(DEFAULT_BUILD_DIR), help=f"{help} (default: %(default)s)")


def _add_force(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--force", action="store_true",
                   help=f"take {what} even though heli-cosim did not write it (never an input, a built FMU or "
                        "another heli-cosim output)")


RUN_FMI_CHOICES = tuple(str(v) for v in FMI_VERSIONS)  # what --fmi of run, export-ssp, sweep and tune accepts


def _add_fmi(p: argparse.ArgumentParser, default_from: str) -> None:
    """--fmi of a command that runs (or exports) one FMI version's FMUs."""
    p.add_argument("--fmi", choices=RUN_FMI_CHOICES, default=None,
                   help=f"the FMI version of the FMUs: 2 or 3, from BUILD_DIR or BUILD_DIR/fmi3 (default: {default_from}, "
                        "else 2)")


def _add_impl(p: argparse.ArgumentParser, default: Optional[str], default_text: str) -> None:
    """--impl: which twin of the controller runs (the pythonfmu FMU or its C twin)."""
    p.add_argument("--impl", choices=IMPLEMENTATIONS, default=default,
                   help="the controller's implementation: python (HeliController / HeliLQRI, pythonfmu) or c (their "
                        f"C twins HeliControllerC / HeliLQRIC: the same law and variables) (default: {default_text})")


def create_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="heli-cosim",
        description="Build and co-simulate the adaptive NN 2-DOF helicopter controller FMU with its plant FMU.",
        epilog="Exit codes: 0 ok, 1 simulation or build failed, 2 bad input, 130 / 143 / 129 stopped by "
               "SIGINT / SIGTERM / SIGHUP.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _fmu_commands(sub)
    _run_commands(sub)
    _study_commands(sub)
    _identify_commands(sub)
    return parser


def _fmu_commands(sub) -> None:
    """The sub-parsers of build, info, export-ssp."""
    p = sub.add_parser("build", help="build the FMUs (plant, controller, baseline, signal source)",
                       description="Build HeliPlant.fmu and HeliSignals.fmu (C, compiled here) and "
                                   "HeliController.fmu and HeliLQRI.fmu (pythonfmu / pythonfmu3), as FMI 2.0 "
                                   "FMUs in BUILD_DIR and their FMI 3.0 twins in BUILD_DIR/fmi3.")
    _add_build_dir(p, "output folder")
    p.add_argument("--fmi", choices=FMI_CHOICES, default="both",
                   help="the FMI version(s) to build: 2, 3 or both (default: %(default)s)")
    p.add_argument("--verbose", action="store_true", help="show compiler and pythonfmu output")
    p.set_defaults(command="build")
    p = sub.add_parser("info", help="print an FMU's interface with units, or list the built FMUs",
                       description="Print the variables of an FMU: causality, type, start, unit, range.  Without "
                                   "a file: every FMU of the build folder, with its implementation (Python or C), "
                                   "its platforms and what a host needs to load it.")
    p.add_argument("fmu", nargs="?", help=".fmu file (default: list the FMUs of BUILD_DIR)")
    _add_fmi(p, "2")
    _add_build_dir(p)
    p.set_defaults(command="info")
    p = sub.add_parser("export-ssp", help="export a scenario as a self-contained SSP 1.0 package",
                       description="Write an SSP 1.0 package (SystemStructure.ssd plus HeliController, "
                                   "HeliPlant and HeliSignals FMUs, FMI 2.0 or, with --fmi 3, their FMI 3.0 twins) "
                                   "with the scenario's parameters as parameter bindings, runnable by a "
                                   "third-party master such as libcosim (FMI 2.0 only) or Ecos (both).")
    p.add_argument("scenario", help="scenario TOML file (closed-form signals only)")
    p.add_argument("--out", help="output .ssp file (default: BUILD_DIR/<scenario name>.ssp)")
    _add_force(p, "an existing --out file")
    _add_fmi(p, "the scenario's simulation.fmi_version")
    _add_impl(p, None, "the scenario's controller_fmu")
    _add_build_dir(p)
    p.set_defaults(command="export-ssp")


def _run_commands(sub) -> None:
    """The sub-parsers of run, plot, compare."""
    p = sub.add_parser("run", help="run a scenario file",
                       description="Run a scenario (building the FMUs first if needed); writes results.csv, "
                                   "summary.json and tracking.png and prints the metrics.")
    p.add_argument("scenario", help="scenario TOML file, e.g. scenarios/paper_case1.toml, or the name of a "
                                    "shipped scenario, e.g. paper_case1")
    p.add_argument("--out", help="output folder (default: results/<scenario name>)")
    _add_force(p, "an --out folder holding other files")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors; no progress bar")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG")
    _add_fmi(p, "the scenario's simulation.fmi_version")
    _add_impl(p, None, "the scenario's controller_fmu")
    _add_build_dir(p)
    p.set_defaults(command="run")
    p = sub.add_parser("plot", help="redraw the figure of a run folder",
                       description="Redraw the Fig. 2-style figure of a run folder.")
    p.add_argument("run", help="run folder written by 'heli-cosim run'")
    p.add_argument("--out", help="PNG file (default: RUN/tracking.png)")
    _add_force(p, "an existing --out file")
    p.set_defaults(command="plot")
    p = sub.add_parser("compare", help="overlay two runs and print their metrics side by side",
                       description="Overlay two run folders (A solid, B dashed) and print both metric tables.")
    p.add_argument("run_a", help="first run folder")
    p.add_argument("run_b", help="second run folder")
    p.add_argument("--out", help="PNG file (default: next to RUN_A)")
    _add_force(p, "an existing --out file")
    p.set_defaults(command="compare")


def _add_cluster_options(p: argparse.ArgumentParser, default_out: str) -> None:
    """--workers, --scheduler, --out, --quiet, --build-dir of the dask commands."""
    p.add_argument("--workers", type=positive_int, default=None,
                   help="local worker processes, >= 1 (default: the number of cores)")
    p.add_argument("--scheduler", help="address of an existing dask scheduler, e.g. tcp://HOST:8786 "
                                       "(its workers need heli-cosim installed)")
    p.add_argument("--out", help=f"output folder (default: {default_out})")
    _add_force(p, "an --out folder holding other files")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary print")
    _add_build_dir(p)


def _study_parser(sub, command: str, help: str, description: str, file_arg: str, file_help: str,
                  fmi_from: str, default_out: str) -> argparse.ArgumentParser:
    """A sweep's or tune's sub-parser: its file, --fmi and the cluster options."""
    p = sub.add_parser(command, help=help, description=description)
    p.add_argument(file_arg, help=file_help)
    _add_fmi(p, fmi_from)
    _add_impl(p, STUDY_IMPLEMENTATION, f"{STUDY_IMPLEMENTATION}: the same results, measured faster; docs/c-twins.md")
    _add_cluster_options(p, default_out)
    p.set_defaults(command=command)
    return p


def _study_commands(sub) -> None:
    """The sub-parsers of sweep, tune, reproduce."""
    _study_parser(sub, "sweep", "run a grid / Monte Carlo sweep on dask",
                  "Expand a sweep file into runs and execute them on dask.distributed: a local cluster of process "
                  "workers, or an existing scheduler. Re-running the same sweep skips the runs already in "
                  "OUT/runs.csv.", "sweep", "sweep TOML file, e.g. scenarios/sweeps/robustness_rig.toml",
                  "the base scenario's simulation.fmi_version", "results/sweeps/<sweep name>")
    p = _study_parser(sub, "tune", "tune a controller robustly with Optuna on dask",
                      "Robust parameter tuning (Optuna TPE or CMA-ES): every trial runs the tuning file's scenarios "
                      "on its plant samples; trials run in parallel on a local dask cluster or an existing "
                      "scheduler; the study is kept in OUT/study.journal, so the same command resumes an "
                      "interrupted tune.", "tunefile", "tuning TOML file, e.g. scenarios/tuning/nn_rig.toml",
                      "the scenarios' simulation.fmi_version", "results/tuning/<tuning name>")
    p.add_argument("--trials", type=positive_int, help="the budget (default: the file's budget.trials)")
    p = sub.add_parser("reproduce", help="measure the paper's claims: report with figures and tables",
                       description="Run the paper's cases, a one-parameter scan, the ablation, the NN studies, "
                                   "every design on the scenarios beyond the paper, the Sec. 5 fan experiment, lag "
                                   "and noise margins on a rig-like plant and the Quanser rig; write report.md, "
                                   "metrics.csv, metrics.md and the figures.")
    p.add_argument("--out", default="results/reproduction", help="report folder (default: %(default)s)")
    p.add_argument("--docs", default=str(DOCS_ROOT) if DOCS_ROOT else "",
                   help="also write DOCS/reproduction.md and its figures in DOCS/reproduction/ "
                        "(default: a checkout's docs/; none for an installed package)")
    p.add_argument("--no-docs", action="store_true", help="write only the report folder")
    p.add_argument("--scenarios", default=str(SCENARIO_ROOT),
                   help="folder of the scenario files (default: the shipped scenarios, %(default)s)")
    p.add_argument("--workers", type=positive_int, default=None,
                   help="dask workers of the grid studies (crossed NN studies, margins), >= 1 "
                        "(default: the number of cores)")
    p.add_argument("--reduced", action="store_true",
                   help="a reduced configuration: 2-s runs and two-point grids, every study in about a minute "
                        "(checks that everything runs; its numbers are not findings)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    _add_build_dir(p)
    p.set_defaults(command="reproduce")


def _identify_commands(sub) -> None:
    """The sub-parsers of excite, identify, identify-study."""
    p = sub.add_parser("excite", help="write an identification experiment (scenario, optionally its references)",
                       description="Write a scenario that runs the current design in closed loop on multisine "
                                   "references sweeping both angles within the stops and a voltage budget (the "
                                   "small fast terms dither the voltages), logged at 1 kHz. With --rig, on that "
                                   "rig's plant and design; `heli-cosim run` it and identify the run.")
    p.add_argument("--rig", help="a rig scenario: its [plant] (the simulated rig) and [controller] (the design) "
                                 "are kept (default: the FMUs' defaults)")
    p.add_argument("--out", required=True, help="the experiment scenario to write (.toml)")
    p.add_argument("--duration", type=float, default=60.0, help="length [s] (default: %(default)s)")
    p.add_argument("--seed", type=int, default=1, help="seed of the multisines' phases (default: %(default)s)")
    p.add_argument("--budget", type=float, default=0.75,
                   help="largest share of S_max the references may need through the nominal model "
                        "(default: %(default)s)")
    p.add_argument("--pitch-span", type=float, help="pitch excursion [rad] (default: 70 %% of the room to the "
                                                    "nearer stop)")
    p.add_argument("--yaw-span", type=float, default=0.8, help="yaw excursion [rad] (default: %(default)s)")
    p.add_argument("--pitch-offset", type=float, default=0.0, help="pitch centre [rad] (default: %(default)s)")
    p.add_argument("--signals", help="also write the references as CSV (time, theta_ref, phi_ref, rates, "
                                     "accelerations) for a real-time host")
    p.set_defaults(command="excite")
    p = sub.add_parser("identify", help="identify the plant (1)-(2) and the lag from logs; write a rig scenario",
                       description="Grey-box output-error identification (multiple shooting) of Jp, Jy, Ma, la, "
                                   "Dp, Dy, Kpp, Kpy, Kyp, Kyy and thrust_time_constant from logged voltages and "
                                   "angles. Writes RIG.toml (a scenario: [plant] identified, [controller] the same "
                                   "nominal model), RIG_tuning.toml, RIG.json, RIG.md and RIG_fit_N.png. Refuses "
                                   "(exit 2) when the logs do not determine a direction, naming what to --fix.")
    p.add_argument("logs", nargs="+", help="logs: CSV (time,u_pitch,u_yaw,pitch,yaw in s, V, rad), .mat, or run "
                                           "folders / results.csv of heli-cosim run")
    p.add_argument("--out", required=True, help="the rig scenario to write (RIG.toml); the other files beside it")
    p.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                   help="hold a parameter at a measured value, SI units (repeatable), e.g. --fix Ma=1.3872 "
                        "--fix la=0.186 --fix Jy=0.0432")
    p.add_argument("--encoder-counts", default="0,0", metavar="PITCH,YAW",
                   help="encoder counts per turn, e.g. 4096,8192 (default: %(default)s, not quantised)")
    p.add_argument("--noise-std", type=float, default=0.0, help="angle noise [rad], written to the scenario")
    p.add_argument("--v-max", type=float, default=24.0, help="amplifier limit [V] (default: %(default)s)")
    p.add_argument("--pitch-stops", default="-0.65,0.65", metavar="MIN,MAX",
                   help="pitch stops [rad], or 'none' (default: %(default)s)")
    p.add_argument("--columns", help="the log's column (or .mat variable) names: time=T,u_pitch=A,u_yaw=B,"
                                     "pitch=P,yaw=Y (any subset)")
    p.add_argument("--angle-unit", choices=("rad", "deg", "counts"), default="rad", help="both angles' unit")
    p.add_argument("--pitch-unit", choices=("rad", "deg", "counts"), help="pitch's unit (default: --angle-unit)")
    p.add_argument("--yaw-unit", choices=("rad", "deg", "counts"), help="yaw's unit (default: --angle-unit)")
    p.add_argument("--time-unit", choices=("s", "ms"), default="s", help="time's unit (default: %(default)s)")
    p.add_argument("--voltage-scale", type=float, default=1.0, help="logged voltage x this = volts")
    p.add_argument("--segment", type=float, default=2.0, help="shooting segment [s] (default: %(default)s)")
    p.add_argument("--validation", type=float, default=0.2,
                   help="share of each log held back for validation (default: %(default)s)")
    p.add_argument("--template", default="quanser_2dof",
                   help="scenario whose simulation, references and disturbance RIG.toml takes "
                        "(default: %(default)s)")
    p.add_argument("--quiet", action="store_true", help="print only the last line")
    p.set_defaults(command="identify")
