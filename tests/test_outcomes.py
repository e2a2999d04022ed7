"""heli_cosim.outcomes: the one vocabulary of how a run ended."""

import pytest

from heli_cosim import master, outcomes
from heli_cosim.outcomes import RunStatus


def test_the_master_offers_the_same_vocabulary():
    assert master.RunStatus is outcomes.RunStatus


@pytest.mark.parametrize("status, redo", [(RunStatus.INTERRUPTED, True), (RunStatus.CRASHED, True),
                                          (RunStatus.OK, False), (RunStatus.PRUNED, False),
                                          (RunStatus.FAILED, False)], ids=lambda v: str(v))
def test_only_a_run_cut_off_from_outside_is_run_again(status, redo):
    assert status.redo is redo


def test_files_hold_the_values():
    assert {s.value for s in RunStatus} == {"ok", "diverged", "fmi_error", "interrupted", "failed", "crashed",
                                            "pruned"}
    assert RunStatus.read("fmi_error") is RunStatus.FMI_ERROR
    with pytest.raises(ValueError):
        RunStatus.read("fine")
