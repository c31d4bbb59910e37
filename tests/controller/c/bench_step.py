"""Cost of one step of each C law, measured in the C loop of ``qc_law_run`` (no Python per step).

    .venv/bin/python tests/controller/c/bench_step.py

Each recorded window (``data/*.npz``) is repeated ``REPEATS`` times end to end (time shifted
on by the window's length each time) and stepped in one ``qc_law_run`` call from the window's
start state, so that the binding's per-call cost (~0.1 ms) is spread over thousands of steps;
the best of ``ROUNDS`` such calls, divided by the number of steps, is the cost of one step (us).
After the first repeat the law sees a jump in its inputs, which changes which branches run but
not their kind. The same window through the binding's ``step`` (one ctypes call per sample) and
through the Python core give their per-step cost for comparison.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]
sys.path[:0] = [str(ROOT), str(Path(__file__).resolve().parent),
               str(Path(__file__).resolve().parents[1])]  # and the reference as ``reference``

from claw_cases import LAWS  # noqa: E402
from quadcosim.controller.c import binding  # noqa: E402
from test_claw_vectors import RECORDINGS, c_law_at_window_start, load  # noqa: E402

REPEATS, ROUNDS = 40, 10


def c_step_us(name: str) -> float:
    """Best-of-ROUNDS cost of one C step (us) in the C loop over recording ``name`` repeated."""
    rec = load(name)
    span = rec["t"][-1] - rec["t"][0] + (rec["t"][1] - rec["t"][0])
    t = (rec["t"][None, :] + span * np.arange(REPEATS)[:, None]).ravel()
    inputs = [np.tile(rec[k], (REPEATS, 1)) for k in ("q", "dq", "contact", "command")]
    best = float("inf")
    for _ in range(ROUNDS):
        law = c_law_at_window_start(rec)
        t0 = time.perf_counter()
        binding.run(law, t, *inputs)
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / len(t)


def binding_step_us(name: str) -> float:
    """Cost of one call of the binding's step (us): ctypes and the buffer checks included."""
    rec = load(name)
    law = c_law_at_window_start(rec)
    t0 = time.perf_counter()
    for k in range(len(rec["t"])):
        law.step(float(rec["t"][k]), rec["q"][k], rec["dq"][k], rec["contact"][k],
                 rec["command"][k])
    return 1e6 * (time.perf_counter() - t0) / len(rec["t"])


def python_step_us(name: str) -> float:
    """Cost of one step of the Python core (us), from a reset at the window start."""
    rec = load(name)
    case = LAWS[str(rec["law"])]
    core = case.python_core(case.load())
    core.reset(float(rec["t"][0]), rec["q"][0], rec["dq"][0])
    t0 = time.perf_counter()
    for k in range(len(rec["t"])):
        core.step(float(rec["t"][k]), rec["q"][k], rec["dq"][k], rec["contact"][k],
                  rec["command"][k])
    return 1e6 * (time.perf_counter() - t0) / len(rec["t"])


def main() -> None:
    for name in RECORDINGS:
        law = str(load(name)["law"])
        print(f"{name:15s} {law:8s} C loop {c_step_us(name):6.3f} us/step, binding step "
              f"{binding_step_us(name):5.1f} us, Python core {python_step_us(name):6.1f} us")


if __name__ == "__main__":
    main()
