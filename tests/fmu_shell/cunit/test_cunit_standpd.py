"""The C StandPD FMU (controller/c/standpd.c in fmu_shell/cunit/) against today's Python StandPD
FMU: ``fmpy.simulate_fmu`` of both with the same input signals gives the same torques bit for
bit, FMI 2.0 and 3.0, at the default sample period (every step) and with Ts = 2 h (torques held
for two steps), from t0 = 0 and from another start time, also with a parameter set."""

from __future__ import annotations

import fmpy
import numpy as np
import pytest

from cosim.export.builder import FMU_SPECS, build_fmu
from cosim.paths import DEFAULT_FMU3_DIR, DEFAULT_FMU_DIR
from params.contract import N_JOINTS, N_LEGS, N_Q

H = 1e-3


@pytest.fixture(scope="module")
def c_standpd(cfmu) -> dict[str, str]:
    return {v: str(cfmu("StandPD", v)) for v in ("2.0", "3.0")}


@pytest.fixture(scope="module")
def python_standpd(c_standpd) -> dict[str, str]:
    """Built after the C FMUs: running a Python FMU in this process puts its shipped
    ``controller`` package first on the path, where the builder then finds no FMU module."""
    return {"2.0": str(build_fmu(FMU_SPECS["standpd"], DEFAULT_FMU_DIR)),
            "3.0": str(build_fmu(FMU_SPECS["standpd"], DEFAULT_FMU3_DIR, fmi_version="3.0"))}


def signals(fmi_version: str, t0: float, n: int) -> np.ndarray:
    """Inputs around the stand: joint angles and rates with noise, contacts switching,
    commands moving (both ignored by StandPD)."""
    rng = np.random.default_rng(7)
    t = t0 + H * np.arange(n)
    q = np.tile([0.0, 0.0, 0.38, 0.0, 0.0, 0.0] + [0.0, -0.6, 1.2] * 4, (n, 1))
    q += 0.05 * rng.standard_normal((n, N_Q))
    dq = 0.5 * rng.standard_normal((n, N_Q))
    contact = rng.random((n, N_LEGS)) < 0.7
    if fmi_version == "3.0":
        # FMPy 0.3 takes Float64 array signals of one size only (it stacks them into one
        # table) and no Boolean arrays (its discrete path does not flatten them): q and dq
        # only; StandPD ignores contact and commands anyway
        out = np.zeros(n, dtype=[("time", float), ("q", float, (N_Q,)), ("dq", float, (N_Q,))])
        out["q"], out["dq"] = q, dq
    else:
        fields = [("time", float)] + [(f"q[{i + 1}]", float) for i in range(N_Q)] \
            + [(f"dq[{i + 1}]", float) for i in range(N_Q)] \
            + [(f"contact[{i + 1}]", bool) for i in range(N_LEGS)] + [("vx_des", float)]
        out = np.zeros(n, dtype=fields)
        for i in range(N_Q):
            out[f"q[{i + 1}]"], out[f"dq[{i + 1}]"] = q[:, i], dq[:, i]
        for i in range(N_LEGS):
            out[f"contact[{i + 1}]"] = contact[:, i]
        out["vx_des"] = np.linspace(0, 0.3, n)
    out["time"] = t
    return out


def torques(result: np.ndarray, fmi_version: str) -> np.ndarray:
    if fmi_version == "3.0":
        return np.asarray(result["T"])
    return np.stack([result[f"T[{j + 1}]"] for j in range(N_JOINTS)], axis=1)


CASES = [  # (start time, steps, start values)
    (0.0, 200, {}),
    (0.0, 200, {"control.sample_period": 2e-3}),
    (0.25, 120, {"gains.torque_limit": 20.0}),
]


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
@pytest.mark.parametrize(("t0", "steps", "start"), CASES,
                         ids=["every-step", "held-2-steps", "t0-limit"])
def test_c_standpd_gives_the_python_torques_bit_for_bit(c_standpd, python_standpd, fmi_version,
                                                         t0, steps, start):
    inputs = signals(fmi_version, t0, steps + 1)
    kw = {"start_time": t0, "stop_time": t0 + steps * H, "step_size": H, "output_interval": H,
          "input": inputs, "start_values": dict(start), "fmi_type": "CoSimulation"}
    py = fmpy.simulate_fmu(python_standpd[fmi_version], **kw)
    c = fmpy.simulate_fmu(c_standpd[fmi_version], **kw)
    tp, tc = torques(py, fmi_version), torques(c, fmi_version)
    assert tc.shape == (steps + 1, N_JOINTS) == tp.shape
    np.testing.assert_array_equal(c["time"], py["time"])
    assert tc.tobytes() == tp.tobytes()  # every bit of every torque
    assert not tc[0].any()  # 0 before the first sample
    assert np.abs(tc).max() > 1.0  # the law acted
    if start.get("control.sample_period") == 2e-3:  # zero-order hold between samples
        # row k is the output after step k - 1; samples at steps 0, 2, 4, ...: rows 1 and 2
        # hold sample 0, rows 3 and 4 sample 2, ...
        odd, even = tc[1::2], tc[2::2]
        assert (odd[:len(even)] == even).all() and (even[:len(odd) - 1] != odd[1:]).any()
