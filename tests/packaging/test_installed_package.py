"""The package as a user installs it: a wheel, installed (not editable) into a fresh venv, its
commands run from an empty folder elsewhere.

The wheel is built (``pip wheel --no-deps``, pip's isolated build with setuptools from pip's
cache or the package index) from a copy of the working tree's files (those git tracks or would
track), so that nothing is written into the checkout and no leftover of an earlier build gets
into it. The fresh venv (``python -m venv --without-pip``) gets the wheel by
``pip --python VENV install --no-deps``; its dependencies (exudyn, numpy, fmpy, ...) are the
test venv's own installed packages, hard-linked into the fresh site-packages (copied where a
link cannot be made), without this checkout's editable ``quadcosim``: nothing is downloaded, and
they are real files of the fresh venv (the FMU runtime bundling takes numpy and exudyn from the
interpreter's own site-packages). ``quadcosim`` is then imported from the fresh venv's
site-packages only (checked).

The commands run from empty temporary folders, with the checkout mounted read-only
(``unshare -m``, as root: CI) so that a write into it fails the command, and with the FMU
extraction cache and matplotlib's configuration in the temporary folder too. Checked: the files
of the fresh site-packages are the same before and after; what the commands make lands under
the working directory (``build/``, ``results/``); a run's ``results.csv`` equals, byte for
byte, the editable install's run of the same system.

Default suite (without QUADCOSIM_LONG_TESTS, as make test runs): the wheel and its contents
(every data file the code's own lookups name), the install, and from an empty folder ``quadcosim
build-unit`` of a C law, ``run`` on this checkout's FMUs and ``animate`` of that run.
``QUADCOSIM_LONG_TESTS=1`` adds the whole sequence: ``quadcosim build`` (every FMU, the Python
ones with their bundled runtime: about 3 minutes on a loaded 2-core VM), ``run`` on those FMUs,
a sweep of one point, ``build --out`` of both FMI versions and a run of the FMI 3.0 units.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import time
import zipfile
from pathlib import Path

import pytest
from quadcosim.cosim.paths import ROOT

LONG = os.environ.get("QUADCOSIM_LONG_TESTS") == "1"
SITE = Path(sysconfig.get_paths()["purelib"])
#: the editable install's own entries in site-packages (never linked into the fresh venv)
EDITABLE = ("quadcosim", "__editable__", "_quadcosim")
STOP = "0.5"
#: what ``quadcosim build`` makes, per FMI version
FMUS = ["HopperController.fmu", "Leg2DPlant.fmu", "QuadrupedPlant.fmu", "RaibertController.fmu",
        "StandPD.fmu"]
#: a sweep of one point: the trot's return map, short settling, one stride per perturbation
SWEEP = """description = "one point, installed package"
system = "trot"
gain_set = "tuned"
method = "grid"
objective = "spectral_radius"

[returnmap]
settle_time = 1.0
eps = 0.1
markov_strides = 0

[parameters]
k_pitch = { values = [250.0] }
"""


def _timed(log: dict[str, float], what: str, fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    log[what] = round(time.perf_counter() - t0, 1)
    return out


def _source_copy(dest: Path) -> Path:
    """The working tree's files that git tracks or would track, copied to ``dest``."""
    names = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                           cwd=ROOT, capture_output=True, check=True).stdout.decode().split("\0")
    for name in filter(None, names):
        src = ROOT / name
        if src.is_file() and not name.startswith("tests/"):
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)
    return dest


def _link(src: str | Path, dst: str | Path) -> None:
    """A hard link of ``src`` at ``dst``, or a copy where none can be made."""
    try:
        os.link(src, dst, follow_symlinks=False)
    except OSError:
        shutil.copy2(src, dst, follow_symlinks=False)


def _can_mount_read_only() -> bool:
    try:
        p = subprocess.run(["unshare", "-m", "sh", "-c", f"mount --bind {ROOT} {ROOT} && "
                            f"mount -o remount,ro,bind {ROOT} && ! touch {ROOT}/.qc-ro-probe"],
                           capture_output=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return p.returncode == 0


class Installed:
    """The fresh venv and an empty working folder."""

    def __init__(self, base: Path, wheel: Path, read_only: bool) -> None:
        self.base, self.wheel, self.read_only = base, wheel, read_only
        self.venv = base / "venv"
        self.site = self.venv / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" \
            / "site-packages"
        self.work = base / "work"
        self.env = {k: v for k, v in os.environ.items()
                    if not k.startswith(("PYTHON", "QUADCOSIM_", "VIRTUAL_ENV"))}
        self.env.update(PATH=f"{self.venv / 'bin'}:{os.environ.get('PATH', '')}",
                        QUADCOSIM_FMU_CACHE=str(base / "fmu-cache"),
                        MPLCONFIGDIR=str(base / "mpl"))

    def folder(self, name: str) -> Path:
        """A new empty working folder, from now on the commands' :attr:`work`."""
        self.work = self.base / name
        self.work.mkdir()
        return self.work

    def quadcosim(self, *args: str, timeout: float = 1800, **env: str
                  ) -> subprocess.CompletedProcess:
        """``quadcosim ARGS`` of the fresh venv, from :attr:`work`, the checkout read-only;
        ``env``: variables added."""
        cmd = [str(self.venv / "bin" / "quadcosim"), *args]
        if self.read_only:
            cmd = ["unshare", "-m", "sh", "-c", f'mount --bind {ROOT} {ROOT} && '
                   f'mount -o remount,ro,bind {ROOT} && exec "$@"', "sh", *cmd]
        p = subprocess.run(cmd, cwd=self.work, env={**self.env, **env}, capture_output=True,
                           text=True, timeout=timeout)
        assert p.returncode == 0, f"quadcosim {' '.join(args)}:\n{p.stdout}\n{p.stderr}"
        return p

    def site_files(self) -> dict[str, tuple[int, int]]:
        """Every file of the fresh site-packages: relative name -> (size, mtime in ns)."""
        return {str(p.relative_to(self.site)): (p.stat().st_size, p.stat().st_mtime_ns)
                for p in sorted(self.site.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def timings() -> dict[str, float]:
    log: dict[str, float] = {}
    yield log
    print(f"\npackaging timings (s): {json.dumps(log)}")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory, timings) -> Path:
    """The wheel, built from a copy of the working tree."""
    base = tmp_path_factory.mktemp("wheel")
    src = _timed(timings, "copy sources", _source_copy, base / "src")
    _timed(timings, "pip wheel", subprocess.run,
           [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
            "-w", str(base / "dist"), str(src)], check=True, capture_output=True, timeout=900)
    (whl,) = (base / "dist").glob("quadcosim-*.whl")
    return whl


@pytest.fixture(scope="module")
def installed(tmp_path_factory, wheel, timings) -> Installed:
    base = tmp_path_factory.mktemp("installed")
    inst = Installed(base, wheel, _can_mount_read_only())
    t0 = time.perf_counter()
    base_python = getattr(sys, "_base_executable", sys.executable)
    subprocess.run([base_python, "-m", "venv", "--without-pip", str(inst.venv)], check=True,
                   timeout=300)
    for entry in SITE.iterdir():  # the test venv's packages, without the editable quadcosim
        if entry.name.startswith(EDITABLE) or entry.name == "__pycache__":
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.copytree(entry, inst.site / entry.name, symlinks=True, copy_function=_link)
        else:
            _link(entry, inst.site / entry.name)
    subprocess.run([sys.executable, "-m", "pip", "--python", str(inst.venv / "bin" / "python"),
                    "install", "--no-deps", "--no-index", "-q", str(wheel)], check=True,
                   capture_output=True, timeout=600)
    timings["venv + install"] = round(time.perf_counter() - t0, 1)
    return inst


def test_the_wheel_holds_every_data_file_the_code_reads_and_nothing_else(wheel):
    from quadcosim.cosim.export import binary, c_unit
    from quadcosim.cosim.export.builder import FMU_SPECS, FmuSpec
    from quadcosim.cosim.master import engine
    from quadcosim.plant.c.source_digest import source_files

    members = set(zipfile.ZipFile(wheel).namelist())
    # what the code looks up at run time, by its own lists
    read = [*binary.sources_digest_files(), engine.SOURCE,
            *source_files(ROOT / "plant" / "c"),
            *sorted((ROOT / "controller" / "c").glob("*.[ch]"))]
    for spec in FMU_SPECS.values():
        if isinstance(spec, FmuSpec):
            read += spec.inputs  # the script, fmu_shell and its packages' shipped files
    for law in c_unit.LAWS.values():
        read += [*c_unit.law_sources(law), law.parameters]
    for version in ("2.0", "3.0"):
        read += c_unit._shell_sources(version)
    for folder in ("systems", "scenarios", "sweeps", "terrain"):
        read += sorted((ROOT / "params" / folder).glob("*.*"))
    wanted = {"quadcosim/" + str(Path(p).resolve().relative_to(ROOT)) for p in read
              if "tests" not in Path(p).resolve().relative_to(ROOT).parts}
    assert len(wanted) > 100
    assert sorted(wanted - members) == []
    # the compiled libraries of this interpreter, and no source tree leftovers
    suffix = sysconfig.get_config_var("EXT_SUFFIX")
    for lib in ("controller/c/_qclaws", "plant/c/_kernels", "cosim/master/_qcengine"):
        assert f"quadcosim/{lib}{suffix}" in members
    tops = {m.split("/")[0] for m in members}
    assert tops == {"quadcosim", "quadcosim-0.1.0.dist-info"}, tops
    assert not [m for m in members if "/tests/" in m or "/build/" in m or "__pycache__" in m]
    with zipfile.ZipFile(wheel) as z:  # the entry point
        entry = z.read("quadcosim-0.1.0.dist-info/entry_points.txt").decode()
    assert "quadcosim = quadcosim.cosim.cli.main:main" in entry


def _editable_run(fmu_dir: Path, out: Path) -> bytes:
    """results.csv of the editable install's ``quadcosim run`` of the trot on ``fmu_dir``."""
    env = {**os.environ, "QUADCOSIM_FMU_DIR": str(fmu_dir)}
    subprocess.run([sys.executable, "-m", "quadcosim", "run", "--stop-time", STOP, "--no-plots",
                    "--progress", "never", "--out", str(out)], cwd=ROOT, env=env,
                   capture_output=True, check=True, timeout=900)
    return (out / "results.csv").read_bytes()


def _check_run(inst: Installed, stdout: str, editable: bytes) -> Path:
    """The run folder ``quadcosim run`` made under ``results/`` of the working directory: its
    0.5 s completed, its results.csv byte for byte the editable install's."""
    from fmpy.util import read_csv

    (run_dir,) = (inst.work / "results").iterdir()
    assert f"results: {run_dir}" in stdout
    summary = json.loads((run_dir / "summary.json").read_text())
    assert (summary["status"], summary["end_time"]) == ("completed", float(STOP))
    rows = read_csv(run_dir / "results.csv")
    assert len(rows) == 501 and rows["time"][-1] == float(STOP)
    assert (run_dir / "results.csv").read_bytes() == editable
    return run_dir


def test_installed_commands_from_an_empty_folder(installed, plant_fmu, timings, tmp_path):
    """The stand-in of the default suite: ``build-unit`` of a C law (the C-law shell's sources
    from the package), ``run`` on the FMUs of this checkout, ``animate``."""
    from PIL import Image
    from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu

    inst = installed
    work = inst.folder("work")
    where = subprocess.run([str(inst.venv / "bin" / "python"), "-c",
                            "import quadcosim, quadcosim.cosim.master.engine as e; "
                            "print(quadcosim.__file__); print(e.library()._name)"],
                           cwd=work, env=inst.env, capture_output=True, text=True,
                           check=True).stdout.split()
    assert [Path(w).is_relative_to(inst.site / "quadcosim") for w in where] == [True, True]
    before = inst.site_files()

    for name in ("joint_pd.c", "joint_pd.toml"):
        shutil.copy2(ROOT / "examples" / "c_controller" / name, work / name)
    p = _timed(timings, "quadcosim build-unit joint_pd.c", inst.quadcosim, "build-unit",
               "joint_pd.c")
    assert f"FMI 2.0  {Path('build') / 'units' / 'CJointPD.fmu'}" in p.stdout, p.stdout
    with zipfile.ZipFile(work / "build" / "units" / "CJointPD.fmu") as z:
        assert "binaries/linux64/CJointPD.so" in z.namelist()

    fmus = plant_fmu.parent  # this checkout's FMUs, built by the editable install
    build_fmu(FMU_SPECS["raibert"], fmus)
    editable = _editable_run(fmus, tmp_path / "editable")
    p = _timed(timings, f"quadcosim run --stop-time {STOP}", inst.quadcosim, "run",
               "--stop-time", STOP, "--no-plots", "--progress", "never",
               QUADCOSIM_FMU_DIR=str(fmus))
    run_dir = _check_run(inst, p.stdout, editable)

    gif = work / "trot.gif"
    _timed(timings, "quadcosim animate", inst.quadcosim, "animate", str(run_dir), "--out",
           gif.name, "--fps", "10", "--size", "160x120", "--progress", "never")
    with Image.open(gif) as im:
        assert im.size == (160, 120)
        assert im.n_frames == 6  # 0 .. 0.5 s at 10 frames per second

    assert inst.site_files() == before  # nothing written into the installed package
    assert sorted(p.name for p in work.iterdir()) == ["build", "joint_pd.c", "joint_pd.toml",
                                                      "results", "trot.gif"]


@pytest.mark.skipif(not LONG, reason="builds every FMU (~3 min here): QUADCOSIM_LONG_TESTS=1")
def test_installed_build_run_sweep_from_an_empty_folder(installed, plant_fmu, timings,
                                                        tmp_path):
    """The whole sequence: ``quadcosim build`` (FMI 2.0 into build/fmu of the working
    directory), ``run`` on those FMUs (byte for byte the editable install's run on its own
    FMUs), a sweep of one point; then ``build --out DIR`` of both versions (FMI 3.0 into
    build/fmu3 of the working directory) and a run of the FMI 3.0 units."""
    from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu

    inst = installed
    work = inst.folder("work-full")
    before = inst.site_files()
    p = _timed(timings, "quadcosim build --fmi 2.0", inst.quadcosim, "build", "--fmi", "2.0")
    assert str(work / "build" / "fmu" / "QuadrupedPlant.fmu") in p.stdout, p.stdout
    assert sorted(f.name for f in (work / "build" / "fmu").glob("*.fmu")) == FMUS

    fmus = plant_fmu.parent
    build_fmu(FMU_SPECS["raibert"], fmus)
    editable = _editable_run(fmus, tmp_path / "editable")
    p = _timed(timings, f"quadcosim run --stop-time {STOP}", inst.quadcosim, "run",
               "--stop-time", STOP, "--no-plots", "--progress", "never")
    _check_run(inst, p.stdout, editable)

    (work / "one-point.toml").write_text(SWEEP)
    p = _timed(timings, "quadcosim sweep (1 point)", inst.quadcosim, "sweep", "one-point.toml",
               "--workers", "1", "--progress", "never", "--json")
    result = json.loads(p.stdout)
    table = work / "results" / "sweeps" / "one-point" / "results.jsonl"
    assert Path(result["results"]) == table
    assert (result["evaluated"], result["errors"]) == (1, 0), result
    records = [json.loads(line) for line in table.read_text().splitlines()]
    assert [r["status"] for r in records] == ["ok"]
    assert 0 < records[0]["objective"] < 1  # a stable trot: spectral radius below one

    out = inst.base / "fmus"
    _timed(timings, "quadcosim build --out DIR", inst.quadcosim, "build", "--out", str(out))
    assert sorted(f.name for f in out.glob("*.fmu")) == FMUS
    fmu3 = work / "build" / "fmu3"  # --out3 not given: under the working directory
    assert sorted(f.name for f in fmu3.glob("*.fmu")) == FMUS
    run3 = inst.base / "run3"
    inst.quadcosim("run", "--stop-time", STOP, "--no-plots", "--progress", "never", "--plant",
                   str(fmu3 / "QuadrupedPlant.fmu"), "--controller",
                   str(fmu3 / "RaibertController.fmu"), "--out", str(run3))
    summary = json.loads((run3 / "summary.json").read_text())
    assert (summary["status"], summary["end_time"]) == ("completed", float(STOP))
    assert inst.site_files() == before
    assert sorted(p.name for p in work.iterdir()) == ["build", "one-point.toml", "results"]
