"""The worker process path of our FMU binary built with AddressSanitizer and UBSan: no report.

``MODEL.so`` (with the proxy, ``worker_proxy.c``), the bridge and ``MODEL_worker`` all built
with :data:`SANITIZE_FLAGS` and forced to the worker (``QUADCOSIM_FMU_PROCESS=worker``):

* a sanitized C host trots 1 s (the plant, the Raibert controller) clean, bit for bit as the
  uninstrumented binary in process; leaks of the host side checked at its exit;
* QcStatusPy's whole life through ``fmi_driver`` (values, strings, log categories, FMU state
  save, restore and serialize, reset): the same trace as uninstrumented in process.
"""

from __future__ import annotations

import sys

from binary_sanitize_support import (
    c_program,
    clean,
    driver,
    driver_config,
    run,
    sanitizer_env,
    unit_copy,
)
from fmus import trot_wiring
from quadcosim.cosim.paths import ROOT

FMUS = ROOT / "tests" / "fmus"
STEPS = 1000  # 1 s at 1 ms


def test_trot_through_a_sanitized_worker(asan, tmp_path):
    sys.path.insert(0, str(ROOT / "tests" / "fmu_shell" / "sanitize"))
    try:
        from test_binary_sanitizers import _controller
    finally:
        sys.path.pop(0)
    ctrl = _controller("2.0")
    out = {}
    for kind, mode in (("address", "worker"), ("none", "inprocess")):
        exe = c_program("c_host", [FMUS / "c_host.c"], kind)
        plant = unit_copy("plant", "2.0", kind)
        wires = trot_wiring(plant.root, ctrl, tmp_path / f"{kind}.txt")
        env = sanitizer_env() if kind == "address" else {"PATH": "/usr/bin:/bin"}
        p = run([exe, wires, tmp_path / f"{kind}.csv", STEPS, 0.001], 900,
                {**env, "QUADCOSIM_FMU_PROCESS": mode})
        clean(p)
        out[kind] = (tmp_path / f"{kind}.csv").read_bytes()
    assert out["address"] == out["none"]
    assert len(out["none"].splitlines()) == STEPS + 2


def test_life_of_a_python_unit_through_a_sanitized_worker(asan, tmp_path):
    traces = {}
    for kind, mode in (("address", "worker"), ("none", "inprocess")):
        u = unit_copy("status", "2.0", kind)
        p = run([driver(), "path", u.library, u.resources, "2",
                 driver_config(u, tmp_path / f"{kind}.cfg")], 600,
                {**sanitizer_env(), "QUADCOSIM_FMU_PROCESS": mode})
        clean(p)
        traces[kind] = p.stdout
    assert traces["address"] == traces["none"]
    assert "SerializeFMUstate -> 0" in traces["none"]
    assert traces["none"].count("DoStep -> 0") == 6 + 3 + 1  # steps, replay, after reset
