"""A scenario whose settle time leaves no recorded sample is refused when it is read
(run, sweep and tune alike), with one message naming simulation.settle_time."""

import copy

import pytest

from helpers import BASE, cli, toml_text
from heli_cosim.errors import InputError
from heli_cosim.scenario import last_recorded_time, parse_scenario

CASES = {
    "settle after the last row": dict(stop_time=1.0, step_size=0.001, settle_time=0.995),
    "interval longer than the run": dict(stop_time=1.0, step_size=0.001, output_interval=2.0, settle_time=0.5),
    "default settle, interval longer than the run": dict(stop_time=1.0, step_size=0.001, output_interval=2.0),
    "coarse interval, late settle": dict(start_time=3.0, stop_time=4.0, step_size=0.01, output_interval=0.3,
                                         settle_time=3.95),
}


def data_with(sim):
    data = copy.deepcopy(BASE)
    data["simulation"] = dict(sim)
    return data


@pytest.mark.parametrize("sim", CASES.values(), ids=CASES.keys())
def test_no_sample_after_the_settle_time_is_refused_once_at_its_key(sim):
    with pytest.raises(InputError) as info:
        parse_scenario(data_with(sim), "f.toml")
    assert len(info.value.problems) == 1
    assert info.value.problems[0].startswith("f.toml: simulation.settle_time: ")
    assert "no recorded sample" in info.value.problems[0]


@pytest.mark.parametrize("stop, step, interval", [(1.0, 0.001, 0.01), (1.0, 0.001, 0.3), (2.5, 0.01, 0.5)])
def test_a_settle_time_on_the_last_recorded_row_is_accepted(stop, step, interval):
    last = last_recorded_time(0.0, stop, step, interval)
    assert last < stop
    s = parse_scenario(data_with(dict(stop_time=stop, step_size=step, output_interval=interval, settle_time=last)))
    assert s.settle_time == last


def test_last_recorded_time_is_the_masters(paper_runs):
    """The rule agrees with what the master records."""
    for result in paper_runs.values():
        sc = result.scenario
        assert result.data["time"][-1] == pytest.approx(
            last_recorded_time(sc.start_time, sc.stop_time, sc.step_size, sc.output_interval))


def test_run_sweep_and_tune_refuse_it_before_anything_runs(tmp_path, fmus):
    data = data_with(CASES["settle after the last row"])
    (tmp_path / "base.toml").write_text(toml_text(data))
    (tmp_path / "sw.toml").write_text('base = "base.toml"\n[grid]\n"plant.Ma" = [1.0, 1.1, 1.2]\n')
    (tmp_path / "tu.toml").write_text('scenarios = ["ok.toml"]\nsettle_time = 0.995\nstop_time = 1.0\n'
                                      '[parameters]\nk1_pitch = { low = 2.0, high = 6.0 }\n')
    ok = copy.deepcopy(data)
    ok["simulation"]["settle_time"] = 0.5
    (tmp_path / "ok.toml").write_text(toml_text(ok))
    build = next(iter(fmus.values())).parent
    for args in (("run", tmp_path / "base.toml"), ("sweep", tmp_path / "sw.toml"), ("tune", tmp_path / "tu.toml")):
        proc = cli(*args, "--out", tmp_path / f"out-{args[0]}", "--build-dir", build)
        assert proc.returncode == 2, proc.stderr
        errors = [line for line in proc.stderr.splitlines() if line.startswith("error")]
        assert len(errors) == 1 and "simulation.settle_time" in errors[0], proc.stderr
        assert "Traceback" not in proc.stderr
        assert not (tmp_path / f"out-{args[0]}").exists()
    assert "(runs 0-2)" in cli("sweep", tmp_path / "sw.toml", "--build-dir", build).stderr
