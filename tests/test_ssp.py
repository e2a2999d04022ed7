"""SSP export, run by a third-party master (libcosim, through libcosimpy)."""

import json
import zipfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from heli_cosim.errors import InputError
from heli_cosim.master import Master
from heli_cosim.scenario import load_scenario, parse_scenario
from heli_cosim.ssp import CONNECTIONS, export_ssp

from helpers import SCENARIOS

libcosim = pytest.importorskip("libcosimpy")
from libcosimpy.CosimEnums import CosimVariableType  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}


def run_libcosim(ssp_path, stop_time, names=("theta", "phi")):
    """Run an .ssp with libcosim; returns {name: array of plant samples at every step}."""
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_ssp_file(str(ssp_path))
    index = {s.name.decode(): s.index for s in ex.slave_infos()}
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(index["plant"])}
    n = int(round(stop_time / 1e-3))
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(obs)
    for name in names:
        obs.start_time_series(index["plant"], refs[name], CosimVariableType.REAL)
    assert ex.simulate_until(int(round(stop_time * 1e9)))
    out = {}
    for name in names:
        times, steps, values = obs.time_series_real_samples(index["plant"], refs[name], from_step=0,
                                                            sample_count=n + 1)
        out[name] = np.array(values)
        out["time"] = np.array(times) * 1e-9
    return out


def every_step(scenario_file, **simulation):
    data = json.loads(json.dumps(load_scenario(scenario_file).data))
    data["simulation"].update(output_interval=0.001, **simulation)
    return parse_scenario(data)


def test_package_layout_and_bindings(fmus, tmp_path):
    path = export_ssp(load_scenario(SCENARIOS / "paper_case1.toml"), fmus, tmp_path / "case1.ssp")
    with zipfile.ZipFile(path) as zf:
        assert set(zf.namelist()) == {"SystemStructure.ssd", "resources/HeliController.fmu",
                                      "resources/HeliPlant.fmu", "resources/HeliSignals.fmu"}
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    assert root.get("version") == "1.0"
    assert len(root.findall(".//ssd:Connection", NS)) == len(CONNECTIONS) == 14
    params = {p.get("name"): p[0].get("value") for p in root.iterfind(".//ssd:Component[@name='controller']//ssv:Parameter", NS)}
    assert params["use_observer"] == "true" and float(params["gamma"]) == 0.1
    sig = {p.get("name"): p[0].get("value") for p in root.iterfind(".//ssd:Component[@name='signals']//ssv:Parameter", NS)}
    assert sig["d_yaw_kind"] == "1" and float(sig["d_yaw_omega_2"]) == 0.2
    exp = root.find("ssd:DefaultExperiment", NS)
    assert float(exp.get("stopTime")) == 40.0


def test_bad_export_writes_nothing(fmus, tmp_path):
    (tmp_path / "r.csv").write_text("time,value\n0,0\n1,1\n")
    data = {"simulation": {"stop_time": 1.0, "step_size": 0.001},
            "reference": {"yaw": {"kind": "table", "file": "r.csv"}}, "plant": {"Jp": -1.0}}
    with pytest.raises(InputError) as info:
        export_ssp(parse_scenario(data, base_dir=tmp_path), fmus, tmp_path / "x.ssp")
    assert len(info.value.problems) == 2
    assert not (tmp_path / "x.ssp").exists() and not (tmp_path / "x.ssp.part").exists()


@pytest.mark.slow
def test_libcosim_runs_case1_like_our_master(fmus, controller_file, plant_file, tmp_path):
    """libcosim steps all FMUs in parallel (Jacobi).  Our master in Jacobi mode
    must give the same theta and phi at every step of 40 s within 1e-11 rad
    (3.2e-12 measured: the two differ only in the order of floating-point
    operations outside the FMUs)."""
    scenario = every_step(SCENARIOS / "paper_case1.toml", coupling="jacobi")
    ssp = export_ssp(load_scenario(SCENARIOS / "paper_case1.toml"), fmus, tmp_path / "case1.ssp")
    theirs = run_libcosim(ssp, 40.0)
    with Master(controller_file, plant_file) as m:
        ours = m.run(scenario).data
    assert len(ours) == 40000 and len(theirs["theta"]) >= 40000
    np.testing.assert_allclose(theirs["time"][:40000], ours["time"], atol=1e-9)
    for name in ("theta", "phi"):
        np.testing.assert_allclose(theirs[name][:40000], ours[name], rtol=0, atol=1e-11)


@pytest.mark.slow
def test_coupling_order_difference_is_bounded_on_case2(fmus, controller_file, plant_file, tmp_path):
    """Our default (Gauss-Seidel, controller first) against libcosim (Jacobi):
    the one-step delay of u changes case 2's trajectory by a bounded amount."""
    scenario = every_step(SCENARIOS / "paper_case2.toml")
    ssp = export_ssp(load_scenario(SCENARIOS / "paper_case2.toml"), fmus, tmp_path / "case2.ssp")
    theirs = run_libcosim(ssp, 40.0)
    with Master(controller_file, plant_file) as m:
        ours = m.run(scenario).data
    diff = max(np.abs(theirs[n][:40000] - ours[n]).max() for n in ("theta", "phi"))
    print(f"case 2, Gauss-Seidel vs libcosim Jacobi: max |difference| = {diff:.3e} rad")
    assert 1e-6 < diff < 3e-4  # measured 2.0e-4 rad: one step of delay on u, not noise
