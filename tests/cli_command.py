"""How the tests run the CLI: this interpreter with ``-m planning.cli``.

A test then never depends on the ``harvest-arm`` console script being on PATH (it is not in a
venv that was not activated, or under a runner that resets PATH), so CLI tests never skip.
"""

import sys

HARVEST_ARM = [sys.executable, "-m", "planning.cli"]
