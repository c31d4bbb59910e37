"""What a review of our FMU binary found, each behaviour held by a test (the others: the
sweeps of test_binary_alloc_failures.py, test_binary_bridge.py, test_binary_interface.py, the
last tests of tests/fmu_shell/test_fmu_binary.py):

* FMI 3.0 Int64 values keep 64 bits through the Python path (2**40 + 1 in, 2**41 + 1 out);
  an FMI 2.0 get of an Integer beyond 32 bits through Python is an error naming it;
* a unit without log categories leaves nothing behind (the binary once leaked their empty
  list), under ASan and LeakSanitizer and by the binary's own count;
* fmi3InstantiateCoSimulation without a resourcePath, where no resources folder lies beside the
  binary, says so in one line (no NULL printed with %s).
"""

from __future__ import annotations

import shutil

import pytest
from binary_sanitize_support import (
    driver,
    driver_config,
    need,
    reports,
    run,
    sanitizer_supported,
    unit_copy,
)
from fmpy import read_model_description

WIDE = 2**40 + 1


def _wide(version: str, kind: str = "none"):
    return unit_copy("wide", version, kind)


def test_int64_keeps_64_bits_through_python_in_fmi3():
    from fmpy.fmi3 import FMU3Slave

    u = _wide("3.0")
    md = read_model_description(str(u.root))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    log = []
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=str(u.root),
                    modelIdentifier=u.model_identifier, instanceName="wide")
    fmu.instantiate(loggingOn=True, logMessage=lambda e, s, c, m: log.append(m.decode()))
    try:
        fmu.setInt64([vr["wide"]], [WIDE])  # an input may be set when instantiated (FMI 3.0)
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        fmu.doStep(0.0, 0.01)
        assert fmu.getInt64([vr["wide"]]) == [WIDE]
        assert fmu.getInt64([vr["echo"]]) == [WIDE + 2**40]
        fmu.setInt64([vr["wide"]], [-(2**63)])
        fmu.doStep(0.01, 0.01)
        assert fmu.getInt64([vr["wide"]]) == [-(2**63)]
        assert log == []
    finally:
        fmu.freeInstance()


def test_an_integer_beyond_32_bits_through_python_does_not_fit_fmi2():
    from fmpy.fmi2 import fmi2Error
    from fmus.fmi_slave import LoggedSlave, status

    u = _wide("2.0")
    md = read_model_description(str(u.root))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = LoggedSlave(md, str(u.root), u.model_identifier, "wide2")
    try:
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        s.fmu.setInteger([vr["wide"]], [-7])
        s.fmu.exitInitializationMode()
        s.fmu.doStep(0.0, 0.01)
        assert s.fmu.getInteger([vr["wide"]]) == [-7]
        s.log.clear()
        assert status(s.fmu.getInteger, [vr["echo"]]) == fmi2Error
        assert s.log == [(fmi2Error, "logStatusError", "fmi2GetInteger: echo = 1099511627769 "
                          "does not fit the 32 bits of an fmi2Integer")]
    finally:
        s.free()


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_a_unit_without_log_categories_leaves_nothing(version, tmp_path):
    need(sanitizer_supported("address"), "the C compiler has no AddressSanitizer")
    u = _wide(version, "address")
    cfg = driver_config(u, tmp_path / "wide.cfg")
    p = run([driver(), "path", u.library, u.resources, version[0], cfg], 300)
    assert p.returncode == 0, reports(p)  # no block of ours left (the driver counts them)
    assert "LeakSanitizer" not in p.stderr and "AddressSanitizer" not in p.stderr
    if version == "3.0":  # wide and echo read back whole
        assert f" {WIDE}\n" in p.stdout and f" {WIDE + 2**40}\n" in p.stdout
    p = run([driver(), "sweep", u.library, u.resources, version[0], cfg], 300)
    assert p.returncode == 0 and "failed cleanly" in p.stdout, reports(p)


def test_fmi3_without_a_resource_path_or_folder_says_so(tmp_path):
    from ctypes import CDLL, CFUNCTYPE, c_char_p, c_int, c_size_t, c_void_p

    u = unit_copy("status", "3.0", "none")
    alone = tmp_path / "binaries" / "x86_64-linux"
    alone.mkdir(parents=True)
    for lib in u.library.parent.iterdir():
        shutil.copy(lib, alone / lib.name)  # no resources/ beside binaries/
    lib = CDLL(str(alone / u.library.name))
    log_type = CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)
    log = []
    cb = log_type(lambda env, st, cat, msg: log.append((st, msg.decode())))
    f = lib.fmi3InstantiateCoSimulation
    f.restype = c_void_p
    f.argtypes = (c_char_p, c_char_p, c_char_p, c_int, c_int, c_int, c_int, c_void_p, c_size_t,
                  c_void_p, log_type, c_void_p)
    assert f(b"alone", u.guid.encode(), None, 0, 1, 0, 0, None, 0, None, cb, None) is None
    assert log == [(3, "fmi3InstantiateCoSimulation: no resourcePath, and no resources "
                       "folder beside the binary")]
