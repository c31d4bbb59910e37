"""The strict FMI 2.0 test FMUs themselves (``tests/fmus/qc_strict.c``), not our master.

QcStrict / QcStrictDelayed / QcStrictFixed must be valid FMUs, compute the right numbers, and
reject with fmi2Error (logged "illegal call: ...", traced "ILLEGAL ...") exactly the calls the
FMI 2.0 co-simulation state machine forbids, so that a clean trace proves a host conformant.
"""

from __future__ import annotations

import math
import struct
import subprocess
from ctypes import byref, c_size_t
from pathlib import Path

import numpy as np
import pytest
from fmpy import calloc, extract, free, read_model_description, simulate_fmu
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2CoSimulation,
    fmi2Discard,
    fmi2DoStepStatus,
    fmi2Error,
    fmi2LastSuccessfulTime,
    fmi2ModelExchange,
    fmi2Terminated,
)
from fmpy.validation import validate_fmu

from fmus import FMI_HEADERS, NoCompilerError, c_compiler
from fmus.fmi_slave import LoggedSlave, status
from fmus.qc_strict import (
    SOURCE,
    VARIANTS,
    build_strict_fmu,
    calls,
    compile_flags,
    errors,
    illegal_calls,
    read_trace,
)

REALS = [0, 1, 2, 3, 4, 5, 6]  # u y x yd gain k terminate_at
INTEGERS = [10, 11, 12, 40, 41]  # ui yi steps ue ye
BOOLEANS = [20, 21]  # ub yb
STRINGS = [30, 31, 32]  # us ys prefix
U, Y, X, YD, GAIN, K, TERMINATE_AT = REALS
UI, YI, STEPS, UE, YE = INTEGERS
UB, YB = BOOLEANS
US, YS, PREFIX = STRINGS


@pytest.fixture(scope="module")
def unzipped(strict_fmus, tmp_path_factory) -> dict[str, tuple[object, str]]:
    root = tmp_path_factory.mktemp("strict")
    return {v: (read_model_description(str(p)), extract(str(p), str(root / v)))
            for v, p in strict_fmus.items()}


@pytest.fixture
def trace(tmp_path, monkeypatch) -> Path:
    path = tmp_path / "trace.txt"
    monkeypatch.setenv("QC_STRICT_TRACE", str(path))
    return path


class Slave(LoggedSlave):
    """A strict test FMU instance with its logger."""

    def __init__(self, unzipped, variant="QcStrict", name="qc", logging=True):
        md, unzipdir = unzipped[variant]
        super().__init__(md, unzipdir, variant, name, logging)

    def to_step_mode(self, start=0.0, stop=None, **init):
        f = self.fmu
        f.setupExperiment(tolerance=1e-6, startTime=start, stopTime=stop)
        f.enterInitializationMode()
        for vr, value in init.items():
            f.setReal([{"u": U, "k": K, "x": X}[vr]], [value])
        f.exitInitializationMode()

    def snapshot(self) -> tuple:
        f = self.fmu
        return (tuple(f.getReal(REALS)), tuple(f.getInteger(INTEGERS)),
                tuple(f.getBoolean(BOOLEANS)), tuple(f.getString(STRINGS)))



@pytest.fixture
def slaves(unzipped, trace):
    made: list[Slave] = []

    def make(variant="QcStrict", name="qc", logging=True) -> Slave:
        made.append(Slave(unzipped, variant, name, logging))
        return made[-1]

    yield make
    for s in made:
        s.free()


def last_call(path) -> tuple:
    return calls(path)[-1]


# ------------------------------------------------------------------ the FMUs as files


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_validate_fmu_clean(strict_fmus, variant):
    assert validate_fmu(str(strict_fmus[variant])) == []
    md = read_model_description(str(strict_fmus[variant]))
    assert md.coSimulation.modelIdentifier == variant == strict_fmus[variant].stem
    assert md.coSimulation.canHandleVariableCommunicationStepSize == (variant != "QcStrictFixed")
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert not md.coSimulation.providesDirectionalDerivative
    deps = {o.variable.name: [d.name for d in o.dependencies] for o in md.outputs}
    assert list(deps) == ["y", "x", "yd", "yi", "steps", "yb", "ys", "ye"]
    if variant == "QcStrictDelayed":
        assert all(d == [] for d in deps.values())
    else:
        assert deps["y"] == ["u"] and deps["ys"] == ["us"] and deps["x"] == deps["yd"] == []
    initial = {o.variable.name: [d.name for d in o.dependencies] for o in md.initialUnknowns}
    assert initial == {"y": ["u", "gain"], "yd": ["u"], "yi": ["ui"], "yb": ["ub"],
                       "ys": ["us", "prefix"], "ye": ["ue"]}
    guids = {read_model_description(str(p)).guid for p in strict_fmus.values()}
    assert len(guids) == 3


def test_c_source_is_warning_free(tmp_path):
    try:
        cc = c_compiler()
    except NoCompilerError as exc:
        pytest.skip(str(exc))
    for variant in VARIANTS:
        proc = subprocess.run(
            [cc, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2", "-c",
             "-I", str(FMI_HEADERS), *compile_flags(variant, "{guid}"),
             "-o", str(tmp_path / f"{variant}.o"), str(SOURCE)],
            capture_output=True, text=True)
        assert proc.returncode == 0 and proc.stderr == "", proc.stderr


# ------------------------------------------------------------------ with fmpy.simulate_fmu


def test_simulate_fmu_numbers(strict_fmus, trace):
    signal = np.array([(0.0, 0.0, 4, True, 3), (3.0, 3.0, 4, True, 3)],
                      dtype=[("time", float), ("u", float), ("ui", np.int32), ("ub", np.bool_),
                             ("ue", np.int32)])
    result = simulate_fmu(str(strict_fmus["QcStrict"]), input=signal, relative_tolerance=1e-6,
                          start_values={"gain": 2.0, "k": 0.5},
                          output=["y", "x", "yd", "steps", "yi", "yb", "ye"])
    t = result["time"]
    assert len(t) == 301 and t[-1] == pytest.approx(3.0, abs=1e-12)
    assert list(result["steps"]) == list(range(301))
    # x = sum over the 300 steps of h*(u(t_i) + k), u at the step start: left rectangles
    assert result["x"][-1] == pytest.approx(0.01 * sum(0.01 * i + 0.5 for i in range(300)),
                                            rel=1e-12)
    assert result["x"][-1] == pytest.approx(5.985, rel=1e-12)
    # after the step from t_i the output shows u(t_i): fmpy sets the inputs before each step
    np.testing.assert_allclose(result["y"][1:], 2.0 * (t[1:] - 0.01), atol=1e-12)
    np.testing.assert_allclose(result["yd"][1:], t[1:] - 0.01, atol=1e-12)
    assert result["y"][0] == 0.0 and result["yd"][0] == 0.0
    assert set(result["yi"]) == {8} and set(result["yb"]) == {False} and set(result["ye"]) == {3}
    assert illegal_calls(trace) == [] and errors(trace) == []
    assert len(calls(trace, "fmi2DoStep")) == 300
    setup = calls(trace, "fmi2SetupExperiment")
    assert [c.detail for c in setup] == [
        "setup toleranceDefined=1 tolerance=1e-06 startTime=0 stopTimeDefined=1 stopTime=3"]
    assert [c.function for c in calls(trace)][-2:] == ["fmi2Terminate", "fmi2FreeInstance"]


def test_simulate_fmu_stops_at_termination_request(strict_fmus, trace):
    result = simulate_fmu(str(strict_fmus["QcStrict"]), start_values={"terminate_at": 1.234},
                          output=["x", "steps"])
    assert result["time"][-1] == 1.234
    assert result["steps"][-1] == 123
    assert sum(line.startswith("DISCARD QcStrict fmi2DoStep:") for line in read_trace(trace)) == 1
    assert illegal_calls(trace) == []


# ------------------------------------------------------------------ legal use


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_legal_sequence_has_no_illegal_call(slaves, trace, variant):
    s = slaves(variant)
    f = s.fmu
    f.setDebugLogging(True, ["logStatusError"])
    f.setReal([GAIN, X], [3.0, 1.0])  # instantiated: initial = exact
    f.setString([PREFIX], ["p:"])
    f.setupExperiment(tolerance=1e-6, startTime=0.5, stopTime=1.0)
    f.enterInitializationMode()
    f.setReal([U, K], [2.0, 0.5])
    f.setInteger([UI, UE], [5, 3])
    f.setBoolean([UB], [True])
    f.setString([US], ["hello"])
    assert f.getReal([Y, X, YD]) == [6.0, 1.0, 2.0]  # outputs are readable in init mode
    assert f.getInteger([YI, STEPS, YE]) == [10, 0, 3]
    assert f.getBoolean([YB]) == [0]
    assert f.getString([YS]) == [b"p:hello"]
    f.exitInitializationMode()
    sizes = (0.01,) if variant == "QcStrictFixed" else (0.005, 0.01, 0.015)
    t, x = 0.5, 1.0
    for i in range(10):
        u, k, h = math.sin(i), 0.1 * i, sizes[i % len(sizes)]
        f.setReal([U, K], [u, k])  # k is tunable: settable in step mode
        f.setInteger([UI, UE], [i, 1 + i % 3])
        f.getReal(REALS)  # any variable is readable in stepComplete
        f.doStep(t, h)
        t, x = t + h, x + h * (u + k)
    assert f.getReal([X, YD]) == [pytest.approx(x, rel=1e-14), math.sin(9)]
    assert f.getInteger([STEPS, YI]) == [10, 18]
    assert f.getRealStatus(fmi2LastSuccessfulTime) == t
    assert f.getBooleanStatus(fmi2Terminated) is False
    assert status(f.getStatus, fmi2DoStepStatus) == fmi2Discard  # "not available": legal
    f.terminate()
    assert f.getString([YS]) == [b"p:hello"]  # readable in terminated
    state = f.getFMUstate()
    f.freeFMUstate(state)
    assert illegal_calls(trace) == [] and errors(trace) == [] and s.log == []
    assert all(c.instance == "qc" for c in calls(trace))
    assert calls(trace)[0].function == "fmi2Instantiate"


def test_fixed_step_variant_counts_steps(slaves, trace):
    s = slaves("QcStrictFixed")
    s.to_step_mode(u=1.0)
    for i in range(5):
        s.fmu.doStep(0.01 * i, 0.01)
    assert s.fmu.getInteger([STEPS]) == [5]
    assert s.fmu.getReal([X]) == [pytest.approx(0.05, rel=1e-14)]
    assert illegal_calls(trace) == []


def test_feedthrough_versus_delayed(slaves, trace):
    direct, delayed = slaves("QcStrict", "direct"), slaves("QcStrictDelayed", "delayed")
    for s in (direct, delayed):
        s.fmu.setReal([GAIN], [3.0])
        s.to_step_mode(u=2.0)
        assert s.fmu.getReal([Y, YD]) == [6.0, 2.0]  # computed on exit from init mode
        s.fmu.setReal([U], [5.0])
        s.fmu.setInteger([UI, UE], [7, 2])
        s.fmu.setBoolean([UB], [True])
        s.fmu.setString([US], ["new"])
    assert direct.fmu.getReal([Y, YD]) == [15.0, 2.0]
    assert direct.fmu.getInteger([YI, YE]) == [14, 2]
    assert direct.fmu.getBoolean([YB]) == [0] and direct.fmu.getString([YS]) == [b"qc:new"]
    assert delayed.fmu.getReal([Y, YD]) == [6.0, 2.0]  # latched: no direct feedthrough
    assert delayed.fmu.getInteger([YI, YE]) == [0, 1]
    assert delayed.fmu.getBoolean([YB]) == [1] and delayed.fmu.getString([YS]) == [b"qc:"]
    for s in (direct, delayed):
        s.fmu.doStep(0.0, 0.1)
        s.fmu.setReal([U], [-1.0])  # not seen by the delayed outputs before the next step
        assert s.fmu.getReal([X, YD]) == [pytest.approx(0.5, rel=1e-15), 5.0]
    assert direct.fmu.getReal([Y]) == [-3.0]
    assert delayed.fmu.getReal([Y]) == [15.0]  # u at the start of the last step, times gain
    assert delayed.fmu.getInteger([YI, YE]) == [14, 2] and delayed.fmu.getString([YS]) == [
        b"qc:new"]
    assert illegal_calls(trace) == []


def test_two_instances_are_independent(slaves, trace):
    a, b = slaves(name="a"), slaves(name="b")
    a.to_step_mode()
    b.to_step_mode()
    assert status(a.fmu.setReal, [GAIN], [2.0]) == fmi2Error
    for i in range(3):
        b.fmu.doStep(0.1 * i, 0.1)
    assert b.fmu.getInteger([STEPS]) == [3] and b.log == []
    assert [line.split(":")[0] for line in illegal_calls(trace)] == ["ILLEGAL a fmi2SetReal"]
    assert {c.instance for c in calls(trace)} == {"a", "b"}


# ------------------------------------------------------------------ illegal calls


def _setup(s):
    s.fmu.setupExperiment(startTime=0.0)


def _init(s):
    _setup(s)
    s.fmu.enterInitializationMode()


def _step(s):
    s.to_step_mode(stop=1.0)


def _stepped(s):
    s.to_step_mode(stop=1.0)
    s.fmu.doStep(0.0, 0.01)


def _discarded(s):
    s.fmu.setReal([TERMINATE_AT], [0.005])
    s.to_step_mode()
    assert status(s.fmu.doStep, 0.0, 0.01) == fmi2Discard


ILLEGAL = [
    # id, variant, prepare, offending call, fmi2 function, state before, part of the rule
    ("get-before-init", "QcStrict", _setup, lambda f: f.getReal([Y]), "fmi2GetReal",
     "instantiated", "allowed only in state(s) initializationMode, stepComplete"),
    ("set-input-instantiated", "QcStrict", _setup, lambda f: f.setReal([U], [1.0]),
     "fmi2SetReal", "instantiated", "inputs may be set only from initializationMode on"),
    ("set-fixed-parameter-step-mode", "QcStrict", _step, lambda f: f.setReal([GAIN], [2.0]),
     "fmi2SetReal", "stepComplete", "gain (vr 4, parameter, fixed)"),
    ("doStep-wrong-time", "QcStrict", _stepped, lambda f: f.doStep(0.02, 0.01), "fmi2DoStep",
     "stepComplete", "currentCommunicationPoint=0.02 differs from the FMU's time 0.01"),
    ("doStep-before-init", "QcStrict", _setup, lambda f: f.doStep(0.0, 0.01), "fmi2DoStep",
     "instantiated", "allowed only in state(s) stepComplete"),
    ("setup-after-enter", "QcStrict", _init, lambda f: f.setupExperiment(startTime=0.0),
     "fmi2SetupExperiment", "initializationMode", "allowed only in state(s) instantiated"),
    ("fixed-step-changed", "QcStrictFixed", _stepped, lambda f: f.doStep(0.01, 0.02),
     "fmi2DoStep", "stepComplete", "communicationStepSize=0.02 differs from the first step "
     "size 0.01"),
    ("integer-get-of-real", "QcStrict", _step, lambda f: f.getInteger([U]), "fmi2GetInteger",
     "stepComplete", "value reference 0 (u) is a Real variable, not Integer"),
    ("unknown-vr", "QcStrict", _step, lambda f: f.getReal([99]), "fmi2GetReal",
     "stepComplete", "value reference 99 does not exist"),
    ("null-arrays", "QcStrict", _step, lambda f: f.fmi2GetReal(f.component, None, 1, None),
     "fmi2GetReal", "stepComplete", "nvr=1 but vr or value is NULL"),
    ("get-parameter-init-mode", "QcStrict", _init, lambda f: f.getReal([GAIN]), "fmi2GetReal",
     "initializationMode", "only variables with causality = output may be read"),
    ("set-exact-output-step-mode", "QcStrict", _step, lambda f: f.setReal([X], [1.0]),
     "fmi2SetReal", "stepComplete", "x (vr 2, output, continuous)"),
    ("set-calculated-output-init", "QcStrict", _init, lambda f: f.setReal([Y], [1.0]),
     "fmi2SetReal", "initializationMode", "y (vr 1, output, continuous)"),
    ("enum-out-of-range", "QcStrict", _init, lambda f: f.setInteger([UE], [4]),
     "fmi2SetInteger", "initializationMode", "4 is not an item of the enumeration Mode"),
    ("doStep-beyond-stopTime", "QcStrict", _stepped, lambda f: f.doStep(0.01, 1.0),
     "fmi2DoStep", "stepComplete", "beyond the stopTime 1"),
    ("doStep-zero-step", "QcStrict", _step, lambda f: f.doStep(0.0, 0.0), "fmi2DoStep",
     "stepComplete", "communicationStepSize=0 is not > 0"),
    ("doStep-after-discard", "QcStrict", _discarded, lambda f: f.doStep(0.005, 0.01),
     "fmi2DoStep", "stepFailed", "allowed only in state(s) stepComplete"),
    ("set-after-discard", "QcStrict", _discarded, lambda f: f.setReal([U], [1.0]),
     "fmi2SetReal", "stepFailed", "allowed only in state(s) instantiated, initializationMode,"
     " stepComplete"),
    ("enter-without-setup", "QcStrict", lambda s: None, lambda f: f.enterInitializationMode(),
     "fmi2EnterInitializationMode", "instantiated", "fmi2SetupExperiment must be called"),
    ("exit-from-instantiated", "QcStrict", _setup, lambda f: f.exitInitializationMode(),
     "fmi2ExitInitializationMode", "instantiated", "allowed only in state(s) "
     "initializationMode"),
    ("terminate-instantiated", "QcStrict", _setup, lambda f: f.terminate(), "fmi2Terminate",
     "instantiated", "allowed only in state(s) stepComplete, stepFailed"),
    ("status-in-init", "QcStrict", _init, lambda f: f.getBooleanStatus(fmi2Terminated),
     "fmi2GetBooleanStatus", "initializationMode", "allowed only in state(s) stepComplete, "
     "stepFailed, terminated"),
    ("cancelStep", "QcStrict", _step, lambda f: f.cancelStep(), "fmi2CancelStep",
     "stepComplete", "only in stepInProgress"),
    ("directional-derivative", "QcStrict", _step,
     lambda f: f.getDirectionalDerivative([Y], [U], [1.0]), "fmi2GetDirectionalDerivative",
     "stepComplete", "providesDirectionalDerivative=\"false\""),
    ("output-derivatives", "QcStrict", _step, lambda f: f.getRealOutputDerivatives([Y], [1]),
     "fmi2GetRealOutputDerivatives", "stepComplete", "maxOutputDerivativeOrder=\"0\""),
    ("unknown-log-category", "QcStrict", _setup, lambda f: f.setDebugLogging(True, ["logAll"]),
     "fmi2SetDebugLogging", "instantiated", "unknown log category \"logAll\""),
]


@pytest.mark.parametrize(("variant", "prepare", "call", "function", "state", "rule"),
                         [case[1:] for case in ILLEGAL], ids=[case[0] for case in ILLEGAL])
def test_illegal_call_is_rejected_logged_and_traced(slaves, trace, variant, prepare, call,
                                                    function, state, rule):
    s = slaves(variant)
    prepare(s)
    assert illegal_calls(trace) == []
    s.log.clear()
    assert status(call, s.fmu) == fmi2Error
    lines = illegal_calls(trace)
    assert len(lines) == 1
    assert lines[0].startswith(f"ILLEGAL qc {function}: in state {state}: ")
    assert rule in lines[0]
    assert len(s.log) == 1
    level, category, message = s.log[0]
    assert (level, category) == (fmi2Error, "logStatusError")
    assert message.startswith(f"illegal call: {function} in state {state}: ") and rule in message
    # FMI 2.0: after fmi2Error the instance is in its error state (reading stays allowed)
    s.fmu.getReal([X])
    assert last_call(trace)[1:3] == ("fmi2GetReal", "error")
    assert status(s.fmu.doStep, 0.0, 0.01) == fmi2Error
    assert "in state error" in illegal_calls(trace)[-1]


def test_illegal_call_not_logged_when_logging_off(slaves, trace):
    s = slaves(logging=False)
    assert status(s.fmu.getReal, [Y]) == fmi2Error
    assert s.log == [] and len(illegal_calls(trace)) == 1  # traced regardless
    s.fmu.setDebugLogging(True, [])  # legal in the error state
    assert status(s.fmu.doStep, 0.0, 0.01) == fmi2Error
    assert [m[2] for m in s.log] == [
        "illegal call: fmi2DoStep in state error: fmi2DoStep is allowed only in state(s) "
        "stepComplete (FMI 2.0 section 4.2.4)"]


def test_variable_step_size_is_legal_in_qcstrict(slaves, trace):
    s = slaves("QcStrict")
    s.to_step_mode()
    s.fmu.doStep(0.0, 0.01)
    s.fmu.doStep(0.01, 0.02)
    s.fmu.doStep(0.03, 0.005)
    assert s.fmu.getInteger([STEPS]) == [3] and illegal_calls(trace) == []


def test_string_longer_than_limit_is_an_error_not_illegal(slaves, trace):
    s = slaves()
    s.to_step_mode()
    s.fmu.setString([US], ["a" * 255])
    assert s.fmu.getString([YS]) == [b"qc:" + b"a" * 255]
    assert status(s.fmu.setString, [US], ["a" * 256]) == fmi2Error
    assert illegal_calls(trace) == []
    assert [line.split(":")[0] for line in errors(trace)] == ["ERROR qc fmi2SetString"]


@pytest.mark.parametrize(("why", "kwargs"), [
    ("fmuGUID", {"guid": b"{not-the-guid}"}),
    ("fmi2CoSimulation", {"fmuType": fmi2ModelExchange}),
    ("instanceName", {"instanceName": b""}),
])
def test_instantiate_rejects(unzipped, trace, why, kwargs):
    md, unzipdir = unzipped["QcStrict"]
    log = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, n, st, cat, msg: log.append(msg.decode()))
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="QcStrict")
    args = {"instanceName": b"qc", "fmuType": fmi2CoSimulation, "guid": md.guid.encode()}
    args.update(kwargs)
    try:
        component = fmu.fmi2Instantiate(args["instanceName"], args["fmuType"], args["guid"],
                                        b"file:///", byref(cb), 0, 0)
    finally:
        fmu.freeLibrary()
    assert component is None
    (line,) = illegal_calls(trace)
    assert line.split(" ")[2] == "fmi2Instantiate:" and why in line
    assert len(log) == 1 and log[0].startswith("illegal call: fmi2Instantiate") and why in log[0]


# ------------------------------------------------------------------ termination request


@pytest.mark.parametrize(("terminate_at", "x_end"), [(0.045, 0.045), (0.05, 0.05)])
def test_termination_request(slaves, trace, terminate_at, x_end):
    s = slaves()
    f = s.fmu
    f.setReal([TERMINATE_AT], [terminate_at])
    s.to_step_mode(u=1.0)
    for i in range(4):
        f.doStep(0.01 * i, 0.01)
    assert status(f.doStep, 0.04, 0.01) == fmi2Discard
    assert f.getBooleanStatus(fmi2Terminated) is True
    assert f.getRealStatus(fmi2LastSuccessfulTime) == terminate_at
    assert f.getReal([X]) == [pytest.approx(x_end, rel=1e-14)]  # integrated up to terminate_at
    assert f.getInteger([STEPS]) == [4]  # the partial step is not a completed one
    assert [(lvl, cat) for lvl, cat, _ in s.log] == [(fmi2Discard, "logStatusDiscard")]
    assert f"terminate_at = {terminate_at:g} s reached" in s.log[0][2]
    assert sum(line.startswith("DISCARD qc fmi2DoStep:") for line in read_trace(trace)) == 1
    f.terminate()  # legal from stepFailed
    assert f.getBooleanStatus(fmi2Terminated) is True
    assert last_call(trace)[2] == "terminated"
    assert illegal_calls(trace) == []


# ------------------------------------------------------------------ FMU state


def _drive(s: Slave, t0: float, n: int) -> list[bytes]:
    """n steps with inputs depending on the step, each followed by all values as bytes."""
    out = []
    for i in range(n):
        s.fmu.setReal([U, K], [math.cos(t0 + i) * 1.7, 0.01 * i])
        s.fmu.setInteger([UI, UE], [i * 3 - 4, 1 + i % 3])
        s.fmu.setBoolean([UB], [i % 2])
        s.fmu.setString([US], [f"step{i}"])
        s.fmu.doStep(t0 + 0.01 * i, 0.01)
        reals, ints, bools, strs = s.snapshot()
        out.append(struct.pack(f"{len(reals)}d{len(ints)}i{len(bools)}i", *reals, *ints, *bools)
                   + b"|".join(strs))
    return out


def test_fmu_state_get_set_is_bit_identical(slaves, trace):
    s = slaves()
    s.to_step_mode(u=0.3)
    _drive(s, 0.0, 5)
    state = s.fmu.getFMUstate()
    reference = _drive(s, 0.05, 5)
    s.fmu.setFMUstate(state)
    assert s.fmu.getInteger([STEPS]) == [5]
    assert _drive(s, 0.05, 5) == reference
    # SetFMUstate restores the state machine too: from error back to stepComplete
    assert status(s.fmu.setReal, [GAIN], [9.0]) == fmi2Error
    s.fmu.setFMUstate(state)
    assert _drive(s, 0.05, 5) == reference
    s.fmu.freeFMUstate(state)
    assert len(illegal_calls(trace)) == 1


def test_fmu_state_serialize_round_trip(slaves, trace):
    s = slaves(name="first")
    s.to_step_mode(u=0.3)
    _drive(s, 0.0, 5)
    state = s.fmu.getFMUstate()
    size = c_size_t()
    s.fmu.fmi2SerializedFMUstateSize(s.fmu.component, state, byref(size))
    data = s.fmu.serializeFMUstate(state)
    assert len(data) == size.value > 0
    reference = _drive(s, 0.05, 5)

    other = slaves(name="second")  # fresh instance, still in instantiated
    restored = other.fmu.deSerializeFMUstate(data)
    other.fmu.setFMUstate(restored)
    assert other.fmu.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(0.05, abs=1e-15)
    assert other.fmu.serializeFMUstate(other.fmu.getFMUstate()) == data  # byte-identical
    assert _drive(other, 0.05, 5) == reference
    other.fmu.freeFMUstate(restored)
    s.fmu.freeFMUstate(state)
    assert illegal_calls(trace) == []

    corrupted = bytes([data[0] ^ 0xFF]) + data[1:]
    assert status(other.fmu.deSerializeFMUstate, corrupted) == fmi2Error
    assert status(slaves("QcStrictDelayed", "third").fmu.deSerializeFMUstate, data) == fmi2Error
    assert ["magic" in line for line in illegal_calls(trace)] == [True, True]


# ------------------------------------------------------------------ reset


def test_reset_restores_start_values_from_any_state(slaves, trace):
    s = slaves()
    f = s.fmu
    f.setReal([GAIN, X], [3.0, 2.0])
    f.setString([PREFIX], ["p:"])
    s.to_step_mode(u=1.0)
    f.doStep(0.0, 0.5)
    assert f.getReal([X]) == [2.5]
    assert status(f.setReal, [GAIN], [1.0]) == fmi2Error  # now in the error state
    f.reset()
    assert last_call(trace)[1:3] == ("fmi2Reset", "error")
    assert status(f.getReal, [X]) == fmi2Error  # instantiated again: nothing readable
    f.reset()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    assert f.getReal([Y, X, YD]) == [0.0, 0.0, 0.0]
    assert f.getInteger([YI, STEPS, YE]) == [0, 0, 1]
    assert f.getString([YS]) == [b"qc:"]
    f.exitInitializationMode()
    assert f.getReal([U, GAIN, K, TERMINATE_AT]) == [0.0, 1.0, 0.0, -1.0]
    assert f.getString([US, PREFIX]) == [b"", b"qc:"]
    f.doStep(0.0, 0.01)  # time restarted at startTime
    assert len(illegal_calls(trace)) == 2


def test_trace_line_format(slaves, trace):
    s = slaves(name="fmt")
    s.to_step_mode()
    s.fmu.setReal([U], [0.25])
    s.fmu.doStep(0.0, 0.01)
    s.fmu.setString([US], ['a "q"\n'])
    lines = read_trace(trace)
    assert lines[0].startswith("fmt fmi2Instantiate startAndEnd fmuType=1 guid={")
    assert "fmt fmi2SetReal stepComplete nvr=1 vr=[0] value=[0.25]" in lines
    assert "fmt fmi2DoStep stepComplete t=0 h=0.01 noSetFMUStatePriorToCurrentPoint=1" in lines
    assert lines[-1] == 'fmt fmi2SetString stepComplete nvr=1 vr=[30] value=["a \\"q\\"\\n"]'


def test_up_to_date_fmu_is_not_rebuilt(strict_fmus):
    for variant, path in strict_fmus.items():
        mtime = path.stat().st_mtime_ns
        assert build_strict_fmu(path.parent, variant) == path
        assert path.stat().st_mtime_ns == mtime
        assert (path.parent / f".{variant}.sha256").read_text().strip()
