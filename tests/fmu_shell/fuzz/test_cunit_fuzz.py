"""The call-sequence fuzzer ``fmi_fuzz.c`` against the C-law FMUs (fmu_shell/cunit/):
RaibertController, StandPD and HopperController, FMI 2.0 and 3.0, the shell compiled from the
FMU's own ``sources/`` with AddressSanitizer and UndefinedBehaviorSanitizer (LeakSanitizer at
exit).

The fuzzer's model of what is illegal is the one it holds the Python-backed binary to (the
permission table of fmu_shell/include/permissions.h, written out in the fuzzer again); what
differs per unit comes from the law's own description (:func:`cosim.export.c_unit.collect`):
which parameters may be +inf, the choices of its String parameters, and its sample period,
the communication step of the legal steps (the shell fixes h at the first step and refuses
another, a legal call the fuzzer does not call illegal). FMU state images are the shell's
``QCUNITFS`` format: genuine, bit-flipped, truncated, grown, random and huge-sized.

CI: RaibertController, seeds 1-2 x 2000 calls per FMI version (8000 calls, and 4000 more for
the digest); no crash, no hang (120 s alarm per run), no leak, no broken rule (every illegal
call Error with one "illegal call" line, no legal call called illegal), and seed 1's digest
of every status, log line count and value read equal on the sanitized and the shipped (-O2)
binary. QUADCOSIM_LONG_TESTS=1: all
three laws, seeds 1-40 x 20 000 calls each (2.4 million calls).
"""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path

import pytest
from binary_sanitize_support import BUILD, LONG, fuzz_clean, fuzz_run, fuzz_seeds
from quadcosim.cosim.export import c_unit
from quadcosim.cosim.paths import ROOT

SEEDS = range(1, 41) if LONG else range(1, 3)
CALLS = 20000 if LONG else 2000
#: every law with QUADCOSIM_LONG_TESTS=1; in CI the largest (the others' shell is the same)
LAWS = ("RaibertController", "StandPD", "HopperController") if LONG else ("RaibertController",)
VERSIONS = ("2.0", "3.0")
TYPES = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}
SANITIZE = ("-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
            "-fno-sanitize-recover=all")


def vars_file(model: str, version: str, guid: str, path: Path) -> Path:
    """``fmi_fuzz``'s VARS for a C-law FMU: its variables as the shell lays them out (FMI
    2.0: one per scalar; FMI 3.0: one per variable, arrays with their length, then ``time``),
    Integers kept in 32 bits, the inf rule of each parameter and the choices of each String;
    its sample period as the step, its state images in the shell's format."""
    m = c_unit.collect(c_unit.LAWS[model])
    period = next(v.start for v in m.variables if v.name == "control.sample_period")
    lines = [f"guid {guid}", "categories " + " ".join(c_unit.LOG_CATEGORIES),
             f"step {float(period)!r}", "format cunit"]

    def line(vr: int, v: c_unit.Variable, count: int, name: str) -> str:
        where = "direct32" if v.type == "Integer" else "direct"
        flags = ""
        if v.causality == "parameter" and v.type == "Real":
            flags = " posinf" if v.infinite_ok else " noinf"
        if v.choices:
            flags += " choices=" + ",".join(v.choices)
        return (f"var {vr} {TYPES[v.type]} {v.causality} {v.variability} {v.initial or 'none'} "
                f"{count} {name} {where}{flags}")

    if version == "2.0":
        lines += [line(k, v, 1, v.name) for k, v in enumerate(m.variables)]
    else:
        lines += [line(j, m.variables[first], count, name)
                  for j, (name, first, count, _) in enumerate(m.groups)]
        lines.append(f"var {len(m.groups)} R independent continuous none 1 time direct")
    path.write_text("\n".join(lines) + "\n")
    return path


class Target:
    """A C-law FMU's binary as the fuzzer drives it: ``address`` compiled from the FMU's
    ``sources/`` with the sanitizers, ``none`` the binary the FMU ships."""

    def __init__(self, model: str, version: str, kind: str, tmp_path: Path) -> None:
        import zipfile

        from fmpy import read_model_description

        fmu = c_unit.build_c_unit_fmu(model, ROOT / "build" / "test-fmu" / f"cunit{version[0]}",
                                      version)
        root = BUILD / f"cunit-{model}{version[0]}"
        with zipfile.ZipFile(fmu) as z:
            z.extractall(root)
        platform = c_unit.PLATFORMS[version]
        self.library = root / "binaries" / platform / f"{model}.so"
        if kind == "address":
            self.library = root / f"{model}_asan.so"
            sources = root / "sources"
            stamp = root / ".asan"
            key = hashlib.sha256(b"".join(p.read_bytes() for p in sorted(sources.glob("*")))
                                 + " ".join(SANITIZE).encode()).hexdigest()
        if kind == "address" and not (self.library.exists() and stamp.exists()
                                      and stamp.read_text() == key):
            p = subprocess.run([c_unit.c_compiler(), "-std=c99", *SANITIZE, "-fPIC", "-shared",
                                "-I", str(sources), "-o", str(self.library),
                                *map(str, sorted(sources.glob("*.c"))), "-lm"],
                               capture_output=True, text=True)
            assert p.returncode == 0, p.stderr[-3000:]
            stamp.write_text(key)
        self.resources = root / "resources"
        self.resources.mkdir(exist_ok=True)
        guid = read_model_description(str(fmu)).guid
        self.vars = vars_file(model, version, guid, tmp_path / f"{model}{version[0]}.vars")
        self.version, self.kind = version, kind


def fuzz(t: Target, seed: int, calls: int):
    return fuzz_run(t.kind, t.library, t.resources, t.version, t.vars, seed, calls)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model", LAWS)
def test_fuzzed_call_sequences_on_a_c_law(asan, model, version, tmp_path):
    target = Target(model, version, "address", tmp_path)
    sums = fuzz_seeds(lambda seed, calls: fuzz(target, seed, calls), SEEDS, CALLS)
    # deep sequences: states restored and images of the shell's format accepted
    assert sums["restores"] > 0 and sums["deserialized"] > 0, sums


@pytest.mark.parametrize("version", VERSIONS)
def test_sanitized_c_law_is_bit_identical_to_the_shipped_one(asan, version, tmp_path):
    digests = [fuzz(Target("RaibertController", version, kind, tmp_path), 1, CALLS)
               for kind in ("address", "none")]
    for p, m in digests:
        fuzz_clean(p, m)
    assert digests[0][1].groups() == digests[1][1].groups()
