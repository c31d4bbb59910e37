"""A Python host for tests/fmu_shell/test_isolation.py: several of our FMUs in one FMPy process.

    python isolation_host.py TRAP OUT.json Z0 STEPS H NAME=DIR ...

Run in a fresh interpreter that imports nothing of the project. Before loading any FMU the host
puts ``TRAP`` first on ``sys.path`` and imports the ``quadcosim``, ``params`` and ``pythonfmu``
packages found there (the host's own, as a host that uses our project would have them in
``sys.modules``); their submodules and the ``controller``, ``plant`` and ``fmu_shell`` packages
in ``TRAP`` raise ImportError when imported, so an FMU that took any project code (or its
pythonfmu) from the host fails.

The units NAME=DIR (unzipped FMUs) are instantiated in the order given, all before the first
step. A unit with ``environment.gravity`` is a plant: its ``initial.q[3]`` (body height, m) is
set to Z0 and its joint angles to :data:`POSE` in initialization mode, and its torques stay 0
(free fall while the feet are off the ground). A unit with the input ``q[1]`` but no gravity
is a controller: it gets the first plant's ``q`` and ``dq`` every step and its ``T`` is
recorded. Then the states: the first
plant's state, serialized, is restored into a new instance of the same FMU (both continue a
few steps) and offered to the second plant (another build).

Writes OUT.json: per unit its ``guid``, per plant ``z`` and ``dz`` (q[3], dq[3] at every
communication point), per controller ``q``, ``dq`` (what it got) and ``T``; ``same_build``
(the two continuations), ``other_build`` (the status and log of the refused restore) and
``modules`` (where ``quadcosim``, ``params`` and ``pythonfmu`` come from, and every project
module loaded).
"""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

N_Q = 18
#: the nominal stand (rad; FL, FR, RL, RR, each HAA, HFE, KFE) and the plants' initial joint
#: angles: the stand + 0.01 rad * j for joint j = 1..12, so that a joint PD on the stand gives
#: torques of about -kp 0.01 j
STAND = (0.0, -0.6, 1.2) * 4
POSE = tuple(s + 0.01 * j for j, s in enumerate(STAND, start=1))


def main(argv: list[str]) -> None:
    trap, out, z0, steps, h = Path(argv[0]), Path(argv[1]), float(argv[2]), int(argv[3]), \
        float(argv[4])
    sys.path.insert(0, str(trap))
    for own in ("params", "quadcosim", "pythonfmu"):  # the host's own packages, from TRAP
        importlib.import_module(own)

    from fmpy import calloc, free, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import (
        FMU2Slave,
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )

    logs: dict[str, list[str]] = {}

    class Unit:
        def __init__(self, name: str, folder: str) -> None:
            self.name, self.folder = name, folder
            self.md = read_model_description(folder)
            self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
            self.log = logs.setdefault(name, [])

            def logger(env, instance, status, category, message):
                self.log.append(message.decode().replace("%%", "%"))

            self.cb = fmi2CallbackFunctions()
            self.cb.logger = fmi2CallbackLoggerTYPE(logger)
            self.cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            self.cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=folder,
                                 modelIdentifier=self.md.coSimulation.modelIdentifier,
                                 instanceName=name)
            self.fmu.instantiate(callbacks=self.cb, loggingOn=True)
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
            self.plant = "environment.gravity" in self.vr
            if self.plant:
                self.fmu.setReal([self.vr["initial.q[3]"]], [z0])
                self.fmu.setReal([self.vr[f"initial.q[{6 + j}]"] for j in range(1, 13)],
                                 list(POSE))

        def real(self, names: list[str]) -> list[float]:
            return list(self.fmu.getReal([self.vr[n] for n in names]))

    qn = [f"q[{i}]" for i in range(1, N_Q + 1)]
    dqn = [f"dq[{i}]" for i in range(1, N_Q + 1)]
    units = [Unit(*arg.split("=", 1)) for arg in argv[5:]]
    for u in units:
        u.fmu.exitInitializationMode()
    plants = [u for u in units if u.plant]
    controllers = [u for u in units if not u.plant and "q[1]" in u.vr]
    result: dict = {u.name: {"guid": u.md.guid, "z": [], "dz": [], "q": [], "dq": [], "T": []}
                    for u in units}
    tn = [f"T[{i}]" for i in range(1, 13)]

    def record(n_step: int) -> None:
        for p in plants:
            z, dz = p.real(["q[3]", "dq[3]"])
            result[p.name]["z"].append(z)
            result[p.name]["dz"].append(dz)
        q, dq = plants[0].real(qn), plants[0].real(dqn)
        for c in controllers:
            c.fmu.setReal([c.vr[n] for n in qn + dqn], q + dq)
            result[c.name]["q"].append(q)
            result[c.name]["dq"].append(dq)

    record(0)
    for n in range(steps):
        for u in units:
            u.fmu.doStep(currentCommunicationPoint=n * h, communicationStepSize=h)
        for c in controllers:
            result[c.name]["T"].append(c.real(tn))
        record(n + 1)

    # the first plant's state: into a second instance of its build, then into the other build
    first, other = plants[0], plants[1]
    blob = first.fmu.serializeFMUstate(first.fmu.getFMUstate())
    twin = Unit(first.name + "-twin", first.folder)
    twin.fmu.exitInitializationMode()
    twin.fmu.setFMUstate(twin.fmu.deSerializeFMUstate(blob))
    t0 = steps * h
    same = {"original": [], "twin": []}
    for k in range(10):
        for u, key in ((first, "original"), (twin, "twin")):
            u.fmu.doStep(currentCommunicationPoint=t0 + k * h, communicationStepSize=h)
            same[key].append(u.real(qn + dqn))
    refused = {"status": 0, "log": []}
    mark = len(other.log)
    try:
        other.fmu.deSerializeFMUstate(blob)
    except FMICallException as exc:
        refused["status"] = int(exc.status)
    refused["log"] = other.log[mark:]
    result["same_build"] = same
    result["other_build"] = refused

    ours = ("quadcosim", "params", "controller", "plant", "fmu_shell", "pythonfmu")
    result["modules"] = {
        "quadcosim": sys.modules["quadcosim"].__file__,
        "params": sys.modules["params"].__file__,
        "pythonfmu": sys.modules["pythonfmu"].__file__,
        "loaded": sorted(m for m in sys.modules if m.split(".")[0].startswith(ours)),
    }
    result["logs"] = logs
    out.write_text(json.dumps(result))


if __name__ == "__main__":
    main(sys.argv[1:])
