"""Our FMU binary (``fmu_shell/binary/``) from outside: hosts with and without Python.

* a C host of our own (``tests/fmus/c_host.c``) started with ``env -i`` loads the plant and the
  Raibert controller with ``dlopen(RTLD_NOW | RTLD_LOCAL)``, trots 3 s Jacobi-style at 1 ms and
  matches our master's body height (also with every call from a fresh thread);
* the FMU names what is missing when its Python is gone, and refuses a Python host of another
  version;
* the FMI 2.0 state machine: illegal calls return fmi2Error and are logged; every status from
  the Python side; FMU state get/set/serialize; log categories; reset;
* values the binary refuses (strings and names not UTF-8, Integers beyond 32 bits for FMI 2.0)
  and the arrays it may touch (contiguous, writable, of the variable's type; by name);
* the sources compile as C99 without warnings, also in their test builds.

The sanitizer, allocation-failure, thread, interface and fuzz tests of the binary are in
``tests/fmu_shell/sanitize/`` and ``tests/fmu_shell/fuzz/``.
"""

from __future__ import annotations

import math
import os
import pickle
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import (
    fmi2Discard,
    fmi2Error,
    fmi2Fatal,
    fmi2LastSuccessfulTime,
    fmi2OK,
    fmi2Terminated,
    fmi2Warning,
)
from fmus import trot_wiring
from fmus.fmi_slave import LoggedSlave, status
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.export.builder import FMU_SPECS, FmuSpec, build_fmu
from quadcosim.cosim.paths import DEFAULT_FMU3_DIR
from quadcosim.cosim.results.reading import read_run
from quadcosim.cosim.run.runner import RunRequest, run

TROT_TIME = 3.0
H = 1e-3


@pytest.fixture(scope="module")
def our_fmus() -> dict[str, Path]:
    """The project's FMUs of Python units (the C-law controllers have a shell of their own,
    tests/fmu_shell/cunit/)."""
    return {name: build_fmu(spec) for name, spec in FMU_SPECS.items()
            if isinstance(spec, FmuSpec)}


@pytest.fixture(scope="module")
def controller_fmu() -> Path:
    """The Raibert controller as ``quadcosim build`` makes it (a C law)."""
    return build_fmu(FMU_SPECS["raibert"])


def unzip(fmu: Path, where: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(where)
    return where


def run_c_host(c_host: Path, wires: Path, out: Path, steps: int, *extra: str):
    return subprocess.run(["env", "-i", str(c_host), str(wires), str(out), str(steps), str(H),
                           *extra], capture_output=True, text=True, timeout=600)


# ----------------------------------------------------------------------------- the files
def test_binaries_have_no_python_symbols_and_only_linux64(our_fmus, tmp_path):
    nm = shutil.which("nm")
    for name, fmu in our_fmus.items():
        with zipfile.ZipFile(fmu) as z:
            binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
            cfg = z.read("resources/python.cfg").decode()
        ident = read_model_description(str(fmu)).coSimulation.modelIdentifier
        assert binaries == [f"binaries/linux64/{ident}.so",
                            f"binaries/linux64/{ident}_python.so",
                            f"binaries/linux64/{ident}_worker"], name
        assert "version=3.11" in cfg and "libpython=" in cfg and "home=" in cfg
        if nm:
            d = unzip(fmu, tmp_path / name)
            undefined = subprocess.run([nm, "-D", "--undefined-only",
                                        str(d / f"binaries/linux64/{ident}.so")],
                                       capture_output=True, text=True, check=True).stdout
            assert "Py" not in undefined, undefined


# ----------------------------------------------------------------------------- a C host
@pytest.fixture(scope="module")
def trot_dirs(our_fmus, controller_fmu, tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("trot")
    return (unzip(our_fmus["plant"], root / "plant"),
            unzip(controller_fmu, root / "controller"))


@pytest.fixture(scope="module")
def master_trot(our_fmus, tmp_path_factory) -> np.ndarray:
    out = tmp_path_factory.mktemp("master") / "run"
    result = run(RunRequest(system=load_system("trot"), stop_time=TROT_TIME, step=H,
                            out_dir=out, plots=False))
    assert result.summary["status"] == "completed"
    return read_run(out).results


def test_c_host_in_empty_environment_trots_like_the_master(c_host, trot_dirs, master_trot,
                                                            tmp_path):
    wires = trot_wiring(*trot_dirs, tmp_path / "wiring.txt")
    steps = round(TROT_TIME / H)
    p = run_c_host(c_host, wires, tmp_path / "one.csv", steps)
    assert p.returncode == 0, p.stderr[-3000:]
    ours = np.genfromtxt(tmp_path / "one.csv", delimiter=",", names=True)
    assert len(ours) == steps + 1 == len(master_trot)
    np.testing.assert_array_equal(ours["time"], master_trot["time"])
    # results.csv holds 12 significant digits: round-off of the file, not of the runs
    assert np.abs(ours["value"] - master_trot["q[3]"]).max() <= 1e-12
    assert 0.3 < ours["value"].min() and ours["value"].max() < 0.6  # it trots, no fall
    # every FMI call from a new thread (joined before the next call): the same numbers
    p = run_c_host(c_host, wires, tmp_path / "threads.csv", steps, "threads")
    assert p.returncode == 0, p.stderr[-3000:]
    assert (tmp_path / "threads.csv").read_bytes() == (tmp_path / "one.csv").read_bytes()


def _single_unit_wiring(fmu_dir: Path, path: Path) -> Path:
    md = read_model_description(str(fmu_dir))
    vr = next(v.valueReference for v in md.modelVariables if v.causality == "output"
              and v.type == "Real")
    path.write_text(f"unit u {fmu_dir} {md.coSimulation.modelIdentifier} {md.guid}\n"
                    f"watch u {vr}\n")
    return path


def test_missing_python_fails_instantiate_with_one_line(c_host, our_fmus, tmp_path):
    d = unzip(our_fmus["leg2d"], tmp_path / "leg2d")
    cfg = d / "resources" / "python.cfg"
    gone = "/nonexistent/lib/libpython3.11.so.1.0"
    cfg.write_text("\n".join(f"libpython={gone}" if line.startswith("libpython=") else line
                             for line in cfg.read_text().splitlines()) + "\n")
    p = run_c_host(c_host, _single_unit_wiring(d, tmp_path / "w.txt"), tmp_path / "o.csv", 1)
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("[")]
    assert len(lines) == 1, p.stderr
    assert f"cannot start Python 3.11: {gone} is missing" in lines[0]
    assert "fmi2Instantiate returned NULL" in p.stderr


def test_python_host_of_another_version_is_refused(our_fmus, tmp_path):
    d = unzip(our_fmus["leg2d"], tmp_path / "leg2d")
    cfg = d / "resources" / "python.cfg"
    cfg.write_text(cfg.read_text().replace("version=3.11", "version=3.10"))
    md = read_model_description(str(d))
    with pytest.raises(Exception, match="instantiate"):
        LoggedSlave(md, str(d), md.coSimulation.modelIdentifier)
    # the logger is gone with the failed instance; instantiate again to read the message
    log = []
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda e, n, s, c, m: log.append(m.decode()))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(d),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    with pytest.raises(Exception, match="instantiate"):
        fmu.instantiate(callbacks=cb)
    assert len(log) == 1
    assert "this FMU was built for Python 3.10" in log[0]
    assert "the process runs Python 3.11." in log[0]


def test_fmpy_simulates_each_fmu_alone(our_fmus):
    for name, fmu in our_fmus.items():
        r = fmpy.simulate_fmu(str(fmu), stop_time=0.1, output_interval=H)
        assert len(r) == 101, name
        assert all(np.isfinite(r[f]).all() for f in r.dtype.names), name
        if name == "plant":  # no torque: the robot sags from its initial height
            assert r["q[3]"][-1] < r["q[3]"][0]


# ----------------------------------------------------------------------------- FMI rules
@pytest.fixture(scope="session")
def status_py(status_py):
    """The QcStatusPy FMU of ``tests/conftest.py``, or (``QUADCOSIM_STATUS_PY_DIR``, set by
    ``tests/fmu_shell/sanitize/test_binary_sanitizers.py``) a copy with sanitized binaries:
    then the tests below run under AddressSanitizer and UndefinedBehaviorSanitizer."""
    where = os.environ.get("QUADCOSIM_STATUS_PY_DIR")
    if where:
        return read_model_description(where), where
    return status_py


@pytest.fixture
def slave(status_py):
    made = []

    def make(logging=True, name="qc"):
        md, d = status_py
        made.append(LoggedSlave(md, d, "QcStatusPy", name, logging))
        return made[-1]

    yield make
    for s in made:
        s.free()


def vr(status_py, name: str) -> int:
    return next(v.valueReference for v in status_py[0].modelVariables if v.name == name)


def _setup(s):
    s.fmu.setupExperiment(startTime=0.0, stopTime=1.0)


def _init(s):
    _setup(s)
    s.fmu.enterInitializationMode()


def _step(s):
    _init(s)
    s.fmu.exitInitializationMode()


def _discarded(s, mode_vr):
    _step(s)
    s.fmu.setInteger([mode_vr], [2])
    assert status(s.fmu.doStep, 0.0, 0.01) == fmi2Discard


ILLEGAL = [
    ("doStep-before-init", _setup, lambda f, v: f.doStep(0.0, 0.01), "fmi2DoStep",
     "instantiated", "allowed only in state(s) stepComplete"),
    ("enter-without-setup", lambda s: None, lambda f, v: f.enterInitializationMode(),
     "fmi2EnterInitializationMode", "instantiated", "fmi2SetupExperiment must be called"),
    ("set-input-instantiated", _setup, lambda f, v: f.setReal([v["u"]], [2.0]), "fmi2SetReal",
     "instantiated", "u (causality input)"),
    ("set-output-step-mode", _step, lambda f, v: f.setReal([v["y"]], [1.0]), "fmi2SetReal",
     "stepComplete", "y (causality output)"),
    ("integer-get-of-real", _step, lambda f, v: f.getInteger([v["y"]]), "fmi2GetInteger",
     "stepComplete", "is of type Real, not Integer"),
    ("unknown-vr", _step, lambda f, v: f.getReal([999]), "fmi2GetReal", "stepComplete",
     "value reference 999 is none of this FMU's"),
    ("nan-input", _step, lambda f, v: f.setReal([v["u"]], [math.nan]), "fmi2SetReal",
     "stepComplete", "not a finite number"),
    ("inf-input", _step, lambda f, v: f.setReal([v["u"]], [math.inf]), "fmi2SetReal",
     "stepComplete", "only a parameter may be infinite"),
    ("doStep-wrong-time", _step, lambda f, v: f.doStep(0.5, 0.01), "fmi2DoStep",
     "stepComplete", "differs from the FMU's time"),
    ("doStep-beyond-stop", _step, lambda f, v: f.doStep(0.0, 2.0), "fmi2DoStep",
     "stepComplete", "beyond the stopTime"),
    ("doStep-zero-step", _step, lambda f, v: f.doStep(0.0, 0.0), "fmi2DoStep", "stepComplete",
     "must be finite and > 0"),
    ("doStep-after-discard", "discard", lambda f, v: f.doStep(0.0, 0.01), "fmi2DoStep",
     "stepFailed", "allowed only in state(s) stepComplete"),
    ("terminate-instantiated", _setup, lambda f, v: f.terminate(), "fmi2Terminate",
     "instantiated", "allowed only in state(s) stepComplete, stepFailed"),
    ("status-in-init", _init, lambda f, v: f.getBooleanStatus(fmi2Terminated),
     "fmi2GetBooleanStatus", "initializationMode", "allowed only in state(s) stepComplete"),
    ("cancelStep", _step, lambda f, v: f.cancelStep(), "fmi2CancelStep", "stepComplete",
     "no step is in progress"),
    ("unknown-log-category", _setup, lambda f, v: f.setDebugLogging(True, ["logEverything"]),
     "fmi2SetDebugLogging", "instantiated", "unknown log category logEverything"),
]


@pytest.mark.parametrize(("prepare", "call", "function", "state", "rule"),
                         [c[1:] for c in ILLEGAL], ids=[c[0] for c in ILLEGAL])
def test_illegal_call_returns_error_and_logs(slave, status_py, prepare, call, function, state,
                                             rule):
    s = slave()
    v = {n: vr(status_py, n) for n in ("u", "y", "mode")}
    if prepare == "discard":
        _discarded(s, v["mode"])
    else:
        prepare(s)
    s.log.clear()
    assert status(call, s.fmu, v) == fmi2Error
    assert len(s.log) == 1, s.log
    level, category, message = s.log[0]
    assert (level, category) == (fmi2Error, "logStatusError")
    assert message.startswith(f"illegal call: {function} in state {state}: "), message
    assert rule in message
    # in the error state reading is still allowed, stepping is not
    s.fmu.getReal([v["y"]])
    assert status(s.fmu.doStep, 0.0, 0.01) == fmi2Error
    assert "in state error" in s.log[-1][2]
    # fmi2Reset brings the instance back to instantiated: a full run works again
    s.fmu.reset()
    _step(s)
    s.fmu.doStep(0.0, 0.01)
    assert s.fmu.getReal([v["y"]]) == [pytest.approx(0.01)]


def test_every_variable_is_read_in_initialization_mode(slave, status_py):
    """As the FMI project's Reference-FMUs do (and libcosim's last-value observer relies on):
    in initializationMode a get of any variable is answered, inputs, parameters and locals
    too; reads change nothing, and the set rules of that state still hold."""
    s = slave()
    v = {n: vr(status_py, n) for n in ("u", "mode", "y", "flag", "label", "gain")}
    _init(s)
    s.log.clear()
    assert s.fmu.getReal([v["u"], v["y"], v["gain"]]) == [1.0, 0.0, 1.0]
    assert s.fmu.getInteger([v["mode"]]) == [0]
    assert s.fmu.getBoolean([v["flag"]]) == [False]
    assert s.fmu.getString([v["label"]]) == [b"start"]
    assert s.log == []
    s.fmu.setReal([v["u"]], [2.0])  # inputs may be set there
    assert s.fmu.getReal([v["u"]]) == [2.0]
    assert status(s.fmu.setReal, [v["y"]], [1.0]) == fmi2Error  # outputs may not
    assert "y (causality output)" in s.log[-1][2]


@pytest.mark.parametrize(("mode", "expected", "message"), [
    (1, fmi2Warning, "mode 1: a warning"),
    (2, fmi2Discard, None),
    (3, fmi2Error, "mode 3: an error"),
    (4, fmi2Fatal, "mode 4: fatal"),
    (5, fmi2Error, "do_step: ZeroDivisionError: division by zero (qc_status_py_fmu.py:"),
])
def test_every_status_from_python(slave, status_py, mode, expected, message):
    s = slave()
    _step(s)
    s.fmu.setInteger([vr(status_py, "mode")], [mode])
    assert status(s.fmu.fmi2DoStep, s.fmu.component, 0.0, 0.01, True) == expected
    if message is not None:
        assert any(message in m for _, _, m in s.log), s.log
    if expected == fmi2Discard:  # stepFailed: status queries allowed, not terminated
        assert s.fmu.getRealStatus(fmi2LastSuccessfulTime) == 0.0
        assert not s.fmu.getBooleanStatus(fmi2Terminated)
    if expected == fmi2Fatal:  # only fmi2FreeInstance is allowed now
        assert status(s.fmu.getReal, [vr(status_py, "y")]) == fmi2Error


def test_unit_ends_the_simulation(slave, status_py):
    s = slave()
    _step(s)
    s.fmu.doStep(0.0, 0.01)
    s.fmu.setInteger([vr(status_py, "mode")], [6])
    assert status(s.fmu.doStep, 0.01, 0.01) == fmi2Discard
    assert s.fmu.getBooleanStatus(fmi2Terminated)
    assert s.fmu.getRealStatus(fmi2LastSuccessfulTime) == 0.01
    s.fmu.terminate()


def test_log_messages_keep_percent_signs_and_categories_filter(slave, status_py):
    s = slave()
    _step(s)
    mode = vr(status_py, "mode")
    s.fmu.setInteger([mode], [7])
    s.fmu.doStep(0.0, 0.01)
    assert s.log[-1] == (fmi2OK, "logAll", "100% of start at %d %s t = 0.0")
    # only warnings: the OK message is filtered, the warning passes, errors always pass
    s.fmu.setDebugLogging(True, ["logStatusWarning"])
    n = len(s.log)
    s.fmu.doStep(0.01, 0.01)
    assert len(s.log) == n
    s.fmu.setInteger([mode], [1])
    s.fmu.doStep(0.02, 0.01)
    assert s.log[-1][:2] == (fmi2Warning, "logStatusWarning")
    s.fmu.setDebugLogging(False, [])
    n = len(s.log)
    s.fmu.doStep(0.03, 0.01)
    assert len(s.log) == n
    s.fmu.setInteger([mode], [3])
    assert status(s.fmu.doStep, 0.04, 0.01) == fmi2Error
    assert s.log[-1][:2] == (fmi2Error, "logStatusError")


def test_strings_and_plain_python_variables(slave, status_py):
    s = slave()
    label, gain, y = (vr(status_py, n) for n in ("label", "gain", "y"))
    s.fmu.setString([label], ["walker"])
    s.fmu.setReal([gain], [3.0])
    _step(s)
    assert s.fmu.getString([label]) == [b"walker"]
    s.fmu.doStep(0.0, 0.01)
    assert s.fmu.getReal([y, gain]) == [pytest.approx(0.03), 3.0]
    s.fmu.setReal([gain], [1.0])  # tunable: settable in stepComplete
    s.fmu.doStep(0.01, 0.01)
    assert s.fmu.getReal([y]) == [pytest.approx(0.04)]


def test_fmu_state_save_restore_and_serialize(slave, status_py):
    s = slave()
    y, u = vr(status_py, "y"), vr(status_py, "u")
    _step(s)
    s.fmu.doStep(0.0, 0.01)
    state = s.fmu.getFMUstate()
    data = s.fmu.serializeFMUstate(state)
    s.fmu.setReal([u], [5.0])
    s.fmu.doStep(0.01, 0.01)
    after = s.fmu.getReal([y])
    s.fmu.setFMUstate(state)  # back to t = 0.01: the same step gives the same value
    assert s.fmu.getReal([y]) == [pytest.approx(0.01)]
    s.fmu.setReal([u], [5.0])
    s.fmu.doStep(0.01, 0.01)
    assert s.fmu.getReal([y]) == after
    # serialized: into another instance
    other = slave(name="other")
    _step(other)
    restored = other.fmu.deSerializeFMUstate(data)
    other.fmu.setFMUstate(restored)
    other.fmu.setReal([u], [5.0])
    other.fmu.doStep(0.01, 0.01)
    assert other.fmu.getReal([y]) == after
    other.fmu.freeFMUstate(restored)
    s.fmu.freeFMUstate(state)
    bad = bytes(len(data))
    assert status(other.fmu.deSerializeFMUstate, bad) == fmi2Error
    assert "no FMU state serialized by this FMU" in other.log[-1][2]


def real_outputs(md) -> list[int]:
    return [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Real"]


#: bytes of our binary's state header (fmu_shell/binary/instance.c); its last 8 are the
#: payload's size
HEADER_SIZE = 96


class _Touch:
    """Unpickled, it would create ``path``."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (os.system, (f"touch {self.path}",))


@pytest.fixture(scope="module")
def python_unit_dirs(our_fmus, tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("units")
    return (unzip(our_fmus["plant"], root / "plant"), unzip(our_fmus["leg2d"], root / "leg2d"))


def test_plant_states_serialize_and_continue_bit_identically(python_unit_dirs):
    """A serialized state of the quadruped and of the 2D leg, restored into fresh instances,
    continues bit for bit."""
    units = []
    for d in python_unit_dirs:
        md = read_model_description(str(d))
        units.append((md, LoggedSlave(md, str(d), md.coSimulation.modelIdentifier,
                                      md.coSimulation.modelIdentifier)))
    dirs = list(python_unit_dirs)
    mds = [md for md, _ in units]
    try:
        for _, s in units:
            s.fmu.setupExperiment(startTime=0.0)
            s.fmu.enterInitializationMode()
            s.fmu.exitInitializationMode()
        for k in range(50):
            for _, s in units:
                s.fmu.doStep(k * H, H)
        images = [s.fmu.serializeFMUstate(s.fmu.getFMUstate()) for _, s in units]

        def advance(slaves, n0):
            for k in range(n0, n0 + 50):
                for s in slaves:
                    s.fmu.doStep(k * H, H)
            return [s.fmu.getReal(real_outputs(md))
                    for md, s in zip(mds, slaves, strict=True)]

        first = advance([s for _, s in units], 50)
        fresh = []
        for (md, _), image, d in zip(units, images, dirs, strict=True):
            f = LoggedSlave(md, str(d), md.coSimulation.modelIdentifier, "fresh")
            f.fmu.setupExperiment(startTime=0.0)
            f.fmu.enterInitializationMode()
            f.fmu.exitInitializationMode()
            f.fmu.setFMUstate(f.fmu.deSerializeFMUstate(image))
            fresh.append(f)
        units += [(None, f) for f in fresh]
        assert advance(fresh, 50) == first
        # a state made from the model description alone (header, GUID, then a pickle that
        # would run a command) is refused by both plants alike; nothing runs
        marker = Path(str(dirs[0])).parent / "pickle-ran"
        for (_, s), image in zip(units, images, strict=False):
            evil = pickle.dumps({"core": _Touch(str(marker))})
            n = len(s.log)
            assert status(s.fmu.deSerializeFMUstate,
                          image[:HEADER_SIZE - 8] + struct.pack("<Q", len(evil)) + evil) \
                == fmi2Error
            assert len(s.log) == n + 1 and "StateFormatError" in s.log[-1][2], s.log[n:]
        assert not marker.exists()
    finally:
        for _, s in units:
            s.free()


def test_block_values_are_copied_without_calling_python(slave, status_py):
    """get/set of block variables is a copy in C; only other variables reach the unit."""
    import gc

    s = slave(name="direct")
    _step(s)
    unit = next(o for o in gc.get_objects()
                if type(o).__name__ == "QcStatusPy" and getattr(o, "instance_name", "") == "direct")
    calls = []
    for name in ("get_real", "set_real", "get_integer", "set_integer"):
        method = getattr(unit, name)
        setattr(unit, name, lambda *a, _m=method, _n=name: calls.append(_n) or _m(*a))
    y, u, mode, gain = (vr(status_py, n) for n in ("y", "u", "mode", "gain"))
    s.fmu.setReal([u], [2.0])
    s.fmu.setInteger([mode], [0])
    s.fmu.doStep(0.0, 0.01)
    assert s.fmu.getReal([y]) == [pytest.approx(0.02)]
    assert calls == []
    assert s.fmu.getReal([gain]) == [1.0]  # a plain pythonfmu variable: its getter is called
    assert calls == ["get_real"]


def test_binary_sources_compile_without_warnings():
    """C99 against the project's FMI headers, strict warnings as errors: both APIs, the bridge,
    the worker process, and the test builds (allocation hook, stub bridge)."""
    import sysconfig

    from quadcosim.cosim.export.binary import COMMON, FMI_HEADERS, SOURCES, WORKER, c_compiler

    flags = ["-std=c99", "-fsyntax-only", "-Wall", "-Wextra", "-Wshadow", "-Wstrict-prototypes",
             "-Wmissing-prototypes", "-Werror", "-Wno-unused-parameter", "-I", str(FMI_HEADERS),
             "-I", str(SOURCES), '-DMODEL_IDENTIFIER="X"', '-DFMU_GUID="{g}"']
    stub = Path(__file__).parent / "sanitize" / "stub_bridge.c"
    for api in ("fmi2.c", "fmi3.c"):
        for extra in ([], ["-DQC_ALLOC_FAIL_TEST"], ["-DQC_LINKED_BRIDGE", str(stub)]):
            subprocess.run([c_compiler(), *flags, *extra, str(SOURCES / api), *map(str, COMMON)],
                           check=True)
    subprocess.run([c_compiler(), *flags, "-I", sysconfig.get_paths()["include"],
                    str(SOURCES / "bridge.c")], check=True)
    for extra in ([], ["-DQC_ALLOC_FAIL_TEST"]):
        subprocess.run([c_compiler(), *flags, "-DQC_WORKER_PROCESS", *extra, *map(str, WORKER)],
                       check=True)


def test_fmi3_c_host_in_empty_environment_trots_like_fmi2(c_host, c_host3, trot_dirs, tmp_path):
    """Our FMI 3.0 FMUs from a plain C FMI 3.0 host started with ``env -i``: the same body
    height, bit for bit, as the FMI 2.0 FMUs from the FMI 2.0 host."""
    host3 = c_host3
    dirs = [unzip(build_fmu(FMU_SPECS[n], DEFAULT_FMU3_DIR, fmi_version="3.0"), tmp_path / n)
            for n in ("plant", "raibert")]
    trot_wiring(*dirs, tmp_path / "w3.txt", "3.0")
    steps = 1000
    p = run_c_host(host3, tmp_path / "w3.txt", tmp_path / "three.csv", steps)
    assert p.returncode == 0, p.stderr[-3000:]
    p = run_c_host(c_host, trot_wiring(*trot_dirs, tmp_path / "w2.txt"), tmp_path / "two.csv",
                   steps)
    assert p.returncode == 0, p.stderr[-3000:]
    assert (tmp_path / "three.csv").read_bytes() == (tmp_path / "two.csv").read_bytes()


# ----------------------------------------------------------------------------- values the
# binary refuses, and the buffers it may touch
def test_strings_that_are_not_utf8_are_refused(slave, status_py):
    from ctypes import c_char_p, c_uint

    s = slave()
    label = (c_uint * 1)(vr(status_py, "label"))
    for value, rule in ((b"ab\xffc", "label: the value is not UTF-8 (byte 0xff at offset 2)"),
                        (b"\xed\xa0\x80", "label: the value is not UTF-8 (byte 0xed at offset 0)"),
                        (None, "label: the value is NULL")):
        s.log.clear()
        s.fmu.reset()
        assert status(s.fmu.fmi2SetString, s.fmu.component, label, 1,
                      (c_char_p * 1)(value)) == fmi2Error
        assert len(s.log) == 1 and s.log[0][2] == (
            f"illegal call: fmi2SetString in state instantiated: {rule}"), s.log
    s.fmu.reset()
    s.fmu.setString([vr(status_py, "label")], ["Grüße %d"])  # UTF-8 passes, with its %
    _init(s)
    assert s.fmu.getString([vr(status_py, "label")]) == ["Grüße %d".encode()]


def test_log_categories_that_are_not_utf8_are_refused(slave):
    from ctypes import c_char_p

    s = slave()
    assert status(s.fmu.fmi2SetDebugLogging, s.fmu.component, 1, 1,
                  (c_char_p * 1)(b"log\xff")) == fmi2Error
    assert s.log[-1][2].endswith("log category 0 is not UTF-8 (byte 0xff at offset 3)")


def test_instance_names_that_are_not_utf8_are_refused(status_py):
    from ctypes import byref

    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    md, d = status_py
    log = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda e, n, st, c, m: log.append((st, m.decode())))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="QcStatusPy",
                    instanceName="x")
    uri = Path(d, "resources").as_uri().encode()
    try:
        for name, why in ((b"bad\xffname", "instanceName is not UTF-8 (byte 0xff at offset 3)"),
                          (b"", "instanceName is empty")):
            log.clear()
            assert fmu.fmi2Instantiate(name, 1, md.guid.encode(), uri, byref(cb), 0, 1) is None
            assert log == [(fmi2Error, f"fmi2Instantiate: {why}")]
    finally:
        fmu.freeLibrary()


def test_an_integer_beyond_32_bits_does_not_fit_fmi2(slave, status_py):
    """mode keeps an int64: one beyond 32 bits is an error of fmi2GetInteger that names it,
    never cut (FMI 3.0's Int64 passes it whole)."""
    import gc

    s = slave(name="wide")
    _init(s)
    unit = next(o for o in gc.get_objects()
                if type(o).__name__ == "QcStatusPy" and getattr(o, "instance_name", "") == "wide")
    unit.values["mode"][0] = 2**40 + 1
    s.log.clear()
    assert status(s.fmu.getInteger, [vr(status_py, "mode")]) == fmi2Error
    assert s.log == [(fmi2Error, "logStatusError", "fmi2GetInteger: mode = 1099511627777 does "
                      "not fit the 32 bits of an fmi2Integer")]


def test_fmu_states_left_are_freed_with_the_instance(slave, status_py):
    """FMU states the host never frees go with fmi2FreeInstance (FMI: all memory of the
    instance); a state of one instance is none of another's."""
    s = slave(name="keeper")
    _step(s)
    states = [s.fmu.getFMUstate() for _ in range(3)]
    s.fmu.serializeFMUstate(states[1])  # an image made and kept with the state
    other = slave(name="other")
    _step(other)
    assert status(other.fmu.setFMUstate, states[0]) == fmi2Error
    assert "not made by this instance's get or deserialize" in other.log[-1][2]
    s.free()  # three states left: freed with it (the sanitizer tests see no leak)
    s.free = lambda: None


def test_block_buffers_the_binary_cannot_touch_are_refused():
    """A block's values must be a C-contiguous, writable array of its type: the binary
    writes its elements in place (a strided view would put them elsewhere)."""
    from fmus.qc_status_py_fmu import QcStatusPy
    from quadcosim.fmu_shell import Block

    unit = QcStatusPy(instance_name="b", resources=None)
    base = np.zeros(6)
    with pytest.raises(ValueError, match=r"block 'q': buffer of strides \(16,\) \(not "
                                         "contiguous\\)"):
        unit.add_block(Block("q", 3, "output"), 0.0, buffer=base[::2])
    frozen = np.zeros(3)
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match=r"block 'r': buffer .*\(read-only\)"):
        unit.add_block(Block("r", 3, "output"), 0.0, buffer=frozen)
    with pytest.raises(ValueError, match=r"block 's': buffer of shape \(3,\) and type int64"):
        unit.add_block(Block("s", 3, "output"), 0.0, buffer=np.zeros(3, dtype=np.int64))
    unit.add_block(Block("t", 3, "output"), 1.5, buffer=base[1:4])  # a slice is contiguous
    assert base.tolist() == [0.0, 1.5, 1.5, 1.5, 0.0, 0.0]


@pytest.mark.parametrize(("arr", "index", "kind", "why"), [
    (np.zeros(4)[::2], 0, "Real", r"a 1-dimensional array of strides \(16,\) \(a strided view"),
    (np.zeros((2, 2)), 0, "Real", "a 2-dimensional array"),
    (np.zeros(3, dtype=">f8"), 0, "Real", "an array of >f8, not of float64"),
    (np.zeros(3, dtype=np.int16), 0, "Integer", "an array of <i2, not of int64 or int32"),
    (np.zeros(3, dtype=np.float64), 0, "Boolean", "an array of <f8, not of bool"),
    (np.zeros(3), 3, "Real", "element 3 of an array of 3"),
    ([0.0, 1.0], 0, "Real", "a list, not a numpy array"),
])
def test_value_tables_refuse_arrays_the_binary_cannot_touch(arr, index, kind, why):
    from quadcosim.fmu_shell.host import element_code

    with pytest.raises(ValueError, match=rf"variable 'v': its value is {why}"):
        element_code(arr, index, kind, "v")


def test_an_instance_whose_arrays_the_binary_cannot_touch_fails_to_instantiate(
        status_py, monkeypatch):
    import importlib
    import sys

    resources = str(Path(status_py[1]) / "resources")  # the unit's own host module
    package = (Path(resources) / "slavemodule.txt").read_text().strip().partition(".")[0]
    monkeypatch.setattr(sys, "path", [resources, *sys.path])
    host = importlib.import_module(f"{package}.fmu_shell.host")
    made = host.SlaveHost.__init__

    def strided(self, *args):
        made(self, *args)
        self.slave._slots[0] = (np.zeros(4)[::2], 0)

    monkeypatch.setattr(host.SlaveHost, "__init__", strided)
    md, d = status_py
    log = []
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda e, n, st, c, m: log.append(m.decode()))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="QcStatusPy",
                    instanceName="strided")
    with pytest.raises(Exception, match="instantiate"):
        fmu.instantiate(callbacks=cb)
    assert len(log) == 1
    assert log[0].startswith("fmi2Instantiate: reading the FMU's variables: ValueError: "
                             "variable 'u': its value is a 1-dimensional array of strides (16,)")
