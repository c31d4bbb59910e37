"""Isolated FMUs: each build's project code under a package name of its own
(``cosim/export/isolate.py``), so that FMUs loaded into one process never share project code.

Three real FMUs: the project's plant (A, gravity 9.81 m/s^2), a plant built with the project's
builder from a copy of ``plant/`` and ``params/`` whose ``params/mech.toml`` says gravity
3.71 m/s^2 (B, one constant changed), and the example unit built from a user's Python class with
``quadcosim build-unit`` (``examples/python_controller/joint_pd.py``, C). Loaded into one FMPy
process (in both orders A, B and B, A) and into one C host process, the plants fall freely from
0.6 m and each follows its own gravity, z = z0 - g t^2 / 2 to round-off (so the heights differ by
(9.81 - 3.71) t^2 / 2), and JointPD's torques are its own law of the first plant's joints. The
FMPy host has a ``quadcosim`` and a ``params`` of its own imported beforehand and booby-trapped
project packages on ``sys.path`` (``tests/fmu_shell/isolation_host.py``): none is used. A state
of A restores into another instance of A bit for bit and is refused by B naming both builds.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
import tokenize
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import fmi2Error
from isolation_host import POSE, STAND
from quadcosim.cosim.export import isolate
from quadcosim.cosim.export.builder import FMU_SPECS, FmuSpec, _digest, build_fmu
from quadcosim.cosim.paths import ROOT

HERE = Path(__file__).parent
GRAVITY = {"a": 9.81, "b": 3.71}
Z0 = 0.6  # m: the feet 0.22 m above the ground, a free fall of 0.21 s
STEPS = 100
H = 1e-3
#: JointPD's gains (its parameters' start values, examples/python_controller/joint_pd.py)
KP, KD = 100.0, 2.0
#: the project's names a host may have of its own, and the FMU-side library of pythonfmu
PROJECT_NAMES = ("quadcosim", "params", "controller", "plant", "fmu_shell", "pythonfmu")
LONG = os.environ.get("QUADCOSIM_LONG_TESTS") == "1"
#: the packages the FMPy host imports from its trap folder before loading any FMU
HOST_OWN = ("quadcosim", "params", "pythonfmu")


def copy_with_gravity(tree: Path, gravity: float) -> FmuSpec:
    """A copy of ``plant/`` and ``params/`` in ``tree`` with ``environment.gravity`` set to
    ``gravity``; the spec of its plant FMU."""
    for pkg in ("plant", "params"):
        shutil.rmtree(tree / pkg, ignore_errors=True)
        shutil.copytree(ROOT / pkg, tree / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    mech = tree / "params" / "mech.toml"
    text = mech.read_text()
    old = "gravity = { value = 9.81,"
    assert text.count(old) == 1
    mech.write_text(text.replace(old, f"gravity = {{ value = {gravity},"))
    return FmuSpec(tree / "plant" / "quadruped" / "quadruped_plant_fmu.py",
                   (tree / "plant", tree / "params"))


@pytest.fixture(scope="module")
def builds(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("isolation")
    fmus = {"a": build_fmu(FMU_SPECS["plant"]),
            "b": build_fmu(copy_with_gravity(root / "tree", GRAVITY["b"]), root / "b")}
    p = subprocess.run([sys.executable, "-m", "quadcosim", "build-unit",
                        str(ROOT / "examples" / "python_controller" / "joint_pd.py"), "--out",
                        str(root / "c")], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-3000:]
    fmus["c"] = root / "c" / "JointPD.fmu"
    return fmus


@pytest.fixture(scope="module")
def unzipped(builds, tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("unzipped")
    return {name: Path(extract(str(fmu), str(root / name))) for name, fmu in builds.items()}


def package_of(fmu: Path) -> tuple[str, str]:
    """``(package, module)`` that ``resources/slavemodule.txt`` names."""
    with zipfile.ZipFile(fmu) as z:
        package, _, module = z.read("resources/slavemodule.txt").decode().strip().partition(".")
    return package, module


def free_fall(g: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(STEPS + 1) * H
    return Z0 - 0.5 * g * t**2, -g * t


def trap(where: Path) -> Path:
    """A folder with the host's own ``quadcosim``, ``params`` and ``pythonfmu`` (harmless to
    import) whose submodules raise, and ``controller``, ``plant``, ``fmu_shell`` that raise."""
    bomb = "raise ImportError('booby trap: an FMU imported the host\\'s {}')\n"
    for name in PROJECT_NAMES:
        (where / name).mkdir(parents=True)
        init = '"""The host\'s own."""\n' if name in HOST_OWN else bomb
        (where / name / "__init__.py").write_text(init.format(name))
    for sub in ("fmu_shell", "plant", "params", "controller", "cosim"):
        (where / "quadcosim" / sub).mkdir()
        (where / "quadcosim" / sub / "__init__.py").write_text(bomb.format(f"quadcosim.{sub}"))
    for sub in ("contract", "contracts"):
        (where / "params" / f"{sub}.py").write_text(bomb.format(f"params.{sub}"))
    for sub in ("fmi2slave", "enums", "variables", "default_experiment"):
        (where / "pythonfmu" / f"{sub}.py").write_text(bomb.format(f"pythonfmu.{sub}"))
    return where


# ------------------------------------------------------------------------------ the names
def test_every_build_has_a_package_of_its_own(builds):
    packages = {}
    for name, fmu in builds.items():
        package, module = package_of(fmu)
        assert isolate.UNIQUE_NAME.fullmatch(package), (name, package)
        with zipfile.ZipFile(fmu) as z:
            members = z.namelist()
            top = {m.split("/")[1] for m in members if m.startswith("resources/")}
            sources = {m: z.read(m).decode() for m in members
                       if m.startswith(f"resources/{package}/") and m.endswith(".py")}
        assert f"resources/{package}/{module}.py" in members
        assert not top & set(PROJECT_NAMES), (name, sorted(top))
        assert not [t for t in top if t.endswith(".py")], (name, sorted(top))
        assert f"resources/{package}/fmu_shell/host.py" in members
        assert f"resources/{package}/pythonfmu/fmi2slave.py" in members
        for member, text in sources.items():  # nothing left that names the shared package
            for tok in tokenize.generate_tokens(io.StringIO(text).readline):
                assert not (tok.type == tokenize.NAME and tok.string == "quadcosim"), member
                assert "'quadcosim." not in tok.string[:12] and '"quadcosim.' not in \
                    tok.string[:12], (member, tok.string)
        packages[name] = package
    assert len(set(packages.values())) == 3, packages


def test_the_description_is_of_the_builds_own_code(builds):
    """pythonfmu instantiates the renamed staged class, so B's parameters start at B's
    values."""
    for name, g in GRAVITY.items():
        md = read_model_description(str(builds[name]))
        start = {v.name: v.start for v in md.modelVariables}
        assert float(start["environment.gravity"]) == g, name


def test_rewrite_renames_names_and_module_strings_only():
    new = "quadcosim_0123456789ab"
    src = ('"""Docstring naming quadcosim.plant and ``quadcosim build``."""\n'
           "import quadcosim.fmu_shell as fs  # quadcosim in a comment\n"
           "from quadcosim.params import load\n"
           "from quadcosim import params\n"
           'SCHEMA = "quadcosim.controller.params:RaibertParams"\n'
           "OTHER = r'quadcosim.x', b\"quadcosim.y\", 'quadcosim', 'not quadcosim.z'\n"
           'author = "quadcosim"\n'
           "x = quadcosim.fmu_shell.host\n"
           "y = f'quadcosim.{x}'\n")
    want = ('"""Docstring naming quadcosim.plant and ``quadcosim build``."""\n'
            f"import {new}.fmu_shell as fs  # quadcosim in a comment\n"
            f"from {new}.params import load\n"
            f"from {new} import params\n"
            f'SCHEMA = "{new}.controller.params:RaibertParams"\n'
            f"OTHER = r'{new}.x', b\"{new}.y\", 'quadcosim', 'not quadcosim.z'\n"
            'author = "quadcosim"\n'
            f"x = {new}.fmu_shell.host\n"
            f"y = f'{new}.{{x}}'\n")
    assert isolate.rewrite_source(src, new) == want
    with pytest.raises(isolate.IsolationError, match=r"broken\.py: cannot be tokenized"):
        isolate.rewrite_source("x = (\n", new, "broken.py")
    with pytest.raises(isolate.IsolationError, match="no build package name"):
        isolate.rewrite_source(src, "quadcosim")


def test_pythonfmu_imports_are_taken_from_the_package():
    new = "quadcosim_0123456789ab"
    src = ("from pythonfmu import Fmi2Slave\n"
           "from pythonfmu.enums import Fmi2Status  # pythonfmu\n"
           "import pythonfmu\n"
           "import pythonfmu as pf\n"
           "x = pythonfmu.Fmi2Slave\n"
           "from . import pythonfmu\n"
           "from .pythonfmu import y\n")
    want = (f"from {new}.pythonfmu import Fmi2Slave\n"
            f"from {new}.pythonfmu.enums import Fmi2Status  # pythonfmu\n"
            f"from {new} import pythonfmu\n"
            f"from {new} import pythonfmu as pf\n"
            "x = pythonfmu.Fmi2Slave\n"
            "from . import pythonfmu\n"
            "from .pythonfmu import y\n")
    assert isolate.rewrite_pythonfmu(src, new) == want
    for bad in ("import pythonfmu.enums\n", "import os, pythonfmu\n"):
        with pytest.raises(isolate.IsolationError, match=r"unit\.py:1: .*cannot be kept"):
            isolate.rewrite_pythonfmu(bad, new, "unit.py")


def test_the_name_follows_every_byte_and_the_model():
    files = {"quadcosim/a.py": b"x = 1\n", "m.py": b"import quadcosim.a\n"}
    name = isolate.unique_name(files, "M")
    assert isolate.UNIQUE_NAME.fullmatch(name)
    assert isolate.unique_name(dict(files), "M") == name
    assert isolate.unique_name({**files, "quadcosim/a.py": b"x = 2\n"}, "M") != name
    assert isolate.unique_name(files, "N") != name
    assert isolate.unique_name({"quadcosim/a.py": b"x = 1\nm.py", "": b""}, "M") != name


# ------------------------------------------------------------------------ one FMPy process
@pytest.mark.parametrize("order", ["abc", "bac"])
def test_one_fmpy_process_runs_each_builds_own_code(builds, unzipped, order, tmp_path):
    out = tmp_path / "out.json"
    p = subprocess.run([sys.executable, str(HERE / "isolation_host.py"),
                        str(trap(tmp_path / "trap")), str(out), str(Z0), str(STEPS), str(H),
                        *(f"{n}={unzipped[n]}" for n in order)],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-4000:]
    r = json.loads(out.read_text())
    for name, g in GRAVITY.items():  # each plant falls with its own gravity
        z, dz = free_fall(g)
        np.testing.assert_allclose(r[name]["z"], z, rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(r[name]["dz"], dz, rtol=0, atol=1e-12, err_msg=name)
    gap = np.subtract(r["a"]["z"], r["b"]["z"])
    t = np.arange(STEPS + 1) * H
    np.testing.assert_allclose(gap, -(GRAVITY["a"] - GRAVITY["b"]) * t**2 / 2, atol=1e-12)
    assert abs(gap[-1] + 0.0305) < 1e-12  # (9.81 - 3.71) 0.1^2 / 2 m
    q, dq, torques = (np.array(r["c"][k]) for k in ("q", "dq", "T"))
    first = order[0]
    np.testing.assert_array_equal(q[:, 2], r[first]["z"])  # it got the first plant's q
    want = KP * (np.array(STAND) - q[:-1, 6:]) - KD * dq[:-1, 6:]  # JointPD's law
    np.testing.assert_array_equal(torques, want)
    np.testing.assert_allclose(torques[-1], -KP * (np.array(POSE) - STAND), atol=1e-9)

    same, other = r["same_build"], r["other_build"]
    assert same["original"] == same["twin"]  # bit for bit
    assert other["status"] == fmi2Error
    second = order[1]
    assert any(f"of the build with GUID {r[first]['guid']}; this FMU is the build with GUID "
               f"{r[second]['guid']}" in line for line in other["log"]), other["log"]

    modules = r["modules"]
    assert modules["quadcosim"].startswith(str(tmp_path / "trap")), modules
    assert modules["params"].startswith(str(tmp_path / "trap")), modules
    assert modules["pythonfmu"].startswith(str(tmp_path / "trap")), modules
    packages = {package_of(builds[n])[0] for n in order}
    tops = {m.split(".")[0] for m in modules["loaded"]}
    assert tops == set(HOST_OWN) | packages, sorted(tops)
    for package in packages:
        assert f"{package}.fmu_shell.host" in modules["loaded"]
        assert f"{package}.pythonfmu.fmi2slave" in modules["loaded"]
    assert not [m for m in modules["loaded"] if m.startswith(tuple(f"{n}." for n in HOST_OWN))]


# ---------------------------------------------------------------------- one C host process
def test_one_c_host_process_runs_each_builds_own_code(unzipped, c_host, tmp_path):
    mds = {n: read_model_description(str(d)) for n, d in unzipped.items()}
    vr = {n: {v.name: v.valueReference for v in md.modelVariables} for n, md in mds.items()}
    lines = [f"unit {n} {unzipped[n]} {md.coSimulation.modelIdentifier} {md.guid}"
             for n, md in mds.items()]
    for plant in GRAVITY:
        lines.append(f"set {plant} {vr[plant]['initial.q[3]']} {Z0!r}")
        lines += [f"set {plant} {vr[plant][f'initial.q[{6 + j}]']} {x!r}"
                  for j, x in enumerate(POSE, start=1)]
    lines += [f"link R a {vr['a'][n]} c {vr['c'][n]}"
              for i in range(1, 19) for n in (f"q[{i}]", f"dq[{i}]")]
    lines += ["watch a " + str(vr["a"]["q[3]"]), "watch b " + str(vr["b"]["q[3]"]),
              "watch c " + str(vr["c"]["T[1]"]), "watch c " + str(vr["c"]["T[12]"])]
    wiring = tmp_path / "wiring.txt"
    wiring.write_text("\n".join(lines) + "\n")
    p = subprocess.run(["env", "-i", str(c_host), str(wiring), str(tmp_path / "out.csv"),
                        str(STEPS), str(H)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr[-4000:]
    table = np.loadtxt(tmp_path / "out.csv", delimiter=",", skiprows=1)
    for column, plant in ((1, "a"), (2, "b")):
        np.testing.assert_allclose(table[:, column], free_fall(GRAVITY[plant])[0], rtol=0,
                                   atol=1e-12, err_msg=plant)
    # JointPD on A's joints (constant in free fall): T_j = -kp 0.01 j (N m)
    np.testing.assert_allclose(table[1:, 3], -KP * 0.01 * 1, atol=1e-9)
    np.testing.assert_allclose(table[1:, 4], -KP * 0.01 * 12, atol=1e-9)


# ------------------------------------------------------------------ the stamp, the bridge
def test_one_constant_more_is_another_digest(builds, tmp_path):
    """The stand-in of the rebuild below: B's tree with another gravity has another digest
    than the one B's stamp records (so :func:`build_fmu` rebuilds it)."""
    tree = builds["b"].parent.parent / "tree"
    spec = copy_with_gravity(tree, GRAVITY["b"])
    recorded = (builds["b"].parent / f".{spec.script.stem}.sha256").read_text().partition("-")[0]
    same = _digest(spec)
    try:
        other = _digest(copy_with_gravity(tree, 1.62))
    finally:
        copy_with_gravity(tree, GRAVITY["b"])
    assert other != same
    assert other != recorded


@pytest.mark.skipif(not LONG, reason="one more plant build (11 s quiet, 70 s loaded here): "
                    "QUADCOSIM_LONG_TESTS=1")
def test_a_changed_source_rebuilds_under_another_name(builds, tmp_path):
    """B's folder with its stamp, B's tree unchanged: up to date, kept (unless the inputs of
    every FMU, e.g. the binary's sources, changed meanwhile); one constant more: rebuilt, under
    another name."""
    out = tmp_path / "out"
    shutil.copytree(builds["b"].parent, out)
    tree = builds["b"].parent.parent / "tree"
    spec = copy_with_gravity(tree, GRAVITY["b"])
    kept = (out / builds["b"].name).stat().st_mtime_ns
    recorded = (out / f".{spec.script.stem}.sha256").read_text().partition("-")[0]
    assert build_fmu(spec, out) == out / builds["b"].name
    assert (out / builds["b"].name).stat().st_mtime_ns == kept or _digest(spec) != recorded
    try:
        spec = copy_with_gravity(tree, 1.62)
        again = build_fmu(spec, out)
    finally:
        copy_with_gravity(tree, GRAVITY["b"])
    assert again.stat().st_mtime_ns != kept
    assert package_of(again)[0] != package_of(builds["b"])[0]
    start = {v.name: v.start for v in read_model_description(str(again)).modelVariables}
    assert float(start["environment.gravity"]) == 1.62


def test_a_slavemodule_without_the_package_is_refused_by_name(unzipped, tmp_path):
    from fmus.fmi_slave import LoggedSlave

    where = tmp_path / "fmu"
    shutil.copytree(unzipped["c"], where)
    (where / "resources" / "slavemodule.txt").write_text("joint_pd\n")
    md = read_model_description(str(where))
    slave = LoggedSlave.__new__(LoggedSlave)  # kept, so that its log outlives the failure
    with pytest.raises(Exception, match="instantiate"):
        slave.__init__(md, str(where), md.coSimulation.modelIdentifier)
    assert any("resources/slavemodule.txt: ImportError: it names joint_pd; expected "
               "PACKAGE.MODULE" in m for _, _, m in slave.log), slave.log


def test_an_extraction_after_a_removed_one_of_the_same_build_instantiates(builds, tmp_path):
    """FMPy's simulate_fmu extracts A into a folder it removes afterwards, twice (the second
    time the process holds the package from the first removed folder, and what that run
    imported from the second); A extracted again into this process finds every module of its
    package in its own resources (the bridge forgets a package held from a removed folder),
    and runs as the first did."""
    import fmpy
    from fmus.fmi_slave import LoggedSlave

    runs = [fmpy.simulate_fmu(str(builds["a"]), stop_time=0.01, output_interval=H,
                              output=["q[3]"]) for _ in range(2)]
    first = runs[0]
    np.testing.assert_array_equal(runs[1]["q[3]"], first["q[3]"])
    where = Path(extract(str(builds["a"]), str(tmp_path / "again")))
    md = read_model_description(str(where))
    slave = LoggedSlave.__new__(LoggedSlave)
    slave.__init__(md, str(where), md.coSimulation.modelIdentifier, "again")
    try:
        vr = {v.name: v.valueReference for v in md.modelVariables}
        slave.fmu.setupExperiment(startTime=0.0)
        slave.fmu.enterInitializationMode()
        slave.fmu.exitInitializationMode()
        z = [slave.fmu.getReal([vr["q[3]"]])[0]]
        for n in range(10):
            slave.fmu.doStep(n * H, H)
            z.append(slave.fmu.getReal([vr["q[3]"]])[0])
        slave.fmu.terminate()
    finally:
        slave.free()
    np.testing.assert_array_equal(z, first["q[3]"])
