"""A regular (non-editable) install works with nothing of the checkout:
the wheel, installed into a fresh virtual environment, builds every FMU and
runs a shipped scenario by name from an empty folder."""

import os
import shutil
import site
import subprocess
import sys

import pytest

from helpers import ROOT

pytestmark = pytest.mark.slow


def run(cmd, cwd, env=None):
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    # Build from a copy: setuptools writes build/ and *.egg-info into the tree it builds.
    source = tmp / "source"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(
        ".git", "build", "results", ".ci-venv", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis"))
    run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", tmp / "dist", source], cwd=tmp)
    wheel = next((tmp / "dist").glob("heli_cosim-*.whl"))
    env_dir = tmp / "venv"
    run([sys.executable, "-m", "venv", "--without-pip", env_dir], cwd=tmp)
    python = env_dir / "bin" / "python"
    # The dependencies come from this interpreter's site-packages (a .pth adds
    # them after the venv's own); heli_cosim itself only from the wheel.
    purelib = run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=tmp).stdout.strip()
    (tmp / purelib / "_deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    run([sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "-q", wheel], cwd=tmp)
    return env_dir


def test_the_installed_tool_builds_and_runs_from_an_empty_folder(venv, tmp_path, paper_runs):
    from heli_cosim.results import write_csv
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    where = run([venv / "bin" / "python", "-c", "import heli_cosim; print(heli_cosim.__file__)"], empty, env).stdout
    assert where.startswith(str(venv)) and str(ROOT) not in where
    tool = venv / "bin" / "heli-cosim"
    built = run([tool, "build"], empty, env).stdout
    cache = tmp_path / "cache" / "heli-cosim"
    for name in ("HeliPlant", "HeliController", "HeliSignals", "HeliLQRI"):
        assert f"{name}: {cache}" in built and next(cache.glob(f"*/build/{name}.fmu")).is_file()
    proc = run([tool, "run", "paper_case2", "--out", "r", "--no-plot"], empty, env)
    assert "paper_case2" in proc.stdout
    assert sorted(p.name for p in empty.iterdir()) == ["r"]  # nothing else written into the folder
    # The same bytes as the checkout's run of the same scenario.
    write_csv(tmp_path / "ref.csv", paper_runs["paper_case2"].data)
    assert (empty / "r" / "results.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
    # An unknown name is bad input, with a message.
    proc = subprocess.run([str(tool), "run", "no_such_scenario"], cwd=empty, capture_output=True, text=True, env=env)
    assert proc.returncode == 2 and "no such scenario file" in proc.stderr and "Traceback" not in proc.stderr
