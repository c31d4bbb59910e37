"""Long runs keep their memory flat: the resident set size (RSS) of a trotting run, sampled
every simulated second by a monitor inside the run, with results streamed to results.csv.

The default suite trots 60 s and compares the RSS at the end with the RSS after 10 s. The
10 simulated minutes (about 65 s of wall time unloaded, 6.5 min on a busy machine) are a
``long`` test (``QUADCOSIM_LONG_TESTS=1``, as CI runs): it compares the end with the RSS after
the first minute. Both print the figures (``-s``).
"""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.master.core import Master, RunOutcome
from quadcosim.cosim.master.monitors import FallMonitor
from quadcosim.cosim.results.run_folder import CsvRecorder

log = logging.getLogger(__name__)

#: allowed RSS growth after the reference time (the issue: < 10 % after the first minute)
MAX_GROWTH = 0.10


def rss_bytes() -> int:
    """Resident set size of this process (``VmRSS`` in /proc/self/status), bytes."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


class RssSampler:
    """A monitor (``check(t)``) that records (t, RSS) at every whole simulated second."""

    def __init__(self) -> None:
        self.samples: list[tuple[float, int]] = []
        self._next = 0.0

    def check(self, t: float) -> None:
        if t + 1e-9 >= self._next:
            self.samples.append((t, rss_bytes()))
            self._next += 1.0

    def at(self, t: float) -> int:
        """The first sample at or after ``t`` (s)."""
        return next(r for s, r in self.samples if s + 1e-9 >= t)


def trot_rss(tmp_path, stop: float) -> tuple[RunOutcome, RssSampler, int]:
    """Trot for ``stop`` s as ``quadcosim run`` does (results streamed to CSV, fall
    detection on) with the sampler as one more monitor; returns the outcome, the samples and
    the rows written."""
    sampler = RssSampler()
    with Master(load_system("trot"), stop_time=stop) as m:
        m.initialize()
        columns, sources = m.record_layout()
        recorder = CsvRecorder(tmp_path / "results.csv", columns, sources)
        try:
            outcome = m.run(recorder, [FallMonitor.for_master(m, m.system.fall), sampler])
        finally:
            recorder.close()
    return outcome, sampler, recorder.rows


def _report(sampler: RssSampler, ref: float, end: float) -> float:
    a, b = sampler.at(ref), sampler.at(end)
    growth = (b - a) / a
    msg = (f"RSS {a / 2**20:.1f} MiB at t = {ref:g} s, {b / 2**20:.1f} MiB at t = {end:g} s: "
           f"{100 * growth:+.2f} % (first sample {sampler.samples[0][1] / 2**20:.1f} MiB)")
    log.warning("%s", msg)
    print(msg)
    return growth


def test_memory_flat_over_a_minute_of_trotting(plant_fmu, tmp_path):
    outcome, sampler, rows = trot_rss(tmp_path, 60.0)
    assert outcome.status == "completed" and outcome.events == []  # no fall
    assert len(sampler.samples) == 61 and rows == 60_001
    assert _report(sampler, 10.0, 60.0) < MAX_GROWTH


@pytest.mark.slow
@pytest.mark.long
def test_memory_flat_over_ten_minutes_of_trotting(plant_fmu, tmp_path):
    outcome, sampler, rows = trot_rss(tmp_path, 600.0)
    assert outcome.status == "completed" and outcome.events == []  # no fall
    assert len(sampler.samples) == 601 and rows == 600_001
    assert _report(sampler, 60.0, 600.0) < MAX_GROWTH
