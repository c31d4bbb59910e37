"""The C laws' parameter tables against the Python schemas, and the parameter checks of init."""

from __future__ import annotations

import ctypes
import dataclasses
import itertools
import math

import pytest
from claw_cases import LAWS, schema_parameters
from quadcosim.controller.c import binding
from quadcosim.params import ParameterError


@pytest.fixture(params=sorted(LAWS))
def case(request):
    return LAWS[request.param]


def test_library_layout_and_version_are_checked():
    lib = binding.library()
    assert lib.lib.qc_api_version() == binding.API_VERSION == 1
    assert len(binding.declared_layout()) == 32


def test_table_names_order_and_kinds_are_the_schema_fmu_parameters(case):
    law = binding.library().law(case.c_class.SYMBOL)
    want = schema_parameters(case.load())
    got = [(e.name, binding.KIND_NAMES[e.kind], e.choices) for e in law.params]
    assert got == want


def test_table_covers_the_params_struct(case):
    """Every byte of the C params struct belongs to exactly one entry (no field forgotten)."""
    law = binding.library().law(case.c_class.SYMBOL)
    spans = sorted((e.offset, e.offset + e.size) for e in law.params)
    assert spans[0][0] == 0
    for (_, end), (start, _) in itertools.pairwise(spans):
        assert start == end
    assert law.params_size - spans[-1][1] in (0, 4)  # at most the int32 padding at the end


def test_law_names_commands_and_diagnostics(case):
    law = binding.library().law(case.c_class.SYMBOL)
    assert law.command_names == case.command_names
    assert tuple(d[0] for d in law.diag) == case.diag_names
    assert law.n_command == len(case.command_names)


def test_values_roundtrip_through_the_table(case):
    p = case.load()
    law = binding.library().law(case.c_class.SYMBOL)
    values = binding.fmi_values(p)
    assert law.unpack(law.pack(values)) == values
    assert case.c_class(p).sample_period == p.control.sample_period


def _init_error(case, overrides: dict) -> str:
    """The message of the C init for the default parameters with ``overrides`` (FMI names),
    bypassing the Python schema's own checks."""
    law = binding.library().law(case.c_class.SYMBOL)
    values = {**binding.fmi_values(case.load()), **overrides}
    block = law.pack(values)
    state = ctypes.create_string_buffer(law.state_size)
    err = ctypes.create_string_buffer(binding.ERR_LEN)
    rc = law.init_fn(ctypes.addressof(state), ctypes.addressof(block), err, binding.ERR_LEN)
    return err.value.decode() if rc else ""


def test_default_parameters_pass_init(case):
    assert _init_error(case, {}) == ""


@pytest.mark.parametrize("name,value,expected", [
    ("control.sample_period", 0.0, "control.sample_period = 0.0: expected a finite number > 0 "
     "(s)"),
    ("control.sample_period", -1e-3, "control.sample_period = -0.001: expected a finite number"),
    ("control.sample_period", math.nan, "control.sample_period = nan: expected a finite number"),
    ("gains.kp[2]", -1.0, "gains.kp[2] = -1.0: expected a finite number >= 0 (N m/rad)"),
    ("gains.kd[3]", math.inf, "gains.kd[3] = inf: expected a finite number >= 0"),
    ("pose.joints[12]", math.nan, "pose.joints[12] = nan: expected a finite number (rad)"),
    ("gains.torque_limit", 0.0, "gains.torque_limit = 0.0: expected a finite number > 0 (N m)"),
])
def test_standpd_init_refuses_what_the_schema_refuses(name, value, expected):
    assert expected in _init_error(LAWS["standpd"], {name: value})


def test_class_raises_parameter_error_naming_the_parameter():
    p = LAWS["standpd"].load()
    bad = dataclasses.replace(p, gains=dataclasses.replace(p.gains, kp=(100.0, -1.0, 100.0)))
    with pytest.raises(ParameterError, match=r"^gains\.kp\[2\] = -1\.0: expected"):
        binding.StandPD(bad)


def test_missing_library_says_how_to_build_it(monkeypatch):
    monkeypatch.setattr(binding.importlib.machinery, "EXTENSION_SUFFIXES", [".nothing.so"])
    with pytest.raises(FileNotFoundError, match=r"run `pip install -e \.`"):
        binding.library_path()


def test_version_and_layout_mismatch_name_both(monkeypatch):
    path = binding.library_path()
    monkeypatch.setattr(binding, "API_VERSION", 2)
    with pytest.raises(binding.LibraryMismatchError,
                       match=r"built for QC_LAW_API_VERSION 1, this binding .* is written for 2"):
        binding.Library(path)
    monkeypatch.setattr(binding, "API_VERSION", 1)
    monkeypatch.setattr(binding, "declared_layout", lambda: [0] * 32)
    with pytest.raises(binding.LibraryMismatchError, match=r"struct layout .* in the library "
                       r"and \[0, 0"):
        binding.Library(path)


#: (FMI name, kind, unit, description) of the diagnostic outputs of the Python FMUs the C laws
#: replaced (their DIAGNOSTICS, controller/raibert/raibert_fmu.py and
#: controller/hopper/hopper_fmu.py at commit 7c46d49)
PYTHON_FMU_DIAGNOSTICS: dict[str, list[tuple[str, str, str, str]]] = {
    "standpd": [],
    "raibert": [
        ("phase", "Integer", "", "state machine phase: 0 stanceFLRR, 1 flightFLRR, 2 stanceFRRL, "
         "3 flightFRRL (Fig. 3.7)"),
        ("stance_time", "Real", "s", "stance duration estimate T_st"),
        *((f"F_virtual[{i}]", "Real", "N", "virtual-leg force (eqs. 3.12-3.13), world frame")
          for i in (1, 2, 3)),
    ],
    "hopper": [
        ("phase", "Integer", "", "hopper phase: 0 flight, 1 compression, 2 thrust"),
        ("stance_time", "Real", "s", "stance duration estimate T_st"),
        ("apex", "Real", "m", "body CoG apex height of the last flight (0 before the first)"),
        ("thrust", "Real", "N", "axial thrust of the current stance"),
    ],
}


def test_diagnostics_are_the_python_fmus_and_commands_the_contracts(case):
    from quadcosim.cosim.export.c_unit import LAWS, contract_of

    law = binding.library().law(case.c_class.SYMBOL)
    got = [(name, binding.KIND_NAMES[kind], unit, description)
           for name, kind, unit, description in law.diag]
    assert got == PYTHON_FMU_DIAGNOSTICS[case.name]
    info = {"n_q": law.n_q, "n_contact": law.n_contact, "n_torque": law.n_torque}
    contract = contract_of(LAWS[law.name], info)
    assert list(law.command_names) == [d.name for d in contract.commands]
