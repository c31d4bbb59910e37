"""Our FMU binary built with sanitizers, from C hosts and from Python: no report.

* AddressSanitizer + UndefinedBehaviorSanitizer (+ LeakSanitizer, with suppressions naming the
  interpreter only) on the binary and on the C hosts ``tests/fmus/c_host.c`` /
  ``c_host3.c``: a 1 s trot (plant and Raibert controller, FMI 2.0 and 3.0) from an empty
  environment, bit for bit as the uninstrumented binary; the whole life of QcStatusPy
  (states, round trips, reset) through ``fmi_driver``, bit for bit as uninstrumented;
* the FMI rules tests of ``tests/fmu_shell/test_fmu_binary.py`` (illegal calls, every status,
  strings, FMU state save/restore/serialize, ...) run by pytest in a Python with the ASan
  runtime preloaded, on a sanitized QcStatusPy;
* ThreadSanitizer on the instance layer with the stub bridge (no Python): two instances made
  and stepped from two threads at once give each the trace of a run alone; a probe shows it
  sees a race; the same with Python (QcStatusPy FMI 2.0 and 3.0, the plant) under ASan.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from binary_sanitize_support import (
    BUILD,
    HERE,
    LONG,
    STUB_CONFIG,
    c_program,
    clean,
    driver,
    driver_config,
    need,
    reports,
    run,
    runtime_library,
    sanitizer_env,
    stub_library,
    unit_copy,
)
from fmus import trot_wiring
from quadcosim.cosim.paths import ROOT

FMUS = ROOT / "tests" / "fmus"
STEPS = 1000  # 1 s at 1 ms


# ------------------------------------------------------------------ a trot from C hosts
def _controller(version: str) -> Path:
    """The Raibert controller as ``quadcosim build`` makes it (a C law, not ours to
    instrument here), unzipped."""
    import zipfile

    from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu
    from quadcosim.cosim.paths import DEFAULT_FMU3_DIR

    fmu = build_fmu(FMU_SPECS["raibert"]) if version == "2.0" else \
        build_fmu(FMU_SPECS["raibert"], DEFAULT_FMU3_DIR, fmi_version="3.0")
    where = BUILD / f"raibert{version[0]}"
    stamp = where / ".from"
    if not (stamp.exists() and stamp.read_text() == str(fmu.stat().st_mtime_ns)):
        with zipfile.ZipFile(fmu) as z:
            z.extractall(where)
        stamp.write_text(str(fmu.stat().st_mtime_ns))
    return where


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_trot_from_a_sanitized_c_host_is_clean_and_bit_identical(asan, version, tmp_path):
    host = FMUS / ("c_host.c" if version == "2.0" else "c_host3.c")
    ctrl = _controller(version)
    out = {}
    for kind in ("address", "none"):
        exe = c_program(host.stem, [host], kind)
        plant = unit_copy("plant", version, kind)
        wires = trot_wiring(plant.root, ctrl, tmp_path / f"{kind}.txt", version)
        csv = tmp_path / f"{kind}.csv"
        p = run([exe, wires, csv, STEPS, 0.001], 600,
                sanitizer_env() if kind == "address" else {"PATH": "/usr/bin:/bin"})
        clean(p)
        out[kind] = csv.read_bytes()
    assert out["address"] == out["none"]
    assert len(out["none"].splitlines()) == STEPS + 2


# ------------------------------------------------------------------ QcStatusPy's whole life
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_life_of_a_python_unit_is_clean_and_bit_identical(asan, version, tmp_path):
    traces = {}
    for kind in ("address", "none"):
        u = unit_copy("status", version, kind)
        p = run([driver(), "path", u.library, u.resources, version[0],
                 driver_config(u, tmp_path / f"{kind}.cfg")], 300)
        clean(p)
        traces[kind] = p.stdout
    assert traces["address"] == traces["none"]
    assert "SerializeFMUstate -> 0" in traces["none"].replace("FMUState", "FMUstate")
    assert traces["none"].count("DoStep -> 0") == 6 + 3 + 1  # steps, replay, after reset


# ------------------------------------------------------------------ the FMU test table
def test_fmi_rules_table_under_asan_from_python(asan):
    """tests/fmu_shell/test_fmu_binary.py's FMI rules on a sanitized QcStatusPy, in a
    Python with the ASan runtime preloaded (the interpreter stays uninstrumented)."""
    libasan = runtime_library("libasan.so")
    need(bool(libasan), "no libasan.so beside the C compiler")
    u = unit_copy("status", "2.0")
    env = {**os.environ, **sanitizer_env(), "LD_PRELOAD": libasan,
           "QUADCOSIM_STATUS_PY_DIR": str(u.root)}
    env.pop("CI", None)
    select = ("illegal or every_status or strings or state_save or block_values or "
              "initialization or ends or log_messages or utf8 or not_fit or left_are_freed or "
              "cannot_touch")
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        str(ROOT / "tests" / "fmu_shell" /
                                                 "test_fmu_binary.py"), "-k", select],
                       capture_output=True, text=True, timeout=600, env=env, cwd=str(ROOT))
    clean(p)
    assert " passed" in p.stdout and "failed" not in p.stdout, reports(p)
    assert int(p.stdout.split(" passed")[0].split()[-1]) >= 40, p.stdout[-500:]


# ------------------------------------------------------------------ threads
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_two_instances_in_two_threads_under_tsan(tsan, version, tmp_path):
    lib, res = stub_library(version, "thread")
    cfg = tmp_path / "stub.cfg"
    cfg.write_text(STUB_CONFIG)
    exe = c_program("fmi_driver", [HERE / "fmi_driver.c", HERE / "fmi_lib.c"], "thread")
    p = run([exe, "threads", lib, res, version[0], cfg, 20], 300)
    clean(p)
    assert "21 rounds of two instances at once, each as alone" in p.stdout


def test_thread_sanitizer_sees_a_race(tsan, tmp_path):
    """One instance stepped from two threads at once (what FMI forbids) is reported."""
    lib, res = stub_library("2.0", "thread")
    cfg = tmp_path / "stub.cfg"
    cfg.write_text(STUB_CONFIG)
    exe = c_program("fmi_driver", [HERE / "fmi_driver.c", HERE / "fmi_lib.c"], "thread")
    p = run([exe, "probe", lib, res, "2", cfg, "race"], 300)
    assert p.returncode != 0 and "ThreadSanitizer: data race" in p.stderr, reports(p)


@pytest.mark.parametrize(("unit", "version", "rounds"),
                         [("status", "2.0", 5), ("status", "3.0", 5), ("plant", "2.0", 1),
                          pytest.param("plant", "3.0", 1, marks=pytest.mark.skipif(
                              not LONG, reason="QUADCOSIM_LONG_TESTS=1: the FMI 3.0 plant"))])
def test_python_units_in_two_threads(asan, unit, version, rounds, tmp_path):
    """Two instances of one Python-backed FMU made and stepped from two threads at once, the
    first two before any other (both start the interpreter, and the plants both import Exudyn
    first: plant/exudyn_module.py holds a lock for it): each gives exactly the trace of a run
    alone (the GIL turns the calls into a sequence, the binary keeps them apart)."""
    u = unit_copy(unit, version)
    p = run([driver(), "threads", u.library, u.resources, version[0],
             driver_config(u, tmp_path / "u.cfg"), rounds, "together"], 600)
    clean(p)
    assert f"{rounds + 1} rounds of two instances at once, each as alone" in p.stdout
