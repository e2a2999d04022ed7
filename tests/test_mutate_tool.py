"""tools/mutate.py, the mutation-testing tool, on its cheap parts: the
operators on a small source, the Python modules' mutant lists, and the
declarations of equivalent mutants, which must each name a mutant the tool
still generates (a declaration that matched nothing would excuse nothing, or
the wrong line after an edit)."""

import importlib.util
import sys

import pytest

from helpers import ROOT


@pytest.fixture(scope="module")
def mutate():
    spec = importlib.util.spec_from_file_location("heli_mutate", ROOT / "tools" / "mutate.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop(spec.name, None)


def applied(mutate, text):
    return {(op, text[:start] + replacement + text[end:]) for op, start, end, replacement in
            mutate.python_mutants(text)}


def test_the_operators_on_a_small_law(mutate):
    text = ("def f(theta, phi, pitch_gain, yaw_gain, x):\n"
            "    u = pitch_gain * theta - yaw_gain * phi\n"
            "    return u if u >= 0.5 else -x[0]\n")
    out = applied(mutate, text)
    assert ("arith", text.replace("pitch_gain * theta - yaw", "pitch_gain * theta + yaw")) in out
    assert ("compare", text.replace("u >= 0.5", "u > 0.5")) in out
    assert ("const", text.replace("0.5", "1.0")) in out
    assert ("sign", text.replace("else -x[0]", "else x[0]")) in out
    assert ("index", text.replace("x[0]", "x[1]")) in out
    assert ("swap", text.replace("pitch_gain * theta", "pitch_gain * phi")) in out  # theta <-> phi
    assert ("drop", text.replace("pitch_gain * theta - yaw_gain * phi", "(pitch_gain * theta)")) in out
    assert ("swap", text.replace("pitch_gain * theta", "yaw_gain * theta")) in out  # pitch <-> yaw
    assert all(compile(t, "m", "exec") for _, t in out)  # every mutant parses
    assert text not in {t for _, t in out}


@pytest.mark.parametrize("name", ["lqri", "nn_law", "nominal", "metrics", "master"])
def test_every_declared_equivalent_names_a_mutant_of_the_file(mutate, name):
    mutants, invalid = mutate.list_mutants(name)
    assert len(mutants) > 50 and invalid == 0
    assert [m.number for m in mutants] == list(range(1, len(mutants) + 1))
    keys = {m.key() for m in mutants}
    path = mutate.MODULES[name].path
    for table in ("equivalent", "survivor"):
        declared = [k for k in mutate.load_equivalents(table=table) if k[0] == path]
        stale = [k for k in declared if (k[1], k[2]) not in keys]
        assert not stale, f"{table} declarations matching no mutant of {path}: {stale}"
