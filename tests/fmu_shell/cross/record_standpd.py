"""Record the input vectors and torques of today's Python StandPD FMU for the cross tests.

    .venv/bin/quadcosim build --out /tmp/fmus
    .venv/bin/python tests/fmu_shell/cross/record_standpd.py /tmp/fmus/StandPD.fmu

runs the FMI 2.0 Python StandPD FMU under ``fmpy.simulate_fmu`` with input signals around the
stand (joint angles and rates with noise, contacts switching, commands moving) in each case of
:data:`CASES` and writes ``data/standpd_vectors.npz`` beside this file: per case the times,
q, dq, contact, the three commands and the torques T at every communication point (row 0:
after initialization, row k: after step k - 1). ``test_cross_standpd.py`` feeds the same
vectors to the C StandPD FMU of every platform through the portable hosts.

A signal sample at every communication point (fmpy sets the inputs at the step start; the
sample times are fmpy's own grid ``t0 + k h``), so the FMU sees each sample exactly.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import fmpy
import numpy as np
from quadcosim.params.contract import N_JOINTS, N_LEGS, N_Q

DATA = Path(__file__).parent / "data" / "standpd_vectors.npz"
H = 1e-3
#: name -> (start time, steps, start values)
CASES: dict[str, tuple[float, int, dict[str, float]]] = {
    "every-step": (0.0, 120, {}),
    "held-limited": (0.25, 80, {"control.sample_period": 2e-3, "gains.torque_limit": 20.0}),
}
COMMANDS = ("vx_des", "vy_des", "yaw_des")


def signals(t0: float, n: int, seed: int) -> dict[str, np.ndarray]:
    """``n`` samples from ``t0``: q, dq around the nominal stand, contacts, commands."""
    rng = np.random.default_rng(seed)
    t = t0 + H * np.arange(n)
    q = np.tile([0.0, 0.0, 0.38, 0.0, 0.0, 0.0] + [0.0, -0.6, 1.2] * 4, (n, 1))
    q += 0.05 * rng.standard_normal((n, N_Q)) + 0.2 * np.sin(7.0 * t)[:, None]
    dq = 0.5 * rng.standard_normal((n, N_Q))
    dq[n // 3] *= 400.0  # rates far out: torques at their limit
    contact = rng.random((n, N_LEGS)) < 0.7
    commands = np.stack([np.linspace(0, 0.3, n), np.linspace(0.1, -0.1, n),
                         0.2 * np.cos(3.0 * t)], axis=1)
    return {"time": t, "q": q, "dq": dq, "contact": contact, "commands": commands}


def run(fmu: str, t0: float, steps: int, start: dict[str, float], s: dict) -> np.ndarray:
    """The torques of the Python FMU, (steps + 1, N_JOINTS)."""
    fields = [("time", float)] + [(f"q[{i + 1}]", float) for i in range(N_Q)] \
        + [(f"dq[{i + 1}]", float) for i in range(N_Q)] \
        + [(f"contact[{i + 1}]", bool) for i in range(N_LEGS)] + [(c, float) for c in COMMANDS]
    table = np.zeros(steps + 1, dtype=fields)
    table["time"] = s["time"]
    for i in range(N_Q):
        table[f"q[{i + 1}]"], table[f"dq[{i + 1}]"] = s["q"][:, i], s["dq"][:, i]
    for i in range(N_LEGS):
        table[f"contact[{i + 1}]"] = s["contact"][:, i]
    for k, c in enumerate(COMMANDS):
        table[c] = s["commands"][:, k]
    result = fmpy.simulate_fmu(fmu, start_time=t0, stop_time=t0 + steps * H, step_size=H,
                               output_interval=H, input=table, start_values=dict(start),
                               fmi_type="CoSimulation",
                               output=[f"T[{j + 1}]" for j in range(N_JOINTS)])
    assert np.array_equal(result["time"], s["time"]), "fmpy's grid is not the signal's"
    return np.stack([result[f"T[{j + 1}]"] for j in range(N_JOINTS)], axis=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("fmu", help="the Python StandPD FMU (FMI 2.0), e.g. /tmp/fmus/StandPD.fmu")
    args = ap.parse_args()
    out: dict[str, np.ndarray] = {}
    meta = {}
    for seed, (case, (t0, steps, start)) in enumerate(CASES.items()):
        s = signals(t0, steps + 1, seed + 11)
        torque = run(args.fmu, t0, steps, start, s)
        for key, value in s.items():
            out[f"{case}/{key}"] = value
        out[f"{case}/T"] = torque
        meta[case] = {"t0": t0, "steps": steps, "h": H, "start": start}
        print(f"{case}: {steps} steps, |T| max {np.abs(torque).max():.3f} N m")
    out["meta"] = np.array(json.dumps(meta))
    md = fmpy.read_model_description(args.fmu)
    out["generator"] = np.array(f"{md.generationTool}, guid {md.guid}")
    DATA.parent.mkdir(exist_ok=True)
    np.savez_compressed(DATA, **out)
    print(f"wrote {DATA} ({DATA.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
