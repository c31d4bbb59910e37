"""Whole communication steps in C: the master's loop over many steps in one call.

Per step, the master's Python loop cost more than the FMI calls the exchange engine
(:mod:`cosim.master.engine`) makes for it: the step's bookkeeping, two engine calls, the row
copied into the recorder's block, the fall monitor (about 15 us a step of the trot on a 2-core
VM, of 110). ``qc_steps`` (``engine.c``) runs whole steps instead: for each, the engine's
advance program at t_n = t0 + n h, its exchange program, the row of the results (time, then
every recorded buffer, the cells :meth:`BlockRecorder.record` would copy) and the monitors'
bounds. It returns to Python wherever Python has something to do:

* at an operation that did not return fmi2OK (a Warning, a Discard, a unit that ends the
  simulation, an Error, a non-finite output, a value out of its input's range): Python takes
  the step over from that operation, exactly as its per-step path goes on there
  (:meth:`Engine.resume`, then the rest of :meth:`Master.step`), then its row, monitors and
  progress (:class:`cosim.master.loop.RunLoop`);
* before a program, when an FMU logged a Discard, Error or Fatal message since Python took the
  marks its error messages count from (:meth:`Engine.take_marks`), so the marks are always
  those the per-step path would have;
* after a step whose values cross a monitor's bound (:meth:`FallMonitor.bounds`): Python then
  runs every monitor on that step, and the monitor decides; the bounds only say when to look,
  and no monitor would report anything on a step within them;
* every :data:`~cosim.results.run_folder.FLUSH_CHECK_ROWS` rows, where the recorder flushes as
  it would after :meth:`~BlockRecorder.record` (a full block, or the wall-time flush);
* when the stop flag is set (SIGINT, SIGTERM, :meth:`Master.request_stop`), and at least
  every :data:`YIELD_SECONDS` of wall time, so that Python's signal handlers run (they set
  that flag) even when every unit is plain C;
* at the communication point it was given: the loop ends a block before the step that applies
  the next input event, at the next progress report and before a shorter last step, which
  Python takes.

It is used when the engine runs the system, no input signal is set (``--input``), the recorder
is a :class:`~cosim.results.run_folder.BlockRecorder` with no String or Binary columns and no
variables recorded on request, every monitor gives bounds and every recorded buffer is a
contiguous float64, int32 or bool array (8-byte integers as their float64 bits, as the recorder
copies them); otherwise, and with ``QUADCOSIM_BLOCKS=0``, the master steps in Python. Either way
the units see the same calls in the same order on the same buffers, and the results are the same
bytes (``tests/cosim/master/test_blocks.py``).
"""

from __future__ import annotations

import ctypes
import os
import time as _time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from quadcosim.cosim.fmi.fmu_log import FmuLog
from quadcosim.cosim.results.run_folder import FLUSH_CHECK_ROWS

if TYPE_CHECKING:
    from quadcosim.cosim.master.core import Master

#: environment variable: "0" steps every communication step in Python
BLOCKS_ENV = "QUADCOSIM_BLOCKS"

#: engine.c's PH_*: what comes next of communication point n's step
PH_ADVANCE, PH_EXCHANGE, PH_RECORD = PHASES = (0, 1, 2)
#: engine.c's R_*: why qc_steps returned
R_END, R_STATUS, R_LOGGED, R_WATCH, R_ROWS, R_STOP, R_YIELD = REASONS = (0, 1, 2, 3, 4, 5, 6)
#: the C loop hands back to Python at least this often (s of wall time): Python's signal
#: handlers (SIGINT, SIGTERM) run only when Python does, and units of plain C run none of it
YIELD_SECONDS = 0.05
#: the buffer types qc_steps copies into a row (engine.c's put_row; their codes are the
#: engine's, :attr:`Engine.type_codes`)
_ROW_DTYPES = (np.dtype(np.float64), np.dtype(np.int32), np.dtype(np.bool_))
#: no recorder: a row end never reached
_NO_ROW_END = 1 << 62


class RowSource(ctypes.Structure):
    """engine.c's ``RowSource``: ``n`` values of a buffer into row cells ``dst ..``."""

    _fields_ = [("src", ctypes.c_void_p), ("type", ctypes.c_long), ("dst", ctypes.c_long),
                ("n", ctypes.c_long)]


class Bound(ctypes.Structure):
    """engine.c's ``Bound``: look when ``not buf[i] >= lower or not |buf[i]| <= abs_upper``."""

    _fields_ = [("buf", ctypes.c_void_p), ("i", ctypes.c_long), ("lower", ctypes.c_double),
                ("abs_upper", ctypes.c_double)]


class Block(ctypes.Structure):
    """engine.c's ``Block``: where a run of whole steps is, and what it does."""

    _fields_ = [("t0", ctypes.c_double), ("h", ctypes.c_double), ("n", ctypes.c_long),
                ("phase", ctypes.c_long), ("k", ctypes.c_long), ("n_end", ctypes.c_long),
                ("advance", ctypes.c_void_p), ("exchange", ctypes.c_void_p),
                ("n_advance", ctypes.c_long), ("n_exchange", ctypes.c_long),
                ("times", ctypes.c_void_p), ("status", ctypes.c_long),
                ("interval", ctypes.c_long), ("rows", ctypes.c_void_p),
                ("width", ctypes.c_long), ("row", ctypes.c_long), ("row_end", ctypes.c_long),
                ("sources", ctypes.c_void_p), ("n_sources", ctypes.c_long),
                ("bounds", ctypes.c_void_p), ("n_bounds", ctypes.c_long),
                ("log_count", ctypes.c_void_p), ("log_seen", ctypes.c_long),
                ("stop", ctypes.c_void_p), ("yield_after", ctypes.c_double)]


class BlockRunner:
    """Runs a master's steps through ``qc_steps``; build it with :meth:`for_run`."""

    def __init__(self, master: Master, recorder: Any, monitors: Sequence,
                 sources: list[tuple[int, np.ndarray]]) -> None:
        engine = master._engine
        assert engine is not None
        self.master, self.engine, self.recorder = master, engine, recorder
        self.monitors = list(monitors)
        self._steps = engine.library.qc_steps
        b = self.block = Block()
        b.t0, b.h = master.t0, master.h
        b.advance, b.n_advance = ctypes.addressof(engine._advance.ops), engine._advance.n
        b.exchange, b.n_exchange = ctypes.addressof(engine._exchange.ops), engine._exchange.n
        b.times = ctypes.addressof(engine.times)
        b.log_count = ctypes.addressof(FmuLog.shared_total)
        b.stop = ctypes.addressof(master.stop_flag)
        b.yield_after = YIELD_SECONDS
        self._keep: list = [sources]
        if recorder is not None:
            table = (RowSource * max(1, len(sources)))(*[
                RowSource(arr.ctypes.data, engine.type_codes[arr.dtype], a, arr.size)
                for a, arr in sources])
            self._keep.append(table)
            b.sources, b.n_sources = ctypes.addressof(table), len(sources)
            b.interval = master.system.output_interval
        self._rows: np.ndarray | None = None
        self.watch()
        self.flush_time = 0.0  # wall time of the recorder's flushes (s)

    @classmethod
    def for_run(cls, master: Master, recorder: Any, monitors: Sequence) -> BlockRunner | None:
        """The runner for :meth:`Master.run`'s arguments, or None where the master must step
        in Python (see the module docstring)."""
        if os.environ.get(BLOCKS_ENV, "1").strip() == "0" or master._engine is None \
                or master._input_groups:
            return None
        if not all(callable(getattr(mon, "bounds", None)) for mon in monitors):
            return None
        sources: list[tuple[int, np.ndarray]] = []
        if recorder is not None:
            rows = getattr(recorder, "row_sources", None)
            found = rows() if callable(rows) else None
            if found is None:
                return None
            for _, arr in found:
                if not (isinstance(arr, np.ndarray) and arr.dtype in _ROW_DTYPES
                        and arr.flags.c_contiguous):
                    return None
            sources = list(found)
        return cls(master, recorder, monitors, sources)

    def watch(self) -> None:
        """Take the monitors' bounds again (after Python ran them: a monitor that reported
        may watch something else, or nothing, from then on)."""
        bounds = []
        for mon in self.monitors:
            for buf, i, lower, upper in mon.bounds():
                if not (isinstance(buf, np.ndarray) and buf.dtype == np.float64
                        and buf.flags.c_contiguous and 0 <= i < buf.size):
                    raise ValueError(f"monitor {mon!r}: a bound on {buf!r}[{i}]")
                bounds.append(Bound(buf.ctypes.data, i, lower, upper))
        table = (Bound * max(1, len(bounds)))(*bounds)
        self._bounds = table
        self.block.bounds, self.block.n_bounds = ctypes.addressof(table), len(bounds)

    def run_to(self, n_end: int) -> int:
        """Steps from the master's communication point to ``n_end`` (full steps only);
        returns :data:`R_END`, :data:`R_STATUS` (``block.phase``, ``block.k`` and
        ``block.status`` say where), :data:`R_WATCH` or :data:`R_STOP`. The master's ``n``,
        its units' times and the recorder's rows are brought up to date."""
        m, b, recorder, engine = self.master, self.block, self.recorder, self.engine
        b.n, b.phase, b.k, b.n_end = m.n, PH_ADVANCE, 0, n_end
        ref = ctypes.byref(b)
        while True:
            if recorder is not None:
                rows, k = recorder.block_rows()
                if rows is not self._rows:
                    self._rows = rows
                    b.rows, b.width = rows.ctypes.data, rows.shape[1]
                b.row = k
                b.row_end = min(len(rows), (k // FLUSH_CHECK_ROWS + 1) * FLUSH_CHECK_ROWS)
            else:
                b.row, b.row_end = 0, _NO_ROW_END
            b.log_seen = engine.take_marks()
            reason = self._steps(ref)
            if recorder is not None:
                f0 = _time.perf_counter()
                recorder.rows_filled(b.row)
                self.flush_time += _time.perf_counter() - f0
            if reason not in (R_LOGGED, R_ROWS, R_YIELD):  # (a signal's handler ran by now)
                break
        m.n = n = b.n
        t = m.grid_time(n)
        for u in m.scheme.units:
            u.time = t
        return reason
