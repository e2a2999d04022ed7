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

The divergence guard checks |theta| and |phi| after every step (not only on
recorded rows), so the time it reports is that of the first state beyond
``angle_limit``, whatever the output interval.

The master runs a pair of one FMI version, 2.0 or 3.0, with the same loop:
:class:`~heli_cosim.fmu.FmuInstance` gives both versions one life cycle and
the same three raw calls (``fast_calls``), and a scenario states the version
it runs on (``simulation.fmi_version``).

The hot loop calls fmpy's ctypes FMI functions with preallocated ctypes
arrays whose layout is derived from :mod:`heli_cosim.names` (and asserted
once, at import): the plant writes its outputs straight into the
controller's input buffer and vice versa, so nothing is allocated per step.
"""

from __future__ import annotations

import time as _time
from ctypes import c_double, c_uint
from dataclasses import dataclass
from typing import Any, Callable, List, Optional, Protocol

import numpy as np
from fmpy.fmi1 import FMICallException

from .errors import CosimError, FmuLoadError, InputError
from .fmu import FastCalls, FmuFile, FmuInstance
from .interrupts import Deferred, deferred_signals, signal_name
from .law_checks import controller_problems
from .names import (ANGLES, COLUMNS, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, DISTURBANCE_INPUTS, PLANT_INPUTS,
                    PLANT_OUTPUTS, REFERENCE_SIGNALS, S_MAX, VOLTAGES, reference_channel)
from .outcomes import RunStatus  # importable from master too
from .scenario import Scenario, check_overrides
from .signals import stack

__all__ = ["RunResult", "RunStatus", "Master", "Sink", "MemorySink", "COLUMNS", "CONTROLLER_INPUTS",
           "CONTROLLER_OUTPUTS", "PLANT_INPUTS", "PLANT_OUTPUTS"]

_CHUNK = 8192  # steps of signals evaluated at once (bounded memory on long runs)
_CHUNK_ROWS = 4096  # recorded rows handed to the sink at once


@dataclass
class RunResult:
    """What a run produced.

    ``data`` is a numpy structured array with the fields of :data:`COLUMNS`
    (SI units); ``status`` says how the run ended.  When it stopped early
    ``complete`` is False, ``error`` says why in words (naming the FMU, the
    FMI function, the time and the FMU's log) and ``data`` holds the rows up
    to that point.  ``signal`` is the signal number that interrupted it.
    """

    scenario: Scenario
    data: np.ndarray
    status: RunStatus
    error: Optional[str]
    wall_time: float  # [s]
    steps_done: int
    signal: Optional[int] = None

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


def _block(columns, names) -> slice:
    """The slice of ``columns`` that holds ``names``, in that order (the layout
    the loop's buffer copies rely on); ``AssertionError`` otherwise."""
    first = columns.index(names[0])
    block = slice(first, first + len(names))
    assert tuple(columns[block]) == tuple(names), f"{names} are not one block of {columns}"
    return block


# The buffer layout, derived from the names once.  The plant writes its outputs
# straight into the first slots of the controller's input buffer, and the
# controller's voltages are the plant's first inputs.
_X_IN_CONTROLLER = _block(CONTROLLER_INPUTS, PLANT_OUTPUTS)
_REFS_IN_CONTROLLER = _block(CONTROLLER_INPUTS, REFERENCE_SIGNALS)
_U_IN_CONTROLLER = _block(CONTROLLER_OUTPUTS, VOLTAGES)
_U_IN_PLANT = _block(PLANT_INPUTS, VOLTAGES)
_D_IN_PLANT = _block(PLANT_INPUTS, DISTURBANCE_INPUTS)
assert _X_IN_CONTROLLER.start == 0 and _U_IN_CONTROLLER.start == 0 and _U_IN_PLANT.start == 0
_ROW_TIME = COLUMNS.index("time")
_ROW_INPUTS = _block(COLUMNS, CONTROLLER_INPUTS)
_ROW_DISTURBANCES = _block(COLUMNS, DISTURBANCE_INPUTS)
_ROW_OUTPUTS = _block(COLUMNS, CONTROLLER_OUTPUTS)
# Reference signals evaluate per axis as [value, rate, acceleration]: where each input's channel is.
_REF_ORDER = [3 * axis + order for axis, order in map(reference_channel, REFERENCE_SIGNALS)]
_ANGLES = (PLANT_OUTPUTS.index("theta"), PLANT_OUTPUTS.index("phi"))  # the divergence guard's
_FMI_WARNING = 1  # fmi2Warning = fmi3Warning: a status above it is a failure


class Master:
    """Runs scenarios on one controller FMU and one plant FMU of one FMI
    version (``fmi_version``: 2 or 3; a pair of two versions is an
    :class:`~heli_cosim.errors.FmuLoadError` naming both files).

    Instances are created on the first run and reused with a reset
    (fmi2Reset / fmi3Reset) on later runs (extraction and instantiation
    happen once).
    """

    def __init__(self, controller: FmuFile, plant: FmuFile):
        controller.require(CONTROLLER_INPUTS + CONTROLLER_OUTPUTS + (S_MAX,))
        plant.require(PLANT_INPUTS + PLANT_OUTPUTS)
        controller.check_interface(CONTROLLER_INPUTS, CONTROLLER_OUTPUTS)
        plant.check_interface(PLANT_INPUTS, PLANT_OUTPUTS)
        if controller.fmi_version != plant.fmi_version:
            raise FmuLoadError(f"{controller.path} is an FMI {controller.fmi_version}.0 FMU and {plant.path} an "
                               f"FMI {plant.fmi_version}.0 FMU: a master runs a pair of one FMI version")
        self.controller_file = controller
        self.plant_file = plant
        self.fmi_version: int = controller.fmi_version
        self.controller: Optional[FmuInstance] = None
        self.plant: Optional[FmuInstance] = None
        self._used = False

    def controller_parameter(self, scenario: Scenario, name: str) -> Any:
        """The value ``name`` takes in a run of ``scenario``: its override,
        else the controller FMU's declared start value."""
        if name in scenario.controller:
            return scenario.controller[name]
        return self.controller_file.variables[name].start

    def s_max(self, scenario: Scenario) -> float:
        """The saturation bound S_max [V] of a run of ``scenario``."""
        return float(self.controller_parameter(scenario, S_MAX))

    def check(self, scenario: Scenario) -> None:
        """:class:`~heli_cosim.errors.InputError` listing every reason these
        FMUs cannot run ``scenario``: another FMI version than its
        ``simulation.fmi_version``, bad parameter overrides, controller
        parameters the FMU's law would refuse (:mod:`heli_cosim.law_checks`)."""
        problems = []
        if scenario.fmi_version != self.fmi_version:
            problems.append(f"{scenario.location}: simulation.fmi_version: the scenario runs on FMI "
                            f"{scenario.fmi_version}.0, and {self.controller_file.path} and {self.plant_file.path} "
                            f"are FMI {self.fmi_version}.0 FMUs")
        try:
            check_overrides(scenario, {"plant": self.plant_file, "controller": self.controller_file})
        except InputError as exc:
            problems += exc.problems
        else:  # values of the right types and ranges: what the law itself would refuse at initialisation
            problems += [f"{scenario.location}: controller: {problem}" for problem in
                         controller_problems(self.controller_file.model_identifier, scenario.controller,
                                             self.controller_file)]
        if problems:
            raise InputError(problems)

    # -- setup ----------------------------------------------------------------
    def _instances(self):
        if self.controller is None:
            self.controller = self.controller_file.instantiate("controller")
            self.plant = self.plant_file.instantiate("plant")
            try:
                _check_angle_outputs(self.plant)
            except BaseException:
                self.close()
                raise
        elif self._used:
            for name in ("controller", "plant"):
                inst = getattr(self, name)
                try:
                    inst.reset()
                except CosimError:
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
            sink: Optional[Sink] = None, checked: bool = False) -> RunResult:
        """Run ``scenario``; see the module docstring for the coupling.

        Recorded rows go, in chunks of structured arrays, to ``sink.write``;
        the default :class:`MemorySink` keeps them all and ``RunResult.data``
        holds them.  A streaming sink (``heli_cosim.results.CsvSink``) keeps a
        long run's memory flat; ``RunResult.data`` is ``sink.data()``.

        A scenario these FMUs cannot run (:meth:`check`: its FMI version,
        bad parameter overrides) raises :class:`~heli_cosim.errors.InputError`
        before any FMU call (``checked``: the caller has just called
        :meth:`check`); a failure during
        initialisation raises :class:`CosimError`; a failure during stepping
        returns an incomplete :class:`RunResult`.
        """
        if not checked:
            self.check(scenario)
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
        return RunResult(scenario, loop.sink.data(), status, error, wall, loop.n,
                         signals.received if status is RunStatus.INTERRUPTED else None)

    def _initialise(self, scenario: Scenario):
        """Instances set up, parameterised and initialised for ``scenario``."""
        ctrl, plant = self._instances()
        t0 = scenario.start_time
        t_stop = t0 + scenario.n_steps * scenario.step_size
        for inst, overrides in ((ctrl, scenario.controller), (plant, scenario.plant)):
            inst.setup_experiment(t0, t_stop)  # FMI 3.0: the times go with enterInitializationMode
            inst.set(overrides)
            inst.enter_initialization_mode()
        for inst in (plant, ctrl):
            inst.exit_initialization_mode()
        return ctrl, plant


_PROBE_ANGLES = (0.25, -0.5)  # [rad] distinct initial angles: a swap of theta and phi shows


def _check_angle_outputs(plant: FmuInstance) -> None:
    """A plant whose modelDescription names its angle outputs' value
    references other than its binary serves them (a swapped theta / phi pair
    runs, and is judged on the wrong axes): initialised from two distinct
    initial angles, its outputs must read them back.  The instance is reset
    afterwards.  Skipped for a plant without theta_0 / phi_0."""
    names = ("theta_0", "phi_0")
    if not all(n in plant.file.variables for n in names):
        return
    if plant.fmi_version == 2:  # the FMI call itself: not an experiment of a run
        plant.call("setupExperiment", startTime=0.0, stopTime=None)
    plant.set(dict(zip(names, _PROBE_ANGLES)))
    plant.enter_initialization_mode()
    plant.exit_initialization_mode()
    got = plant.get_real(list(ANGLES))
    plant.reset()
    plant.messages.clear()
    if not all(abs(g - w) <= 1e-9 + 0.01 * abs(w) for g, w in zip(got, _PROBE_ANGLES)):
        raise FmuLoadError(f"{plant.file.path}: initialised at theta_0 = {_PROBE_ANGLES[0]}, phi_0 = "
                           f"{_PROBE_ANGLES[1]} rad, its outputs {', '.join(ANGLES)} read "
                           f"{', '.join(f'{g:.6g}' for g in got)}: the modelDescription's value references of the "
                           "angles do not match the FMU (swapped?)")


class _Loop:
    """One run's stepping loop and its preallocated ctypes buffers.

    The plant writes its outputs straight into the controller's input buffer
    and the controller its voltages into the plant's, so nothing is allocated
    per step.  ``n`` is the number of steps done; ``who`` the FMU of the call
    in progress (named in an FMI error).
    """

    def __init__(self, ctrl: FmuInstance, plant: FmuInstance, scenario: Scenario, sink: "Sink",
                 signals: Deferred):
        self.ctrl, self.plant, self.scenario, self.sink = ctrl, plant, scenario, sink
        cfile, pfile = ctrl.file, plant.file

        def vrs(file, names):
            return (c_uint * len(names))(*file.vr(names))
        self.c_in_vr, self.c_in = vrs(cfile, CONTROLLER_INPUTS), (c_double * len(CONTROLLER_INPUTS))()
        self.x_view = (c_double * len(PLANT_OUTPUTS)).from_buffer(self.c_in)  # plant outputs land here
        self.c_u_vr = vrs(cfile, VOLTAGES)
        self.c_out_vr, self.c_out = vrs(cfile, CONTROLLER_OUTPUTS), (c_double * len(CONTROLLER_OUTPUTS))()
        self.p_in_vr, self.p_in = vrs(pfile, PLANT_INPUTS), (c_double * len(PLANT_INPUTS))()
        self.u_view = (c_double * len(VOLTAGES)).from_buffer(self.p_in)  # the controller's voltages land here
        self.p_out_vr = vrs(pfile, PLANT_OUTPUTS)
        self.u_next = (c_double * len(VOLTAGES))()  # Jacobi: u_n, applied one step later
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
                inst.terminate()
        except FMICallException as exc:
            return RunStatus.FMI_ERROR, str(self.who.error(exc, t0 + self.n * h))
        except _Diverged as exc:
            return RunStatus.DIVERGED, (f"|theta| or |phi| exceeded angle_limit = {limit:g} rad at "
                                        f"t = {exc.time:.6g} s")
        except _Interrupted:
            # A termination signal: stop between steps, keep what was
            # simulated; the caller decides what to write.
            return RunStatus.INTERRUPTED, (f"interrupted by {signal_name(self.stop_request[0])} at "
                                           f"t = {t0 + self.n * h:.6g} s")
        return RunStatus.OK, None

    def _steps(self, progress: Optional[ProgressCallback]) -> None:
        # The hot loop: everything it touches is a local, and the FMI calls are
        # fmpy's ctypes functions (FmuInstance.fast_calls) with the status checked here.
        sc = self.scenario
        t0, h, n_steps, every = sc.start_time, sc.step_size, sc.n_steps, sc.record_every
        limit = float("inf") if sc.angle_limit is None else sc.angle_limit
        ctrl, plant = self.ctrl, self.plant
        c_calls, p_calls = ctrl.fast_calls(), plant.fast_calls()
        c_set, c_step, c_get = c_calls.set_reals, c_calls.do_step, c_calls.get_reals
        p_set, p_step, p_get = p_calls.set_reals, p_calls.do_step, p_calls.get_reals
        c_in, c_in_vr, c_out, c_out_vr, c_u_vr = self.c_in, self.c_in_vr, self.c_out, self.c_out_vr, self.c_u_vr
        p_in, p_in_vr, p_out_vr, x_view, u_view = self.p_in, self.p_in_vr, self.p_out_vr, self.x_view, self.u_view
        n_c_in, n_c_out, n_p_in, n_x, n_u = len(c_in), len(c_out), len(p_in), len(x_view), len(u_view)
        c_in_np, c_out_np, p_in_np = (np.ctypeslib.as_array(b) for b in (c_in, c_out, p_in))
        refs_at, d_at = _REFS_IN_CONTROLLER, _D_IN_PLANT
        row_t, row_in, row_d, row_out = _ROW_TIME, _ROW_INPUTS, _ROW_DISTURBANCES, _ROW_OUTPUTS
        a_th, a_ph = _ANGLES
        warning = _FMI_WARNING
        jacobi = sc.coupling == "jacobi"
        u_next = self.u_next
        u_dest = u_next if jacobi else u_view
        buf, sink, chunk_rows, stop_request = self.buf, self.sink, _CHUNK_ROWS, self.stop_request
        signals = [sc.references["pitch"], sc.references["yaw"]]
        dist_signals = [sc.disturbances["pitch"], sc.disturbances["yaw"]]
        n, row, who = 0, 0, plant

        def failed(calls: FastCalls, call: str, status: int):  # what fmpy's own wrappers raise
            raise FMICallException(function=calls.function_name(call), status=status)
        try:
            if stop_request:  # a signal during initialisation
                raise _Interrupted
            st = p_get(p_out_vr, n_x, x_view)  # initial state x(t_0)
            if st > warning:
                failed(p_calls, "get_reals", st)
            if not (-limit <= x_view[a_th] <= limit and -limit <= x_view[a_ph] <= limit):
                raise _Diverged(t0)
            while n < n_steps:
                stop = min(n + _CHUNK, n_steps)
                times = t0 + np.arange(n, stop) * h
                refs = stack(signals, times)[:, _REF_ORDER]
                dists = stack(dist_signals, times)[:, 0::3]  # the values, not their derivatives
                for i in range(stop - n):
                    t = times[i]
                    who = ctrl
                    c_in_np[refs_at] = refs[i]
                    st = c_set(c_in_vr, n_c_in, c_in)
                    if st > warning:
                        failed(c_calls, "set_reals", st)
                    st = c_step(t, h, 1)
                    if st > warning:
                        failed(c_calls, "do_step", st)
                    if n % every == 0:
                        st = c_get(c_out_vr, n_c_out, c_out)
                        if st > warning:
                            failed(c_calls, "get_reals", st)
                        u_dest[0], u_dest[1] = c_out[0], c_out[1]
                        r = buf[row]
                        r[row_t] = t
                        r[row_in] = c_in_np
                        r[row_d] = dists[i]
                        r[row_out] = c_out_np
                        row += 1
                        if row == chunk_rows:
                            sink.write(_structured(buf))
                            row = 0
                    else:
                        st = c_get(c_u_vr, n_u, u_dest)
                        if st > warning:
                            failed(c_calls, "get_reals", st)
                    who = plant
                    p_in_np[d_at] = dists[i]
                    st = p_set(p_in_vr, n_p_in, p_in)
                    if st > warning:
                        failed(p_calls, "set_reals", st)
                    st = p_step(t, h, 1)
                    if st > warning:
                        failed(p_calls, "do_step", st)
                    st = p_get(p_out_vr, n_x, x_view)
                    if st > warning:
                        failed(p_calls, "get_reals", st)
                    if jacobi:  # u_n reaches the plant one step later
                        u_view[0], u_view[1] = u_next[0], u_next[1]
                    n += 1
                    # The guard on every step (a NaN angle fails it too), at the time of the state.
                    if not (-limit <= x_view[a_th] <= limit and -limit <= x_view[a_ph] <= limit):
                        raise _Diverged(t0 + n * h)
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
