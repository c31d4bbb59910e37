"""The Raibert controller FMU ships its core compiled with mypyc: same torques, bit for bit.

``cosim.build`` compiles ``controller/kinematics.py``, ``laws.py`` and ``raibert.py`` into
extension modules beside their sources in the FMU's ``resources/``. The compiled core runs in
a separate interpreter here (in this process the repository's modules are already imported,
and an in-process FMU would share them).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from controller.params import load_raibert
from controller.raibert import RaibertController
from cosim.build import FMU_SPECS, build_fmu, cannot_compile
from plant.model import QuadrupedPlant
from plant.params import load_mech

COMPILED = ("kinematics", "laws", "raibert")
STEPS = 3000  # 3 s of trotting in place: many stance/flight transitions of both pairs
SPLIT = 1700  # where the copy is taken


def _trajectory() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closed-loop trot (interpreted core) and the controller's inputs at every sample."""
    mech = load_mech()
    plant = QuadrupedPlant(mech)
    q0 = np.array(mech.initial.q)
    ctrl = RaibertController(load_raibert())
    ctrl.reset(0.0, q0, np.zeros(18))
    torque = np.zeros(12)
    qs, dqs, cs, taus = [], [], [], []
    for k in range(STEPS):
        q, dq, c = plant.q, plant.dq, plant.contact
        plant.set_torques(torque)
        plant.step(1e-3)
        torque = ctrl.step(k * 1e-3, q, dq, c, (0.1, 0.0, 0.0))
        qs.append(q)
        dqs.append(dq)
        cs.append(c)
        taus.append(torque)
    return np.array(qs), np.array(dqs), np.array(cs), np.array(taus)


SCRIPT = """
import copy, json, sys
import numpy as np
import controller.raibert as R
from controller.params import load_raibert
d = np.load(sys.argv[1])
q, dq, c = d["q"], d["dq"], d["c"]
split = int(sys.argv[3])
ctrl = R.RaibertController(load_raibert())
ctrl.reset(0.0, np.array(q[0]), np.zeros(18))
taus, copied = [], None
for k in range(len(q)):
    if k == split:
        copied = copy.deepcopy(ctrl)
    taus.append(ctrl.step(k * 1e-3, q[k], dq[k], c[k], (0.1, 0.0, 0.0)))
cont = [copied.step(k * 1e-3, q[k], dq[k], c[k], (0.1, 0.0, 0.0)) for k in range(split, len(q))]
np.save(sys.argv[2], np.array(taus))
np.save(sys.argv[2] + ".copy.npy", np.array(cont))
print(json.dumps({m: sys.modules["controller." + m].__file__ for m in ("kinematics", "laws",
                                                                       "raibert")}))
"""


@pytest.fixture(scope="module")
def resources(tmp_path_factory) -> Path:
    reason = cannot_compile()
    if reason:
        pytest.skip(reason)
    fmu = build_fmu(FMU_SPECS["raibert"])
    out = tmp_path_factory.mktemp("raibert_fmu")
    with zipfile.ZipFile(fmu) as z:
        z.extractall(out)
    return out / "resources"


def test_the_fmu_ships_extension_modules_beside_the_sources(resources):
    for name in COMPILED:
        assert (resources / "controller" / f"{name}.py").is_file()
        assert list((resources / "controller").glob(f"{name}.cpython-*.so")), name
    assert list(resources.glob("*__mypyc.cpython-*.so")), "mypyc's runtime library"


def test_compiled_core_gives_the_interpreted_torques_bit_for_bit(resources, tmp_path):
    q, dq, c, taus = _trajectory()
    assert (np.abs(taus).max(axis=0) > 1.0).all()  # every joint works in this run
    data = tmp_path / "inputs.npz"
    np.savez(data, q=q, dq=dq, c=c)
    out = tmp_path / "taus.npy"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(resources)
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(data), str(out), str(SPLIT)],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    files = json.loads(proc.stdout.strip().splitlines()[-1])
    for name in COMPILED:  # the extension modules ran, not the shipped sources
        assert files[name].endswith(".so") and files[name].startswith(str(resources)), files
    compiled = np.load(out)
    assert compiled.shape == taus.shape
    assert np.array_equal(compiled, taus)  # bit for bit, every sample
    # copy.deepcopy of the compiled controller (FMU state snapshots) continues identically
    assert np.array_equal(np.load(str(out) + ".copy.npy"), taus[SPLIT:])
