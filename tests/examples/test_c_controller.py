"""examples/c_controller/: a user's controller in C (``joint_pd.c`` on controller/c/qc_law.h,
its parameters in ``joint_pd.toml``), built with the one documented command ``quadcosim
build-unit examples/c_controller/joint_pd.c``: an FMU without Python that validates as a
controller and holds the stand exactly as StandPD does (the same law); and the errors a wrong
law or parameter file gets, one line each."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.util import read_csv
from quadcosim.cosim.export import c_unit, toolchains
from quadcosim.cosim.paths import ROOT

EXAMPLE = ROOT / "examples" / "c_controller"


def quadcosim(*args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadcosim", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """The documented command, run in a scratch folder (its build/units/ is the default)."""
    if not toolchains.unit_targets("2.0")[0]:
        pytest.skip("no C compiler")
    from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu

    build_fmu(FMU_SPECS["standpd"])  # the stand system's controller, to compare with
    where = tmp_path_factory.mktemp("c_example")
    p = quadcosim("build-unit", str(EXAMPLE / "joint_pd.c"), cwd=where)
    assert p.returncode == 0, p.stderr
    return where / "build" / "units" / "CJointPD.fmu", p


def test_one_command_builds_an_fmu_without_python(built):
    fmu, p = built
    lines = p.stdout.splitlines()
    assert lines[0].split() == ["FMI", "2.0", "build/units/CJointPD.fmu"]
    platforms = sorted(t.folder("2.0") for t in toolchains.targets("2.0"))
    assert lines[1].split()[2:] == [*", ".join(platforms).split(), "(C)"]
    assert lines[2:] == [f"FMI 2.0: no binary for {s}" for s in toolchains.skipped("2.0")]
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
    assert not [n for n in names if n.startswith("resources/")]  # no Python, no python.cfg
    assert sorted({n.split("/")[1] for n in names if n.startswith("binaries/")}) == \
        sorted(platforms)
    assert {"sources/joint_pd.c", "sources/qc_law.h", "sources/unit.c"} <= set(names)
    md = read_model_description(str(fmu))
    v = {x.name: x for x in md.modelVariables}
    assert (md.modelName, md.description) == ("CJointPD", "Joint PD that holds the nominal "
                                                          "stand (example of a controller in C)")
    # parameters from joint_pd.toml: start, unit, doc, min; contract and commands from
    # params/contract.py
    kp = v["gains.kp"]
    assert (kp.start, kp.unit, kp.min, kp.causality) == ("100", "N m/rad", "0", "parameter")
    assert kp.description == "joint stiffness, every joint"
    assert v["pose.joints[2]"].start == "-0.6" and v["pose.joints[2]"].unit == "rad"
    assert v["vx_des"].description.startswith("desired forward velocity of the CoM")
    assert v["T[12]"].causality == "output" and v["T[12]"].unit == "N.m"


def test_it_validates_as_a_controller_and_holds_the_stand_as_standpd(built, plant_fmu,
                                                                      tmp_path):
    fmu, _ = built
    p = quadcosim("validate", str(fmu), "--role", "controller", cwd=ROOT)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "meets the controller contract" in p.stdout
    runs = {}
    for name, extra in (("mine", ["--controller", str(fmu)]), ("standpd", [])):
        out = tmp_path / name
        p = quadcosim("run", "--system", "stand", *extra, "--stop-time", "0.3", "--no-plots",
                      "--progress", "never", "--out", str(out), cwd=ROOT)
        assert p.returncode == 0, p.stderr
        runs[name] = read_csv(out / "results.csv")
    # the same joint PD (kp 100, kd 2, the nominal stand) sampled at every 1 ms step; StandPD's
    # torque limit of 60 N m is never reached standing: the same torques and motion, bit for bit
    for col in [f"T[{i}]" for i in range(1, 13)] + [f"q[{i}]" for i in range(1, 19)]:
        assert np.array_equal(runs["mine"][col], runs["standpd"][col]), col
    assert 0.36 < runs["mine"]["q[3]"][-1] < 0.38


def test_the_example_compiles_strictly(tmp_path):
    cmd = [c_unit.c_compiler(), "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
           "-Wconversion", "-fsyntax-only", "-I", str(c_unit.LAW_DIR),
           str(EXAMPLE / "joint_pd.c")]
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr


def _copy(tmp_path: Path) -> Path:
    law = tmp_path / "law"
    shutil.copytree(EXAMPLE, law)
    return law


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: (d / "joint_pd.toml").unlink(),
     r"CJointPD: its parameter file .*joint_pd.toml is missing"),
    (lambda d: (d / "joint_pd.toml").write_text((d / "joint_pd.toml").read_text().replace(
        "kd = {", "kdd = {")), r"gains\.kdd is no parameter of the law CJointPD \(joint_pd.c\)"),
    (lambda d: (d / "joint_pd.toml").write_text((d / "joint_pd.toml").read_text().replace(
        "value = 2.0", "value = -2.0")), r"gains\.kd = -2\.0: expected >= 0\.0 \(its min/max\)"),
    (lambda d: (d / "joint_pd.toml").write_text((d / "joint_pd.toml").read_text().replace(
        'value = 100.0, unit = "N m/rad"', 'value = "stiff", unit = "N m/rad"')),
     r"gains\.kp = 'stiff': expected a finite number"),
    (lambda d: (d / "joint_pd.c").write_text((d / "joint_pd.c").read_text().replace(
        "const QcLaw *c_joint_pd_law(void)", "static const QcLaw *hidden(void)")),
     r"expected one function defined as `const QcLaw \*NAME\(void\) \{ \.\.\. \}`"),
    (lambda d: (d / "joint_pd.c").write_text((d / "joint_pd.c").read_text().replace(
        "torque[j] = s->p.kp", "torque[j] = s->p.kpp")), r"compiling the describe program"),
])
def test_a_wrong_law_or_parameter_file_is_refused_in_one_line(tmp_path, edit, message):
    import re

    law = _copy(tmp_path)
    edit(law)
    p = quadcosim("build-unit", str(law / "joint_pd.c"), "--out", str(tmp_path / "units"),
                  cwd=tmp_path)
    assert p.returncode != 0 and not (tmp_path / "units" / "CJointPD.fmu").exists()
    assert re.search(message, p.stderr), p.stderr
    if "compiling" not in message:  # a compile error brings the compiler's lines
        assert len(p.stderr.strip().splitlines()) == 1, p.stderr
