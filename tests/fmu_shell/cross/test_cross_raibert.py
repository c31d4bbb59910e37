"""The C Raibert controller FMU on every platform, on the inputs of a recorded trot in place
from the reset (``tests/controller/c/data/trot-in-place.npz``: 300 samples at 1 kHz of today's
Python Raibert core in closed loop with the plant core, first stance, lift-off, flight,
touchdown; ``tests/controller/c/record_vectors.py``).

* x86-64 Linux (FMI 2.0 and 3.0) and aarch64 Linux (FMI 3.0): the recorded torques and
  diagnostics of the Python core, bit for bit, at every sample (glibc's sin, cos, atan2, ...
  give the same bits on both machines, test_cross_libm.py).
* 64-bit Windows (FMI 2.0 and 3.0, under wine): the phase and stance-time diagnostics
  bit-identical, the torques and the virtual force within :data:`TORQUE_BOUND` of x86-64's.
  Measured: 11 of the 300 samples differ, by at most 1.8e-14 N m. Why: the DLL carries
  mingw-w64's own sin and cos, which differ from glibc's by 1 ulp on ~0.1 % of angles; the leg
  kinematics take sines of every joint angle at every sample, and one ulp in a Jacobian entry
  moves a torque by ~1e-14 N m. With the inputs given (no plant in the loop) nothing feeds
  back, so the differences do not grow; in a closed loop they would, as any 1e-14 does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from cross_tools import NATIVE, law_script, need, need_target, output_values
from quadcosim.cosim.paths import ROOT
from quadcosim.params.contract import N_JOINTS

DATA = ROOT / "tests" / "controller" / "c" / "data" / "trot-in-place.npz"
OUTPUTS = ["T", "phase", "stance_time", "F_virtual"]
COMMANDS = ("vx_des", "vy_des", "yaw_des")
#: largest difference of a torque or virtual-force component from x86-64's on Windows
#: (measured 1.8e-14 N m; N for the force)
TORQUE_BOUND = 1e-12
RUNS = [("2.0", NATIVE), ("3.0", NATIVE), ("3.0", "aarch64-linux"),
        ("2.0", "x86_64-windows"), ("3.0", "x86_64-windows")]


@pytest.fixture(scope="module")
def recording() -> dict:
    need(DATA.is_file(), f"no recording {DATA}")
    d = np.load(DATA, allow_pickle=False)
    assert float(d["t"][0]) == 0.0 and str(d["law"]) == "raibert", "not a run from the reset"
    assert list(d["param_names"]) == [], "the FMU is run with its default parameters"
    return {"t0": 0.0, "h": 1e-3, "steps": len(d["t"]), "start": {}, "q": d["q"],
            "dq": d["dq"], "contact": d["contact"], "commands": d["command"],
            "command_names": COMMANDS, "torque": d["torque"], "diag": d["diag"],
            "diag_names": list(d["diag_names"])}


@pytest.fixture(scope="module")
def outputs(runner, host, law_fmu, recording, tmp_path_factory):
    """``outputs(version, target) -> (steps + 1, 17)``: T, phase, stance_time, F_virtual after
    initialization and after every step (run once)."""
    root = tmp_path_factory.mktemp("raibert")
    done: dict[tuple[str, str], np.ndarray] = {}

    def get(version: str, target: str) -> np.ndarray:
        if (version, target) not in done:
            t = need_target(target)
            where, md, skipped = law_fmu("RaibertController", version)
            need((where / "binaries" / t.folder(version)).is_dir(),
                 f"no {t.folder(version)} binary: {skipped}")
            script = root / f"{version}-{target}.script"
            script.write_text(law_script(version, md, recording, OUTPUTS))
            out = script.with_suffix(".out")
            p = runner.run(t, host(target, version), [where, script, out], paths=(0, 1, 2))
            assert p.returncode == 0, p.stderr
            done[version, target] = output_values(out)
        return done[version, target]

    return get


@pytest.mark.parametrize(("version", "target"), RUNS[:3],
                         ids=[f"fmi{v[0]}-{t}" for v, t in RUNS[:3]])
def test_raibert_gives_the_recorded_python_outputs(outputs, recording, version, target):
    got = outputs(version, target)
    assert recording["diag_names"] == ["phase", "stance_time", "F_virtual[1]", "F_virtual[2]",
                                       "F_virtual[3]"]
    want = np.concatenate([recording["torque"], recording["diag"]], axis=1)
    assert got.shape == (recording["steps"] + 1, want.shape[1])
    assert not got[0].any()  # before the first sample
    assert got[1:].tobytes() == want.tobytes()  # row k + 1: the sample at t_k
    assert set(got[:, N_JOINTS]) == {0.0, 1.0, 2.0}  # stance, flight and the next stance


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_raibert_on_windows_within_its_bound(outputs, version):
    ref, got = outputs(version, NATIVE), outputs(version, "x86_64-windows")
    assert got.shape == ref.shape
    phase, stance = N_JOINTS, N_JOINTS + 1
    assert got[:, [phase, stance]].tobytes() == ref[:, [phase, stance]].tobytes()
    diff = np.abs(got - ref)
    assert diff.max() <= TORQUE_BOUND, diff.max()
    rows = int((diff > 0).any(axis=1).sum())
    assert rows < len(ref) // 10  # most samples are still bit-identical
    print(f"\nRaibert FMI {version} win64 vs x86-64: {rows} of {len(ref) - 1} samples differ, "
          f"max {diff.max():.3g}")


def test_raibert_windows_fmi2_and_fmi3_agree(outputs):
    """The two APIs around one law: the same bits on the same platform."""
    for target in (NATIVE, "x86_64-windows"):
        assert outputs("2.0", target).tobytes() == outputs("3.0", target).tobytes()


def test_raibert_binary_imports(law_fmu):
    from quadcosim.cosim.export import toolchains
    from quadcosim.cosim.export.linkage import allowed_imports, read_binary

    for version in ("2.0", "3.0"):
        where, _md, skipped = law_fmu("RaibertController", version)
        for t in toolchains.targets(version, only_available=False):
            lib = Path(where) / "binaries" / t.folder(version) / (
                f"RaibertController{t.shared_suffix}")
            need(lib.is_file(), f"no {t.folder(version)} binary: {skipped}")
            link = read_binary(lib)
            assert allowed_imports(link) == [], (lib, link.needed)
            assert all(e.startswith("fmi" + version[0]) for e in link.exports)
