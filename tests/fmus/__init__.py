"""The test FMUs: pythonfmu scripts and plain-C sources, built into ``build/test-fmu/``.

:func:`build_c_fmu` compiles a plain-C FMU and zips it with its model description, rebuilding
only when the source or the description changed (a SHA-256 stamp beside the FMU).
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import zipfile
from collections.abc import Callable
from pathlib import Path

import fmpy
from quadcosim.cosim.paths import ROOT

#: this folder: the FMU sources
SOURCES = Path(__file__).parent
#: where the test FMUs are built (reused across sessions, like build/fmu)
BUILD_DIR = ROOT / "build" / "test-fmu"
#: the FMI declarations the project's C compiles against (written from the standards' text)
FMI_HEADERS = ROOT / "fmu_shell" / "include"


class NoCompilerError(RuntimeError):
    """No C compiler (``cc`` / ``gcc``) to build a plain-C test FMU."""


def c_compiler() -> str:
    """The C compiler, or :class:`NoCompilerError`."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise NoCompilerError("no C compiler (cc/gcc) to build the plain-C test FMUs")
    return cc


def build_c_fmu(name: str, source: Path, xml: Callable[[str], str],
                dest: Path = BUILD_DIR, flags: tuple[str, ...] = (),
                platform: str = fmpy.platform) -> Path:
    """Build ``dest/NAME.fmu`` from one C file; ``xml(guid)`` gives its model description
    (``platform``: the binaries folder, ``x86_64-linux`` for an FMI 3.0 FMU).

    The GUID is derived from the digest of the source, the description and the flags, so a
    changed FMU never passes for the old one.
    """
    digest = hashlib.sha256(source.read_bytes() + xml("").encode()
                            + " ".join(flags).encode()).hexdigest()
    fmu = dest / f"{name}.fmu"
    stamp = dest / f".{name}.sha256"
    if fmu.exists() and stamp.exists() and stamp.read_text().strip() == digest:
        return fmu
    dest.mkdir(parents=True, exist_ok=True)
    lib = dest / f"{name}{fmpy.sharedLibraryExtension}"
    subprocess.run([c_compiler(), "-shared", "-fPIC", "-O1", "-I", str(FMI_HEADERS), *flags,
                    "-o", str(lib), str(source)], check=True, capture_output=True)
    tmp = fmu.with_suffix(".fmu.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml("{" + digest[:8] + "-qc}"))
        z.write(lib, f"binaries/{platform}/{lib.name}")
    tmp.replace(fmu)
    lib.unlink()
    stamp.write_text(digest + "\n")
    return fmu


def build_c_program(name: str, source: Path, dest: Path = BUILD_DIR,
                    libs: tuple[str, ...] = ("-ldl", "-lpthread")) -> Path:
    """Compile the C host program ``source`` (FMI headers on the include path) into
    ``dest/NAME``, rebuilding only when the source changed."""
    digest = hashlib.sha256(source.read_bytes() + " ".join(libs).encode()).hexdigest()
    exe = dest / name
    stamp = dest / f".{name}.sha256"
    if exe.exists() and stamp.exists() and stamp.read_text().strip() == digest:
        return exe
    dest.mkdir(parents=True, exist_ok=True)
    subprocess.run([c_compiler(), "-O1", "-Wall", "-I", str(FMI_HEADERS), "-o", str(exe),
                    str(source), *libs], check=True, capture_output=True)
    stamp.write_text(digest + "\n")
    return exe


def trot_wiring(plant_dir: Path, ctrl_dir: Path, path: Path, version: str = "2.0") -> Path:
    """The wiring file of the C hosts (``c_host.c`` for FMI 2.0, ``c_host3.c`` for 3.0) for
    the trot: plant q, dq, contact -> controller, the torques T back, watching q[3] (the body
    roll angle, rad)."""
    from quadcosim.params.contract import CONTACT_NAMES, DQ_NAMES, Q_NAMES, T_NAMES

    mds = [fmpy.read_model_description(str(d)) for d in (plant_dir, ctrl_dir)]
    vrs = [{v.name: v.valueReference for v in md.modelVariables} for md in mds]
    p, c = vrs
    lines = [f"unit {role} {d} {md.coSimulation.modelIdentifier} {md.guid}"
             for role, d, md in zip(("plant", "controller"), (plant_dir, ctrl_dir), mds,
                                    strict=True)]
    if version == "2.0":
        lines += [f"link R plant {p[n]} controller {c[n]}" for n in Q_NAMES + DQ_NAMES]
        lines += [f"link B plant {p[n]} controller {c[n]}" for n in CONTACT_NAMES]
        lines += [f"link R controller {c[n]} plant {p[n]}" for n in T_NAMES]
        lines.append(f"watch plant {p['q[3]']}")
    else:  # FMI 3.0 arrays: one link per vector, q watched from element 3 (0-based: 2)
        lines += [f"link F plant {p[n]} controller {c[n]} 18" for n in ("q", "dq")]
        lines += [f"link B plant {p['contact']} controller {c['contact']} 4",
                  f"link F controller {c['T']} plant {p['T']} 12",
                  f"watch plant {p['q']} 18 2"]
    path.write_text("\n".join(lines) + "\n")
    return path
