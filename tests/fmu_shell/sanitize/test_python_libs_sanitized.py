"""The C libraries the package loads into Python, built with AddressSanitizer and
UndefinedBehaviorSanitizer (``python_libs.py``; every report fatal), run their tests in a
Python with the ASan runtime preloaded: no report.

* the control laws' library ``_qclaws``: the law tests ``tests/controller/c/`` (the recorded
  vectors, parameters, states, random samples, closed loops; ``test_claw_build.py`` is left
  out: it compiles the sources itself and looks at them, it does not run the library);
* the plants' kernels ``_kernels`` and the laws' library together: 1 s of the trot
  (``trot_python.py``), bit for bit as the package's own builds;
* the exchange engine ``engine.c``: the engine's tests ``tests/cosim/master/test_engine.py``
  and ``test_blocks.py`` (trots through the real FMUs, FMI 2.0 and 3.0, bit for bit as the
  Python path; warnings; blocks of steps in C with events, a status and messages mid-block;
  with ``QUADCOSIM_LONG_TESTS=1`` all of them: failures, non-finite outputs, ...);
* a probe: an overflow in a library loaded the same way is reported (the sanitizers are
  awake in such a process).

Each run prints which files it had mapped: the sanitized copies, not the package's.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import python_libs
from binary_sanitize_support import LONG, need, once_more_if_lsan_crashed, sanitizer_supported
from fmus import BUILD_DIR, SOURCES
from quadcosim.cosim.paths import ROOT

REPORTS = ("AddressSanitizer", "runtime error:", "LeakSanitizer")


@pytest.fixture(scope="module")
def asan() -> None:
    need(sanitizer_supported("address"), "the C compiler has no AddressSanitizer")
    need(bool(python_libs.runtime()), "no libasan.so beside the C compiler")


def _clean(p: subprocess.CompletedProcess) -> None:
    text = f"exit {p.returncode}\n{p.stdout[-3000:]}\n{p.stderr[-6000:]}"
    assert p.returncode == 0, text
    for word in REPORTS:
        assert word not in p.stdout + p.stderr, text


def _pytest(libs: dict, args: list[str], timeout: float) -> subprocess.CompletedProcess:
    """pytest in a Python with the ASan runtime and the sanitized ``libs``; the run must pass
    and have loaded those copies. Output is captured at the level of Python only: a report
    reaches the real stderr even from inside a test."""
    p = once_more_if_lsan_crashed(lambda: subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--capture=sys", "-p",
         "sanitized_libs_plugin", *args],
        capture_output=True, text=True, timeout=timeout, env=python_libs.preload_env(libs),
        cwd=str(ROOT)))
    _clean(p)
    assert "failed" not in p.stdout.splitlines()[-1], p.stdout[-3000:]
    loaded = json.loads(p.stdout.split("loaded: ")[-1].splitlines()[0])
    for key, path in libs.items():  # (a test may load the package's as well, to check it)
        assert str(path) in loaded.get(key, []), (key, loaded)
    return p


def _passed(p: subprocess.CompletedProcess) -> int:
    return int(p.stdout.split(" passed")[0].split()[-1])


def test_control_law_tests_on_the_sanitized_library(asan):
    p = _pytest({"qclaws": python_libs.qclaws()},
                [str(ROOT / "tests" / "controller" / "c"), "--ignore",
                 str(ROOT / "tests" / "controller" / "c" / "test_claw_build.py")], 900)
    assert _passed(p) >= 130, p.stdout[-1000:]


def test_one_second_of_trot_on_sanitized_kernels_and_laws_is_bit_identical(asan):
    script = python_libs.__file__.replace("python_libs.py", "trot_python.py")
    libs = {"qclaws": python_libs.qclaws(), "kernels": python_libs.kernels()}
    runs = {}
    for kind, env in (("address", python_libs.preload_env(libs)), ("package", None)):
        p = subprocess.run([sys.executable, script, "1.0"], capture_output=True, text=True,
                           timeout=600, env=env, cwd=str(ROOT))
        _clean(p)
        runs[kind] = json.loads(p.stdout.strip().splitlines()[-1])
    sanitized, package = runs["address"], runs["package"]
    assert sanitized["loaded"] == {k: [str(v)] for k, v in libs.items()}
    assert all("build" not in f for files in package["loaded"].values() for f in files)
    assert sanitized["steps"] == 1000 and sanitized["phases"] == [0, 1, 2, 3]
    assert sanitized["z_min"] > 0.33  # it trots: body never below 0.33 m
    assert sanitized["digest"] == package["digest"]


ENGINE_TESTS = [ROOT / "tests" / "cosim" / "master" / f"test_{name}.py"
                for name in ("engine", "blocks")]
#: of the engine's tests, the default suite runs these (FMI 2.0 and FMI 3.0 operations, a
#: unit's warnings; blocks of steps in C with events and progress, a status and messages
#: mid-block); QUADCOSIM_LONG_TESTS=1 runs them all
ENGINE_SHORT = ["test_engine.py::test_engine_is_built_and_used_for_the_trot",
                "test_engine.py::test_trot_is_bit_identical_with_and_without_engine[jacobi-]",
                "test_engine.py::test_trot_is_bit_identical_with_and_without_engine[jacobi-both]",
                "test_engine.py::test_warnings_are_counted_alike",
                "test_blocks.py::test_trot_with_events_and_progress",
                "test_blocks.py::test_statuses_mid_block_are_handled_as_per_step[3]",
                "test_blocks.py::test_messages_logged_mid_block_leave_the_error_its_own"]


def test_engine_tests_on_the_sanitized_engine(asan, plant_fmu, status_fmu, request):
    """The FMUs the engine's tests use are built here first (the run under ASan only loads
    them)."""
    from quadcosim.cosim.export.builder import FMU_SPECS, FmuSpec, build_fmu
    from quadcosim.cosim.paths import DEFAULT_FMU3_DIR

    for name in ("plant", "raibert"):
        build_fmu(FMU_SPECS[name])
        build_fmu(FMU_SPECS[name], DEFAULT_FMU3_DIR, fmi_version="3.0")
    if LONG:
        request.getfixturevalue("test_fmus")
        request.getfixturevalue("strict_fmus")
        build_fmu(FmuSpec(SOURCES / "qc_fault_controller_fmu.py", ()), BUILD_DIR)
    # a unit that returned Fatal may not be called again, fmi2FreeInstance included (FMI 2.0
    # 4.2.4): its instance is left, and LeakSanitizer would rightly report it
    abandoned = (f"{ENGINE_TESTS[1].relative_to(ROOT).as_posix()}"
                 "::test_statuses_mid_block_are_handled_as_per_step[4]")
    tests = [*map(str, ENGINE_TESTS), "--deselect", abandoned] if LONG else [
        str(ENGINE_TESTS[0].parent / t) for t in ENGINE_SHORT]
    p = _pytest({"engine": python_libs.engine()}, tests, 1800)
    assert _passed(p) >= (20 if LONG else len(ENGINE_SHORT)), p.stdout[-1000:]


PROBE = r"""
#include <stdlib.h>
#include <string.h>
int qc_probe_overflow(int n) {
    char *p = malloc(8);
    if (!p) return -1;
    memset(p, 1, (size_t)n); /* n > 8: a heap overflow */
    int r = p[0];
    free(p);
    return r;
}
"""


def test_a_sanitized_library_in_python_reports_an_overflow(asan, tmp_path):
    src = tmp_path / "probe.c"
    src.write_text(PROBE)
    lib = tmp_path / "probe.so"
    python_libs._compile([python_libs._cc(), "-shared", "-fPIC", *python_libs.SANITIZE, "-o",
                          str(lib), str(src)], lib, [src])
    code = f"import ctypes; print(ctypes.CDLL({str(lib)!r}).qc_probe_overflow(9))"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120, env=python_libs.preload_env({}))
    assert p.returncode == 23, p.stderr[-2000:]
    assert "AddressSanitizer: heap-buffer-overflow" in p.stderr
    assert "qc_probe_overflow" in p.stderr
