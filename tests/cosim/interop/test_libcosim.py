"""Our FMUs under a second master: libcosim (PyPI libcosimpy), compared with our master.

libcosim runs in a subprocess (``quadcosim run-libcosim``), so that a crash or a hang in a
foreign library fails one test instead of the session; its ``results.csv`` has 17 significant
digits, which round-trip every double. Our master runs in-process with a full-precision
recorder (:func:`cosim.interop.libcosim.run_master`).

Findings these tests pin down (see :mod:`cosim.interop.libcosim`):

* with h = 2^-9 s (1953125 ns, a step on which libcosim's nanosecond clock and our
  ``t0 + n h`` are the same doubles) both masters give **bit-identical** results, standing
  and trotting: libcosim's fixed-step algorithm is the same Jacobi scheme as ours;
* with h = 1 ms libcosim passes step sizes that differ in the last bits (0.001 and
  0.0009999999999999992 s); a controller that tolerates that (QcStandPD) gives results that
  differ by round-off only (bounds below), ten orders of magnitude below what one step of
  coupling delay changes; our sampled controllers reject the changed step (last test).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.export.builder import ROOT
from quadcosim.cosim.interop.libcosim import compare_results, run_master, step_nanoseconds

pytest.importorskip("libcosimpy")

#: 2^-9 s: an integer number of nanoseconds that is also an exact binary fraction
H_EXACT = 1.0 / 512
#: parameters that must follow the step for h = 2^-9 s (plant inner step, controller rate)
EXACT_STEP_SETS = ("plant.integrator.inner_step", "controller.control.sample_period")


def run_libcosim_cli(tmp_path, system, stop, step, sets=()):
    out = tmp_path / "libcosim"
    args = [sys.executable, "-m", "quadcosim", "run-libcosim", "--system", str(system),
            "--stop-time", str(stop), "--step", repr(step), "--out", str(out),
            "--last-value-observer"]
    for s in sets:
        args += ["--set", s]
    p = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=300,
                       env=dict(os.environ))
    summary = json.loads((out / "summary.json").read_text())
    return p, read_csv(out / "results.csv"), summary


def exact_system(name, sets):
    cfg = load_system(name)
    for target in EXACT_STEP_SETS:
        cfg.set_start(target, H_EXACT)
    for s in sets:
        target, _, value = s.partition("=")
        cfg.set_start(target, value)
    return cfg


def test_step_must_be_whole_nanoseconds():
    assert step_nanoseconds(1e-3) == 1_000_000 and step_nanoseconds(H_EXACT) == 1_953_125
    with pytest.raises(ConfigError, match=r"h = 1\.5e-09 s is not an integer number of "
                                          "nanoseconds, libcosim's time unit"):
        step_nanoseconds(1.5e-9)


@pytest.mark.parametrize(("system", "stop"), [("stand", 1.0), ("trot", 1.5)])
def test_bit_identical_to_our_master(plant_fmu, tmp_path, system, stop, robot_weight):
    sets = [f"{t}={H_EXACT!r}" for t in EXACT_STEP_SETS]
    p, theirs, summary = run_libcosim_cli(tmp_path, system, stop, H_EXACT, sets)
    assert p.returncode == 0, p.stderr
    assert summary["status"] == "completed" and summary["step_ns"] == 1_953_125
    booleans = [f"contact[{i}]" for i in range(1, 5)] + [f"slipping[{i}]" for i in range(1, 5)]
    assert summary["not_recorded"] == [f"plant.{n}" for n in booleans]
    ours, status = run_master(exact_system(system, []), stop, H_EXACT)
    assert status == "completed" and len(ours) == len(theirs) == round(stop / H_EXACT) + 1
    cmp = compare_results(ours, theirs)
    # every column libcosim records (all but the Boolean contacts and slip flags) is compared
    assert cmp.columns == list(theirs.dtype.names[1:])
    assert set(ours.dtype.names) - set(theirs.dtype.names) == set(booleans)
    assert cmp.identical, f"first difference at t = {cmp.first_difference} s, worst " \
                          f"{cmp.worst()}"
    # libcosim's last-value observer read every Real variable of both units (parameters and
    # locals too, in initialization mode as well) and the FMUs answered: its last values are
    # the last row, and the parameters are what was set
    last = summary["last_values"]
    assert last["controller"]["control.sample_period"] == H_EXACT
    assert last["plant"]["integrator.inner_step"] == H_EXACT
    assert all(last["plant"][f"q[{i}]"] == theirs[f"q[{i}]"][-1] for i in range(1, 19))
    assert len(last["plant"]) > 100 and len(last["controller"]) > 30
    # and the runs did something physical: standing still at 0.37 m on four loaded feet,
    # or trotting (the body bounces between 0.30 and 0.45 m and every foot swings free)
    z = theirs["q[3]"]
    fz = np.stack([theirs[f"grf[{3 * k + 3}]"] for k in range(4)])
    swung = (fz[:, len(z) // 3:] == 0.0).any(axis=1)
    if system == "stand":
        assert z[-1] == pytest.approx(0.3705, abs=1e-3) and not swung.any()
        assert fz[:, -1].sum() == pytest.approx(robot_weight, rel=0.02)
    else:
        assert 0.30 < z.min() and z.max() < 0.45 and swung.all()


def test_jittered_1ms_step_differs_by_round_off_only(plant_fmu, test_fmus, tmp_path):
    """libcosim's 1 ms steps (0.001 s and 0.0009999999999999992 s) with QcStandPD."""
    ctrl = test_fmus["stand_pd"]
    system = tmp_path / "stand-qc.toml"
    system.write_text(load_system("stand").to_toml().replace(
        str(load_system("stand").units["controller"].fmu), str(ctrl)))
    p, theirs, summary = run_libcosim_cli(tmp_path, system, 1.0, 1e-3)
    assert p.returncode == 0 and summary["status"] == "completed", p.stderr
    ours, _ = run_master(load_system(system), 1.0, 1e-3)
    cmp = compare_results(ours, theirs)
    assert cmp.rows == 1001
    # the first step that libcosim sizes differently is 8 ms -> 9 ms (8 ms and 9 ms are
    # 8e6 and 9e6 ns; their doubles differ by 0.0009999999999999992 s)
    assert cmp.first_difference == pytest.approx(0.009, abs=1e-12)
    # tolerance: a step-size error of 8e-19 s (one ulp of 1 ms) moves a state by ~ulp; the
    # stand is damped, so these stay at the level of accumulated round-off
    assert cmp.worst("q[")[1] < 1e-13  # m, rad (measured 1.1e-15)
    assert cmp.worst("dq[")[1] < 1e-11  # measured 1.6e-13
    assert cmp.worst("T[")[1] < 1e-10  # N m (measured 2.6e-13)
    assert cmp.worst("grf[")[1] < 1e-9  # N (measured 1.1e-11, of 52 N per foot)
    # one step of extra coupling delay (Gauss-Seidel instead of Jacobi) changes the same
    # run by far more: the tolerance above would catch an ordering difference
    gs = load_system(system)
    gs.scheme = "gauss-seidel"
    other, _ = run_master(gs, 1.0, 1e-3)
    assert compare_results(other, theirs).worst("T[")[1] > 1e-3


def test_our_sampled_controller_runs_libcosims_jittered_1ms_step(plant_fmu, tmp_path):
    """With h = 1 ms libcosim passes 0.0009999999999999992 s from t = 8 ms on; StandPD
    (its C shell, fmu_shell/cunit/unit.c) accepts a step equal to h within round-off and its results
    match ours to round-off, like QcStandPD's above."""
    p, theirs, summary = run_libcosim_cli(tmp_path, "stand", 1.0, 1e-3)
    assert p.returncode == 0 and summary["status"] == "completed", p.stderr
    ours, _ = run_master(load_system("stand"), 1.0, 1e-3)
    cmp = compare_results(ours, theirs)
    assert cmp.rows == 1001
    assert cmp.worst("q[")[1] < 1e-13  # m, rad
    assert cmp.worst("T[")[1] < 1e-10  # N m


#: a non-Python FMI host: libcosim's C API (libcosimc from the libcosimpy wheel), no Python
HOST_C = r"""
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
typedef struct cosim_execution_s cosim_execution;
typedef struct cosim_slave_s cosim_slave;
cosim_execution* cosim_execution_create(int64_t start, int64_t step);
cosim_slave* cosim_local_slave_create(const char* path, const char* name);
int cosim_execution_add_slave(cosim_execution*, cosim_slave*);
int cosim_execution_step(cosim_execution*, size_t n);
const char* cosim_last_error_message(void);
void cosim_log_setup_simple_console_logging(void);
void cosim_log_set_output_level(int);
int main(int argc, char** argv) {  /* host STEPS FMU */
    cosim_log_setup_simple_console_logging();
    cosim_log_set_output_level(3);
    cosim_execution* ex = cosim_execution_create(0, 1000000);
    cosim_slave* s = cosim_local_slave_create(argv[2], "unit");
    if (!s || cosim_execution_add_slave(ex, s) < 0) {
        printf("cannot load: %s\n", cosim_last_error_message());
        return 2;
    }
    if (cosim_execution_step(ex, (size_t)atoi(argv[1])) != 0) {
        printf("step failed: %s\n", cosim_last_error_message());
        return 3;
    }
    printf("stepped %s steps\n", argv[1]);
    return 0;
}
"""


def test_a_non_python_host_runs_our_fmus(plant_fmu, tmp_path):
    """A C program on libcosim's C API, started with an empty environment (``env -i``: no
    LD_PRELOAD, PYTHONPATH, PYTHONHOME or sitecustomize), loads our FMUs and steps them on
    libcosim's worker threads: the FMU starts the Python it was built with, and the plant's
    Exudyn (pybind11) runs on whichever thread calls."""
    import shutil

    import libcosimpy

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("needs a C compiler")
    lib = Path(libcosimpy.__file__).parent / "libcosimc"
    (tmp_path / "host.c").write_text(HOST_C)
    subprocess.run([cc, "-o", str(tmp_path / "host"), str(tmp_path / "host.c"), f"-L{lib}",
                    "-lcosimc", f"-Wl,-rpath,{lib}"], check=True, capture_output=True)
    standpd = plant_fmu.parent / "StandPD.fmu"

    def host(fmu, steps):
        return subprocess.run(["env", "-i", str(tmp_path / "host"), str(steps), str(fmu)],
                              cwd=tmp_path, capture_output=True, text=True, timeout=300)

    # 5 steps: from t = 8 ms on, StandPD rejects libcosim's step size (see above)
    p = host(standpd, 5)
    assert (p.returncode, p.stdout.strip()) == (0, "stepped 5 steps"), p.stderr
    p = host(plant_fmu, 200)
    assert (p.returncode, p.stdout.strip()) == (0, "stepped 200 steps"), p.stderr
