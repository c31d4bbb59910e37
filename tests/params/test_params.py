"""The parameter loader: mech.toml loads; every rejection names file, key, value, expectation."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from quadcosim.cosim.config.system import read_parameter_file
from quadcosim.params import ParameterError
from quadcosim.plant.quadruped.params import DEFAULT_MECH_FILE, MechParams, load_mech, validate_mech

from quadcosim import params

TEXT = DEFAULT_MECH_FILE.read_text()


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "mech.toml"
    p.write_text(text)
    return p


def test_mech_loads_with_thesis_values():
    m = load_mech()
    assert m.body.mass == 10.0
    assert m.thigh.mass == 1.78 and m.shank.mass == 0.548 and m.hip.mass == 0.5
    assert m.total_mass == pytest.approx(21.312, abs=1e-12)
    assert m.hip_offsets[1] == (0.25, -0.15, 0.0)
    # the chosen body inertia is physical: each principal moment <= sum of the other two
    a, b, c = m.body.inertia
    assert c <= a + b and a <= b + c and b <= a + c


def test_every_leaf_has_unit_and_doc():
    docs = params.docs(DEFAULT_MECH_FILE)
    flat = params.flatten(load_mech())
    assert set(docs) == set(flat)
    assert all(len(d) > 5 for d in docs.values())


@pytest.mark.parametrize(
    ("old", "new", "pattern"),
    [
        ('mass = { value = 10.0, unit = "kg"', 'mass = { value = -10.0, unit = "kg"',
         r"body\.mass = -10\.0: expected a finite number > 0 \(kg\)"),
        ('mass = { value = 10.0, unit = "kg"', 'mass = { value = "heavy", unit = "kg"',
         r"body\.mass = 'heavy': expected a finite number > 0 \(kg\)"),
        ('mass = { value = 10.0, unit = "kg"', 'mass = { value = 10.0, unit = "g"',
         r"body\.mass: unit 'g', expected 'kg'"),
        ("[0.128, 0.171, 0.282]", "[0.128, 0.171, 0.9]",
         r"body\.inertia = \[0\.128, 0\.171, 0\.9\]: entry 2 \(0\.9\) exceeds the sum"),
        ("[0.128, 0.171, 0.282]", "[0.128, 0.171]",
         r"body\.inertia = \[0\.128, 0\.171\]: expected a list of 3 numbers"),
        ('[body]\n', '[body]\ncolour = { value = 1.0, unit = "-", doc = "x" }\n',
         r"unknown key\(s\) 'colour' in \[body\]"),
        ('[joint]\n', '[joints]\n', r"unknown key\(s\) 'joints' in \[top level\]"),
        ('value = 0.05, unit = "m", doc = "HAA axis to HFE',
         'value = 0.0, unit = "m", doc = "HAA axis to HFE',
         r"hip\.length = 0\.0: expected a finite number > 0 \(m\)"),
        ('value = 0.1, unit = "m", doc = "KFE axis to shank CoG',
         'value = 0.3, unit = "m", doc = "KFE axis to shank CoG',
         r"shank\.com = 0\.3: the CoG must lie on the link"),
        ('method = { value = "RK4"', 'method = { value = "Euler"',
         r"integrator\.method = 'Euler': expected one of \('RK4',\)"),
    ],
)
def test_rejections_name_file_key_value(tmp_path, old, new, pattern):
    assert old in TEXT, old
    path = write(tmp_path, TEXT.replace(old, new, 1))
    with pytest.raises(ParameterError) as err:
        load_mech(path)
    msg = str(err.value)
    assert str(path) in msg
    assert re.search(pattern, msg), msg


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ParameterError, match=r"parameter file .*nope\.toml not found"):
        load_mech(tmp_path / "nope.toml")
    with pytest.raises(ParameterError, match=r"parameter file .*mech\.toml: not valid TOML"):
        load_mech(write(tmp_path, "[body\nmass = 1"))


def test_missing_key(tmp_path):
    text = "\n".join(line for line in TEXT.splitlines() if not line.startswith("width ="))
    with pytest.raises(ParameterError, match=r"missing key\(s\) width in \[body\]"):
        load_mech(write(tmp_path, text))


def test_overrides_checked():
    m = load_mech()
    m2 = params.replace(m, {"body.mass": 12.0, "initial.q[3]": 0.5}, source="--set")
    assert m2.body.mass == 12.0 and m2.initial.q[2] == 0.5 and m.body.mass == 10.0
    assert m2.total_mass == pytest.approx(23.312)
    with pytest.raises(ParameterError, match=r"--set: unknown parameter 'body.colour'"):
        params.replace(m, {"body.colour": 1.0}, source="--set")
    msg = r"--set: body.inertia = \[0.128, 0.171, 5.0\]: entry 2 \(5.0\) exceeds"
    with pytest.raises(ParameterError, match=msg):
        params.replace(m, {"body.inertia[3]": 5.0}, source="--set")
    with pytest.raises(ParameterError, match=r"contact.k_z = -1.0: expected a finite number >= 0"):
        params.replace(m, {"contact.k_z": -1.0})
    bad = params.replace(m, {"thigh.inertia": [1e-3, 1e-5, 1e-5]})
    with pytest.raises(ParameterError, match=r"FMU p: thigh.inertia = .*triangle inequality"):
        validate_mech(bad, "FMU p")


def test_schema_class_is_frozen():
    m = load_mech()
    with pytest.raises(AttributeError):
        m.body.mass = 3.0  # type: ignore[misc]
    assert isinstance(m, MechParams)


def test_vector_entries_are_named_1_based_as_fmu_variables():
    """The names a parameter file gives the FMU's variables (``initial.q[1]``..., what
    ``--set plant.initial.q[3]`` sets) are the names :func:`params.replace` takes."""
    m = load_mech()
    names = read_parameter_file(DEFAULT_MECH_FILE)
    assert "initial.q[1]" in names and "initial.q[0]" not in names
    for name, value in names.items():
        assert params.replace(m, {name: value}) == m, name
    q = params.replace(m, {"initial.q[1]": 0.25, "initial.q[18]": -0.5}).initial.q
    assert (q[0], q[17]) == (0.25, -0.5) and q[1:17] == m.initial.q[1:17]


@pytest.mark.parametrize(("key", "pattern"), [
    ("initial.q[0]", r"'initial.q\[0\]': index out of range 1\.\.18"),
    ("initial.q[19]", r"'initial.q\[19\]': index out of range 1\.\.18"),
    ("initial.q[-1]", r"'initial.q\[-1\]': expected NAME\[i\] with i = 1, 2"),
    ("body.mass[1]", r"'body.mass\[1\]': 'mass' is not a vector"),
])
def test_vector_entry_names_checked(key, pattern):
    with pytest.raises(ParameterError, match="--set: " + pattern):
        params.replace(load_mech(), {key: 0.1}, source="--set")


def test_vector_entry_errors_name_the_fmu_variable():
    with pytest.raises(ParameterError, match=r"--set: body\.inertia\[2\] = -1\.0: expected a "
                                             r"finite number > 0 \(kg m\^2\)"):
        params.replace(load_mech(), {"body.inertia[2]": -1.0}, source="--set")
