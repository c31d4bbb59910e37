"""Controller parameter files: they load, agree with the plant's geometry, and reject bad data."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from quadcosim.controller.params import (
    DEFAULT_RAIBERT_FILE,
    DEFAULT_STANDPD_FILE,
    GAIN_SETS,
    RaibertParams,
    check_sample_period,
    load_raibert,
    load_standpd,
)
from quadcosim.params import ParameterError
from quadcosim.plant.quadruped.params import load_mech

from quadcosim import params

TEXT = DEFAULT_RAIBERT_FILE.read_text()


def write(tmp_path: Path, text: str, name: str = "raibert.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def edit(old: str, new: str, text: str = TEXT) -> str:
    assert text.count(old) == 1, f"{old!r} must occur once"
    return text.replace(old, new)


def test_defaults_load_with_thesis_constants():
    p = load_raibert()
    assert p.virtual_leg.stiffness == 12000.0
    assert (p.guards.knee_liftoff, p.guards.knee_touchdown) == (0.9, 1.0)
    assert p.control.sample_period == 1e-3
    assert p.control.gain_set == "tuned"
    assert p.stance.t_initial == 0.2


def test_gain_sets_are_the_thesis_tables_and_one_argument_selects():
    emp = load_raibert(gain_set="empirical").active_gains
    assert (emp.k_pitch, emp.d_pitch, emp.k_roll, emp.d_roll, emp.k_foot) == (
        20.0, 13.0, 15.0, 7.0, 0.044)
    opt = load_raibert(gain_set="optimized").active_gains
    assert (opt.k_pitch, opt.d_pitch, opt.k_roll, opt.d_roll) == (20.0, 3.0, 8.0, 2.0)
    assert emp.k_foot_int == opt.k_foot_int == 0.0
    assert load_raibert().active_gains == load_raibert().gains.tuned
    # the same choice as a parameter override
    p = params.replace(load_raibert(), {"control.gain_set": "optimized"})
    assert p.active_gains == opt
    assert GAIN_SETS == ("empirical", "optimized", "tuned")


def test_unknown_gain_set_is_rejected_naming_the_choices():
    with pytest.raises(ParameterError, match=r"control\.gain_set = 'best': expected one of "
                                             r"\('empirical', 'optimized', 'tuned'\)"):
        load_raibert(gain_set="best")


def test_robot_copy_agrees_with_mech_toml():
    r, m = load_raibert().robot, load_mech()
    assert r.body_mass == m.body.mass
    assert (r.body_length, r.body_width) == (m.body.length, m.body.width)
    for name in ("hip", "thigh", "shank"):
        link = getattr(m, name)
        assert getattr(r, f"{name}_mass") == link.mass, name
        assert getattr(r, f"{name}_length") == link.length, name
        assert getattr(r, f"{name}_com") == link.com, name
    assert r.gravity == m.environment.gravity
    assert r.hip_offsets == m.hip_offsets
    assert r.leg_mass == pytest.approx(m.leg_mass, abs=1e-12)
    assert r.total_mass == pytest.approx(21.312, abs=1e-12)


def test_every_leaf_has_a_doc():
    for path, loader in ((DEFAULT_RAIBERT_FILE, load_raibert), (DEFAULT_STANDPD_FILE,
                                                                 load_standpd)):
        docs = params.docs(path)
        assert set(docs) == set(params.flatten(loader()))
        assert all(len(d) > 5 for d in docs.values()), path


@pytest.mark.parametrize(
    ("old", "new", "pattern"),
    [
        ('[virtual_leg]\n', '[virtual_leg]\ndamping = { value = 1.0, unit = "N s/m", doc = "x" }\n',
         r"unknown key\(s\) 'damping' in \[virtual_leg\]; expected keys: stiffness"),
        ('[yaw]\n', '[yaw_control]\n', r"unknown key\(s\) 'yaw_control' in \[top level\]"),
        ('stiffness = { value = 12000.0,', 'stiffness = { value = -12000.0,',
         r"virtual_leg\.stiffness = -12000\.0: expected a finite number > 0 \(N/m\)"),
        ('stiffness = { value = 12000.0, unit = "N/m"', 'stiffness = { value = 12.0, unit = "kN/m"',
         r"virtual_leg\.stiffness: unit 'kN/m', expected 'N/m'"),
        ('filter = { value = 0.5,', 'filter = { value = 1.5,',
         r"stance\.filter = 1\.5: expected a number in \[0, 1\]"),
        ('enabled = { value = true,', 'enabled = { value = 1,',
         r"yaw\.enabled = 1: expected true or false"),
        ('mode = { value = "extension",', 'mode = { value = "always",',
         r"energy\.mode = 'always': expected one of \('extension', 'stance'\)"),
        ('kp = { value = [80.0, 80.0, 40.0],', 'kp = { value = [80.0, 80.0],',
         r"swing\.kp = \[80\.0, 80\.0\]: expected a list of 3 numbers"),
        ('knee_liftoff = { value = 0.9,', 'knee_liftoff = { value = 1.1,',
         r"guards\.knee_liftoff = 1\.1 rad: expected < guards\.knee_touchdown = 1\.0 rad"),
        ('t_initial = { value = 0.2,', 't_initial = { value = 0.6,',
         r"stance\.t_initial = 0\.6 s: expected within \[stance\.t_min, stance\.t_max\]"),
        ('c = { value = 1000.0,', 'c = { value = 3000.0,',
         r"energy\.c \* energy\.max_error = 15000 N/m: expected < virtual_leg\.stiffness"),
        ('torque_limit = { value = 15.0,', 'torque_limit = { value = 90.0,',
         r"swing\.torque_limit = 90\.0 N m: expected <= limits\.torque = 60\.0 N m"),
        ('thigh_com = { value = 0.03,', 'thigh_com = { value = 0.3,',
         r"robot\.thigh_com = 0\.3: the CoG must lie on the link"),
        ('k_roll = { value = 15.0, unit = "N/rad", doc = "thesis table 4.1" }\n', '',
         r"missing key\(s\) k_roll in \[gains\.empirical\]"),
    ],
)
def test_bad_files_are_rejected_naming_file_and_key(tmp_path, old, new, pattern):
    path = write(tmp_path, edit(old, new))
    with pytest.raises(ParameterError, match=pattern) as err:
        load_raibert(path)
    assert str(path) in str(err.value)


def test_retract_target_outside_the_workspace_is_rejected():
    """The schema cannot see the workspace; the C law's init refuses the target."""
    from quadcosim.controller.c.binding import RaibertController

    p = params.replace(load_raibert(), {"swing.retract_foot": [0.0, 0.0, -0.6]})
    with pytest.raises(ParameterError, match=r"swing\.retract_foot\[1\.\.3\] = "
                       r"\[0\.0, 0\.0, -0\.6\] m is outside the leg.s workspace"):
        RaibertController(p)


def test_overrides_are_checked_like_the_file():
    with pytest.raises(ParameterError, match=r"unknown parameter 'gains\.tuned\.k_yaw'"):
        params.replace(load_raibert(), {"gains.tuned.k_yaw": 1.0})
    with pytest.raises(ParameterError, match=r"guards\.knee_touchdown = -1\.0"):
        params.replace(load_raibert(), {"guards.knee_touchdown": -1.0})


def test_standpd_loads_and_rejects_unknown_keys(tmp_path):
    s = load_standpd()
    assert s.pose.joints == (0.0, -0.6, 1.2) * 4
    assert s.control.sample_period == 1e-3
    text = DEFAULT_STANDPD_FILE.read_text().replace(
        "[gains]\n", '[gains]\nki = { value = [1.0, 1.0, 1.0], unit = "N m/(rad s)", doc = "x" }\n'
    )
    path = write(tmp_path, text, "standpd.toml")
    with pytest.raises(ParameterError, match=r"standpd\.toml: unknown key\(s\) 'ki' in \[gains\]"):
        load_standpd(path)


def test_sample_period_must_be_an_integer_multiple_of_the_communication_step():
    assert check_sample_period(1e-3, 1e-3) == 1
    assert check_sample_period(5e-3, 1e-3) == 5
    assert check_sample_period(0.003, 0.001) == 3  # 0.003 / 0.001 = 2.9999999999999996
    with pytest.raises(ParameterError, match=r"Ts = 0\.0015 s is not an integer multiple of the "
                                             r"communication step 0\.001 s"):
        check_sample_period(0.0015, 0.001)
    with pytest.raises(ParameterError, match=r"Ts = 0\.0005 s is not an integer multiple"):
        check_sample_period(0.0005, 0.001)
    with pytest.raises(ParameterError, match=r"communication step = 0\.0 s"):
        check_sample_period(0.001, 0.0)


def test_schema_is_frozen():
    p = load_raibert()
    assert dataclasses.is_dataclass(p) and isinstance(p, RaibertParams)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.virtual_leg.stiffness = 1.0  # type: ignore[misc]
