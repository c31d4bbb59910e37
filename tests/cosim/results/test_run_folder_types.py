"""Results files keep every value of every type: int64 and uint64 sources (FMI 3.0 Int64,
Enumeration, UInt64) go through blocks of their own, never through float64; results.npy has
int64 / uint64 fields for them; ``read_run`` reads both files back exactly; Binary values go to
strings.csv as hex text."""

from __future__ import annotations

import json

import numpy as np
import pytest
from quadcosim.cosim.results.reading import read_run, read_strings
from quadcosim.cosim.results.run_folder import DIGITS, CsvRecorder, NpyRecorder, column_dtype

INT64_MIN, UINT64_MAX = -2**63, 2**64 - 1


def _sources():
    real = np.zeros(2)
    i32 = np.zeros(2, dtype=np.int32)  # FMI 2.0 Integer / Boolean: exact in float64
    flag = np.zeros(1, dtype=np.bool_)
    i64 = np.zeros(2, dtype=np.int64)
    u64 = np.zeros(2, dtype=np.uint64)
    columns = ["r1", "r2", "i64a", "i64b", "n1", "n2", "u64a", "u64b", "flag"]
    sources = [(0, 2, real), (2, 4, i64), (4, 6, i32), (6, 8, u64), (8, 9, flag)]
    return columns, sources, (real, i64, i32, u64, flag)


def _fill(k: int, real, i64, i32, u64, flag) -> list:
    real[:] = [k * 0.1, -1e-300]
    i64[:] = [INT64_MIN + k, 2**53 + 1]  # the second stays: a constant column of a block
    i32[:] = [k, -7]
    u64[:] = [UINT64_MAX - k, 2**63]  # bits of negative quiet NaNs
    if k == 5:  # bits of signalling NaNs: a copy never quiets them
        i64[0], u64[0] = 0x7FF0000000000001, 0xFFF0000000000001
    flag[:] = [k % 2 == 1]
    return [*real.tolist(), *i64.tolist(), *i32.tolist(), *u64.tolist(), int(flag[0])]


def _summary(folder, columns, sources) -> None:
    table = []
    for a, b, arr in sources:
        for name in columns[a:b]:
            entry = {"column": name, "file": "results"}
            if column_dtype(arr.dtype) != "float64":
                entry["dtype"] = column_dtype(arr.dtype)
            table.append(entry)
    (folder / "summary.json").write_text(json.dumps({"columns": table}))


@pytest.mark.parametrize("cls", [CsvRecorder, NpyRecorder])
def test_64_bit_integers_are_recorded_and_read_back_exactly(tmp_path, cls):
    columns, sources, arrays = _sources()
    name = "results.csv" if cls is CsvRecorder else "results.npy"
    rec = cls(tmp_path / name, columns, sources, flush_rows=8)
    assert rec._tiled is not None and len(rec._bits) == 2  # one concatenate a row
    assert rec.dtypes == ["float64", "float64", "float64", "int64", "int64", "int64", "int64",
                          "uint64", "uint64", "int64"]
    rows = []
    for k in range(21):  # two full blocks and a part
        rows.append([k * 1e-3, *_fill(k, *arrays)])
        rec.record(k * 1e-3)
    rec.close()
    _summary(tmp_path, columns, sources)
    data = read_run(tmp_path).results
    assert data.dtype.names == ("time", *columns)
    assert [str(data.dtype[c]) for c in data.dtype.names] == rec.dtypes
    for j, c in enumerate(data.dtype.names):
        want = [r[j] for r in rows]
        if cls is CsvRecorder and rec.dtypes[j] == "float64" and j:
            np.testing.assert_allclose(data[c], want, rtol=10.0 ** (1 - DIGITS), err_msg=c)
        else:
            assert data[c].tolist() == want, c
    if cls is CsvRecorder:
        lines = (tmp_path / name).read_text().splitlines()
        assert lines[1] == ("0.0,0,-1e-300,-9223372036854775808,9007199254740993,0,-7,"
                            "18446744073709551615,9223372036854775808,0")
        assert lines[-1].split(",")[3] == str(INT64_MIN + 20)
    else:
        assert np.load(tmp_path / name).dtype == data.dtype


def test_without_a_column_table_results_csv_reads_as_float64(tmp_path):
    columns, sources, arrays = _sources()
    rec = CsvRecorder(tmp_path / "results.csv", columns, sources)
    _fill(3, *arrays)
    rec.record(0.0)
    rec.close()
    data = read_run(tmp_path).results  # an older run folder: fmpy.util.read_csv's floats
    assert all(data.dtype[c] == np.float64 for c in data.dtype.names)


def test_wide_sources_beside_a_gap_and_sources_out_of_order(tmp_path):
    a, b = np.array([1.5, 2.5]), np.array([7], dtype=np.int64)
    u = np.array([UINT64_MAX], dtype=np.uint64)
    rec = CsvRecorder(tmp_path / "r.csv", ["u", "a0", "a1", "gap", "b"],
                      [(4, 5, b), (1, 3, a), (0, 1, u)])
    assert rec._tiled is None  # the gap: one copy per source
    rec.record(0.0)
    b[0] = -2**63
    rec.record(0.5)
    rec.close()
    assert (tmp_path / "r.csv").read_text().splitlines()[1:] == [
        "0.0,18446744073709551615,1.5,2.5,0,7", "0.5,18446744073709551615,1.5,2.5,0,"
        "-9223372036854775808"]


def test_binary_values_go_to_strings_csv_as_hex(tmp_path):
    real = np.zeros(1)
    text = np.empty(3, dtype=object)
    text[:] = ["a, \"b\"", b"\x00\xff", b""]
    rec = NpyRecorder(tmp_path / "results.npy", ["r"], [(0, 1, real)],
                      string_columns=["s", "bin", "empty"], string_sources=[(0, 3, text)])
    rec.record(0.0)
    text[1] = bytes(range(3))
    rec.record(0.25)
    rec.close()
    assert (tmp_path / "strings.csv").read_text().splitlines() == [
        '"time","s","bin","empty"', '0.0,"a, ""b""","00ff",""', '0.25,"a, ""b""","000102",""']
    assert read_strings(tmp_path)["bin"] == ["00ff", "000102"]
