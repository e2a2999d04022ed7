"""The README's recipe for another rig, end to end on a small budget: log an
experiment on a simulated rig whose parameters are hidden from the
identification (the Quanser rig with 10 % more pitch inertia, 20 % less pitch
friction, a 15 % stronger yaw motor, a 30 ms lag), identify it from the log
and three measured values, tune on the identified model, run the design on
the hidden rig."""

import re

import pytest

from helpers import SCENARIOS, cli

HIDDEN = {"Jp": 0.04224, "Dp": 0.64, "Kyy": 0.0828, "thrust_time_constant": 0.03}


@pytest.mark.slow
def test_a_design_for_another_rig_from_its_log(tmp_path, fmus):
    build = next(iter(fmus.values())).parent
    text = (SCENARIOS / "quanser_2dof.toml").read_text()
    for name, value in HIDDEN.items():
        text = re.sub(rf"^{name} = [^\n#]*", f"{name} = {value}", text, flags=re.M)
    rig = tmp_path / "hidden_rig.toml"  # stands in for the real rig: only its log is given to identify
    rig.write_text(text.replace('name = "quanser_2dof"', 'name = "hidden_rig"'))
    # step 1: log an experiment (on a real rig: the references of --signals in the real-time host)
    exp = tmp_path / "experiment.toml"
    proc = cli("excite", "--rig", rig, "--out", exp, "--duration", "30")
    assert proc.returncode == 0, proc.stderr
    log = tmp_path / "log"
    assert cli("run", exp, "--out", log, "--no-plot", "--quiet", "--build-dir", build).returncode == 0
    # step 2: identify, told the mass, the centre-of-mass distance and the yaw inertia
    out = tmp_path / "id" / "my_rig.toml"
    proc = cli("identify", log, "--out", out, "--fix", "Ma=1.3872", "--fix", "la=0.186", "--fix", "Jy=0.0432",
               "--encoder-counts", "4096,8192", "--noise-std", "1e-4")
    assert proc.returncode == 0, proc.stderr
    identified = out.read_text()
    jp = float(re.search(r"^Jp = (\S+)", identified, flags=re.M).group(1))
    assert jp == pytest.approx(HIDDEN["Jp"], rel=0.05)
    assert f"Jp_nom = {jp!r}" in identified or f"Jp_nom = {jp}" in identified
    tuning = out.with_name("my_rig_tuning.toml")
    assert proc.stdout.strip().splitlines()[-1].endswith(f"next: heli-cosim tune {tuning}")
    # step 3: tune (a small budget here)
    t = tuning.read_text().replace("stop_time = 20.0", "stop_time = 4.0").replace("settle_time = 10.0",
                                                                                  "settle_time = 2.0")
    tuning.write_text(t.replace("samples = 9", "samples = 1"))
    tuned = tmp_path / "tuned"
    proc = cli("tune", tuning, "--trials", "4", "--workers", "2", "--out", tuned, "--quiet", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    import csv
    with open(tuned / "trials.csv", newline="") as fh:
        first = next(r for r in csv.DictReader(fh) if r["trial"] == "0")
    from fmpy import read_model_description
    default = {v.name: v.start for v in read_model_description(str(fmus["HeliController"])).modelVariables}
    assert float(first["k1"]) == float(default["k1_pitch"])  # the first trial: my_rig.toml's design (the default)
    best = (tuned / "best.toml").read_text()
    assert f"Jp_nom = {jp}" in best or f"Jp_nom = {jp!r}" in best
    # step 4: the design on the hidden rig (its [plant], the tuned [controller])
    def table(src, name):
        return re.search(rf"^\[{name}\]$", src, flags=re.M).start()
    hidden_plant = text[table(text, "plant"):table(text, "controller")]
    final = tmp_path / "final.toml"
    final.write_text(best[:table(best, "plant")] + hidden_plant + best[table(best, "controller"):])
    proc = cli("run", final, "--out", tmp_path / "run", "--no-plot", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    assert last.startswith("tracks:"), last  # the design tuned on the identified model, on the hidden rig
