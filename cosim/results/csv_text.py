"""``results.csv`` text made in C (``csv_text.c``), so that a writer thread formats and writes
blocks of rows while the master steps: ctypes releases the GIL for the call, and the text is
byte for byte the Python formatting's (:class:`~cosim.results.run_folder.CsvRecorder`; tested
in ``tests/cosim/results/test_csv_text.py`` against it and against a reference file).

``setup.py`` compiles it into the package as the plain library ``_qccsvtext<EXT_SUFFIX>``
(:mod:`cosim.native`, like the exchange engine); nothing is compiled at run time, and a missing
library, or one built from another ``csv_text.c``, is an error naming it. With a decimal point
other than ``.`` (C's formatting follows the locale) or with ``QUADCOSIM_CSV_C=0`` the recorder
formats in Python on the stepping thread, as before. :func:`build_library` compiles the source
with other flags (sanitized builds).
"""

from __future__ import annotations

import ctypes
import locale
import logging
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from quadcosim.cosim import native

log = logging.getLogger(__name__)

#: environment variable: "0" formats results.csv in Python on the stepping thread
CSV_C_ENV = "QUADCOSIM_CSV_C"
SOURCE = Path(__file__).with_name("csv_text.c")
#: the library's name beside this module, without EXT_SUFFIX (setup.py builds it)
LIBRARY_STEM = "_qccsvtext"
#: csv_text.c's column kinds
K_REAL, K_INT_VALUE, K_INT64_BITS, K_UINT64_BITS = range(4)
#: bytes of one field in csv_text.c (its FIELD)
FIELD = 32

_library: ctypes.CDLL | None = None


def load_library(path: Path) -> ctypes.CDLL:
    """Load a formatter library built from :data:`SOURCE` (checked by its digest).

    Raises
    ------
    cosim.native.NativeLibraryError
        If it cannot be loaded or was built from another csv_text.c.
    """
    try:
        dll = ctypes.CDLL(str(path))  # CDLL: the GIL is released during the call
    except OSError as exc:
        raise native.NativeLibraryError(f"the results.csv formatter {path} cannot be loaded: "
                                        f"{exc}; {native.REBUILD}") from exc
    native.check_source_digest(dll, "qc_csv_text_source_digest", Path(path), [SOURCE])
    fn = dll.qc_csv_text
    fn.restype = ctypes.c_long
    p = ctypes.c_void_p
    fn.argtypes = [p, ctypes.c_long, ctypes.c_long, p, ctypes.c_char_p, ctypes.c_long,
                   p, ctypes.c_long, p, p, p, p, p, ctypes.c_int]
    return dll


def build_library(out: Path, extra_flags: Sequence[str] = (), cc: str | None = None) -> Path:
    """Compile :data:`SOURCE` into ``out`` with setup.py's flags (C99, ``-ffp-contract=off``:
    the digits' exactness argument in csv_text.c counts every rounding), then ``extra_flags``
    (sanitized builds); load it with :func:`load_library`."""
    return native.build_library([SOURCE], out, extra_flags, cc)


def library() -> ctypes.CDLL | None:
    """The formatter setup.py built beside this module, loaded and checked once; None when
    results.csv is formatted in Python (``QUADCOSIM_CSV_C=0``, or a decimal point other than
    ``.``).

    Raises
    ------
    cosim.native.NativeLibraryError
        If it is missing, or was built from another csv_text.c.
    """
    global _library
    if os.environ.get(CSV_C_ENV, "1") == "0":
        return None
    if _library is not None:
        return _library
    if locale.localeconv()["decimal_point"] != ".":
        return None  # C's printf and strtod would follow the locale; Python's do not
    _library = load_library(native.library_path(SOURCE.parent, LIBRARY_STEM))
    return _library


#: csv_text.c's QC_WRITE_ERROR: a failed write returns -(QC_WRITE_ERROR + errno)
WRITE_ERROR = 1000


def times_text(times: np.ndarray) -> bytes:
    """The time column's text of a block: Python's repr of each time (as ``%r`` writes it), a
    line each."""
    return ("\n".join(map(repr, times.tolist())) + "\n").encode("ascii")


class BlockText:
    """Formats and writes blocks of one recorder's rows: ``kinds`` per column (time first),
    buffers sized for ``max_rows`` rows, kept between calls (one call at a time: the writer
    thread's)."""

    def __init__(self, lib: ctypes.CDLL, kinds: list[int], max_rows: int) -> None:
        self._fn = lib.qc_csv_text
        cols = len(kinds)
        self.cols = cols
        self._kinds = np.array(kinds, dtype=np.intc)
        self._cap = max_rows * (cols * (FIELD + 1) + 64)
        self._out = ctypes.create_string_buffer(self._cap)
        self._constant = np.zeros(cols, dtype=np.uint8)
        self._cache = np.zeros(cols * FIELD, dtype=np.uint8)
        self._cache_len = np.zeros(cols, dtype=np.intc)
        self._cache_back = np.zeros(cols)

    def __call__(self, block: np.ndarray, times: bytes, parsed: np.ndarray | None = None,
                 fd: int = -1) -> memoryview:
        """Format ``block`` (rows of float64 cells, C order; ``times``: its time column's
        :func:`times_text`), write the text to the file descriptor ``fd`` (when >= 0) and
        put into ``parsed`` (an array like ``block``, or None) the cells as the text reads
        back. One C call, without the GIL. Returns the text.

        Raises
        ------
        OSError
            Writing failed (the errno of the write).
        """
        rows = block.shape[0]
        n = self._fn(block.ctypes.data, rows, self.cols, self._kinds.ctypes.data, times,
                     len(times), self._out, self._cap,
                     None if parsed is None else parsed.ctypes.data,
                     self._constant.ctypes.data, self._cache.ctypes.data,
                     self._cache_len.ctypes.data, self._cache_back.ctypes.data, fd)
        if n <= -WRITE_ERROR:
            err = -n - WRITE_ERROR
            raise OSError(err, os.strerror(err))
        if n < 0:
            raise RuntimeError(f"csv_text.c: block of {rows} rows not formatted (status {n})")
        return memoryview(self._out)[:n]
