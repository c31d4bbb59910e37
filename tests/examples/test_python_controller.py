"""examples/python_controller/: a user's controller in Python, built with `quadcosim
build-unit`, meets the contract and holds the stand exactly as StandPD does (the same law)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from fmpy.util import read_csv
from quadcosim.cosim.paths import ROOT

EXAMPLE = ROOT / "examples" / "python_controller" / "joint_pd.py"


def quadcosim(*args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadcosim", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


def test_the_example_builds_validates_and_holds_the_stand_as_standpd(plant_fmu, tmp_path):
    p = quadcosim("build-unit", str(EXAMPLE), "--out", str(tmp_path / "units"), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    fmu = tmp_path / "units" / "JointPD.fmu"
    assert p.stdout.splitlines()[0].split() == ["FMI", "2.0", str(fmu)]
    assert p.stdout.splitlines()[1].split()[2:] == ["linux64", "(Python)"]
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
    # the same joint PD (kp 100, kd 2, the nominal stand) sampled at every 1 ms step: the same
    # torques and the same motion, bit for bit
    for col in [f"T[{i}]" for i in range(1, 13)] + [f"q[{i}]" for i in range(1, 19)]:
        assert np.array_equal(runs["mine"][col], runs["standpd"][col]), col
    assert 0.36 < runs["mine"]["q[3]"][-1] < 0.38
