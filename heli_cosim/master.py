"""The co-simulation master: controller FMU and plant FMU in closed loop, on fmpy.

Coupling is Gauss-Seidel, controller first.  At each communication point
t_n = t_0 + n h (time from the step counter, never accumulated):

1. the controller receives the plant outputs x(t_n) and the references at t_n,
   and ``doStep(t_n, h)`` computes u_n from them (a sampled-data controller:
   no artificial one-step delay);
2. the plant receives sat(u_n) and the disturbance d(t_n), holds them over
   [t_n, t_n + h] and ``doStep(t_n, h)`` integrates to x(t_{n+1}).

Jacobi coupling (``simulation.coupling = "jacobi"``: both FMUs fed the
outputs of the previous communication point, as a master that steps every
FMU in parallel does, e.g. libcosim) adds one communication step of delay to
the loop: the plant integrates [t_n, t_n + h] with u_{n-1}.  For a
controller that is a phase lag, so controller-first Gauss-Seidel, the timing
of a real digital controller, is the default.

A recorded row at t_n pairs the plant state x(t_n) and the references with
the control the controller computed from them; rows are taken every
``output_interval`` from t_0 up to the last communication point before the
stop time.

The hot loop calls the fmpy FMI functions with preallocated ctypes arrays;
the plant writes its outputs straight into the controller's input buffer and
vice versa, so nothing is allocated per step.
"""

from __future__ import annotations

import enum
import time as _time
from ctypes import c_double, c_uint
from dataclasses import dataclass
from typing import Callable, List, Optional, Protocol

import numpy as np
from fmpy.fmi1 import FMICallException

from .fmu import FmuFile, FmuInstance
from .interrupts import Deferred, deferred_signals, signal_name
from .names import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, PLANT_INPUTS, PLANT_OUTPUTS
from .scenario import Scenario, check_overrides
from .signals import stack

__all__ = ["RunResult", "RunStatus", "Master", "Sink", "MemorySink", "COLUMNS", "CONTROLLER_INPUTS",
           "CONTROLLER_OUTPUTS", "PLANT_INPUTS", "PLANT_OUTPUTS"]

COLUMNS = ("time",) + CONTROLLER_INPUTS + ("d_pitch", "d_yaw") + CONTROLLER_OUTPUTS

_CHUNK = 8192  # steps of signals evaluated at once (bounded memory on long runs)
_CHUNK_ROWS = 4096  # recorded rows handed to the sink at once


class RunStatus(str, enum.Enum):
    """How a run ended (the value is what ``summary.json`` and sweep tables hold)."""

    OK = "ok"  # ran to the stop time
    DIVERGED = "diverged"  # |theta| or |phi| passed simulation.angle_limit
    FMI_ERROR = "fmi_error"  # an FMU returned an error status
    INTERRUPTED = "interrupted"  # stopped by SIGINT, SIGTERM or SIGHUP between two steps


@dataclass
class RunResult:
    """What a run produced.

    ``data`` is a numpy structured array with the fields of :data:`COLUMNS`
    (SI units); ``status`` says how the run ended.  When it stopped early
    ``complete`` is False, ``error`` says why in words (naming the FMU, the
    FMI function, the time and the FMU's log) and ``data`` holds the rows up
    to that point.
    """

    scenario: Scenario
    data: np.ndarray
    status: RunStatus
    error: Optional[str]
    wall_time: float  # [s]
    steps_done: int

    @property
    def complete(self) -> bool:
        return self.status is RunStatus.OK

    @property
    def interrupted(self) -> bool:
        return self.status is RunStatus.INTERRUPTED


class Sink(Protocol):
    """Where :meth:`Master.run` sends recorded rows, in chunks of structured
    arrays with the fields of :data:`COLUMNS`; ``data()`` returns what the
    sink keeps for :attr:`RunResult.data` (an empty array when it streams)."""

    def write(self, rows: np.ndarray) -> None: ...

    def data(self) -> np.ndarray: ...


ProgressCallback = Callable[[int, int], None]


class Master:
    """Runs scenarios on one controller FMU and one plant FMU.

    Instances are created on the first run and reused with ``fmi2Reset`` on
    later runs (extraction and instantiation happen once).
    """

    def __init__(self, controller: FmuFile, plant: FmuFile):
        controller.require(CONTROLLER_INPUTS + CONTROLLER_OUTPUTS + ("S_max",))
        plant.require(PLANT_INPUTS + PLANT_OUTPUTS)
        self.controller_file = controller
        self.plant_file = plant
        self.controller: Optional[FmuInstance] = None
        self.plant: Optional[FmuInstance] = None
        self._used = False

    # -- setup ----------------------------------------------------------------
    def _instances(self):
        if self.controller is None:
            self.controller = self.controller_file.instantiate("controller")
            self.plant = self.plant_file.instantiate("plant")
        elif self._used:
            for name in ("controller", "plant"):
                inst = getattr(self, name)
                try:
                    inst.fmu.reset()
                except FMICallException:
                    # A fatal error leaves an instance that cannot be reset: start afresh.
                    inst.free()
                    file = self.controller_file if name == "controller" else self.plant_file
                    setattr(self, name, file.instantiate(name))
                inst = getattr(self, name)
                inst.messages.clear()
        self._used = True
        return self.controller, self.plant

    def close(self) -> None:
        for inst in (self.controller, self.plant):
            if inst is not None:
                inst.free()
        self.controller = self.plant = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    # -- run -------------------------------------------------------------------
    def run(self, scenario: Scenario, progress: Optional[ProgressCallback] = None,
            sink: Optional[Sink] = None) -> RunResult:
        """Run ``scenario``; see the module docstring for the coupling.

        Recorded rows go, in chunks of structured arrays, to ``sink.write``;
        the default :class:`MemorySink` keeps them all and ``RunResult.data``
        holds them.  A streaming sink (``heli_cosim.results.CsvSink``) keeps a
        long run's memory flat; ``RunResult.data`` is ``sink.data()``.

        Bad parameter overrides raise :class:`~heli_cosim.errors.InputError`
        before any FMU call; a failure during initialisation raises
        :class:`CosimError`; a failure during stepping returns an incomplete
        :class:`RunResult`.
        """
        check_overrides(scenario, {"plant": self.plant_file, "controller": self.controller_file})
        # SIGINT / SIGTERM / SIGHUP must not land inside an FMU: a pythonfmu FMU
        # runs in this very interpreter, and an exception raised in its code is
        # fmi2Fatal.  They are recorded; the loop stops between two steps.
        with deferred_signals() as signals:
            ctrl, plant = self._initialise(scenario)
            loop = _Loop(ctrl, plant, scenario, MemorySink() if sink is None else sink, signals)
            started = _time.perf_counter()
            status, error = loop.run(progress)
        loop.flush()
        wall = _time.perf_counter() - started
        return RunResult(scenario, loop.sink.data(), status, error, wall, loop.n)

    def _initialise(self, scenario: Scenario):
        """Instances set up, parameterised and initialised for ``scenario``."""
        ctrl, plant = self._instances()
        t0 = scenario.start_time
        t_stop = t0 + scenario.n_steps * scenario.step_size
        for inst, overrides in ((ctrl, scenario.controller), (plant, scenario.plant)):
            inst.call("setupExperiment", startTime=t0, stopTime=t_stop)
            inst.set(overrides)
            inst.call("enterInitializationMode")
        for inst in (plant, ctrl):
            inst.call("exitInitializationMode")
        return ctrl, plant


class _Loop:
    """One run's stepping loop and its preallocated ctypes buffers.

    The plant writes its outputs straight into the controller's input buffer
    and the controller its Vp, Vy into the plant's, so nothing is allocated
    per step.  ``n`` is the number of steps done; ``who`` the FMU of the call
    in progress (named in an FMI error).
    """

    def __init__(self, ctrl: FmuInstance, plant: FmuInstance, scenario: Scenario, sink: "Sink",
                 signals: Deferred):
        self.ctrl, self.plant, self.scenario, self.sink = ctrl, plant, scenario, sink
        cfile, pfile = ctrl.file, plant.file
        # Controller inputs: [plant outputs (4), references (6)].
        self.c_in_vr = (c_uint * 10)(*cfile.vr(CONTROLLER_INPUTS))
        self.c_in = (c_double * 10)()
        self.x_view = (c_double * 4).from_buffer(self.c_in)  # plant outputs land here
        self.c_u_vr = (c_uint * 2)(*cfile.vr(("Vp", "Vy")))
        self.c_out_vr = (c_uint * 10)(*cfile.vr(CONTROLLER_OUTPUTS))
        self.c_out = (c_double * 10)()
        self.p_in_vr = (c_uint * 4)(*pfile.vr(PLANT_INPUTS))
        self.p_in = (c_double * 4)()
        self.u_view = (c_double * 2).from_buffer(self.p_in)  # controller's Vp, Vy land here
        self.p_out_vr = (c_uint * 4)(*pfile.vr(PLANT_OUTPUTS))
        self.u_next = (c_double * 2)()  # Jacobi: u_n, applied one step later
        self.buf = np.empty((_CHUNK_ROWS, len(COLUMNS)))
        self.row = 0
        self.n = 0
        self.who = plant
        self.stop_request = signals.signals  # non-empty once a termination signal came

    def flush(self) -> None:
        if self.row:
            self.sink.write(_structured(self.buf[:self.row]))
            self.row = 0

    def run(self, progress: Optional[ProgressCallback]):
        """Step to the stop time; returns (status, error message or None)."""
        sc = self.scenario
        t0, h, limit = sc.start_time, sc.step_size, sc.angle_limit
        try:
            self._steps(progress)
            for inst in (self.ctrl, self.plant):
                inst.call("terminate")
        except FMICallException as exc:
            return RunStatus.FMI_ERROR, str(self.who.error(exc, t0 + self.n * h))
        except _Diverged as exc:
            return RunStatus.DIVERGED, (f"diverged: |theta| or |phi| exceeded angle_limit = {limit:g} rad at "
                                        f"t = {exc.time:.6g} s")
        except _Interrupted:
            # A termination signal: stop between steps, keep what was
            # simulated; the caller decides what to write.
            return RunStatus.INTERRUPTED, (f"interrupted by {signal_name(self.stop_request[0])} at "
                                           f"t = {t0 + self.n * h:.6g} s")
        return RunStatus.OK, None

    def _steps(self, progress: Optional[ProgressCallback]) -> None:
        # The hot loop: everything it touches is a local.
        sc = self.scenario
        t0, h, n_steps, every, limit = sc.start_time, sc.step_size, sc.n_steps, sc.record_every, sc.angle_limit
        ctrl, plant = self.ctrl, self.plant
        cf, pf = ctrl.fmu, plant.fmu
        cc, pc = cf.component, pf.component
        c_set, c_step, c_get = cf.fmi2SetReal, cf.fmi2DoStep, cf.fmi2GetReal
        p_set, p_step, p_get = pf.fmi2SetReal, pf.fmi2DoStep, pf.fmi2GetReal
        c_in, c_in_vr, c_out, c_out_vr, c_u_vr = self.c_in, self.c_in_vr, self.c_out, self.c_out_vr, self.c_u_vr
        p_in, p_in_vr, p_out_vr, x_view, u_view = self.p_in, self.p_in_vr, self.p_out_vr, self.x_view, self.u_view
        c_in_np, c_out_np, p_in_np = (np.ctypeslib.as_array(b) for b in (c_in, c_out, p_in))
        jacobi = sc.coupling == "jacobi"
        u_next = self.u_next
        u_dest = u_next if jacobi else u_view
        buf, sink, chunk_rows, stop_request = self.buf, self.sink, _CHUNK_ROWS, self.stop_request
        signals = [sc.references["theta"], sc.references["phi"]]
        dist_signals = [sc.disturbances["pitch"], sc.disturbances["yaw"]]
        ref_order = [0, 3, 1, 4, 2, 5]  # [th, th', th'', ph, ph', ph''] -> FMU input order
        n, row, who = 0, 0, plant
        try:
            if stop_request:  # a signal during initialisation
                raise _Interrupted
            p_get(pc, p_out_vr, 4, x_view)  # initial state x(t_0)
            while n < n_steps:
                stop = min(n + _CHUNK, n_steps)
                times = t0 + np.arange(n, stop) * h
                refs = stack(signals, times)[:, ref_order]
                dists = stack(dist_signals, times)[:, [0, 3]]
                for i in range(stop - n):
                    t = times[i]
                    who = ctrl
                    c_in_np[4:] = refs[i]
                    c_set(cc, c_in_vr, 10, c_in)
                    c_step(cc, t, h, 1)
                    if n % every == 0:
                        c_get(cc, c_out_vr, 10, c_out)
                        u_dest[0], u_dest[1] = c_out[0], c_out[1]
                        r = buf[row]
                        r[0] = t
                        r[1:11] = c_in_np
                        r[11:13] = dists[i]
                        r[13:] = c_out_np
                        row += 1
                        if row == chunk_rows:
                            sink.write(_structured(buf))
                            row = 0
                        if limit is not None and (abs(r[1]) > limit or abs(r[2]) > limit):
                            raise _Diverged(t)
                    else:
                        c_get(cc, c_u_vr, 2, u_dest)
                    who = plant
                    p_in_np[2:] = dists[i]
                    p_set(pc, p_in_vr, 4, p_in)
                    p_step(pc, t, h, 1)
                    p_get(pc, p_out_vr, 4, x_view)
                    if jacobi:  # u_n reaches the plant one step later
                        u_view[0], u_view[1] = u_next[0], u_next[1]
                    n += 1
                    if stop_request:
                        raise _Interrupted
                if progress is not None:
                    progress(n, n_steps)
        finally:
            self.n, self.row, self.who = n, row, who


class MemorySink:
    """Keeps every recorded row in memory (the default)."""

    def __init__(self):
        self._chunks: List[np.ndarray] = []

    def write(self, rows: np.ndarray) -> None:
        self._chunks.append(rows.copy())

    def data(self) -> np.ndarray:
        if not self._chunks:
            return _structured(np.empty((0, len(COLUMNS))))
        return np.concatenate(self._chunks)


class _Interrupted(Exception):
    pass


class _Diverged(Exception):
    def __init__(self, time: float):
        self.time = time


def _structured(buf: np.ndarray) -> np.ndarray:
    dtype = np.dtype([(name, np.float64) for name in COLUMNS])
    return np.ascontiguousarray(buf).view(dtype).reshape(-1)
