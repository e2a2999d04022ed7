"""Mutation testing of heli-cosim's control laws, nominal model, metrics, master and C plant model.

    nice -n 10 python3 tools/mutate.py lqri nn_law nominal metrics plant   # writes tools/mutation_report.md
    python3 -m tools.mutate --list metrics                               # the same command

Each mutant is one small deliberate error (a flipped operator or sign, a
comparison made strict, a pitch/yaw swap, a dropped term, a changed constant)
in one file.  The file's test selection (``MODULES`` below, ``--tests`` to
override) runs against it with ``pytest -x``; a failing test, a collection
error, a crash or a timeout kills it.  The working tree is never touched:
every worker runs in its own copy of the tree in a temporary folder, and the
mutated file is written only there (an interrupted run leaves nothing
mutated).  Results go to ``results/mutation/<module>.json``; the markdown report
(``tools/mutation_report.md``) is rendered from every stored result.
Equivalent mutants are declared, with the reason, in
``tools/mutation_equivalents.toml``.  See ``tools/README.md``.

Options: ``--list`` prints the mutants and runs nothing; ``--only N,M`` runs
those mutant numbers; ``--tests FILE ...`` replaces the module's selection;
``--jobs N`` parallel workers (default: the machine's cores); ``--report-only``
re-renders the report.

The package: :mod:`.config` (paths, modules and their selections, the
equivalents file), :mod:`.mutators` (Python operators and the twin rules),
:mod:`.c_mutators` (C tokenizer and operators), :mod:`.mutants` (a module's
numbered mutant list), :mod:`.runner` (tree copies, pytest servers, a module's
run), :mod:`.report` (the markdown report), :mod:`.cli`.  Standard library only.
"""

from .c_mutators import c_mutants
from .cli import main
from .config import EQUIVALENTS, MODULES, REPORT, RESULTS, ROOT, Module, load_equivalents
from .mutants import Mutant, list_mutants
from .mutators import INDEX_PAIRS, TWIN_CALLS, TWIN_WORDS, python_mutants, twins
from .report import apply_equivalents, counts, render_report, stored_results
from .runner import run_module

__all__ = ["main", "MODULES", "Module", "Mutant", "ROOT", "RESULTS", "REPORT", "EQUIVALENTS", "TWIN_WORDS",
           "TWIN_CALLS", "INDEX_PAIRS", "twins", "python_mutants", "c_mutants", "list_mutants", "load_equivalents",
           "run_module", "apply_equivalents", "counts", "render_report", "stored_results"]
