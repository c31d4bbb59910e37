"""Fixtures of the FMU-shell tests: whether the C compiler has the sanitizers the sanitized
builds need (``sanitize/binary_sanitize_support.py``, which ``fuzz/`` and ``cunit/`` use too,
is put on the path here)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "sanitize"))
from binary_sanitize_support import need, sanitizer_supported


@pytest.fixture(scope="session")
def asan() -> None:
    need(sanitizer_supported("address"), "the C compiler has no AddressSanitizer")


@pytest.fixture(scope="session")
def tsan() -> None:
    need(sanitizer_supported("thread"), "the C compiler has no ThreadSanitizer")
