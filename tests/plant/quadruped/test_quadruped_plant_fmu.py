"""The plant FMU built with pythonfmu, run with FMPy: validity, equivalence, isolation, errors."""

from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy import fmi2 as fmpy_fmi2
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.validation import validate_fmu
from fmus import SOURCES
from quadcosim.cosim.export.builder import FMU_SPECS, FmuSpec, build_fmu
from quadcosim.params.contract import CONTACT_NAMES, DQ_NAMES, Q_NAMES, T_NAMES
from quadcosim.plant.quadruped.model import QuadrupedPlant
from quadcosim.plant.quadruped.params import load_mech

from quadcosim import params

MECH = load_mech()


@pytest.fixture(scope="module")
def plant_fmu() -> Path:
    return build_fmu(FMU_SPECS["plant"])


class Slave:
    """A minimal FMPy co-simulation driver for these tests; FMU log messages are collected."""

    def __init__(self, path: Path, name: str, starts: dict[str, object] | None = None):
        self.md = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []

        def logger(env, instance, status, category, message):
            self.messages.append((status, message.decode()))

        self._cb = fmi2CallbackFunctions()
        self._cb.logger = fmi2CallbackLoggerTYPE(logger)
        self._cb.allocateMemory = fmpy_fmi2.defaultCallbacks.allocateMemory
        self._cb.freeMemory = fmpy_fmi2.defaultCallbacks.freeMemory
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(path),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(callbacks=self._cb, loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for key, value in (starts or {}).items():
            if isinstance(value, str):
                self.fmu.setString([self.vr[key]], [value])
            elif isinstance(value, int):
                self.fmu.setInteger([self.vr[key]], [value])
            else:
                self.fmu.setReal([self.vr[key]], [value])
        self.t = 0.0
        self.n = 0

    def init(self) -> None:
        self.fmu.exitInitializationMode()

    def real(self, names) -> np.ndarray:
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def step(self, h: float, torques=None) -> None:
        if torques is not None:
            self.fmu.setReal([self.vr[n] for n in T_NAMES], list(map(float, torques)))
        self.fmu.doStep(currentCommunicationPoint=self.n * h, communicationStepSize=h)
        self.n += 1

    def close(self, failed: bool = False) -> None:
        """Terminate and free; an instance that failed (error state) is only freed."""
        if not failed:
            self.fmu.terminate()
        self.fmu.freeInstance()


def torques_at(k: int, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    q0 = np.array(MECH.initial.q)
    return 200.0 * (q0[6:] - q[6:]) - 3.0 * dq[6:] + 2.0 * np.sin(0.01 * k + np.arange(12))


def test_fmu_is_valid_and_declares_no_feedthrough(plant_fmu):
    assert validate_fmu(str(plant_fmu)) == []
    with zipfile.ZipFile(plant_fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    outputs = root.find("ModelStructure/Outputs").findall("Unknown")
    initial = root.find("ModelStructure/InitialUnknowns").findall("Unknown")
    md = read_model_description(plant_fmu)
    n_out = sum(v.causality == "output" for v in md.modelVariables)
    assert len(outputs) == len(initial) == n_out == 18 + 18 + 4 + 12 + 12 + 12 + 4
    assert all(u.get("dependencies") == "" for u in outputs)
    names = {v.name: v for v in md.modelVariables}
    for n in Q_NAMES + DQ_NAMES:
        assert names[n].causality == "output" and names[n].type == "Real"
    for n in CONTACT_NAMES:
        assert names[n].causality == "output" and names[n].type == "Boolean"
    for n in T_NAMES:
        assert names[n].causality == "input" and names[n].type == "Real"
    # every mech.toml entry is a parameter with the file's value as start
    assert names["body.mass"].causality == "parameter" and float(names["body.mass"].start) == 10
    assert float(names["initial.q[3]"].start) == pytest.approx(MECH.initial.q[2])
    assert names["contact.k_z"].unit == "N/m" or names["contact.k_z"].description


def run_fmu(path: Path, steps: int, name: str = "plant", starts=None) -> np.ndarray:
    s = Slave(path, name, starts)
    s.init()
    out = []
    for k in range(steps):
        q, dq = s.real(Q_NAMES), s.real(DQ_NAMES)
        s.step(1e-3, torques_at(k, q, dq))
        out.append(np.concatenate([s.real(Q_NAMES), s.real(DQ_NAMES)]))
    s.close()
    return np.array(out)


def test_fmu_and_core_give_the_same_trajectory(plant_fmu):
    fmu = run_fmu(plant_fmu, 500)
    core = QuadrupedPlant(MECH)
    ref = []
    for k in range(500):
        core.set_torques(torques_at(k, core.q, core.dq))
        core.step(1e-3)
        ref.append(np.concatenate([core.q, core.dq]))
    np.testing.assert_allclose(fmu, np.array(ref), rtol=0, atol=1e-9)
    # and the same FMU run twice is bit-identical
    np.testing.assert_array_equal(fmu, run_fmu(plant_fmu, 500, name="again"))


def test_two_instances_with_different_parameters_are_independent(plant_fmu):
    light = Slave(plant_fmu, "light")
    heavy = Slave(plant_fmu, "heavy", {"body.mass": 14.0})
    light.init()
    heavy.init()
    q0 = np.array(MECH.initial.q)
    for _ in range(2000):  # interleaved stepping in one process
        for s in (light, heavy):
            q, dq = s.real(Q_NAMES), s.real(DQ_NAMES)
            s.step(1e-3, 200.0 * (q0[6:] - q[6:]) - 3.0 * dq[6:])
    grf = {n: s.real([f"grf[{3 * i + 3}]" for i in range(4)]).sum()
           for n, s in (("light", light), ("heavy", heavy))}
    assert grf["light"] == pytest.approx(MECH.total_mass * 9.81, rel=0.01)
    assert grf["heavy"] == pytest.approx((MECH.total_mass + 4.0) * 9.81, rel=0.01)
    for s in (light, heavy):
        s.close()


def test_a_different_pythonfmu_fmu_in_the_same_process_does_not_collide(plant_fmu, tmp_path):
    other = build_fmu(FmuSpec(SOURCES / "neighbour_fmu.py", ()), tmp_path)
    alone = run_fmu(plant_fmu, 200, name="alone")
    n = Slave(other, "neighbour")
    n.init()
    s = Slave(plant_fmu, "beside")
    s.init()
    out = []
    for k in range(200):
        q, dq = s.real(Q_NAMES), s.real(DQ_NAMES)
        s.step(1e-3, torques_at(k, q, dq))
        n.step(1e-3)
        out.append(np.concatenate([s.real(Q_NAMES), s.real(DQ_NAMES)]))
    assert n.real(["y"])[0] == 200.0
    np.testing.assert_array_equal(np.array(out), alone)
    n.close()
    s.close()


def test_fmu_state_rollback_reproduces_the_trajectory_bit_for_bit(plant_fmu):
    md = read_model_description(plant_fmu)
    assert md.coSimulation.canGetAndSetFMUstate
    s = Slave(plant_fmu, "rollback")
    s.init()
    for k in range(300):
        s.step(1e-3, torques_at(k, s.real(Q_NAMES), s.real(DQ_NAMES)))
    state = s.fmu.getFMUState()
    first = []
    for k in range(300, 600):
        s.step(1e-3, torques_at(k, s.real(Q_NAMES), s.real(DQ_NAMES)))
        first.append(s.real(Q_NAMES + DQ_NAMES))
    s.fmu.setFMUState(state)
    s.n = 300
    for i, k in enumerate(range(300, 600)):
        s.step(1e-3, torques_at(k, s.real(Q_NAMES), s.real(DQ_NAMES)))
        np.testing.assert_array_equal(s.real(Q_NAMES + DQ_NAMES), first[i])
    s.fmu.freeFMUState(state)
    s.close()


def _errors(s: Slave) -> list[str]:
    return [m for status, m in s.messages if status >= 3]


def test_bad_parameter_fails_initialization_with_a_message(plant_fmu):
    s = Slave(plant_fmu, "bad", {"body.mass": -1.0})
    with pytest.raises(FMICallException) as err:
        s.init()
    assert "fmi2ExitInitializationMode" in str(err.value) or "Error" in str(err.value)
    assert any("body.mass = -1.0: expected a finite number > 0 (kg)" in m for m in _errors(s))
    s.fmu.freeInstance()


def test_bad_step_call_after_failure_and_divergence_are_fmi_errors(plant_fmu):
    s = Slave(plant_fmu, "steps")
    s.init()
    with pytest.raises(FMICallException):
        s.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1.5e-3)
    assert any("not an integer multiple of the plant's inner step" in m for m in _errors(s))
    # the failed step left the instance in its error state: stepping again is illegal
    with pytest.raises(FMICallException):
        s.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    assert any("illegal call: fmi2DoStep in state error" in m for m in _errors(s))
    s.close(failed=True)

    d = Slave(plant_fmu, "diverge")
    d.init()
    with pytest.raises(FMICallException):
        for _ in range(200):
            d.step(1e-3, np.full(12, 1e9))
    assert any("diverged at t = 0.0" in m for m in _errors(d))
    d.close(failed=True)


def test_fmu_refuses_a_step_that_does_not_start_at_its_time(plant_fmu):
    s = Slave(plant_fmu, "time")
    s.init()
    s.step(1e-3)
    with pytest.raises(FMICallException):
        s.fmu.doStep(currentCommunicationPoint=0.5, communicationStepSize=1e-3)
    assert any("currentCommunicationPoint 0.5 differs from the FMU's time 0.001" in m
               for m in _errors(s))
    s.close(failed=True)


def test_state_kick_input_changes_the_body_state_once(plant_fmu):
    s = Slave(plant_fmu, "kick")
    s.init()
    q_before = s.real(Q_NAMES)
    s.fmu.setReal([s.vr[f"kick_q[{i}]"] for i in range(1, 7)], [0, 0, 0.2, 0.1, 0, 0])
    s.fmu.setReal([s.vr[f"kick_dq[{i}]"] for i in range(1, 7)], [0.1, 0, 0, 0, 0, 0])
    s.fmu.setInteger([s.vr["kick_count"]], [1])
    s.step(1e-3)
    q, dq = s.real(Q_NAMES), s.real(DQ_NAMES)
    # roll +0.1 rad and vx +0.1 m/s applied once; 0.2 m up, the robot is airborne
    assert q[3] == pytest.approx(q_before[3] + 0.1, abs=1e-9)
    assert dq[0] == pytest.approx(0.1, abs=1e-9)
    assert q[0] == pytest.approx(0.1e-3, abs=1e-9)
    s.step(1e-3)  # the counter did not change: no second kick
    assert s.real(Q_NAMES)[3] == pytest.approx(q_before[3] + 0.1, abs=1e-6)
    assert s.real(DQ_NAMES)[0] == pytest.approx(0.1, abs=1e-9)
    assert any("state kick" in m for _, m in s.messages)
    s.close()


def test_ground_parameters_through_fmi_and_the_slip_outputs(plant_fmu):
    q0 = np.array(MECH.initial.q)

    def hold(s: Slave, steps: int) -> None:
        for _ in range(steps):
            q, dq = s.real(Q_NAMES), s.real(DQ_NAMES)
            s.step(1e-3, 200.0 * (q0[6:] - q[6:]) - 3.0 * dq[6:])

    # frictionless ground, the robot sliding forward at 0.5 m/s: it keeps sliding
    ice = Slave(plant_fmu, "ice", {"ground.mu": 0.0, "initial.dq[1]": 0.5})
    ice.init()
    hold(ice, 200)
    slipping = ice.fmu.getBoolean([ice.vr[f"slipping[{i}]"] for i in range(1, 5)])
    assert all(slipping)
    # no horizontal force at all; the feet slide on (their speed rocks with the body's pitch)
    grf_xy = ice.real([f"grf[{3 * i + k}]" for i in range(4) for k in (1, 2)])
    assert np.abs(grf_xy).max() == 0.0
    v_slip = ice.real([f"v_slip[{3 * i + 1}]" for i in range(4)])
    np.testing.assert_allclose(v_slip, 0.5, atol=0.06)
    assert ice.real(["q[1]"])[0] == pytest.approx(0.1, abs=0.005)
    ice.close()
    # a String and Integer parameter: the robot stands on a 5 cm step (edge behind it)
    step = Slave(plant_fmu, "step", {"ground.terrain": "steps", "ground.step_count": 1,
                                     "ground.step_edges[1]": -1.0,
                                     "ground.step_heights[1]": 0.05,
                                     "initial.q[3]": q0[2] + 0.05})
    step.init()
    hold(step, 1000)
    feet_z = step.real([f"p_foot[{3 * i + 3}]" for i in range(4)])
    np.testing.assert_allclose(feet_z, 0.05 - MECH.total_mass * 9.81 / 4 / MECH.contact.k_z,
                               atol=2e-4)
    assert all(step.fmu.getBoolean([step.vr[n] for n in CONTACT_NAMES]))
    step.close()


def test_the_example_height_map_ships_in_the_fmu_and_is_stood_on(plant_fmu, tmp_path,
                                                                  monkeypatch):
    from quadcosim.plant.quadruped import contact
    from quadcosim.plant.quadruped.ground import ground_vector

    monkeypatch.chdir(tmp_path)  # not found here: the FMU's own params/terrain/bumps.csv
    q0 = np.array(MECH.initial.q)
    starts = {"ground.terrain": "heightmap", "ground.heightmap_file": "terrain/bumps.csv",
              "ground.heightmap_origin[1]": -1.0, "ground.heightmap_origin[2]": -1.0,
              "ground.heightmap_spacing": 0.1, "initial.q[1]": 2.0, "initial.q[3]": 0.45}
    s = Slave(plant_fmu, "bumps", starts)
    s.init()
    for _ in range(1500):
        q, dq = s.real(Q_NAMES), s.real(DQ_NAMES)
        s.step(1e-3, 200.0 * (q0[6:] - q[6:]) - 3.0 * dq[6:])
    feet = s.real([f"p_foot[{i}]" for i in range(1, 13)]).reshape(4, 3)
    assert all(s.fmu.getBoolean([s.vr[n] for n in CONTACT_NAMES]))
    s.close()
    ground = params.replace(MECH, {k: v for k, v in starts.items() if k.startswith("ground.")})
    monkeypatch.chdir(Path(__file__).resolve().parents[3])  # the repository's copy
    gv = ground_vector(ground.ground)
    h = np.array([contact.terrain(gv, x, y)[0] for x, y, _ in feet])
    assert np.ptp(h) > 0.005  # the four feet stand at different heights
    np.testing.assert_allclose(feet[:, 2], h - 1.5e-3, atol=2e-3)  # on the map, sunk ~1.5 mm
