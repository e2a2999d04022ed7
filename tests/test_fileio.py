"""atomic_write: whole files or the previous file, unique temporary names."""

import pytest

from heli_cosim.fileio import atomic_copy, atomic_write, write_text


def test_a_failed_write_leaves_the_previous_file_and_no_temporary(tmp_path):
    target = tmp_path / "a.txt"
    write_text(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_write(target) as fh:
            fh.write("half")
            raise RuntimeError("disk full")
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_two_writers_of_one_target_never_share_a_temporary(tmp_path):
    target = tmp_path / "a.txt"
    with atomic_write(target) as first, atomic_write(target) as second:
        first.write("first")
        second.write("second")
        names = sorted(p.name for p in tmp_path.iterdir())
        assert len(names) == 2 and all(n.endswith(".part") for n in names)
    assert target.read_text() == "first"  # the last to finish wins, whole
    assert atomic_copy(target, tmp_path / "b.txt").read_text() == "first"
