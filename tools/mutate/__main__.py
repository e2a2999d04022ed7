"""``python3 -m tools.mutate ...``: the same command as ``python3 tools/mutate.py ...``."""

import sys

from .cli import main

sys.exit(main())
