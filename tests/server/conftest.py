"""The server tests import the ``server`` package of this source tree (``tests/`` is on ``sys.path`` for the
shared spec builders, and its ``server`` folder of tests must not shadow the package)."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
for path in (ROOT / "tests", Path(__file__).resolve().parent):
    if str(path) not in sys.path:
        sys.path.append(str(path))
