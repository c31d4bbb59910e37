"""The call-sequence fuzzer ``fmi_fuzz.c`` against our Python-backed FMUs under AddressSanitizer
and UndefinedBehaviorSanitizer (LeakSanitizer at exit, with the interpreter's suppressions).

CI: seeds 1-4 x 3000 calls on QcStatusPy (FMI 2.0 and 3.0: 24 000 calls) and seed 1 x 1500
calls on QcStandPD (FMI 2.0 and 3.0), each run under a 120 s alarm; no crash, no hang, no
leak, no broken rule (every illegal call Error with one "illegal call" line, no legal call
called illegal), no block of the binary's allocator left; and seed 1's digest of every status,
log line count and value read is the same on the uninstrumented binary. With
QUADCOSIM_LONG_TESTS=1: seeds 1-40 x 20 000 calls on QcStatusPy, and the plant (FMI 2.0 and
3.0, seeds 1-3 x 1500 calls).
"""

from __future__ import annotations

import subprocess

import pytest
from binary_sanitize_support import (
    BUILD,
    FUZZ,
    FUZZ_LINE,
    HERE,
    LONG,
    c_compiler,
    fuzz_clean,
    fuzz_run,
    fuzz_seeds,
    fuzz_vars,
    reports,
    run,
    unit_copy,
)
from quadcosim.cosim.export.binary import FMI_HEADERS

SEEDS = range(1, 41) if LONG else range(1, 5)
CALLS = 20000 if LONG else 3000


#: the plant never returns from a step of 1e300 s (no stopTime): it integrates it in steps of
#: its own (plant/, reported); its fuzzed steps are 1 s at most
MAX_STEP = {"plant": 1.0}


class Target:
    """A unit's binary as the fuzzer drives it (made once per test: the FMU is not looked at
    again between seeds)."""

    def __init__(self, unit: str, version: str, tmp_path, kind: str = "address") -> None:
        self.u = unit_copy(unit, version, kind)
        self.vars = fuzz_vars(self.u, tmp_path / f"{unit}{version}{kind}.vars",
                              MAX_STEP.get(unit))
        self.version, self.kind = version, kind


def fuzz(t: Target, seed: int, calls: int):
    return fuzz_run(t.kind, t.u.library, t.u.resources, t.version, t.vars, seed, calls)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_fuzzed_call_sequences_on_a_python_unit(asan, version, tmp_path):
    target = Target("status", version, tmp_path)
    fuzz_seeds(lambda seed, calls: fuzz(target, seed, calls), SEEDS, CALLS)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_fuzzed_python_controller(asan, version, tmp_path):
    p, m = fuzz(Target("stand_pd", version, tmp_path), 1, 1500)
    fuzz_clean(p, m)


@pytest.mark.skipif(not LONG, reason="the plant's instances are slow: QUADCOSIM_LONG_TESTS=1")
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_fuzzed_plant(asan, version, tmp_path):
    target = Target("plant", version, tmp_path)
    for seed in (1, 2, 3):
        p, m = fuzz(target, seed, 1500)
        fuzz_clean(p, m)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_sanitized_run_is_bit_identical_to_the_plain_one(asan, version, tmp_path):
    digests = []
    for kind in ("address", "none"):
        p, m = fuzz(Target("status", version, tmp_path, kind), 1, CALLS)
        fuzz_clean(p, m)
        digests.append(m.groups())
    assert digests[0] == digests[1]


def test_the_fuzzer_sees_a_broken_rule(asan, tmp_path):
    """Built with one rule of its model wrong (inputs not settable in initialization mode),
    the fuzzer reports the binary's correct answers as broken rules."""
    exe = BUILD / "fmi_fuzz_mutant"
    subprocess.run([c_compiler(), "-std=c99", "-O1", "-DFUZZ_MUTANT", "-I", str(FMI_HEADERS),
                    "-I", str(HERE), "-o", str(exe), str(FUZZ / "fmi_fuzz.c"),
                    str(HERE / "fmi_lib.c"), "-ldl", "-lm"], check=True)
    u = unit_copy("status", "2.0", "none")
    p = run([exe, u.library, u.resources, "2", fuzz_vars(u, tmp_path / "v.vars"), 1, 3000, 120],
            180, {"PATH": "/usr/bin:/bin"})
    assert p.returncode == 1, reports(p)
    assert "an illegal call returned 0 with 0 log lines" in p.stderr
    assert int(FUZZ_LINE.search(p.stdout).group(10)) > 0
