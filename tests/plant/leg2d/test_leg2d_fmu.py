"""The planar-leg plant FMU (pythonfmu, run by FMPy through the master): validity, the 2D
contract and how the master tells it from the quadruped's, equivalence with the core, errors."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from quadcosim.cosim.config.system import system_from_dict
from quadcosim.cosim.errors import ContractError, CosimError
from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu
from quadcosim.cosim.fmi.contract_check import CONTRACTS, check_contract, roles_met
from quadcosim.cosim.master.core import Master
from quadcosim.params import contract_leg2d
from quadcosim.plant.leg2d.model import Leg2DPlant
from quadcosim.plant.leg2d.params import load_leg2d

H = 1e-3


@pytest.fixture(scope="module")
def leg2d_fmu() -> Path:
    return build_fmu(FMU_SPECS["leg2d"])


def test_fmu_is_valid_without_feedthrough_and_exposes_the_parameter_file(leg2d_fmu):
    assert validate_fmu(str(leg2d_fmu)) == []
    md = read_model_description(leg2d_fmu)
    assert md.coSimulation.modelIdentifier == "Leg2DPlant"
    assert all(u.dependencies == [] for u in md.outputs)
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["body.pitch_joint"].type == "Boolean"
    assert by_name["body.pitch_joint"].causality == "parameter"
    assert float(by_name["contact.k_z"].start) == 5.0e4
    assert float(by_name["initial.q[2]"].start) == load_leg2d().initial.q[1]


def test_the_2d_contract_names_are_spec_4_names_with_shorter_vectors():
    """Why the master's role checks (contract inputs driven) hold for 2D units unchanged."""
    for role, contract in (("plant", contract_leg2d.PLANT_CONTRACT),
                           ("controller", contract_leg2d.CONTROLLER_CONTRACT)):
        assert set(contract) < set(CONTRACTS[role])


def test_it_meets_the_2d_plant_contract_and_only_that(leg2d_fmu, plant_fmu):
    md = read_model_description(leg2d_fmu)
    report = check_contract(md, "plant")
    assert report.ok and report.contract == "leg2d"
    assert roles_met(md) == ["plant"]
    quad = check_contract(read_model_description(plant_fmu), "plant")
    assert quad.ok and quad.contract == "quadruped"  # the quadruped: unchanged


def test_a_2d_unit_missing_a_variable_is_told_what_the_2d_contract_lacks(leg2d_fmu):
    md = copy.deepcopy(read_model_description(leg2d_fmu))
    md.modelVariables = [v for v in md.modelVariables if v.name != "contact[1]"]
    report = check_contract(md, "plant")
    assert not report.ok and report.contract == "leg2d"
    msg = report.message("plant", "Leg2DPlant.fmu")
    assert "does not meet the plant contract (leg2d, docs/contract.md)" in msg
    assert "missing: contact[1] (Boolean output)" in msg and "q[6]" not in msg


def test_fmu_reproduces_the_core_bit_for_bit(leg2d_fmu):
    z0 = 0.5
    cfg = system_from_dict({"stop_time": 0.2, "step": H,
                            "units": {"leg": {"fmu": str(leg2d_fmu),
                                              "start": {"initial.q[2]": z0}}}})
    with Master(cfg) as m:
        m.check()
        m.initialize()
        port = m.out_ports["leg"]["Real"]
        rows = []
        while m.n < m.n_steps:
            m.step()
            rows.append(port.values[:contract_leg2d.N_Q].copy())
    core = Leg2DPlant(load_leg2d())
    q = np.array(core.params.initial.q)
    q[contract_leg2d.Z] = z0
    core.reset(q)
    expected = []
    for _ in rows:  # unconnected torque inputs stay at their start value 0
        core.step(H)
        expected.append(core.q)
    np.testing.assert_array_equal(np.array(rows), np.array(expected))
    # the foot, 9 cm up, landed after 0.135 s, and the passive (torque-free) knee folded
    assert np.array(rows)[-1, contract_leg2d.Z] < z0 - 0.15


def test_master_requires_the_2d_contract_inputs_to_be_driven(leg2d_fmu):
    cfg = system_from_dict({"stop_time": 0.1, "step": H,
                            "units": {"plant": {"fmu": str(leg2d_fmu), "role": "plant"}}})
    with Master(cfg) as m, pytest.raises(ContractError, match=r"contract input\(s\) T\[1..2\]"):
        m.check()


def test_a_bad_parameter_fails_initialization_naming_it(leg2d_fmu):
    cfg = system_from_dict({"stop_time": 0.1, "step": H,
                            "units": {"leg": {"fmu": str(leg2d_fmu),
                                              "start": {"body.mass": -1.0}}}})
    with Master(cfg) as m, pytest.raises(CosimError, match=r"body\.mass"):
        m.check()
        m.initialize()


def test_fmu_state_rollback_continues_bit_for_bit(leg2d_fmu):
    md = read_model_description(leg2d_fmu)
    assert md.coSimulation.canGetAndSetFMUstate
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(leg2d_fmu),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="leg")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["initial.q[2]"]], [0.43])
    fmu.exitInitializationMode()
    q_vrs = [vr[n] for n in contract_leg2d.Q_NAMES + contract_leg2d.DQ_NAMES]
    t_vrs = [vr[n] for n in contract_leg2d.T_NAMES]

    def run(n0: int, n: int) -> np.ndarray:
        out = []
        for k in range(n0, n0 + n):
            q = fmu.getReal(q_vrs)
            fmu.setReal(t_vrs, [200.0 * (-0.45 - q[3]) - 3.0 * q[8],
                                200.0 * (0.9 - q[4]) - 3.0 * q[9]])  # hold the stand
            fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
            out.append(fmu.getReal(q_vrs))
        return np.array(out)

    try:
        run(0, 50)
        state = fmu.getFMUState()
        a = run(50, 100)  # through the touchdown (the foot starts 2 cm up)
        fmu.setFMUState(state)
        b = run(50, 100)
        fmu.freeFMUState(state)
    finally:
        fmu.terminate()
        fmu.freeInstance()
    np.testing.assert_array_equal(a, b)
    assert a[:, contract_leg2d.Z].min() < 0.41  # it landed
