"""Every FMI 3.0 type end to end through the master, against the strict FMI 3.0 test FMU
(``tests/fmus/qc_strict3.c``: a direct feedthrough pair ``in<T>`` -> ``out<T>`` of every type,
every forbidden call refused and traced).

* a chain of three instances in series carries extreme values of every type from an input
  file through connections into both results files, exactly, under both schemes;
* one instance driven by an input signal gives what ``fmpy.simulate_fmu`` gives for the same
  FMU and input, every column, every bit;
* conversions between types and standards (Enumeration into Integers and FMI 2.0
  Enumerations, Int64 and UInt64, Float32 and Float64, FMI 2.0 and 3.0 Booleans), and the
  one-line errors for a value its input's type cannot hold, in connections (the Python path
  and the exchange engine's C copies), start values and input files.
"""

from __future__ import annotations

import csv
import ctypes
import json
import math
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmus import NoCompilerError
from fmus.qc_strict import illegal_calls
from fmus.qc_strict3 import FEEDTHROUGH, MODE, VR, build_strict3
from quadcosim.cosim.config.system import system_from_dict
from quadcosim.cosim.errors import ConfigError, CosimError
from quadcosim.cosim.master.core import Master
from quadcosim.cosim.master.engine import OP_GATHER, OUT_OF_RANGE, TYPE_CODES, Op, library
from quadcosim.cosim.master.inputs import InputTable
from quadcosim.cosim.results.reading import read_run, read_strings
from quadcosim.cosim.run.runner import RunRequest, run

H = 0.01
F32_MAX = float(np.finfo(np.float32).max)
F32_TINY = float(np.finfo(np.float32).smallest_subnormal)  # 2^-149
INT64_MIN, INT64_MAX, UINT64_MAX = -2**63, 2**63 - 1, 2**64 - 1

#: per type, the values the chain carries (row n takes value n modulo their number)
EXTREMES: dict[str, list] = {
    "Float32": [0.0, F32_TINY, -F32_TINY, 3 * F32_TINY, float(np.finfo(np.float32).tiny),
                F32_MAX, -F32_MAX, float(np.float32(0.1)), -0.0],
    "Float64": [0.0, 5e-324, -1.7976931348623157e308, 1.7976931348623157e308,
                2.2250738585072014e-308, -0.0, 0.1, 1 / 3, float(2**53)],
    "Int8": [-128, 127, 0, -1],
    "UInt8": [0, 255, 1],
    "Int16": [-32768, 32767, 0],
    "UInt16": [0, 65535, 7],
    "Int32": [-2**31, 2**31 - 1, 0, -1],
    "UInt32": [0, 2**32 - 1, 2**31],
    "Int64": [INT64_MIN, INT64_MAX, 2**40 + 1, -(2**53 + 1), 2**53 + 1, 0],
    "UInt64": [0, UINT64_MAX, 2**63, 2**63 + 1, 2**53 + 1, 2**40 + 1, UINT64_MAX - 1],
    "Boolean": [False, True, True, False, True],
    "Enumeration": [MODE["Lowest"], MODE["Highest"], -1, 0, 1],
    "String": ["", "plain ASCII", 'Grüße, "Welt" – 世界\nzweite Zeile', "a,b;c", "€" * 80],
    "Binary": [b"", b"\x00", b"\x00\xff\x00", b"\xde\xad\xbe\xef\x00", bytes(64),
               bytes(range(64))],
}
NUMBERS = [t for t in FEEDTHROUGH if t not in ("String", "Binary")]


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


def _text(t: str, x) -> str:
    """The input-file field of value ``x`` of type ``t``."""
    if t == "Binary":
        return x.hex()
    if t == "Boolean":
        return "true" if x else "false"
    if t in ("Float32", "Float64"):
        return repr(float(x))
    return str(x)


def _key(x):
    """A value compared exactly: floats by their bits (-0.0 is not 0.0), the rest as is."""
    if isinstance(x, float):
        return x.hex()
    return int(x) if isinstance(x, bool | np.bool_) else x


def _values(x) -> list:
    return x if isinstance(x, list) else np.asarray(x).tolist()


def _exact(ours, ref, what: str) -> None:
    assert [_key(x) for x in _values(ours)] == [_key(x) for x in _values(ref)], what


def _write_inputs(path: Path, columns: dict[str, list[str]]) -> Path:
    names = list(columns)
    with open(path, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", *names])
        for n in range(len(columns[names[0]])):
            w.writerow([repr(n * H), *(columns[c][n] for c in names)])
    return path


def _expected(t: str, rows: int) -> list:
    values = EXTREMES[t]
    return [values[n % len(values)] for n in range(rows)]


# ------------------------------------------------------------------ the chain


@pytest.mark.filterwarnings("ignore:overflow encountered in dot")  # |x| near DBL_MAX
@pytest.mark.parametrize("fmt", ["npy", "csv"])
@pytest.mark.parametrize("scheme", ["jacobi", "gauss-seidel"])
def test_chain_of_three_carries_every_type_exactly(strict3, tmp_path, trace, scheme, fmt):
    rows = 13
    steps = rows - 1
    inputs = _write_inputs(tmp_path / "in.csv", {
        f"a.in{t}": [_text(t, x) for x in _expected(t, rows)] for t in FEEDTHROUGH})
    connections = [{"from": f"{src}.out{t}", "to": f"{dst}.in{t}"}
                   for src, dst in (("a", "b"), ("b", "c")) for t in FEEDTHROUGH]
    system = system_from_dict({
        "stop_time": steps * H, "step": H, "scheme": scheme, "auto_connect": False,
        "connections": connections, "output": {"format": fmt},
        "units": {u: {"fmu": str(strict3)} for u in "abc"}})
    out = tmp_path / "run"
    result = run(RunRequest(system, out_dir=out, plots=False,
                            inputs=InputTable.from_csv(inputs)))
    assert result.summary["status"] == "completed"
    assert illegal_calls(trace) == []
    r = read_run(out).results
    assert len(r) == rows
    for t in NUMBERS:
        want = _expected(t, rows)
        dtype = "uint64" if t == "UInt64" else "float64" if t.startswith("Float") else "int64"
        for column in (f"in{t}", f"out{t}", f"b.out{t}", f"c.out{t}"):
            assert r.dtype[column] == dtype, column
            got = r[column]
            if fmt == "csv" and t == "Float64":  # 12 significant digits in results.csv
                np.testing.assert_allclose(got, want, rtol=1e-11, atol=0, err_msg=column)
            elif fmt == "csv" and t == "Float32":  # 12 digits name the Float32 exactly
                _exact(got.astype(np.float32).astype(float), want, column)
            else:
                _exact(got, want, column)
    strings = read_strings(out)
    for t in ("String", "Binary"):
        want = [x.hex() if t == "Binary" else x for x in _expected(t, rows)]
        for column in (f"in{t}", f"out{t}", f"b.out{t}", f"c.out{t}"):
            assert strings[column] == want, column
    if fmt == "csv":  # 64-bit integers are written with every digit
        text = (out / "results.csv").read_text()
        assert "18446744073709551615" in text and "-9223372036854775808" in text
    table = {c["column"]: c for c in json.loads((out / "summary.json").read_text())["columns"]}
    assert table["c.outEnumeration"]["items"] == {str(v): n for n, v in MODE.items()}
    assert table["c.outUInt64"]["type"] == "UInt64" and table["c.outUInt64"]["dtype"] == "uint64"
    assert table["c.outBinary"]["file"] == "strings"


# ------------------------------------------------------------------ against FMPy


@pytest.mark.filterwarnings("ignore:overflow encountered")  # |x| near the types' limits
def test_alone_with_an_input_signal_as_fmpy_simulates_it(strict3, tmp_path, trace):
    rows = 11
    stop = (rows - 1) * H
    # FMPy drives numbers only: every numeric input of the FMU, Strings and Binaries start
    numeric = {f"in{t}": t for t in NUMBERS}
    numeric |= {"u": "Float64", "uFloat32": "Float32", "uInt8": "Int8", "uUInt8": "UInt8",
                "uInt16": "Int16", "uUInt16": "UInt16", "uInt32": "Int32", "uUInt32": "UInt32",
                "uInt64": "Int64", "uUInt64": "UInt64", "uBoolean": "Boolean"}
    moderate = {"Float64": [0.5, -2.25, 1e-300, 3.0], "Float32": [0.25, -1.5, 1e-40, 7.0],
                "Int64": [2**40 + 1, -7, 0], "UInt64": [2**63 + 5, 3, 0]}
    signal = {}
    for name, t in numeric.items():
        pool = EXTREMES[t] if name.startswith("in") else moderate.get(t, EXTREMES[t][1:])
        # FMPy interpolates a continuous input even at its samples (0 a + 1 b), which turns
        # -0.0 into 0.0: the chain above carries -0.0
        pool = [x for x in pool if not (x == 0 and math.copysign(1.0, x) < 0)]
        signal[name] = [pool[(n + len(name)) % len(pool)] for n in range(rows)]
    start = {"gain": 3.0, "k": 0.5, "uString": "Grüße", "inString": "世界 – ok",
             "uBinary": "0001ff", "inBinary": "00ff00"}
    inputs = _write_inputs(tmp_path / "in.csv", {
        f"s.{name}": [_text(numeric[name], x) for x in values]
        for name, values in signal.items()})
    system = system_from_dict({"stop_time": stop, "step": H, "output": {"format": "npy"},
                               "units": {"s": {"fmu": str(strict3), "start": start}}})
    result = run(RunRequest(system, out_dir=tmp_path / "run", plots=False,
                            inputs=InputTable.from_csv(inputs)))
    assert result.summary["status"] == "completed"
    assert illegal_calls(trace) == []
    ours = read_run(tmp_path / "run").results
    ours_text = read_strings(tmp_path / "run")

    np_types = {"Float64": np.float64, "Float32": np.float32, "Int8": np.int8,
                "UInt8": np.uint8, "Int16": np.int16, "UInt16": np.uint16, "Int32": np.int32,
                "UInt32": np.uint32, "Int64": np.int64, "UInt64": np.uint64,
                "Boolean": np.bool_, "Enumeration": np.int64}
    signals = np.zeros(rows, dtype=[("time", np.float64)]
                       + [(n, np_types[t]) for n, t in numeric.items()])
    signals["time"] = [n * H for n in range(rows)]
    for name, values in signal.items():
        signals[name] = np.array(values, dtype=np_types[numeric[name]])
    texts = []

    def step_finished(time, recorder) -> bool:  # FMPy records no String or Binary
        fmu = recorder.fmu
        texts.append(fmu.getString([VR["yString"], VR["outString"]])
                     + fmu.getBinary([VR["yBinary"], VR["outBinary"]]))
        return True

    ref = fmpy.simulate_fmu(str(strict3), stop_time=stop, step_size=H, output_interval=H,
                            start_values=start, input=signals, step_finished=step_finished)
    assert len(ours) == len(ref) == rows
    # FMPy records a row after each step, before it sets the inputs of the new time; the
    # master sets them first: a direct feedthrough output shows FMPy's next row
    feedthrough = {"y"} | {f"out{t}" for t in FEEDTHROUGH}
    for name in ref.dtype.names:
        if name == "time":
            continue
        got = (np.column_stack([ours[f"{name}[{i}]"] for i in (1, 2, 3)])
               if ref.dtype[name].shape else ours[name])
        if name in feedthrough:
            _exact(got[:-1], ref[name][1:], name)
            _exact(got[:1], ref[name][:1], name)
        elif name == "x":  # x += u h: FMPy steps by t_(n+1) - t_n, the master by h itself
            np.testing.assert_allclose(got, ref[name], rtol=1e-14, atol=0, err_msg=name)
        else:
            _exact(got, ref[name], name)
    assert {n for n in ref.dtype.names} >= {f"out{t}" for t in NUMBERS} | {"yUInt64", "x"}
    for k, (ys, outs, yb, outb) in enumerate(texts, start=1):  # rows 1 .. N
        assert ours_text["yString"][k] == ys and ours_text["outString"][k] == outs
        assert ours_text["yBinary"][k] == yb.hex() and ours_text["outBinary"][k] == outb.hex()
    assert ours_text["yBinary"][-1] == "ff0100"  # the bytes reversed
    # our input columns are the values set, exactly as given
    for name, values in signal.items():
        want = [float(np.float32(x)) if numeric[name] == "Float32" else x for x in values]
        _exact(ours[name], want, name)


# ------------------------------------------------------------------ conversions


def _cross_system(strict3: Path, strict2: Path, connections: list, start: dict, **kw) -> dict:
    return {"stop_time": 0.05, "step": H, "auto_connect": False,
            "connections": [{"from": f, "to": t} for f, t in connections],
            "units": {"a": {"fmu": str(strict3), "start": start},
                      "s2": {"fmu": str(strict2)}, "b": {"fmu": str(strict3)}}, **kw}


CROSS = [
    ("a.outEnumeration", "s2.ue"), ("a.outEnumeration", "s2.ui"), ("a.outBoolean", "s2.ub"),
    ("a.outString", "s2.us"), ("s2.ye", "b.inEnumeration"), ("s2.yi", "b.inInt32"),
    ("s2.yi", "b.inUInt8"), ("s2.yb", "b.inBoolean"), ("s2.ys", "b.inString"),
    ("a.outEnumeration", "b.inInt16"), ("a.outUInt64", "b.inInt64"),
    ("a.outInt64", "b.inUInt64"), ("a.outInt8", "b.inUInt16"),
    ("a.outFloat32", "b.inFloat64"), ("a.outFloat64", "b.inFloat32"),
    ("a.outBinary", "b.inBinary")]


@pytest.mark.parametrize("scheme", ["jacobi", "gauss-seidel"])
def test_conversions_between_types_and_standards(strict3, strict_fmus, tmp_path, trace,
                                                 scheme):
    start = {"inEnumeration": "On", "inBoolean": True, "inString": "Grüße",
             "inUInt64": 2**40 + 1, "inInt64": 2**40 + 3, "inInt8": 7, "inFloat32": F32_MAX,
             "inFloat64": 0.1, "inBinary": "00ff00"}
    cfg = _cross_system(strict3, strict_fmus["QcStrict"], CROSS, start, scheme=scheme,
                        output={"format": "npy"})
    result = run(RunRequest(system_from_dict(cfg), out_dir=tmp_path / "run", plots=False))
    assert result.summary["status"] == "completed"
    assert illegal_calls(trace) == []
    last = read_run(tmp_path / "run").results[-1]
    assert last["ye"] == 1 and last["yi"] == 2 and last["yb"] == 0  # FMI 2.0 unit s2
    assert last["b.outEnumeration"] == 1 and last["b.outInt32"] == 2
    assert last["b.outUInt8"] == 2 and last["b.outBoolean"] == 0 and last["b.outInt16"] == 1
    assert last["b.outInt64"] == 2**40 + 1 and last["b.outUInt64"] == 2**40 + 3
    assert last["b.outUInt16"] == 7 and last["b.outFloat64"] == F32_MAX
    assert last["b.outFloat32"] == float(np.float32(0.1))  # rounded as a C cast rounds
    strings = read_strings(tmp_path / "run")
    assert strings["b.outString"][-1] == "qc:Grüße" and strings["b.outBinary"][-1] == "00ff00"


@pytest.mark.parametrize(("connection", "start", "message"), [
    (("a.outInt64", "b.inInt8"), {"inInt64": 300},
     r"connection a.outInt64 -> b.inInt8: value 300 at t = 0 s is out of range of the "
     r"input's type Int8 \(-128 \.\. 127\)"),
    (("a.outUInt64", "b.inInt64"), {"inUInt64": 2**63},
     r"a.outUInt64 -> b.inInt64: value 9223372036854775808 .* Int64 \(-9223372036854775808 "
     r"\.\. 9223372036854775807\)"),
    (("a.outInt64", "b.inUInt64"), {"inInt64": -1},
     r"a.outInt64 -> b.inUInt64: value -1 .* UInt64 \(0 \.\. 18446744073709551615\)"),
    (("a.outInt64", "s2.ui"), {"inInt64": 2**40 + 1},
     r"a.outInt64 -> s2.ui: value 1099511627777 .* Integer \(-2147483648 \.\. 2147483647\)"),
    (("a.outEnumeration", "s2.ue"), {"inEnumeration": "Highest"},
     r"a.outEnumeration -> s2.ue: value 9223372036854775807 .* Enumeration"),
    (("a.outFloat64", "b.inFloat32"), {"inFloat64": 1e39},
     r"a.outFloat64 -> b.inFloat32: value 1e\+39 .* Float32"),
])
def test_a_value_its_input_cannot_hold_stops_the_run(strict3, strict_fmus, trace, connection,
                                                      start, message):
    cfg = _cross_system(strict3, strict_fmus["QcStrict"], [connection], start)
    with Master(system_from_dict(cfg)) as m, pytest.raises(CosimError, match=message):
        m.initialize()
    assert illegal_calls(trace) == []


def _gather(src: np.ndarray, dst: np.ndarray) -> tuple[int, int]:
    """One copy of every element of ``src`` into ``dst`` by engine.c: (op index, status)."""
    idx = np.arange(len(src), dtype=np.intp)
    ops = (Op * 1)(Op(OP_GATHER, -1, None, None, None, len(src), dst.ctypes.data,
                      src.ctypes.data, idx.ctypes.data, None, TYPE_CODES[dst.dtype],
                      TYPE_CODES[src.dtype]))
    th, times, status = (ctypes.c_double * 2)(), (ctypes.c_double * 3)(), ctypes.c_int(0)
    k = library().qc_run(ops, 0, 1, th, times, ctypes.byref(status))
    return k, status.value


@pytest.mark.parametrize(("src", "dst", "fits"), [
    (np.array([INT64_MIN, -1, INT64_MAX], np.int64), np.int64, True),
    (np.array([0, 2**63, UINT64_MAX], np.uint64), np.uint64, True),
    (np.array([-2**31, 2**31 - 1], np.int64), np.int32, True),
    (np.array([5, 2**31], np.int64), np.int32, False),
    (np.array([2**63 - 1], np.uint64), np.int64, True),
    (np.array([7, 2**63], np.uint64), np.int64, False),
    (np.array([0, INT64_MAX], np.int64), np.uint64, True),
    (np.array([3, -1], np.int64), np.uint64, False),
    (np.array([-5, 2**31 - 1], np.int32), np.uint64, False),
    (np.array([0, 1, 5], np.int32), np.bool_, True),
    (np.array([True, False], np.bool_), np.int32, True),
    (np.array([UINT64_MAX], np.uint64), np.int32, False),
])
def test_engine_copies_convert_exactly_and_stop_at_a_value_out_of_range(src, dst, fits):
    if library() is None:
        pytest.skip("no exchange engine (no C compiler)")
    out = np.zeros(len(src), dtype=dst)
    k, status = _gather(src, out)
    if fits:
        assert (k, status) == (-1, 0)
        want = src.astype(bool) if out.dtype == np.bool_ else src
        assert out.tolist() == [type(x)(v) for x, v in zip(out.tolist(), want.tolist(),
                                                           strict=True)]
    else:
        assert (k, status) == (0, OUT_OF_RANGE)
        assert out[-1] == 0  # nothing written for the value that does not fit


# ------------------------------------------------------------------ values the master sets


@pytest.mark.parametrize(("start", "message"), [
    ({"inUInt8": 256}, r"inUInt8 = 256: out of range of UInt8 \(0 \.\. 255\)"),
    ({"inInt64": 2**63}, r"inInt64 = 9223372036854775808: out of range of Int64"),
    ({"inUInt64": -1}, r"inUInt64 = -1: out of range of UInt64 \(0 \.\. "
                       r"18446744073709551615\)"),
    ({"inFloat32": 1e39}, r"inFloat32 = 1e\+39: out of range of Float32"),
    ({"inEnumeration": 2}, r"inEnumeration = 2: not an item of Mode \(Lowest = "
                           r"-9223372036854775808, Minus = -1, Off = 0, On = 1, Highest"),
    ({"inEnumeration": "Middle"}, r"inEnumeration = 'Middle': expected an integer "
                                  r"\(Enumeration\)"),
    ({"inBinary": "0g"}, r"inBinary = '0g': expected hex text \(Binary: two hex digits a "
                         r"byte"),
    ({"inString": "a\0b"}, r"inString = 'a\\x00b': a String cannot hold the NUL character"),
    ({"inString": "\udc80"}, r"inString = '\\udc80': not encodable as UTF-8"),
])
def test_start_values_are_checked_against_the_fmi3_type(strict3, start, message):
    cfg = {"stop_time": 0.05, "step": H, "units": {"s": {"fmu": str(strict3), "start": start}}}
    with pytest.raises(ConfigError, match=r"unit 's': start value .*" + message), \
            Master(system_from_dict(cfg)) as m:
        m.check()


def test_start_values_of_every_type_reach_the_fmu(strict3, tmp_path, trace):
    start = {"inFloat32": 0.1, "inUInt64": UINT64_MAX, "inInt64": INT64_MIN,
             "inEnumeration": "Highest", "inBinary": "0x00 ff", "inString": "€",
             "inBoolean": 1, "inInt8": -128.0}
    cfg = {"stop_time": 0.02, "step": H, "output": {"format": "npy"},
           "units": {"s": {"fmu": str(strict3), "start": start}}}
    run(RunRequest(system_from_dict(cfg), out_dir=tmp_path / "run", plots=False))
    assert illegal_calls(trace) == []
    last = read_run(tmp_path / "run").results[-1]
    assert last["outFloat32"] == last["inFloat32"] == float(np.float32(0.1))
    assert last["outUInt64"] == UINT64_MAX and last["outInt64"] == INT64_MIN
    assert last["outEnumeration"] == MODE["Highest"] and last["outBoolean"] == 1
    assert last["outInt8"] == -128
    strings = read_strings(tmp_path / "run")
    assert strings["outBinary"][-1] == "00ff" and strings["outString"][-1] == "€"


@pytest.mark.parametrize(("column", "field", "message"), [
    ("s.inUInt8", "256", r"'256': out of range of UInt8 \(0 \.\. 255\) for inUInt8"),
    ("s.inInt8", "1.5", r"'1.5': expected a Int8 value for inInt8"),
    ("s.inUInt64", "18446744073709551616", r"'18446744073709551616': out of range of UInt64 "
                                           r"\(0 \.\. 18446744073709551615\)"),
    ("s.inFloat32", "1e39", r"'1e39': out of range of Float32"),
    ("s.inBinary", "abc", r"'abc': expected hex text \(two hex digits a byte\) for inBinary"),
    ("s.inEnumeration", "Middle", r"'Middle': expected a Enumeration value"),
])
def test_input_file_fields_are_checked_against_the_fmi3_type(strict3, tmp_path, column, field,
                                                             message):
    path = tmp_path / "in.csv"
    path.write_text(f"time,{column}\n0,{field}\n", encoding="utf-8")
    cfg = {"stop_time": 0.05, "step": H, "units": {"s": {"fmu": str(strict3)}}}
    with pytest.raises(ConfigError, match=r"line 2, column '" + column + "': " + message), \
            Master(system_from_dict(cfg), inputs=InputTable.from_csv(path)) as m:
        m.check()


def test_input_file_enumeration_names_and_exact_integers(strict3, tmp_path, trace):
    path = _write_inputs(tmp_path / "in.csv", {
        "s.inEnumeration": ["Lowest", "1", "Highest"],
        "s.inUInt64": ["18446744073709551615", "9007199254740993", "3.0"]})
    cfg = {"stop_time": 0.02, "step": H, "units": {"s": {"fmu": str(strict3)}}}
    run(RunRequest(system_from_dict(cfg), out_dir=tmp_path / "run", plots=False,
                   inputs=InputTable.from_csv(path)))
    assert illegal_calls(trace) == []
    r = read_run(tmp_path / "run").results  # results.csv, read back exactly
    assert r.dtype["outUInt64"] == np.uint64 and r.dtype["outEnumeration"] == np.int64
    assert r["outUInt64"].tolist() == [UINT64_MAX, 2**53 + 1, 3]
    assert r["outEnumeration"].tolist() == [INT64_MIN, 1, INT64_MAX]
    assert math.isclose(r["time"][-1], 0.02)
