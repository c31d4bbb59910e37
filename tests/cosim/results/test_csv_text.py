"""``results.csv`` made by the writer thread's C formatter (``cosim/results/csv_text.c``) is byte
for byte the Python formatting's, and the rows a recorder keeps in memory for the metrics are
bit for bit what reading the file back gives (``read_run``).

The trot test also compares with a reference recorded from the commit before the C formatter
(ef0b8d6, ``quadcosim run --stop-time 0.5 --no-plots``, once with each of Exudyn's two modules):
the SHA-256 of its results.csv. A
change of the plant or the controller changes that file too; record the digest again then
(the same command, ``sha256sum results.csv``) and say so in the commit.
"""

from __future__ import annotations

import hashlib
import json
import time

import numpy as np
import pytest
from quadcosim.cosim.results import csv_text
from quadcosim.cosim.results.reading import read_run
from quadcosim.cosim.results.run_folder import (
    WRITER_THREAD_ENV,
    CsvRecorder,
    NpyRecorder,
    column_dtype,
)

#: sha256 of results.csv of `quadcosim run --stop-time 0.5` at ef0b8d6 (501 rows), by the
#: Exudyn module the plant ran on (``QUADCOSIM_EXUDYN=regular`` for exudynCPP: the two differ
#: by round-off, e.g. 1e-22 in q[2] at the second row)
TROT_05_SHA256 = {
    "exudynCPPfast": "252cfd2ac1c37b9fbbefa213a60d2cb137f9828552ad796e9778820164aa7421",
    "exudynCPP": "f0fedfdbad4320d23a1c10faea0fa11f5d0ad2133377334e214278d9309f2d81",
}

pytestmark = pytest.mark.skipif(csv_text.library() is None,
                                reason="no C compiler: results.csv is formatted in Python")

#: Reals that test the formatting's corners: signed zeros, NaN, infinities, subnormals, the
#: largest double, decimal ties at the 12th digit, both notations of %g
CORNERS = [0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 5e-324, -2.2250738585072014e-308,
           1.7976931348623157e308, 100000000000.5, 100000000001.5, 0.5, 2.5, 1e-5, 1e-4,
           0.0001234567890125, 123456789012.0, 1234567890123.0, 1e16, 0.1 + 0.2, 1 / 3]
#: times: repr's corners (exponent notation below 1e-4 and from 1e16)
TIMES = [0.0, 1e-5, 0.1 + 0.2, 1.0, 123456789.123, 1e16, 2.5e-7]


def _sources():
    real = np.zeros(6)
    i32 = np.zeros(2, dtype=np.int32)
    flag = np.zeros(1, dtype=np.bool_)
    i64 = np.zeros(2, dtype=np.int64)
    u64 = np.zeros(1, dtype=np.uint64)
    free = np.array([0.25, -0.0])  # constant over blocks, then changed
    columns = [f"c{i}" for i in range(15)]
    # a gap at column 14 (no source: written as 0)
    sources = [(0, 6, real), (6, 8, i32), (8, 9, flag), (9, 11, i64), (11, 12, u64),
               (12, 14, free)]
    return columns, sources, (real, i32, flag, i64, u64, free)


def _record(path, cls, rows: int, flush_rows: int, keep: bool = True):
    rng = np.random.default_rng(11)
    columns, sources, (real, i32, flag, i64, u64, free) = _sources()
    rec = cls(path, columns, sources, flush_rows=flush_rows, keep=keep)
    for k in range(rows):
        real[:] = rng.standard_normal(6) * 10.0 ** rng.integers(-320, 300, 6)
        real[k % 6] = CORNERS[k % len(CORNERS)]
        i32[:] = rng.integers(-2**31, 2**31, 2)
        flag[0] = k % 3 == 0
        i64[:] = [-2**63 + k, 2**63 - 1 - (k // 50)]
        u64[0] = 2**64 - 1 - k
        if k == 40:
            free[1] = 0.0
        t = TIMES[k % len(TIMES)] + (k // len(TIMES))
        rec.record(t)
    rec.close()
    table = [{"column": c, "file": "results", "dtype": column_dtype(arr.dtype)}
             for a, b, arr in sources for c in columns[a:b]
             if column_dtype(arr.dtype) != "float64"]
    (path.parent / "summary.json").write_text(json.dumps({"columns": table}))
    return rec


def _same_bits(a: np.ndarray, b: np.ndarray) -> None:
    assert a.dtype == b.dtype and a.shape == b.shape
    for name in a.dtype.names:
        assert a[name].tobytes() == b[name].tobytes(), name


@pytest.mark.parametrize("thread", ["1", "0"], ids=["writer-thread", "master-thread"])
def test_c_text_is_the_python_text_and_memory_is_the_file_read_back(tmp_path, monkeypatch,
                                                                     thread):
    (tmp_path / "c").mkdir()
    (tmp_path / "py").mkdir()
    monkeypatch.setenv(WRITER_THREAD_ENV, thread)
    rec = _record(tmp_path / "c" / "results.csv", CsvRecorder, 300, 64)
    assert (rec._writer is not None) == (thread == "1") and rec.rows == 300
    monkeypatch.setenv(csv_text.CSV_C_ENV, "0")
    py = _record(tmp_path / "py" / "results.csv", CsvRecorder, 300, 64)
    assert py._writer is None and py.results() is None
    text = (tmp_path / "c" / "results.csv").read_bytes()
    assert text == (tmp_path / "py" / "results.csv").read_bytes()
    for field in (b",nan,", b",-inf,", b",-0,", b",4.94065645841e-324,", b",1e+16,"):
        assert field in text, field
    _same_bits(rec.results(), read_run(tmp_path / "c").results)


@pytest.mark.parametrize("kind", ["moderate", "near-ties", "near-powers-of-ten"])
def test_the_digits_made_without_printf_are_printfs(kind):
    """csv_text.c makes the 12 digits of values from 1e-11 to 1e12 itself (and leaves the
    uncertain ones, within 2^-10 of a tie, to printf): against Python's %.12g and float() on
    values where that matters: every magnitude of the range, decimal ties at the 12th digit
    and the last bits below and above powers of ten."""
    rng = np.random.default_rng(["moderate", "near-ties", "near-powers-of-ten"].index(kind))
    shape = (64, 100)
    sign = np.where(rng.random(shape) < 0.5, -1.0, 1.0)
    if kind == "moderate":
        v = rng.random(shape) * 10.0 ** rng.integers(-13, 14, shape) * sign
    elif kind == "near-ties":
        n = rng.integers(10**11, 10**12, shape).astype(float)
        v = (n + 0.5 + rng.integers(-2, 3, shape) * 2.0**-11) * 10.0 ** rng.integers(-22, 1, shape)
        v *= sign
    else:
        v = 10.0 ** rng.integers(-12, 14, shape) * (1 + rng.integers(-4, 5, shape) * 2.0**-52)
        v *= sign
    block = np.concatenate([1e-3 * np.arange(shape[0])[:, None], v], axis=1)
    back = np.empty_like(block)
    text = csv_text.BlockText(csv_text.library(), [0] * block.shape[1], len(block))(
        block, csv_text.times_text(block[:, 0]), back)
    fmt = ",".join(["%r"] + ["%.12g"] * shape[1])
    want = "".join(fmt % tuple(r) + "\n" for r in block.tolist())
    assert bytes(text).decode() == want
    read = np.array([[float(x) for x in line.split(",")] for line in want.splitlines()])
    assert back.tobytes() == read.tobytes()


def test_npy_memory_is_the_file_read_back(tmp_path):
    rec = _record(tmp_path / "results.npy", NpyRecorder, 100, 16)
    _same_bits(rec.results(), np.load(tmp_path / "results.npy"))


def test_a_writer_error_is_raised_on_close_and_the_rows_before_it_stay(tmp_path):
    columns, sources, (real, *_) = _sources()
    rec = CsvRecorder(tmp_path / "results.csv", columns, sources, flush_rows=8)
    for k in range(20):
        real[:] = k
        rec.record(k * 1e-3)
    waited = 0
    while rec.rows < 16 and waited < 3000:  # the writer has the first two blocks
        time.sleep(0.01)
        waited += 1
    good = rec._file
    rec._file = open(tmp_path / "results.csv", "rb")  # the next write fails (as a full disk)
    try:
        with pytest.raises(OSError):
            rec.close()
    finally:
        good.close()
    lines = (tmp_path / "results.csv").read_text().splitlines()
    assert len(lines) == 1 + 16 and lines[-1].startswith("0.015,15,") and rec.rows == 16
    assert rec.last_time == 0.015


def test_trot_results_csv_is_todays_and_metrics_come_from_memory(tmp_path, monkeypatch):
    """0.5 s of `quadcosim run` (the default trot): results.csv equals the reference of the
    commit before, byte for byte; the metrics come from the kept rows, which equal the file
    read back bit for bit; with the Python formatting the file and the metrics are the same."""
    from quadcosim.cosim.config.load import load_system
    from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu
    from quadcosim.cosim.run import runner

    build_fmu(FMU_SPECS["raibert"])
    build_fmu(FMU_SPECS["plant"])
    kept = {}
    real_post = runner._post

    def post(result, request, recorder=None):
        kept[result.run_dir.name] = recorder.results()
        return real_post(result, request, recorder)

    monkeypatch.setattr(runner, "_post", post)
    out = {}
    for name, c in (("c", "1"), ("py", "0")):
        monkeypatch.setenv(csv_text.CSV_C_ENV, c)
        out[name] = runner.run(runner.RunRequest(system=load_system("trot"), stop_time=0.5,
                                                 out_dir=tmp_path / name, plots=False))
    text = (tmp_path / "c" / "results.csv").read_bytes()
    assert text == (tmp_path / "py" / "results.csv").read_bytes()
    ran = out["c"].summary["host"].get("exudyn", "")  # "1.13.6 (exudynCPPfast)" in process
    module = ran[ran.find("(") + 1:-1] if "(" in ran else None
    want = [TROT_05_SHA256[module]] if module in TROT_05_SHA256 else list(TROT_05_SHA256.values())
    assert hashlib.sha256(text).hexdigest() in want, (
        f"results.csv of the 0.5 s trot (Exudyn module {module or 'not reported'}) differs "
        "from the recorded reference (a changed plant or controller changes it too: see this "
        "module's docstring)")
    assert kept["py"] is None and len(kept["c"]) == 501
    _same_bits(kept["c"], read_run(tmp_path / "c").results)
    assert out["c"].summary["metrics"] == out["py"].summary["metrics"]
    assert out["c"].summary["metrics"]["basic"]["min_height"] == 0.344565940139
