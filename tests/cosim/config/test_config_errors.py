"""Bad input files through the CLI: each gives exactly one line on stderr and exit status 1,
and nothing is written (the checks run before the run folder is made).

tests/cosim/cli/test_commands.py already checks an unknown scenario, a missing FMU folder and a bad
``--set``; these are the remaining files a user can get wrong.
"""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile

import pytest
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.scenario import Scenario
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.export.builder import ROOT

FMI1_XML = ('<?xml version="1.0"?><fmiModelDescription fmiVersion="1.0" modelName="Old" '
            'modelIdentifier="Old" guid="{1}" numberOfContinuousStates="0" '
            'numberOfEventIndicators="0"><ModelVariables/></fmiModelDescription>')
ME_XML = ('<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="Me" '
          'guid="{2}" numberOfEventIndicators="0"><ModelExchange modelIdentifier="Me"/>'
          '<ModelVariables><ScalarVariable name="x" valueReference="0" causality="output" '
          'variability="continuous"><Real/></ScalarVariable></ModelVariables><ModelStructure>'
          '<Outputs><Unknown index="1"/></Outputs></ModelStructure></fmiModelDescription>')


def quadcosim(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadcosim", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, env=dict(os.environ))


def one_line_error(p: subprocess.CompletedProcess) -> str:
    assert p.returncode == 1, (p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    return lines[0]


@pytest.fixture
def bad(tmp_path):
    (tmp_path / "corrupt.fmu").write_bytes(b"PK\x03\x04 this is not a zip archive")
    for name, xml in (("fmi1.fmu", FMI1_XML), ("me.fmu", ME_XML)):
        with zipfile.ZipFile(tmp_path / name, "w") as z:
            z.writestr("modelDescription.xml", xml)
    return tmp_path


@pytest.mark.parametrize(("fmu", "expected"), [
    ("nowhere.fmu", "quadcosim run: error: --controller {d}/nowhere.fmu: FMU file not found"),
    ("corrupt.fmu", "quadcosim run: error: unit 'controller': {d}/corrupt.fmu is not a "
                    "readable FMU: File is not a zip file"),
    ("fmi1.fmu", "quadcosim run: error: unit 'controller': {d}/fmi1.fmu is an FMI 1.0 FMU; "
                 "the master runs FMI 2.0 and 3.0 co-simulation FMUs"),
    ("me.fmu", "quadcosim run: error: unit 'controller': {d}/me.fmu has no co-simulation "
               "interface (model exchange only)"),
])
def test_bad_fmu_files(plant_fmu, bad, fmu, expected):
    out = bad / "run"
    p = quadcosim("run", "--system", "stand", "--controller", bad / fmu, "--out", out)
    assert one_line_error(p) == expected.format(d=bad)
    assert not out.exists()


def test_bad_fmu_in_info_and_validate(bad):
    for cmd in ("info", "validate"):
        p = quadcosim(cmd, bad / "fmi1.fmu")
        assert one_line_error(p) == (f"quadcosim {cmd}: error: unit 'fmi1': {bad}/fmi1.fmu is "
                                     "an FMI 1.0 FMU; the master runs FMI 2.0 and 3.0 "
                                     "co-simulation FMUs")


def test_wrong_type_in_a_parameter_file(plant_fmu, tmp_path):
    (tmp_path / "heavy.toml").write_text('[body]\nmass = { value = "heavy", unit = "kg" }\n')
    system = tmp_path / "system.toml"
    system.write_text('step = 1e-3\n[units.plant]\nfmu = "QuadrupedPlant.fmu"\nrole = "plant"\n'
                      'parameters = ["heavy.toml"]\n[units.controller]\nfmu = "StandPD.fmu"\n'
                      'role = "controller"\n')
    p = quadcosim("run", "--system", system, "--out", tmp_path / "run")
    assert one_line_error(p) == (f"quadcosim run: error: unit 'plant': start value (from "
                                 f"parameter file {tmp_path}/heavy.toml) body.mass = 'heavy': "
                                 "expected a number (Real)")
    (tmp_path / "heavy.toml").write_text('[body]\nmass = { value = 10.0 \n')
    p = quadcosim("run", "--system", system, "--out", tmp_path / "run")
    assert one_line_error(p).startswith(f"quadcosim run: error: parameter file {tmp_path}/"
                                        "heavy.toml: not valid TOML: ")
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(("text", "expected"), [
    ('system = "stand"\nstop_time = "ten"\n',
     "{f}: stop_time = 'ten': expected a finite number > 0"),
    ('system = "stand"\n[[events]]\ntime = "soon"\nset = { "controller.vx_des" = 0.1 }\n',
     "{f}: events[0]: time = 'soon': expected a finite number >= 0"),
    ('system = "stand"\n[[events]]\nset = { "controller.vx_des" = 0.1 }\n',
     "{f}: events[0]: missing key(s) time"),
    ('system = "stand"\n[fall]\nmin_height = "low"\n',
     "{f}: fall.min_height = 'low': expected a finite number"),
    ('system = "stand"\n[fall]\naltitude = 0.1\n',
     "{f}: [fall]: unknown key(s) altitude; expected enabled, height, max_tilt, min_height, "
     "stop, tilts, unit"),
    ('system = "stand"\n[fall]\nheight = 0.1\n', "{f}: fall.height = 0.1: expected a string"),
    ('system = "stand"\nstop_time = 0.1\n[set]\n"plant.body.mass" = "heavy"\n',
     "unit 'plant': start value (from scenario {f}: [set]) body.mass = 'heavy': expected a "
     "number (Real)"),
    ('system = "stand"\nduration = 3\n', "{f}: unknown key(s) duration; expected description, "
     "events, extra, fall, metric_options, metrics, name, ramps, set, step, stop_time, system"),
])
def test_wrong_types_in_a_scenario_file(plant_fmu, tmp_path, text, expected):
    f = tmp_path / "scenario.toml"
    f.write_text(text)
    p = quadcosim("run", "--scenario", f, "--out", tmp_path / "run")
    assert one_line_error(p) == "quadcosim run: error: " + expected.format(f=f)
    assert not (tmp_path / "run").exists()


def test_unknown_scenario_and_system_names():
    p = quadcosim("run", "--scenario", "trot-on-the-moon")
    line = one_line_error(p)
    assert line.startswith("quadcosim run: error: scenario 'trot-on-the-moon': no such file, "
                           "and no scenario of that name in ")
    assert line.endswith(")") and "(known: " in line
    p = quadcosim("run", "--system", "quintuped")
    assert one_line_error(p).startswith("quadcosim run: error: system 'quintuped': no such "
                                        "file, and no system of that name in ")


def test_scenario_fall_settings_are_checked_as_in_a_system_file(tmp_path):
    """A scenario's [fall] goes through the checks of a system file's [fall], also when code
    changed it after loading; a refused setting leaves the system as it was."""
    system = load_system("stand")
    Scenario("s", fall={"min_height": 1, "stop": False}).apply(system)
    assert (system.fall.min_height, system.fall.stop) == (1.0, False)
    assert isinstance(system.fall.min_height, float)
    for fall, message in (
            ({"max_tilt": float("nan")}, r"scenario s: fall\.max_tilt = nan: expected a finite "
                                         r"number"),
            ({"stop": 1}, r"scenario s: fall\.stop = 1: expected true or false"),
            ({"unit": 3}, r"scenario s: fall\.unit = 3: expected a string"),
            ({"max_tilt": 0.5, "tilt": 1.0}, r"scenario s: \[fall\]: unknown key\(s\) tilt")):
        with pytest.raises(ConfigError, match=message):
            Scenario("s", fall=fall).apply(system)
        assert (system.fall.min_height, system.fall.max_tilt) == (1.0, 1.2)
    bad = tmp_path / "system.toml"
    bad.write_text(load_system("stand").to_toml().replace("max_tilt = 1.2", "max_tilt = true"))
    with pytest.raises(ConfigError, match=r"system\.toml: fall\.max_tilt = True: expected a "
                                          r"finite number"):
        load_system(bad)
