"""The C laws' Python float semantics: math.hypot of Python 3.11 (not libm's), bit for bit."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from quadcosim.controller.c import binding


def test_hypot_is_pythons_on_random_and_special_values():
    rng = np.random.default_rng(20240611)
    n = 100_000
    e = rng.uniform(-12, 3, (n, 2))
    xy = rng.uniform(-1.0, 1.0, (n, 2)) * 10.0 ** e
    special = [0.0, -0.0, 1.0, -1.0, 3.0, 4.0, 5e-324, 2.2250738585072014e-308, 1e-310, 1e308,
               1.7976931348623157e308, math.inf, -math.inf, math.nan, 0.05, 0.25, 0.3]
    pairs = [(float(x), float(y)) for x, y in xy.tolist()]
    pairs += [(a, b) for a in special for b in special]
    bad = []
    for x, y in pairs:
        got, want = binding.py_hypot(x, y), math.hypot(x, y)
        if not (got == want or (math.isnan(got) and math.isnan(want))):
            bad.append((x, y, got, want))
    assert bad == [], f"{len(bad)} of {len(pairs)} differ, e.g. {bad[:3]}"


def test_the_algorithm_is_that_of_this_python():
    """qc_py_hypot follows CPython 3.10/3.11 (Veltkamp splitting); 3.12 changed it."""
    assert sys.version_info[:2] in ((3, 10), (3, 11)), (
        "math.hypot of this Python may differ in the last bit from qc_py_hypot "
        "(controller/c/qc_util.c): check test_hypot_is_pythons_on_random_and_special_values")


@pytest.mark.parametrize("x,y", [(0.3, 0.4), (1e-300, 1e-300), (3e200, 4e200)])
def test_hypot_values(x, y):
    assert binding.py_hypot(x, y) == math.hypot(x, y)
