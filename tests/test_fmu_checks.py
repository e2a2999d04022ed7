"""A modelDescription that does not describe the FMU the master needs is refused
when it is read, for FMI 2.0 and FMI 3.0 alike, naming the file and what is
wrong; a Python controller refuses a state that is not its own at set_state."""

import copy
import re

import pytest

from helpers import BASE, run_fmu_probe, with_description
from heli_cosim.errors import FmuLoadError
from heli_cosim.fmu import FmuFile
from heli_cosim.master import Master
from heli_cosim.scenario import parse_scenario


def swap_angles(text):
    theta = re.search(r'name="theta" valueReference="(\d+)"', text).group(1)
    phi = re.search(r'name="phi" valueReference="(\d+)"', text).group(1)
    text = text.replace(f'name="theta" valueReference="{theta}"', 'name="theta" valueReference="@"')
    text = text.replace(f'name="phi" valueReference="{phi}"', f'name="phi" valueReference="{theta}"')
    return text.replace('valueReference="@"', f'valueReference="{phi}"')


def vp_attribute(version, attrs):
    """Add ``attrs`` to the declaration of Vp (FMI 3.0: its element; FMI 2.0: its <Real>)."""
    if version == 3:
        return lambda t: t.replace('name="Vp" valueReference="0"', f'name="Vp" valueReference="0" {attrs}')
    return lambda t: re.sub(r'(name="Vp".*?)<Real ', rf'\1<Real {attrs} ', t, count=1, flags=re.S)


def edits(version):
    vy_on_vp = lambda t: t.replace('name="Vy" valueReference="1"', 'name="Vy" valueReference="0"')  # noqa: E731
    out = {
        "shared value reference": (vy_on_vp, "value reference"),
        "min above max": (vp_attribute(version, 'min="5" max="-5"'), "'Vp' declares min = 5 > max = -5"),
        "swapped angles": (swap_angles, "do not match the FMU (swapped?)"),
    }
    if version == 3:
        out["Float32 input"] = (lambda t: t.replace('<Float64 name="Vp"', '<Float32 name="Vp"'),
                                "Vp is declared as Float32, where the master exchanges Float64")
        out["fmiVersion 3.1"] = (lambda t: t.replace('fmiVersion="3.0"', 'fmiVersion="3.1"'), "an FMI 3.1 FMU")
        out["time on Vp's value reference"] = (
            lambda t: re.sub(r'name="time" valueReference="\d+"', 'name="time" valueReference="0"', t),
            "same value reference")
    return out


CASES = [(v, label) for v in (2, 3) for label in edits(v)]


@pytest.mark.parametrize("version, label", CASES, ids=[f"FMI {v}: {label}" for v, label in CASES])
def test_a_wrong_plant_description_is_refused_naming_it(tmp_path, fmus, fmus3, version, label):
    edit, words = edits(version)[label]
    paths = fmus if version == 2 else fmus3
    bad = with_description(tmp_path / "bad.fmu", paths["HeliPlant"], edit)
    data = copy.deepcopy(BASE)
    data["simulation"] = {"stop_time": 0.05, "step_size": 0.001, "settle_time": 0.0, "fmi_version": version}
    with pytest.raises(FmuLoadError) as info:
        with FmuFile(bad, fmi_version=version) as plant, \
                FmuFile(paths["HeliController"], fmi_version=version) as ctrl:
            with Master(ctrl, plant) as master:
                master.run(parse_scenario(data))
    assert str(bad) in str(info.value) and words in str(info.value), str(info.value)
    assert "version" in label.lower() or "Vp" in str(info.value) or "theta" in str(info.value)  # the variable is named
    assert "\n" not in str(info.value)  # one line, whoever found the problem (fmpy's validation lists several)


@pytest.mark.parametrize("version", [2, 3])
def test_the_shipped_plant_passes_the_angle_check(fmus, fmus3, version):
    paths = fmus if version == 2 else fmus3
    data = copy.deepcopy(BASE)
    data["simulation"] = {"stop_time": 0.05, "step_size": 0.001, "settle_time": 0.0, "fmi_version": version}
    data["plant"] = {"theta_0": 0.1}
    with FmuFile(paths["HeliPlant"], fmi_version=version) as plant, \
            FmuFile(paths["HeliController"], fmi_version=version) as ctrl, Master(ctrl, plant) as master:
        result = master.run(parse_scenario(data))
    assert result.complete and result.data["theta"][0] == pytest.approx(0.1)  # the probe left no trace


@pytest.mark.parametrize("controller", ["HeliController", "HeliLQRI"])
def test_a_controller_refuses_a_state_not_its_own_at_set_state(fmus, fmus3, controller):
    out = run_fmu_probe("""
        from heli_cosim.errors import CosimError
        got = {}
        for version, path, other_path in ((2, p2, p3), (3, p3, p2)):
            f, g = FmuFile(path, fmi_version=version), FmuFile(other_path, fmi_version=None)
            inst, other = f.instantiate("c"), g.instantiate("o")
            for i in (inst, other):
                i.setup_experiment(0.0, 1.0); i.enter_initialization_mode(); i.exit_initialization_mode()
            good = inst.serialize_state(inst.get_state())
            for label, blob in (("garbage", b"\\xab" * 64), ("truncated", good[:len(good) // 2]), ("empty", b"{}"),
                                ("foreign", other.serialize_state(other.get_state())), ("good", good)):
                try:
                    inst.set_state(inst.deserialize_state(blob))
                    res = "accepted"
                except CosimError as exc:
                    res = "refused: " + str(exc)
                try:
                    inst.do_step(0.0, 1e-3)
                    res += "; steps"
                except CosimError:
                    res += "; no step"
                got[f"{version} {label}"] = res
                inst.reset(); inst.setup_experiment(0.0, 1.0); inst.enter_initialization_mode()
                inst.exit_initialization_mode()
            inst.free(); other.free(); f.close(); g.close()
        print(json.dumps(got))
    """, p2=str(fmus[controller]), p3=str(fmus3[controller]))
    for version in (2, 3):
        for label in ("garbage", "truncated", "empty", "foreign"):
            got = out[f"{version} {label}"]
            assert got.startswith("refused: c: ") and "refused the state" in got and got.endswith("; no step"), got
        assert out[f"{version} good"] == "accepted; steps"
    assert "a state of " in out["2 foreign"] and "fmi3" in out["2 foreign"]
