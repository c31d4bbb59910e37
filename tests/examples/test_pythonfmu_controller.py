"""examples/pythonfmu_controller/: a controller written with plain pythonfmu (no project code)
validates with its tolerated departures named as warnings with their fix, is repaired by
`quadcosim fix-description`, and holds the stand bit for bit as StandPD; a communication step
other than an FMU's DefaultExperiment step is said once."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
from fmpy import read_model_description
from fmpy.util import read_csv
from quadcosim.cosim.paths import ROOT

EXAMPLE = ROOT / "examples" / "pythonfmu_controller" / "joint_pd_plain.py"


def run(*args: str, cwd=ROOT) -> subprocess.CompletedProcess:
    return subprocess.run(list(args), cwd=cwd, capture_output=True, text=True, timeout=600)


def quadcosim(*args: str) -> subprocess.CompletedProcess:
    return run(sys.executable, "-m", "quadcosim", *args)


def test_a_plain_pythonfmu_controller_validates_is_repaired_and_runs(plant_fmu, tmp_path):
    pythonfmu = shutil.which("pythonfmu", path=str(ROOT / ".venv" / "bin")) or "pythonfmu"
    p = run(pythonfmu, "build", "-f", str(EXAMPLE), "--dest", str(tmp_path), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    fmu = tmp_path / "JointPDPlain.fmu"
    p = quadcosim("validate", str(fmu), "--role", "controller")
    assert p.returncode == 0, p.stdout + p.stderr  # the master runs it: tolerated
    assert "warning: FMPy: ModelStructure/InitialUnknowns does not contain" in p.stdout
    assert f"fix: quadcosim fix-description {fmu}" in p.stdout
    assert "FMPy validation: no problems, 1 tolerated departure(s)" in p.stdout
    fixed = tmp_path / "fixed.fmu"
    p = quadcosim("fix-description", str(fmu), "--out", str(fixed))
    assert p.returncode == 0 and p.stdout.strip() == f"{fixed}: model description repaired"
    p = quadcosim("validate", str(fixed), "--role", "controller")
    assert p.returncode == 0 and "FMPy validation: no problems\n" in p.stdout, p.stdout
    md = read_model_description(str(fixed))
    assert sorted(u.variable.name for u in md.initialUnknowns) == sorted(
        f"T[{i}]" for i in range(1, 13))
    results = {}
    for name, extra in (("plain", ["--controller", str(fixed)]), ("standpd", [])):
        out = tmp_path / name
        p = quadcosim("run", "--system", "stand", *extra, "--stop-time", "0.2", "--no-plots",
                      "--progress", "never", "--out", str(out))
        assert p.returncode == 0, p.stderr
        results[name] = read_csv(out / "results.csv")
    for col in [f"T[{i}]" for i in range(1, 13)] + ["q[3]"]:
        assert np.array_equal(results["plain"][col], results["standpd"][col]), col


def test_a_step_other_than_the_default_experiment_is_said_once(plant_fmu, tmp_path):
    out = tmp_path / "run"
    p = quadcosim("run", "--system", "stand", "--step", "0.0005", "--stop-time", "0.01",
                  "--set", "plant.integrator.inner_step=0.0005", "--no-plots", "--progress",
                  "never", "--out", str(out))
    assert p.returncode == 0, p.stderr
    notes = json.loads((out / "summary.json").read_text())["notes"]
    said = [n for n in notes if "DefaultExperiment stepSize 0.001 s differs from the "
            "communication step 0.0005 s" in n]
    assert len(said) == 2 and p.stderr.count("differs from the communication step") == 2


def test_a_python_error_in_a_unit_reaches_the_user_with_file_and_line(plant_fmu, tmp_path):
    """Built with our binary (`quadcosim build-unit`), a pythonfmu class's exception names its
    file and line; through pythonfmu's own binary (which names neither) the error says how to
    get them."""
    source = EXAMPLE.read_text(encoding="utf-8").replace(
        "class JointPDPlain", "class FailingPD").replace(
        "        for j in range(12):", "        if current_time > 0.005:\n"
        "            return 1 / 0\n        for j in range(12):", 1)
    module = tmp_path / "failing_pd.py"
    module.write_text(source, encoding="utf-8")
    line = source.splitlines().index("            return 1 / 0") + 1
    p = quadcosim("build-unit", str(module), "--out", str(tmp_path / "ours"))
    assert p.returncode == 0, p.stderr
    pythonfmu = shutil.which("pythonfmu", path=str(ROOT / ".venv" / "bin")) or "pythonfmu"
    p = run(pythonfmu, "build", "-f", str(module), "--dest", str(tmp_path / "theirs"),
            cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    for where, expected in (("ours", f"ZeroDivisionError: division by zero (failing_pd.py:"
                                     f"{line})"),
                            ("theirs", "pythonfmu's binary names no file or line: `quadcosim "
                                       "build-unit MODULE.py`")):
        p = quadcosim("run", "--system", "stand", "--controller",
                      str(tmp_path / where / "FailingPD.fmu"), "--stop-time", "0.02",
                      "--no-plots", "--progress", "never", "--out", str(tmp_path / f"run-{where}"))
        assert p.returncode != 0 and expected in p.stderr, p.stderr
