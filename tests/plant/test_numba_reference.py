"""The plants give the bits their numba kernels gave (``plant_reference.py``,
``data/numba_reference.json``): every kernel at random states on every kind of ground, the two
plant cores stepped under a fixed joint PD law, and closed-loop runs through the FMUs."""

from __future__ import annotations

import pytest
from plant_reference import build_run_fmus, compute, differences, load

RECORDED = load()


@pytest.mark.parametrize("part", ["kernels", "cores"])
def test_kernels_and_cores_are_bit_identical_to_the_numba_recording(part):
    diff = differences(part, RECORDED[part], compute(part))
    assert not diff, "\n".join(diff)


@pytest.mark.slow
@pytest.mark.long
def test_runs_are_bit_identical_to_the_numba_recording():
    """Closed-loop runs through the FMUs (about 20 s quiet): QUADCOSIM_LONG_TESTS=1; the
    kernels and cores above stay in the default suite."""
    diff = differences("runs", RECORDED["runs"], compute("runs", build_run_fmus()))
    assert not diff, "\n".join(diff)
