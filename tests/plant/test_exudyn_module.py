"""Which Exudyn module the plants load (``plant/exudyn_module.py``), in fresh interpreters."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

SNIPPET = ("from plant.exudyn_module import compiled_module_name\n"
           "print(compiled_module_name())\n")


def _avx2() -> bool:
    try:
        return any(line.startswith("flags") and "avx2" in line.split()
                   for line in Path("/proc/cpuinfo").read_text().splitlines())
    except OSError:
        return False


def _run(value: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("QUADCOSIM_EXUDYN", "EXUDYN_MODULE")}
    if value is not None:
        env["QUADCOSIM_EXUDYN"] = value
    return subprocess.run([sys.executable, "-c", SNIPPET], capture_output=True, text=True,
                          env=env, timeout=120)


@pytest.mark.skipif(not _avx2(), reason="Exudyn's fast module needs AVX2")
def test_default_is_the_fast_module_and_its_banner_stays_off_stdout():
    p = _run(None)
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines() == ["exudynCPPfast"]  # nothing else on stdout


def test_regular_module_on_request():
    p = _run("regular")
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines() == ["exudynCPP"]


def test_a_bad_value_names_the_variable_the_value_and_the_choices():
    p = _run("turbo")
    assert p.returncode != 0
    assert "QUADCOSIM_EXUDYN='turbo': expected one of fast, regular" in p.stderr


THREADS_SNIPPET = """
import threading
from quadcosim.plant.exudyn_module import exudyn
n = 4
barrier = threading.Barrier(n)
got = [None] * n
def first_import(i):
    barrier.wait()
    try:
        m = exudyn()
        got[i] = (id(m), hasattr(m, "MainSystem"), m._compiledModuleName)
    except BaseException as exc:
        got[i] = repr(exc)
threads = [threading.Thread(target=first_import, args=(i,)) for i in range(n)]
for t in threads:
    t.start()
for t in threads:
    t.join()
print(len(set(got)), got[0][1:])
"""


def test_a_first_import_from_four_threads_at_once_gives_each_the_whole_module():
    """Two plants initialized in two threads of one host both import Exudyn first: without the
    import lock the second took the half-imported module from ``sys.modules`` (no
    ``MainSystem``, no ``_compiledModuleName``)."""
    env = {**os.environ, "QUADCOSIM_EXUDYN": "regular"}
    for _ in range(3):
        p = subprocess.run([sys.executable, "-c", THREADS_SNIPPET], capture_output=True,
                           text=True, timeout=120, env=env)
        assert p.returncode == 0, p.stderr
        assert p.stdout.split() == ["1", "(True,", "'exudynCPP')"], p.stdout + p.stderr
