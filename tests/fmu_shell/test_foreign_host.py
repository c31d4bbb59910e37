"""Our Python-backed FMUs in a foreign Python host: FMPy on another interpreter, another numpy.

The plant FMU (built by this checkout's interpreter, numpy 2) is simulated with
``fmpy.simulate_fmu`` by FMPy running on the system's ``/usr/bin/python3`` and on a Python 3.12
or 3.13 where the machine has one, each from a venv that holds only FMPy and numpy 1.26 (the
other major version). The FMU sees a Python that is not its own build and runs its unit in its
worker process (``fmu_shell/binary/worker_decide.h``): the plant's trajectory equals, bit for
bit, the one ``simulate_fmu`` gives in this interpreter (in process), and afterwards the host's
``numpy.__version__`` is still its own, with no exudyn imported into it. (The reference runs
in a fresh process of this interpreter: a plant in process runs on the Exudyn module its host
imported, if any, plant/exudyn_module.py.) The Raibert controller
(a C unit, no Python) is simulated there too.

The venvs are cached under ``build/foreign-hosts/``, keyed by the interpreter's version and
the requirements; the first creation downloads from PyPI (about a minute per venv).
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu

#: what the foreign venvs hold: FMPy and a numpy of the other major version than ours
REQUIREMENTS = ("fmpy==0.3.22", "numpy==1.26.4")
SYSTEM_PYTHON = "/usr/bin/python3"
#: the checkout's build/ folder: the venvs are kept there
VENVS = Path(__file__).resolve().parents[2] / "build" / "foreign-hosts"
STOP = 0.2
INTERVAL = 0.01

HOST = """
import json, sys
import numpy as np
from fmpy import simulate_fmu
plant, controller, out, stop, interval = sys.argv[1:6]
r = simulate_fmu(plant, stop_time=float(stop), output_interval=float(interval))
np.save(out, r)
c = simulate_fmu(controller, stop_time=float(stop), output_interval=1e-3)  # its Ts
torques = [n for n in c.dtype.names if n.startswith("T[")]
print(json.dumps({"numpy": np.__version__, "python": sys.version, "rows": len(r),
                  "controller_rows": len(c), "T": [c[n].tolist() for n in torques],
                  "exudyn": "exudyn" in sys.modules}))
"""


def newer_python() -> str | None:
    """A Python 3.12 or 3.13 of this machine that runs (pyenv's versions, then PATH), or
    None."""
    found = sorted(glob.glob(str(Path.home() / ".pyenv/versions/3.1[23].*/bin/python3.1[23]")))
    found += [p for p in map(shutil.which, ("python3.12", "python3.13")) if p]
    for path in found:
        if subprocess.run([path, "-c", "import venv"], capture_output=True).returncode == 0:
            return path
    return None


def host_venv(python: str) -> Path:
    """A venv of ``python`` holding only :data:`REQUIREMENTS` (cached, built if missing)."""
    version = subprocess.run([python, "-c", "import sys; print(sys.version)"],
                             capture_output=True, text=True, check=True).stdout.strip()
    key = hashlib.sha256(f"{python}\n{version}\n{REQUIREMENTS}".encode()).hexdigest()[:16]
    venv = VENVS / key
    ready = venv / "ready"
    if ready.is_file():
        return venv
    shutil.rmtree(venv, ignore_errors=True)
    venv.parent.mkdir(parents=True, exist_ok=True)
    p = subprocess.run([python, "-m", "venv", str(venv)], capture_output=True, text=True)
    assert p.returncode == 0, f"{python} -m venv {venv} failed (the Debian package " \
        f"python3-venv?):\n{p.stderr[-2000:]}"
    p = subprocess.run([str(venv / "bin/python"), "-m", "pip", "install", "--no-input", "-q",
                        "--disable-pip-version-check", *REQUIREMENTS],
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, f"pip install {' '.join(REQUIREMENTS)} into {venv} failed:\n" \
        f"{p.stderr[-2000:]}"
    ready.write_text(f"{python}\n{version}\n" + "\n".join(REQUIREMENTS) + "\n")
    return venv


@pytest.fixture(scope="module")
def fmus() -> tuple[Path, Path]:
    return build_fmu(FMU_SPECS["plant"]), build_fmu(FMU_SPECS["raibert"])


@pytest.fixture(scope="module")
def reference(fmus, tmp_path_factory) -> tuple[np.ndarray, list[list[float]]]:
    """The plant simulated by FMPy in a fresh process of this interpreter (the FMU's own
    Python: in process; fresh, so that no Exudyn module this process imported decides), and
    the controller's torques."""
    tmp = tmp_path_factory.mktemp("reference")
    script = tmp / "host.py"
    script.write_text(HOST)
    env = {k: v for k, v in os.environ.items()
           if k not in ("QUADCOSIM_FMU_PROCESS", "QUADCOSIM_EXUDYN")}
    p = subprocess.run([sys.executable, str(script), str(fmus[0]), str(fmus[1]),
                        str(tmp / "plant.npy"), str(STOP), str(INTERVAL)], capture_output=True,
                       text=True, timeout=600, env=env)
    assert p.returncode == 0, p.stderr[-3000:]
    return np.load(tmp / "plant.npy"), json.loads(p.stdout.strip().splitlines()[-1])["T"]


def run_host(python: str, fmus: tuple[Path, Path], tmp_path: Path) -> tuple[dict, np.ndarray]:
    venv = host_venv(python)
    script = tmp_path / "host.py"
    script.write_text(HOST)
    out = tmp_path / "plant.npy"
    p = subprocess.run([str(venv / "bin/python"), str(script), str(fmus[0]), str(fmus[1]),
                        str(out), str(STOP), str(INTERVAL)], capture_output=True, text=True,
                       timeout=600, env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)})
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1]), np.load(out)


def check(info: dict, plant: np.ndarray, reference: tuple, fmus) -> None:
    reference, torques = reference
    assert info["numpy"] == "1.26.4"  # the host's own, after the plant ran in it
    assert not info["exudyn"]
    assert plant.dtype.names == reference.dtype.names
    assert len(plant) == len(reference) == round(STOP / INTERVAL) + 1
    assert plant.tobytes() == reference.tobytes()  # bit for bit
    assert plant["q[3]"][0] != plant["q[3]"][-1]  # the body moved
    with zipfile.ZipFile(fmus[1]) as z:
        assert "resources/python.cfg" not in z.namelist()  # the controller: a C unit
    assert info["controller_rows"] == round(STOP / 1e-3) + 1
    assert len(info["T"]) == 12 and info["T"] == torques  # the C law: the same numbers
    assert any(abs(v) > 1.0 for row in torques for v in row)  # it pushes (N m)


def test_system_python_host(fmus, reference, tmp_path):
    if not Path(SYSTEM_PYTHON).is_file():
        pytest.skip(f"no {SYSTEM_PYTHON} on this machine")
    info, plant = run_host(SYSTEM_PYTHON, fmus, tmp_path)
    assert info["python"].split()[0] != sys.version.split()[0]  # another build than ours
    check(info, plant, reference, fmus)


def test_newer_python_host(fmus, reference, tmp_path):
    python = newer_python()
    if python is None:
        pytest.skip("this machine has no Python 3.12 or 3.13 (PATH, ~/.pyenv/versions)")
    info, plant = run_host(python, fmus, tmp_path)
    assert info["python"].startswith(("3.12.", "3.13."))
    check(info, plant, reference, fmus)
