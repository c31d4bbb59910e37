"""1 s of the trot in one Python process, no FMI: the quadruped's plant core (on the plants'
C kernels) and the C Raibert law (through controller/c/binding.py) stepped at 1 ms, as
tests/controller/raibert/test_raibert_closed_loop.py steps them. With the environment of
``python_libs.preload_env`` the sanitized copies of both libraries run. Prints one JSON line:
the SHA-256 of the recorded coordinates, velocities and phases, the lowest body height and the
files the libraries were loaded from."""

from __future__ import annotations

import hashlib
import json
import sys

import python_libs

INSTALLED = python_libs.install()  # before the package's C parts are imported

from quadcosim.controller.c.binding import RaibertController  # noqa: E402
from quadcosim.controller.params import load_raibert  # noqa: E402
from quadcosim.cosim.paths import ROOT  # noqa: E402

sys.path.insert(0, str(ROOT / "tests" / "controller" / "raibert"))
from test_raibert_closed_loop import simulate  # noqa: E402


def main(duration: float) -> None:
    run = simulate(RaibertController(load_raibert()), duration)
    h = hashlib.sha256()
    for key in ("q", "dq", "phase"):
        h.update(run[key].tobytes())
    print(json.dumps({"digest": h.hexdigest(), "steps": len(run["t"]),
                      "z_min": float(run["q"][:, 2].min()),
                      "phases": sorted({int(p) for p in run["phase"]}),
                      "installed": INSTALLED, "loaded": python_libs.loaded()}))


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 1.0)
