"""Every configuration file the project ships loads: systems, scenarios, sweeps (so none can
go stale unnoticed), and the metric registry refuses a name registered twice."""

from __future__ import annotations

import pytest
from quadcosim.cosim.analysis.registry import registrar
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.scenario import load_scenario
from quadcosim.cosim.config.sweep import SWEEPS_DIR
from quadcosim.cosim.config.system import SYSTEMS_DIR
from quadcosim.cosim.paths import SCENARIOS_DIR
from quadcosim.cosim.studies.sweep.spec import load_sweep

SYSTEMS = sorted(SYSTEMS_DIR.glob("*.toml"))
SCENARIOS = sorted(SCENARIOS_DIR.glob("*.toml"))
SWEEPS = sorted(SWEEPS_DIR.glob("*.toml"))


def test_there_are_shipped_files():
    assert len(SYSTEMS) >= 3 and len(SCENARIOS) >= 10 and len(SWEEPS) >= 3


@pytest.mark.parametrize("path", SYSTEMS, ids=lambda p: p.stem)
def test_every_shipped_system_loads(path):
    system = load_system(path)
    assert system.units and all(u.fmu.name.endswith(".fmu") for u in system.units.values())
    assert {u.role for u in system.units.values()} >= {"plant", "controller"}


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_shipped_scenario_loads_with_its_system(path):
    scenario = load_scenario(path)
    system = load_system(scenario.system or "trot")
    scenario.apply(system)  # its start values name units and variables of that system
    assert scenario.stop_time is None or scenario.stop_time > 0


@pytest.mark.parametrize("path", SWEEPS, ids=lambda p: p.stem)
def test_every_shipped_sweep_loads(path):
    spec = load_sweep(path)
    assert spec.name == path.stem or spec.name


def test_a_name_registered_twice_is_refused_naming_both():
    table: dict = {}
    register = registrar(table)

    @register("height")
    def first(run, options):
        return {}

    def second(run, options):
        return {}

    with pytest.raises(ValueError, match=r"'height' is registered twice: by .*first and by "
                                         r".*second"):
        register("height")(second)
    register("height")(first)  # the same function again (a module imported twice): fine
    assert table["height"] is first
