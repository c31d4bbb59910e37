"""The C-law FMUs as files (cosim/export/c_unit.py, fmu_shell/cunit/, fmu_shell/include/):

* every FMU built this way passes FMPy's validation with no problem (FMI 2.0 and 3.0);
* its description says what the Python FMU it replaced said (names, causalities,
  variabilities, descriptions, start values, DefaultExperiment, no direct feedthrough; recorded
  in data/python_descriptions.json by record_python_fmus.py at 7c46d49), from the contract
  module, the law's C tables and its parameter file and schema, plus bounds and units from the
  schema, and the capabilities of the shell;
* its binary needs libc and libm only (ELF NEEDED, read here) and exports the FMI functions
  and nothing else;
* compiled again from its own ``sources/`` alone (buildDescription.xml / SourceFiles) it
  gives the same outputs;
* the shell compiles clean with -Wall -Wextra -Werror -pedantic -Wconversion against our FMI
  headers and against FMPy's copies of the standard's headers, also with a function prefix.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from cunit_support import DATA, elf_dynamic, unzip
from fmpy import read_model_description
from fmpy.model_description import read_build_description
from fmpy.validation import validate_fmu
from quadcosim.cosim.export import c_unit

MODELS = ("StandPD", "QcTestLaw")
VERSIONS = ("2.0", "3.0")
FMPY_HEADERS = Path(fmpy.__file__).parent / "c-code"
STRICT = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion")


@pytest.mark.parametrize("fmi_version", VERSIONS)
@pytest.mark.parametrize("model", MODELS)
def test_fmpy_validates_with_no_problem(cfmu, model, fmi_version):
    assert validate_fmu(str(cfmu(model, fmi_version))) == []


def _start(v):
    if v.start is None:
        return None
    if v.type in ("Real", "Float64"):
        return [float(x) for x in str(v.start).split()]
    return str(v.start)


@pytest.mark.parametrize("fmi_version", VERSIONS)
@pytest.mark.parametrize("model", sorted(c_unit.LAWS))
def test_description_matches_the_python_fmu(cfmu, model, fmi_version):
    c = read_model_description(str(cfmu(model, fmi_version)))
    py = json.loads((DATA / "python_descriptions.json").read_text())[f"{model} {fmi_version}"]

    def row(v):
        return [v.name, v.valueReference, v.type, v.causality, v.variability, v.initial,
                v.description, _start(v), [d.start for d in v.dimensions]
                if getattr(v, "dimensions", None) else None]

    assert [row(v) for v in c.modelVariables] == py["variables"]
    assert [c.modelName, c.description, c.author] == \
        [py["modelName"], py["description"], py["author"]]
    experiment = ("startTime", "stopTime", "stepSize", "tolerance")
    assert [getattr(c.defaultExperiment, a) for a in experiment] == py["defaultExperiment"]
    assert [[u.variable.name, u.dependencies] for u in c.outputs] == \
        [[name, []] for name, _ in py["outputs"]]
    cs = c.coSimulation
    assert cs.modelIdentifier == model
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert not cs.needsExecutionTool
    assert c.generationTool.startswith("quadcosim ") and "fmu_shell/cunit" in c.generationTool
    if model != "StandPD":
        return
    # what the Python FMU's description lacks: units and the schema's bounds
    by = {v.name: v for v in c.modelVariables}
    kp = by["gains.kp[1]" if fmi_version == "2.0" else "gains.kp"]
    assert (kp.unit, kp.min, kp.max) == ("N m/rad", "0", None)
    assert by["pose.joints[1]" if fmi_version == "2.0" else "pose.joints"].min is None
    assert {u.name for u in c.unitDefinitions} >= {"N m/rad", "N.m", "s", "rad", "m/s"}


def test_every_kind_of_parameter_in_the_description(cfmu):
    md2 = read_model_description(str(cfmu("QcTestLaw", "2.0")))
    v = {x.name: x for x in md2.modelVariables}
    assert (v["mode.gain_set"].type, v["mode.gain_set"].start) == ("String", "soft")
    assert (v["mode.enabled"].type, v["mode.enabled"].start) == ("Boolean", "true")
    assert (v["mode.period"].type, v["mode.period"].start, v["mode.period"].min) == \
        ("Integer", "3", "1")
    assert (v["limits.torque"].start, v["limits.torque"].min) == ("INF", "0")
    assert (v["phase"].type, v["phase"].variability) == ("Integer", "discrete")
    assert (v["u_des"].start, v["u_des"].unit) == ("0.25", "rad")
    md3 = read_model_description(str(cfmu("QcTestLaw", "3.0")))
    v3 = {x.name: x for x in md3.modelVariables}
    assert [d.start for d in v3["F"].dimensions] == [2]
    assert [d.start for d in v3["contact"].dimensions] == [1]
    assert v3["phase"].type == "Int64" and v3["time"].causality == "independent"
    assert v3["time"].valueReference == len(md3.modelVariables) - 1


@pytest.mark.parametrize("fmi_version", VERSIONS)
@pytest.mark.parametrize("model", MODELS)
def test_binary_needs_libc_and_libm_only_and_exports_fmi_only(cdir, model, fmi_version):
    d = cdir(model, fmi_version)
    libs = sorted((d / "binaries").rglob("*.so"))
    assert [p.relative_to(d).as_posix() for p in libs] == \
        [f"binaries/{c_unit.PLATFORMS[fmi_version]}/{model}.so"]
    needed, exported = elf_dynamic(libs[0])
    assert set(needed) <= {"libc.so.6", "libm.so.6"} and "libc.so.6" in needed, needed
    prefix = f"fmi{fmi_version[0]}"
    assert exported and all(s.startswith(prefix) for s in exported), exported
    for must in ("Instantiate" if fmi_version == "2.0" else "InstantiateCoSimulation",
                 "DoStep", "GetFMU" + ("state" if fmi_version == "2.0" else "State")):
        assert prefix + must in exported
    if shutil.which("readelf"):  # the same answer from binutils
        out = subprocess.run(["readelf", "-d", str(libs[0])], capture_output=True, text=True,
                             check=True).stdout
        assert sorted(needed) == sorted(
            line.split("[")[1].rstrip("]") for line in out.splitlines() if "(NEEDED)" in line)


def _compile_from_sources(d: Path, fmi_version: str, tmp: Path) -> Path:
    """The FMU's binary again, from its sources/ only, as another machine would build it."""
    md = read_model_description(str(d))
    if fmi_version == "3.0":
        (config,) = read_build_description(str(d))
        (files,) = config.sourceFileSets
        sources, includes = files.sourceFiles, files.includeDirectories
    else:
        sources, includes = md.buildConfigurations[0].sourceFileSets[0].sourceFiles, []
    lib = tmp / f"{md.coSimulation.modelIdentifier}.so"
    cmd = [c_unit.c_compiler(), "-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared",
           "-fvisibility=hidden", *(f"-I{d / 'sources' / i}" for i in includes), "-o", str(lib),
           *(str(d / "sources" / s) for s in sources), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True)
    return lib


@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_compiled_from_its_sources_alone_gives_the_same_outputs(cfmu, fmi_version, tmp_path):
    fmu = cfmu("QcTestLaw", fmi_version)
    d = unzip(fmu, tmp_path / "fmu")
    src_only = tmp_path / "only"
    shutil.copytree(d / "sources", src_only / "sources")
    shutil.copy(d / "modelDescription.xml", src_only)
    lib = _compile_from_sources(src_only, fmi_version, tmp_path)
    platform = c_unit.PLATFORMS[fmi_version]
    (src_only / "binaries" / platform).mkdir(parents=True)
    shutil.copy(lib, src_only / "binaries" / platform / lib.name)
    signals = np.zeros(41, dtype=[("time", float), ("q[1]" if fmi_version == "2.0" else "q",
                                                    float, (2,) if fmi_version == "3.0" else ())])
    signals["time"] = np.linspace(0, 0.04, 41)
    signals[signals.dtype.names[1]] = (np.sin(40 * signals["time"])[:, None]
                                       if fmi_version == "3.0" else np.sin(40 * signals["time"]))
    kw = {"stop_time": 0.04, "step_size": 1e-3, "output_interval": 1e-3, "input": signals}
    a = fmpy.simulate_fmu(str(d), **kw)
    b = fmpy.simulate_fmu(str(src_only), **kw)
    assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    assert np.abs(a["T"] if fmi_version == "3.0" else a["T[1]"]).max() > 0


def test_sources_are_listed_for_both_standards(cfmu):
    md2 = read_model_description(str(cfmu("StandPD", "2.0")))
    listed2 = md2.buildConfigurations[0].sourceFileSets[0].sourceFiles
    (config,) = read_build_description(str(cfmu("StandPD", "3.0")))
    listed3 = config.sourceFileSets[0].sourceFiles
    for listed, fmu, api in ((listed2, cfmu("StandPD", "2.0"), "fmi2.c"),
                             (listed3, cfmu("StandPD", "3.0"), "fmi3.c")):
        with zipfile.ZipFile(fmu) as z:
            c_files = sorted(n.removeprefix("sources/") for n in z.namelist()
                             if n.startswith("sources/") and n.endswith(".c"))
        assert sorted(listed) == c_files
        assert {api, "unit.c", "layout.c", "standpd.c", "qc_unit_config.c"} <= set(listed)


# ----------------------------------------------------------------------------- strict C


def _strict(sources: Path, include: Path, files: list[str], *defines: str) -> None:
    for f in files:
        p = subprocess.run([c_unit.c_compiler(), *STRICT, "-fsyntax-only", *defines,
                            "-I", str(sources), "-I", str(include), str(sources / f)],
                           capture_output=True, text=True)
        assert p.returncode == 0, f"{f} against {include}:\n{p.stderr}"


@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_shell_compiles_strictly_against_our_and_the_standards_headers(cfmu, fmi_version,
                                                                        tmp_path):
    d = unzip(cfmu("QcTestLaw", fmi_version), tmp_path / "fmu")
    ours = tmp_path / "ours"
    ours.mkdir()
    shell = ["unit.c", "layout.c", c_unit.API_FILES[fmi_version][0], c_unit.CONFIG_FILE]
    plain = tmp_path / "plain"  # the shell without the FMI headers it ships
    plain.mkdir()
    for f in (d / "sources").iterdir():
        if not f.name.startswith("fmi") or f.suffix == ".c":
            shutil.copy(f, plain)
    _strict(plain, c_unit.FMI_INCLUDE, shell)
    _strict(plain, FMPY_HEADERS, shell)
    # the standard's naming scheme: a prefix for static linking, the same code
    prefix = f"-DFMI{fmi_version[0]}_FUNCTION_PREFIX=QcTestLaw_"
    _strict(plain, c_unit.FMI_INCLUDE, shell[2:3], prefix)
    _strict(plain, FMPY_HEADERS, shell[2:3], prefix)
    # and the describe program
    p = subprocess.run([c_unit.c_compiler(), *STRICT, "-fsyntax-only",
                        "-DQC_LAW_GETTER=qc_test_law", "-I", str(c_unit.LAW_DIR),
                        "-I", str(c_unit.FMI_INCLUDE), str(c_unit.SHELL_DIR / "describe.c")],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr


def test_prefixed_build_exports_prefixed_names(cdir, tmp_path):
    d = cdir("QcTestLaw", "2.0")
    lib = tmp_path / "prefixed.so"
    subprocess.run([c_unit.c_compiler(), *c_unit.CFLAGS, *c_unit.LIB_FLAGS,
                    "-DFMI2_FUNCTION_PREFIX=QcTestLaw_", "-DFMI2_Export=__attribute__"
                    "((visibility(\"default\")))", "-o", str(lib),
                    *map(str, sorted((d / "sources").glob("*.c"))), "-lm"],
                   check=True, capture_output=True)
    _, exported = elf_dynamic(lib)
    assert "QcTestLaw_fmi2DoStep" in exported and "fmi2DoStep" not in exported


def test_law_that_disagrees_with_its_contract_or_schema_is_refused(tmp_path):
    import dataclasses

    import qc_test_law

    law = qc_test_law.LAW
    no_command = dataclasses.replace(law, contract=dataclasses.replace(law.contract,
                                                                       commands=()))
    with pytest.raises(c_unit.CUnitError, match=r"commands \['u_des'\] are not commands of the "
                       r"qc_test contract, which has \[\]"):
        c_unit.build_c_unit_fmu("QcTestLaw", tmp_path, law=no_command)
    other_robot = dataclasses.replace(law, contract=None)  # sizes of no robot of ours
    with pytest.raises(c_unit.CUnitError, match=r"q\[1\.\.2\], contact\[1\.\.1\], T\[1\.\.2\] is "
                       r"no robot's contract \(docs/contract.md\); known: quadruped: q\[1\.\.18\]"):
        c_unit.build_c_unit_fmu("QcTestLaw", tmp_path, law=other_robot)
    bad_file = tmp_path / "bad.toml"
    bad_file.write_text(law.parameters.read_text().replace("d = { value = 0.5",
                                                           "d = { value = -0.5"))
    with pytest.raises(c_unit.CUnitError, match=r"gains\.d = -0\.5: expected a finite number "
                       r">= 0"):
        c_unit.build_c_unit_fmu("QcTestLaw", tmp_path,
                                law=dataclasses.replace(law, parameters=bad_file))
    with pytest.raises(c_unit.CUnitError, match="unknown C law 'Nope'"):
        c_unit.build_c_unit_fmu("Nope", tmp_path)


def test_second_build_is_skipped_and_the_same(cfmu, tmp_path):
    import qc_test_law

    a = c_unit.build_c_unit_fmu("QcTestLaw", tmp_path, law=qc_test_law.LAW)
    stamp = a.stat().st_mtime_ns
    assert c_unit.build_c_unit_fmu("QcTestLaw", tmp_path, law=qc_test_law.LAW).stat() \
        .st_mtime_ns == stamp
    with zipfile.ZipFile(a) as z1, zipfile.ZipFile(cfmu("QcTestLaw", "2.0")) as z2:
        assert z1.read("modelDescription.xml") == z2.read("modelDescription.xml")


# ----------------------------------------------------------------------------- quadcosim build


def test_quadcosim_build_makes_the_controllers_from_c_and_names_what_it_skips(
        monkeypatch, tmp_path, capsys, caplog):
    """`quadcosim build` builds the controller FMUs from their C laws with a binary for every
    platform this machine has a compiler for; without the cross compilers it makes the native
    binary, warns, and prints which platform it left out and which Debian package brings its
    compiler; each FMU's line gives its size and platforms."""
    import argparse
    import logging

    from quadcosim.cosim.cli import commands
    from quadcosim.cosim.export import builder, toolchains

    native = toolchains.target("x86_64-linux")
    monkeypatch.setattr(toolchains.Target, "compiler",
                        lambda self: shutil.which("gcc") if self.name == native.name else None)
    monkeypatch.setattr(commands, "FMU_SPECS", {"standpd": builder.FMU_SPECS["standpd"]})
    args = argparse.Namespace(out=tmp_path / "fmu", out3=tmp_path / "fmu3", fmi="both",
                              force=False)
    with caplog.at_level(logging.WARNING, logger="quadcosim.cosim.export.builder"):
        assert commands.cmd_build(args) == 0
    out = capsys.readouterr().out.splitlines()
    fmu2, fmu3 = tmp_path / "fmu" / "StandPD.fmu", tmp_path / "fmu3" / "StandPD.fmu"
    size2 = f"{fmu2.stat().st_size / 1000:.1f}"
    assert out[0].split() == ["standpd", "FMI", "2.0", str(fmu2), size2, "kB", "linux64", "(C)"]
    assert out[1] == ("FMI 2.0: no binary for x86_64-windows: no x86_64-w64-mingw32-gcc "
                      "(apt-get install gcc-mingw-w64-x86-64)")
    assert out[2].split()[:3] == ["standpd", "FMI", "3.0"] and out[2].endswith("x86_64-linux (C)")
    assert out[3:] == ["FMI 3.0: no binary for aarch64-linux: no aarch64-linux-gnu-gcc (apt-get "
                       "install gcc-aarch64-linux-gnu libc6-dev-arm64-cross)",
                       "FMI 3.0: no binary for x86_64-windows: no x86_64-w64-mingw32-gcc "
                       "(apt-get install gcc-mingw-w64-x86-64)"]
    for fmu, folder in ((fmu2, "linux64"), (fmu3, "x86_64-linux")):
        with zipfile.ZipFile(fmu) as z:
            assert sorted(n for n in z.namelist() if n.startswith("binaries/")) == \
                [f"binaries/{folder}/StandPD.so"]
    assert any("StandPD (FMI 3.0): no binary for aarch64-linux" in r.getMessage()
               and r.levelno == logging.WARNING for r in caplog.records)
