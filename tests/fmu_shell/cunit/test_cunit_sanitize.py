"""The C-law shell under AddressSanitizer and UndefinedBehaviorSanitizer: ``sanitize_host.c``
linked with an FMU's own sources runs the life cycle, reads every variable with every type and
deserializes every truncation and every one-byte change of a serialized FMU state; no memory
error, leak or undefined operation, and each call answers OK or Error."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from cunit_support import unzip
from quadcosim.cosim.export import c_unit

HOST = Path(__file__).parent / "sanitize_host.c"


@pytest.mark.parametrize("model", ["QcTestLaw", "StandPD"])
def test_shell_is_clean_under_sanitizers(cfmu, model, tmp_path):
    d = unzip(cfmu(model, "2.0"), tmp_path / "fmu")
    exe = tmp_path / "host"
    cmd = [c_unit.c_compiler(), "-std=c99", "-O1", "-g", "-fno-omit-frame-pointer",
           "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
           "-I", str(d / "sources"), "-o", str(exe), str(HOST),
           *map(str, sorted((d / "sources").glob("*.c"))), "-lm"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0 and "sanitize" in p.stderr and "not supported" in p.stderr:
        pytest.skip("this compiler has no sanitizers")
    assert p.returncode == 0, p.stderr[-3000:]
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=600,
                         env={"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=1",
                              "UBSAN_OPTIONS": "print_stacktrace=1"})
    assert run.returncode == 0, (run.stdout + run.stderr)[-4000:]
    assert run.stdout.startswith("ok: "), run.stdout
