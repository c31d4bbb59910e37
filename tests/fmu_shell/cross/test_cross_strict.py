"""The strict test FMUs (``tests/fmus/qc_strict.c``, FMI 2.0; ``qc_strict3.c``, FMI 3.0) built
for x86-64 Linux, aarch64 Linux and 64-bit Windows with :mod:`cosim.export.toolchains`, run by
the portable hosts (``tests/fmus/hosts/``) natively, under qemu-aarch64 and under wine: every
output at every step must be the same double, bit for bit, as the x86-64 build's.

That holds because these FMUs only add and multiply (no libm call on the path of a value) and
every build has ``-ffp-contract=off`` (aarch64's GCC would otherwise fuse ``x + h*(u + k)``
into one rounding). Their trace (``QC_STRICT_TRACE``) must show no illegal call from our hosts.

The binaries' imports and exports are read from their headers (:mod:`cosim.export.linkage`):
libc (and libm) only on Linux, KERNEL32 and msvcrt on Windows, and only FMI functions
exported, the same set on every platform.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import pytest
from cross_tools import (
    CROSS,
    FMI_HEADERS,
    NATIVE,
    Runner,
    f32,
    f64,
    need,
    need_target,
    read_output,
    text,
)
from fmus.qc_strict import VARIANTS, compile_flags, illegal_calls, model_description
from fmus.qc_strict3 import SOURCE as SOURCE3
from fmus.qc_strict3 import TOKEN as TOKEN3
from fmus.qc_strict3 import VR as VR3
from fmus.qc_strict3 import model_description as model_description3
from quadcosim.cosim.export import toolchains
from quadcosim.cosim.export.linkage import allowed_imports, read_binary
from quadcosim.cosim.export.toolchains import Target

SOURCE2 = Path(__file__).parents[2] / "fmus" / "qc_strict.c"
ALL = [NATIVE, *CROSS]
STEPS = 200
H = 0.01


def guid(variant: str) -> str:
    return "{qc-cross-" + variant + "}"


def folder2(t: Target) -> str:
    """FMI 2.0 folder of a target: FMI 2.0 names no ARM one, the hosts look in aarch64-linux."""
    return t.fmi2_folder or t.name


@pytest.fixture(scope="module")
def strict_dirs(tmp_path_factory) -> Callable[[str, str], Path]:
    """``fmu_dir(variant, target)``: the extracted strict FMU ``variant`` (QcStrict...,
    QcStrict3) with the binary of ``target`` added to its ``binaries/`` (built once)."""
    root = tmp_path_factory.mktemp("strict-cross")
    built: set[tuple[str, str]] = set()

    def get(variant: str, target: str) -> Path:
        fmu = root / variant
        if (variant, target) in built:
            return fmu
        t = need_target(target, run=False)
        (fmu / "resources").mkdir(parents=True, exist_ok=True)
        if variant == "QcStrict3":
            (fmu / "modelDescription.xml").write_text(model_description3(TOKEN3))
            out = fmu / "binaries" / t.folder("3.0") / f"QcStrict3{t.shared_suffix}"
            t.compile([SOURCE3], [FMI_HEADERS], {}, out,
                      extra_flags=["-Wall", "-Wno-unused-parameter"])
        else:
            (fmu / "modelDescription.xml").write_text(model_description(variant, guid(variant)))
            out = fmu / "binaries" / folder2(t) / f"{variant}{t.shared_suffix}"
            t.compile([SOURCE2], [FMI_HEADERS],
                      compile_flags(variant, guid(variant)), out,
                      extra_flags=["-Wall"])
        built.add((variant, target))
        return fmu

    return get


# ------------------------------------------------------------------ the scripts


def script2(variant: str, terminate_at: float | None = None) -> str:
    """200 steps of QcStrict*: every input type changes at every step."""
    lines = [f"model {variant}", f"guid {guid(variant)}", "instance qc", "logging 1",
             "start 0", "stop 2.5", "tolerance 1e-6", f"step {f64(H)}",
             f"param R 4 {f64(1.7)}", "param S 32 p:"]
    if terminate_at is not None:
        lines.append(f"param R 6 {f64(terminate_at)}")
    lines += [f"init R 0 {f64(0.3)}", f"init R 5 {f64(0.25)}", "init I 10 7", "init I 40 2",
              "input R 0 5", "input I 10 40", "input B 20", "input S 30",
              "output R 1 2 3", "output I 11 12", "output B 21", "output S 31", "output I 41"]
    for i in range(STEPS):
        u = math.sin(0.37 * i) * 1.7 + 1e-3 * math.sqrt(i)
        lines.append(f"row {f64(u)} {f64(0.01 * i + 1 / 3)} {3 * i - 4} {1 + i % 3} {i % 2} "
                     f"{text('step ' + str(i) + ' %')}")
    return "\n".join(lines) + "\n"


def script3() -> str:
    """200 steps of QcStrict3: Float64 to UInt64, Boolean, String and a Float64[3] array."""
    v = VR3
    lines = ["model QcStrict3", f"token {TOKEN3}", "instance qc3", "logging 1", "start 0",
             "stop 2.5", f"step {f64(H)}", f"param F64 {v['gain']} {f64(2.5)}",
             f"init F64 {v['u']} {f64(-0.75)}", f"init F64 {v['k']} {f64(0.125)}",
             f"input F64 {v['u']} {v['k']} {v['a']}:3",
             f"input F32 {v['uFloat32']}", f"input I8 {v['uInt8']}", f"input U8 {v['uUInt8']}",
             f"input I16 {v['uInt16']}", f"input U16 {v['uUInt16']}", f"input I32 {v['uInt32']}",
             f"input U32 {v['uUInt32']}", f"input I64 {v['uInt64']}",
             f"input U64 {v['uUInt64']}", f"input B {v['uBoolean']}",
             f"input S {v['uString']}",
             f"output F64 {v['y']} {v['x']} {v['ya']}:3", f"output F32 {v['yFloat32']}",
             f"output I8 {v['yInt8']}", f"output U8 {v['yUInt8']}", f"output I16 {v['yInt16']}",
             f"output U16 {v['yUInt16']}", f"output I32 {v['yInt32']} {v['steps']}",
             f"output U32 {v['yUInt32']}", f"output I64 {v['yInt64']}",
             f"output U64 {v['yUInt64']}", f"output B {v['yBoolean']}",
             f"output S {v['yString']}"]
    for i in range(STEPS):
        u = math.cos(0.21 * i) * 3.1 - 1e-4 * i * i
        a = [math.sin(i + j) / (1 + j) for j in range(3)]
        lines.append(" ".join([
            "row", f64(u), f64(1 / (i + 7)), *map(f64, a), f32(u / 3),
            str(i % 200 - 100), str(i % 250), str(300 * i - 30000), str(300 * i),
            str(-(2**31) + 10**7 * i), str(2**32 - 2 - 10**7 * i),
            str(-(2**63) + 2**40 * i), str(2**64 - 2 - 2**40 * i), str((i % 3 == 0 and 1) or 0),
            text(f"s{i}")]))
    return "\n".join(lines) + "\n"


def run_host(runner: Runner, host, target: str, fmi_version: str, fmu: Path, script: Path,
             out: Path, trace: Path | None = None):
    t = need_target(target)
    exe = host(target, fmi_version)
    args = [fmu, script, out]
    if fmi_version == "2.0":
        args.append(folder2(t))
    env = {"QC_STRICT_TRACE": Runner.path(t, trace)} if trace else None
    return runner.run(t, exe, args, paths=(0, 1, 2), env=env)


@pytest.fixture(scope="module")
def reference(runner, host, strict_dirs, tmp_path_factory) -> Callable[[str, Path], Path]:
    """``reference(variant, script)``: the x86-64 build's output of ``script`` (run once),
    its trace beside it (``.trace``)."""
    root = tmp_path_factory.mktemp("strict-reference")
    done: dict[tuple[str, str], Path] = {}

    def get(variant: str, script: Path) -> Path:
        key = (variant, script.name)
        if key not in done:
            out = root / f"{variant}-{script.stem}.out"
            version = "3.0" if variant == "QcStrict3" else "2.0"
            p = run_host(runner, host, NATIVE, version, strict_dirs(variant, NATIVE), script,
                         out, out.with_suffix(".trace"))
            assert p.returncode == 0, p.stderr
            done[key] = out
        return done[key]

    return get


def trace_lines(path: Path) -> list[str]:
    """The trace's lines, line ends of either kind (the FMU writes CRLF on Windows)."""
    return path.read_bytes().decode().replace("\r\n", "\n").splitlines()


def same_trace(trace: Path, ref: Path, fmu: Path, ref_fmu: Path, windows: bool) -> None:
    """The trace is the reference's, bit for bit, but for the resource location's folder."""
    ours, theirs = trace_lines(trace), trace_lines(ref)
    uri = "file:///Z:" + str(fmu / "resources") if windows else (fmu / "resources").as_uri()
    assert f" resourceLocation={uri} " in ours[0]
    assert ours[0].replace(uri, "") == theirs[0].replace((ref_fmu / "resources").as_uri(), "")
    assert ours[1:] == theirs[1:]


# ------------------------------------------------------------------ toolchains, no emulator


def test_toolchain_table():
    assert [t.name for t in toolchains.targets("2.0", only_available=False)] == [
        "x86_64-linux", "x86_64-windows"]
    assert [t.name for t in toolchains.targets("3.0", only_available=False)] == [
        "x86_64-linux", "aarch64-linux", "x86_64-windows"]
    assert toolchains.target("win64") is toolchains.target("x86_64-windows")
    assert toolchains.target("linux64").folder("2.0") == "linux64"
    with pytest.raises(ValueError, match=r"FMI 2\.0 has no binaries folder"):
        toolchains.target("aarch64-linux").folder("2.0")
    for t in toolchains.ALL_TARGETS:
        assert t.flags()[:3] == ["-std=c99", "-O2", "-ffp-contract=off"]
    assert "-static-libgcc" in toolchains.target("win64").flags()
    assert "-fvisibility=hidden" in toolchains.target("linux64").flags()


def test_missing_compiler_is_skipped_with_its_package(tmp_path):
    ghost = Target(name="x86_64-linux", fmi2_folder="linux64", compilers=("no-such-gcc-xyz",),
                   packages=("gcc-xyz",), shared_suffix=".so", exe_suffix="",
                   shared_flags=(), program_flags=())
    assert not ghost.available()
    assert ghost.missing() == "x86_64-linux: no no-such-gcc-xyz (apt-get install gcc-xyz)"
    with pytest.raises(toolchains.CompileError, match="apt-get install gcc-xyz"):
        ghost.compile([SOURCE2], [], {}, tmp_path / "x.so")
    original = toolchains.ALL_TARGETS
    try:
        toolchains.ALL_TARGETS = (original[0],
                                  replace(ghost, name="aarch64-linux", fmi2_folder=None))
        report = toolchains.build_binaries(
            "3.0", [SOURCE3], [FMI_HEADERS], {}, tmp_path / "fmu", "QcStrict3",
            extra_flags=["-Wno-unused-parameter"])
    finally:
        toolchains.ALL_TARGETS = original
    if original[0].available():
        assert list(report.built) == ["x86_64-linux"]
        assert report.built["x86_64-linux"].is_file()
    assert report.skipped == ["aarch64-linux: no no-such-gcc-xyz (apt-get install gcc-xyz)"]


def test_missing_tool_fails_in_ci_and_skips_elsewhere(monkeypatch):
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true but no-such-tool"):
        need(False, "no-such-tool")
    monkeypatch.setenv("CI", "false")
    with pytest.raises(pytest.skip.Exception, match="no-such-tool"):
        need(False, "no-such-tool")
    need(True, "never said")


@pytest.mark.parametrize("target", ALL)
def test_exports_list_decides_what_a_library_exports(tmp_path, target):
    t = need_target(target, run=False)
    src = tmp_path / "two.c"
    src.write_text("int qc_a(void);\nint qc_b(void);\nint qc_a(void) { return 1; }\n"
                   "int qc_b(void) { return qc_a() + 1; }\n")
    lib = t.compile([src], [], {}, tmp_path / f"two{t.shared_suffix}", exports=["qc_a"])
    assert read_binary(lib).exports == ["qc_a"]
    every = t.compile([src], [], {}, tmp_path / f"every{t.shared_suffix}")
    assert read_binary(every).exports == []  # no export macro: nothing (hidden / excluded)


# ------------------------------------------------------------------ bit identity


@pytest.mark.parametrize("variant", sorted(VARIANTS))
@pytest.mark.parametrize("target", CROSS)
def test_strict2_bit_identical_to_x86_64(runner, host, strict_dirs, reference, tmp_path,
                                         target, variant):
    script = tmp_path / f"{variant}.script"
    terminate = 1.505 if variant == "QcStrictDelayed" else None  # the discard path too
    script.write_text(script2(variant, terminate))
    ref = reference(variant, script)
    out, trace = tmp_path / "out.txt", tmp_path / "trace.txt"
    p = run_host(runner, host, target, "2.0", strict_dirs(variant, target), script, out, trace)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == f"fmi2_host: {variant}, {151 if terminate else STEPS} steps"
    assert out.read_bytes() == ref.read_bytes()
    columns, rows = read_output(out)
    assert columns == ["t", "R:1", "R:2", "R:3", "I:11", "I:12", "B:21", "S:31", "I:41"]
    if terminate:
        assert rows[-1][0] == "discard" and len(rows) == 152
    else:
        assert len(rows) == STEPS + 1 and rows[-1][5] == str(STEPS)
    assert rows[3][7] == "p:step%202%20%25"  # the string round trip, escapes included
    assert illegal_calls(trace) == []
    assert sum(1 for line in trace_lines(trace) if " fmi2DoStep " in line) == (
        151 if terminate else STEPS)
    # every value the FMU printed into its trace (%.17g of its own C library) is the same
    same_trace(trace, ref.with_suffix(".trace"), strict_dirs(variant, target),
               strict_dirs(variant, NATIVE), target == "x86_64-windows")


@pytest.mark.parametrize("target", CROSS)
def test_strict3_bit_identical_to_x86_64(runner, host, strict_dirs, reference, tmp_path,
                                         target):
    script = tmp_path / "strict3.script"
    script.write_text(script3())
    ref = reference("QcStrict3", script)
    out, trace = tmp_path / "out.txt", tmp_path / "trace.txt"
    p = run_host(runner, host, target, "3.0", strict_dirs("QcStrict3", target), script, out,
                 trace)
    assert p.returncode == 0, p.stderr
    assert out.read_bytes() == ref.read_bytes()
    columns, rows = read_output(out)
    assert len(rows) == STEPS + 1 and len(rows[0]) == len(columns) + 2  # ya: 3 columns
    assert illegal_calls(trace) == []
    assert trace_lines(trace)[1:] == trace_lines(ref.with_suffix(".trace"))[1:]


# ------------------------------------------------------------------ failures are reported


@pytest.mark.parametrize("target", ALL)
def test_host_reports_a_refused_instantiation(runner, host, strict_dirs, tmp_path, target):
    script = tmp_path / "bad.script"
    script.write_text(script2("QcStrict").replace(guid("QcStrict"), "{wrong}"))
    p = run_host(runner, host, target, "2.0", strict_dirs("QcStrict", target), script,
                 tmp_path / "out.txt")
    assert p.returncode == 2
    assert p.stderr.strip().splitlines()[-1].startswith(
        "fmi2_host: fmi2Instantiate of ") and p.stderr.strip().endswith("returned NULL")
    assert "illegal call: fmi2Instantiate" in p.stderr  # the FMU's log through our logger


@pytest.mark.parametrize("target", ALL)
def test_host_reports_a_missing_binary(runner, host, tmp_path, target):
    (tmp_path / "empty").mkdir()
    script = tmp_path / "s.script"
    script.write_text("model Nothing\ntoken {t}\n")
    p = run_host(runner, host, target, "3.0", tmp_path / "empty", script, tmp_path / "o.txt")
    assert p.returncode == 2
    assert p.stderr.startswith("fmi3_host: cannot load ") and "Nothing" in p.stderr


# ------------------------------------------------------------------ imports and exports


@pytest.mark.parametrize("target", ALL)
def test_binaries_import_only_the_c_runtime(host, strict_dirs, target):
    t = need_target(target, run=False)
    libs = {
        "QcStrict": strict_dirs("QcStrict", target) / "binaries" / folder2(t)
        / f"QcStrict{t.shared_suffix}",
        "QcStrict3": strict_dirs("QcStrict3", target) / "binaries" / t.folder("3.0")
        / f"QcStrict3{t.shared_suffix}",
        "fmi2_host": host(target, "2.0"), "fmi3_host": host(target, "3.0")}
    machine = target.split("-")[0]
    for name, path in libs.items():
        link = read_binary(path)
        assert (link.format, link.machine) == ("pe" if t.windows else "elf", machine), name
        assert allowed_imports(link) == [], f"{name}: {link.needed}"
        if t.windows:
            assert {n.lower() for n in link.needed} == {"kernel32.dll", "msvcrt.dll"}, name
        else:
            assert "libc.so.6" in link.needed and len(link.needed) <= 2, name
        if name.startswith("QcStrict"):
            prefix = "fmi3" if name == "QcStrict3" else "fmi2"
            assert link.exports and all(e.startswith(prefix) for e in link.exports), (
                name, [e for e in link.exports if not e.startswith(prefix)])
            assert len(link.exports) == (34 if prefix == "fmi2" else 75), name
