"""Support of the sanitizer, allocation-failure and fuzz tests of our FMU binary
(``fmu_shell/binary/``): sanitized builds of an FMU's binaries, the C test hosts, the
descriptions of an FMU the C hosts read, and the rule on tools a compiler lacks.

* :func:`sanitized_copy` unzips an FMU and compiles its ``MODEL.so`` and ``MODEL_python.so``
  again with AddressSanitizer and UndefinedBehaviorSanitizer and the allocation-failure hook
  (:data:`cosim.export.binary.SANITIZE_FLAGS`), or without sanitizers (``flags=()``);
* :func:`stub_library` builds ``MODEL.so`` with the bridge of ``stub_bridge.c`` linked in
  (no Python), for ThreadSanitizer and LeakSanitizer;
* :func:`c_program` builds a test host (``fmi_driver.c``, ``../fuzz/fmi_fuzz.c``, the project's
  ``tests/fmus/c_host*.c``) with the same sanitizers;
* :func:`driver_config` and :func:`fuzz_vars` write what those hosts read of an FMU;
* :func:`need` skips a test when the compiler lacks a sanitizer, and fails it instead when
  ``CI=true`` (CI must run them).
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
from fmpy import read_model_description
from quadcosim.cosim.export.binary import (
    FMI_HEADERS,
    SANITIZE_FLAGS,
    SOURCES,
    build_binaries,
    c_compiler,
)
from quadcosim.cosim.paths import ROOT

HERE = Path(__file__).parent
FUZZ = HERE.parent / "fuzz"
#: LeakSanitizer suppressions: the interpreter's allocations only
SUPPRESSIONS = HERE / "lsan_python.supp"
#: where the test builds go (kept between sessions, rebuilt when their inputs change)
BUILD = ROOT / "build" / "test-fmu" / "sanitize"
#: the longer runs, behind QUADCOSIM_LONG_TESTS=1
LONG = os.environ.get("QUADCOSIM_LONG_TESTS") == "1"
PLATFORM = {"2.0": "linux64", "3.0": "x86_64-linux"}
#: sanitizer flags per kind of build
FLAGS = {"address": ("-fsanitize=address,undefined", "-fno-sanitize-recover=undefined"),
         "thread": ("-fsanitize=thread",), "none": ()}


def need(ok: bool, reason: str) -> None:
    """Skip (or, with ``CI=true``, fail) a test whose tool is missing."""
    if ok:
        return
    if os.environ.get("CI") == "true":
        pytest.fail(f"{reason} (CI=true: the sanitizer tests must run)")
    pytest.skip(reason)


def sanitizer_supported(kind: str) -> bool:
    """Whether the C compiler builds and runs a program with ``-fsanitize=kind``."""
    BUILD.mkdir(parents=True, exist_ok=True)
    probe = BUILD / f"probe_{kind}"
    if not probe.exists():
        src = BUILD / "probe.c"
        src.write_text("int main(void) { return 0; }\n")
        p = subprocess.run([c_compiler(), *FLAGS[kind], "-o", str(probe), str(src)],
                           capture_output=True)
        if p.returncode != 0:
            return False
    return subprocess.run([str(probe)], capture_output=True).returncode == 0


def runtime_library(name: str) -> str:
    """The path of a sanitizer runtime (``libasan.so``) of the C compiler, or ''."""
    p = subprocess.run([c_compiler(), f"-print-file-name={name}"], capture_output=True,
                       text=True)
    path = p.stdout.strip()
    return path if p.returncode == 0 and Path(path).is_file() else ""


def _digest(*parts) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p.read_bytes() if isinstance(p, Path) else str(p).encode())
    return h.hexdigest()[:16]


def _sources() -> list[Path]:
    return sorted(SOURCES.glob("*.[ch]")) + sorted(FMI_HEADERS.glob("*.h"))


@dataclass(frozen=True)
class Unzipped:
    """An FMU unzipped, with its binaries compiled again."""

    root: Path
    fmi_version: str
    model_identifier: str
    guid: str

    @property
    def library(self) -> Path:
        return self.root / "binaries" / PLATFORM[self.fmi_version] / f"{self.model_identifier}.so"

    @property
    def resources(self) -> Path:
        return self.root / "resources"


def sanitized_copy(fmu: Path, where: Path, flags: tuple[str, ...] = SANITIZE_FLAGS) -> Unzipped:
    """``fmu`` unzipped into ``where`` (once per content of the FMU, the sources and the flags)
    with its binaries compiled with ``flags``."""
    md = read_model_description(str(fmu))
    version = md.fmiVersion if md.fmiVersion.startswith("2") else "3.0"
    version = "2.0" if version.startswith("2") else "3.0"
    out = Unzipped(where, version, md.coSimulation.modelIdentifier, md.guid)
    stamp = where / ".sanitized"
    key = _digest(fmu, *_sources(), " ".join(flags))
    if stamp.exists() and stamp.read_text() == key:
        return out
    shutil.rmtree(where, ignore_errors=True)  # nothing of an older extraction stays
    where.mkdir(parents=True)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(where)
    build_binaries(out.model_identifier, md.guid, out.library.parent, version, flags)
    stamp.write_text(key)
    return out


def stub_library(fmi_version: str, kind: str) -> tuple[Path, Path]:
    """``(MODEL.so, resources)`` of the instance layer with the stub bridge linked in, built
    with the sanitizers of ``kind`` (``address`` or ``thread``) and the allocation hook."""
    v = fmi_version[0]
    out = BUILD / f"stub{v}_{kind}.so"
    res = BUILD / "stub-resources"
    res.mkdir(parents=True, exist_ok=True)
    (res / "python.cfg").write_text("version=3.11\nlibpython=/none\nhome=/none\nsite=\n")
    (res / "slavemodule.txt").write_text("stub\n")
    src = [SOURCES / f"fmi{v}.c", SOURCES / "instance.c", SOURCES / "python_start.c",
           SOURCES / "fmu_location.c", SOURCES / "qc_alloc.c", HERE / "stub_bridge.c"]
    key = _digest(*_sources(), HERE / "stub_bridge.c", kind)
    stamp = out.with_suffix(".stamp")
    if not (out.exists() and stamp.exists() and stamp.read_text() == key):
        cmd = [c_compiler(), "-std=c99", "-shared", "-fPIC", "-g", "-O1",
               "-fno-omit-frame-pointer", *FLAGS[kind], "-Wall", "-Wextra",
               "-Wno-unused-parameter", "-Werror", "-I", str(FMI_HEADERS), "-I", str(SOURCES),
               "-DQC_LINKED_BRIDGE", "-DQC_ALLOC_FAIL_TEST", '-DMODEL_IDENTIFIER="QcStub"',
               '-DFMU_GUID="{stub}"', "-o", str(out), *map(str, src), "-ldl", "-lpthread",
               "-lm"]
        p = subprocess.run(cmd, capture_output=True, text=True)
        assert p.returncode == 0, p.stderr[-3000:]
        stamp.write_text(key)
    return out, res


def c_program(name: str, sources: list[Path], kind: str) -> Path:
    """A test host compiled from ``sources`` with the sanitizers of ``kind``."""
    BUILD.mkdir(parents=True, exist_ok=True)
    out = BUILD / f"{name}_{kind}"
    key = _digest(*sources, *sorted(FMI_HEADERS.glob("*.h")), HERE / "fmi_lib.h", kind)
    stamp = out.with_suffix(".stamp")
    if not (out.exists() and stamp.exists() and stamp.read_text() == key):
        cmd = [c_compiler(), "-std=c99", "-g", "-O1", "-fno-omit-frame-pointer", *FLAGS[kind],
               "-Wall", "-Wextra", "-I", str(FMI_HEADERS), "-I", str(HERE), "-o", str(out),
               *map(str, sources), "-ldl", "-lpthread", "-lm"]
        p = subprocess.run(cmd, capture_output=True, text=True)
        assert p.returncode == 0, p.stderr[-3000:]
        stamp.write_text(key)
    return out


def driver() -> Path:
    """``fmi_driver`` with ASan and UBSan."""
    return c_program("fmi_driver", [HERE / "fmi_driver.c", HERE / "fmi_lib.c"], "address")


def fuzzer(kind: str = "address") -> Path:
    """``fmi_fuzz``, with ASan and UBSan or (``none``) without."""
    return c_program("fmi_fuzz", [FUZZ / "fmi_fuzz.c", HERE / "fmi_lib.c"], kind)


def sanitizer_env(leaks: bool = True) -> dict[str, str]:
    """An environment without the host's (as a plain C host has), with the options of our
    sanitizer runs: every report fatal, leaks checked with :data:`SUPPRESSIONS`."""
    return {"PATH": "/usr/bin:/bin",
            "ASAN_OPTIONS": f"detect_leaks={int(leaks)}:abort_on_error=0:exitcode=23:"
                            "strict_string_checks=1:detect_stack_use_after_return=1",
            "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1:exitcode=24",
            "LSAN_OPTIONS": f"suppressions={SUPPRESSIONS}:exitcode=23",
            "TSAN_OPTIONS": "halt_on_error=1:exitcode=25"}


def run(cmd: list, timeout: float, env: dict | None = None) -> subprocess.CompletedProcess:
    """A test host's run; its output names what a sanitizer found (made once more when
    :func:`lsan_crashed`)."""
    return once_more_if_lsan_crashed(lambda: subprocess.run(
        [str(c) for c in cmd], capture_output=True, text=True, timeout=timeout,
        env=env if env is not None else sanitizer_env()))


def lsan_crashed(p: subprocess.CompletedProcess) -> bool:
    """Whether LeakSanitizer's own tracer crashed at the process's exit: its fatal error after
    "Tracer caught signal", with no leak and no other report (an intermittent failure of the
    sanitizer runtime itself, seen on this project's CI after every test of a run passed)."""
    err = p.stderr
    return ("Tracer caught signal" in err and "LeakSanitizer has encountered a fatal error" in err
            and "detected memory leaks" not in err and "ERROR: AddressSanitizer" not in err
            and "runtime error:" not in err and "ThreadSanitizer" not in err)


def once_more_if_lsan_crashed(call: Callable[[], subprocess.CompletedProcess]
                              ) -> subprocess.CompletedProcess:
    """``call()``, and once more when :func:`lsan_crashed` (the second run must be clean by
    itself: a second crash, like any report, fails the test)."""
    p = call()
    return call() if lsan_crashed(p) else p


def reports(p: subprocess.CompletedProcess) -> str:
    """What a run said, for an assertion's message (the end of stderr, where reports go)."""
    return f"exit {p.returncode}\n{p.stdout[-2000:]}\n{p.stderr[-6000:]}"


#: what a sanitizer writes when it found something
SANITIZER_REPORTS = ("AddressSanitizer", "LeakSanitizer", "ThreadSanitizer", "runtime error:")


def clean(p: subprocess.CompletedProcess) -> None:
    """The run ended well and no sanitizer reported anything."""
    assert p.returncode == 0, reports(p)
    for word in SANITIZER_REPORTS:
        assert word not in p.stderr, reports(p)


#: fmi_fuzz's summary line (group 10: broken rules, 11: blocks left, 12: digest)
FUZZ_LINE = re.compile(r"fuzz: FMI (\S+) seed (\d+): (\d+) calls \((\d+) illegal, (\d+) legal, "
                       r"(\d+) may fail; (\d+) steps, (\d+) restores, (\d+) deserialized\), "
                       r"(\d+) broken rules, (\d+) blocks left, digest (0x[0-9a-f]+)")


def fuzz_run(kind: str, library: Path, resources: Path, version: str, vars_file: Path,
             seed: int, calls: int) -> tuple[subprocess.CompletedProcess, re.Match]:
    """``fmi_fuzz`` (built with the sanitizers of ``kind``) on one binary: ``calls`` calls of
    ``seed``, under its own 120 s alarm; the run and its summary line."""
    env = None if kind == "address" else {"PATH": "/usr/bin:/bin"}
    p = run([fuzzer(kind), library, resources, version[0], vars_file, seed, calls, 120],
            180, env)
    m = FUZZ_LINE.search(p.stdout)
    assert m, reports(p)
    return p, m


def fuzz_clean(p: subprocess.CompletedProcess, m: re.Match) -> None:
    """A fuzz run without a report, a broken rule or a block left."""
    clean(p)
    assert m.group(10) == "0" and m.group(11) == "0", reports(p)


def fuzz_seeds(fuzz_one, seeds, calls: int) -> dict[str, int]:
    """``fuzz_one(seed, calls)`` (a :func:`fuzz_run`) for every seed, each checked with
    :func:`fuzz_clean`; the summed counts of the summary lines (calls, illegal, steps,
    restores, deserialized), checked to be deep ones: all the calls ran, both kinds of call
    (over a tenth illegal) and more than 50 steps a seed."""
    sums = dict.fromkeys(("calls", "illegal", "steps", "restores", "deserialized"), 0)
    for seed in seeds:
        p, m = fuzz_one(seed, calls)
        fuzz_clean(p, m)
        for key, group in zip(sums, (3, 4, 7, 8, 9), strict=True):
            sums[key] += int(m.group(group))
    n = len(seeds)
    assert sums["calls"] >= n * calls, sums
    assert sums["illegal"] > sums["calls"] // 10 and sums["steps"] > n * 50, sums
    return sums


# ------------------------------------------------------------------ what the hosts read
def unit_tables(u: Unzipped) -> dict:
    """The unit's value tables as the binary gets them (``SlaveHost.tables`` in a subprocess:
    the unit's imports stay out of the test process): ``{"scalars": [[name, type, causality,
    variability, initial, where], ...], "groups": [[first, count], ...], "categories": [...]}``
    with the interface's codes and ``where`` ``direct`` or ``python`` (how a set goes)."""
    code = (
        "import sys, json\n"
        f"sys.path.insert(0, {str(u.resources)!r})\n"
        "from fmu_shell.host import SlaveHost, load_slave_class, SCALAR, GROUP\n"
        f"mod = open({str(u.resources / 'slavemodule.txt')!r}).read().strip()\n"
        f"cls = load_slave_class({str(u.resources)!r}, mod, {u.model_identifier!r})\n"
        f"h = SlaveHost(cls, 'tables', {str(u.resources)!r}, False)\n"
        "_, scalars, names, cats, groups = h.tables()\n"
        "out = []\n"
        "for k, name in enumerate(names.split(b'\\0')[:-1]):\n"
        "    a, t, c, v, i, e, f, _ = SCALAR.unpack_from(scalars, k * SCALAR.size)\n"
        "    out.append([name.decode(), t, c, v, i, 'direct' if e and not f else 'python'])\n"
        "g = [list(GROUP.unpack_from(groups, j * GROUP.size))\n"
        "     for j in range(len(groups) // GROUP.size)]\n"
        "print(json.dumps({'scalars': out, 'groups': g, 'categories': [c.decode() for c in "
        "cats.split(b'\\0')[:-1]]}))\n")
    import json
    import sys

    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, cwd=str(ROOT))
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def fuzz_vars(u: Unzipped, path: Path, max_step: float | None = None) -> Path:
    """The VARS file of ``fmi_fuzz`` for ``u``: its variables as the binary sees them (FMI
    2.0: one per scalar; FMI 3.0: one per variable, arrays with their length, and ``time``);
    ``max_step``: no longer step is made."""
    tables = unit_tables(u)
    types = "RIBS"
    caus = ["parameter", "calculatedParameter", "input", "output", "local", "independent"]
    vari = ["constant", "fixed", "tunable", "discrete", "continuous"]
    init = ["none", "exact", "approx", "calculated"]
    lines = [f"guid {u.guid}", "categories " + " ".join(tables["categories"])]
    if max_step is not None:
        lines.append(f"max_step {max_step!r}")
    sc = tables["scalars"]
    if u.fmi_version == "2.0":
        items = [(k, k, 1) for k in range(len(sc))]
    else:
        items = [(j, first, count) for j, (first, count) in enumerate(tables["groups"])]
    for vr, first, count in items:
        name, t, c, v, i, where = sc[first]
        lines.append(f"var {vr} {types[t]} {caus[c]} {vari[v]} {init[i]} {count} "
                     f"{name.replace(' ', '_')} {where}")
    if u.fmi_version == "3.0":
        lines.append(f"var {len(items)} R independent continuous none 1 time direct")
    path.write_text("\n".join(lines) + "\n")
    return path


# ------------------------------------------------------------------ the units under test
#: fmi_driver's CONFIG for the stub bridge's unit (stub_bridge.c; FMI 2.0: q[1], q[2] as
#: value references 8 and 9, FMI 3.0: the array q as 8)
STUB_CONFIG = """guid {stub}
category logStatusWarning
steps 4
h 0.01
string_param 4 walker
real_param 5 1 2.0
real_in 0 1 1.5
int_in 6 1 5
int_in 1 1 0
real_out 2 1
real_out 8 2
int_out 1 1
int_out 6 1
bool_out 3 1
string_out 4
"""


#: the Python test units, by short name
UNITS = {"status": ROOT / "tests" / "fmus" / "qc_status_py_fmu.py",
         "stand_pd": ROOT / "tests" / "fmus" / "qc_stand_pd_fmu.py",
         "wide": HERE / "qc_wide_py_fmu.py"}


def fmu_of(name: str, fmi_version: str) -> Path:
    """The FMU file of a test unit (or ``plant``), built if missing or stale."""
    from quadcosim.cosim.export.builder import FMU_SPECS, FmuSpec, build_fmu
    from quadcosim.cosim.paths import DEFAULT_FMU3_DIR

    if name == "plant":
        if fmi_version == "2.0":
            return build_fmu(FMU_SPECS["plant"])
        return build_fmu(FMU_SPECS["plant"], DEFAULT_FMU3_DIR, fmi_version="3.0")
    dest = ROOT / "build" / "test-fmu" if fmi_version == "2.0" else BUILD / "fmu3"
    return build_fmu(FmuSpec(UNITS[name], ()), dest, fmi_version=fmi_version)


def unit_copy(name: str, fmi_version: str, kind: str = "address") -> Unzipped:
    """A test unit (or the plant) unzipped with its binaries built with ASan and UBSan and the
    allocation hook (``address``) or as ``quadcosim build`` builds them (``none``)."""
    flags = SANITIZE_FLAGS if kind == "address" else ()
    return sanitized_copy(fmu_of(name, fmi_version), BUILD / f"{name}{fmi_version[0]}_{kind}",
                          flags)


def driver_config(u: Unzipped, path: Path) -> Path:
    """The CONFIG of ``fmi_driver`` for a unit: QcStatusPy's label, u, mode, y, flag, gain;
    QcWidePy's u, y, wide and (FMI 3.0) echo; the plant's torques in, joint angles and
    contacts out."""
    md = read_model_description(str(u.root))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    v3 = u.fmi_version == "3.0"
    lines = [f"guid {u.guid}"]
    if u.model_identifier == "QcStatusPy":
        lines += ["steps 6", "h 0.01", f"string_param {vr['label']} walker",
                  f"real_param {vr['gain']} 1 2.0", f"real_in {vr['u']} 1 1.5",
                  f"int_in {vr['mode']} 1 0", f"real_out {vr['y']} 1",
                  f"bool_out {vr['flag']} 1", f"real_out {vr['gain']} 1",
                  f"string_out {vr['label']}", "category logStatusWarning"]
    elif u.model_identifier == "QcWidePy":  # no log categories; Int64 through Python
        lines += ["steps 4", "h 0.01", f"real_in {vr['u']} 1 1.5", f"real_out {vr['y']} 1",
                  f"int_out {vr['wide']} 1"]
        if v3:
            lines += [f"int_in {vr['wide']} 1 1099511627777", f"int_out {vr['echo']} 1"]
        else:  # echo (wide + 2**40) never fits an fmi2Integer
            lines += [f"int_in {vr['wide']} 1 5"]
    elif u.model_identifier == "QuadrupedPlant":
        first = (lambda base: vr[base]) if v3 else (lambda base: vr[f"{base}[1]"])
        lines += ["steps 4", "h 0.001", f"real_in {first('T')} 12 0.0",
                  f"real_out {first('q')} 18", f"bool_out {first('contact')} 4"]
    else:
        raise ValueError(u.model_identifier)
    path.write_text("\n".join(lines) + "\n")
    return path
