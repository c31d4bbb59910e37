"""The master's stepping loop (:meth:`Master.run`): steps, rows, monitors, progress, stop.

After every communication step the loop records a row every ``output_interval`` steps (and
after a shorter last step), asks every monitor, reports progress every ``progress_every`` steps
and looks at the stop flag (SIGINT, SIGTERM and :meth:`Master.request_stop` set it; the loop
checks it between steps, so an FMU is never interrupted inside a call). Where it can, it runs
blocks of steps in C (:mod:`cosim.master.blocks`) and takes over in Python wherever a step
needs Python; otherwise every step goes through :meth:`Master.step`.
"""

from __future__ import annotations

import logging
import math
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from quadcosim.cosim.errors import CosimError
from quadcosim.cosim.master.blocks import PH_ADVANCE, R_STATUS, R_WATCH, BlockRunner
from quadcosim.cosim.master.interrupts import install_stop_handler

if TYPE_CHECKING:
    from quadcosim.cosim.master.core import Master

log = logging.getLogger(__name__)


@dataclass
class RunOutcome:
    """How :meth:`Master.run` ended.

    Attributes
    ----------
    status : str
        ``"completed"``, ``"stopped"`` (a monitor stopped it), ``"terminated"`` (a unit
        ended the simulation: fmi2DoStep returned Discard with fmi2Terminated true; the last
        row is at the time it reached), ``"interrupted"`` or ``"failed"``.
    end_time : float
        Last communication point reached (s).
    steps : int
        Communication steps taken.
    wall_time : float
        Wall-clock time of the stepping loop (s).
    events : list of dict
        Monitor events (``{"time", "kind", "message"}``).
    error : Exception or None
        The failure, for ``"failed"``.
    """

    status: str
    end_time: float
    steps: int
    wall_time: float
    events: list[dict[str, Any]] = field(default_factory=list)
    error: BaseException | None = None


class ReadingRecorder:
    """A recorder that first reads the variables recorded on request."""

    def __init__(self, recorder, read: Callable[[], None]) -> None:
        self._recorder, self._read = recorder, read

    def record(self, t: float) -> None:
        self._read()
        self._recorder.record(t)


class RunLoop:
    """One :meth:`Master.run` (its arguments: see there)."""

    def __init__(self, master: Master, recorder: Any, monitors: Sequence,
                 progress: Callable[[float], None] | None, progress_every: int) -> None:
        if recorder is not None and master.record_ports:
            recorder = ReadingRecorder(recorder, master.read_records)
        self.m, self.recorder, self.monitors = master, recorder, list(monitors)
        self.progress, self.progress_every = progress, progress_every
        self.interval = master.system.output_interval
        self.events: list[dict[str, Any]] = []
        self.status, self.stop = "completed", False
        self.rec_time = 0.0
        self._reported = -1  # the communication point of the last progress report

    def run(self) -> RunOutcome:
        """Step to the stop time; never raises for a failed run (``outcome.error``)."""
        m, recorder = self.m, self.recorder
        error = None
        restore = install_stop_handler(m._on_stop_signal)
        t_start = _time.perf_counter()
        runner = None
        try:
            if recorder is not None:
                recorder.record(m.time)
            for mon in self.monitors:  # at t0 a monitor's event is noted, never a stop
                ev = mon.check(m.time)
                if ev:
                    self.events.append(ev)
            runner = BlockRunner.for_run(m, recorder, self.monitors)
            step, n_steps = m.step, m.n_steps
            while m.n < n_steps and not self.stop and m.state == "ready":
                if m._stop_requested:
                    self.status = "interrupted"
                    log.warning("%s at t = %.9g s: stopping", m._stop_requested, m.time)
                    break
                if runner is not None:
                    end = self.block_end()
                    if end > m.n:
                        self.run_block(runner, end)
                        continue
                self.after_step(step())
            if self.status == "completed":
                m.state = "finished"
        except KeyboardInterrupt:
            self.status = "interrupted"
        except CosimError as exc:
            self.status, error = "failed", exc
        finally:
            m.loop_time = _time.perf_counter() - t_start
            m.record_time = self.rec_time + (runner.flush_time if runner else 0.0)
            if m._engine is not None:
                m._engine.flush_stats()
            restore()
        if self.status != "failed" and m.state in ("ready", "terminated"):
            m.state = "finished"
        return RunOutcome(status=self.status, end_time=m.time, steps=m.n,
                          wall_time=m.loop_time, events=self.events, error=error)

    # ------------------------------------------------------------------ one step's end
    def after_step(self, t: float) -> None:
        """The row, monitors and progress after the step that reached ``t``."""
        m, recorder = self.m, self.recorder
        if m.state == "terminated":
            self.status, self.stop = "terminated", True
            if recorder is not None:
                recorder.record(t)
            return
        if recorder is not None and (m.n % self.interval == 0 or (
                m.n == m.n_steps and m.last_h != m.h)):
            r0 = _time.perf_counter()
            recorder.record(t)
            self.rec_time += _time.perf_counter() - r0
        self.look(t)
        self.report(t)

    def look(self, t: float) -> None:
        """Ask every monitor; a returned event with ``"stop"`` ends the run (with a row at
        ``t`` when none is due there)."""
        for mon in self.monitors:
            ev = mon.check(t)
            if ev:
                self.events.append(ev)
                if ev.get("stop"):
                    self.status, self.stop = "stopped", True
                    if self.recorder is not None and self.m.n % self.interval:
                        self.recorder.record(t)

    def report(self, t: float) -> None:
        """Progress, every ``progress_every`` communication points (once each)."""
        n = self.m.n
        if self.progress is not None and n % self.progress_every == 0 and n != self._reported:
            self._reported = n
            self.progress(t)

    # ------------------------------------------------------------------ blocks in C
    def block_end(self) -> int:
        """The communication point a block of steps in C may run to: no further than the
        last full step, the next progress report, and the point before the step that applies
        the next input event (:meth:`Master._apply_events` applies an event at the first
        point within 1e-9 h of its time or after it)."""
        m = self.m
        end = m.n_full
        if self.progress is not None:
            end = min(end, (m.n // self.progress_every + 1) * self.progress_every)
        if m._next_event < len(m.events):
            te, tol = m.events[m._next_event].time, 1e-9 * m.h
            j = max(m.n + 1, math.floor((te - tol - m.t0) / m.h))
            while j > m.n + 1 and m.grid_time(j - 1) + tol >= te:
                j -= 1
            while j <= m.n_full and m.grid_time(j) + tol < te:
                j += 1
            end = min(end, j - 1)
        return end

    def run_block(self, runner: BlockRunner, end: int) -> None:
        """Steps in C to ``end``, and Python's part where the C loop returned early."""
        m = self.m
        reason = runner.run_to(end)
        b = runner.block
        t = m.time
        if reason == R_STATUS:  # Python takes the step over from the operation that failed
            try:
                if b.phase == PH_ADVANCE:
                    m._engine.resume("advance", b.k, b.status, t, m.h)
                    t = m._advanced()
                else:
                    m._engine.resume("exchange", b.k, b.status, 0.0, 0.0)
            except Exception:
                m.state = "failed"
                raise
            self.after_step(t)
            runner.watch()
        elif reason == R_WATCH:  # the step is done, row included: the monitors decide
            self.look(t)
            self.report(t)
            runner.watch()
        else:  # R_END, R_STOP
            self.report(t)
