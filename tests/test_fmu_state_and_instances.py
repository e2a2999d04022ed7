"""Full FMU state, several instances in one process, and instance churn,
driven with plain fmpy calls (no master)."""

import numpy as np
import pytest

from heli_cosim.master import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS
from heli_cosim.scenario import load_scenario
from heli_cosim.signals import stack

from helpers import SCENARIOS

H = 1e-3


class Loop:
    """One controller + one plant instance, Gauss-Seidel like the master."""

    def __init__(self, controller_file, plant_file, controller_params=None, plant_params=None, name="a"):
        self.scenario = load_scenario(SCENARIOS / "paper_case1.toml")
        self.ctrl = controller_file.instantiate(f"ctrl_{name}")
        self.plant = plant_file.instantiate(f"plant_{name}")
        for inst, params in ((self.ctrl, {**self.scenario.controller, **(controller_params or {})}),
                             (self.plant, {**self.scenario.plant, **(plant_params or {})})):
            inst.call("setupExperiment", startTime=0.0, stopTime=40.0)
            inst.set(params)
            inst.call("enterInitializationMode")
            inst.call("exitInitializationMode")
        self.c_in = controller_file.vr(CONTROLLER_INPUTS)
        self.c_out = controller_file.vr(CONTROLLER_OUTPUTS)
        self.p_in = plant_file.vr(["Vp", "Vy", "d_pitch", "d_yaw"])
        self.p_out = plant_file.vr(["theta", "phi", "theta_dot", "phi_dot"])
        t = np.arange(40000) * H
        sc = self.scenario
        self.refs = stack([sc.references["pitch"], sc.references["yaw"]], t)[:, [0, 3, 1, 4, 2, 5]]
        self.dist = stack([sc.disturbances["pitch"], sc.disturbances["yaw"]], t)[:, [0, 3]]
        self.n = 0

    def step(self):
        n = self.n
        x = self.plant.fmu.getReal(self.p_out)
        self.ctrl.fmu.setReal(self.c_in, x + list(self.refs[n]))
        self.ctrl.fmu.doStep(n * H, H)
        out = self.ctrl.fmu.getReal(self.c_out)
        self.plant.fmu.setReal(self.p_in, out[:2] + list(self.dist[n]))
        self.plant.fmu.doStep(n * H, H)
        self.n += 1
        return x + out

    def run_to(self, n_end):
        return np.array([self.step() for _ in range(n_end - self.n)])

    def free(self):
        self.ctrl.free()
        self.plant.free()


def test_state_save_restore_serialize_bit_identical(controller_file, plant_file):
    loop = Loop(controller_file, plant_file)
    try:
        loop.run_to(10000)  # 10 s
        saved = [inst.fmu.getFMUstate() for inst in (loop.ctrl, loop.plant)]
        blobs = [inst.fmu.serializeFMUstate(s) for inst, s in zip((loop.ctrl, loop.plant), saved)]
        first = loop.run_to(20000)  # to 20 s
        for inst, s in zip((loop.ctrl, loop.plant), saved):
            inst.fmu.setFMUstate(s)
        loop.n = 10000
        again = loop.run_to(20000)
        restored = [inst.fmu.deSerializeFMUstate(b) for inst, b in zip((loop.ctrl, loop.plant), blobs)]
        for inst, s in zip((loop.ctrl, loop.plant), restored):
            inst.fmu.setFMUstate(s)
        loop.n = 10000
        from_bytes = loop.run_to(20000)
    finally:
        loop.free()
    assert np.array_equal(first, again) and np.array_equal(first, from_bytes)
    assert np.ptp(first[:, 0]) > 0.01 and np.any(first[:, 8:12] != 0)  # a live, adapting loop


def test_two_pairs_interleaved_equal_each_pair_alone(controller_file, plant_file):
    params_b = dict(controller_params={"nn_nodes": 16, "gamma": 0.05, "nn_seed": 4},
                    plant_params={"Ma": 1.2, "Dy": 0.03})
    alone_a = Loop(controller_file, plant_file, name="a1")
    ref_a = alone_a.run_to(3000)
    alone_a.free()
    alone_b = Loop(controller_file, plant_file, name="b1", **params_b)
    ref_b = alone_b.run_to(3000)
    alone_b.free()
    a = Loop(controller_file, plant_file, name="a2")
    b = Loop(controller_file, plant_file, name="b2", **params_b)
    try:
        rows_a, rows_b = [], []
        for _ in range(3000):
            rows_a.append(a.step())
            rows_b.append(b.step())
    finally:
        a.free()
        b.free()
    assert np.array_equal(np.array(rows_a), ref_a) and np.array_equal(np.array(rows_b), ref_b)
    assert not np.allclose(ref_a, ref_b)


@pytest.mark.parametrize("which", ["controller", "plant", "signals"])
def test_instantiate_and_free_200_times(which, controller_file, plant_file, fmus):
    from heli_cosim.fmu import FmuFile
    file = {"controller": controller_file, "plant": plant_file}.get(which)
    own = None
    if file is None:
        own = file = FmuFile(fmus["HeliSignals"])
    try:
        for i in range(200):
            inst = file.instantiate(f"{which}{i}")
            inst.call("setupExperiment", startTime=0.0)
            inst.call("enterInitializationMode")
            inst.call("exitInitializationMode")
            inst.fmu.doStep(0.0, H)
            inst.call("terminate")
            inst.free()
    finally:
        if own:
            own.close()
