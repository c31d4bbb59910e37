"""Our units as FMI 3.0 co-simulation FMUs (``build/fmu3/``): the same cores and binary core,
the contract spelled with arrays, FMPy's validation and simulation, the FMI 3.0 rules."""

from __future__ import annotations

import zipfile

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave, fmi3Error
from fmpy.validation import validate_fmu
from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu
from quadcosim.cosim.paths import DEFAULT_FMU3_DIR
from quadcosim.fmu_shell.host import array_groups


@pytest.fixture(scope="module")
def fmu3() -> dict:
    return {name: build_fmu(spec, DEFAULT_FMU3_DIR, fmi_version="3.0")
            for name, spec in FMU_SPECS.items()}


@pytest.fixture(scope="module")
def fmu2() -> dict:
    return {name: build_fmu(spec) for name, spec in FMU_SPECS.items()}


def test_array_groups_rule():
    names = ["a", "q[1]", "q[2]", "q[3]", "x[2]", "b[1]", "c[1]", "c[2]", "d[01]"]
    keys = [0] * len(names)
    keys[7] = 1  # c[2] differs in type/causality: c[1] stays an array of one
    assert array_groups(names, keys) == [
        ("a", 0, 1, False), ("q", 1, 3, True), ("x[2]", 4, 1, False), ("b", 5, 1, True),
        ("c", 6, 1, True), ("c[2]", 7, 1, False), ("d[01]", 8, 1, False)]


def test_validation_and_platform(fmu3):
    for name, fmu in fmu3.items():
        assert validate_fmu(str(fmu)) == [], name
        md = read_model_description(str(fmu))
        assert md.fmiVersion == "3.0" and md.coSimulation is not None
        with zipfile.ZipFile(fmu) as z:
            binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
            python = "resources/python.cfg" in z.namelist()
        ident = md.coSimulation.modelIdentifier
        if python:  # a Python-backed unit: our binary, its bridge and worker, this platform
            assert binaries == [f"binaries/x86_64-linux/{ident}.so",
                                f"binaries/x86_64-linux/{ident}_python.so",
                                f"binaries/x86_64-linux/{ident}_worker"], name
        else:  # a C unit: one library per platform built (x86-64 Linux always)
            assert f"binaries/x86_64-linux/{ident}.so" in binaries, name
            assert set(binaries) <= {f"binaries/x86_64-linux/{ident}.so",
                                     f"binaries/aarch64-linux/{ident}.so",
                                     f"binaries/x86_64-windows/{ident}.dll"}, name
        assert fmu.name == fmu3[name].name and fmu.parent.name == "fmu3"


def _vars(fmu):
    md = read_model_description(str(fmu))
    return {v.name: v for v in md.modelVariables}, md


def test_the_contract_is_spelled_with_arrays(fmu3):
    plant, _ = _vars(fmu3["plant"])
    for name, n, kind, causality in [("q", 18, "Float64", "output"),
                                     ("dq", 18, "Float64", "output"),
                                     ("contact", 4, "Boolean", "output"),
                                     ("grf", 12, "Float64", "output"),
                                     ("p_foot", 12, "Float64", "output"),
                                     ("T", 12, "Float64", "input")]:
        v = plant[name]
        assert (v.type, v.causality, [int(d.start) for d in v.dimensions]) == \
            (kind, causality, [n]), name
    assert plant["kick_count"].type == "Int64" and not plant["kick_count"].dimensions
    assert [int(d.start) for d in plant["initial.q"].dimensions] == [18]
    assert plant["time"].causality == "independent"
    ctrl, md = _vars(fmu3["raibert"])
    for name, n, kind, causality in [("q", 18, "Float64", "input"),
                                     ("contact", 4, "Boolean", "input"),
                                     ("T", 12, "Float64", "output")]:
        v = ctrl[name]
        assert (v.type, v.causality, [int(d.start) for d in v.dimensions]) == \
            (kind, causality, [n]), name
    assert ctrl["phase"].type == "Int64"
    outputs = {u.variable.name: u.dependencies for u in md.outputs}
    assert outputs["T"] == []  # no direct feedthrough, as in FMI 2.0


def _columns2(result2, field: str, n: int) -> np.ndarray:
    """The FMI 2.0 result's columns of the FMI 3.0 variable ``field`` (n elements)."""
    names = [field] if field in result2.dtype.names else [f"{field}[{i}]" for i in
                                                            range(1, n + 1)]
    return np.column_stack([np.asarray(result2[nm], dtype=float) for nm in names])


@pytest.mark.parametrize("name", ["plant", "raibert", "standpd", "leg2d", "hopper"])
def test_fmi3_unit_alone_is_bit_identical_to_fmi2(fmu2, fmu3, name):
    r3 = fmpy.simulate_fmu(str(fmu3[name]), stop_time=0.2, output_interval=1e-3)
    r2 = fmpy.simulate_fmu(str(fmu2[name]), stop_time=0.2, output_interval=1e-3)
    assert len(r3) == len(r2) == 201
    fields3 = [f for f in r3.dtype.names if f != "time"]
    assert fields3
    n2 = 0
    for f in fields3:
        x3 = np.asarray(r3[f], dtype=float).reshape(len(r3), -1)
        x2 = _columns2(r2, f, x3.shape[1])
        assert np.array_equal(x3, x2), f"{name}.{f}"
        n2 += x2.shape[1]
    assert n2 == len(r2.dtype.names) - 1  # every FMI 2.0 output compared


def _instantiated(fmu3, tmp_path, name="standpd"):
    fmu = fmu3[name]
    md = read_model_description(str(fmu))
    log: list = []
    s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(fmu), str(tmp_path / name)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    s.instantiate(loggingOn=True, logMessage=lambda env, st, cat, msg: log.append(
        (st, cat.decode(), msg.decode())))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return s, vr, log


def _status(fn, *args):
    try:
        fn(*args)
    except FMICallException as e:
        return e.status
    return 0


def test_fmi3_rules_are_kept(fmu3, tmp_path):
    """Our Python-backed binary's FMI 3.0 rules (the plant; the C units' own are in
    tests/fmu_shell/cunit/)."""
    s, vr, log = _instantiated(fmu3, tmp_path, "plant")
    try:
        assert _status(s.doStep, 0.0, 1e-3) == fmi3Error
        assert log[-1][1] == "logStatusError"
        assert log[-1][2].startswith("illegal call: fmi3DoStep in state Error: ") or \
            log[-1][2].startswith("illegal call: fmi3DoStep in state Instantiated: ")
        s.reset()
        s.enterInitializationMode(startTime=0.0, stopTime=1.0)
        # an array is read whole: nValues must count its elements
        assert _status(s.getFloat64, [vr["T"]], 1) == fmi3Error
        assert "nValues=1, but the 1 value references have 12 values" in log[-1][2]
        s.reset()
        s.enterInitializationMode(startTime=0.0, stopTime=1.0)
        s.exitInitializationMode()
        assert s.getFloat64([vr["T"]], 12) == [0.0] * 12
        assert s.getFloat64([vr["time"]]) == [0.0]
        assert _status(s.setFloat64, [vr["time"]], [1.0]) == fmi3Error
        assert "independent variable time" in log[-1][2]
        s.reset()
        s.enterInitializationMode(startTime=0.0, stopTime=1.0)
        s.exitInitializationMode()
        assert _status(s.getFloat32, [vr["T"]], 12) == fmi3Error
        assert "no Float32 variables" in log[-1][2]
        s.reset()
        s.enterInitializationMode(startTime=0.0, stopTime=1.0)
        s.exitInitializationMode()
        assert _status(s.enterEventMode) == fmi3Error and "Event Mode" in log[-1][2]
        s.reset()
        s.enterInitializationMode(startTime=0.0, stopTime=1.0)
        s.exitInitializationMode()
        assert s.doStep(0.0, 1e-3) == (False, False, False, pytest.approx(1e-3))
        assert _status(s.doStep, 0.5, 1e-3) == fmi3Error
        assert "differs from the FMU's time" in log[-1][2]
    finally:
        s.freeInstance()


def test_fmi3_state_serialization_continues_bit_identically(fmu3, tmp_path):
    s, vr, _ = _instantiated(fmu3, tmp_path, "plant")
    other, _, _ = _instantiated(fmu3, tmp_path / "b", "plant")
    try:
        for f in (s, other):
            f.enterInitializationMode(startTime=0.0)
            f.exitInitializationMode()
        for k in range(30):
            s.doStep(k * 1e-3, 1e-3)
        data = s.serializeFMUState(s.getFMUState())
        for k in range(30, 60):
            s.doStep(k * 1e-3, 1e-3)
        expected = s.getFloat64([vr["q"], vr["dq"]], 36)
        other.setFMUState(other.deserializeFMUState(data))
        for k in range(30, 60):
            other.doStep(k * 1e-3, 1e-3)
        assert other.getFloat64([vr["q"], vr["dq"]], 36) == expected
    finally:
        s.freeInstance()
        other.freeInstance()
