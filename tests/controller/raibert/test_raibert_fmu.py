"""Controller FMUs built with pythonfmu, run with FMPy: sampling, hold, checks, closed loop."""

from __future__ import annotations

import itertools
import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.errors import FmuCallError
from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu
from quadcosim.cosim.fmi.unit import Unit
from quadcosim.cosim.results.reading import read_run
from quadcosim.cosim.run.runner import RunRequest, run
from quadcosim.params.contract import CONTACT_NAMES, DQ_NAMES, Q_NAMES, T_NAMES
from quadcosim.plant.quadruped.params import load_mech

Q0 = np.array(load_mech().initial.q)


@pytest.fixture(scope="module")
def fmus():
    return {name: build_fmu(FMU_SPECS[name]) for name in ("raibert", "standpd", "plant")}


class Driver:
    """One controller instance driven by hand (inputs set, steps on the grid t0 + n h)."""

    def __init__(self, path, name: str, starts: dict[str, float] | None = None) -> None:
        self.unit = Unit(name, path, role="controller")
        u = self.unit
        u.instantiate()
        u.setup_experiment(0.0, None)
        u.enter_initialization_mode()
        for key, value in (starts or {}).items():
            v = u.variable(key)
            u.set_values(v.type, [v.valueReference], [value])
        self.vr = {n: u.variable(n).valueReference for n in Q_NAMES + DQ_NAMES + T_NAMES
                   + CONTACT_NAMES}
        self.set_state(Q0, np.zeros(18), [True] * 4)
        u.exit_initialization_mode()
        self.n = 0

    def set_state(self, q, dq, contact) -> None:
        u, vr = self.unit, self.vr
        u.set_values("Real", [vr[n] for n in Q_NAMES], list(map(float, q)))
        u.set_values("Real", [vr[n] for n in DQ_NAMES], list(map(float, dq)))
        u.set_values("Boolean", [vr[n] for n in CONTACT_NAMES], [bool(c) for c in contact])

    def step(self, h: float = 1e-3) -> np.ndarray:
        self.unit.do_step(self.n * h, h)
        self.n += 1
        return np.array(self.unit.get_values("Real", [self.vr[n] for n in T_NAMES]))

    def close(self) -> None:
        self.unit.close()


@pytest.mark.parametrize("name", ["raibert", "standpd"])
def test_fmu_valid_no_feedthrough_and_meets_contract(fmus, name):
    assert validate_fmu(str(fmus[name])) == []
    with zipfile.ZipFile(fmus[name]) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    outs = root.find("ModelStructure/Outputs").findall("Unknown")
    assert outs and all(u.get("dependencies") == "" for u in outs)
    unit = Unit("c", fmus[name], role="controller")
    assert not unit.feedthrough()
    for n in Q_NAMES + DQ_NAMES:
        assert unit.variable(n).causality == "input"
    assert unit.variable("T[12]").causality == "output"
    assert unit.variable("control.sample_period").causality == "parameter"


def _wobble(k: int) -> tuple[np.ndarray, np.ndarray]:
    q = Q0.copy()
    q[6:] += 0.05 * np.sin(0.37 * k + np.arange(12))
    dq = np.zeros(18)
    dq[6:] = 0.3 * np.cos(0.29 * k + np.arange(12))
    return q, dq


def test_torques_change_only_at_sample_instants(fmus):
    d = Driver(fmus["standpd"], "held", {"control.sample_period": 3e-3})
    out = []
    for k in range(30):
        q, dq = _wobble(k)
        d.set_state(q, dq, [True] * 4)
        out.append(d.step())
    d.close()
    out = np.array(out)
    changed = [k for k in range(1, 30) if not np.array_equal(out[k], out[k - 1])]
    assert changed == list(range(3, 30, 3))  # new torques exactly every 3rd step (Ts = 3 h)
    # the held value is the PD of the state sampled at that instant: kp (q0 - q) - kd dq
    q, dq = _wobble(3)
    np.testing.assert_allclose(out[3], 100.0 * (Q0[6:] - q[6:]) - 2.0 * dq[6:], atol=1e-9)


def test_sample_period_not_a_multiple_is_rejected_with_both_numbers(fmus):
    d = Driver(fmus["raibert"], "odd", {"control.sample_period": 1.5e-3})
    with pytest.raises(FmuCallError) as err:
        d.step(1e-3)
    msg = str(err.value)
    assert "sample period Ts = 0.0015 s is not an integer multiple" in msg
    assert "communication step 0.001 s" in msg
    d.close()


def test_master_rejects_the_period_before_initialization(fmus, tmp_path):
    system = load_system("trot")
    system.set_start("controller.control.sample_period", 2.5e-3)
    with pytest.raises(ValueError, match=r"0\.0025.*0\.001|0\.001.*0\.0025"):
        run(RunRequest(system=system, stop_time=0.01, out_dir=tmp_path / "r", plots=False))


finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(q=st.lists(finite, min_size=18, max_size=18), dq=st.lists(finite, min_size=18,
       max_size=18), contact=st.lists(st.booleans(), min_size=4, max_size=4))
def test_any_finite_input_gives_finite_torques(fmus, q, dq, contact):
    d = Driver(fmus["raibert"], "prop")
    try:
        for _ in range(3):
            d.set_state(q, dq, contact)
            torques = d.step()
            assert np.all(np.isfinite(torques))
    finally:
        d.close()


def test_same_inputs_give_the_same_outputs(fmus):
    runs = []
    for name in ("a", "b"):
        d = Driver(fmus["raibert"], name)
        out = []
        for k in range(200):
            q, dq = _wobble(k)
            d.set_state(q, dq, [k % 50 < 25] * 2 + [k % 50 >= 25] * 2)
            out.append(d.step())
        d.close()
        runs.append(np.array(out))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.ptp(runs[0]) > 1.0  # it did something


def _touchdowns(t: np.ndarray, c: np.ndarray) -> np.ndarray:
    return t[1:][(c[1:] > 0.5) & (c[:-1] < 0.5)]


def test_raibert_trots_in_place_through_the_master(fmus, tmp_path):
    result = run(RunRequest(system=load_system("trot"), stop_time=10.0,
                            out_dir=tmp_path / "trot", plots=False))
    assert result.summary["status"] == "completed" and not result.summary["fell"]
    r = read_run(tmp_path / "trot").results
    t, phase = r["time"], r["phase"]
    # both pairs alternate: the phase runs 0 -> 1 -> 2 -> 3 -> 0 ... without skipping
    changes = phase[1:][phase[1:] != phase[:-1]].astype(int)
    assert len(changes) > 4 * 12
    assert np.all(np.diff(changes) % 4 == 1)
    settled = t > 2.0
    # durations of the stance phases (0, 2) that start and end after the settling time
    starts = np.flatnonzero(phase[1:] != phase[:-1]) + 1
    stance = [t[b] - t[a] for a, b in itertools.pairwise(starts)
              if phase[a] % 2 == 0 and t[a] > 2.0]
    stance_time = float(np.median(stance))
    td = _touchdowns(t, r["contact[1]"])
    stride = float(np.median(np.diff(td[td > 2.0])))
    z = r["q[3]"][settled]
    apex = float(np.median([z[(t[settled] >= a) & (t[settled] < b)].max()
                            for a, b in itertools.pairwise(td[td > 2.0])]))
    assert 0.15 < stance_time < 0.25
    assert 0.5 < stride < 0.8
    assert 0.36 < apex < 0.45
    assert np.max(np.abs(r["q[4]"][settled])) < 0.05 and np.max(np.abs(r["q[5]"][settled])) < 0.05


def test_controller_swap_to_standpd_stands(fmus, tmp_path):
    system = load_system("trot")
    system.replace_fmu("controller", fmus["standpd"])
    result = run(RunRequest(system=system, stop_time=3.0, out_dir=tmp_path / "pd", plots=False))
    r = read_run(tmp_path / "pd").results
    assert not result.summary["fell"]
    assert set(np.unique(r["contact[1]"][r["time"] > 1.0])) == {1.0}  # never lifts a foot
    fz = sum(r[f"grf[{3 * k + 3}]"][-1] for k in range(4))
    assert fz == pytest.approx(load_mech().total_mass * 9.81, rel=0.02)


def test_controller_state_rollback_is_bit_identical(fmus):
    d = Driver(fmus["raibert"], "rollback")
    for k in range(100):
        d.set_state(*_wobble(k), [k % 60 < 30] * 4)
        d.step()
    u = d.unit
    assert u.md.coSimulation.canGetAndSetFMUstate
    state = u.fmu.getFMUState()
    first = []
    for k in range(100, 200):
        d.set_state(*_wobble(k), [k % 60 < 30] * 4)
        first.append(d.step())
    u.fmu.setFMUState(state)
    d.n = 100
    for i, k in enumerate(range(100, 200)):
        d.set_state(*_wobble(k), [k % 60 < 30] * 4)
        np.testing.assert_array_equal(d.step(), first[i])
    u.fmu.freeFMUState(state)
    d.close()
