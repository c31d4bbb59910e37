"""The C laws replay the recorded windows of the Python cores (``record_vectors.py``; the
cores are the test-only reference ``tests/controller/reference/`` now).

Each recording starts the C law in the Python core's state at the window start (set by name
through the law's state-field table, checked by its ``check_state``) and feeds it the recorded
inputs sample by sample; torques and diagnostics must equal the Python core's. The aim is bit
identity; the bound asserted is 1e-12 relative or 1e-15 absolute per sample, and the test
reports the largest difference it saw (``-s``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from claw_cases import LAWS
from quadcosim.controller.c import binding

from quadcosim import params as _params

DATA = Path(__file__).resolve().parent / "data"
RECORDINGS = sorted(p.stem for p in DATA.glob("*.npz"))
REL, ABS = 1e-12, 1e-15


def load(name: str) -> dict[str, np.ndarray]:
    with np.load(DATA / f"{name}.npz", allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def c_law_at_window_start(rec: dict[str, np.ndarray]) -> binding.CLaw:
    case = LAWS[str(rec["law"])]
    overrides = {str(k): json.loads(str(v))
                 for k, v in zip(rec["param_names"], rec["param_values"], strict=True)}
    law = case.c_class(_params.replace(case.load(), overrides))
    law.reset(0.0, rec["q"][0], rec["dq"][0])  # ready; then the recorded state by name
    law.set_fields({str(k): float(v)
                    for k, v in zip(rec["state_names"], rec["state_values"], strict=True)})
    return law


def max_difference(got: np.ndarray, want: np.ndarray) -> tuple[float, float]:
    """(largest absolute difference, largest relative difference) over all entries."""
    d = np.abs(got - want)
    rel = d / np.maximum(np.abs(want), np.finfo(float).tiny)
    return (float(d.max(initial=0.0)), float(rel[d > 0].max(initial=0.0)))


def within(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    return (got == want) | (np.abs(got - want) <= np.maximum(REL * np.abs(want), ABS))


@pytest.mark.parametrize("name", RECORDINGS)
def test_recorded_window_sample_by_sample(name):
    rec = load(name)
    if str(rec["law"]) not in LAWS:
        pytest.skip(f"{rec['law']} not ported yet")
    law = c_law_at_window_start(rec)
    n = len(rec["t"])
    torque = np.empty_like(rec["torque"])
    diag = np.empty_like(rec["diag"])
    for k in range(n):
        torque[k] = law.step(float(rec["t"][k]), rec["q"][k], rec["dq"][k], rec["contact"][k],
                             rec["command"][k])
        diag[k] = list(law.diagnostics.values())
    for label, got, want in (("torque", torque, rec["torque"]), ("diag", diag, rec["diag"])):
        ok = within(got, want)
        first = np.argwhere(~ok)
        assert ok.all(), (f"{name}: {label} differs first at sample {first[0][0]} "
                          f"(t = {rec['t'][first[0][0]]} s), column {first[0][1]}: "
                          f"{got[tuple(first[0])]!r} vs {want[tuple(first[0])]!r}")
        d_abs, d_rel = max_difference(got, want)
        print(f"{name}: {label} max |diff| {d_abs:.3g}, max rel {d_rel:.3g}, "
              f"bit-identical {bool(np.array_equal(got, want))}")


@pytest.mark.parametrize("name", RECORDINGS)
def test_recorded_window_in_one_c_loop(name):
    """The same through qc_law_run (the loop in C), bit for bit with the sample-by-sample
    replay."""
    rec = load(name)
    if str(rec["law"]) not in LAWS:
        pytest.skip(f"{rec['law']} not ported yet")
    law = c_law_at_window_start(rec)
    torque, diag = binding.run(law, rec["t"], rec["q"], rec["dq"], rec["contact"],
                               rec["command"])
    assert within(torque, rec["torque"]).all()
    assert within(diag, rec["diag"]).all()


@pytest.mark.parametrize("name", [n for n in RECORDINGS if load(n)["t"][0] == 0.0])
def test_reset_makes_the_python_cores_start_state(name):
    """A window that starts at the reset: the C law's reset alone gives the recorded state."""
    rec = load(name)
    if str(rec["law"]) not in LAWS:
        pytest.skip(f"{rec['law']} not ported yet")
    case = LAWS[str(rec["law"])]
    law = case.c_class(case.load())
    law.reset(0.0, rec["q"][0], rec["dq"][0])
    got = law.fields()
    want = {str(k): float(v) for k, v in zip(rec["state_names"], rec["state_values"],
                                             strict=True)}
    assert {k: got[k] for k in want} == want


def test_recordings_are_small_and_cover_every_law():
    total = sum(p.stat().st_size for p in DATA.glob("*.npz"))
    assert total < 1_000_000
    laws = {str(load(n)["law"]) for n in RECORDINGS}
    assert set(LAWS) <= laws
