"""The plants give the bits their numba kernels gave (``plant_reference.py``,
``data/numba_reference.json``): every kernel at random states on every kind of ground, the two
plant cores stepped under a fixed joint PD law, and closed-loop runs through the FMUs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from plant_reference import build_run_fmus, compute, differences, load
from quadcosim.plant.exudyn_module import ENV

HERE = Path(__file__).parent

RECORDED = load()


def test_kernels_are_bit_identical_to_the_numba_recording():
    diff = differences("kernels", RECORDED["kernels"], compute("kernels"))
    assert not diff, "\n".join(diff)


def test_cores_are_bit_identical_to_the_numba_recording():
    """In a process of their own on Exudyn's fast module, the one they were recorded on: a
    test process runs on whichever module its first plant took (an FMU in process before them
    may have taken the regular one, round-off apart)."""
    env = {**os.environ, ENV: "fast"}
    p = subprocess.run([sys.executable, str(HERE / "plant_reference.py"), "check", "cores"],
                       capture_output=True, text=True, timeout=600, env=env)
    assert p.returncode == 0 and "cores: identical" in p.stdout, p.stdout[-6000:] + p.stderr


@pytest.mark.slow
@pytest.mark.long
def test_runs_are_bit_identical_to_the_numba_recording():
    """Closed-loop runs through the FMUs (about 20 s quiet): QUADCOSIM_LONG_TESTS=1; the
    kernels and cores above stay in the default suite."""
    diff = differences("runs", RECORDED["runs"], compute("runs", build_run_fmus()))
    assert not diff, "\n".join(diff)
