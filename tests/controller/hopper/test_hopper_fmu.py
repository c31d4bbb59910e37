"""The hopper controller FMU with the planar-leg plant FMU through the master and the CLI:
validity and contract, sampling, stance time against spring-mass theory, the two scenarios of
the hopper scenarios (apex regulation, forward speed), determinism, and swaps across contracts."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.scenario import load_scenario
from quadcosim.cosim.errors import ConfigError, ContractError
from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu
from quadcosim.cosim.fmi.contract_check import check_contract, roles_met
from quadcosim.cosim.master.core import Master
from quadcosim.cosim.run.runner import RunRequest, run
from quadcosim.plant.leg2d.params import load_leg2d

LEG = load_leg2d()
G = LEG.environment.gravity


@pytest.fixture(scope="module")
def hop_fmus() -> dict[str, Path]:
    """The two FMUs of the hop system, built into build/fmu (where hop.toml finds them)."""
    return {name: build_fmu(FMU_SPECS[name]) for name in ("leg2d", "hopper")}


def hop_system(**starts):
    """params/systems/hop.toml with start values ``{"unit.variable": value}`` applied."""
    cfg = load_system("hop")
    for target, value in starts.items():
        cfg.set_start(target, value)
    return cfg


def record(master: Master, columns: dict[str, tuple[str, str, str]]) -> dict[str, np.ndarray]:
    """Run ``master`` to its stop time; ``{key: values at every communication point}`` of
    ``columns = {key: (unit, FMI type, variable)}`` (outputs)."""
    master.check()
    master.initialize()
    ports = {k: (master.out_ports[u][kind], var) for k, (u, kind, var) in columns.items()}
    rows = []
    while True:
        rows.append([p.values[p.names.index(v)] for p, v in ports.values()])
        if master.n >= master.n_steps:
            break
        master.step()
    data = np.array(rows, dtype=float)
    return {k: data[:, i] for i, k in enumerate(columns)}


def test_fmu_is_valid_and_meets_the_2d_controller_contract_only(hop_fmus):
    fmu = hop_fmus["hopper"]
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(fmu)
    report = check_contract(md, "controller")
    assert report.ok and report.contract == "leg2d"
    assert roles_met(md) == ["controller"]
    assert all(u.dependencies == [] for u in md.outputs)  # sampled: no feedthrough
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["apex_des"]) == 0.45 and float(start["vx_des"]) == 0.0
    assert float(start["virtual_leg.stiffness"]) == 3000.0


def test_torques_are_sampled_and_held(hop_fmus):
    with Master(hop_system(**{"controller.control.sample_period": 4e-3}),
                stop_time=0.2) as m:
        d = record(m, {"T": ("controller", "Real", "T[2]")})
    changes = np.flatnonzero(np.diff(d["T"]) != 0.0) + 1
    assert changes.size > 10
    # the sample at t_k = k Ts is an output from the step that starts at t_k on: T changes only
    # at communication points k Ts + h
    assert set((changes - 1) % 4) == {0}


def test_sample_period_must_be_a_multiple_of_the_step(hop_fmus):
    with Master(hop_system(**{"controller.control.sample_period": 1.5e-3}),
                stop_time=0.1) as m, pytest.raises(ConfigError, match="integer multiple"):
        m.check()


@pytest.mark.parametrize("stiffness", [3000.0, 6000.0])
def test_passive_stance_time_matches_spring_mass_theory(hop_fmus, stiffness):
    """Without thrust the stance is a mass on a linear spring under gravity: from touchdown
    at speed v to lift-off, T = (2 / w) (pi - atan(v w / g)), w = sqrt(k_eff / M), with the
    virtual leg k (3.12) in series with the ground k_z (2.5): k_eff = k k_z / (k + k_z)."""
    with Master(hop_system(**{"controller.hop.max_thrust": 0.0,
                              "controller.virtual_leg.stiffness": stiffness}),
                stop_time=0.5) as m:
        d = record(m, {"contact": ("plant", "Boolean", "contact[1]")})
        t = m.t0 + m.h * np.arange(len(d["contact"]))
    c = d["contact"] > 0.5
    i_td = int(np.argmax(c))
    i_lo = i_td + int(np.argmin(c[i_td:]))
    assert i_lo > i_td
    v = G * t[i_td]  # dropped from rest at t = 0: the CoM is ballistic until touchdown
    k_z = LEG.contact.k_z
    w = math.sqrt(stiffness * k_z / (stiffness + k_z) / LEG.total_mass)
    theory = 2.0 / w * (math.pi - math.atan(v * w / G))
    stance = t[i_lo] - t[i_td]
    # measured 0.170 s vs 0.1718 s (k 3000, -1.1 %), 0.118 s vs 0.1183 s (k 6000, -0.3 %): the
    # leg's own mass, which the point-mass theory leaves out, and the 1 ms sampling of the flag
    assert stance == pytest.approx(theory, rel=0.02)


def _scenario(name: str, tmp_path: Path):
    sc = load_scenario(name)
    result = run(RunRequest(system=load_system(sc.system), scenario=sc, out_dir=tmp_path,
                            plots=False))
    assert result.status == "completed"
    return result.summary["metrics"]


def test_hop_in_place_holds_the_apex_within_5_percent_over_20_hops(hop_fmus, tmp_path):
    m = _scenario("hop-in-place", tmp_path)
    h = m["hop_height"]
    assert h["hops_checked"] == 20 and h["ok"]
    assert h["max_rel_error"] < 0.05
    assert h["max_rel_error"] < 0.01  # measured 0.5 %
    assert h["mean_apex"] == pytest.approx(0.45, abs=1e-3)
    assert 0.15 < h["mean_stance_time"] < 0.18
    s = m["hop_speed"]
    assert s["n_strides"] >= 10 and abs(s["mean_speed"]) < 0.005  # no drift in place


def test_hop_forward_holds_0_3_m_per_s_within_0_03_after_3_s(hop_fmus, tmp_path):
    m = _scenario("hop-forward", tmp_path)
    s = m["hop_speed"]
    assert s["n_strides"] >= 10 and s["ok"]
    assert min(s["stride_end_times"]) > 3.0
    assert s["max_abs_error"] < 0.03
    assert s["max_abs_error"] < 0.01  # measured 4.6 mm/s
    assert s["mean_speed"] == pytest.approx(0.3, abs=0.003)
    assert m["hop_height"]["max_rel_error"] < 0.05  # it keeps its apex while running


def test_runs_are_deterministic(hop_fmus):
    runs = []
    for _ in range(2):
        with Master(hop_system(), stop_time=1.0) as m:
            runs.append(record(m, {"z": ("plant", "Real", "q[2]"), "T": ("controller", "Real",
                                                                          "T[1]")}))
    for key in runs[0]:
        np.testing.assert_array_equal(runs[0][key], runs[1][key])


def test_cli_runs_the_hop_scenario(hop_fmus, tmp_path):
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "quadcosim", "run", "--scenario", "hop-in-place",
                        "--stop-time", "1.5", "--no-plots", "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "completed: t = 1.5 s" in p.stdout
    assert (out / "results.csv").is_file() and (out / "summary.json").is_file()


def test_the_hopper_and_the_quadruped_units_do_not_mix(hop_fmus, plant_fmu):
    cfg = hop_system()
    cfg.replace_fmu("plant", plant_fmu)  # quadruped plant, hopper controller
    with Master(cfg, stop_time=0.1) as m, pytest.raises(
            ContractError, match=r"unit 'plant' \(plant\): contract input\(s\) T\[3..12\]"):
        m.check()
    raibert = build_fmu(FMU_SPECS["raibert"])
    cfg = hop_system()
    cfg.replace_fmu("controller", raibert)  # 2D plant, quadruped controller
    with Master(cfg, stop_time=0.1) as m, pytest.raises(ContractError, match=r"q\[6..18\]"):
        m.check()
