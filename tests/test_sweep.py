"""Sweeps on a real dask LocalCluster of process workers."""

import csv

import cloudpickle
import pytest

from heli_cosim.errors import InputError
from heli_cosim.fmu import FmuFile
from heli_cosim.sweep import expand, load_sweep, run_sweep

import helpers
from helpers import SCENARIOS, cli

cloudpickle.register_pickle_by_value(helpers)

SWEEP = """
name = "small"
base = "base.toml"
divergence_bound = 1.0
[grid]
"plant.Kyp" = [-0.0027, 0.0027]
[monte_carlo]
samples = 4
seed = 7
[monte_carlo.parameters."plant.Ma"]
distribution = "uniform"
relative = true
low = -0.2
high = 0.2
[monte_carlo.parameters."disturbance.pitch.amplitude"]
distribution = "normal"
std = 0.05
"""


@pytest.fixture()
def sweep_file(tmp_path):
    base = (SCENARIOS / "paper_case2.toml").read_text().replace("stop_time = 40.0", "stop_time = 4.0") \
        .replace("settle_time = 10.0", "settle_time = 2.0")
    (tmp_path / "base.toml").write_text(base)
    (tmp_path / "small.toml").write_text(SWEEP)
    return tmp_path / "small.toml"


def expanded(sweep_file, fmus):
    spec = load_sweep(sweep_file)
    with FmuFile(fmus["HeliController"]) as c, FmuFile(fmus["HeliPlant"]) as p:
        return spec, expand(spec, {"plant": p, "controller": c})


def read(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_expand_grid_and_samples(sweep_file, fmus):
    spec, runs = expanded(sweep_file, fmus)
    assert len(runs) == 8 and len({r.key for r in runs}) == 8
    assert [r.values["plant.Kyp"] for r in runs] == [-0.0027] * 4 + [0.0027] * 4
    # Common random numbers: the same samples in both grid groups; relative to Table 1's Ma.
    assert [r.values["plant.Ma"] for r in runs[:4]] == [r.values["plant.Ma"] for r in runs[4:]]
    assert all(0.8 * 1.075 <= r.values["plant.Ma"] <= 1.2 * 1.075 for r in runs)
    # Absolute normal sampling around the base value -0.2.
    assert all(abs(r.values["disturbance.pitch.amplitude"] + 0.2) < 0.3 for r in runs)
    assert runs[0].scenario["simulation"]["angle_limit"] == 1.0
    # Same file, same runs.
    assert [r.key for r in runs] == [r.key for r in expanded(sweep_file, fmus)[1]]


@pytest.mark.slow
def test_sweep_with_failures_resume_and_summary(sweep_file, fmus, tmp_path):
    spec, runs = expanded(sweep_file, fmus)
    out = tmp_path / "out"
    summary = run_sweep(spec, runs, fmus, out, workers=2, progress=False,
                        run_function=helpers.crash_on_index_5)
    rows = read(out / "runs.csv")
    assert len(rows) == 8 and [int(r["index"]) for r in rows] == list(range(8))
    status = {int(r["index"]): r["status"] for r in rows}
    assert status[5] == "crashed" and "worker process died" in rows[5]["error"]
    assert all(status[i] == "ok" for i in range(4))  # nominal plant: fine
    assert all(status[i] == "diverged" for i in (4, 6, 7))  # sign of K_yp flipped: diverges
    assert "angle_limit = 1 rad" in rows[4]["error"]
    assert float(rows[0]["pitch_rms_error"]) > 0 and rows[0]["plant.Ma"]
    assert summary["runs"] == 8 and summary["ok"] == 4 and summary["success_rate"] == 0.5
    assert summary["statuses"] == {"crashed": 1, "diverged": 3, "ok": 4}
    group = summary["groups"]["plant.Kyp = -0.0027"]
    assert group["ok"] == 4 and group["pitch_rms_error_deg"]["p50"] > 0
    assert summary["worst_runs"][0]["status"] != "ok"
    for name in ("summary.json", "summary.md", "rms_distribution.png"):
        assert (out / name).is_file()
    assert not list(out.glob("*.part"))

    # Re-running skips every run already in the table, but redoes the crashed one (its
    # outcome says nothing about the run itself)...
    again = run_sweep(spec, runs, fmus, out, workers=2, progress=False)
    assert again["runs_this_session"] == 1
    rows = read(out / "runs.csv")
    assert rows[5]["status"] == "diverged" and again["statuses"] == {"diverged": 4, "ok": 4}
    # ... and an interrupted table resumes with exactly the missing runs.
    with open(out / "runs.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows[:6])
    resumed = run_sweep(spec, runs, fmus, out, workers=2, progress=False)
    assert resumed["runs_this_session"] == 2 and len(read(out / "runs.csv")) == 8


@pytest.mark.parametrize("text,expect", [
    ('base = "base.toml"\n[grid]\n"plant.Ma" = []\n', 'grid."plant.Ma": must be a non-empty array'),
    ('base = "base.toml"\n[grid]\n"mass" = [1]\n', 'grid."mass": must start with one of'),
    ('base = "nope.toml"\n', "base: scenario file"),
    ('base = "base.toml"\n[monte_carlo]\nsamples = 0\n[monte_carlo.parameters."plant.Ma"]\ndistribution = "uniform"\nlow = 0\nhigh = 1\n',
     "monte_carlo.samples: must be an integer"),
    ('base = "base.toml"\n[monte_carlo.parameters."plant.Ma"]\ndistribution = "beta"\n',
     'monte_carlo.parameters."plant.Ma".distribution: must be uniform or normal'),
    ('base = "base.toml"\n[monte_carlo.parameters."plant.Ma"]\ndistribution = "uniform"\nlow = 1\nhigh = 0\n',
     "low (1.0) must be below high"),
], ids=["empty grid", "bad path", "missing base", "zero samples", "bad distribution", "low>high"])
def test_bad_sweep_files(sweep_file, text, expect):
    sweep_file.write_text(text)
    with pytest.raises(InputError) as info:
        load_sweep(sweep_file)
    assert any(expect in p for p in info.value.problems), info.value.problems


def test_bad_values_in_runs_are_reported_before_running(sweep_file, fmus):
    sweep_file.write_text('base = "base.toml"\n[grid]\n"controller.nn_nodes" = [8, 0]\n"simulation.step_size" = [0.001, -1.0]\n')
    spec = load_sweep(sweep_file)
    with FmuFile(fmus["HeliController"]) as c, FmuFile(fmus["HeliPlant"]) as p:
        with pytest.raises(InputError) as info:
            expand(spec, {"plant": p, "controller": c})
    text = "\n".join(info.value.problems)
    assert "controller.nn_nodes: must be >= 1" in text and "simulation.step_size: must be > 0" in text


@pytest.mark.slow
def test_sweep_on_an_existing_cluster_by_address(sweep_file, fmus, tmp_path):
    """--scheduler ADDRESS: the same sweep on a cluster the sweep did not start."""
    from dask.distributed import LocalCluster
    spec, runs = expanded(sweep_file, fmus)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        summary = run_sweep(spec, runs[:3], fmus, tmp_path / "remote", scheduler=cluster.scheduler_address,
                            progress=False)
        assert len(cluster.scheduler.workers) == 1  # the cluster outlives the sweep
    assert summary["runs"] == 3 and summary["ok"] == 3


RIG_SWEEP = """
name = "rig"
base = "base.toml"
[grid]
"controller.use_observer" = [true, false]
[plants]
samples = 3
seed = 5
spread = 0.1
parameters = ["Kpp", "Ma"]
[plants.ranges]
thrust_time_constant = [0.0, 0.1]
noise_std = [0.0, 3e-4]
noise_seed = [1, 1000]
[plants.choices]
encoder_counts_pitch = [2048, 4096]
"""


def test_a_plants_table_crosses_plant_samples_with_the_grid(sweep_file, fmus):
    (sweep_file.parent / "rig.toml").write_text(RIG_SWEEP)
    spec, runs = expanded(sweep_file.parent / "rig.toml", fmus)
    assert len(runs) == 2 * 4 and spec.value_columns == [
        "controller.use_observer", "plant_sample", "plant.Kpp", "plant.Ma", "plant.thrust_time_constant",
        "plant.noise_std", "plant.noise_seed", "plant.encoder_counts_pitch"]
    assert [r.values["plant_sample"] for r in runs] == [0, 1, 2, 3] * 2
    nominal, drawn = runs[0].scenario["plant"], runs[1].scenario["plant"]
    assert "thrust_time_constant" not in nominal  # plant 0 is the base plant itself
    assert 0 <= drawn["thrust_time_constant"] <= 0.1 and isinstance(drawn["noise_seed"], int)
    assert 0.9 * 0.0011 <= drawn["Kpp"] <= 1.1 * 0.0011
    # common plants across the grid groups
    assert [r.scenario["plant"] for r in runs[:4]] == [r.scenario["plant"] for r in runs[4:]]


def test_a_plants_range_the_plant_refuses_is_caught_before_any_run(sweep_file, fmus, tmp_path):
    (sweep_file.parent / "rig.toml").write_text(RIG_SWEEP.replace("[0.0, 0.1]", "[-0.05, 0.1]"))
    build = next(iter(fmus.values())).parent
    proc = cli("sweep", sweep_file.parent / "rig.toml", "--out", tmp_path / "never", "--build-dir", build)
    assert proc.returncode == 2 and "plants.ranges.thrust_time_constant: thrust_time_constant must be >= 0" \
        in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "never").exists()


@pytest.mark.slow
def test_a_folder_belongs_to_one_sweep_and_a_torn_table_resumes(sweep_file, fmus, tmp_path):
    build = next(iter(fmus.values())).parent
    out = tmp_path / "out"
    small = sweep_file.read_text().replace("samples = 4", "samples = 2")
    sweep_file.write_text(small)
    proc = cli("sweep", sweep_file, "--workers", "2", "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    # another experiment into the same folder: refused, nothing touched
    other = sweep_file.with_name("other.toml")
    other.write_text(small.replace('"plant.Kyp" = [-0.0027, 0.0027]', '"plant.Kyp" = [-0.0027]'))
    proc = cli("sweep", other, "--workers", "2", "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 2 and "holds another sweep" in proc.stderr and "Traceback" not in proc.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    # a power loss cut the table's last row in half: it is dropped and its run done again
    table = out / "runs.csv"
    text = table.read_text()
    table.write_text(text[:len(text) - len(text.splitlines()[-1]) // 2 - 1])
    proc = cli("sweep", sweep_file, "--workers", "2", "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 0 and "last row was cut off" in proc.stderr, proc.stderr
    timeless = lambda rows: [{k: v for k, v in r.items() if "wall_time" not in k} for r in rows]  # noqa: E731
    assert timeless(read(table)) == timeless(read_text_rows(text))
    # damage in the middle, binary junk, a garbled header: exit 2 naming the file, no traceback
    for damaged in (text.replace(",ok,", ",maybe,", 1), "\x00\xff\xfe junk", "a,b,c\n1,2,3\n"):
        table.write_bytes(damaged.encode("latin-1"))
        proc = cli("sweep", sweep_file, "--workers", "2", "--out", out, "--quiet", "--build-dir", build)
        assert proc.returncode == 2 and str(table) in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def read_text_rows(text):
    import io
    return list(csv.DictReader(io.StringIO(text, newline="")))
