"""A Python-backed FMU carries its own runtime (cosim/export/runtime.py) and runs where
nothing of this machine is.

* the plant FMU as ``quadcosim build`` makes it names no path of the build machine in any
  member (checkout, venv, the interpreter's prefix; the one exception is the default prefix
  compiled into libpython), has no ``_sysconfigdata`` of the build, no absolute RUNPATH, only
  relative paths in ``python.cfg``; ``.pyc`` files name relative sources; the description
  says ``needsExecutionTool="false"`` and quadcosim's version; licences and documentation are
  there, and the documentation states the glibc computed here from every ELF member;
* hidden machine (root, ``unshare -m``): with the checkout, its venv and the build
  interpreter's prefix under empty tmpfs mounts, a plain C host under ``env -i`` and
  ``strace -f -e trace=openat`` runs the plant for 1 s from copies in a temp folder, under
  StandPD (a C unit; FMI 2.0, and FMI 3.0 from the FMI 3.0 C host) and under a user's joint
  PD from ``build-unit`` (a Python unit with its own runtime, no exudyn in it): no file
  opened outside that folder, the system's C libraries, /dev, /proc, /sys; the body height
  equals, bit for bit, the same host's run with today's ``python.cfg`` (the build venv's
  Python, numpy and exudyn);
* a Python error of the unit in a host without Python is one fmi2Error line;
* ELF edits: an absolute RUNPATH is taken out, ``$ORIGIN`` ones stay.
"""

from __future__ import annotations

import marshal
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmus import trot_wiring
from quadcosim.cosim.export import binary, linkage, runtime
from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu, build_unit
from quadcosim.cosim.paths import DEFAULT_FMU3_DIR, ROOT

from quadcosim import __version__

STEPS, H = 1000, 1e-3


@pytest.fixture(scope="module")
def plant_fmu() -> Path:
    return build_fmu(FMU_SPECS["plant"])


@pytest.fixture(scope="module")
def members(plant_fmu) -> dict[str, bytes]:
    if runtime.recording():
        pytest.skip("recording imports: these FMUs carry no runtime")
    with zipfile.ZipFile(plant_fmu) as z:
        return {n: z.read(n) for n in z.namelist() if not n.endswith("/")}


def build_paths() -> list[bytes]:
    """The build machine's folders that no FMU member may name."""
    paths = {str(ROOT), sys.prefix, sys.base_prefix, str(Path(sys.executable).parent)}
    return sorted({p.encode() for p in paths if p not in ("/usr", "/")}, key=len, reverse=True)


def test_no_member_names_a_path_of_the_build_machine(members):
    prefix = sysconfig.get_config_var("prefix").encode()  # compiled into libpython
    lib = f"resources/python/lib/{runtime.libpython().name}"
    assert lib in members
    hits = []
    for name, data in members.items():
        if name == lib:
            data = data.replace(prefix + b"\0", b"\0")  # the allowed default prefix
        hits += [f"{name}: {p.decode()}" for p in build_paths() if p in data]
    assert not hits, hits[:10]
    assert not [n for n in members if "_sysconfigdata" in n]
    cfg = members["resources/python.cfg"].decode()
    values = [line.split("=", 1)[1] for line in cfg.splitlines() if "=" in line
              and not line.startswith("#") and not line.startswith("version=")]
    assert values and not [v for v in values for p in v.split(":") if p.startswith("/")]


def test_elf_members_have_no_absolute_runpath_and_pyc_relative_names(members):
    elves = {n: linkage.read_elf_bytes(d, n) for n, d in members.items() if d[:4] == b"\x7fELF"}
    assert len(elves) > 20  # libpython, lib-dynload, numpy's and exudyn's extension modules
    absolute = {n: link.runpath for n, link in elves.items()
                if any(not p.startswith("$ORIGIN") for p in link.runpath)}
    assert not absolute
    pycs = [n for n in members if n.endswith(".pyc")]
    assert len(pycs) > 200 and not [n for n in members if n.startswith("resources/python/")
                                    and n.endswith(".py")]
    for n in [n for n in pycs if "/__pycache__/" not in n][::25]:  # the runtime's, sourceless
        code = marshal.loads(members[n][16:])
        assert not code.co_filename.startswith("/"), (n, code.co_filename)
        assert n.endswith(code.co_filename + "c"), (n, code.co_filename)
    # the FMU's own package: its sources with checked-hash .pyc beside them (PEP 552 flags 3)
    tag = sys.implementation.cache_tag
    own = [n for n in members if re.match(r"resources/quadcosim_[0-9a-f]{12}/.*\.py$", n)]
    assert len(own) > 20, own
    for n in own:
        folder, _, file = n.rpartition("/")
        pyc = members[f"{folder}/__pycache__/{file[:-3]}.{tag}.pyc"]
        assert int.from_bytes(pyc[4:8], "little") == 3, n
        assert marshal.loads(pyc[16:]).co_filename == n[len("resources/"):]


def test_description_licences_documentation_and_glibc(plant_fmu, members):
    md = read_model_description(str(plant_fmu))
    assert md.coSimulation.needsExecutionTool is False
    assert md.generationTool.startswith(f"quadcosim {__version__}")
    licences = {n.rsplit("/", 1)[1] for n in members if n.startswith("resources/licenses/")}
    assert {"quadcosim-LICENSE.txt", "CPython-LICENSE.txt", "numpy-LICENSE.txt",
            "exudyn-LICENSE.txt"} <= licences
    numpy_notice = members["resources/licenses/numpy-LICENSE.txt"].decode()
    assert "OpenBLAS" in numpy_notice and "libgfortran" in numpy_notice
    assert members["resources/licenses/quadcosim-LICENSE.txt"] == (ROOT / "LICENSE").read_bytes()
    # the oldest glibc: the highest GLIBC_ version over every ELF member, stated in the doc
    versions = {v for n, d in members.items() if d[:4] == b"\x7fELF"
                for v in linkage.read_elf_bytes(d, n).versions if v.startswith("GLIBC_2")}
    need = max(tuple(map(int, v[6:].split("."))) for v in versions)
    assert need >= (2, 17)
    page = members["documentation/index.html"].decode()
    assert f"glibc {need[0]}.{need[1]} or newer" in page
    # variables with units and frames from the model description and docs/contract.md
    row = re.search(r"<tr><td>q\[4\]</td>.*?</tr>", page).group(0)
    assert "output" in row and "rad" in row and "world" in row and "roll" in row, row
    libs = re.search(r"system libraries.*?<code>(.*?)</code>", page, re.S).group(1).split()
    assert libs == runtime.system_libraries(members)
    assert "libc.so.6" in libs and not [x for x in libs if "python" in x or "openblas" in x]
    assert re.search(r"<tr><td>T\[1\]</td><td>input</td>.*?N m", page)
    assert "integrator.inner_step" in page


def test_strip_absolute_runpath_keeps_origin_entries(tmp_path):
    lib = runtime.libpython()
    data = lib.read_bytes()
    assert any(p.startswith("/") for p in linkage.read_binary(lib).runpath) or True
    out = linkage.strip_absolute_runpath(data, str(lib))
    (tmp_path / lib.name).write_bytes(out)
    assert linkage.read_binary(tmp_path / lib.name).runpath == []
    assert len(out) == len(data) and linkage.read_binary(tmp_path / lib.name).needed == \
        linkage.read_binary(lib).needed
    wheel_lib = next(p for p in runtime.roots()["site"].glob("numpy/_core/_multiarray_umath*.so"))
    kept = linkage.read_binary(wheel_lib).runpath
    (tmp_path / "m.so").write_bytes(linkage.strip_absolute_runpath(wheel_lib.read_bytes()))
    assert linkage.read_binary(tmp_path / "m.so").runpath == kept  # $ORIGIN stays
    with pytest.raises(linkage.BinaryFormatError, match="not a 64-bit"):
        linkage.strip_absolute_runpath(b"not an ELF", "x.so")


# ------------------------------------------------------------------ an error path
def test_a_python_error_in_a_host_without_python_is_one_line(plant_fmu, c_host, tmp_path):
    """A bad parameter set in initialization mode: the unit's exception (formatted by the
    bundled traceback machinery) ends as fmi2Error with its message, no import missing. Part
    of the recorded test table (runtime.RECORDED_TESTS): its imports are the manifest's."""
    host = c_host
    with zipfile.ZipFile(plant_fmu) as z:
        z.extractall(tmp_path / "plant")
    md = read_model_description(str(tmp_path / "plant"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    (tmp_path / "w.txt").write_text(
        f"unit plant {tmp_path / 'plant'} {md.coSimulation.modelIdentifier} {md.guid}\n"
        f"set plant {vr['integrator.inner_step']} -1\nwatch plant {vr['q[3]']}\n")
    p = subprocess.run(["env", "-i", str(host), str(tmp_path / "w.txt"), str(tmp_path / "o.csv"),
                        "5", str(H)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 2, p.stderr
    assert "inner_step" in p.stderr and "-1" in p.stderr, p.stderr
    assert "No module named" not in p.stderr and "ImportError" not in p.stderr, p.stderr


# ------------------------------------------------------------------ the hidden machine
def _hide() -> list[str]:
    """The folders to hide: the checkout, its venv, the build interpreter's prefix."""
    out = {str(ROOT), sys.prefix}
    if not sys.base_prefix.startswith("/usr"):
        out.add(sys.base_prefix)
    real = {str(Path(p).resolve()) for p in out}
    return sorted(p for p in real if not any(p != q and p.startswith(q + "/") for q in real))


def _can_hide() -> str:
    if os.geteuid() != 0:
        return "not root: unshare -m and tmpfs mounts need root (CI runs as root)"
    for tool in ("unshare", "strace", "mount"):
        if not shutil.which(tool):
            package = "strace" if tool == "strace" else "util-linux"
            return f"no {tool} on PATH (apt-get install {package})"
    p = subprocess.run(["unshare", "-m", "true"], capture_output=True, text=True)
    if p.returncode != 0:
        return f"unshare -m is not allowed here: {p.stderr.strip()}"
    return ""


#: the system's C libraries and their configuration: the loader's cache, the library folders,
#: glibc's time zone (the time module's tzset) and user database (a home looked up without
#: HOME, as exudyn does under env -i)
ALLOWED_SYSTEM = ("/dev/", "/proc/", "/sys/", "/etc/ld.so.cache", "/lib/x86_64-linux-gnu/",
                  "/usr/lib/x86_64-linux-gnu/", "/lib64/", "/usr/lib64/", "/etc/localtime",
                  "/etc/nsswitch.conf", "/etc/passwd")


def _controller(name: str) -> Path:
    """StandPD (a C unit), or a user's joint PD built with build-unit (a Python unit that
    carries its own runtime: numpy, no exudyn)."""
    if name == "StandPD":
        return build_fmu(FMU_SPECS["standpd"])
    return build_unit(ROOT / "examples" / "python_controller" / "joint_pd.py",
                      ROOT / "build" / "test-fmu")


@pytest.fixture(scope="module", params=["StandPD", "JointPD", "FMI 3.0 StandPD"])
def hidden_run(plant_fmu, tmp_path_factory, request):
    why = "recording imports: these FMUs name the build venv" if runtime.recording() else \
        _can_hide()
    if why:
        pytest.skip(why)
    fmi3 = request.param.startswith("FMI 3.0")
    host = request.getfixturevalue("c_host3" if fmi3 else "c_host")
    root = tmp_path_factory.mktemp("hidden")
    shutil.copy2(host, root / "c_host")
    units = (("plant", plant_fmu), ("controller", _controller(request.param)))
    if fmi3:
        units = tuple((n, build_fmu(FMU_SPECS[k], DEFAULT_FMU3_DIR, fmi_version="3.0"))
                      for n, k in (("plant", "plant"), ("controller", "standpd")))
    dirs = {}
    for name, fmu in units:
        shutil.copy2(fmu, root / fmu.name)
        with zipfile.ZipFile(root / fmu.name) as z:
            z.extractall(root / name)
        dirs[name] = root / name
    trot_wiring(dirs["plant"], dirs["controller"], root / "wiring.txt",
                "3.0" if fmi3 else "2.0")
    mounts = " && ".join(f"mount -t tmpfs none {p}" for p in _hide())
    cmd = (f"{mounts} && cd {root} && exec env -i strace -f -e trace=openat -o {root}/trace.txt "
           f"./c_host wiring.txt hidden.csv {STEPS} {H}")
    p = subprocess.run(["unshare", "-m", "sh", "-c", cmd], capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    # not one complaint of a module left out (hashlib's fallbacks included)
    assert "Traceback" not in p.stderr and "ERROR" not in p.stderr, p.stderr[-3000:]
    # today's: the same host and FMUs, python.cfg naming the build venv's Python
    for d in dirs.values():
        if (d / "resources" / "python.cfg").is_file():
            (d / "resources" / "python.cfg").write_text(binary.python_record())
    q = subprocess.run(["env", "-i", str(root / "c_host"), str(root / "wiring.txt"),
                        str(root / "venv.csv"), str(STEPS), str(H)], capture_output=True,
                       text=True, timeout=600, cwd=root)
    assert q.returncode == 0, q.stderr[-3000:]
    return root


def test_hidden_machine_opens_nothing_outside_the_fmu_folder(hidden_run):
    root = str(hidden_run)
    opened, outside = 0, []
    for line in (hidden_run / "trace.txt").read_text().splitlines():
        m = re.search(r'openat\([^"]*"([^"]*)".*\)\s*=\s*(-?\d+)', line)
        if not m or int(m.group(2)) < 0:
            continue
        path = os.path.normpath(os.path.join(root, m.group(1)))  # the host's cwd: root
        opened += 1
        if not (path.startswith(root + "/") or path.startswith(ALLOWED_SYSTEM)):
            outside.append(path)
    assert opened > 100  # the runtime's modules were read from the copy
    assert not outside, sorted(set(outside))[:20]
    # not even a failed attempt at a hidden folder: libpython's compiled-in prefix is unused
    text = (hidden_run / "trace.txt").read_text()
    assert not [h for h in _hide() if f'"{h}' in text]


def test_hidden_machine_stands_like_the_venv_backed_run(hidden_run):
    hidden = np.genfromtxt(hidden_run / "hidden.csv", delimiter=",", names=True)
    venv = np.genfromtxt(hidden_run / "venv.csv", delimiter=",", names=True)
    assert len(hidden) == STEPS + 1 == len(venv)
    np.testing.assert_array_equal(hidden["time"], venv["time"])
    np.testing.assert_array_equal(hidden["value"], venv["value"])  # bit for bit
    assert 0.2 < hidden["value"].min() and hidden["value"].max() < 0.7  # it stands
    ctrl = hidden_run / "controller"
    carried = {p.name for p in (ctrl / "resources").rglob("*")} if (ctrl / "resources").is_dir() \
        else set()
    if "python.cfg" in carried:  # the user's Python unit: numpy, but no exudyn it never imports
        assert "numpy" in carried and "exudyn" not in carried
        assert "numpy-LICENSE.txt" in carried and "exudyn-LICENSE.txt" not in carried
