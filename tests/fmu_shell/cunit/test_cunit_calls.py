"""Call sequences on the C-law FMUs (fmu_shell/cunit/), loaded with FMPy, as
tests/fmus/test_strict_fmu.py and tests/fmu_shell/test_fmu_binary.py do for our other binaries:

* every call the permission table (fmu_shell/cunit/permissions.h) forbids returns Error with
  one log line "illegal call: FUNCTION in state STATE: why" naming the variable; the instance
  is then in its error state (reads allowed, steps not) until fmi2Reset/fmi3Reset;
* reads of every variable in Initialization Mode are answered (any causality);
* unknown value references, NULL arrays, NaN and infinite inputs, wrong types, wrong nValues,
  choices that are none of the law's, are refused;
* bad parameter values are refused at ExitInitializationMode naming the parameter (bounds of
  the description, then the law's own checks);
* sampling as the Python controller FMUs did (docs/controllers-in-c.md): Ts = m h checked at
  the first step, torques held between samples, 0 before the first, diagnostics at every
  sample; a failing law is an Error naming the law and the time.
"""

from __future__ import annotations

import ctypes
import math

import pytest
from cunit_support import Logged2, Logged3, status
from fmpy.fmi2 import fmi2Error, fmi2LastSuccessfulTime, fmi2OK, fmi2Terminated
from fmpy.fmi3 import fmi3Error

H = 1e-3


@pytest.fixture
def slave2(cdir):
    made = []

    def make(model="QcTestLaw", **kw):
        made.append(Logged2(cdir(model, "2.0"), **kw))
        return made[-1]

    yield make
    for s in made:
        s.free()


@pytest.fixture
def slave3(cdir):
    made = []

    def make(model="QcTestLaw", **kw):
        made.append(Logged3(cdir(model, "3.0"), **kw))
        return made[-1]

    yield make
    for s in made:
        s.free()


def _setup(s):
    s.fmu.setupExperiment(startTime=0.0, stopTime=1.0)


def _init(s):
    _setup(s)
    s.fmu.enterInitializationMode()


def _step(s):
    _init(s)
    s.fmu.exitInitializationMode()


def _terminated(s):
    _step(s)
    s.fmu.doStep(0.0, H)
    s.fmu.terminate()


def _null_values(f, v):
    vr = (ctypes.c_uint * 1)(v["q[1]"])
    return f.fmi2GetReal(f.component, vr, 1, None)


def _null_vrs(f, v):
    values = (ctypes.c_double * 1)()
    return f.fmi2GetReal(f.component, None, 1, values)


# (id, prepare, call, function, state, rule)
ILLEGAL2 = [
    ("doStep-before-init", _setup, lambda f, v: f.doStep(0.0, H), "fmi2DoStep", "instantiated",
     "allowed only in state(s) stepComplete (FMI 2.0 section 4.2.4)"),
    ("enter-without-setup", lambda s: None, lambda f, v: f.enterInitializationMode(),
     "fmi2EnterInitializationMode", "instantiated", "fmi2SetupExperiment must be called"),
    ("get-in-instantiated", _setup, lambda f, v: f.getReal([v["T[1]"]]), "fmi2GetReal",
     "instantiated", "allowed only in state(s) initializationMode, stepComplete, stepFailed, "
     "stepCanceled, terminated, error"),
    ("set-input-instantiated", _setup, lambda f, v: f.setReal([v["q[1]"]], [2.0]),
     "fmi2SetReal", "instantiated", "q[1] (causality input): in instantiated only"),
    ("set-output-init", _init, lambda f, v: f.setReal([v["T[2]"]], [1.0]), "fmi2SetReal",
     "initializationMode", "T[2] (causality output): in initializationMode only"),
    ("set-output-step", _step, lambda f, v: f.setReal([v["F[1]"]], [1.0]), "fmi2SetReal",
     "stepComplete", "F[1] (causality output): in step mode only"),
    ("set-fixed-parameter-step", _step, lambda f, v: f.setReal([v["gains.d"]], [1.0]),
     "fmi2SetReal", "stepComplete", "gains.d (causality parameter): in step mode only"),
    ("set-choice-step", _step, lambda f, v: f.setString([v["mode.gain_set"]], ["stiff"]),
     "fmi2SetString", "stepComplete", "mode.gain_set (causality parameter)"),
    ("set-in-terminated", _terminated, lambda f, v: f.setReal([v["u_des"]], [1.0]),
     "fmi2SetReal", "terminated", "allowed only in state(s) instantiated, initializationMode, "
     "stepComplete"),
    ("integer-get-of-real", _step, lambda f, v: f.getInteger([v["T[1]"]]), "fmi2GetInteger",
     "stepComplete", "T[1] is of type Real, not Integer"),
    ("real-get-of-string", _step, lambda f, v: f.getReal([v["mode.gain_set"]]), "fmi2GetReal",
     "stepComplete", "mode.gain_set is of type String, not Real"),
    ("boolean-set-of-integer", _init, lambda f, v: f.setBoolean([v["mode.period"]], [True]),
     "fmi2SetBoolean", "initializationMode", "mode.period is of type Integer, not Boolean"),
    ("unknown-vr", _step, lambda f, v: f.getReal([999]), "fmi2GetReal", "stepComplete",
     "value reference 999 is none of this FMU's"),
    ("unknown-vr-among-good", _init, lambda f, v: f.setReal([v["q[1]"], 10**6], [1.0, 2.0]),
     "fmi2SetReal", "initializationMode", "value reference 1000000 is none of this FMU's"),
    ("null-values", _step, _null_values, "fmi2GetReal", "stepComplete",
     "values array is NULL"),
    ("null-value-references", _step, _null_vrs, "fmi2GetReal", "stepComplete",
     "valueReferences is NULL"),
    ("nan-input", _step, lambda f, v: f.setReal([v["q[2]"]], [math.nan]), "fmi2SetReal",
     "stepComplete", "q[2] = value 0 of the call: not a number (NaN)"),
    ("inf-input", _step, lambda f, v: f.setReal([v["u_des"]], [math.inf]), "fmi2SetReal",
     "stepComplete", "u_des = value 0 of the call: infinite (an input must be finite)"),
    ("nan-parameter", _init, lambda f, v: f.setReal([v["gains.k[1]"]], [math.nan]),
     "fmi2SetReal", "initializationMode", "gains.k[1] = value 0 of the call: not a number"),
    ("inf-parameter", _init, lambda f, v: f.setReal([v["gains.d"]], [math.inf]),
     "fmi2SetReal", "initializationMode", "gains.d = value 0 of the call: infinite (this "
     "parameter must be finite)"),
    ("bad-choice", _init, lambda f, v: f.setString([v["mode.gain_set"]], ["medium"]),
     "fmi2SetString", "initializationMode",
     'mode.gain_set = value 0 of the call: "medium" is none of the choices soft, stiff'),
    ("doStep-wrong-time", _step, lambda f, v: f.doStep(0.5, H), "fmi2DoStep", "stepComplete",
     "differs from the FMU's time"),
    ("doStep-beyond-stop", _step, lambda f, v: f.doStep(0.0, 2.0), "fmi2DoStep",
     "stepComplete", "beyond the stopTime"),
    ("doStep-zero-step", _step, lambda f, v: f.doStep(0.0, 0.0), "fmi2DoStep", "stepComplete",
     "must be finite and > 0"),
    ("doStep-terminated", _terminated, lambda f, v: f.doStep(H, H), "fmi2DoStep", "terminated",
     "allowed only in state(s) stepComplete"),
    ("terminate-instantiated", _setup, lambda f, v: f.terminate(), "fmi2Terminate",
     "instantiated", "allowed only in state(s) stepComplete, stepFailed"),
    ("exit-twice", _step, lambda f, v: f.exitInitializationMode(),
     "fmi2ExitInitializationMode", "stepComplete", "allowed only in state(s) "
     "initializationMode"),
    ("setup-in-init", _init, lambda f, v: f.setupExperiment(startTime=0.0),
     "fmi2SetupExperiment", "initializationMode", "allowed only in state(s) instantiated"),
    ("status-in-init", _init, lambda f, v: f.getBooleanStatus(fmi2Terminated),
     "fmi2GetBooleanStatus", "initializationMode", "allowed only in state(s) stepComplete"),
    ("cancelStep", _step, lambda f, v: f.cancelStep(), "fmi2CancelStep", "stepComplete",
     "no step is in progress"),
    ("unknown-log-category", _setup, lambda f, v: f.setDebugLogging(True, ["logEverything"]),
     "fmi2SetDebugLogging", "instantiated", "unknown log category logEverything"),
    ("directional-derivative", _step,
     lambda f, v: f.getDirectionalDerivative([v["T[1]"]], [v["q[1]"]], [1.0]),
     "fmi2GetDirectionalDerivative", "stepComplete", "providesDirectionalDerivative is false"),
    ("input-derivatives", _step,
     lambda f, v: f.setRealInputDerivatives([v["q[1]"]], [1], [1.0]),
     "fmi2SetRealInputDerivatives", "stepComplete", "canInterpolateInputs is false"),
    ("set-null-fmu-state", _step, lambda f, v: f.setFMUstate(None), "fmi2SetFMUstate",
     "stepComplete", "the FMU state is NULL"),
]


@pytest.mark.parametrize(("prepare", "call", "function", "state", "rule"),
                         [c[1:] for c in ILLEGAL2], ids=[c[0] for c in ILLEGAL2])
def test_illegal_fmi2_call_returns_error_and_logs(slave2, prepare, call, function, state, rule):
    s = slave2()
    prepare(s)
    s.log.clear()
    assert status(call, s.fmu, s.vr) == fmi2Error
    assert len(s.log) == 1, s.log
    level, category, message = s.log[0]
    assert (level, category) == (fmi2Error, "logStatusError")
    assert message.startswith(f"illegal call: {function} in state {state}: "), message
    assert rule in message, message
    # in the error state reading is still allowed, stepping is not
    s.fmu.getReal([s.vr["T[1]"]])
    assert status(s.fmu.doStep, 0.0, H) == fmi2Error
    assert "in state error" in s.log[-1][2]
    # fmi2Reset: instantiated with the start values again; a full run works
    s.fmu.reset()
    _step(s)
    s.fmu.doStep(0.0, H)
    assert s.fmu.getReal([s.vr["T[1]"], s.vr["T[2]"]]) == [2.5, 5.0]  # 10 (0.25 - 0), 20 ..


def test_refused_set_changes_nothing(slave2):
    s = slave2()
    _init(s)
    v = s.vr
    assert status(s.fmu.setReal, [v["q[1]"], v["q[2]"]], [0.5, math.nan]) == fmi2Error
    s.fmu.reset()
    _init(s)
    assert s.fmu.getReal([v["q[1]"], v["q[2]"]]) == [0.0, 0.0]


def test_every_variable_is_read_in_initialization_mode(slave2, cdir):
    for model in ("QcTestLaw", "StandPD"):
        s = slave2(model)
        _init(s)
        by_type: dict[str, list] = {}
        for var in s.md.modelVariables:
            by_type.setdefault(var.type, []).append(var)
        getters = {"Real": s.fmu.getReal, "Integer": s.fmu.getInteger,
                   "Boolean": s.fmu.getBoolean, "String": s.fmu.getString}
        for typ, variables in by_type.items():
            values = getters[typ]([var.valueReference for var in variables])
            for var, value in zip(variables, values, strict=True):  # each alone, too
                assert getters[typ]([var.valueReference]) == [value]
                if var.start is None:  # calculated outputs: 0 before the first sample
                    assert value == 0, var.name
                elif typ == "Real":
                    assert value == float(var.start), var.name
                elif typ == "String":
                    assert value.decode() == var.start
                elif typ == "Boolean":
                    assert value == (var.start == "true"), var.name
                else:
                    assert value == int(var.start), var.name
        assert not [m for _, _, m in s.log if "illegal" in m]


def _exit_refused(s, setter, name, value):
    _init(s)
    setter([s.vr[name]], [value])
    s.log.clear()
    assert status(s.fmu.exitInitializationMode) == fmi2Error
    (error,) = s.errors()
    return error


@pytest.mark.parametrize(("name", "kind", "value", "message"), [
    ("gains.k[2]", "Real", -1.0, "fmi2ExitInitializationMode: parameter gains.k[2] = -1: below "
     "its minimum 0 (modelDescription.xml)"),
    ("mode.period", "Integer", 0, "fmi2ExitInitializationMode: parameter mode.period = 0: below "
     "its minimum 1 (modelDescription.xml)"),
    ("control.sample_period", "Real", 0.0, "fmi2ExitInitializationMode: control law QcTestLaw "
     "refused its parameters: control.sample_period = 0: expected a finite number > 0"),
    ("limits.torque", "Real", -0.5, "parameter limits.torque = -0.5: below its minimum 0"),
])
def test_bad_parameter_is_refused_at_exit_naming_it(slave2, name, kind, value, message):
    s = slave2()
    setter = {"Real": s.fmu.setReal, "Integer": s.fmu.setInteger}[kind]
    assert message in _exit_refused(s, setter, name, value)
    assert status(s.fmu.doStep, 0.0, H) == fmi2Error  # error state


def test_bad_standpd_parameter_is_refused_by_the_law(slave2):
    s = slave2("StandPD")
    error = _exit_refused(s, s.fmu.setReal, "gains.torque_limit", 0.0)
    assert error.startswith("fmi2ExitInitializationMode: control law StandPD refused its "
                            "parameters: ")
    assert "gains.torque_limit" in error


def test_parameters_of_every_kind_reach_the_law(slave2):
    s = slave2()
    v = s.vr
    _init(s)
    s.fmu.setString([v["mode.gain_set"]], ["stiff"])
    s.fmu.setReal([v["limits.torque"]], [math.inf])  # allowed: nonnegative_or_inf
    s.fmu.setReal([v["u_des"]], [1.0])
    s.fmu.exitInitializationMode()
    s.fmu.doStep(0.0, H)
    assert s.fmu.getReal([v["T[1]"], v["T[2]"]]) == [30.0, 60.0]  # x3, u_des 1
    assert s.fmu.getString([v["mode.gain_set"]]) == [b"stiff"]
    s2 = slave2(name="other")
    _init(s2)
    s2.fmu.setBoolean([s2.vr["mode.enabled"]], [False])
    s2.fmu.setReal([s2.vr["limits.torque"]], [1.5])
    s2.fmu.exitInitializationMode()
    s2.fmu.doStep(0.0, H)
    assert s2.fmu.getReal([s2.vr["T[1]"]]) == [0.0]
    assert s2.fmu.getBoolean([s2.vr["mode.enabled"]]) == [False]


def reference(steps: int, every: int, period: int, q, dq, contact, u):
    """QcTestLaw behind a sampled FMU (docs/controllers-in-c.md, "Sampling"), in Python: the
    outputs after each step (T[1], T[2], phase, effort)."""
    out, held, phase, effort = [], (0.0, 0.0, 0, 0.0), 0, 0.0
    for n in range(steps):
        if n % every == 0:
            t = []
            for i, k in enumerate((10.0, 20.0)):
                x = k * 1.0 * (u[n] - q[n][i]) - 0.5 * dq[n][i]
                if contact[n]:
                    x *= 0.5
                t.append(x)
                effort += abs(x)
            held = (t[0], t[1], phase, effort)
            phase = (phase + 1) % period
        out.append(held)
    return out


@pytest.mark.parametrize("every", [1, 2, 5])
def test_sampling_and_hold_as_the_python_shell(slave2, every):
    s = slave2()
    v = s.vr
    _init(s)
    s.fmu.setReal([v["control.sample_period"]], [every * H])
    s.fmu.exitInitializationMode()
    steps = 23
    q = [(0.01 * n, -0.02 * n) for n in range(steps)]
    dq = [(0.3 - 0.01 * n, 0.1) for n in range(steps)]
    contact = [n % 3 == 0 for n in range(steps)]
    u = [0.25 + 0.001 * n for n in range(steps)]
    got = []
    for n in range(steps):
        s.fmu.setReal([v["q[1]"], v["q[2]"], v["dq[1]"], v["dq[2]"], v["u_des"]],
                      [*q[n], *dq[n], u[n]])
        s.fmu.setBoolean([v["contact[1]"]], [contact[n]])
        s.fmu.doStep(n * H, H)
        t1, t2, effort = s.fmu.getReal([v["T[1]"], v["T[2]"], v["effort"]])
        (phase,) = s.fmu.getInteger([v["phase"]])
        got.append((t1, t2, phase, effort))
        assert s.fmu.getReal([v["F[1]"], v["F[2]"]]) == [2 * t1, 2 * t2]
    assert got == reference(steps, every, 3, q, dq, contact, u)
    assert s.fmu.getRealStatus(fmi2LastSuccessfulTime) == steps * H
    assert not s.fmu.getBooleanStatus(fmi2Terminated)


def test_start_time_other_than_zero(slave2):
    s = slave2()
    s.fmu.setupExperiment(startTime=2.5)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    for n in range(4):
        s.fmu.doStep(2.5 + n * H, H)
    assert s.fmu.getInteger([s.vr["phase"]]) == [1]  # samples at steps 0 and 2
    assert status(s.fmu.doStep, 2.5, H) == fmi2Error


@pytest.mark.parametrize(("period", "steps", "message"), [
    (1.5e-3, [H], "fmi2DoStep: t = 0 s: controller sample period Ts = 0.0015 s is not an "
     "integer multiple of the communication step 0.001 s (ratio 1.5)"),
    (2e-3, [H, 2 * H], "fmi2DoStep: t = 0.001 s: communication step changed from 0.001 s to "
     "0.002 s; the sample grid needs a fixed step"),
])
def test_sample_grid_is_refused_when_it_does_not_fit(slave2, period, steps, message):
    s = slave2()
    _init(s)
    s.fmu.setReal([s.vr["control.sample_period"]], [period])
    s.fmu.exitInitializationMode()
    t = 0.0
    for h in steps[:-1]:
        s.fmu.doStep(t, h)
        t += h
    assert status(s.fmu.doStep, t, steps[-1]) == fmi2Error
    assert s.errors()[-1] == message


def test_step_size_jitter_of_a_counting_master_is_accepted(slave2):
    s = slave2()
    _step(s)
    t = 0.0
    for _ in range(10):  # libcosim: t_(n+1) - t_n in ns, varying in the last bits
        h = (round((t + H) * 1e9) - round(t * 1e9)) / 1e9 * (1 + 1e-12)
        assert status(s.fmu.doStep, t, h) == fmi2OK
        t += h


def test_failing_law_is_an_error_naming_law_and_time(slave2):
    s = slave2()
    _step(s)
    s.fmu.doStep(0.0, H)
    s.fmu.doStep(H, H)
    s.fmu.setReal([s.vr["u_des"]], [2e6])
    before = s.fmu.getReal([s.vr["T[1]"]])
    assert status(s.fmu.doStep, 2 * H, H) == fmi2Error
    assert s.errors() == ["fmi2DoStep: control law QcTestLaw failed at t = 0.002000 s: u_des = "
                          "2000000: expected at most 1e6"]
    assert s.fmu.getReal([s.vr["T[1]"]]) == before  # outputs as they were
    assert status(s.fmu.doStep, 2 * H, H) == fmi2Error  # error state


def test_log_categories_filter_and_percent_signs_survive(slave2):
    s = slave2()
    _init(s)
    s.fmu.setDebugLogging(True, ["logStatusError"])
    s.fmu.exitInitializationMode()  # its OK message is filtered
    assert s.log == []
    s2 = slave2(name="all")
    _init(s2)
    assert status(s2.fmu.setString, [s2.vr["mode.gain_set"]], ["50%"]) == fmi2Error
    assert '"50%" is none of the choices' in s2.log[-1][2]  # the logger's format: %% -> %
    s2.fmu.reset()
    _init(s2)
    s2.fmu.exitInitializationMode()
    assert s2.log[-1][:2] == (fmi2OK, "logAll")
    assert s2.log[-1][2] == "control law QcTestLaw (C, state_version 3) started at t0 = 0 s"
    s2.fmu.setDebugLogging(False, [])
    n = len(s2.log)
    s2.fmu.doStep(0.0, H)
    assert status(s2.fmu.doStep, 0.5, H) == fmi2Error  # errors pass with logging off
    assert len(s2.log) == n + 1


def test_instantiate_refuses_another_guid_and_model_exchange(cdir):
    from fmpy import read_model_description
    from fmpy.fmi2 import (
        FMU2Slave,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
        fmi2ModelExchange,
    )

    d = cdir("QcTestLaw", "2.0")
    md = read_model_description(str(d))
    log = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda e, n, st, c, m: log.append(m.decode()))
    other = FMU2Slave(guid="{not-this-one}", unzipDirectory=str(d),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    with pytest.raises(Exception, match="instantiate"):
        other.instantiate(callbacks=cb)
    assert log == [f"fmi2Instantiate: GUID {{not-this-one}} does not match this binary's "
                   f"{md.guid} (a modelDescription.xml of another build?)"]
    log.clear()
    component = other.fmi2Instantiate(b"x", fmi2ModelExchange, md.guid.encode(), b"",
                                      ctypes.byref(cb), 0, 0)
    assert not component
    assert log == ["fmi2Instantiate: QcTestLaw is a co-simulation FMU; Model Exchange is not "
                   "supported"]


# ----------------------------------------------------------------------------- FMI 3.0


def _init3(s, start=0.0):
    s.fmu.enterInitializationMode(startTime=start, stopTime=1.0)


def _step3(s):
    _init3(s)
    s.fmu.exitInitializationMode()


ILLEGAL3 = [
    ("doStep-instantiated", lambda s: None, lambda f, v: f.doStep(0.0, H), "fmi3DoStep",
     "Instantiated", "allowed only in state(s) Step Mode (FMI 3.0 section 4.2)"),
    ("get-instantiated", lambda s: None, lambda f, v: f.getFloat64([v["T"]], 2),
     "fmi3GetFloat64", "Instantiated", "allowed only in state(s) Initialization Mode, "
     "Step Mode, Step Discarded, Terminated, Error"),
    ("set-output-step", _step3, lambda f, v: f.setFloat64([v["T"]], [1.0, 2.0]),
     "fmi3SetFloat64", "Step Mode", "T[1] (causality output): in step mode only"),
    ("set-parameter-step", _step3, lambda f, v: f.setInt64([v["mode.period"]], [2]),
     "fmi3SetInt64", "Step Mode", "mode.period (causality parameter): in step mode only"),
    ("wrong-nvalues", _step3, lambda f, v: f.getFloat64([v["q"]], 1), "fmi3GetFloat64",
     "Step Mode", "nValues = 1, but the 1 value references have 2 values"),
    ("wrong-nvalues-set", _init3, lambda f, v: f.setFloat64([v["q"], v["dq"]], [1.0, 2.0, 3.0]),
     "fmi3SetFloat64", "Initialization Mode", "nValues = 3, but the 2 value references have "
     "4 values"),
    ("int64-get-of-float64", _step3, lambda f, v: f.getInt64([v["T"]], 2), "fmi3GetInt64",
     "Step Mode", "T is of type Float64, not Int64"),
    ("float64-get-of-int64", _step3, lambda f, v: f.getFloat64([v["phase"]]), "fmi3GetFloat64",
     "Step Mode", "phase is of type Int64, not Float64"),
    ("int32-type", _step3, lambda f, v: f.getInt32([v["phase"]]), "fmi3GetInt32", "Step Mode",
     "this FMU has no Int32 variables"),
    ("float32-set", _init3, lambda f, v: f.setFloat32([v["u_des"]], [1.0]), "fmi3SetFloat32",
     "Initialization Mode", "this FMU has no Float32 variables"),
    ("set-time", _init3, lambda f, v: f.setFloat64([v["time"]], [1.0]), "fmi3SetFloat64",
     "Initialization Mode", "is the independent variable: a Float64 that can only be read"),
    ("unknown-vr", _step3, lambda f, v: f.getFloat64([12345]), "fmi3GetFloat64", "Step Mode",
     "value reference 12345 is none of this FMU's"),
    ("nan-array-element", _step3, lambda f, v: f.setFloat64([v["dq"]], [0.0, math.nan]),
     "fmi3SetFloat64", "Step Mode", "dq[2] = value 1 of the call: not a number (NaN)"),
    ("int64-out-of-range", _init3, lambda f, v: f.setInt64([v["mode.period"]], [2**40]),
     "fmi3SetInt64", "Initialization Mode", "outside the range of this FMU's integers"),
    ("bad-choice", _init3, lambda f, v: f.setString([v["mode.gain_set"]], ["hard"]),
     "fmi3SetString", "Initialization Mode", '"hard" is none of the choices soft, stiff'),
    ("event-mode", _step3, lambda f, v: f.enterEventMode(), "fmi3EnterEventMode", "Step Mode",
     "this FMU has no Event Mode"),
    ("configuration-mode", lambda s: None, lambda f, v: f.enterConfigurationMode(),
     "fmi3EnterConfigurationMode", "Instantiated", "no structural parameters"),
    ("terminate-init", _init3, lambda f, v: f.terminate(), "fmi3Terminate",
     "Initialization Mode", "allowed only in state(s) Step Mode, Step Discarded"),
    ("doStep-wrong-time", _step3, lambda f, v: f.doStep(0.25, H), "fmi3DoStep", "Step Mode",
     "differs from the FMU's time"),
]


@pytest.mark.parametrize(("prepare", "call", "function", "state", "rule"),
                         [c[1:] for c in ILLEGAL3], ids=[c[0] for c in ILLEGAL3])
def test_illegal_fmi3_call_returns_error_and_logs(slave3, prepare, call, function, state, rule):
    s = slave3()
    prepare(s)
    s.log.clear()
    assert status(call, s.fmu, s.vr) == fmi3Error
    assert len(s.log) == 1, s.log
    level, category, message = s.log[0]
    assert (level, category) == (fmi3Error, "logStatusError")
    assert message.startswith(f"illegal call: {function} in state {state}: "), message
    assert rule in message, message
    s.fmu.getFloat64([s.vr["T"]], 2)  # reads allowed in Error
    assert status(s.fmu.doStep, 0.0, H) == fmi3Error
    assert "in state Error" in s.log[-1][2]
    s.fmu.reset()
    _step3(s)
    s.fmu.doStep(0.0, H)
    assert s.fmu.getFloat64([s.vr["T"]], 2) == [2.5, 5.0]


def test_fmi3_inputs_in_instantiated_arrays_and_time(slave3):
    s = slave3()
    v = s.vr
    s.fmu.setFloat64([v["q"], v["u_des"]], [0.05, -0.05, 0.5])  # inputs: legal in Instantiated
    _init3(s, start=0.5)
    values = s.fmu.getFloat64([v["time"], v["q"], v["control.sample_period"]], 4)
    assert values == [0.5, 0.05, -0.05, 2e-3]
    assert s.fmu.getBoolean([v["contact"], v["mode.enabled"]], 2) == [False, True]
    assert s.fmu.getInt64([v["mode.period"], v["phase"]]) == [3, 0]
    assert s.fmu.getString([v["mode.gain_set"]]) == ["soft"]
    assert s.fmu.getFloat64([v["F"], v["T"], v["effort"]], 5) == [0.0] * 5
    s.fmu.exitInitializationMode()
    event, terminate, early, last = s.fmu.doStep(0.5, H)
    assert (event, terminate, early, last) == (False, False, False, 0.5 + H)
    assert s.fmu.getFloat64([v["T"]], 2) == [10 * 0.45, 20 * 0.55]
    assert s.fmu.getFloat64([v["time"]]) == [0.5 + H]


def test_fmi3_null_arrays_and_event_mode_instantiation(slave3, cdir):
    s = slave3()
    _step3(s)
    vr = (ctypes.c_uint32 * 1)(s.vr["T"])
    assert status(s.fmu.fmi3GetFloat64, s.fmu.component, vr, 1, None, 2) == fmi3Error
    assert "values array is NULL" in s.log[-1][2]
    from fmpy import read_model_description
    from fmpy.fmi3 import FMU3Slave

    d = cdir("QcTestLaw", "3.0")
    md = read_model_description(str(d))
    log = []
    f = FMU3Slave(guid=md.guid, unzipDirectory=str(d),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    with pytest.raises(Exception, match="instantiate"):
        f.instantiate(eventModeUsed=True, logMessage=lambda e, st, c, m: log.append(m.decode()))
    assert log == ["fmi3InstantiateCoSimulation: eventModeUsed is true, but this FMU has no "
                   "Event Mode (hasEventMode is false)"]


def test_fmi3_bad_parameter_at_exit(slave3):
    s = slave3()
    _init3(s)
    s.fmu.setFloat64([s.vr["gains.k"]], [1.0, -2.0])
    s.log.clear()
    assert status(s.fmu.exitInitializationMode) == fmi3Error
    assert s.errors() == ["fmi3ExitInitializationMode: parameter gains.k[2] = -2: below its "
                          "minimum 0 (modelDescription.xml)"]
