"""The C-law FMUs (the laws of ``controller/c/`` in the C shell ``fmu_shell/cunit/``) driven from
a C host (``fmi_driver.c``), their binaries compiled from the FMU's own ``sources/`` with
sanitizers, FMI 2.0 and 3.0, StandPD and RaibertController:

* ThreadSanitizer: two instances made and stepped from two threads at once (pthreads), over
  and over: each thread's trace (every status and every output's bits, FMU states saved,
  serialized, deserialized and restored, reset) is exactly the trace of one instance alone,
  and TSan reports nothing;
* AddressSanitizer, UndefinedBehaviorSanitizer and LeakSanitizer (no suppressions: no
  interpreter in the process): the whole life of an instance, bit for bit as the FMU's
  binary compiled as ``quadcosim build`` compiles it;
* the master's exchange engine (``cosim/master/engine.c``) in the C host ``engine_host.c``
  (which includes it), over the same C-law FMUs: a program of every operation kind (sets,
  step with FMI 3.0's flags, gets, the finiteness check, float and integer gathers) per step,
  one instance alone, then two in two threads at once, each with the digest of the run alone;
  under TSan, and under ASan + UBSan + LSan with the digest of the uninstrumented build.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest
from binary_sanitize_support import (
    BUILD,
    FLAGS,
    HERE,
    c_program,
    clean,
    lsan_crashed,
    once_more_if_lsan_crashed,
    reports,
    run,
    sanitizer_env,
)
from fmpy import read_model_description
from quadcosim.cosim.export import c_unit
from quadcosim.cosim.master import engine
from quadcosim.cosim.paths import ROOT

#: where the test suite builds the C-law FMUs (tests/fmu_shell/cunit/cunit_support.py)
FMU_DIRS = {"2.0": ROOT / "build" / "test-fmu" / "cunit2",
            "3.0": ROOT / "build" / "test-fmu" / "cunit3"}
MODELS = ["StandPD", "RaibertController"]
#: rounds of two instances at once after the first (each a whole life of 40 steps)
ROUNDS = 50


def c_unit_copy(model: str, version: str, kind: str) -> tuple[Path, Path, str]:
    """``(unzipped folder, MODEL.so, GUID)`` of the C-law FMU with its binary compiled again
    from its ``sources/`` with the sanitizers of ``kind`` (``thread``, ``address``, ``none``),
    once per content of the FMU."""
    fmu = c_unit.build_c_unit_fmu(model, FMU_DIRS[version], version)
    where = BUILD / f"cunit-{model}{version[0]}_{kind}"
    md = read_model_description(str(fmu))
    platform = c_unit.PLATFORMS[version]
    lib = where / "binaries" / platform / f"{md.coSimulation.modelIdentifier}.so"
    stamp = where / ".from"
    key = f"{fmu.stat().st_mtime_ns} {fmu.stat().st_size} {FLAGS[kind]}"
    if not (lib.exists() and stamp.exists() and stamp.read_text() == key):
        with zipfile.ZipFile(fmu) as z:
            z.extractall(where)
        extra = ["-g", "-fno-omit-frame-pointer", *FLAGS[kind]]
        if kind == "address":
            extra.append("-fno-sanitize-recover=all")
        c_unit.compile_binary(c_unit.c_compiler(), platform, extra, where / "sources",
                              md.coSimulation.modelIdentifier, where)
        stamp.write_text(key)
    return where, lib, md.guid


def config(where: Path, version: str, guid: str, path: Path, steps: int = 40) -> Path:
    """fmi_driver's CONFIG: the robot's coordinates, velocities and contacts in, the joint
    torques out (FMI 2.0: the first scalar of each array and its length; FMI 3.0: the
    array)."""
    md = read_model_description(str(where))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    first = (lambda n: vr[n]) if version == "3.0" else (lambda n: vr[f"{n}[1]"])
    lines = [f"guid {guid}", f"steps {steps}", "h 0.001", "category logStatusWarning",
             f"real_in {first('q')} 18 0.01", f"real_in {first('dq')} 18 0.02",
             f"bool_in {first('contact')} 4 1", f"real_out {first('T')} 12"]
    path.write_text("\n".join(lines) + "\n")
    return path


def driver(kind: str) -> Path:
    return c_program("fmi_driver", [HERE / "fmi_driver.c", HERE / "fmi_lib.c"], kind)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("model", MODELS)
def test_two_c_law_instances_in_two_threads_under_tsan(tsan, model, version, tmp_path):
    where, lib, guid = c_unit_copy(model, version, "thread")
    cfg = config(where, version, guid, tmp_path / "c.cfg")
    p = run([driver("thread"), "threads", lib, where / "resources", version[0], cfg, ROUNDS],
            600)
    clean(p)
    assert f"{ROUNDS + 1} rounds of two instances at once, each as alone" in p.stdout


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("model", MODELS)
def test_c_law_life_under_asan_and_lsan_is_bit_identical(asan, model, version, tmp_path):
    traces = {}
    for kind in ("address", "none"):
        where, lib, guid = c_unit_copy(model, version, kind)
        cfg = config(where, version, guid, tmp_path / f"{kind}.cfg")
        env = sanitizer_env()
        env["ASAN_OPTIONS"] += ":detect_leaks=1"
        env.pop("LSAN_OPTIONS")  # no suppressions: nothing here is the interpreter's
        p = run([driver(kind), "path", lib, where / "resources", version[0], cfg], 300, env)
        clean(p)
        traces[kind] = p.stdout
    assert traces["address"] == traces["none"]
    out = traces["none"]
    step = "fmi3DoStep -> 0" if version == "3.0" else "fmi2DoStep -> 0"
    assert out.count(step) == 40 + 20 + 1  # steps, replay from the middle, after reset
    torques = [v for line in out.splitlines() if line.startswith("  R")
               for v in line.split()[1:]]
    assert len(torques) == 12 * (40 + 20 + 1 + 2)  # and once in each initialization
    assert sum(float.fromhex(v) != 0.0 for v in torques) > len(torques) // 2  # the law acts


def test_thread_sanitizer_sees_a_race_in_a_c_law(tsan, tmp_path):
    """One C-law instance stepped from two threads at once (what FMI forbids) is reported:
    TSan sees into the law's binary."""
    where, lib, guid = c_unit_copy("StandPD", "2.0", "thread")
    cfg = config(where, "2.0", guid, tmp_path / "c.cfg")
    p = run([driver("thread"), "probe", lib, where / "resources", "2", cfg, "race"], 300)
    assert p.returncode != 0 and "ThreadSanitizer: data race" in p.stderr, reports(p)


# ------------------------------------------------------------------ the exchange engine
ENGINE_STEPS = 500


def engine_host(kind: str) -> Path:
    """``engine_host.c`` (with ``engine.c`` included) compiled with the sanitizers of
    ``kind``, again when either changes."""
    import hashlib
    import subprocess

    src = HERE / "engine_host.c"
    out = BUILD / f"engine_host_{kind}"
    key = hashlib.sha256(src.read_bytes() + engine.SOURCE.read_bytes()
                         + str(FLAGS[kind]).encode()).hexdigest()
    stamp = out.with_suffix(".stamp")
    if not (out.exists() and stamp.exists() and stamp.read_text() == key):
        BUILD.mkdir(parents=True, exist_ok=True)
        extra = ["-fno-sanitize-recover=all"] if kind == "address" else []
        cmd = [c_unit.c_compiler(), "-std=c99", "-g", "-O1", "-fno-omit-frame-pointer",
               *FLAGS[kind], *extra, "-Wall", "-Wextra", "-Werror", "-I",
               str(engine.SOURCE.parent), "-I", str(ROOT / "fmu_shell" / "include"), "-o",
               str(out), str(src), "-ldl", "-lpthread", "-lm"]
        p = subprocess.run(cmd, capture_output=True, text=True)
        assert p.returncode == 0, p.stderr[-3000:]
        stamp.write_text(key)
    return out


def engine_run(model: str, version: str, kind: str, env: dict | None = None):
    where, lib, guid = c_unit_copy(model, version, kind)
    vr = {v.name: v.valueReference for v in read_model_description(str(where)).modelVariables}
    first = (lambda n: vr[n]) if version == "3.0" else (lambda n: vr[f"{n}[1]"])
    p = run([engine_host(kind), lib, version[0], guid, first("q"), first("dq"),
             first("contact"), first("T"), ENGINE_STEPS], 300, env)
    clean(p)
    assert p.stdout.startswith(f"engine: {ENGINE_STEPS} steps, in blocks as by step, two "
                               "threads at once each as alone, digest "), p.stdout
    return p.stdout


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("model", MODELS)
def test_engine_from_two_threads_under_tsan(tsan, model, version):
    engine_run(model, version, "thread")


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_engine_under_asan_and_lsan_is_bit_identical(asan, version):
    env = sanitizer_env()
    env.pop("LSAN_OPTIONS")  # no suppressions: no interpreter here
    out = {kind: engine_run("RaibertController", version, kind, env)
           for kind in ("address", "none")}
    assert out["address"] == out["none"]


# ------------------------------------------------------------------ the C-law FMU tests
CUNIT = ROOT / "tests" / "fmu_shell" / "cunit"
#: the C-law FMU tests run on sanitized binaries: FMI calls legal and illegal, every variable,
#: FMU states saved, serialized, deserialized, restored and crafted, the laws bit for bit as
#: the recorded Python FMUs (through FMPy)
CUNIT_TESTS = ["test_cunit_calls.py", "test_cunit_state.py", "test_cunit_laws.py"]
CUNIT_MODELS = ["QcTestLaw", "StandPD", "RaibertController", "HopperController"]


def test_c_law_fmu_tests_on_sanitized_binaries(asan, monkeypatch):
    import sys

    import python_libs

    monkeypatch.syspath_prepend(str(CUNIT))
    import cunit_support
    flags = " ".join(["-g", "-fno-omit-frame-pointer", *FLAGS["address"],
                      "-fno-sanitize-recover=all"])
    monkeypatch.setenv(cunit_support.SANITIZE_ENV, flags)
    for model in CUNIT_MODELS:  # built here, outside the run with the ASan runtime
        for version in ("2.0", "3.0"):
            fmu = cunit_support.build(model, version)
            assert fmu.parent.name.endswith("-sanitized")
            with zipfile.ZipFile(fmu) as z:
                names = [n for n in z.namelist() if n.startswith("binaries/")
                         and n.endswith(".so")]
                binary = BUILD / f"needed-{model}{version[0]}.so"
                binary.write_bytes(z.read(names[0]))
            assert any("libasan" in n for n in cunit_support.elf_dynamic(binary)[0])
    import subprocess

    env = python_libs.preload_env({})
    p = once_more_if_lsan_crashed(lambda: subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--capture=sys",
         *[str(CUNIT / t) for t in CUNIT_TESTS]],
        capture_output=True, text=True, timeout=1200, env=env, cwd=str(ROOT)))
    clean(p)
    last = p.stdout.strip().splitlines()[-1]
    assert "failed" not in last and "error" not in last, p.stdout[-3000:]
    assert int(last.split(" passed")[0].split()[-1]) >= 100, last


def test_only_leak_sanitizers_own_crash_is_run_again():
    """A run is made once more only for LeakSanitizer's tracer crashing at exit; a leak, an
    ASan report, a second crash still fail."""
    import subprocess

    crash = ("Tracer caught signal 11: addr=0x1848 pc=0x7f1265ae80f0 sp=0x7f125a97ed10\n"
             "==10857==LeakSanitizer has encountered a fatal error.\n")
    leak = "==1==ERROR: LeakSanitizer: detected memory leaks\n"
    runs = [subprocess.CompletedProcess([], 23, "", crash),
            subprocess.CompletedProcess([], 0, "101 passed", "")]
    assert lsan_crashed(runs[0]) and not lsan_crashed(runs[1])
    assert not lsan_crashed(subprocess.CompletedProcess([], 23, "", crash + leak))
    assert not lsan_crashed(subprocess.CompletedProcess(
        [], 1, "", crash + "==1==ERROR: AddressSanitizer: heap-buffer-overflow\n"))
    made = iter(runs)
    assert once_more_if_lsan_crashed(lambda: next(made)).returncode == 0
    twice = iter([runs[0], runs[0]])
    assert once_more_if_lsan_crashed(lambda: next(twice)).returncode == 23
