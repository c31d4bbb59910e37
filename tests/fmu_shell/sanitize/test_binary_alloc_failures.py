"""Every failure of memory or of Python in our FMU binary ends as Error (or a NULL instance)
with one log line, keeps nothing, and never crashes: under AddressSanitizer,
UndefinedBehaviorSanitizer and LeakSanitizer.

``fmi_driver sweep`` runs the whole life of an instance (instantiate, logging, setup,
parameters, initialization with inputs and outputs, steps, get / serialize / deserialize / set
of FMU states and a replay, terminate, reset, a second initialization and step, an FMU state
left for free, free) once for every fallible operation N of the binary (each allocation of
``qc_alloc.h`` and each Python C-API call of the bridge), with the N-th made to fail: the first
call that is not OK must be Error with exactly one log line, because of the injected failure,
and afterwards no block of the binary's allocator may be left; where Python runs, the
interpreter must hold no more blocks after a repeated run (no reference kept). The stub bridge
(no Python) sweeps the instance layer alone; QcStatusPy (FMI 2.0 and 3.0) and the plant sweep
the bridge and its Python side as well.
"""

from __future__ import annotations

import re

import pytest
from binary_sanitize_support import (
    LONG,
    STUB_CONFIG,
    driver,
    driver_config,
    reports,
    run,
    sanitizer_env,
    stub_library,
    unit_copy,
)
from quadcosim.cosim.paths import ROOT


def swept(p) -> int:
    """The number of operations a clean sweep failed one by one."""
    assert p.returncode == 0, reports(p)
    m = re.search(r"sweep: (\d+) operations, (\d+) failed cleanly", p.stdout)
    assert m, reports(p)
    assert m.group(1) == m.group(2), p.stdout
    assert "ERROR: AddressSanitizer" not in p.stderr and "runtime error" not in p.stderr
    return int(m.group(1))


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_every_failure_of_the_instance_layer_is_clean(asan, version, tmp_path):
    lib, res = stub_library(version, "address")
    cfg = tmp_path / "stub.cfg"
    cfg.write_text(STUB_CONFIG)  # FMI 2.0: q[1], q[2] as vr 8, 9; FMI 3.0: the array q, vr 8
    n = swept(run([driver(), "sweep", lib, res, version[0], cfg], 120))
    assert n > 100  # instantiate to free: every allocation and every bridge call


#: the interpreter's blocks are counted after a repeated run of every third N in CI (the
#: binary's own blocks and LeakSanitizer after every N), of every N in the long run
REPEAT = {**sanitizer_env(), "FMI_DRIVER_REPEAT_EVERY": "1" if LONG else "3"}


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_every_failure_of_a_python_unit_is_clean(asan, version, tmp_path):
    u = unit_copy("status", version)
    n = swept(run([driver(), "sweep", u.library, u.resources, version[0],
                   driver_config(u, tmp_path / "status.cfg")], 300, REPEAT))
    assert n > 150


def test_every_failure_of_the_plant_is_clean(asan, tmp_path):
    """Every fifth operation in CI, every one with QUADCOSIM_LONG_TESTS=1 (about 90)."""
    u = unit_copy("plant", "2.0")
    cfg = driver_config(u, tmp_path / "plant.cfg")
    stride = "1" if LONG else "5"
    p = run([driver(), "sweep", u.library, u.resources, "2", cfg, "1", "0", stride], 900)
    if LONG:
        assert swept(p) > 80
    else:
        assert p.returncode == 0, reports(p)
        assert "failed cleanly" in p.stdout, reports(p)


def test_the_leak_check_sees_a_leak_of_ours(asan, tmp_path):
    """The suppressions name only the interpreter: a block a C file of ours loses is
    reported, with Python running in the process."""
    u = unit_copy("status", "2.0")
    cfg = driver_config(u, tmp_path / "status.cfg")
    p = run([driver(), "probe", u.library, u.resources, "2", cfg, "leak"], 120)
    assert p.returncode != 0, reports(p)
    assert "LeakSanitizer: detected memory leaks" in p.stderr
    assert "fmi_driver.c" in p.stderr and "123 byte(s)" in p.stderr


def test_suppressions_name_the_interpreter_only():
    from binary_sanitize_support import SUPPRESSIONS

    rules = [ln.split(":", 1)[1] for ln in SUPPRESSIONS.read_text().splitlines()
             if ln.strip() and not ln.startswith("#")]
    assert rules and all(ln.split(":")[0] == "leak" for ln in SUPPRESSIONS.read_text()
                         .splitlines() if ln.strip() and not ln.startswith("#"))
    ours = [p.stem for p in (ROOT / "fmu_shell" / "binary").glob("*.c")]
    for rule in rules:
        assert not any(name in rule or rule in name for name in ours), rule
        assert not re.search(r"fmi|qc_|bridge|instance|MODEL|_python", rule), rule


def test_our_c_allocates_through_one_function():
    """Every allocation of the binary's C goes through qc_alloc.h (the bridge through the
    allocator MODEL.so lends it), so the sweeps above reach every one of them."""
    raw = re.compile(r"(?<![\w>.])(malloc|calloc|realloc|strdup|strndup|free)\s*\(")
    for src in sorted((ROOT / "fmu_shell" / "binary").glob("*.c")):
        if src.name == "qc_alloc.c":
            continue
        code = re.sub(r"/\*.*?\*/", "", src.read_text(), flags=re.S)
        assert not raw.findall(code), (src.name, raw.findall(code))
