"""The tests of the control laws: the recorded Python reference (``reference/``, test-only)
is importable as ``reference`` from every test under this folder."""

from __future__ import annotations

import sys
from pathlib import Path

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
