"""The disturbance scenarios with the kick moved across one stride, through the FMUs.

The scenarios kick at t = 5 s, which is one phase of the gait; whether a target is met depends on
it (a kick just before a touchdown cannot be answered by that stance's foot placement, a kick at
the bottom of a stance pushes a foot into the ground). This sweeps eight phases a stride apart
by an eighth and checks that the robot never falls and meets the targets in most of them.
The unshifted runs (``tests/scenarios/test_disturbances.py``) assert the numbers at 5 s.
"""

from __future__ import annotations

import copy
import json

import pytest
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.scenario import InputEvent, load_scenario
from quadcosim.cosim.run.runner import RunRequest, run
from scenario_runs import ARTIFACTS, TROT_STRIDE_PERIOD, ensure_fmus

PHASES = 8
#: scenario -> least number of the PHASES kicks after which the target is met; measured 8 of 8
#: for each, but a kick at the bottom of a stance can leave roll and pitch one stride later
#: (on a finer grid of 16 phases 15 and 14 of 16 met, none fell)
MIN_MET = {"roll-0.1": 7, "pitch-0.1": 7, "vx-0.1": 8, "vy-0.1": 8}


def shifted(name: str, offset: float):
    """Scenario ``name`` with its events and disturbance time moved by ``offset`` (s)."""
    sc = copy.deepcopy(load_scenario(name))
    sc.events = [InputEvent(e.time + offset, e.unit, e.variable, e.value) for e in sc.events]
    sc.metric_options["disturbance_time"] = 5.0 + offset
    sc.stop_time = sc.stop_time + offset
    sc.name = f"{name}+{offset:.3f}s"
    return sc


#: the scenario swept in the default suite; the others with QUADCOSIM_LONG_TESTS=1
SHORT = "roll-0.1"


@pytest.mark.slow
@pytest.mark.parametrize("name", [n if n == SHORT else pytest.param(n, marks=pytest.mark.long)
                                  for n in sorted(MIN_MET)])
def test_kick_at_every_phase_of_the_stride(name):
    ensure_fmus()
    results = []
    for k in range(PHASES):
        offset = round(TROT_STRIDE_PERIOD * k / PHASES, 3)
        res = run(RunRequest(system=load_system("trot"), scenario=shifted(name, offset),
                             out_dir=ARTIFACTS / "phases" / f"{name}-{k}", plots=False))
        s = res.summary
        entry = s["metrics"]["targets"]["targets"][-1]
        results.append({"kick_time": 5.0 + offset, "fell": s["fell"], "met": entry["met"],
                        "recovery": entry["value"]})
    (ARTIFACTS / "phases" / f"{name}.json").write_text(json.dumps(results, indent=1))
    assert not any(r["fell"] for r in results), results
    assert sum(r["met"] for r in results) >= MIN_MET[name], results
    assert all(r["recovery"] is not None and r["recovery"] < 2.5 for r in results), results
