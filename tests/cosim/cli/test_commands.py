"""``quadcosim`` as a user runs it: subprocesses, exit codes, files, messages."""

from __future__ import annotations

import io
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from quadcosim.cosim.cli import main  # noqa: F401  (registers every sub-command)
from quadcosim.cosim.cli.commands import RunProgress
from quadcosim.cosim.cli.registry import COMMANDS
from quadcosim.cosim.export.builder import ROOT
from quadcosim.cosim.viz.progress import ProgressBar

from quadcosim import __version__

#: every sub-command, in the order ``quadcosim --help`` lists them
ALL_COMMANDS = ("build", "build-unit", "bench", "run", "plot", "validate", "fix-description",
                "info", "export-ssp", "run-libcosim", "animate", "eig", "sweep")


def quadcosim(*args, env=None, timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadcosim", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})


def test_help_lists_every_command_in_order():
    p = quadcosim("--help")
    assert p.returncode == 0, p.stderr
    listed = [line.split()[0] for line in p.stdout.split("COMMAND")[-1].splitlines()[1:]
              if line.startswith("    ") and not line.startswith("     ")]
    assert tuple(listed) == ALL_COMMANDS == tuple(COMMANDS)


@pytest.mark.parametrize("cmd", ALL_COMMANDS)
def test_help_everywhere(cmd):
    p = quadcosim(cmd, "--help")
    assert p.returncode == 0 and f"usage: quadcosim {cmd}" in p.stdout


def test_run_progress_text_and_span():
    """The run's bar: fraction of the span the run sets, time and real-time factor."""
    stream = io.StringIO()
    progress = RunProgress(0.0, 10.0, ProgressBar(width=10, stream=stream))
    progress.set_span(1.0, 3.0)  # the runner: the experiment the master uses
    progress(1.0)
    assert stream.getvalue() == "\r[..........]   0.0% t =   1.000 s   0.00x real time "
    progress(2.0)  # within 0.2 s of the last redraw: not drawn
    progress(3.0)  # the end is always drawn, the real-time factor counted from t = 1 s
    last = stream.getvalue().split("\r")[1:]
    assert len(last) == 2
    assert re.fullmatch(r"\[#{10}\] 100\.0% t =   3\.000 s  \d+\.\d\dx real time ", last[1])
    progress.done()
    assert stream.getvalue().endswith("\n")


def test_run_with_swapped_controller(plant_fmu, test_fmus, tmp_path, robot_weight):
    out = tmp_path / "run"
    p = quadcosim("run", "--system", "stand", "--controller", test_fmus["stand_pd"],
                  "--stop-time", 1.0, "--out", out, "--no-plots", "--set", "controller.K[2]=80")
    assert p.returncode == 0, p.stderr
    assert f"results: {out}" in p.stdout and "completed: t = 1 s of 1 s" in p.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["units"]["controller"]["model"] == "QcStandPD"
    assert summary["units"]["controller"]["fmu"] == str(test_fmus["stand_pd"])
    r = read_csv(out / "results.csv")
    # the swapped controller's law, with the --set gain, one step late (Jacobi)
    k2 = 80.0 * (-0.6 - r["q[8]"][:-1]) - 2.0 * r["dq[8]"][:-1]
    np.testing.assert_allclose(r["T[2]"][1:], k2, rtol=1e-9, atol=1e-9)
    fz = sum(r[f"grf[{3 * k + 3}]"] for k in range(4))
    assert fz[-1] == pytest.approx(robot_weight, rel=0.02)
    assert '[units.controller.start]\n"K[2]" = 80\n' in (out / "system.toml").read_text()


def test_run_rejects_incomplete_controller(plant_fmu, test_fmus, tmp_path):
    p = quadcosim("run", "--system", "stand", "--controller", test_fmus["blind"],
                  "--out", tmp_path / "x")
    assert p.returncode == 1
    assert "unit 'controller' (QcBlindController.fmu) does not meet the controller contract" \
        in p.stderr
    assert "missing: dq[1..18] (Real input); contact[1..4] (Boolean input)" in p.stderr
    assert "it offers inputs: q[1..18]; outputs: T[1..12]" in p.stderr
    assert not (tmp_path / "x").exists()  # nothing written before the checks pass


def test_clear_errors_for_missing_things(tmp_path):
    p = quadcosim("run", "--scenario", "no-such-scenario")
    assert p.returncode == 1 and "scenario 'no-such-scenario': no such file" in p.stderr
    p = quadcosim("run", "--stop-time", 0.1, env={"QUADCOSIM_FMU_DIR": str(tmp_path)})
    assert p.returncode == 1
    assert "FMU file" in p.stderr and "not found (build the project's FMUs with `quadcosim " \
        "build`)" in p.stderr
    p = quadcosim("run", "--system", "stand", "--set", "plant-mass")
    assert p.returncode == 1 and "expected UNIT.NAME=VALUE" in p.stderr
    p = quadcosim("plot", tmp_path)
    assert p.returncode == 1 and "no results.csv" in p.stderr


#: data rows (1 ms each) the interrupted run must have written before it is signalled: past
#: the 1 s in which the stand settles, so that the last row is a settled stand
INTERRUPT_AFTER_ROWS = 1500
#: how long the run may take to get there (s of wall time; ~3 s unloaded)
INTERRUPT_DEADLINE = 240


def _data_rows(csv: Path) -> int:
    if not csv.exists():
        return 0
    with open(csv, "rb") as f:
        return max(sum(1 for _ in f) - 1, 0)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_run_keeps_valid_partial_results(plant_fmu, test_fmus, tmp_path, sig,
                                                    robot_weight):
    """Signalled mid-run: a valid partial results.csv and summary.json, exit status 130.

    The signal is sent once the run has *written* INTERRUPT_AFTER_ROWS rows, counted in the
    file. (It used to be sent when the file passed 200 kB, about 170 rows of 1.2 kB. The
    recorder writes every 512 rows or, if sooner, after 1 s of wall time; below 0.5x real
    time (a loaded machine) that first time-based write held fewer than 500 rows, so the run
    was stopped before t = 0.5 s: fewer rows than the test required, and a stand whose
    total normal force had not settled to m g within 2 %.)
    """
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "quadcosim", "run", "--system", "stand", "--controller",
         str(test_fmus["stand_pd"]), "--stop-time", "60", "--out", str(out), "--no-plots"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    csv = out / "results.csv"
    t_start = time.monotonic()
    seen = 0
    while (seen := _data_rows(csv)) < INTERRUPT_AFTER_ROWS:
        if proc.poll() is not None or time.monotonic() - t_start > INTERRUPT_DEADLINE:
            proc.kill()
            stdout, stderr = proc.communicate()
            pytest.fail(f"the run wrote {seen} rows in {time.monotonic() - t_start:.0f} s "
                        f"(exit {proc.returncode}): {stderr[-2000:]}")
        time.sleep(0.05)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["message"].startswith("interrupted at")
    r = read_csv(csv)
    n = len(r)
    assert seen <= n < 60_000  # nothing written before the signal is lost
    np.testing.assert_allclose(r["time"], np.arange(n) * 1e-3, rtol=0, atol=1e-12)
    assert r["time"][-1] == pytest.approx(summary["end_time"], abs=1e-12)
    assert summary["steps"] == n - 1 and not summary["fell"]
    fz = sum(r[f"grf[{3 * k + 3}]"][-1] for k in range(4))
    assert fz == pytest.approx(robot_weight, rel=0.02)


def test_plot_overlays_runs(plant_fmu, test_fmus, tmp_path):
    runs = []
    for k, gain in enumerate((60, 120)):
        out = tmp_path / f"r{k}"
        p = quadcosim("run", "--system", "stand", "--controller", test_fmus["stand_pd"],
                      "--stop-time", 0.5, "--out", out, "--no-plots",
                      "--set", f"controller.K[3]={gain}")
        assert p.returncode == 0, p.stderr
        runs.append(out)
    figs = tmp_path / "figs"
    p = quadcosim("plot", *runs, "--out", figs)
    assert p.returncode == 0, p.stderr
    written = {Path(line).name for line in p.stdout.split()}
    assert written == {"height.png", "attitude.png", "velocity.png", "gait.png", "torques.png",
                       "grf.png"}
    assert all((figs / f).stat().st_size > 10_000 for f in written)


def test_info_and_validate(plant_fmu, test_fmus):
    p = quadcosim("info", plant_fmu)
    assert p.returncode == 0
    assert "meets the plant contract" in p.stdout and "direct feedthrough: none" in p.stdout
    assert "Real: T[1..12], F_ext[1..3], M_ext[1..3]" in p.stdout
    assert "binaries: linux64\n" in p.stdout and "serialize state: True" in p.stdout
    assert ("Python it starts in a host without one: 3.11 (carried in the FMU: "
            "resources/python/bin/python3.11)") in p.stdout
    assert f"generated by quadcosim {__version__} (FMU binary fmu_shell/binary" in p.stdout
    for fmu in sorted(plant_fmu.parent.glob("*.fmu")):  # every FMU we build: 0 problems
        p = quadcosim("validate", fmu)
        assert p.returncode == 0 and "FMPy validation: no problems" in p.stdout, fmu
    p = quadcosim("validate", test_fmus["stand_pd"])
    assert p.returncode == 0, p.stdout
    assert "FMPy validation: no problems" in p.stdout
    assert "meets the controller contract" in p.stdout
    p = quadcosim("validate", test_fmus["blind"], "--role", "controller")
    assert p.returncode == 1 and "missing: dq[1..18] (Real input)" in p.stdout
    p = quadcosim("info", "nowhere.fmu")
    assert p.returncode == 1 and "nowhere.fmu not found" in p.stderr
