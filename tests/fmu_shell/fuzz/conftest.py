"""The fuzz tests use the sanitizer tests' support (../sanitize/binary_sanitize_support.py)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent.parent / "sanitize"))
