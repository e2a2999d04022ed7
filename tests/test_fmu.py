"""FmuFile: the interface is read without extracting; extraction is lazy,
bounded (zip bombs, members escaping the folder) and tells a write failure
(exit 1) from a bad FMU (exit 2).  CLI probes run in a child process."""

import os
import resource
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from helpers import ROOT, SCENARIOS
from heli_cosim.errors import FmuLoadError
from heli_cosim.fmu import MAX_UNCOMPRESSED, FmuFile
from helpers import with_member, zip_bomb


def cli_limited(args, tmpdir: Path, fsize: int):
    """``heli-cosim ARGS`` in a child with TMPDIR=``tmpdir`` and a file-size limit of ``fsize`` bytes."""
    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    env = dict(os.environ, TMPDIR=str(tmpdir))
    return subprocess.run([sys.executable, "-m", "heli_cosim.cli", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, preexec_fn=limit, env=env, timeout=300)


def test_info_reads_the_interface_without_writing_a_byte(tmp_path, fmus):
    """Under a file-size limit of 0 nothing can be extracted: info must not need to."""
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    proc = cli_limited(["info", fmus["HeliController"]], tmpdir, 0)
    assert proc.returncode == 0, proc.stderr
    assert "nn_nodes" in proc.stdout and "Traceback" not in proc.stderr
    assert list(tmpdir.iterdir()) == []


@pytest.fixture(scope="module")
def bomb(fmus, tmp_path_factory):
    path = zip_bomb(tmp_path_factory.mktemp("bomb") / "bomb.fmu", fmus["HeliPlant"], members=17)
    assert path.stat().st_size < 4 << 20  # 1.06 GiB in 1.2 MB
    return path


def test_info_on_a_zip_bomb_is_refused_without_extracting(tmp_path, bomb):
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    # 1 MiB per file: an extraction would fail on the first zeros member instead of writing 1 GiB
    proc = cli_limited(["info", bomb], tmpdir, 1 << 20)
    assert proc.returncode == 2, proc.stderr
    assert f"{bomb}: expands to 1.06 GiB, more than the 1.00 GiB" in proc.stderr and "Traceback" not in proc.stderr
    assert list(tmpdir.iterdir()) == []


def test_archives_that_cannot_be_extracted_safely_are_named(tmp_path, fmus, bomb):
    with pytest.raises(FmuLoadError, match=r"bomb.fmu: expands to 1.06 GiB, more than the 1.00 GiB"):
        FmuFile(bomb)
    assert sum(i.file_size for i in zipfile.ZipFile(bomb).infolist()) > MAX_UNCOMPRESSED
    for name in ("../escape.txt", "resources/../../escape.txt", "/etc/escape", "C:/escape", "resources\\x.py",
                 "resources//x"):
        path = with_member(tmp_path / "escape.fmu", fmus["HeliPlant"], name)
        with pytest.raises(FmuLoadError, match=r"escape.fmu: member .* would be written outside"):
            FmuFile(path)
    assert not (tmp_path / "escape.txt").exists()


def test_extraction_is_lazy_and_removed_on_close(fmus):
    f = FmuFile(fmus["HeliPlant"])
    assert f._tmp is None  # opening read the interface only
    unzip = Path(f.unzip_dir)
    assert (unzip / "modelDescription.xml").is_file() and (unzip / "binaries").is_dir()
    assert f.unzip_dir == str(unzip)  # extracted once
    f.close()
    assert not unzip.exists()


def test_a_corrupt_member_is_a_bad_fmu(tmp_path, fmus):
    data = bytearray(fmus["HeliPlant"].read_bytes())
    # flip bytes inside the last member's data: the directory is intact, the CRC is not
    with zipfile.ZipFile(fmus["HeliPlant"]) as zf:
        info = max(zf.infolist(), key=lambda i: i.header_offset)
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    for k in range(start, start + min(info.compress_size, 64)):
        data[k] ^= 0xFF
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(bytes(data))
    f = FmuFile(bad)
    with pytest.raises(FmuLoadError, match=f"bad.fmu: cannot extract member '{info.filename}'"):
        f.unzip_dir
    f.close()


def test_a_write_failure_during_extraction_is_exit_1(tmp_path, fmus):
    """ulimit -f during extraction: the system's message and the file, exit 1;
    the FMU is not blamed and the half-extracted folder is gone."""
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    build = next(iter(fmus.values())).parent
    out = tmp_path / "out"
    proc = cli_limited(["run", SCENARIOS / "paper_case2.toml", "--out", out, "--quiet", "--build-dir", build],
                       tmpdir, 64 << 10)  # smaller than HeliController's binary
    assert proc.returncode == 1, proc.stderr
    assert "File too large while extracting" in proc.stderr and "HeliController.fmu" in proc.stderr
    assert "Traceback" not in proc.stderr and "not a readable FMU" not in proc.stderr
    assert list(tmpdir.iterdir()) == [] and (not out.exists() or list(out.iterdir()) == [])
