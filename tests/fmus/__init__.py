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
