"""``quadcosim bench``: real-time factor and per-step cost of the plant and the co-simulation.

Every variant simulates the same job at the same communication step and is repeated ``runs``
times in this process; the report gives the median, min and max real-time factor
(simulated seconds per wall-clock second) and where the time of one step goes.

Variants
--------
``core``
    :class:`plant.model.QuadrupedPlant` stepped directly, joint PD computed in the loop.
``fmu``
    The plant FMU through FMPy (``getReal``/``setReal``/``doStep``), same PD in the loop.
``full`` (when the master is available)
    Plant and controller FMUs through the master (:mod:`cosim.master`).

Numbers depend on the machine; the report says which one (CPU model, Python, package versions).
"""

from __future__ import annotations

import json
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from params.contract import DQ_NAMES, Q_NAMES, T_NAMES

#: joint PD that holds the stand in the plant-only variants (N m/rad, N m s/rad)
HOLD_K, HOLD_D = 200.0, 3.0


@dataclass
class BenchResult:
    """Timing of one variant."""

    variant: str
    job: str
    sim_time: float
    step: float
    runs: int
    rtf: list[float]
    cost_us: dict[str, float] = field(default_factory=dict)
    note: str = ""

    @property
    def rtf_median(self) -> float:
        return statistics.median(self.rtf)

    def line(self) -> str:
        cost = ", ".join(f"{k} {v:.1f}" for k, v in self.cost_us.items())
        return (f"{self.variant:6s} {self.job:9s} RTF median {self.rtf_median:6.2f} "
                f"(min {min(self.rtf):.2f}, max {max(self.rtf):.2f}, n={self.runs})  "
                f"us/step: {cost}")


def machine() -> dict[str, str]:
    """What the numbers were measured on."""
    import exudyn
    import fmpy

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    return {"cpu": cpu, "cores": str(os.cpu_count()), "python": platform.python_version(),
            "exudyn": exudyn.__version__, "fmpy": fmpy.__version__,
            "numpy": np.__version__}


def _hold_torques(q: np.ndarray, dq: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    return HOLD_K * (q_ref[6:] - q[6:]) - HOLD_D * dq[6:]


def bench_core(sim_time: float, h: float) -> tuple[float, dict[str, float]]:
    """One run of the plant core standing; returns (wall time, cost breakdown in us/step)."""
    from plant.model import QuadrupedPlant
    from plant.params import load_mech

    mech = load_mech()
    plant = QuadrupedPlant(mech)
    q_ref = np.array(mech.initial.q)
    n = round(sim_time / h)
    t_ctrl = t_step = 0.0
    clock = time.perf_counter
    t0 = clock()
    for _ in range(n):
        a = clock()
        plant.set_torques(_hold_torques(plant.q, plant.dq, q_ref))
        b = clock()
        plant.step(h)
        c = clock()
        t_ctrl += b - a
        t_step += c - b
    wall = clock() - t0
    return wall, {"plant step": 1e6 * t_step / n, "PD + get/set": 1e6 * t_ctrl / n,
                  "loop": 1e6 * (wall - t_step - t_ctrl) / n}


def bench_contact_kernel() -> float:
    """Cost of one evaluation of the contact kernel (us); it runs 4 times per RK4 step."""
    from plant import contact as kc
    from plant.params import load_mech

    mech = load_mech()
    geom = kc.geometry_vector(mech.hip_offsets, mech.hip.length, mech.thigh.length,
                              mech.shank.length)
    qt = np.array(mech.initial.q)[kc.Q_TO_TREE]
    args = (qt, np.zeros(18), geom, np.array([5e4, 300, 5e4, 300]), np.zeros((4, 2)),
            np.zeros(4, dtype=np.bool_), np.zeros(12), 0.0, np.zeros(6), np.zeros(18),
            np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((4, 3)))
    kc.generalized_forces(*args)
    n = 20000
    t0 = time.perf_counter()
    for _ in range(n):
        kc.generalized_forces(*args)
    return 1e6 * (time.perf_counter() - t0) / n


def bench_fmu(sim_time: float, h: float) -> tuple[float, dict[str, float]]:
    """One run of the plant FMU through FMPy, PD in the loop."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from cosim.build import FMU_SPECS, build_fmu
    from plant.params import load_mech

    path = build_fmu(FMU_SPECS["plant"])
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    q_vr = [vr[n] for n in Q_NAMES]
    dq_vr = [vr[n] for n in DQ_NAMES]
    t_vr = [vr[n] for n in T_NAMES]
    q_ref = np.array(load_mech().initial.q)
    n = round(sim_time / h)
    t_get = t_pd = t_set = t_step = 0.0
    clock = time.perf_counter
    t0 = clock()
    for k in range(n):
        a = clock()
        q = np.array(fmu.getReal(q_vr))
        dq = np.array(fmu.getReal(dq_vr))
        b = clock()
        torque = _hold_torques(q, dq, q_ref).tolist()
        c = clock()
        fmu.setReal(t_vr, torque)
        d = clock()
        fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
        e = clock()
        t_get += b - a
        t_pd += c - b
        t_set += d - c
        t_step += e - d
    wall = clock() - t0
    fmu.terminate()
    fmu.freeInstance()
    return wall, {"doStep": 1e6 * t_step / n, "getReal": 1e6 * t_get / n,
                  "setReal": 1e6 * t_set / n, "PD": 1e6 * t_pd / n,
                  "loop": 1e6 * (wall - t_get - t_pd - t_set - t_step) / n}


#: variant name -> one-run function (sim_time, h) -> (wall s, us/step breakdown)
VARIANTS: dict[str, Callable[[float, float], tuple[float, dict[str, float]]]] = {
    "core": bench_core,
    "fmu": bench_fmu,
}


def run_bench(variants: list[str], sim_time: float = 10.0, h: float = 1e-3,
              runs: int = 5) -> list[BenchResult]:
    """Run each variant ``runs`` times (after one warm-up run of 0.5 s)."""
    results = []
    for name in variants:
        fn = VARIANTS[name]
        fn(0.5, h)  # warm-up: numba compile, FMU extraction, imports
        walls, costs = [], []
        for _ in range(runs):
            wall, cost = fn(sim_time, h)
            walls.append(wall)
            costs.append(cost)
        cost = {k: statistics.median(c[k] for c in costs) for k in costs[0]}
        res = BenchResult(variant=name, job="stand", sim_time=sim_time, step=h, runs=runs,
                          rtf=[sim_time / w for w in walls], cost_us=cost)
        if name == "core":
            res.cost_us["of which contact kernel (4x)"] = 4 * bench_contact_kernel()
        results.append(res)
    return results


def report(results: list[BenchResult], as_json: bool = False) -> str:
    """Human-readable or JSON report, with the machine."""
    if as_json:
        return json.dumps({"machine": machine(),
                           "results": [asdict(r) | {"rtf_median": r.rtf_median}
                                       for r in results]}, indent=2)
    m = machine()
    lines = [f"machine: {m['cpu']} ({m['cores']} cores), Python {m['python']}, "
             f"exudyn {m['exudyn']}, fmpy {m['fmpy']}"]
    lines += [r.line() for r in results]
    return "\n".join(lines)
