"""The C StandPD FMU (``cosim.export.c_unit`` with the targets of
:func:`cosim.export.toolchains.unit_targets`) on every platform, on the input vectors recorded
from today's Python StandPD FMU (``data/standpd_vectors.npz``, ``record_standpd.py``).

* x86-64 Linux, through the portable hosts: the recorded Python torques, bit for bit, at every
  communication point (FMI 2.0 and 3.0);
* FMI 2.0 win64 under wine, FMI 3.0 aarch64-linux under qemu-aarch64 and x86_64-windows under
  wine: the x86-64 build's output file, byte for byte. StandPD's step is additions,
  multiplications and comparisons (a PD law and a clamp): no libm function on the path of a
  value, so no platform's libm can move a bit, and ``-ffp-contract=off`` keeps aarch64 from
  fusing them.

Each FMU carries every binary in one zip; their imports and exports are checked from their
headers (libc and libm only on Linux, KERNEL32 and msvcrt on Windows, FMI functions only).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from cross_tools import NATIVE, Runner, law_script, need, need_target, output_values
from quadcosim.cosim.export import toolchains
from quadcosim.cosim.export.linkage import allowed_imports, read_binary
from quadcosim.params.contract import N_JOINTS

DATA = Path(__file__).parent / "data" / "standpd_vectors.npz"
CASES = ("every-step", "held-limited")
COMMANDS = ("vx_des", "vy_des", "yaw_des")
#: (FMI version, target) of every cross run
RUNS = [("2.0", "x86_64-windows"), ("3.0", "aarch64-linux"), ("3.0", "x86_64-windows")]


@pytest.fixture(scope="module")
def vectors() -> dict:
    data = np.load(DATA)
    meta = json.loads(str(data["meta"]))
    return {case: {**meta[case], **{k.split("/")[1]: data[k] for k in data.files
                                    if k.startswith(case + "/")}} for case in CASES}


@pytest.fixture(scope="module")
def standpd(law_fmu) -> dict[str, tuple[Path, object, list[str]]]:
    """FMI version -> (the unzipped C StandPD FMU with every binary this machine builds, its
    model description, the targets skipped)."""
    return {version: law_fmu("StandPD", version) for version in ("2.0", "3.0")}


def run(runner: Runner, host, standpd, version: str, target: str, case_name: str, vectors,
        tmp_path: Path) -> Path:
    t = need_target(target)
    where, md, skipped = standpd[version]
    folder = t.folder(version)
    need((where / "binaries" / folder).is_dir(), f"no {folder} binary: {skipped}")
    s = tmp_path / f"{case_name}-{version}-{target}.script"
    s.write_text(law_script(version, md, {**vectors[case_name], "command_names": COMMANDS},
                            ["T"]))
    out = s.with_suffix(".out")
    p = runner.run(t, host(target, version), [where, s, out], paths=(0, 1, 2))
    assert p.returncode == 0, p.stderr
    return out


def torques(out: Path) -> np.ndarray:
    return output_values(out)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("case", CASES)
def test_x86_64_host_gives_the_recorded_python_torques(runner, host, standpd, vectors,
                                                       tmp_path, version, case):
    out = run(runner, host, standpd, version, NATIVE, case, vectors, tmp_path)
    got, want = torques(out), vectors[case]["T"]
    assert got.shape == want.shape == (vectors[case]["steps"] + 1, N_JOINTS)
    assert got.tobytes() == want.tobytes()  # every bit of every torque
    limit = vectors[case]["start"].get("gains.torque_limit")
    if limit:
        assert np.abs(got).max() == limit  # the clamp acted


@pytest.mark.parametrize(("version", "target"), RUNS, ids=[f"fmi{v[0]}-{t}" for v, t in RUNS])
@pytest.mark.parametrize("case", CASES)
def test_cross_standpd_bit_identical_to_x86_64(runner, host, standpd, vectors, tmp_path,
                                               version, target, case):
    ref = run(runner, host, standpd, version, NATIVE, case, vectors, tmp_path)
    out = run(runner, host, standpd, version, target, case, vectors, tmp_path)
    assert out.read_bytes() == ref.read_bytes()
    assert torques(out).tobytes() == vectors[case]["T"].tobytes()


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_standpd_binaries_import_only_the_c_runtime(standpd, version):
    where, _md, skipped = standpd[version]
    found = {}
    for t in toolchains.targets(version, only_available=False):
        lib = where / "binaries" / t.folder(version) / f"StandPD{t.shared_suffix}"
        need(lib.is_file(), f"no {t.folder(version)} binary: {skipped}")
        link = read_binary(lib)
        assert link.machine == t.name.split("-")[0]
        assert allowed_imports(link) == [], f"{lib}: {link.needed}"
        if t.windows:
            assert {n.lower() for n in link.needed} == {"kernel32.dll", "msvcrt.dll"}
            # mingw-w64's libm is linked in: no math function comes from the C runtime DLL
            assert not {"sin", "cos", "pow", "exp", "sqrt", "atan2"} & set(
                link.imported_functions["msvcrt.dll"])
        else:
            assert set(link.needed) <= {"libc.so.6", "libm.so.6"}
        found[t.name] = link.exports
    prefix = "fmi2" if version == "2.0" else "fmi3"
    exports = next(iter(found.values()))
    assert all(e.startswith(prefix) for e in exports)
    assert all(e == exports for e in found.values()), "the platforms export different sets"
    assert len(exports) == (34 if version == "2.0" else 75)
