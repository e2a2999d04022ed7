"""heli_cosim.scratch: where temporary folders go, and that none is left.

Each case runs in a child interpreter with its own TMPDIR, so that the
process folder it makes is its own (the test process has one already)."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from helpers import ROOT
from heli_cosim import scratch
from heli_cosim.errors import InputError


@pytest.mark.parametrize("path,safe", [
    ("/tmp", True), ("/home/john smith/tmp", True), ("/var/tmp/a_b-c.d", True),
    ("/home/jürgen/tmp", False), ("/tmp/it's", False), ('/tmp/say"hi', False), ("/tmp/100%", False),
    ("/tmp/#1", False), ("/tmp/what?", False), ("/tmp/a+b", False), ("/tmp/a@b", False), ("/tmp/a~b", False),
], ids=["tmp", "space", "punctuation", "umlaut", "apostrophe", "double-quote", "percent", "hash",
        "question-mark", "plus", "at", "tilde"])
def test_safe_paths(path, safe):
    assert scratch.safe_path(path) is safe


def test_an_unsafe_tmpdir_falls_back_and_none_safe_is_a_message(tmp_path, monkeypatch):
    odd, plain = tmp_path / "tém#p", tmp_path / "plain"
    odd.mkdir()
    plain.mkdir()
    monkeypatch.setenv("TMPDIR", str(odd))
    monkeypatch.setenv("TEMP", str(plain))
    assert scratch.safe_temp_root() == plain
    monkeypatch.setattr(scratch, "temp_root_candidates", lambda: [(f"TMPDIR={odd}", odd, False)])
    with pytest.raises(InputError) as err:
        scratch.safe_temp_root()
    text = str(err.value)
    assert f"TMPDIR={odd}: '#' 'é' in the path" in text and "set TMPDIR to a writable folder" in text


def child(tmpdir, code, **popen):
    """Run ``code`` (with ``scratch`` imported) in a child interpreter whose TMPDIR is ``tmpdir``."""
    script = "import json, os, sys\nfrom heli_cosim import scratch\n" + textwrap.dedent(code)
    env = dict(os.environ, TMPDIR=str(tmpdir))
    return subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **popen)


def test_the_process_folder_goes_with_its_last_private_folder(tmp_path):
    proc = child(tmp_path, """
        a, b = scratch.private_folder("a_"), scratch.private_folder("b_")
        parent = a.parent
        same = b.parent == parent and oct(os.stat(parent).st_mode & 0o777)
        scratch.remove(a)
        kept = parent.is_dir()
        scratch.remove(b)
        print(json.dumps([parent.name, same, kept, parent.is_dir()]))
        sys.stdout.flush()
        os._exit(0)  # no atexit: the removal above must have done it
    """)
    out, err = proc.communicate(timeout=60)
    name, mode, kept, exists = json.loads(out)
    assert name.startswith(f"heli-cosim-{proc.pid}-") and mode == "0o700" and kept and not exists
    assert list(tmp_path.iterdir()) == []


def test_at_exit_the_folder_is_removed_even_with_folders_in_use(tmp_path):
    proc = child(tmp_path, """
        scratch.private_folder("cache_")  # never given back, as a worker's FMU cache
        print("made", flush=True)
    """)
    proc.communicate(timeout=60)
    assert proc.returncode == 0 and list(tmp_path.iterdir()) == []


def test_the_folder_of_a_killed_process_is_swept_by_the_next(tmp_path):
    victim = child(tmp_path, """
        folder = scratch.private_folder("HeliController_")
        (folder / "big.bin").write_bytes(b"x" * 1000)
        print(folder.parent, flush=True)
        import time
        time.sleep(600)
    """)
    folder = victim.stdout.readline().strip()
    assert os.path.isdir(folder)
    # a live owner's folder is never swept
    other = child(tmp_path, "scratch.remove(scratch.private_folder('x_'))")
    other.communicate(timeout=60)
    assert os.path.isdir(folder)
    victim.send_signal(signal.SIGKILL)
    victim.communicate(timeout=60)
    assert os.path.isdir(folder)  # nobody could clean up
    after = child(tmp_path, "scratch.remove(scratch.private_folder('x_'))")
    after.communicate(timeout=60)
    assert after.returncode == 0 and list(tmp_path.iterdir()) == []


def test_a_half_made_folder_is_left_alone_while_young(tmp_path):
    young = tmp_path / ".heli-cosim-init-abc"
    old = tmp_path / ".heli-cosim-init-def"
    young.mkdir()
    old.mkdir()
    stale = time.time() - 3600
    os.utime(old, (stale, stale))
    proc = child(tmp_path, "scratch.remove(scratch.private_folder('x_'))")
    proc.communicate(timeout=60)
    assert sorted(p.name for p in tmp_path.iterdir()) == [young.name]
