"""The README's recipe for another rig, end to end on a small budget: copy the
Quanser scenario and its tuning file, tune, run the best design."""

import re
import shutil

import pytest

from helpers import SCENARIOS, cli


@pytest.mark.slow
def test_a_design_for_another_rig_in_three_commands(tmp_path, fmus):
    build = next(iter(fmus.values())).parent
    rig = tmp_path / "my_rig.toml"
    text = (SCENARIOS / "quanser_2dof.toml").read_text()
    # step 1: the rig's own parameters (here: the Quanser rig with 10 % more inertia), on plant and model
    text = re.sub(r"^Jp = 0.0384", "Jp = 0.04224", text, flags=re.M)
    text = re.sub(r"^Jp_nom = 0.0384", "Jp_nom = 0.04224", text, flags=re.M)
    rig.write_text(text.replace('name = "quanser_2dof"', 'name = "my_rig"'))
    tuning = tmp_path / "my_tuning.toml"
    t = (SCENARIOS / "tuning" / "quanser_2dof.toml").read_text()
    t = t.replace('scenarios = ["../quanser_2dof.toml"]', 'scenarios = ["my_rig.toml"]')
    t = t.replace('name = "quanser_2dof"', 'name = "my_tuning"').replace("stop_time = 20.0", "stop_time = 4.0")
    t = t.replace("settle_time = 10.0", "settle_time = 2.0").replace("samples = 9", "samples = 1")
    tuning.write_text(t)
    shutil.copytree(SCENARIOS / "data", tmp_path / "data")
    out = tmp_path / "tuned"
    # step 2
    proc = cli("tune", tuning, "--trials", "4", "--workers", "2", "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    best = out / "best.toml"
    assert best.is_file() and "Jp_nom = 0.04224" in best.read_text()
    # step 3
    proc = cli("run", best, "--out", tmp_path / "run", "--no-plot", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    assert last.startswith(("tracks:", "saturates:", "chatters:")), last
