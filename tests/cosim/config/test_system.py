"""System descriptions (cosim.config.system): what a file may say, what it is refused for, and
that the resolved description a run writes reads back to the same configuration."""

from __future__ import annotations

import pytest
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.system import (
    Connection,
    FallConfig,
    find_system,
    flatten_values,
    system_from_dict,
)
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.paths import SYSTEMS_DIR


def two_units(tmp_path, **top):
    for name in ("a.fmu", "b.fmu"):
        (tmp_path / name).write_bytes(b"not read here")
    return {"units": {"plant": {"fmu": str(tmp_path / "a.fmu"), "role": "plant"},
                      "ctrl": {"fmu": str(tmp_path / "b.fmu"), "role": "controller",
                               "start": {"K": [1.0, 2.0], "mode": {"value": 3}}}}, **top}


def test_a_full_description_is_read_with_its_defaults(tmp_path):
    cfg = system_from_dict(two_units(tmp_path, stop_time=2, step=0.002, tolerance=1e-6,
                                     scheme="gauss-seidel", order=["plant", "ctrl"],
                                     connections=[{"from": "plant.q[1]", "to": "ctrl.q[1]"}],
                                     fall={"min_height": 0.2, "stop": False},
                                     output={"interval": 2}))
    assert (cfg.stop_time, cfg.step, cfg.tolerance, cfg.start_time) == (2.0, 0.002, 1e-6, 0.0)
    assert cfg.scheme == "gauss-seidel" and cfg.order == ["plant", "ctrl"]
    assert cfg.connections == [Connection("plant", "q[1]", "ctrl", "q[1]")]
    assert cfg.fall == FallConfig(min_height=0.2, stop=False)
    assert cfg.output_interval == 2 and cfg.auto_connect
    assert cfg.unit_with_role("controller").start == {"K[1]": 1.0, "K[2]": 2.0, "mode": 3}
    assert cfg.unit_with_role("controller").start_sources["K[1]"].endswith("start")


def test_the_written_description_reads_back_the_same(tmp_path):
    cfg = system_from_dict(two_units(tmp_path, stop_time=1.5, tolerance=1e-7,
                                     fall={"max_tilt": 0.9}))
    path = tmp_path / "again.toml"
    path.write_text(cfg.to_toml())
    again = load_system(path)
    assert again.to_dict() == cfg.to_dict()


@pytest.mark.parametrize(("change", "message"), [
    ({"stopp_time": 1}, r"unknown key\(s\) stopp_time"),
    ({"step": 0}, r"step = 0: expected a finite number > 0"),
    ({"tolerance": -1.0}, r"tolerance = -1.0: expected a finite number > 0"),
    ({"fall": {"max_tilt": "big"}}, r"fall.max_tilt = 'big'"),
    ({"fall": {"altitude": 0.1}}, r"\[fall\]: unknown key\(s\) altitude"),
    ({"fall": {"height": 0.1}}, r"fall\.height = 0\.1: expected a string"),
    ({"output": {"interval": 0}}, r"output.interval = 0: expected an integer >= 1"),
    ({"order": ["plant", "nobody"]}, r"order names unknown unit 'nobody'"),
    ({"auto_connect": "yes"}, r"auto_connect = 'yes': expected true or false"),
    ({"connections": [{"from": "plant.q[1]", "to": "nobody.q[1]"}]},
     r"connections\[0\]: unknown unit 'nobody'"),
    ({"connections": [{"from": "q1", "to": "ctrl.q[1]"}]}, r"expected UNIT.VARIABLE"),
])
def test_bad_descriptions_are_refused_naming_the_key(tmp_path, change, message):
    with pytest.raises(ConfigError, match=message):
        system_from_dict(two_units(tmp_path, **change))


def test_unit_tables_are_checked(tmp_path):
    data = two_units(tmp_path)
    data["units"]["ctrl"]["role"] = "plant"
    with pytest.raises(ConfigError, match="more than one unit with role 'plant'"):
        system_from_dict(data)
    data["units"]["ctrl"]["role"] = "boss"
    with pytest.raises(ConfigError, match=r"role = 'boss'"):
        system_from_dict(data)
    with pytest.raises(ConfigError, match="at least one unit"):
        system_from_dict({"units": {}})


def test_start_values_of_a_running_system_and_swapped_fmus(tmp_path):
    cfg = system_from_dict(two_units(tmp_path))
    cfg.set_start("plant.initial.q[4]", 0.1)
    assert cfg.units["plant"].start["initial.q[4]"] == 0.1
    assert cfg.units["plant"].start_sources["initial.q[4]"] == "--set"
    with pytest.raises(ConfigError, match="no unit 'robot'; units: plant, ctrl"):
        cfg.set_start("robot.x", 1)
    with pytest.raises(ConfigError, match="FMU file not found"):
        cfg.replace_fmu("controller", tmp_path / "missing.fmu")
    cfg.replace_fmu("controller", tmp_path / "a.fmu")
    assert cfg.units["ctrl"].fmu == (tmp_path / "a.fmu").resolve()


def test_systems_are_found_by_name_and_values_flattened():
    assert find_system("trot") == SYSTEMS_DIR / "trot.toml"
    with pytest.raises(ConfigError, match=r"no system of that name in .* \(known: .*trot"):
        find_system("walk-on-the-moon")
    assert flatten_values({"a": {"b": [1, 2]}, "c": {"value": True}}, "here") == \
        {"a.b[1]": 1, "a.b[2]": 2, "c": True}
    with pytest.raises(ConfigError, match=r"here: a\[1\] = \[1\]: expected a scalar"):
        flatten_values({"a": [[1]]}, "here")
