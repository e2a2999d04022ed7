"""Mutation testing of heli-cosim's control laws, nominal model, metrics, master and C plant model.

    nice -n 10 python3 tools/mutate.py lqri nn_law nominal metrics plant   # writes tools/mutation_report.md

The script form of the ``tools/mutate/`` package (``python3 -m tools.mutate``
is the same command); see the package's docstring and ``tools/README.md``.
"""

import sys
from pathlib import Path

_CHECKOUT = str(Path(__file__).resolve().parent.parent)
sys.path.insert(0, _CHECKOUT)  # for the tools package only: a worker then imports the project from its copy
from tools.mutate import *  # noqa: E402,F401,F403  (the script offers the package's names, as before)
from tools.mutate import __all__, main  # noqa: E402,F401
sys.path.remove(_CHECKOUT)

if __name__ == "__main__":
    sys.exit(main())
