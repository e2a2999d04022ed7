"""What the mutation tool works on: the checkout's paths, the modules and their test selections, and
the declarations of equivalent mutants and known survivors (``tools/mutation_equivalents.toml``)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Tuple


ROOT = Path(__file__).resolve().parents[2]  # the checkout: tools/mutate/ is two levels down
SCRIPT = ROOT / "tools" / "mutate.py"  # what a worker runs: python3 tools/mutate.py --serve COPY
RESULTS = ROOT / "results" / "mutation"
REPORT = ROOT / "tools" / "mutation_report.md"
EQUIVALENTS = ROOT / "tools" / "mutation_equivalents.toml"


@dataclass(frozen=True)
class Module:
    """A file to mutate and the test files that must notice (fast ones first:
    with -x a killed mutant rarely reaches the FMU-building ones)."""

    path: str
    tests: Tuple[str, ...]
    skip: Tuple[str, ...] = ()  # functions left alone (with the reason in tools/README.md)


# The per-module selection: the module's own test file, then the end-to-end files
# that exercise it through the real FMUs.  Each is "fast but sufficient": the
# law's own tests decide nearly every mutant; the FMU files catch what only shows
# inside an FMU or a closed loop.
MODULES: Dict[str, Module] = {
    # The Python laws with their C twins' law-level back-to-back tests (tests/test_c_laws.py): a mutant of one
    # twin that the other does not share is a difference those tests see (the LQR+I design is bit-identical).
    "lqri": Module("fmu_src/lqri/heli_lqri_law.py", ("tests/test_lqri.py", "tests/test_defaults.py",
                                                    "tests/test_c_laws.py")),
    "nn_law": Module("fmu_src/controller/heli_nn_law.py",
                     ("tests/test_heli_nn_law.py", "tests/test_controller_fmu.py", "tests/test_c_laws.py")),
    "nominal": Module("fmu_src/common/heli_nominal.py",
                      ("tests/test_heli_nominal.py", "tests/test_heli_nn_law.py", "tests/test_lqri.py", "tests/test_c_model.py",
                       "tests/test_plant_fmu.py")),
    "metrics": Module("heli_cosim/metrics.py", ("tests/test_metrics.py",)),
    "master": Module("heli_cosim/master.py",
                     ("tests/test_master.py", "tests/test_fmu_state_and_instances.py", "tests/test_lqri.py")),
    "plant": Module("fmu_src/plant/sources/heli_plant.c", ("tests/test_plant_fmu.py",), skip=("next_uniform",)),
    # The C twins' laws: held to the Python laws back to back (and numpy's draw bit for bit).
    "nn_law_c": Module("fmu_src/c_laws/heli_nn_law.c", ("tests/test_c_laws.py", "tests/test_c_twins.py")),
    "lqri_c": Module("fmu_src/c_laws/heli_lqri_law.c", ("tests/test_c_laws.py", "tests/test_c_twins.py")),
}


def _norm(text: str) -> str:
    return " ".join(text.split())


def load_equivalents(path: Path = EQUIVALENTS, table: str = "equivalent") -> Dict[Tuple[str, str, str], str]:
    """{(file, original lines, mutated lines): reason} from the equivalents file: its ``[[equivalent]]``
    entries, or with ``table="survivor"`` its ``[[survivor]]`` entries (known survivors, still counted
    as surviving, with the reason no test kills them)."""
    if not path.exists():
        return {}
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    out = {}
    for i, e in enumerate(data.get(table, [])):
        missing = [k for k in ("file", "line", "mutant", "reason") if not e.get(k)]
        if missing:
            raise SystemExit(f"{path}: {table}[{i}]: missing {', '.join(missing)}")
        out[(e["file"], _norm(e["line"]), _norm(e["mutant"]))] = e["reason"]
    return out
