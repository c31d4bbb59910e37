"""A signal during initialization (tests/cosim/cli/test_commands.py covers signals while stepping).

Initialization can take seconds (FMU instantiation, starting Python in the plant); a Ctrl-C or
SIGTERM then must end the run as *interrupted* with a summary that says so, not as an FMU that
returned Fatal (a KeyboardInterrupt raised inside an FMU's Python code) nor as a killed process
whose summary still says "running".
"""

from __future__ import annotations

import json
import signal

import pytest
from quadcosim.cosim.config.system import system_from_dict
from quadcosim.cosim.master.core import Master
from quadcosim.cosim.run.runner import RunRequest, run


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_during_initialization(plant_fmu, test_fmus, tmp_path, monkeypatch, sig):
    initialize = Master.initialize
    calls = []

    def initialize_with_signal(self):
        signal.raise_signal(sig)  # delivered while the units are being set up
        initialize(self)
        calls.append(self.state)

    monkeypatch.setattr(Master, "initialize", initialize_with_signal)
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    cfg = system_from_dict({"stop_time": 1.0, "step": 1e-3, "units": {
        "plant": {"fmu": str(plant_fmu), "role": "plant"},
        "controller": {"fmu": str(test_fmus["stand_pd"]), "role": "controller"}}})
    result = run(RunRequest(cfg, out_dir=tmp_path, plots=False))
    assert calls == ["ready"]  # initialization itself was not cut short
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted" == result.status
    assert summary["message"] == "interrupted at t = 0 s" and summary["steps"] == 0
    assert "error" not in summary and not (tmp_path / "results.csv").exists()
    # the handlers are restored: the next signal is the caller's again (whatever the caller
    # had: a shell that starts a job in the background makes SIGINT ignored)
    assert {s: signal.getsignal(s) for s in before} == before
