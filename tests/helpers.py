"""What several test modules share: paths, the CLI as a child process, a
scenario to start from, the project's own TOML writer, polling on a child,
and run functions for sweep workers.  Test modules import from here, never
from each other or from conftest."""

import os
import struct
import subprocess
import sys
import time
import zipfile
import zlib
from pathlib import Path
from typing import Iterable, Tuple

from heli_cosim.scenario import load_scenario
from heli_cosim.tomlwrite import dumps as toml_text  # the writer best.toml uses: one TOML writer

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
# The laws are plain modules inside fmu_src/ (they ship inside the FMUs).
LAW_PATHS = [ROOT / "fmu_src" / "controller", ROOT / "fmu_src" / "lqri", ROOT / "fmu_src" / "common"]

BASE = load_scenario(SCENARIOS / "paper_case2.toml").data  # a scenario to derive test files from

__all__ = ["ROOT", "SCENARIOS", "LAW_PATHS", "BASE", "case2_cut", "TUNE", "toml_text", "cli", "wait_for",
           "crash_on_index_5", "Entry", "write_zip", "members_of", "zip_bomb", "with_member",
           "assert_host_ended_as_documented", "run_fmu_probe", "with_description", "WINE", "IN_CI", "host_cases",
           "need", "run_host", "needed_libraries", "fmutool"]


def case2_cut(name="short", stop_time=4.0, **simulation):
    """Paper case 2 cut to ``stop_time`` [s] (metrics from half of it), as a scenario's parsed TOML;
    ``simulation`` adds or replaces keys of its simulation table."""
    data = dict(BASE, name=name)
    data["simulation"] = {**BASE["simulation"], "stop_time": stop_time, "settle_time": stop_time / 2, **simulation}
    return data


# A small tuning file on a base.toml beside it (format: controller, parameters).
TUNE = """
name = "small"
controller_fmu = "{controller}"
scenarios = ["base.toml"]
stop_time = 3.0
settle_time = 1.0
[plants]
samples = 1
seed = 3
spread = 0.1
[parameters]
{parameters}
[objective]
effort_weight = 1e-4
[budget]
trials = 6
seed = 2
"""



def cli(*args, **kw):
    """``heli-cosim ARGS`` in a child process (text output captured)."""
    return subprocess.run([sys.executable, "-m", "heli_cosim.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=kw.pop("cwd", ROOT), timeout=kw.pop("timeout", 300), **kw)


def wait_for(predicate, proc, timeout=60.0):
    """Wait until ``predicate()`` holds while ``proc`` runs (False when it ends
    first or the time is up).  The tick is a wait on the child process itself."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        try:
            proc.wait(timeout=0.05)
            return predicate()
        except subprocess.TimeoutExpired:
            pass
    return False


def crash_on_index_5(fmu_blobs, run):
    """A sweep run function: the real run, except that run 5 kills its worker process."""
    from heli_cosim.sweep import execute_run
    if run["index"] == 5:
        os._exit(17)
    return execute_run(fmu_blobs, run)


# -- hostile FMU archives, written byte by byte ------------------------------------
# zipfile cannot write one compressed stream under several names, so a zip bomb
# of 1 GiB would take seconds of deflate; here the stream of one block of zeros is
# computed once and reused by every bomb member.

Entry = Tuple[str, int, bytes, int, int]  # name, method (0 stored, 8 deflate), raw data, crc32, size


def write_zip(target: Path, entries: Iterable[Entry]) -> Path:
    """A zip archive of ``entries`` (no zip64: every size below 4 GiB)."""
    entries = list(entries)
    with open(target, "wb") as fh:
        central = []
        for name, method, data, crc, size in entries:
            offset, raw = fh.tell(), name.encode()
            fh.write(struct.pack("<4s5H3L2H", b"PK\x03\x04", 20, 0, method, 0, 0x21, crc, len(data), size,
                                 len(raw), 0) + raw)
            fh.write(data)
            central.append(struct.pack("<4s6H3L5H2L", b"PK\x01\x02", 20, 20, 0, method, 0, 0x21, crc, len(data),
                                       size, len(raw), 0, 0, 0, 0, 0, offset) + raw)
        start = fh.tell()
        fh.write(b"".join(central))
        fh.write(struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, len(entries), len(entries), fh.tell() - start,
                             start, 0))
    return Path(target)


def members_of(fmu: Path):
    """The members of ``fmu`` as stored entries."""
    with zipfile.ZipFile(fmu) as zf:
        for info in zf.infolist():
            data = zf.read(info)
            yield info.filename, 0, data, zlib.crc32(data), len(data)


def zip_bomb(target: Path, base_fmu: Path, members: int, block: int = 64 << 20) -> Path:
    """``base_fmu`` plus ``members`` members of ``block`` zero bytes each
    (17 of 64 MiB: 1.06 GiB uncompressed in a 1.2 MB file)."""
    comp = zlib.compressobj(6, zlib.DEFLATED, -15)
    zeros = bytes(block)
    packed = comp.compress(zeros) + comp.flush()
    crc = zlib.crc32(zeros)
    bomb = [(f"resources/zeros_{i}.bin", 8, packed, crc, block) for i in range(members)]
    return write_zip(target, [*members_of(base_fmu), *bomb])


def with_member(target: Path, base_fmu: Path, name: str, data: bytes = b"x") -> Path:
    """``base_fmu`` plus one stored member called ``name`` (e.g. ``../escape.txt``)."""
    return write_zip(target, [*members_of(base_fmu), (name, 0, data, zlib.crc32(data), len(data))])


def assert_host_ended_as_documented(proc: subprocess.CompletedProcess, ending: str) -> None:
    """How a C host ends after freeing a pythonfmu (0.7) or pythonfmu3 (0.3.4)
    controller, as docs/other-tools.md and docs/fmi3.md state it.  Both export
    libraries release their static interpreter state twice at process exit
    (upstream PythonFMU #228, #229): undefined behaviour, which glibc catches or
    not depending on the heap's layout.  A host that ends with ``_exit`` after
    freeing the instance exits 0.  One that returns from ``main`` either aborts
    with glibc's heap message (SIGABRT; every run on the development machine)
    or exits 0 (the CI machine): nothing else, no other signal, no other
    status."""
    if ending == "_exit":
        assert proc.returncode == 0, proc.stderr
    elif proc.returncode != 0:
        assert proc.returncode == -6 and "free(): corrupted" in proc.stderr, (proc.returncode, proc.stderr)


def run_fmu_probe(code: str, imports: str = "", **values) -> object:
    """Run ``code`` in a child interpreter against built FMUs and return its last
    JSON print, so a crash in an FMU cannot take pytest down.  The child has
    ``json``, ``math``, ``FMICallException``, ``FmuFile``, ``CONTROLLER_INPUTS``
    and ``CONTROLLER_OUTPUTS``, the given ``imports`` lines, every keyword
    argument as a global (by its JSON form) and ``status(call)``: "ok", or the
    FMI status a call raised ("discard", "error", "fatal").  It ends with
    ``os._exit`` after flushing, as heli-cosim does (pythonfmu's export
    libraries may corrupt the heap at exit: docs/other-tools.md)."""
    import json
    import textwrap
    header = textwrap.dedent("""
        import json, math
        from fmpy.fmi1 import FMICallException
        from heli_cosim.fmu import FmuFile
        from heli_cosim.names import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS
    """) + textwrap.dedent(imports) + "".join(f"{k} = json.loads({json.dumps(json.dumps(v))})\n"
                                              for k, v in values.items()) + textwrap.dedent("""
        def status(call):
            try:
                call()
                return "ok"
            except FMICallException as exc:
                return {2: "discard", 3: "error", 4: "fatal"}.get(exc.status, str(exc.status))
    """)
    script = header + textwrap.dedent(code) + textwrap.dedent("""
        import os, sys
        sys.stdout.flush()
        os._exit(0)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, f"the FMU probe died (exit {proc.returncode}): {proc.stderr[-3000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def with_description(target: Path, base_fmu: Path, edit) -> Path:
    """A copy of ``base_fmu`` at ``target`` whose modelDescription.xml is
    ``edit(text)`` (str to str); every other member as it is (all stored)."""
    entries = []
    for name, method, data, crc, size in members_of(base_fmu):
        if name == "modelDescription.xml":
            data = edit(data.decode("utf-8")).encode("utf-8")
            crc, size = zlib.crc32(data), len(data)
        entries.append((name, method, data, crc, size))
    return write_zip(target, entries)


# -- the host tests (test_hosts.py, test_c_twin_hosts.py) ----------------------------------------------
WINE = Path("/usr/lib/wine/wine64")  # Debian's wine64 puts it here, not on PATH
IN_CI = os.environ.get("CI") == "true"
HOST_STEPS, HOST_H = 3000, 1e-3


def host_cases():
    """(parameters before initialisation, inputs held at every step, outputs) by FMU name: the same
    experiments for both FMI versions, so their figures compare (HeliSignals on paper case 1's signals)."""
    from heli_cosim.signal_source import OUTPUTS, parameters_for
    return {"HeliPlant": ({"theta_0": 0.3, "phi_dot_0": 0.2, "noise_std": 1e-4, "encoder_counts_pitch": 4096},
                          {"Vp": 5.0, "Vy": -3.0, "d_pitch": 0.1, "d_yaw": -0.05},
                          ["theta", "phi", "theta_dot", "phi_dot", "theta_true", "phi_true"]),
            "HeliSignals": (parameters_for(load_scenario(SCENARIOS / "paper_case1.toml")), {}, list(OUTPUTS))}


def need(tool_present: bool, what: str):
    """Skip without the tool on a developer's machine; CI installs it, so there a missing tool fails."""
    import pytest
    if not tool_present:
        if IN_CI:
            pytest.fail(f"{what} is missing in CI (.ci/run installs it)")
        pytest.skip(f"{what} not installed")


def run_host(cmd, cwd, env=None):
    """A host's printed table of numbers (a numpy array); the host must exit 0."""
    import numpy as np
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return np.loadtxt(proc.stdout.splitlines(), ndmin=2)


def needed_libraries(binary: Path):
    out = subprocess.run(["readelf", "-d", str(binary)], capture_output=True, text=True, check=True).stdout
    return [line.split("[")[1].rstrip("]") for line in out.splitlines() if "(NEEDED)" in line]


def fmutool(path: Path):
    return subprocess.run(["fmutool", "-input", str(path), "-check"], capture_output=True, text=True)


def run_ecos(ssp, scenario, parameter_set: str, read=()):
    """Ecos (ecospy) on the SSP package ``ssp``: the plant's theta and phi before each of the
    scenario's steps, as an (n_steps, 2) array, and the values of the variables ``read``
    (``"component::variable"``) after the last step.  Ecos extracts into $TMPDIR and leaves the
    SSP's folder there: callers point TMPDIR at their test's folder."""
    import numpy as np
    from ecospy import EcosSimulation
    sim = EcosSimulation(step_size=scenario.step_size, ssp_path=str(ssp))
    sim.init(parameter_set=parameter_set)
    try:
        out = np.empty((scenario.n_steps, 2))
        for k in range(scenario.n_steps):
            out[k] = sim.get_real("plant::theta"), sim.get_real("plant::phi")
            sim.step()
        values = tuple(sim.get_real(name) for name in read)
    finally:
        sim.terminate()
        del sim  # its FMUs' folders go with it
    return out, values
