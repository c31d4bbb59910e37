"""The exchange engine (``cosim/master/engine.c``) against the master's Python path: the same
calls in the same order give the same bits, the same failures and the same messages."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fmpy.util import read_csv
from fmus import BUILD_DIR, SOURCES
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.system import system_from_dict
from quadcosim.cosim.export.builder import FMU_SPECS, FmuSpec, build_fmu
from quadcosim.cosim.master.core import Master
from quadcosim.cosim.master.engine import ENGINE_ENV, library
from quadcosim.cosim.paths import DEFAULT_FMU3_DIR
from quadcosim.cosim.run.runner import RunFailedError, RunRequest, run

H = 1e-3


@pytest.fixture
def python_path(monkeypatch):
    """Run the master without the engine."""
    monkeypatch.setenv(ENGINE_ENV, "0")


def _run(system, out, stop=None):
    result = run(RunRequest(system=system, stop_time=stop, out_dir=out, plots=False))
    return result.summary, read_csv(out / "results.csv")


def test_engine_is_built_and_used_for_the_trot(plant_fmu):
    assert library() is not None
    with Master(load_system("trot")) as m:
        m.initialize()
        assert m._engine is not None
        assert [(v, u.name) for v, u in m.scheme.advance_actions()] == [
            ("step", "plant"), ("step", "controller"), ("get", "plant"), ("get", "controller")]
        m.step()
        m.run()
    # its call times reach the units' statistics
    assert m.units["plant"].stats.do_step > 0 and m.units["plant"].stats.get > 0


@pytest.mark.parametrize(("scheme", "fmi3"), [("jacobi", ""), ("gauss-seidel", ""),
                                             ("jacobi", "plant"), ("jacobi", "both")])
def test_trot_is_bit_identical_with_and_without_engine(plant_fmu, tmp_path, monkeypatch, scheme,
                                                       fmi3):
    system = load_system("trot")
    system.scheme = scheme
    if fmi3:  # FMI 3.0 units (fmi3DoStep, whole-array calls; bool <-> int connections)
        system.replace_fmu("plant", build_fmu(FMU_SPECS["plant"], DEFAULT_FMU3_DIR,
                                              fmi_version="3.0"))
    if fmi3 == "both":
        system.replace_fmu("controller", build_fmu(FMU_SPECS["raibert"], DEFAULT_FMU3_DIR,
                                                   fmi_version="3.0"))
    with Master(system) as m:
        m.initialize()
        assert m._engine is not None
    _, fast = _run(system, tmp_path / "engine", stop=0.5)
    monkeypatch.setenv(ENGINE_ENV, "0")
    summary, slow = _run(system, tmp_path / "python", stop=0.5)
    assert summary["status"] == "completed"
    assert fast.dtype.names == slow.dtype.names
    for name in fast.dtype.names:
        np.testing.assert_array_equal(fast[name], slow[name], err_msg=name)
    assert (tmp_path / "engine" / "results.csv").read_bytes() == \
        (tmp_path / "python" / "results.csv").read_bytes()


def _failing(tmp_path, name, units):
    cfg = system_from_dict({"stop_time": 0.2, "step": H, "units": units})
    with pytest.raises(RunFailedError) as info:
        run(RunRequest(cfg, out_dir=tmp_path / name, plots=False))
    summary = json.loads((tmp_path / name / "summary.json").read_text())
    return str(info.value).replace(str(tmp_path / name), "DIR"), summary["error"]


@pytest.mark.parametrize("mode", [1, 2])
def test_failures_are_reported_alike(test_fmus, tmp_path, monkeypatch, mode):
    units = {"healthy": {"fmu": str(test_fmus["linear"])},
             "faulty": {"fmu": str(test_fmus["faulty"]),
                        "start": {"fail_time": 0.05, "mode": mode}}}
    fast = _failing(tmp_path, "engine", units)
    monkeypatch.setenv(ENGINE_ENV, "0")
    slow = _failing(tmp_path, "python", units)
    assert fast == slow
    assert "fmi2DoStep at t = 0.05 s returned Error" in fast[0]


def test_non_finite_outputs_are_reported_alike(plant_fmu, tmp_path, monkeypatch):
    fault = build_fmu(FmuSpec(SOURCES / "qc_fault_controller_fmu.py", ()), BUILD_DIR)
    units = {"plant": {"fmu": str(plant_fmu), "role": "plant"},
             "controller": {"fmu": str(fault), "role": "controller",
                            "start": {"mode": 2, "fail_time": 0.05}}}
    data = {"stop_time": 0.2, "step": H, "units": units}
    outs = []
    for env in ("1", "0"):
        monkeypatch.setenv(ENGINE_ENV, env)
        with pytest.raises(RunFailedError) as info:
            run(RunRequest(system_from_dict(data), out_dir=tmp_path / env, plots=False))
        outs.append(str(info.value).replace(str(tmp_path / env), "DIR"))
    assert outs[0] == outs[1]
    assert "fmi2GetReal at t = 0.051 s returned non-finite output(s): T[5] = nan" in outs[0]


def test_warnings_are_counted_alike(status_fmu, tmp_path, monkeypatch):
    cfg = {"stop_time": 0.2, "step": H,
           "units": {"st": {"fmu": str(status_fmu), "start": {"status": 1, "fail_time": 0.05}}}}
    fast = run(RunRequest(system_from_dict(cfg), out_dir=tmp_path / "e", plots=False)).summary
    monkeypatch.setenv(ENGINE_ENV, "0")
    slow = run(RunRequest(system_from_dict(cfg), out_dir=tmp_path / "p", plots=False)).summary
    assert fast["warnings"] == slow["warnings"] == {"st.fmi2DoStep": 150}  # t = 0.05 .. 0.199


def test_engine_off_for_algebraic_loops_and_strings(strict_fmus, test_fmus):
    loop = system_from_dict({"stop_time": 0.1, "step": 0.01, "auto_connect": False, "units": {
        "a": {"fmu": str(strict_fmus["QcStrict"])}, "b": {"fmu": str(strict_fmus["QcStrict"])}},
        "connections": [{"from": "a.yd", "to": "b.u"}, {"from": "b.yd", "to": "a.u"}]})
    strings = system_from_dict({"stop_time": 0.1, "step": 0.01, "auto_connect": False, "units": {
        "a": {"fmu": str(strict_fmus["QcStrict"])}, "b": {"fmu": str(strict_fmus["QcStrict"])}},
        "connections": [{"from": "a.ys", "to": "b.us"}]})
    for system in (loop, strings):
        with Master(system) as m:
            m.initialize()
            assert m._engine is None
            m.run()
    with Master(system_from_dict({"stop_time": 0.1, "step": 0.01, "units": {
            "e": {"fmu": str(test_fmus["echo"])}}})) as m:
        m.initialize()
        assert m._engine is not None


def test_python_path_when_disabled(plant_fmu, python_path):
    with Master(load_system("trot")) as m:
        m.initialize()
        assert m._engine is None
