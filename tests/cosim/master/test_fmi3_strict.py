"""The master against the strict FMI 3.0 test FMU (``tests/fmus/qc_strict3.c``): every FMI
3.0 type it exchanges, arrays element by element, mixed with the strict FMI 2.0 FMU, the same
numbers as ``fmpy.simulate_fmu``, and not one illegal call (every type end to end, extreme
values, conversions: ``test_fmi3_types.py``)."""

from __future__ import annotations

from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu
from fmus import NoCompilerError
from fmus.qc_strict import illegal_calls
from fmus.qc_strict3 import PAIRS, build_strict3
from quadcosim.cosim.config.system import system_from_dict
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.master.core import Master
from quadcosim.cosim.results.reading import read_run, read_strings
from quadcosim.cosim.run.runner import RunRequest, run

H, STOP = 0.01, 0.1
INTEGERS = ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")


@pytest.fixture(scope="module")
def strict3() -> Path:
    try:
        return build_strict3()
    except NoCompilerError as exc:
        pytest.skip(str(exc))


@pytest.fixture
def trace(tmp_path, monkeypatch) -> Path:
    path = tmp_path / "trace.txt"
    monkeypatch.setenv("QC_STRICT_TRACE", str(path))
    return path


def _run(system: dict, out: Path):
    """Run ``system``, results in results.npy (every bit, unlike the CSV's 12 digits)."""
    system = {**system, "output": {"format": "npy"}}
    result = run(RunRequest(system_from_dict(system), out_dir=out, plots=False))
    assert result.summary["status"] == "completed"
    return read_run(out).results


def test_strict3_is_valid(strict3):
    assert validate_fmu(str(strict3)) == []


def test_alone_as_fmpy_simulates_it(strict3, tmp_path, trace):
    start = {"u": 2.0, "gain": 3.0, "uFloat32": 0.1, "uInt8": 127, "uUInt16": 7,
             "uBoolean": True, "uString": "hi", "a[2]": 5.0}
    ours = _run({"stop_time": STOP, "step": H,
                 "units": {"s": {"fmu": str(strict3), "start": start}}}, tmp_path / "run")
    assert illegal_calls(trace) == []
    fmpy_start = {k: v for k, v in start.items() if k != "a[2]"} | {"a": [0.0, 5.0, 0.0]}
    ref = fmpy.simulate_fmu(str(strict3), stop_time=STOP, step_size=H, output_interval=H,
                            start_values=fmpy_start)
    assert len(ours) == len(ref) == 11
    for name in ["y", "x", "yFloat32", "steps", *(f"y{t}" for t in INTEGERS), "yBoolean"]:
        np.testing.assert_allclose(ours[name], np.asarray(ref[name], dtype=float), rtol=1e-15,
                                   atol=0, err_msg=name)
    np.testing.assert_array_equal(np.column_stack([ours[f"ya[{i}]"] for i in (1, 2, 3)]),
                                  ref["ya"])
    assert ours["y"][-1] == 6.0 and ours["x"][-1] == pytest.approx(0.2)  # gain u; u t
    assert ours["yInt8"][-1] == -128  # 127 + 1 wraps in Int8
    assert ours["yFloat32"][-1] == float(np.float32(0.2))
    assert read_strings(tmp_path / "run")["yString"][-1] == "qc:hi"


def test_every_type_passes_between_two_strict3_units(strict3, tmp_path, trace):
    connections = [{"from": f"a.y{t}", "to": f"b.u{t}"} for t in PAIRS]
    connections += [{"from": "a.y", "to": "b.u"}]  # feedthrough
    connections += [{"from": f"a.ya[{i}]", "to": f"b.a[{4 - i}]"} for i in (1, 2, 3)]
    start = {"u": 1.5, "uFloat32": 0.25, "uInt32": -5, "uUInt64": 41, "uBoolean": False,
             "uString": "x", "uBinary": "00017f", "a[1]": 1.0, "a[2]": 2.0, "a[3]": 3.0}
    r = _run({"stop_time": STOP, "step": H, "auto_connect": False, "connections": connections,
              "units": {"a": {"fmu": str(strict3), "start": start},
                        "b": {"fmu": str(strict3)}}}, tmp_path / "run")
    assert illegal_calls(trace) == []
    last = r[-1]
    assert last["b.y"] == 1.5  # b.u = a.y = 1.5 at once (feedthrough, gain 1)
    assert last["b.yFloat32"] == float(np.float32(1.0))  # 2 * (2 * 0.25)
    assert last["b.yInt32"] == -3 and last["b.yUInt64"] == 43
    assert last["b.yBoolean"] == 0  # not not False
    assert [last[f"b.ya[{i}]"] for i in (1, 2, 3)] == [12.0, 8.0, 4.0]  # 2 (2 a), reversed
    strings = read_strings(tmp_path / "run")
    assert strings["b.yString"][-1] == "qc:qc:x"
    assert strings["b.yBinary"][-1] == "00017f"  # reversed twice


def test_strict3_beside_the_strict_fmi2_fmu(strict3, strict_fmus, tmp_path, trace):
    connections = [{"from": "s2.yd", "to": "s3.u"}, {"from": "s3.yInt32", "to": "s2.ui"},
                   {"from": "s3.ya[1]", "to": "s2.k"}]
    with pytest.raises(ConfigError, match="k"):
        Master(system_from_dict({"stop_time": STOP, "step": H, "auto_connect": False,
                                 "connections": connections, "units": {
                                     "s2": {"fmu": str(strict_fmus["QcStrict"])},
                                     "s3": {"fmu": str(strict3)}}})).check()
    connections = connections[:2]
    r = _run({"stop_time": STOP, "step": H, "auto_connect": False, "connections": connections,
              "units": {"s2": {"fmu": str(strict_fmus["QcStrict"]), "start": {"u": 2.0}},
                        "s3": {"fmu": str(strict3), "start": {"uInt32": 9}}}}, tmp_path / "run")
    assert illegal_calls(trace) == []
    assert r[-1]["yi"] == 20  # s2.yi = 2 s2.ui, s2.ui = s3.yInt32 = 9 + 1
    assert r[-1]["s3.y"] == r[-1]["yd"]  # s3.u = s2.yd, gain 1


def test_snapshot_restores_every_type(strict3, tmp_path, trace):
    system = system_from_dict({"stop_time": STOP, "step": H, "units": {"s": {
        "fmu": str(strict3), "start": {"u": 1.0, "uUInt64": 2**64 - 2, "uBinary": "00ff"}}}})
    with Master(system) as m:
        m.initialize()
        for _ in range(3):
            m.step()
        snap = m.save_state()
        for _ in range(3):
            m.step()
        kinds = ("Real", "Integer", "UInt64", "Boolean", "String", "Binary")
        outputs = {k: m.out_ports["s"][k].values.copy() for k in kinds}
        assert outputs["UInt64"].tolist() == [2**64 - 1, 0]  # yUInt64, outUInt64
        m.restore_state(snap)
        for _ in range(3):
            m.step()
        for k in kinds:
            assert np.array_equal(m.out_ports["s"][k].values, outputs[k]), k
        m.free_state(snap)
    assert illegal_calls(trace) == []
