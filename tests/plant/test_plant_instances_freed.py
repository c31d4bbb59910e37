"""A plant FMU's instance leaves nothing behind in Python: instantiated, initialized, stepped,
terminated and freed 20 times in one process, the interpreter holds as many blocks as before.

The plant cores used to hand Exudyn their bound methods as hooks; Exudyn's C++ system kept them,
the cycle collector cannot see through it, and every core (its system and arrays) stayed alive
after ``fmi2FreeInstance``: about 440 Python blocks per instance of the quadruped. The hooks now
hold their core weakly (``plant/tree_plant.py``).

Each run is a fresh interpreter with FMPy as the host and nothing of the project imported (the
FMU's own ``resources/quadcosim`` runs); the library is loaded once and the instance freed with
``fmi2FreeInstance`` (FMPy's ``freeInstance`` also unloads the library). Before each count the
type attribute cache (which holds every attribute name it saw) is cleared and the collector run.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu

#: instances made and freed after the warm-up, and the blocks the interpreter may hold more
#: after them (measured: 2 after 30 instances of the quadruped; 4,442 after 10 before the fix)
INSTANCES = 20
BOUND = 40

HOST = """
import gc, json, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
import fmpy.fmi2 as fmi2

d = extract(sys.argv[1])
md = read_model_description(d)
slave = FMU2Slave(guid=md.guid, unzipDirectory=d, instanceName="freed",
                  modelIdentifier=md.coSimulation.modelIdentifier)
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, message: None)
cb.allocateMemory = fmi2.defaultCallbacks.allocateMemory
cb.freeMemory = fmi2.defaultCallbacks.freeMemory
h = float(sys.argv[3])

def life():
    slave.instantiate(callbacks=cb, loggingOn=False)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    for k in range(3):
        slave.doStep(k * h, h)
    slave.terminate()
    slave.fmi2FreeInstance(slave.component)

def blocks():
    sys._clear_type_cache()
    gc.collect()
    return sys.getallocatedblocks()

for _ in range(3):  # imports, caches: what a process does once
    life()
before = blocks()
growth = []
for _ in range(int(sys.argv[2])):
    life()
    growth.append(blocks() - before)
print(json.dumps(growth))
"""


@pytest.mark.parametrize(("name", "h"), [("plant", 1e-3), ("leg2d", 1e-3)])
def test_instances_freed_leave_no_python_blocks(name, h):
    fmu = build_fmu(FMU_SPECS[name])
    p = subprocess.run([sys.executable, "-c", HOST, str(fmu), str(INSTANCES), repr(h)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    growth = json.loads(p.stdout.strip().splitlines()[-1])
    assert len(growth) == INSTANCES
    assert max(growth) <= BOUND, f"{fmu.name}: Python blocks held more after each: {growth}"
