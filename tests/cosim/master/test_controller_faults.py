"""A failing controller in the closed loop with the real plant, and a falling robot.

tests/cosim/master/test_master_failures.py covers every FMI status and NaN with small stand-alone
test
FMUs; here the failing unit is a *controller* (it meets the contract) driving the Exudyn
plant, as a user swapping in a broken controller would see it: the run stops with a message
naming unit, call and time, ``summary.json`` says so, and ``results.csv`` keeps every
communication point up to the last good one.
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
from fmus import BUILD_DIR, SOURCES, NoCompilerError, build_c_fmu
from quadcosim.cosim.config.system import system_from_dict
from quadcosim.cosim.export.builder import ROOT, FmuSpec, build_fmu
from quadcosim.cosim.master.core import Master
from quadcosim.cosim.run.runner import RunFailedError, RunRequest, run

H, FAIL_AT, STOP = 1e-3, 0.05, 0.2
#: communication points up to the failure, t0 included
ROWS = round(FAIL_AT / H) + 1


@pytest.fixture(scope="session")
def fault_controller(test_fmus) -> Path:
    """QcFaultController (pythonfmu): raise / NaN / inf / Discard at ``fail_time``."""
    return build_fmu(FmuSpec(SOURCES / "qc_fault_controller_fmu.py", ()), BUILD_DIR)


def _status_controller_xml(guid: str) -> str:
    rows, k = [], 0
    for name, n, caus, kind in (("q", 18, "input", "Real"), ("dq", 18, "input", "Real"),
                                ("T", 12, "output", "Real"),
                                ("contact", 4, "input", "Boolean")):
        for i in range(1, n + 1):
            var = "continuous" if kind == "Real" else "discrete"
            init = "" if caus == "input" else ' initial="exact"'
            start = "false" if kind == "Boolean" else "0"
            rows.append(f'<ScalarVariable name="{name}[{i}]" valueReference="{k}" causality='
                        f'"{caus}" variability="{var}"{init}><{kind} start="{start}"/>'
                        "</ScalarVariable>")
            k += 1
    rows.append('<ScalarVariable name="status" valueReference="52" causality="parameter" '
                'variability="fixed" initial="exact"><Integer start="3"/></ScalarVariable>')
    rows.append('<ScalarVariable name="fail_time" valueReference="53" causality="parameter" '
                'variability="fixed" initial="exact"><Real start="0.05"/></ScalarVariable>')
    outputs = "".join(f'<Unknown index="{37 + i}" dependencies=""/>' for i in range(12))
    initial = "".join(f'<Unknown index="{37 + i}"/>' for i in range(12))
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" '
            f'modelName="QcFaultStatusController" guid="{guid}" generationTool="quadcosim '
            'tests" variableNamingConvention="structured" numberOfEventIndicators="0">'
            '<CoSimulation modelIdentifier="QcFaultStatusController" '
            'canHandleVariableCommunicationStepSize="true"/>'
            f'<ModelVariables>{"".join(rows)}</ModelVariables><ModelStructure><Outputs>'
            f'{outputs}</Outputs><InitialUnknowns>{initial}</InitialUnknowns></ModelStructure>'
            '</fmiModelDescription>\n')


@pytest.fixture(scope="session")
def status_controller(test_fmus) -> Path:
    """QcFaultStatusController (plain C): returns Discard/Error/Fatal from fmi2DoStep."""
    try:
        return build_c_fmu("QcFaultStatusController", SOURCES / "qc_fault_status_controller.c",
                           _status_controller_xml)
    except NoCompilerError as exc:
        pytest.skip(str(exc))


def closed_loop(plant_fmu, controller, **start):
    return system_from_dict({"stop_time": STOP, "step": H, "units": {
        "plant": {"fmu": str(plant_fmu), "role": "plant"},
        "controller": {"fmu": str(controller), "role": "controller",
                       "start": {"fail_time": FAIL_AT, **start}}}})


def failed_run(cfg, tmp_path):
    with pytest.raises(RunFailedError) as info:
        run(RunRequest(cfg, out_dir=tmp_path, plots=False))
    summary = json.loads((tmp_path / "summary.json").read_text())
    return str(info.value), summary, read_csv(tmp_path / "results.csv")


def check_partial(summary, r, tmp_path, msg):
    """Everything up to t = FAIL_AT is kept, on the grid, with the plant still standing."""
    assert f"results up to t = 0.05 s are in {tmp_path / 'results.csv'}" in msg
    assert summary["status"] == "failed" and summary["end_time"] == pytest.approx(FAIL_AT)
    np.testing.assert_allclose(r["time"], np.arange(ROWS) * H, rtol=0, atol=1e-15)
    assert 0.35 < r["q[3]"][-1] < 0.39  # m: still standing when the controller broke
    assert np.isfinite(r["T[5]"]).all()  # the bad torques never reached results or plant


@pytest.mark.parametrize(("mode", "status", "says"), [
    (1, "Error", "RuntimeError: controller exception at t = 0.050000 s"),
    (4, "Error", "controller gives up at t = 0.050000 s"),
])
def test_controller_raises_or_gives_up(plant_fmu, fault_controller, tmp_path, mode, status,
                                       says):
    msg, summary, r = failed_run(closed_loop(plant_fmu, fault_controller, mode=mode), tmp_path)
    assert msg.startswith(f"unit 'controller': fmi2DoStep at t = 0.05 s returned {status}: ")
    assert says in msg
    assert (summary["error"]["unit"], summary["error"]["call"], summary["error"]["status"]) \
        == ("controller", "fmi2DoStep", status)
    assert summary["error"]["time"] == pytest.approx(FAIL_AT, abs=1e-15)
    check_partial(summary, r, tmp_path, msg)


@pytest.mark.parametrize(("mode", "bad"), [
    (2, "T[5] = nan"),
    (3, "T[1] = inf, T[2] = inf, T[3] = inf, T[4] = inf, T[5] = inf, T[6] = inf"),
])
def test_controller_returns_non_finite_torques(plant_fmu, fault_controller, tmp_path, mode,
                                               bad):
    msg, summary, r = failed_run(closed_loop(plant_fmu, fault_controller, mode=mode), tmp_path)
    # the step from 0.05 s succeeded; its outputs, read at 0.051 s, are rejected
    assert msg.startswith(f"unit 'controller': fmi2GetReal at t = 0.051 s returned non-finite "
                          f"output(s): {bad}; ")
    assert summary["error"]["type"] == "CosimError" and summary["end_time"] == 0.05
    check_partial(summary, r, tmp_path, msg)


@pytest.mark.parametrize(("status", "name", "state"), [
    (2, "Discard", "freed"), (3, "Error", "freed"), (4, "Fatal", "abandoned")])
def test_controller_returns_a_status(plant_fmu, status_controller, tmp_path, status, name,
                                     state):
    cfg = closed_loop(plant_fmu, status_controller, status=status)
    msg, summary, r = failed_run(cfg, tmp_path)
    assert msg.startswith(f"unit 'controller': fmi2DoStep at t = 0.05 s returned {name}: "
                          f"controller gives status {status} at t = 0.050000 s (q[3] = 0.")
    assert summary["error"] | {"message": ""} == {
        "message": "", "phase": "stepping", "type": "FmuCallError", "unit": "controller",
        "call": "fmi2DoStep", "time": 0.05, "status": name}
    assert len(r) == ROWS and r["time"][-1] == pytest.approx(FAIL_AT, abs=1e-15)
    with Master(cfg) as m:
        m.initialize()
        assert m.run().status == "failed"
    # the plant is always terminated and freed; the controller as far as FMI 2.0 allows
    assert (m.units["controller"].state, m.units["plant"].state) == (state, "freed")


def test_fall_without_stop_is_an_event_and_the_run_goes_on(plant_fmu, test_fmus, tmp_path):
    """A fall stops the run (test_master_loop.py); with stop = false it is only recorded: one
    event with its time, and the run reaches the stop time."""
    limp = {f"K[{i + 1}]": 0.0 for i in range(12)} | {f"D[{i + 1}]": 0.0 for i in range(12)}
    cfg = system_from_dict({"stop_time": 1.0, "step": H, "fall": {"stop": False}, "units": {
        "plant": {"fmu": str(plant_fmu), "role": "plant"},
        "controller": {"fmu": str(test_fmus["stand_pd"]), "role": "controller",
                       "start": limp}}})
    s = run(RunRequest(cfg, out_dir=tmp_path, plots=False)).summary
    assert s["status"] == "completed" and s["end_time"] == 1.0 and s["fell"] is True
    assert [e["kind"] for e in s["events"]] == ["fall"] and s["fall"]["stop"] is False
    r = read_csv(tmp_path / "results.csv")
    k = int(np.argmax(r["q[3]"] < 0.15))  # first communication point below 0.15 m
    assert k > 0 and s["fall"]["time"] == pytest.approx(r["time"][k], abs=1e-12)
    assert s["fall"]["message"] == f"body height q[3] = {r['q[3]'][k]:.4f} m < 0.15 m"
    assert len(r) == 1001 and r["q[3]"][-1] < 0.15


def test_tilt_fall_through_the_cli(plant_fmu, tmp_path):
    """An attitude beyond ``max_tilt`` is a fall too; the CLI reports it and exits 0."""
    system = tmp_path / "tilt.toml"
    system.write_text('step = 1e-3\nstop_time = 1.0\n[units.plant]\nfmu = "QuadrupedPlant.fmu"\n'
                      'role = "plant"\nstart = { "initial.dq[4]" = 1.0 }\n[units.controller]\n'
                      'fmu = "StandPD.fmu"\nrole = "controller"\n[fall]\nmax_tilt = 0.01\n')
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "quadcosim", "run", "--system", str(system), "--out",
                        str(out), "--no-plots"], cwd=ROOT, capture_output=True, text=True,
                       timeout=120, env=dict(os.environ))
    assert p.returncode == 0, p.stderr
    s = json.loads((out / "summary.json").read_text())
    r = read_csv(out / "results.csv")
    k = int(np.argmax(np.abs(r["q[4]"]) > 0.01))  # the roll rate 1 rad/s tips it at ~10 ms
    assert s["status"] == "stopped" and s["fell"] and len(r) == k + 1
    assert s["fall"]["time"] == pytest.approx(r["time"][k], abs=1e-12) == s["end_time"]
    assert s["fall"]["message"] == f"|roll q[4]| = {abs(r['q[4]'][k]):.3f} rad > 0.01 rad"
    assert f"stopped: t = {s['end_time']:.6g} s of 1 s" in p.stdout
    assert f"the robot fell at t = {s['fall']['time']:.4f} s: |roll q[4]| = " in p.stdout
