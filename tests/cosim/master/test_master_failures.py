"""Every failure path: Warning, Discard, Error, Fatal, an exception, NaN, a failed initialization.

Each asserts the message (unit, FMI call, time, status, the FMU's own log message), the partial
``results.csv`` (readable, ending at the last good communication point) and the state every
instance is left in (terminated and freed; after Fatal never called again).
"""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from fmpy.util import read_csv
from quadcosim.cosim.config.system import system_from_dict
from quadcosim.cosim.errors import CosimError, FmuCallError
from quadcosim.cosim.master.core import Master
from quadcosim.cosim.run.runner import RunFailedError, RunRequest, run

H, FAIL_AT = 0.01, 0.05


def faulty_system(fmu, **start):
    """The faulty unit beside a healthy one (which must always be terminated and freed)."""
    return system_from_dict({"stop_time": 0.2, "step": H, "units": {
        "healthy": {"fmu": str(fmu.parent / "QcLinear.fmu")},
        "faulty": {"fmu": str(fmu), "start": {"fail_time": FAIL_AT, **start}}}})


def failed_run(cfg, tmp_path):
    with pytest.raises(RunFailedError) as info:
        run(RunRequest(cfg, out_dir=tmp_path, plots=False))
    summary = json.loads((tmp_path / "summary.json").read_text())
    r = read_csv(tmp_path / "results.csv")
    return str(info.value), summary, r


# a Python unit that logs an error and returns False, or raises: fmi2Error from our binary
@pytest.mark.parametrize(("mode", "status", "fmu_says"), [
    (1, "Error", "cannot step from t = 0.050000 s (mode 1)"),
    (2, "Error", "do_step: RuntimeError: exception in do_step at t = 0.050000 s "
                 "(qc_faulty_fmu.py:"),
])
def test_python_unit_failures(test_fmus, tmp_path, mode, status, fmu_says):
    msg, summary, r = failed_run(faulty_system(test_fmus["faulty"], mode=mode), tmp_path)
    assert msg.startswith(f"unit 'faulty': fmi2DoStep at t = 0.05 s returned {status}: ")
    assert fmu_says in msg
    assert f"results up to t = 0.05 s are in {tmp_path / 'results.csv'}" in msg
    assert summary["status"] == "failed" and summary["end_time"] == pytest.approx(0.05)
    assert summary["error"] == {**summary["error"], "unit": "faulty", "call": "fmi2DoStep",
                                "status": status, "phase": "stepping"}
    assert summary["error"]["time"] == pytest.approx(0.05, abs=1e-15)
    # everything up to the last good communication point, on the grid
    np.testing.assert_allclose(r["time"], np.arange(6) * H, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["faulty.y"][1:], r["time"][1:], rtol=1e-12)


@pytest.mark.parametrize("mode", [1, 2])
def test_instances_left_in_a_legal_state(test_fmus, mode):
    with Master(faulty_system(test_fmus["faulty"], mode=mode)) as m:
        m.initialize()
        out = m.run()
    assert out.status == "failed" and isinstance(out.error, FmuCallError)
    # after Error: freed without fmi2Terminate (after Fatal: test_c_fmu_statuses)
    assert (m.units["faulty"].state, m.units["healthy"].state) == ("freed", "freed")


@pytest.mark.parametrize(("status", "name", "state"), [
    (2, "Discard", "freed"), (3, "Error", "freed"), (4, "Fatal", "abandoned")])
def test_c_fmu_statuses(status_fmu, test_fmus, tmp_path, status, name, state):
    cfg = system_from_dict({"stop_time": 0.2, "step": H, "units": {
        "healthy": {"fmu": str(test_fmus["linear"])},
        "st": {"fmu": str(status_fmu), "start": {"status": status, "fail_time": FAIL_AT}}}})
    msg, summary, r = failed_run(cfg, tmp_path)
    assert msg.startswith(f"unit 'st': fmi2DoStep at t = 0.05 s returned {name}: QcStatus "
                          f"returns status {status} at t = 0.050000 s as asked")
    assert summary["error"]["status"] == name and len(r) == 6
    with Master(cfg) as m:
        m.initialize()
        assert m.run().status == "failed"
    # after Error: freed without fmi2Terminate; after Fatal: not called at all
    assert (m.units["st"].state, m.units["healthy"].state) == (state, "freed")


def test_warnings_are_logged_counted_and_the_run_goes_on(status_fmu, tmp_path, caplog):
    cfg = system_from_dict({"stop_time": 0.2, "step": H, "units": {
        "st": {"fmu": str(status_fmu), "start": {"status": 1, "fail_time": FAIL_AT}}}})
    with caplog.at_level(logging.WARNING):
        result = run(RunRequest(cfg, out_dir=tmp_path, plots=False))
    assert result.summary["status"] == "completed"
    assert result.summary["warnings"] == {"st.fmi2DoStep": 15}  # t = 0.05 .. 0.19
    assert caplog.text.count("unit 'st': fmi2DoStep at t = ") == 5  # then only counted
    assert "QcStatus returns status 1 at t = 0.050000 s as asked" in caplog.text  # FMU logger
    assert read_csv(tmp_path / "results.csv")["y"][-1] == pytest.approx(0.2)


def test_fmu_log_messages_reach_python_logging(test_fmus, caplog):
    cfg = faulty_system(test_fmus["faulty"], mode=3)
    with caplog.at_level(logging.DEBUG, logger="cosim.fmu"), Master(cfg) as m:
        m.initialize()
        assert m.run().status == "completed"
    recs = [r for r in caplog.records if r.name == "cosim.fmu.faulty"]
    assert len(recs) == 15 and all(r.levelno == logging.WARNING for r in recs)
    assert "suspicious at t = 0.050000 s" in recs[0].getMessage()


def test_non_finite_output_stops_the_run(test_fmus, tmp_path):
    msg, summary, r = failed_run(faulty_system(test_fmus["faulty"], mode=4), tmp_path)
    assert msg.startswith("unit 'faulty': fmi2GetReal at t = 0.06 s returned non-finite "
                          "output(s): y = nan")
    assert summary["error"]["type"] == "CosimError" and len(r) == 6


def test_failed_initialization(plant_fmu, test_fmus, tmp_path):
    cfg = system_from_dict({"step": 1e-3, "units": {
        "plant": {"fmu": str(plant_fmu), "role": "plant", "start": {"body.mass": -1.0}},
        "controller": {"fmu": str(test_fmus["stand_pd"]), "role": "controller"}}})
    with pytest.raises(RunFailedError) as info:
        run(RunRequest(cfg, out_dir=tmp_path, plots=False))
    msg = str(info.value)
    assert msg.startswith("unit 'plant': fmi2ExitInitializationMode at t = 0 s returned ")
    assert "body.mass" in msg and "during initialization" in msg
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["error"]["phase"] == "initialization"
    assert summary["steps"] == 0 and not (tmp_path / "results.csv").exists()


def test_cosim_error_is_a_runtime_error():
    err = FmuCallError("plant", "fmi2DoStep", 1.25, 3, "diverged")
    assert isinstance(err, CosimError) and isinstance(err, RuntimeError)
    assert str(err) == "unit 'plant': fmi2DoStep at t = 1.25 s returned Error: diverged"
    assert err.status_name == "Error"
