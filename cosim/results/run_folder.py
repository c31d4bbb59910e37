"""Run results: ``results.csv`` (or ``results.npy``) written as the run goes, ``summary.json``,
reading runs back.

``results.csv`` follows the FMI cross-check CSV rules that ``fmpy.util.read_csv`` reads: a
header of quoted names, ``time`` first, then the FMI variable names of every unit's outputs and
unconnected inputs (a name that two units share is written ``unit.name``). Booleans are 0/1,
Integers and Enumerations (FMI 3.0: Int8 .. UInt64) integers, every digit of them (an int64 or
uint64 value is never held as a float64 on the way), Reals with :data:`DIGITS` significant
digits. Rows are buffered in preallocated numpy blocks and appended with one write every
:data:`FLUSH_ROWS` rows or :data:`FLUSH_SECONDS` of wall time, so a run that fails or is
interrupted keeps everything up to its last communication point once :meth:`CsvRecorder.close`
ran (the master does that on every path) and at most the last blocks when the process is killed.
A full block goes to a writer thread, which formats and writes it in one C call without the GIL
(:mod:`cosim.results.csv_text`: the same bytes as the Python formatting, which runs on the
master's thread when there is no C compiler) while the master fills the next one; ``keep=True``
also keeps the rows as the file reads back (:meth:`BlockRecorder.results`: ``quadcosim run``
computes its metrics and figures from them instead of reading results.csv again).

``[output] format = "npy"`` in a system file writes ``results.npy`` instead: the same columns as
fields of a NumPy structured array (NumPy's ``.npy`` format, version 1.0; float64 for Reals,
int64 for Integers, Enumerations and Booleans, uint64 for FMI 3.0 UInt64: every bit of every
value), read with one call, ``numpy.load("results.npy")`` (or
:func:`cosim.results.reading.read_run`, which reads either). Its rows are appended block by
block like the CSV's and the header's row count is rewritten after each block, so a run that
stops keeps every flushed row there too. Writing a block costs a copy of its bytes instead of
formatting every value as text (the CSV's ``%.12g`` costs ~170 ns a value).

String variables go to ``strings.csv`` beside it, on the same rows (``time`` first as a
number, every string quoted the CSV way, RFC 4180: ``"a ""b"", c"``), and so do FMI 3.0
Binary variables, as hex text (two lowercase hex digits a byte, ``""`` for no bytes:
``bytes.fromhex`` reads it back): ``fmpy.util.read_csv`` parses every field of a file as a
number, so strings in ``results.csv`` would make it unreadable there. Read them with
:func:`cosim.results.reading.read_strings` (or Python's ``csv`` module).
"""

from __future__ import annotations

import csv
import io
import json
import os
import queue
import threading
import time as _time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.lib import format as npy_format
from quadcosim.cosim.results import csv_text

#: rows buffered before a write
FLUSH_ROWS = 512
#: blocks of rows a recorder with a writer thread holds (one filled, the others written)
WRITER_BLOCKS = 8
#: environment variable: "0" makes the C formatter write results.csv on the master's thread
#: (no writer thread)
WRITER_THREAD_ENV = "QUADCOSIM_WRITER_THREAD"
#: a recorder with ``keep`` keeps at most this many cells (8 bytes each: 128 MiB; a 10 s trot
#: is 1.2 million); beyond, it drops them and the run's file is read back instead
KEEP_CELLS = 1 << 24
#: and at least this often (s of wall time), looked at every FLUSH_CHECK_ROWS rows
FLUSH_SECONDS = 1.0
FLUSH_CHECK_ROWS = 32
#: significant digits of the recorded values (time is written exactly)
DIGITS = 12

RESULTS_FILE = "results.csv"
NPY_FILE = "results.npy"
STRINGS_FILE = "strings.csv"
SUMMARY_FILE = "summary.json"
SYSTEM_FILE = "system.toml"


def column_dtype(dtype: Any) -> str:
    """The NumPy type of a results column recorded from a buffer of ``dtype``: ``float64``
    for floating-point buffers, ``int64`` for integers and Booleans (0/1, as results.csv
    writes them), ``uint64`` for uint64 buffers (FMI 3.0 UInt64: values above 2^63)."""
    dt = np.dtype(dtype)
    if dt.kind == "u" and dt.itemsize == 8:
        return "uint64"
    if dt.kind in "biu":
        return "int64"
    return "float64"


def _wide(dtype: Any) -> str | None:
    """``int64``/``uint64`` for a buffer whose values float64 does not hold exactly (8-byte
    integers); None for the others (floats, bools, integers of up to 4 bytes)."""
    dt = np.dtype(dtype)
    if dt.kind in "iu" and dt.itemsize == 8:
        return column_dtype(dt)
    return None


def _text(x: Any) -> str:
    """A strings.csv field: Binary values (bytes) as hex text, the others as ``str``."""
    return x.hex() if isinstance(x, bytes | bytearray) else str(x)


class BlockRecorder:
    """Append rows ``(t, values...)`` to a results file, in blocks (a subclass writes them).

    Parameters
    ----------
    path : Path
        The results file (created, truncated).
    columns : list of str
        Column names after ``time``.
    sources : list of (start, stop, ndarray)
        Where each row's values come from: ``row[1 + start:1 + stop] = array`` at every
        :meth:`record` (the arrays are the master's live buffers). A column's type follows
        its source's (:func:`column_dtype`, :attr:`dtypes`).
    string_columns, string_sources : optional
        The same for String and Binary variables (object arrays of ``str`` and ``bytes``),
        written to :data:`STRINGS_FILE` in the same folder when there are any (Binary values
        as hex text).

    Notes
    -----
    Rows are buffered in one block of 8-byte cells, read as float64: time and every source
    float64 holds exactly (floats, Booleans, integers of up to 4 bytes) as its values; a
    source of int64 or uint64 values (FMI 3.0 Int64, Enumeration, UInt64) as their bits,
    copied through a float64 view of it (a copy never changes bits), so a 64-bit integer is
    never rounded to a float64 on the way. :meth:`record` copies each source once, by one
    ``numpy.concatenate`` when the sources tile the row.
    """

    def __init__(self, path: Path, columns: Sequence[str],
                 sources: Sequence[tuple[int, int, np.ndarray]],
                 flush_rows: int = FLUSH_ROWS, flush_seconds: float = FLUSH_SECONDS,
                 string_columns: Sequence[str] = (),
                 string_sources: Sequence[tuple[int, int, np.ndarray]] = (),
                 keep: bool = False) -> None:
        self.path = Path(path)
        #: keep every written row in memory (:meth:`results`)
        self.keep = keep
        self._kept: list[np.ndarray] = []
        self._string_sources = [arr for _, _, arr in sorted(string_sources,
                                                            key=lambda s: s[0])]
        self._string_rows: list[list] = []
        self._strings = None
        if string_columns:
            self._strings = open(self.path.with_name(STRINGS_FILE), "w", encoding="utf-8",
                                 newline="")
            # time unquoted (a number every CSV reader takes), every string quoted
            self._string_writer = csv.writer(self._strings, quoting=csv.QUOTE_NONNUMERIC,
                                             lineterminator="\n")
            self._string_writer.writerow(["time", *string_columns])
        self.columns = list(columns)
        self.sources = [(1 + a, 1 + b, arr) for a, b, arr in sources]
        #: the NumPy type of each column, time first (float64 where no source says)
        self.dtypes = ["float64"] * (1 + len(self.columns))
        copied = []  # (start, stop, what is copied: the values, or the bits of 8-byte ints)
        bits: dict[str, list[int]] = {"int64": [], "uint64": []}
        for a, b, arr in self.sources:
            dt = np.asarray(arr).dtype
            self.dtypes[a:b] = [column_dtype(dt)] * (b - a)
            wide = _wide(dt)
            if wide:
                bits[wide] += range(a, b)
            copied.append((a, b, arr.view(np.float64) if wide else arr))
        self._copied = copied
        #: the columns held as bits, by type: (columns, "int64" | "uint64")
        self._bits = [(np.array(cols, dtype=np.intp), w) for w, cols in bits.items() if cols]
        self._block = np.zeros((flush_rows, 1 + len(self.columns)))
        # sources that tile the row are copied by one concatenate (about half the time of one
        # slice assignment per source)
        ordered = sorted(copied, key=lambda s: s[0])
        end = 1
        for a, b, _ in ordered:
            end = b if a == end else -1
        self._tiled = [arr for _, _, arr in ordered] \
            if ordered and end == self._block.shape[1] else None
        self._k = 0
        self._flush_seconds = flush_seconds
        self._last_flush = _time.perf_counter()
        self.rows = 0
        self.last_time: float | None = None
        self._file = self._open()
        self._writer: threading.Thread | None = None
        self._error: BaseException | None = None
        if self._threaded():
            # full blocks go to a writer thread through _todo and come back through _free:
            # the master fills the next block while the last one is formatted and written
            self._todo: queue.Queue = queue.Queue()
            self._free: queue.Queue = queue.Queue()
            for _ in range(WRITER_BLOCKS - 1):
                self._free.put(np.zeros_like(self._block))
            self._writer = threading.Thread(target=self._write_blocks, daemon=True,
                                            name=f"results writer {self.path.name}")
            self._writer.start()

    def _threaded(self) -> bool:
        """Whether blocks are written by a writer thread (a subclass whose :meth:`_write`
        runs without the GIL says so); otherwise :meth:`flush` writes them."""
        return False

    def _write_blocks(self) -> None:
        """The writer thread: write each block handed over, until None comes."""
        while True:
            item = self._todo.get()
            if item is None:
                return
            block, k, extra = item
            try:
                if self._error is None:
                    self._write_off_thread(block[:k], extra)
                    self._count(block[:k])
            except BaseException as exc:  # raised on the master's thread (flush, close)
                self._error = exc
            finally:
                self._free.put(block)

    def _handoff(self, block: np.ndarray) -> Any:
        """What the writer thread needs beside the rows of ``block``, made on the master's
        thread when the block is handed over (a subclass's)."""
        return None

    def _write_off_thread(self, block: np.ndarray, extra: Any) -> None:
        """Write ``block`` on the writer thread (``extra``: :meth:`_handoff`'s)."""
        self._write(block)
        self._file.flush()

    def _written(self, block: np.ndarray) -> None:
        """Write ``block`` and flush the file (without a writer thread)."""
        self._write(block)
        self._file.flush()
        self._count(block)

    def _count(self, block: np.ndarray) -> None:
        """Count the rows of ``block`` as written (and stop keeping rows beyond
        :data:`KEEP_CELLS`)."""
        self.rows += len(block)
        self.last_time = float(block[-1, 0])
        if self.keep and self.rows * block.shape[1] > KEEP_CELLS:
            self.keep = False
            self._kept.clear()

    def _open(self):  # pragma: no cover - abstract
        """Create the file and write its header; return the open file."""
        raise NotImplementedError

    def _write(self, block: np.ndarray) -> None:  # pragma: no cover - abstract
        """Append ``block`` (rows of 8-byte cells as float64, see the class notes)."""
        raise NotImplementedError

    def record(self, t: float) -> None:
        """Append the current values of the sources at time ``t`` (s)."""
        row = self._block[self._k]
        row[0] = t
        if self._strings is not None:
            self._string_rows.append([float(t), *(_text(x) for arr in self._string_sources
                                                  for x in arr)])
        if self._tiled is not None:
            np.concatenate(self._tiled, out=row[1:])
        else:
            for a, b, arr in self._copied:
                row[a:b] = arr
        self._k += 1
        self._flush_if_due()

    def _flush_if_due(self) -> None:
        """Flush a full block, and at every FLUSH_CHECK_ROWS rows once FLUSH_SECONDS passed."""
        k = self._k
        if k == len(self._block) or (
                k % FLUSH_CHECK_ROWS == 0
                and _time.perf_counter() - self._last_flush > self._flush_seconds):
            self.flush()

    def row_sources(self) -> list[tuple[int, np.ndarray]] | None:
        """Where a row's cells come from, for a writer of rows other than :meth:`record`
        (the master's C loop, :mod:`cosim.master.blocks`): ``(first column, array)`` in the
        block's layout (time in column 0), 8-byte integers as their float64
        bits; None when rows need :meth:`record` (String or Binary variables)."""
        if self._strings is not None:
            return None
        return [(a, arr) for a, _, arr in self._copied]

    def block_rows(self) -> tuple[np.ndarray, int]:
        """The block rows are filled into now, and its next row (see :meth:`row_sources`)."""
        return self._block, self._k

    def rows_filled(self, k: int) -> None:
        """Rows of :meth:`block_rows`' block up to ``k`` were filled: written as
        :meth:`record` would have after the last of them (a full block, or the wall-time
        flush at a multiple of :data:`FLUSH_CHECK_ROWS`)."""
        if k != self._k:
            self._k = k
            self._flush_if_due()

    def put_integers(self, rows: list[list], block: np.ndarray, kept: np.ndarray) -> None:
        """Put the 64-bit integers of ``block`` (rows of the block's ``kept`` columns, a
        boolean mask, as ``block[:, kept].tolist()`` gives them) into ``rows``, as Python
        ints read from their bits."""
        where = np.cumsum(kept) - 1  # a kept column's position in a row of ``rows``
        for cols, w in self._bits:
            cols = cols[kept[cols]]
            if not len(cols):
                continue
            values = np.ascontiguousarray(block[:, cols]).view(w).tolist()
            positions = where[cols].tolist()
            for r, ints in zip(rows, values, strict=True):
                for j, x in zip(positions, ints, strict=True):
                    r[j] = x

    def flush(self) -> None:
        """Write the buffered rows (with a writer thread: hand them over) and flush the
        file."""
        if self._error is not None:
            raise self._error
        k = self._k
        if k:
            if self._writer is not None:
                self._todo.put((self._block, k, self._handoff(self._block[:k])))
                self._block = self._free.get()
            else:
                self._written(self._block[:k])
            self._k = 0
        elif self._writer is None:
            self._file.flush()
        if self._strings is not None:
            self._string_writer.writerows(self._string_rows)
            self._string_rows.clear()
            self._strings.flush()
        self._last_flush = _time.perf_counter()

    def close(self) -> None:
        """Flush, wait for the writer thread, close (idempotent). Raises what writing
        raised."""
        if self._file.closed:
            return
        try:
            if self._error is None:
                self.flush()
        finally:
            if self._writer is not None:
                self._todo.put(None)
                self._writer.join()
            self._file.close()
            if self._strings is not None:
                self._strings.close()
        if self._error is not None:
            raise self._error

    def results(self) -> np.ndarray | None:
        """The rows written, as :func:`~cosim.results.reading.read_run` reads the file back
        (after :meth:`close`; ``keep=True``), or None when this recorder cannot give them
        without reading the file."""
        return None


class CsvRecorder(BlockRecorder):
    """``results.csv``: time exactly (shortest repr), Integer and Boolean sources as integers
    (every digit of an int64 or uint64), Reals with :data:`DIGITS` significant digits."""

    def _open(self):
        self._specs = ["%r"] + [f"%.{DIGITS}g"] * len(self.columns)
        for a, b, arr in self.sources:
            if np.issubdtype(np.asarray(arr).dtype, np.integer):
                self._specs[a:b] = ["%d"] * (b - a)
        self._fmt = ",".join(self._specs)
        #: each column's kind for csv_text.c (time's is not read)
        self._kinds = [csv_text.K_INT_VALUE if spec == "%d" else csv_text.K_REAL
                       for spec in self._specs]
        for cols, w in self._bits:
            for c in cols.tolist():
                self._kinds[c] = (csv_text.K_INT64_BITS if w == "int64"
                                  else csv_text.K_UINT64_BITS)
        lib = csv_text.library()
        self._text = (csv_text.BlockText(lib, self._kinds, len(self._block))
                      if lib is not None else None)
        header = ",".join(f'"{c}"' for c in ["time", *self.columns]) + "\n"
        if self._text is not None:  # the C text is bytes, written as they are
            f = open(self.path, "wb")
            f.write(header.encode("utf-8"))
        else:
            f = open(self.path, "w", encoding="utf-8", newline="\n")
            f.write(header)
        f.flush()
        return f

    def _threaded(self) -> bool:
        return self._text is not None and os.environ.get(WRITER_THREAD_ENV, "1") != "0"

    def results(self) -> np.ndarray | None:
        """The rows as :func:`~cosim.results.reading.read_run` reads ``results.csv`` back:
        ``time`` and Reals as their text reads (float64), integer and Boolean columns exactly
        (int64, uint64: :attr:`dtypes`); None without the C formatter or ``keep``, or for
        column names ``fmpy.util.read_csv`` would not read back as they are (a comma, a
        quote)."""
        if self._text is None or not self.keep or not self._file.closed:
            return None
        names = ["time", *self.columns]
        if any("," in nm or '"' in nm for nm in names):
            return None
        rows = sum(len(k) for k in self._kept)
        out = np.empty(rows, dtype=[(nm, dt) for nm, dt in zip(names, self.dtypes,
                                                                strict=True)])
        # every field is 8 bytes: the kept cells go in as they are (the bits of 64-bit
        # integers are those integers), then the other integer and Boolean columns, held as
        # float64 values, are converted
        cells = out.view(np.float64).reshape(rows, len(names))
        r = 0
        for block in self._kept:
            cells[r:r + len(block)] = block
            r += len(block)
        bits = (csv_text.K_INT64_BITS, csv_text.K_UINT64_BITS)
        for j, (nm, kind) in enumerate(zip(names, self._kinds, strict=True)):
            if self.dtypes[j] != "float64" and kind not in bits:
                out[nm] = np.concatenate([block[:, j] for block in self._kept]) \
                    if self._kept else []
        return out

    def _handoff(self, block: np.ndarray) -> tuple[bytes, np.ndarray | None]:
        # the times' text (Python's repr) and, to keep, the array the writer reads them into
        return csv_text.times_text(block[:, 0]), np.empty_like(block) if self.keep else None

    def _write_off_thread(self, block: np.ndarray, extra: tuple) -> None:
        times, parsed = extra
        self._text(block, times, parsed, self._file.fileno())  # formats and writes, no GIL
        if parsed is not None:
            self._kept.append(parsed)

    def _write(self, block: np.ndarray) -> None:
        if self._text is not None:  # the C formatter on this thread (no writer thread)
            self._write_off_thread(block, self._handoff(block))
            return
        # columns constant over the block (free inputs, mostly) are formatted once and
        # written into this block's row format: the same text, a fifth of the work
        bits = block.view(np.uint64)  # bit-equal: -0.0 and 0.0 print differently
        const = (bits == bits[0]).all(axis=0)
        const[0] = False
        if const.any():
            first = block[:1].tolist()
            if self._bits:
                self.put_integers(first, block[:1], np.ones(len(const), dtype=bool))
            fmt = ",".join((spec % first[0][j]).replace("%", "%%") if const[j] else spec
                           for j, spec in enumerate(self._specs))
            rows = block[:, ~const].tolist()
            if self._bits:
                self.put_integers(rows, block, ~const)
        else:
            fmt, rows = self._fmt, block.tolist()
            if self._bits:
                self.put_integers(rows, block, ~const)
        self._file.write("".join((fmt % tuple(r)) + "\n" for r in rows))


#: column type -> the .npy field type (little-endian, 8 bytes each)
_NPY_TYPES = {"float64": "<f8", "int64": "<i8", "uint64": "<u8"}


class NpyRecorder(BlockRecorder):
    """``results.npy``: a NumPy structured array of fields ``time``, columns... (float64
    for Reals, int64 for integers and Booleans, uint64 for UInt64: :attr:`dtypes`;
    ``numpy.load`` reads it); the header's row count is rewritten after every block."""

    def _descr(self) -> list[tuple[str, str]]:
        return [(c, _NPY_TYPES[t]) for c, t in zip(["time", *self.columns], self.dtypes,
                                                    strict=True)]

    def results(self) -> np.ndarray | None:
        """The rows as ``numpy.load`` reads ``results.npy`` back (after :meth:`close`;
        ``keep=True``; else None)."""
        if not self.keep or not self._file.closed:
            return None
        dtype = np.dtype(self._descr())
        if not self._kept:
            return np.zeros(0, dtype=dtype)
        return np.concatenate(self._kept).view(dtype).reshape(-1)

    def _header(self, rows: int) -> bytes:
        """NumPy's own .npy 1.0 header (``numpy.lib.format``): it leaves room for the row
        count to grow, so the header keeps its length and is rewritten in place."""
        buf = io.BytesIO()
        npy_format.write_array_header_1_0(buf, {"descr": self._descr(), "fortran_order": False,
                                                "shape": (rows,)})
        return buf.getvalue()

    def _open(self):
        try:
            self._header(0)
        except ValueError:  # numpy: the header is too long for format 1.0
            raise ValueError(f"{self.path}: {len(self.columns)} columns do not fit a .npy "
                             f"1.0 header; use the csv format") from None
        held = {int(c) for cols, _ in self._bits for c in cols}
        #: integer columns held as values (int32 and bool sources): converted when written
        self._int_values = np.array([c for c, t in enumerate(self.dtypes)
                                     if t != "float64" and c not in held], dtype=np.intp)
        f = open(self.path, "wb")
        f.write(self._header(0))
        f.flush()
        return f

    def _write(self, block: np.ndarray) -> None:
        f = self._file
        out = np.ascontiguousarray(block, dtype="<f8")  # 8 bytes a field, in column order
        if len(self._int_values):
            if out is block:
                out = out.copy()
            out.view("<i8")[:, self._int_values] = block[:, self._int_values]
        f.write(out.tobytes())
        if self.keep:
            self._kept.append(out.copy() if out is block else out)
        end = f.tell()
        f.seek(0)
        f.write(self._header(self.rows + len(block)))
        f.seek(end)


#: results file format -> (file name, recorder class)
RESULT_FORMATS: dict[str, tuple[str, type[BlockRecorder]]] = {
    "csv": (RESULTS_FILE, CsvRecorder),
    "npy": (NPY_FILE, NpyRecorder),
}


def make_recorder(fmt: str, folder: Path, columns: Sequence[str],
                  sources: Sequence[tuple[int, int, np.ndarray]], **kwargs) -> BlockRecorder:
    """The recorder of format ``fmt`` (:data:`RESULT_FORMATS`) writing into ``folder``."""
    name, cls = RESULT_FORMATS[fmt]
    return cls(Path(folder) / name, columns, sources, **kwargs)


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write JSON atomically (temporary file + rename), so a reader never sees half a file."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2, default=_jsonable) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serializable: {x!r}")
